# %% [markdown]
# # A controller of your own, in Python
#
# Any object with `reset(*, Ts, command_range, rng)` and `step(measurement) -> float` is a
# controller. Here: a PI controller on the slip error with a clamped integral, on the
# paper's scenario (the Inteco rig, 20 m/s, ice → snow → asphalt), against the paper's
# "PID alone".

# %%
import matplotlib.pyplot as plt

import abslab


class SlipPI(abslab.Controller):
    """PI on the slip error; the integral is clamped to the command range (anti-windup)."""

    name = "slip-pi"
    signal_names = ("integral",)

    def __init__(self, kp: float, ki: float) -> None:
        self.kp, self.ki = kp, ki

    def reset(self, *, Ts, command_range, rng=None):
        super().reset(Ts=Ts, command_range=command_range, rng=rng)
        self.i = 0.0

    def step(self, m):
        e = m.slip_ref - m.slip
        lo, hi = self.command_range
        self.i = min(max(self.i + self.ki * e * self.Ts, lo), hi)
        return self.kp * e + self.i

    def signals(self):
        return (self.i,)


# %% [markdown]
# The scenario's plant, road, sensors, seed and timing, with our controller in place of its
# own: `kind = "python"` names the class (`module:Class`; here this notebook's own namespace,
# `__main__`) and its keyword arguments; `allow_python=True` says that this data may name
# code to run (a file that names code is refused without it). Hand-wiring
# `abslab.simulate(plant, road, ...)` works too, but then every setting of the scenario
# (sensors, seed, sub-steps) must be passed again by hand.

# %%
sc = abslab.get_scenario("paper")
ours = sc.model_dump(mode="json") | {"controller": {
    "kind": "python", "object": "__main__:SlipPI", "options": {"kp": 60.0, "ki": 2000.0}}}
runs = {
    "slip PI (ours)": abslab.run_scenario(ours, allow_python=True),
    "PID alone (paper)": abslab.run_scenario(abslab.get_scenario("paper-pid")),
}
for name, r in runs.items():
    m = abslab.braking_metrics(r)
    print(f"{name:18s} stop {m['stop_time']:.3f} s  {r.stop_distance:.2f} m  "
          f"slip IAE {m['iae']:.4f}  command reversals {m['reversals_per_s']:.1f}/s")

# %%
fig, ax = plt.subplots(figsize=(8, 3.5), layout="constrained")
for name, r in runs.items():
    ax.plot(r.t, r["slip"], label=name)
ax.plot(r.t, r["slip_ref"], "k--", lw=1, label="reference")
ax.set_xlabel("time [s]")
ax.set_ylabel("slip")
ax.legend()
plt.show()

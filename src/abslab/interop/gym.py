"""Gymnasium environments of abslab's braking manoeuvres, registered on import.

``import abslab.interop.gym`` registers

- ``abslab/RigBraking-v0``: the Inteco rig, the paper scenario (20 m/s, ice → snow → asphalt);
- ``abslab/QuarterCarBraking-v0``: the quarter car with its hydraulic brake, the 100 km/h stop
  on dry asphalt;
- ``abslab/CarBraking-v0``: the two-track car on split μ from 100 km/h, the driver keeping
  its line (``split-mu-100-driver``): four wheel channels, one action per wheel;

and any scenario is an option: ``gymnasium.make("abslab/RigBraking-v0", scenario="my.toml")``
(a built-in name, a TOML path, a dict or a :class:`~abslab.workflows.config.Scenario`).

One step is one sample (``sim.Ts``) of the scenario's plant, road and sensors
(:class:`abslab.core.stepping.Stepper`, the same compiled functions as ``simulate``); the scenario's
controller is replaced by the agent.  With ``sim.control_period`` set, one step is one ECU
period: the action is held over its samples, the distance and potential terms of the reward
are over the period and the lock and slip-error terms are the period's last sample's.

- **Observation** (float64, 4 per wheel channel): what a real slip controller measures,
  through the scenario's sensor model: wheel speed [rad/s], vehicle speed [m/s] (measured or
  estimated), the slip from them, and the reference slip it is given (the road's peak, or
  the estimator's with ``sensors.reference = "estimated"``); with several wheels, wheel by
  wheel in the plant's order (fl, fr, rl, rr: 16 values).
- **Action** (float64, one per wheel channel) in [−1, 1], mapped linearly onto the plant's
  command range [u_min, u_max] (the brake torque or valve command; values outside [−1, 1]
  are clipped).  The car's axle logic and driver act on it as on any controller's.
  float64, not the float32 many RL examples use: a float32 action rounds the command to 7
  digits, and a classical controller run as a policy would then not be itself (the PID run
  through the environment stops within 1e-12 of the paper's PID run: the scaling u → a → u
  moves a command by at most an ulp; tested); RL libraries take float64 boxes as they are.
- **Reward**: ``"stopping"`` (default), in units of one sample at the initial speed v0:
  minus the distance travelled in the sample over v0·Ts, plus the change of the potential
  Φ(v) = −v²/(2g)/(v0·Ts) (minus the distance still needed to stop at 1 g), minus
  :data:`LOCK_PENALTY` for each wheel locked (true slip ≥ :data:`LOCK_SLIP`) in the sample,
  averaged over the wheels.  A sample at speed v braking at a deceleration a costs
  (v/v0)(1 − a/g): 0 for 1 g, v/v0 for no brake, at once rather than at the episode's end.
  The potential term telescopes (Ng, Harada and Russell's shaping), so the return is
  Φ(v_end) − Φ(v0) minus the distance in samples at v0 minus the samples locked: for a stop
  a constant minus (distance + time locked), and for an episode cut at ``sim.t_max`` the rest
  of the stop at 1 g is charged too.  Not braking scores below a locked wheel, which scores
  below a stop at the same distance with rolling wheels.  Choice, documented: the previous
  default, −|λd − λ|, scored not braking (−1,419 on the rig episode) above locking the wheel
  (−1,632), and PPO learnt not to brake; a first version of this reward without the
  potential term (the same ranking of whole episodes) charged braking more per sample than
  not braking until the stop, and PPO learnt not to brake again.
  ``"slip_error"``: −|λd − λ| of the sample, with λ the true slip (with several wheels, the
  mean over them): the return is −IAE/Ts, the slip-tracking error the paper's study
  measures (for imitating a slip controller, not for stopping);
  ``"distance"``: minus the distance travelled in the sample [m], so the return is minus the
  distance until the episode ends; or any callable ``f(sample) -> float`` of the sample's
  recorded signals (:meth:`abslab.core.stepping.Stepper.sample`).
- ``dtype="float32"`` makes both spaces float32 (for RL code that wants it; the command is
  then rounded to 7 digits); float64 is the default.
- Registered with ``max_episode_steps`` = the scenario's samples (``t_max / Ts``), which the
  environment ends at by itself too (``truncated``).
- ``terminated`` when the car is below ``sim.v_stop`` (stopped) or the run failed a check
  (``info["status"]`` says which); ``truncated`` at ``sim.t_max``.
- ``reset(seed=s)`` seeds the sensor noise exactly as ``simulate(seed=s)`` does: an episode
  driven by a command sequence equals ``simulate`` with the same commands, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from abslab.core.kinds import RunStatus
from abslab.core.loop import signal_columns
from abslab.core.plants.core import StateSlot
from abslab.core.result import short_repr
from abslab.core.stepping import OBSERVATION
from abslab.errors import ConfigError
from abslab.workflows.config import Scenario, scenario_from_dict
from abslab.workflows.scenarios import build_stepper, get_scenario

Array = NDArray[np.float64]
RewardFn = Callable[[Mapping[str, float]], float]
REWARDS = ("stopping", "slip_error", "distance")
#: The ``stopping`` reward: a wheel is locked at this true slip or above.
LOCK_SLIP = 0.95
#: The ``stopping`` reward: the cost of a wheel locked for a sample, in samples at v0.
LOCK_PENALTY = 1.0
#: The ``stopping`` reward's potential: the rest of a stop is costed at this deceleration.
POTENTIAL_DECEL = 9.81
DTYPES = ("float64", "float32")

ENVIRONMENTS = {
    "abslab/RigBraking-v0": "paper",
    "abslab/QuarterCarBraking-v0": "stop-100-dry-asphalt",
    "abslab/CarBraking-v0": "split-mu-100-driver",
}


def _scenario(scenario: str | Path | dict[str, Any] | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        return scenario_from_dict(scenario)
    return get_scenario(scenario)  # a TOML path or a built-in name


class BrakingEnv(gym.Env[Array, NDArray[np.float64]]):
    """One braking manoeuvre of a scenario, one sample per step (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, scenario: str | Path | dict[str, Any] | Scenario = "paper",
                 reward: str | RewardFn = "stopping", dtype: str = "float64") -> None:
        if isinstance(reward, str) and reward not in REWARDS:
            raise ConfigError(f"reward = {reward!r}: must be one of {', '.join(REWARDS)} "
                              "or a callable of the sample")
        if not callable(reward) and not isinstance(reward, str):
            raise ConfigError(f"reward = {reward!r}: must be one of {', '.join(REWARDS)} "
                              "or a callable of the sample")
        if dtype not in DTYPES:
            raise ConfigError(f"dtype = {dtype!r}: must be one of {', '.join(DTYPES)}")
        self.dtype = np.dtype(dtype)
        self.scenario = _scenario(scenario)
        self.stepper = build_stepper(self.scenario)
        lo, hi = self.stepper.command_range
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise ConfigError(f"plant command range = [{lo}, {hi}]: must be finite to scale "
                              "the action (set plant.torque_limit)")
        self._lo, self._half = lo, 0.5 * (hi - lo)
        self.reward_kind = reward
        n = self.n_wheels = self.stepper.n_wheels
        inf = np.inf
        self.observation_space = spaces.Box(
            low=np.tile([-inf, -inf, 0.0, 0.0], n).astype(self.dtype),
            high=np.tile([inf, inf, 1.0, 1.0], n).astype(self.dtype), dtype=self.dtype)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=self.dtype)
        wheels = self.stepper.plant.wheel_names
        self.observation_names = OBSERVATION if n == 1 else tuple(
            f"{o}.{w}" for w in wheels for o in OBSERVATION)
        cols = signal_columns(self.stepper.plant)
        suffix = [""] if n == 1 else [f".{w}" for w in wheels]
        self._slip = [cols[f"slip{s}"] for s in suffix]
        self._slip_ref = [cols[f"slip_ref{s}"] for s in suffix]
        self._v_car = cols["v_car"]
        self._dist = self._phi = 0.0
        # the stopping reward's unit: one sample at the initial speed [m]
        self._unit = max(float(self.scenario.initial.speed) * self.stepper.timing.Ts, 1e-12)
        self._phi_per_v2 = 1.0 / (2.0 * POTENTIAL_DECEL * self._unit)

    def command(self, action: NDArray[np.float64] | float) -> float | list[float]:
        """The plant command of an action (clipped to [−1, 1], then scaled), one per wheel.

        An action is ``n_wheels`` real numbers: a float array of that size (any shape that
        holds exactly them), a sequence, or for one wheel a real number.  Anything else (None,
        a string, a complex or boolean value, another size) is refused with a one-line
        :class:`ConfigError` naming it.
        """
        if (type(action) is np.ndarray and action.dtype.kind == "f"
                and action.size == self.n_wheels):
            acts = action.reshape(-1)  # the fast path: a float array of the right size
        else:
            acts = self._checked(action)
        if self.n_wheels == 1:
            return self._scale(float(acts[0]))
        return [self._scale(float(a)) for a in acts]

    def _checked(self, action: Any) -> NDArray[np.float64]:
        n = self.n_wheels
        want = (f"must be {n} real number{'s' if n > 1 else ''} in [-1, 1]"
                + (f" ({', '.join(self.stepper.plant.wheel_names)})" if n > 1 else ""))
        shown = short_repr(action)
        if isinstance(action, bool | np.bool_ | str | bytes) or action is None:
            raise ConfigError(f"action = {shown}: {want}")
        try:
            arr = np.asarray(action)
        except (TypeError, ValueError):
            raise ConfigError(f"action = {shown}: {want}") from None
        if arr.dtype.kind not in "iuf" or arr.size != n:
            raise ConfigError(f"action = {shown}: {want}"
                              + (f", not {arr.size} values" if arr.dtype.kind in "iuf" else ""))
        return arr.astype(np.float64).reshape(-1)

    def _scale(self, a: float) -> float:
        if not -1.0 <= a <= 1.0:
            a = 1.0 if a > 1.0 else (-1.0 if a < -1.0 else a)  # NaN passes: a bad command
        return self._lo + (a + 1.0) * self._half

    def _potential(self, v: float) -> float:
        """Φ(v) = −v²/(2 · 1 g) over v0·Ts: minus the distance still needed to stop at 1 g."""
        return -v * v * self._phi_per_v2

    def _obs(self) -> Array:
        if self.n_wheels == 1:
            obs: Array = self.stepper.obs[:4].astype(self.dtype)
            return obs
        return self.stepper.measurements[:, :4].reshape(-1).astype(self.dtype)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Array, dict[str, Any]]:
        """Start an episode; ``seed`` seeds the sensor noise as ``simulate(seed=...)`` does."""
        super().reset(seed=seed)
        if options:
            raise ConfigError(f"options = {options!r}: this environment takes none (choose "
                              "the scenario when making it)")
        run_seed = seed if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        self.stepper.reset(run_seed)
        self._dist = float(self.stepper.x[StateSlot.DISTANCE])
        self._phi = self._potential(float(self.scenario.initial.speed))
        return self._obs(), {"seed": run_seed, "t": 0.0}

    def step(self, action: NDArray[np.float64]) -> tuple[Array, SupportsFloat, bool, bool,
                                                          dict[str, Any]]:
        """Apply the action over one sample (one control period where it is set)."""
        st = self.stepper
        u = self.command(action)
        status = st.step(u)
        row = st.trace.plant[0]
        if status is RunStatus.BAD_COMMAND:  # refused (NaN action): no sample was done
            reward = 0.0
        elif self.reward_kind == "stopping":
            d = float(st.x[StateSlot.DISTANCE])
            if self.n_wheels == 1:
                locked = 1.0 if row[self._slip[0]] >= LOCK_SLIP else 0.0
            else:
                locked = sum(float(row[s]) >= LOCK_SLIP for s in self._slip) / self.n_wheels
            v = float(row[self._v_car])
            phi = self._potential(v)
            reward = (self._dist - d) / self._unit + (phi - self._phi) - LOCK_PENALTY * locked
            self._dist, self._phi = d, phi
        elif self.reward_kind == "slip_error":  # against the reference it was given
            if self.n_wheels == 1:
                reward = -abs(float(row[self._slip_ref[0]]) - float(row[self._slip[0]]))
            else:
                reward = -sum(abs(float(row[r]) - float(row[s]))
                              for r, s in zip(self._slip_ref, self._slip, strict=True)
                              ) / self.n_wheels
        elif self.reward_kind == "distance":
            d = float(st.x[StateSlot.DISTANCE])
            reward, self._dist = -(d - self._dist), d
        else:
            value = self.reward_kind(st.sample())  # type: ignore[operator]
            try:
                reward = float(value)
            except (TypeError, ValueError):  # was float()'s message, naming no reward
                raise ConfigError(f"reward = {short_repr(self.reward_kind)}: returned "
                                  f"{short_repr(value)}, not a real number") from None
        info: dict[str, Any] = {"t": st.k * st.timing.Ts, "command": u}
        if status is None:
            return self._obs(), reward, False, False, info
        info["status"] = status.name.lower()
        if status is RunStatus.TRUNCATED:
            return self._obs(), reward, False, True, info
        if status.outcome == "failed":
            info["reason"] = status.message
        return self._obs(), reward, True, False, info


for _id, _name in ENVIRONMENTS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="abslab.interop.gym:BrakingEnv",
                     vector_entry_point="abslab.interop.gym_vector:BrakingVectorEnv",
                     kwargs={"scenario": _name},
                     max_episode_steps=get_scenario(_name).sim.n_samples)

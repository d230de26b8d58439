# %% [markdown]
# # A friction curve of your own
#
# Fit a Burckhardt curve μ = c1(1 − e^(−c2 λ)) − c3 λ to measured (λ, μ) points, register
# it as a surface, and stop a quarter car on it with three controllers.

# %%
import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import curve_fit

import abslab

# "measurements": a wet road, sampled with noise (replace by your own data)
rng = np.random.default_rng(3)
lam = np.linspace(0.01, 1.0, 40)
truth = abslab.get_surface("burckhardt-wet-asphalt").curve
mu = truth.mu(lam) + rng.normal(0, 0.015, lam.size)


def burckhardt(x, c1, c2, c3):
    return c1 * (1 - np.exp(-c2 * x)) - c3 * x


(c1, c2, c3), _ = curve_fit(burckhardt, lam, mu, p0=(1.0, 20.0, 0.4))
fitted = abslab.Burckhardt(c1=c1, c2=c2, c3=c3)
abslab.SURFACES["my-wet-road"] = abslab.Surface("my-wet-road", fitted, "fitted in this example")
print(f"c1 = {c1:.4f}, c2 = {c2:.3f}, c3 = {c3:.4f}; peak λ* = {fitted.peak[0]:.4f}, "
      f"μ* = {fitted.peak[1]:.4f}")

# %%
fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
ax.plot(lam, mu, ".", label="measured")
xx = np.linspace(0, 1, 300)
ax.plot(xx, fitted.mu(xx), label="fitted Burckhardt")
ax.axvline(fitted.peak[0], ls=":", color="0.5")
ax.set_xlabel("slip λ")
ax.set_ylabel("μ")
ax.legend()
plt.show()

# %% [markdown]
# The 20 m/s stop of the standard tests, on the new road, with three controllers' presets:

# %%
import copy

from abslab.workflows.standard import PRESETS, standard_tests

base = copy.deepcopy(standard_tests()["stop-20-dry-asphalt"])
base["road"]["segments"] = [{"surface": "my-wet-road", "start": 0.0}]
for ctrl in ("pid", "nf_smooth", "smc"):
    d = copy.deepcopy(base) | {"controller": copy.deepcopy(PRESETS["quarter_car"][ctrl])}
    r = abslab.run_scenario(abslab.scenario_from_dict(d))
    m = abslab.braking_metrics(r)
    print(f"{ctrl:10s} {r.stop_distance:6.2f} m   slip IAE {m['iae']:.4f}")

# %% [markdown]
# # A Monte-Carlo study on Dask
#
# PID and the smooth neuro-fuzzy scheme on 30 perturbed cars (mass and road grip drawn by
# Latin hypercube sampling), on a local Dask cluster of two workers. The runs are kept in a
# Parquet dataset; running the cell again resumes instead of recomputing.

# %%
import matplotlib.pyplot as plt

from abslab.workflows.study import run_study, study_from_dict

study = study_from_dict({
    "name": "gallery-mc", "seed": 7, "draws": 30, "sampling": "lhs",
    "bases": ["stop-20-dry-asphalt"], "controllers": ["pid", "nf_smooth"],
    "factors": [
        {"field": "plant.overrides.m", "dist": "uniform", "low": 380.0, "high": 560.0},
        {"field": "road.mu_scale", "dist": "truncnormal", "mean": 1.0, "std": 0.1,
         "low": 0.8, "high": 1.2},
    ],
})
df = run_study(study, "gallery-mc", workers=2, progress=False)
print(len(df), "runs;", df.groupby("controller")["stop_distance"].describe()
      [["mean", "min", "max"]].round(2).to_string())

# %%
fig, axs = plt.subplots(1, 2, figsize=(9, 3.5), layout="constrained")
for ax, metric in zip(axs, ("stop_distance", "iae"), strict=True):
    groups = [g[metric].to_numpy() for _, g in df.groupby("controller")]
    ax.boxplot(groups, tick_labels=list(df.groupby("controller").groups))
    ax.set_title(metric)
plt.show()

# %% [markdown]
# How much of the spread comes from the road's grip: stopping distance against `mu_scale`.

# %%
fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
for ctrl, g in df.groupby("controller"):
    ax.plot(g["f:road.mu_scale"], g["stop_distance"], "o", label=ctrl)
ax.set_xlabel("road.mu_scale")
ax.set_ylabel("stopping distance [m]")
ax.legend()
plt.show()

"""Studies: many perturbed runs of several controllers, on the distributed engine.

A study file (TOML) names

- ``bases``: built-in scenarios, standard tests or scenario TOML files;
- ``controllers``: preset names (``abslab scenarios`` lists them; ``presets = "tuned.toml"``
  adds tuned ones, see :mod:`abslab.workflows.tune`); empty keeps each base's own controller;
- ``fixed``: fields set to one value in every run (``"sensors.delay" = 1``);
- ``factors``: any scenario field by dotted path (``plant.overrides.m``,
  ``road.segments[1].start``, ``road.mu_scale``, ``sensors.wheel_noise``,
  ``plant.hydraulic.time_constant``, ``initial.speed``...), each a grid of ``values`` or a
  distribution (``uniform``, ``normal``, ``lognormal``, ``truncnormal``);
- ``draws``: Monte-Carlo draws of the distribution factors, by plain random sampling or
  Latin hypercube (``sampling = "lhs"``, :mod:`scipy.stats.qmc`), from the study's ``seed``.

The runs are every base × controller × grid point × draw.  The draws are common to every
base, controller and grid point (common random numbers: controllers are compared on the same
cars), and draw ``j`` runs with scenario seed ``base seed + j`` (its sensor noise).  Every run
is validated before anything runs; one that is invalid is an error naming the factors, their
values and the field.  Results go to a Parquet dataset
(:mod:`abslab.workflows.engine`) and summaries.

Example::

    name = "robustness"
    seed = 1
    draws = 200
    sampling = "lhs"
    bases = ["stop-100-dry-asphalt", "mujump-high-low"]
    controllers = ["pid", "neurofuzzy", "smc"]

    [[factors]]
    field = "plant.overrides.m"        # quarter mass [kg]
    dist = "uniform"
    low = 380.0
    high = 560.0

    [[factors]]
    field = "sensors.wheel_noise"
    values = [0.0, 0.2]
"""

from __future__ import annotations

import contextvars
import copy
import functools
import math
import warnings
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, ClassVar, Literal, overload

import numpy as np
import pandas as pd
from pydantic import Field, ValidationError, field_validator, model_validator

from abslab.core.controllers.user import allow_python as allow_python_code
from abslab.core.params import ParamModel, check_unique, format_validation_error
from abslab.core.plants.registry import plant_kinds
from abslab.core.result import (
    atomic_write,
    default_out,
    output_lock,
    own_subfolder,
    prepare_output_dir,
    strict_json,
)
from abslab.errors import AbslabError, ConfigError
from abslab.workflows.config import (
    Scenario,
    names_a_file,
    problems_in,
    read_scenario_toml,
    read_toml,
    scenario_from_dict,
    set_dotted,
)
from abslab.workflows.engine import Engine, Run, read_dataset, run_key
from abslab.workflows.executors import Executor, ExecutorName

Scalar = float | int | str | bool
#: The metrics every summary reports (metrics-only rows; docs/study.md says what each is).
SUMMARY_METRICS = ("stop_distance", "iae", "lockup_time", "chatter", "reversals_per_s",
                   "saturation")


class Factor(ParamModel):
    """One factor: a grid of ``values`` or a distribution over one scenario field."""

    error_prefix: ClassVar[str] = "factors"
    field: str = Field(min_length=1, description="dotted scenario path, e.g. plant.overrides.m")
    values: list[Scalar] | None = Field(None, min_length=1)
    dist: Literal["uniform", "normal", "lognormal", "truncnormal"] | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = Field(None, gt=0)

    @model_validator(mode="after")
    def _one_kind(self) -> Factor:
        f = self.field
        if (self.values is None) == (self.dist is None):
            raise ValueError(f"field = {f!r}: give either values = [...] or dist = ...")
        need = {"uniform": ("low", "high"), "normal": ("mean", "std"),
                "lognormal": ("mean", "std"), "truncnormal": ("mean", "std", "low", "high")}
        if self.dist is not None:
            missing = [p for p in need[self.dist] if getattr(self, p) is None]
            if missing:
                raise ValueError(f"dist = {self.dist!r} (field {f}): needs "
                                 f"{', '.join(missing)}")
            extra = [p for p in ("low", "high", "mean", "std")
                     if p not in need[self.dist] and getattr(self, p) is not None]
            if extra:
                raise ValueError(f"dist = {self.dist!r} (field {f}): takes no "
                                 f"{', '.join(extra)}")
            if self.low is not None and self.high is not None and not self.low < self.high:
                raise ValueError(f"low = {self.low}: must be below high = {self.high} "
                                 f"(field {f})")
        return self

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The distribution's quantiles at ``u`` ∈ (0, 1) (inverse CDF)."""
        from scipy import stats

        if self.dist == "uniform":
            assert self.low is not None and self.high is not None
            return np.asarray(self.low + (self.high - self.low) * u, dtype=float)
        assert self.mean is not None and self.std is not None
        if self.dist == "normal":
            return np.asarray(stats.norm.ppf(u, self.mean, self.std), dtype=float)
        if self.dist == "lognormal":  # mean and std of log(x)
            z = np.asarray(stats.norm.ppf(u, self.mean, self.std), dtype=float)
            return np.asarray(np.exp(z), dtype=float)
        assert self.low is not None and self.high is not None
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return np.asarray(stats.truncnorm.ppf(u, a, b, loc=self.mean, scale=self.std),
                          dtype=float)


class StudyConfig(ParamModel):
    """A study file (see the module docstring)."""

    error_prefix: ClassVar[str] = "study"
    name: str = "study"
    description: str = ""
    seed: int = Field(0, ge=0)
    draws: int = Field(1, ge=1, le=1_000_000)
    sampling: Literal["random", "lhs"] = "random"
    bases: list[str] = Field(min_length=1)
    controllers: list[str] = Field(default_factory=list)
    plant: str | None = Field(
        None, description="run the bases on this plant kind (presets of that plant)")
    sensing: Literal["ideal", "realistic", "production"] | None = Field(
        None, description="run the bases with this sensing preset (SENSING_PRESETS); None: "
                          "their own")
    presets: str | None = Field(None, description="TOML file of extra (tuned) presets")
    hardware: Literal["ideal", "production"] | None = Field(
        None, description="run every run on this hardware preset "
                          "(abslab.workflows.standard.on_hardware; 'production' needs the "
                          "valve modulator); None: the bases' own")
    fixed: dict[str, Scalar | dict[str, Any] | list[Any]] = Field(
        default_factory=dict, description="dotted field -> value, set in every run")
    factors: list[Factor] = Field(default_factory=list)
    max_runs: int = Field(1_000_000, ge=1, description="refuse studies larger than this")

    @field_validator("plant")
    @classmethod
    def _known_plant(cls, v: str | None) -> str | None:
        # was said as the scenario's `plant.kind = 'bike'` when the first run was built
        if v is not None and v not in plant_kinds():
            raise ValueError(f"plant = {v!r}: unknown plant kind; one of "
                             f"{', '.join(plant_kinds())}")
        return v

    @model_validator(mode="after")
    def _no_duplicates(self) -> StudyConfig:
        # a field twice kept only the first (both runs identical); two bases of one name were
        # pooled into one summary row
        check_unique([f.field for f in self.factors], lambda i: f"factors[{i}].field")
        check_unique(list(self.bases), lambda i: f"bases[{i}]")
        check_unique(list(self.controllers), lambda i: f"controllers[{i}]")
        return self


def load_study(path: str | Path) -> StudyConfig:
    """Load and validate a study file; its problems are said as the file's.

    Its bases and presets are read when the study expands (:func:`expand`), where a Python
    controller in them is refused unless allowed (``run_study(allow_python=True)``).
    """
    data = read_toml(path, "study file")
    try:
        return study_from_dict(data, base_dir=Path(path).parent)
    except ConfigError as exc:
        raise problems_in(f"study file {path}", exc) from None


def study_from_dict(data: dict[str, Any], base_dir: Path | None = None) -> StudyConfig:
    """Validate a study from plain data; relative file paths are taken from ``base_dir``."""
    try:
        st = StudyConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, prefix="study",
                                                  model=StudyConfig)) from None
    if base_dir is not None:
        upd: dict[str, Any] = {}
        if st.presets is not None and not Path(st.presets).is_absolute():
            upd["presets"] = str(base_dir / st.presets)
        bases = [str(base_dir / b) if b.endswith(".toml") and not Path(b).is_absolute()
                 else b for b in st.bases]
        if bases != st.bases:
            upd["bases"] = bases
        if upd:
            st = st.model_copy(update=upd)
    return st


def preset_tables(st: StudyConfig, plant_kind: str) -> dict[str, dict[str, Any]]:
    """The controller tables the study may name: the plant's presets and its tuned ones."""
    from abslab.workflows.standard import plant_presets

    out = copy.deepcopy(plant_presets(plant_kind))
    if st.presets is not None:
        tuned = read_toml(st.presets, "study.presets file")
        for name, table in tuned.items():
            if not isinstance(table, dict) or "kind" not in table:
                raise ConfigError(f"study.presets = {st.presets!r}: [{name}] is not a "
                                  "controller table (it needs kind = ...)")
            out[name] = table
    return out


def _base_dict(name: str) -> dict[str, Any]:
    from abslab.workflows.scenarios import builtin_dict

    if names_a_file(name):
        try:
            return read_scenario_toml(name)
        except ConfigError as exc:  # said as the study's base, not a bare scenario file
            raise ConfigError(f"study.bases: {exc}") from None
    try:
        return builtin_dict(name)
    except ConfigError:
        raise ConfigError(f"study.bases: {name!r} is not a built-in scenario, standard test "
                          "or scenario file") from None


def samples(st: StudyConfig) -> np.ndarray:
    """The draws × distribution-factors matrix of uniform numbers in (0, 1), from the seed."""
    dists = [f for f in st.factors if f.dist is not None]
    if not dists:
        return np.zeros((st.draws, 0))
    if st.sampling == "lhs":
        from scipy.stats import qmc

        u = np.asarray(qmc.LatinHypercube(d=len(dists), rng=np.random.default_rng(st.seed))
                       .random(st.draws), dtype=float)
    else:
        u = np.random.default_rng(st.seed).random((st.draws, len(dists)))
    return np.asarray(np.clip(u, 1e-12, 1 - 1e-12), dtype=float)


def study_size(st: StudyConfig) -> int:
    """The study's runs: bases × controllers × grid points × draws, from the factors' lengths.

    Nothing is built: a 1e9-point grid was materialised first (5.3 GB in 65 s) and refused
    after.
    """
    return (len(st.bases) * max(1, len(st.controllers))
            * math.prod(len(f.values or []) for f in st.factors if f.values is not None)
            * st.draws)


def expand(st: StudyConfig) -> StudyRuns:
    """Every run of the study, validated, with its factor values as ``f:<field>`` columns.

    Raises :class:`ConfigError` naming the factors, their values and the field for the first
    run that is not a valid scenario.  The runs are a :class:`StudyRuns`: validated once,
    here, keeping only their keys, and built again when asked for, so that a study of
    1,000,000 draws holds about 100 bytes a run, not its scenario (issue 33: 3.5 GB before
    any run started).
    """
    return StudyRuns(st)


class StudyRuns(Sequence[Run]):
    """The runs of a study in order, each built on demand (a sequence of :class:`Run`).

    Run ``i`` is base ``i // (controllers × grid points × draws)``, then controller, grid
    point and draw.  The constructor builds and validates every run once (the network
    files they name are read once each), keeping its key (:attr:`keys`) and its brake's full
    scale (:attr:`scales`); indexing builds a run again, identical to the validated one.
    """

    def __init__(self, st: StudyConfig) -> None:
        self.st = st
        n = study_size(st)
        if n > st.max_runs:
            raise ConfigError(f"study: {n:,} runs, above study.max_runs = {st.max_runs:,}")
        self._grid_f = [f for f in st.factors if f.values is not None]
        self._dist_f = [f for f in st.factors if f.dist is not None]
        u = samples(st)
        self._dist_vals = [f.ppf(u[:, i]) for i, f in enumerate(self._dist_f)]
        self._grid_shape = [len(f.values or []) for f in self._grid_f]
        self._n_grid = math.prod(self._grid_shape)
        self._ctrls = list(st.controllers) or [""]
        self._bases: list[tuple[str, dict[str, Any], str]] = []  # name, dict, plant kind
        self._tables: dict[int, dict[str, dict[str, Any]]] = {}
        self._d0: dict[tuple[int, int], dict[str, Any]] = {}
        self._n = n
        named: dict[str, tuple[int, str]] = {}  # a base's scenario name -> its first base
        self.keys: list[str] = []
        scales: list[float] = []
        checked: set[str] = set()  # the network files read (by their network's settings)
        varies = False  # noise or a user's controller: the draws of a grid point differ
        for bi, base_name in enumerate(st.bases):
            base = _base_dict(base_name)
            scenario_name = str(base.get("name", Path(base_name).stem))
            if scenario_name in named:  # the summary groups by it: two would be pooled
                j, first = named[scenario_name]
                raise ConfigError(
                    f"study.bases[{bi}] = {base_name!r}: its scenario is named "
                    f"{scenario_name!r}, as that of study.bases[{j}] = {first!r} is; the "
                    "summary would pool the two into one row: give each base a name of its own")
            named[scenario_name] = (bi, base_name)
            self._bases.append((base_name, base,
                                st.plant or base.get("plant", {}).get("kind", "inteco")))
            per_base = len(self._ctrls) * self._n_grid * st.draws
            for i in range(bi * per_base, (bi + 1) * per_base):
                run = self._build(i)
                _check_files(run.scenario, base_name, checked)
                self.keys.append(run.key)
                scales.append(torque_scale(run.scenario))
                varies = varies or run.scenario.sensors.noisy or getattr(
                    run.scenario.controller, "kind", "") == "python"
        self.scales = np.asarray(scales, dtype=float)
        if st.draws > 1 and not self._dist_f and not varies:
            warnings.warn(f"study.draws = {st.draws:,} with no distribution factor and no "
                          "sensor noise: the draws of a grid point differ only in their seed, "
                          f"which nothing draws from, so each is the same run {st.draws:,} "
                          "times", stacklevel=3)

    def __len__(self) -> int:
        return self._n

    @overload
    def __getitem__(self, i: int) -> Run: ...

    @overload
    def __getitem__(self, i: slice) -> list[Run]: ...

    def __getitem__(self, i: int | slice) -> Run | list[Run]:
        if isinstance(i, slice):
            return [self._build(j) for j in range(*i.indices(self._n))]
        if not -self._n <= i < self._n:
            raise IndexError(f"run {i} of a study of {self._n}")
        return self._build(i % self._n)

    def __iter__(self) -> Iterator[Run]:
        return (self._build(i) for i in range(self._n))

    def firsts(self) -> list[Scenario]:
        """The first run's scenario of each base and controller (what compiles first)."""
        per = self._n_grid * self.st.draws
        return [self._build(i).scenario for i in range(0, self._n, per)]

    def _table(self, bi: int) -> dict[str, dict[str, Any]]:
        if bi not in self._tables:
            self._tables[bi] = preset_tables(self.st, self._bases[bi][2])
        return self._tables[bi]

    def _base_run(self, bi: int, ci: int) -> dict[str, Any]:
        """Base ``bi`` with controller ``ci`` and the study's fixed values (cached)."""
        from abslab.workflows.standard import on_actuator, on_hardware, on_plant, on_sensing

        if (bi, ci) in self._d0:
            return self._d0[(bi, ci)]
        st, ctrl = self.st, self._ctrls[ci]
        base_name, base, kind = self._bases[bi]
        d0 = on_sensing(on_plant(base, st.plant), st.sensing)
        if ctrl:
            tables = self._table(bi)
            if ctrl not in tables:
                raise ConfigError(f"study.controllers: {ctrl!r} is no preset for {kind}; "
                                  f"known: {', '.join(tables)}")
            d0["controller"] = copy.deepcopy(tables[ctrl])
        d0["name"] = str(base.get("name", Path(base_name).stem))
        for field, value in st.fixed.items():
            try:
                set_dotted(d0, field, copy.deepcopy(value))
            except ConfigError as exc:
                raise ConfigError(f"study.fixed.{exc}") from None
        if isinstance(d0.get("controller"), dict):  # a kind that commands the valves gets
            d0 = on_actuator(d0, d0["controller"], None)  # the modulator, as in compare
        d0 = on_hardware(d0, st.hardware)
        self._d0[(bi, ci)] = d0
        return d0

    def _build(self, i: int) -> Run:
        """Run ``i``, validated (ConfigError naming its factors if it is not valid)."""
        st = self.st
        j = i % st.draws
        rest = i // st.draws
        gi = rest % self._n_grid
        rest //= self._n_grid
        ci = rest % len(self._ctrls)
        bi = rest // len(self._ctrls)
        base_name = self._bases[bi][0]
        ctrl = self._ctrls[ci]
        d0 = self._base_run(bi, ci)
        gvals, g = [], gi
        for size, f in zip(reversed(self._grid_shape), reversed(self._grid_f), strict=True):
            gvals.append((f.values or [])[g % size])
            g //= size
        gvals.reverse()
        d = copy.deepcopy(d0)
        cols: dict[str, Any] = {"base": str(d0.get("name", base_name)),
                                "controller": ctrl or str(
                                    d0.get("controller", {}).get("kind", "")),
                                "grid": gi, "draw": j}
        setting = [(f, v) for f, v in zip(self._grid_f, gvals, strict=True)] + [
            (f, float(self._dist_vals[k][j])) for k, f in enumerate(self._dist_f)]
        for f, v in setting:
            try:
                set_dotted(d, f.field, v)
            except ConfigError as exc:
                k = st.factors.index(f)
                raise ConfigError(
                    f"study.factors[{k}].field = {f.field!r}: cannot be set in "
                    f"base {base_name}: {_no_field(str(exc), f.field)}") from None
            cols[f"f:{f.field}"] = v
        seed = d.get("seed", 0)
        if isinstance(seed, bool) or not (
                isinstance(seed, int) or (isinstance(seed, float) and seed.is_integer())):
            raise ConfigError(f"seed = {seed!r}: must be an integer (a factor or "
                              f"fixed value of base {base_name}; it was truncated "
                              "before)")
        d["seed"] = int(seed) + j
        d["name"] = f"{cols['base']}/{cols['controller']}/g{gi}d{j}"
        try:
            sc = scenario_from_dict(d)
        except AbslabError as exc:
            vals = ", ".join(f"{f.field} = {v!r}" for f, v in setting)
            fixed = " with study.fixed" if st.fixed else ""
            # without factors it was "factor values (none) ... give"
            where = f"controller {ctrl or 'its own'}, draw {j}"
            head = (f"factor values {vals}{fixed} (base {base_name}, {where}) give"
                    if setting else
                    f"study.fixed (base {base_name}, {where}) gives" if st.fixed
                    else f"base {base_name} ({where}) is")
            raise problems_in(f"{head} an invalid scenario", exc) from None
        return Run(sc, run_key(sc), cols)


def _check_files(sc: Scenario, base_name: str, checked: set[str]) -> None:
    """Read each network file a run refers to once, before anything is written.

    A missing or damaged ``controller.network.initial`` was found only when its runs ran,
    each as an error row.
    """
    net = getattr(sc.controller, "network", None)
    if net is None or getattr(net, "initial", None) is None:
        return
    key = net.model_dump_json()
    if key in checked:
        return
    from abslab.core.controllers.scheme import NetworkSpec

    try:
        NetworkSpec.from_config(net)
    except AbslabError as exc:
        raise problems_in(f"base {base_name}", exc) from None
    checked.add(key)


def _no_field(msg: str, field: str) -> str:
    """``set_dotted``'s message without the leading key it names (said before it)."""
    return msg.removeprefix(f"{field}: ")


def chatter(command_tv_per_s: Any, scale: Any) -> Any:
    """The command's full-scale swings per second.

    Its total variation per second over the brake's full scale (the plant's largest
    command); numbers or columns.
    """
    return command_tv_per_s / scale


def add_derived(df: pd.DataFrame, runs: Sequence[Run]) -> pd.DataFrame:
    """The columns the summaries derive.

    ``torque_scale`` (each run's brake full scale, :func:`torque_scale`) and ``chatter``
    (:func:`chatter`).
    """
    if df.empty:
        return df
    scales = (dict(zip(runs.keys, runs.scales.tolist(), strict=True))
              if isinstance(runs, StudyRuns) else
              {r.key: torque_scale(r.scenario) for r in runs})
    out = df.copy()
    out["torque_scale"] = out["key"].map(scales)
    # a study whose runs all errored has no metric columns (its summary crashed on them)
    out["chatter"] = (chatter(out["command_tv_per_s"], out["torque_scale"])
                      if "command_tv_per_s" in out else math.nan)
    return out


_SCALES: dict[str, float] = {}  # plant config (JSON) -> its brake's full scale


def torque_scale(sc: Scenario) -> float:
    """The brake's full scale of a scenario's plant (its largest command; 1 if unbounded)."""
    from abslab.workflows.scenarios import build_plant

    key = sc.plant.model_dump_json()
    if key not in _SCALES:
        hi = build_plant(sc).command_range[1]
        _SCALES[key] = float(hi) if math.isfinite(hi) else 1.0
    return _SCALES[key]


def summarise(df: pd.DataFrame, st: StudyConfig, out: Path) -> dict[str, Path]:
    """Summaries per base and controller, written as md, csv and png.

    Mean, p5, p50 and p95 of :data:`SUMMARY_METRICS`; box plots; the sensitivity (Spearman
    ρ) of stopping distance to each factor.
    """
    import matplotlib.pyplot as plt

    paths: dict[str, Path] = {}
    ok = df[df["status"].isin(["terminated", "truncated"])]
    rows = []
    for (base, ctrl), g in ok.groupby(["base", "controller"], sort=False):
        for m in SUMMARY_METRICS:
            if m not in g:  # rows of an older abslab, before the metric
                continue
            v = g[m].astype(float)
            rows.append({"base": base, "controller": ctrl, "metric": m, "n": int(v.notna().sum()),
                         "mean": v.mean(), "p5": v.quantile(0.05), "p50": v.quantile(0.5),
                         "p95": v.quantile(0.95)})
    # and per level of each grid factor
    grid_cols = [f"f:{f.field}" for f in st.factors if f.values is not None]
    for c in grid_cols:
        for (base, ctrl, level), g in ok.groupby(["base", "controller", c], sort=False):
            for m in SUMMARY_METRICS:
                if m not in g:
                    continue
                v = g[m].astype(float)
                rows.append({"base": base, "controller": ctrl, "metric": m,
                             "factor": c[2:], "level": level, "n": int(v.notna().sum()),
                             "mean": v.mean(), "p5": v.quantile(0.05),
                             "p50": v.quantile(0.5), "p95": v.quantile(0.95)})
    summary = pd.DataFrame(rows, columns=["base", "controller", "metric", "n", "mean", "p5",
                                          "p50", "p95", "factor", "level"])
    p = out / "summary.csv"
    atomic_write(p, lambda tmp: summary.to_csv(tmp, index=False))
    paths["summary_csv"] = p
    # sensitivity: Spearman rank correlation of stopping distance with each numeric factor
    sens_rows = []
    fcols = [c for c in df.columns if c.startswith("f:")]
    from scipy.stats import spearmanr

    for (base, ctrl), g in ok.groupby(["base", "controller"], sort=False):
        for c in fcols:
            x = pd.to_numeric(g[c], errors="coerce")
            y = g["stop_distance"].astype(float)
            good = x.notna() & y.notna()
            rho = (float(spearmanr(x[good], y[good]).statistic)
                   if good.sum() > 2 and x[good].nunique() > 1 and y[good].nunique() > 1
                   else math.nan)
            sens_rows.append({"base": base, "controller": ctrl, "factor": c[2:],
                              "spearman_stop_distance": rho})
    sens = pd.DataFrame(sens_rows)
    p = out / "sensitivity.csv"
    atomic_write(p, lambda tmp: sens.to_csv(tmp, index=False))
    paths["sensitivity_csv"] = p
    failed = df[~df["status"].isin(["terminated", "truncated"])]
    md = [f"# Study {st.name}", "", st.description, "",
          f"{len(df)} runs: {len(st.bases)} bases × {max(1, len(st.controllers))} controllers"
          f" × {len(df) // max(1, len(st.bases) * max(1, len(st.controllers)))} settings"
          f" ({st.draws} draws, {st.sampling} sampling, seed {st.seed}); "
          f"{len(failed)} did not complete.", ""]
    for m in SUMMARY_METRICS:
        md += [f"### {m}: mean [p5, p50, p95]", "",
               "| base | controller | n | mean | p5 | p50 | p95 |", "|---|---|---|---|---|---|---|"]
        overall = summary[(summary["metric"] == m) & summary["factor"].isna()]
        for _, r in overall.iterrows():
            md.append(f"| {r['base']} | {r['controller']} | {r['n']} | {r['mean']:.4g} | "
                      f"{r['p5']:.4g} | {r['p50']:.4g} | {r['p95']:.4g} |")
        md.append("")
    levels = summary[(summary["metric"] == "stop_distance") & summary["factor"].notna()]
    if len(levels):
        md += ["### stop_distance per level of each grid factor: mean [p5, p95]", "",
               "| base | controller | factor | level | n | mean | p5 | p95 |",
               "|---|---|---|---|---|---|---|---|"]
        md += [f"| {r['base']} | {r['controller']} | {r['factor']} | {r['level']} | "
               f"{r['n']} | {r['mean']:.4g} | {r['p5']:.4g} | {r['p95']:.4g} |"
               for _, r in levels.iterrows()]
        md.append("")
    if len(sens):
        md += ["### Sensitivity of stopping distance (Spearman ρ)", "",
               "| base | controller | factor | ρ |", "|---|---|---|---|"]
        md += [f"| {r['base']} | {r['controller']} | {r['factor']} | "
               f"{r['spearman_stop_distance']:.3f} |" for _, r in sens.iterrows()]
        md.append("")
    if len(failed):
        md += ["### Runs that did not complete", ""]
        md += [f"- {r['name']}: {r['status']}: {r['reason']}"
               for _, r in failed.head(50).iterrows()]
        md.append("")
    p = out / "summary.md"
    atomic_write(p, lambda tmp: tmp.write_text("\n".join(md)))
    paths["summary_md"] = p
    # box plots per controller, one panel per base, for stopping distance and slip IAE
    for m, label in (("stop_distance", "stopping distance [m]"), ("iae", "slip IAE [s]"),
                     ("chatter", "command full-scale swings per second")):
        bases = list(dict.fromkeys(ok["base"]))
        if not bases:
            break
        fig, axes = plt.subplots(1, len(bases), figsize=(4.2 * len(bases), 3.6), squeeze=False,
                                 layout="constrained")
        for ax, b in zip(axes[0], bases, strict=True):
            g = ok[ok["base"] == b]
            ctrls = list(dict.fromkeys(g["controller"]))
            ax.boxplot([g[g["controller"] == c][m].astype(float).dropna() for c in ctrls],
                       tick_labels=ctrls, showfliers=True)
            ax.set_title(b, fontsize=9)
            ax.set_ylabel(label)
            ax.tick_params(axis="x", labelrotation=30, labelsize=8)
            ax.grid(axis="y", alpha=0.3)
        p = out / f"box_{m}.png"
        atomic_write(p, functools.partial(fig.savefig, dpi=110, format="png"))
        plt.close(fig)
        paths[f"box_{m}"] = p
    return paths


def study_out(st: StudyConfig) -> Path:
    """Where a study writes by default: ``abslab-out/study/NAME`` (:func:`default_out`)."""
    return default_out("study", st.name)


def run_study(study: StudyConfig | str | Path, out: str | Path | None = None, *,
              scheduler: str | None = None, workers: int | None = None,
              chunk: int | None = None, progress: bool = True,
              executor: ExecutorName | Executor = "dask",
              allow_python: bool = False) -> pd.DataFrame:
    """Run a study (a :class:`StudyConfig` or a study file) and write its results.

    The runs go to ``executor``: ``"dask"`` (a local Dask cluster, or ``scheduler``'s),
    ``"local"`` (a process pool, no Dask needed) or an
    :class:`~abslab.workflows.executors.Executor`.

    ``out`` (default ``studies/NAME``) gets ``rows/`` (the Parquet dataset, one part file per
    finished chunk), ``runs.parquet`` (this study's rows), ``summary.md``, ``summary.csv``,
    ``sensitivity.csv``, box plots and ``study.json``.  Running it again resumes: runs already
    in the dataset are not run again.  Returns this study's rows.  ``allow_python``: its
    bases and presets may name Python controllers (``kind = "python"``; refused otherwise).
    """
    st = load_study(study) if isinstance(study, str | Path) else study
    d = prepare_output_dir(out if out is not None else study_out(st))
    with output_lock(d, "study"), allow_python_code(allow_python):
        return _run_study_locked(st, d, scheduler=scheduler, workers=workers, chunk=chunk,
                                 progress=progress, executor=executor)


def _run_study_locked(st: StudyConfig, d: Path, *, scheduler: str | None, workers: int | None,
                      chunk: int | None, progress: bool,
                      executor: ExecutorName | Executor) -> pd.DataFrame:
    cfg = strict_json(st.model_dump(mode="json"), indent=2)
    # validate every run while the cluster starts (a bad study still fails before any run)
    with ThreadPoolExecutor(1) as pool:
        planned = pool.submit(contextvars.copy_context().run, expand, st)  # its permissions
        with Engine(scheduler, workers, executor=executor) as eng:
            runs = planned.result()
            # only a study whose runs all validate replaces study.json (a failing second
            # study overwrote the first's before it failed)
            atomic_write(d / "study.json", lambda tmp: tmp.write_text(cfg))
            eng.run(runs, own_subfolder(d, "rows"), chunk=chunk, progress=progress)
    df = read_dataset(d / "rows")
    keys = runs.keys
    df = df.set_index("key").loc[list(dict.fromkeys(keys))].reset_index()
    df = add_derived(df, runs)
    atomic_write(d / "runs.parquet", lambda tmp: df.to_parquet(tmp, index=False))
    summarise(df, st, d)
    return df

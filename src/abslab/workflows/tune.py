"""Equal-budget tuning, then a comparison on held-out tests.

Every controller's gains are tuned by Optuna with the same number of evaluations.

``abslab tune`` (or :func:`tune`):

1. For each controller, an Optuna study (seeded TPE, or CMA-ES) over the gains of
   :data:`SPACES`, starting from the controller's preset (its first trial), with exactly
   ``trials`` evaluations.  An evaluation runs the controller on every training test, on the
   quarter car with its hydraulic brake and :data:`REALISTIC_SENSORS` (or the valves,
   production sensing, the estimated reference and ``hardware = "production"``: the way a
   car runs them), through the distributed engine (:mod:`abslab.workflows.engine`),
   ``batch`` trials at a time.  A controller is a kind or a quarter-car preset
   (:func:`controller_space`).
2. The objective (lower is better), averaged over the training tests:

   J = w_distance · d / d_ideal + w_iae · IAE + w_lockup · t_lock + w_chatter · chatter
       + w_switch · switches / 100

   with d_ideal = the stopping distance at the road's peak friction throughout, with the
   plant's drag and rolling resistance (:func:`ideal_stop_distance`), t_lock the time with
   slip above 0.9 [s], chatter the command's full-scale swings per second and switches the
   valve state changes per second (on the valve modulator, ``actuator = "valves"``; 0 on a
   continuous brake).  A run that does not stop scores :data:`FAILED_SCORE`.  Defaults:
   w_distance 1, w_iae 0, w_lockup 1, w_chatter 0.01, w_switch 0.
3. The tuned gains are written as presets (``tuned.toml``, one table per controller, named
   ``<controller>_tuned``), and every tuned controller, beside its untuned preset, is run on
   the held-out tests (other surfaces and speeds, a μ-jump the training did not see) on
   perturbed cars (mass and road grip drawn per run), as a study; the table says which wins.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, Literal

import pandas as pd
from pydantic import Field, model_validator

from abslab.core.controllers.registry import tuning_spaces
from abslab.core.params import ParamModel, check_unique
from abslab.core.result import (
    atomic_write,
    default_out,
    output_lock,
    own_subfolder,
    prepare_output_dir,
    strict_json,
)
from abslab.core.sensors import SensorModel
from abslab.workflows.config import Scenario, scenario_from_dict, set_dotted
from abslab.workflows.engine import Engine, Run, run_key
from abslab.workflows.executors import Executor, ExecutorName
from abslab.workflows.standard import on_actuator, on_hardware
from abslab.workflows.study import (
    Factor,
    StudyConfig,
    add_derived,
    chatter,
    expand,
    study_size,
    summarise,
    torque_scale,
)
from abslab.workflows.yardsticks import ideal_stop

#: The score of a run that did not stop (failed, or truncated at t_max).
FAILED_SCORE = 10.0
#: Sensors of the tuning and held-out runs: a 48-tooth tone wheel read by edge timing (as
#: production ABS, docs/study.md), wheel-speed noise 0.3 rad/s (about 0.09 m/s at the rim),
#: vehicle-speed noise 0.05 m/s, one sample (0.5 ms) of delay.
REALISTIC_SENSORS = SensorModel(teeth=48, wheel_noise=0.3, vehicle_noise=0.05, delay=1)
#: Training tests: a high-μ and a low-μ stop, a wet one, and the high-to-low μ-jump.
DEFAULT_TRAIN = ("stop-100-dry-asphalt", "stop-20-compact-snow", "stop-100-mf-wet-tarmac",
                 "mujump-high-low")
#: Held-out tests: other surfaces and speeds, and the low-to-high μ-jump.
DEFAULT_HOLDOUT = ("stop-20-dry-asphalt", "stop-100-compact-snow", "stop-20-rough-ice",
                   "stop-20-mf-wet-tarmac", "mujump-low-high")

#: The gains each built-in kind is tuned over (each registry entry's ``tuning``, as at import;
#: :func:`~abslab.core.controllers.registry.tuning_spaces` is live).
SPACES: dict[str, dict[str, tuple[float, float, bool]]] = tuning_spaces()


class TuneConfig(ParamModel):
    """What ``abslab tune`` does (see the module docstring for each choice)."""

    error_prefix: ClassVar[str] = "tune"
    seed: int = Field(0, ge=0)
    controllers: list[str] = Field(default_factory=lambda: ["pid", "neurofuzzy", "smc",
                                                            "bang_bang"], min_length=1)
    trials: int = Field(40, ge=2, le=100_000, description="evaluations per controller")
    sampler: Literal["tpe", "cmaes"] = "tpe"
    batch: int = Field(8, ge=1, le=1000, description="trials evaluated at once")
    train: list[str] = Field(default_factory=lambda: list(DEFAULT_TRAIN), min_length=1)
    holdout: list[str] = Field(default_factory=lambda: list(DEFAULT_HOLDOUT), min_length=1)
    holdout_draws: int = Field(20, ge=1, le=100_000,
                               description="perturbed cars per held-out test")
    sensors: SensorModel = REALISTIC_SENSORS
    w_distance: float = Field(1.0, ge=0)
    w_iae: float = Field(0.0, ge=0)
    w_lockup: float = Field(1.0, ge=0)
    w_chatter: float = Field(0.01, ge=0)
    w_switch: float = Field(0.0, ge=0, description="weight of 100 valve changes per second")
    actuator: Literal["hydraulic", "valves"] = Field(
        "hydraulic", description="the brake of the tuning and held-out runs: the lagged "
                                 "hydraulic, or the valve modulator (torque commands through "
                                 "its valve driver)")
    hardware: Literal["ideal", "production"] = Field(
        "ideal", description="the hardware preset of the tuning and held-out runs "
                             "(abslab.workflows.standard.on_hardware): 'production' is the "
                             "valves with their response and the ECU's pressure estimate, "
                             "the 5 ms ECU period and the tyre's relaxation")

    @model_validator(mode="after")
    def _held_out_is_held_out(self) -> TuneConfig:
        # a name twice was tuned or held out twice; a held-out test that is also trained on
        # is no held-out test (its row in the held-out table would flatter the tuned gains)
        check_unique(self.controllers, lambda i: f"tune.controllers[{i}]")
        check_unique(self.train, lambda i: f"tune.train[{i}]")
        check_unique(self.holdout, lambda i: f"tune.holdout[{i}]")
        if self.hardware == "production" and self.actuator != "valves":
            raise ValueError(f"hardware = 'production': the brake is {self.actuator!r}; "
                             "production hardware is the valve modulator (actuator = "
                             "'valves')")
        both = [t for t in self.holdout if t in self.train]
        if both:
            raise ValueError(f"holdout = {both[0]!r}: also in tune.train; a held-out test "
                             "must be one the tuning did not see")
        return self


def ideal_stop_distance(sc: Scenario) -> float:
    """The ideal point mass's stopping distance [m], with the plant's drag and rolling resistance.

    :func:`abslab.workflows.yardsticks.ideal_stop` (each segment's μ*, by distance or by
    time, to the scenario's stop speed).
    """
    return ideal_stop(sc).distance


def score(row: dict[str, Any], ideal: float, cfg: TuneConfig, scale: float) -> float:
    """The objective J of one run (see the module docstring).

    ``scale`` is the brake's full scale (:func:`abslab.workflows.study.torque_scale`).
    """
    if row.get("status") != "terminated":
        return FAILED_SCORE
    iae = float(row["iae"])
    j = (cfg.w_distance * float(row["stop_distance"]) / ideal + cfg.w_iae * iae
         + cfg.w_lockup * float(row["lockup_time"])
         + cfg.w_chatter * chatter(float(row["command_tv_per_s"]), scale)
         + cfg.w_switch * float(row.get("switches_per_s", 0.0)) / 100.0)
    return j if math.isfinite(j) else FAILED_SCORE


def _standard_test(name: str, field: str) -> dict[str, Any]:
    """The standard test ``name`` (a copy); a :class:`ConfigError` naming ``field`` else."""
    from abslab.workflows.standard import standard_tests

    tests = standard_tests(None)
    if name not in tests:
        from abslab.errors import ConfigError

        raise ConfigError(f"tune.{field} = {name!r}: not a standard test; known: "
                          f"{', '.join(tests)}")
    return copy.deepcopy(tests[name])


def _test_dict(name: str, cfg: TuneConfig) -> dict[str, Any]:
    d = _standard_test(name, "train")
    d["sensors"] = cfg.sensors.model_dump()
    d["plant"] |= _actuator_fields(cfg)
    return d


def _actuator_fields(cfg: TuneConfig) -> dict[str, Any]:
    """The ``[plant]`` fields of the tuning brake."""
    from abslab.workflows.standard import VALVE_DRIVER

    if cfg.actuator == "valves":
        return copy.deepcopy(VALVE_DRIVER)
    return {"actuator": "hydraulic"}


def _controller_table(kind_or_preset: str, params: dict[str, float]) -> dict[str, Any]:
    from abslab.workflows.standard import PRESETS

    table = copy.deepcopy(PRESETS["quarter_car"][kind_or_preset])
    for f, v in params.items():
        set_dotted(table, f, v)
    return table


def controller_space(name: str) -> dict[str, tuple[float, float, bool]]:
    """What ``abslab tune`` searches for ``name``: a kind's space, or a quarter-car preset's.

    A preset is tuned over its kind's space, and a preset with the production layers
    (``production``) over theirs too (:data:`abslab.core.controllers.supervisor.TUNING`).
    """
    from abslab.core.controllers.supervisor import TUNING as LAYERS
    from abslab.errors import ConfigError
    from abslab.workflows.standard import PRESETS

    spaces = tuning_spaces()
    if name in spaces:
        return spaces[name]
    table = PRESETS["quarter_car"].get(name)
    if table is None or table.get("kind") not in spaces:
        presets = [p for p, t in PRESETS["quarter_car"].items() if t.get("kind") in spaces]
        raise ConfigError(f"tune.controllers: {name!r} has no tuning space; tunable: "
                          f"{', '.join(spaces)} and the presets {', '.join(presets)}")
    space = dict(spaces[table["kind"]])
    if table.get("production") is not None:
        space |= {f"production.{f}": r for f, r in LAYERS.items()}
    return space


def _preset_params(name: str, space: dict[str, tuple[float, float, bool]]) -> dict[str, float]:
    """The preset's values of the tuned gains (clipped into the space), Optuna's first trial."""
    from abslab.core.controllers.registry import CONTROLLERS
    from abslab.workflows.standard import PRESETS

    table = PRESETS["quarter_car"][name]
    ctrl = CONTROLLERS[table["kind"]].config.model_validate(table).model_dump()
    out = {}
    for f, (lo, hi, _) in space.items():
        v: Any = ctrl
        for p in f.split("."):
            v = v[p]
        out[f] = min(max(float(v), lo), hi)
    return out


def tune(cfg: TuneConfig | None = None, out: str | Path | None = None, *,
         scheduler: str | None = None, workers: int | None = None, progress: bool = True,
         say: Callable[[str], None] | None = print,
         executor: ExecutorName | Executor = "dask") -> dict[str, Any]:
    """Tune every controller with the same budget, then compare them on held-out tests.

    The runs go to ``executor`` (``"dask"``: a local Dask cluster, or ``scheduler``'s;
    ``"local"``: a process pool).  Writes ``tuned.toml``, ``trials.csv``, ``tuning.md`` and
    the held-out study (``holdout/``, with ``summary.md`` and box plots) into ``out``.
    Returns the tuned gains, the best training objectives and the held-out table.
    """
    import optuna  # noqa: F401  (without abslab[study]: refused before the folder is made)

    cfg = cfg or TuneConfig()
    say = say or (lambda _s: None)
    spaces = {c: controller_space(c) for c in cfg.controllers}
    if cfg.holdout:
        holdout_mass(cfg)  # refuse a mixed hold-out before the tuning runs
        check_holdout_size(cfg)  # and one too large (it was refused after the tuning)
    d = prepare_output_dir(default_out("tune") if out is None else out)
    with output_lock(d, "tune"):  # a second tune on this folder: refused, naming the holder
        return _tune_locked(d, cfg, spaces, scheduler=scheduler, workers=workers,
                            progress=progress, say=say, executor=executor)


def _tune_locked(d: Path, cfg: TuneConfig,
                 spaces: dict[str, dict[str, tuple[float, float, bool]]], *,
                 scheduler: str | None, workers: int | None, progress: bool,
                 say: Callable[[str], None], executor: ExecutorName | Executor
                 ) -> dict[str, Any]:
    import optuna

    train = [_test_dict(t, cfg) for t in cfg.train]
    train_sc = [scenario_from_dict(t) for t in train]
    ideal = [ideal_stop_distance(sc) for sc in train_sc]
    scale = [torque_scale(sc) for sc in train_sc]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    trials_log: list[dict[str, Any]] = []
    tuned: dict[str, dict[str, Any]] = {}
    best: dict[str, dict[str, float]] = {}
    t0 = time.perf_counter()
    with Engine(scheduler, workers, executor=executor) as eng:
        for ctrl in cfg.controllers:
            space = spaces[ctrl]
            sampler: Any = (optuna.samplers.TPESampler(seed=cfg.seed) if cfg.sampler == "tpe"
                            else optuna.samplers.CmaEsSampler(seed=cfg.seed))
            study = optuna.create_study(direction="minimize", sampler=sampler)
            study.enqueue_trial(_preset_params(ctrl, space))
            done = 0
            ran, first_error = False, ""
            while done < cfg.trials:
                n = min(cfg.batch, cfg.trials - done)
                trials = [study.ask() for _ in range(n)]
                runs: list[Run] = []
                per_trial: list[list[str]] = []
                for tr in trials:
                    params = {f: tr.suggest_float(f, lo, hi, log=log)
                              for f, (lo, hi, log) in space.items()}
                    keys = []
                    for test in train:
                        sd = copy.deepcopy(test)
                        sd["controller"] = _controller_table(ctrl, params)
                        # a kind that commands the valves gets the modulator, as in compare
                        sd = on_hardware(on_actuator(sd, sd["controller"], cfg.actuator),
                                         cfg.hardware)
                        sd["name"] = f"{sd['name']}/{ctrl}/trial{tr.number}"
                        sc = scenario_from_dict(sd)
                        runs.append(Run(sc, run_key(sc), {}))
                        keys.append(runs[-1].key)
                    per_trial.append(keys)
                rows = eng.run(runs, None, progress=False).rows
                by_key = {r["key"]: r for r in rows}
                ran = ran or any(r.get("status") != "error" for r in rows)
                if not ran and rows:
                    first_error = str(rows[0].get("reason", ""))
                for tr, keys in zip(trials, per_trial, strict=True):
                    # a repeated key (the same gains twice) ran once: its row serves both
                    js = [score(by_key[k], ideal[i], cfg, scale[i]) if k in by_key
                          else FAILED_SCORE for i, k in enumerate(keys)]
                    value = sum(js) / len(js)
                    study.tell(tr, value)
                    trials_log.append({"controller": ctrl, "trial": tr.number,
                                       "objective": value, **tr.params,
                                       **{f"J[{t}]": j for t, j in zip(cfg.train, js,
                                                                      strict=True)}})
                done += n
            if not ran:  # nothing was tuned: write no presets (they were written, then
                # the held-out table crashed on KeyError: 'stop_distance')
                from abslab.errors import ConfigError

                raise ConfigError(f"tune.controllers: {ctrl!r}: every run of its {cfg.trials} "
                                  f"trials errored, so nothing was tuned and nothing is "
                                  f"written; the first: {first_error}")
            first = study.trials[0].value
            best[ctrl] = {"preset": float(first if first is not None else math.nan),
                          "tuned": float(study.best_value)}
            tuned[f"{ctrl}_tuned"] = _controller_table(ctrl, dict(study.best_params))
            say(f"tuned {ctrl:<11} {cfg.trials} trials: objective {best[ctrl]['preset']:.4f} "
                f"(preset) -> {best[ctrl]['tuned']:.4f} ({time.perf_counter() - t0:.0f} s)")
        toml = _presets_toml(tuned, cfg)
        atomic_write(d / "tuned.toml", lambda tmp: tmp.write_text(toml))
        log = pd.DataFrame(trials_log)
        atomic_write(d / "trials.csv", lambda tmp: log.to_csv(tmp, index=False))
        # held out: every tuned controller beside its preset, on perturbed cars
        holdout = _holdout_study(cfg, d / "tuned.toml")
        hruns = expand(holdout)
        hdir = own_subfolder(d, "holdout")
        eng.run(hruns, own_subfolder(hdir, "rows"), progress=progress)
    from abslab.workflows.engine import read_dataset

    df = read_dataset(hdir / "rows")
    df = df.set_index("key").loc[list(dict.fromkeys(r.key for r in hruns))].reset_index()
    df = add_derived(df, hruns)
    ideal_h = {r.key: ideal_stop_distance(r.scenario) for r in hruns}
    df["J"] = [score({str(k): v for k, v in row.items()}, ideal_h[str(row["key"])], cfg,
                     float(row["torque_scale"])) for row in df.to_dict(orient="records")]
    df["d_over_ideal"] = df["stop_distance"] / df["key"].map(ideal_h)
    atomic_write(hdir / "runs.parquet", lambda tmp: df.to_parquet(tmp, index=False))
    summarise(df, holdout, hdir)
    table = _holdout_table(df)
    pairs = [(a, b) for a, b in (("neurofuzzy_tuned", "pid_tuned"), ("neurofuzzy", "pid"))
             if {a, b} <= set(df["controller"])]
    paired = pd.DataFrame([paired_difference(df, a, b) for a, b in pairs])
    md = _report(cfg, best, tuned, table, paired)
    atomic_write(d / "tuning.md", lambda tmp: tmp.write_text(md))
    summary = {"best": best, "tuned": tuned, "holdout": table.to_dict(orient="records"),
               "paired": paired.to_dict(orient="records")}
    text = strict_json(summary, indent=2)
    atomic_write(d / "tuning.json", lambda tmp: tmp.write_text(text))
    say(md)
    return summary


def _presets_toml(tuned: dict[str, dict[str, Any]], cfg: TuneConfig) -> str:
    lines = [f"# controller presets tuned by abslab tune (seed {cfg.seed}, {cfg.trials} "
             f"trials each, {cfg.sampler}); use with presets = \"tuned.toml\" in a study", ""]
    for name, table in tuned.items():
        lines += _table_lines(name, table)
    return "\n".join(lines) + "\n"


def _table_lines(name: str, table: dict[str, Any]) -> list[str]:
    flat = {k: v for k, v in table.items() if not isinstance(v, dict)}
    out = [f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in flat.items()] + [""]
    for k, v in table.items():
        if isinstance(v, dict):
            out += _table_lines(f"{name}.{k}", v)
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


#: The held-out cars' mass [kg] by plant kind: about ±20 % of the nominal (the quarter car's
#: 450 kg corner, the BMW 320i's 1,093 kg).
HOLDOUT_MASS = {"quarter_car": (380.0, 560.0), "vehicle": (875.0, 1312.0)}


def holdout_mass(cfg: TuneConfig) -> tuple[float, float]:
    """The mass range of the held-out cars: by the held-out tests' plant (one kind for all)."""
    kinds = {_standard_test(t, "holdout")["plant"].get("kind", "inteco") for t in cfg.holdout}
    if len(kinds) > 1:
        from abslab.errors import ConfigError

        raise ConfigError(f"tune.holdout = {list(cfg.holdout)!r}: mixes the plants "
                          f"{', '.join(sorted(kinds))}; hold out the car's tests and the "
                          "quarter car's in separate tunings (their masses differ)")
    return HOLDOUT_MASS.get(kinds.pop() if kinds else "quarter_car", HOLDOUT_MASS["quarter_car"])


def check_holdout_size(cfg: TuneConfig) -> int:
    """The held-out study's size, refused at once when too large (see below).

    Tests × controllers (tuned and preset) × draws, against ``study.max_runs``'s default.
    """
    from abslab.errors import ConfigError

    study = _holdout_study(cfg, Path("tuned.toml"))  # the presets file is read only later
    limit, n = study.max_runs, study_size(study)
    if n > limit:
        raise ConfigError(f"tune.holdout_draws = {cfg.holdout_draws:,}: the held-out study "
                          f"would be {n:,} runs ({len(cfg.holdout)} tests × "
                          f"{2 * len(cfg.controllers)} controllers × the draws), above the "
                          f"limit of {limit:,}")
    return n


def _holdout_study(cfg: TuneConfig, presets: Path) -> StudyConfig:
    bases = [t for t in cfg.holdout if _standard_test(t, "holdout")]
    low, high = holdout_mass(cfg)
    controllers = [c for ctrl in cfg.controllers for c in (ctrl, f"{ctrl}_tuned")]
    return StudyConfig(
        name="holdout", seed=cfg.seed + 1, draws=cfg.holdout_draws, sampling="lhs",
        description="tuned controllers beside their presets on held-out tests, perturbed cars",
        bases=bases, controllers=controllers, presets=str(presets),
        factors=[Factor(field="plant.overrides.m", dist="uniform", low=low, high=high),
                 Factor(field="road.mu_scale", dist="truncnormal", mean=1.0, std=0.1,
                        low=0.8, high=1.2),
                 ],
        hardware=cfg.hardware,
        fixed={"sensors": cfg.sensors.model_dump(),
               **{f"plant.{k}": v for k, v in _actuator_fields(cfg).items()}},
    )


def paired_difference(df: pd.DataFrame, a: str, b: str) -> dict[str, Any]:
    """Controller ``a`` against ``b`` on the same held-out cars (the draws are common).

    The relative stopping-distance difference (d_a − d_b)/d_b per test and car: its mean
    with a 95 % interval (normal approximation), and the share of cars on which ``a`` stops
    shorter.
    """
    key = ["base", "draw"]
    da = df[df["controller"] == a].set_index(key)["stop_distance"]
    db = df[df["controller"] == b].set_index(key)["stop_distance"]
    rel = ((da - db) / db).dropna()
    n = len(rel)
    half = 1.96 * float(rel.std(ddof=1)) / math.sqrt(n) if n > 1 else math.nan
    return {"a": a, "b": b, "cars": n, "mean_rel_diff": float(rel.mean()),
            "ci95_low": float(rel.mean()) - half, "ci95_high": float(rel.mean()) + half,
            "a_shorter_share": float((rel < 0).mean()) if n else math.nan}


def _holdout_table(df: pd.DataFrame) -> pd.DataFrame:
    g = df.groupby("controller", sort=False)
    table = pd.DataFrame({
        "runs": g.size(),
        "J_mean": g["J"].mean(),
        "d_over_ideal_mean": g["d_over_ideal"].mean(),
        "d_over_ideal_p95": g["d_over_ideal"].quantile(0.95),
        "lockup_time_mean": g["lockup_time"].mean(),
        "chatter_mean": g["chatter"].mean(),
        "not_stopped": g["status"].apply(lambda s: int((s != "terminated").sum())),
    }).reset_index()
    return table.sort_values("J_mean").reset_index(drop=True)


def _report(cfg: TuneConfig, best: dict[str, dict[str, float]],
            tuned: dict[str, dict[str, Any]], table: pd.DataFrame,
            paired: pd.DataFrame) -> str:
    brake = ("the valve modulator (torque commands through its valve driver)"
             if cfg.actuator == "valves" else "its hydraulic brake")
    sensing = (f"{cfg.sensors.preset} sensing" if cfg.sensors.preset
               else "noisy, delayed sensors")
    kinds = {_standard_test(t, "train")["plant"].get("kind") for t in cfg.train}
    plant = "the two-track car" if kinds == {"vehicle"} else (
        "the quarter car" if kinds == {"quarter_car"} else ", ".join(sorted(map(str, kinds))))
    if cfg.sensors.reference == "estimated":
        sensing += " and the estimated reference"
    if cfg.hardware == "production":
        brake += " on production hardware"
    lines = ["# Equal-budget tuning", "",
             f"{cfg.trials} evaluations per controller ({cfg.sampler}, seed {cfg.seed}), each "
             f"on {len(cfg.train)} training tests ({', '.join(cfg.train)}) on {plant} "
             f"with {brake} and {sensing} (objective weights: distance {cfg.w_distance}, "
             f"IAE {cfg.w_iae}, lock-up {cfg.w_lockup}, chatter {cfg.w_chatter}, valve "
             f"switching {cfg.w_switch}).", "",
             "| controller | objective, preset | objective, tuned |", "|---|---|---|"]
    lines += [f"| {c} | {b['preset']:.4f} | {b['tuned']:.4f} |" for c, b in best.items()]
    lines += ["", f"Held out: {', '.join(cfg.holdout)}, {cfg.holdout_draws} perturbed cars "
              "each (mass {:.0f}-{:.0f} kg, road grip ×0.8-1.2).".format(*holdout_mass(cfg)),
              "",
              "| controller | runs | J mean | d/d_ideal mean | d/d_ideal p95 | lock-up [s] | "
              "chatter [1/s] | not stopped |", "|---|---|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        lines.append(f"| {r['controller']} | {r['runs']} | {r['J_mean']:.4f} | "
                     f"{r['d_over_ideal_mean']:.4f} | {r['d_over_ideal_p95']:.4f} | "
                     f"{r['lockup_time_mean']:.4f} | {r['chatter_mean']:.2f} | "
                     f"{r['not_stopped']} |")
    if len(paired):
        lines += ["", "Paired on the same held-out cars, stopping distance of a relative to b:",
                  "", "| a | b | cars | mean (d_a − d_b)/d_b | 95 % interval | a shorter on |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {r['a']} | {r['b']} | {r['cars']} | {100 * r['mean_rel_diff']:+.2f} % | "
                  f"[{100 * r['ci95_low']:+.2f}, {100 * r['ci95_high']:+.2f}] % | "
                  f"{100 * r['a_shorter_share']:.0f} % of cars |" for _, r in paired.iterrows()]
    lines += ["", "Tuned gains (tuned.toml):", ""]
    lines += [f"- {n}: " + ", ".join(f"{k} = {v:.4g}" for k, v in _flat(t).items()
                                     if isinstance(v, float)) for n, t in tuned.items()]
    return "\n".join(lines) + "\n"


def _flat(t: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in t.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out

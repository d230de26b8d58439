"""The ``abslab`` command line: a thin layer over the Python API."""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import tomllib
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from abslab._interrupts import came_of_an_interrupt, lost_interrupts, say_interrupted
from abslab._version import __version__
from abslab.core.plants.registry import plant_kinds
from abslab.core.result import atomic_write, default_out, prepare_output_dir
from abslab.core.roads import SURFACE_SETS
from abslab.errors import AbslabError, ConfigError, WorkerLostError
from abslab.workflows.config import (
    controller_kinds,
    names_a_file,
    problems_in,
    scenario_from_dict,
    set_dotted,
)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        """Print ``abslab: error: MESSAGE`` (no usage block) and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _int_at_least(lo: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``lo``, else a one-line error naming the value."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= {lo}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"{v}: must be an integer >= {lo}")
        return v

    return parse


_nonnegative_int, _positive_int = _int_at_least(0), _int_at_least(1)


def _out_path(text: str) -> str:
    """An argparse type: an output path, never empty.

    ``--out ''`` wrote into the current folder, or to the default, without a word.
    """
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: empty; give a folder, or leave --out out "
                                          "for the default")
    return text


def _integer(text: str) -> int:
    """An argparse type: an integer whose range its config field checks.

    One place for the range: ``--trials 1`` passed ``>= 1`` here and was refused as
    ``tune.trials >= 2`` there.
    """
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer") from None


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _out_option(parser: argparse.ArgumentParser, command: str) -> None:
    """--out with the one default rule (:func:`abslab.core.result.default_out`)."""
    parser.add_argument("--out", type=_out_path, default=str(default_out(command)),
                        help=f"output directory (default {default_out(command)})")


def _allow_python_option(parser: argparse.ArgumentParser) -> None:
    """--allow-python: the files this command reads may name Python code to run."""
    parser.add_argument("--allow-python", action="store_true",
                        help="let the files read name a Python controller (kind = "
                             "\"python\", object = \"module:Class\"), whose module is then "
                             "imported and run; without it such a file is refused")


def _html_option(parser: argparse.ArgumentParser, page: str) -> None:
    """The --html flag of a command that writes ``page``."""
    parser.add_argument("--html", action="store_true",
                        help=f"also write {page}, an interactive report (needs abslab[html])")


def _check_html(args: argparse.Namespace) -> None:
    """With --html, fail before any run if Plotly is missing."""
    if getattr(args, "html", False):
        from abslab.reporting.html_report import plotly_go

        plotly_go()


def _say(msg: str) -> None:
    """One line on stderr, above a progress bar if one is drawn."""
    from tqdm import tqdm

    tqdm.write(msg, file=sys.stderr)
    sys.stderr.flush()


def _watch_compilation() -> Any:
    """Say on stderr when the command compiles the core, and for how long (any stderr)."""
    from abslab.core._jit import watch_compilation

    return watch_compilation(_say)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run one scenario, write its signals and manifest, print a summary."""
    _check_html(args)
    from abslab.core.metrics import braking_metrics, command_saturation
    from abslab.workflows.scenarios import configured_dict, run_scenario

    try:  # the controller's preset, sensing and brake as configure() and compare set them
        data = configured_dict(args.scenario, controller=args.controller,
                               sensing=args.sensing, actuator=args.actuator)
    except ConfigError as exc:  # said as the option: --controller 'x': ...
        text = str(exc)
        raise ConfigError(f"--controller {text.removeprefix('controller = ')}"
                          if text.startswith("controller = ") else text) from None
    for item in args.set or []:
        if "=" not in item:
            raise AbslabError(f"--set {item!r}: expected KEY=VALUE, e.g. sim.t_max=2.0")
        k, v = item.split("=", 1)
        try:
            set_dotted(data, k.strip(), _parse_value(v.strip()))
        except ConfigError as exc:
            raise ConfigError(f"--set {exc}") from None
    try:
        sc = scenario_from_dict(data)
    except ConfigError as exc:
        if not names_a_file(args.scenario):
            raise
        with_set = " with its --set values" if args.set else ""
        raise problems_in(f"scenario file {args.scenario}{with_set}", exc) from None
    out = Path(args.out) if args.out else default_out("simulate", sc.name)
    prepare_output_dir(out)  # an unusable --out fails before the run, not after it
    # the scenario line first: it says what is running while it runs
    print(f"scenario   {sc.name}  ({getattr(sc.controller, 'kind', '?')} on {sc.plant.kind}/"
          f"{sc.plant.params_name}, {sc.plant.actuator_name} actuator; up to "
          f"{sc.sim.n_samples:,} samples of {sc.sim.Ts * 1e3:g} ms)", flush=True)
    res = run_scenario(sc, seed=args.seed)
    paths = res.save(out, formats=tuple(args.format))
    m = braking_metrics(res)
    if res.status == "failed":
        print(f"outcome    FAILED at t = {res.t_end:.4f} s: {res.reason}")
        print(f"kept       {res.n_samples} samples before the failure")
    else:
        print(f"outcome    {res.status} at t = {res.t_end:.4f} s")
        print(f"stop time  {m['stop_time']:.4f} s" if res.terminated else
              f"stop time  not stopped (speed {res['v_car'][-1]:.3f} m/s at t_max)")
        print(f"distance   {res.stop_distance:.4f} m")
        print(f"slip error IAE {m['iae']:.5f} s   RMSE {m['rmse']:.5f}")
    sat = command_saturation(res)
    if sat > 0:  # a command clamped on every sample was reported as a normal run
        print(_saturation_line(res, sat))
    for p in paths:
        print(f"wrote      {p}")
    if args.plot and res.n_samples > 0:
        from abslab.reporting.plotting import plot_run

        fig = plot_run(res)
        png = out / "run.png"
        atomic_write(png, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
        print(f"wrote      {png}")
        if png in paths.removed:
            paths.removed.remove(png)
    if args.html and res.n_samples > 0:
        from abslab.reporting.html_report import run_report

        page = run_report(res, out / "run.html", files=list(paths))
        print(f"wrote      {page}")
        if page in paths.removed:
            paths.removed.remove(page)
    for p in paths.removed:
        print(f"removed    {p} (written there by an earlier run)")
    if res.status == "failed":
        print(f"abslab: error: the run failed: {res.reason}", file=sys.stderr)
        return 1
    return 0


def _controller_choices() -> list[str]:
    """``simulate --controller``: the kinds, then every plant's preset names (not ``none``)."""
    from abslab.workflows.standard import plant_presets

    names = list(controller_kinds())
    for plant in plant_kinds():
        names += [n for n in plant_presets(plant) if n not in names and n != "none"]
    return names


def _default_controllers() -> tuple[str, ...]:
    """``compare --controllers``' default: the ones compare runs (from its own constant)."""
    from abslab.workflows.compare import DEFAULT_CONTROLLERS

    return DEFAULT_CONTROLLERS


def _actuator_choices() -> list[str]:
    """``simulate --actuator``: the registered brakes."""
    from abslab.core.plants.actuators import ACTUATORS

    return list(ACTUATORS)


def _toml_lines(table: dict[str, Any], name: str) -> list[str]:
    """A table's scalars as TOML, then its sub-tables as ``[name.sub]`` (for --show)."""
    import json

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, float):
            return repr(v) if v == v and abs(v) != float("inf") else (
                "nan" if v != v else "inf" if v > 0 else "-inf")
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return str(v)

    lines = [f"[{name}]"]
    subs = []
    for k, v in table.items():
        if isinstance(v, dict):
            subs.append((k, v))
        elif v is not None:
            lines.append(f"{k} = {value(v)}")
    for k, v in subs:
        lines += ["", *_toml_lines(v, f"{name}.{k}")]
    return lines


def _saturation_line(res: Any, share: float) -> str:
    """What was clipped, to which bound, and whether that is expected (issue 32)."""
    import numpy as np

    lo, hi = res.command_range
    line = (f"saturated  {100 * share:.1f} % of samples: the command was clamped to the "
            f"plant's range [{lo:g}, {hi:g}]")
    if not res.has_traces:
        return line
    asked = [np.asarray(res[n]) for n in res.signals
             if n == "command" or n.startswith("command.")]
    below = float(np.mean([np.mean(a < lo) for a in asked])) if asked else 0.0
    above = float(np.mean([np.mean(a > hi) for a in asked])) if asked else 0.0
    parts = []
    if below > 0:
        parts.append(f"{100 * below:.1f} % below {lo:g}, a release, which a brake gives as "
                     "no torque (expected where the road or the reference changes abruptly "
                     "and the slip overshoots)")
    if above > 0:
        parts.append(f"{100 * above:.1f} % above {hi:g}, the brake's limit (the wheel got less "
                     "torque than the controller asked)")
    return (f"saturated  {100 * share:.1f} % of samples clamped to [{lo:g}, {hi:g}]: "
            + "; ".join(parts)) if parts else line


def cmd_scenarios(args: argparse.Namespace) -> int:
    """List the built-in scenarios, or print one as TOML."""
    from abslab.workflows.scenarios import builtin_names, builtin_toml, get_scenario

    if args.show:
        print(builtin_toml(args.show), end="")
        ctrl = get_scenario(args.show).controller.model_dump(mode="json")
        print("\n# the controller as it runs, every default filled in:")
        print("\n".join(f"# {line}" if line else "#" for line in _toml_lines(ctrl, "controller")))
        return 0
    for n in builtin_names():
        sc = get_scenario(n)
        print(f"{n:<20} {sc.description}")
    from abslab.workflows.standard import standard_tests

    for surfaces in SURFACE_SETS:
        print(f"\nstandard braking tests, {surfaces} surfaces (quarter car; run with 'abslab "
              f"compare --surfaces {surfaces}'):")
        for n, t in standard_tests(surfaces).items():
            print(f"  {n:<34} {t['description']}")
    print("\nthe car's tests (the two-track vehicle; run with 'abslab compare --plant "
          "vehicle'):")
    for n, t in standard_tests("car").items():
        print(f"  {n:<34} {t['description']}")
    return 0


def cmd_friction(args: argparse.Namespace) -> int:
    """Plot friction curves of named surfaces and their peaks to a PNG."""
    from abslab.core.roads import SURFACES, get_surface
    from abslab.reporting.plotting import plot_friction

    names = args.surfaces or ["rig", "rough-ice", "compact-snow", "dry-asphalt",
                              "burckhardt-dry-asphalt", "burckhardt-snow"]
    if args.list:
        for n, s in SURFACES.items():
            try:
                ls_, ms_ = s.curve.peak
                pk = f"λ*={ls_:.4f} μ*={ms_:.4f}"
            except ValueError:
                pk = "no interior peak"
            print(f"{n:<28} {type(s.curve).__name__:<13} {pk:<24} {s.source}")
        return 0
    for n in names:
        get_surface(n)
    out = Path(args.out)
    if out.is_dir() or not out.suffix:  # a folder: the file goes inside it
        out = prepare_output_dir(out) / "friction.png"
    elif out.suffix.lower() != ".png":
        raise AbslabError(f"--out = {args.out!r}: must be a folder or a .png file")
    else:
        prepare_output_dir(out.parent)
    fig = plot_friction(names)
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    print(f"wrote {out}")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Run the paper's study and write figures, metrics and report."""
    from abslab.workflows.reproduce import reproduce

    reproduce(args.out, large_error=not args.no_large_error, html=args.html)
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Run the controllers × standard-tests matrix and write tables and plots."""
    _check_html(args)
    from abslab.workflows.compare import compare

    df = compare(args.out, plant=args.plant, tests=args.tests, controllers=args.controllers,
                 workers=args.workers, progress=not args.no_progress, executor=args.executor,
                 surfaces=args.surfaces, sensing=args.sensing, actuator=args.actuator,
                 hardware=args.hardware)
    print((Path(args.out) / "table.md").read_text().split("### Slip RMSE")[0])
    print(f"{len(df)} cells; wrote table.csv, table.md and plots to {args.out}/")
    if args.html:
        from abslab.reporting.html_report import compare_report

        print(f"wrote {compare_report(df, Path(args.out), plant=args.plant)}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export a scenario's controller, or a saved run's trained network, to a file format."""
    from abslab.interop.export import export

    out = args.out or str(default_out("export", Path(args.source).stem))
    ranges: dict[str, tuple[float, float]] = {}
    for item in args.range or []:
        name, sep, pair = item.partition("=")
        lo, comma, hi = pair.partition(",")
        if not sep or not comma:
            raise ConfigError(f"--range {item!r}: must be NAME=LO,HI, e.g. de=-800,800")
        try:
            ranges[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError(f"--range {item!r}: LO and HI must be numbers") from None
    for path in export(args.source, args.format, out, ranges=ranges, wheel=args.wheel):
        print(f"wrote {path}")
    return 0


def _executor_option(s: argparse.ArgumentParser, default: str) -> None:
    from abslab.workflows.executors import EXECUTORS

    s.add_argument("--executor", choices=EXECUTORS, default=default,
                   help="where the runs execute: a local process pool, or a Dask cluster "
                        f"(abslab[study]) (default {default})")


def _needs_study_extra(args: argparse.Namespace, *, optuna: bool = False) -> None:
    import importlib.util

    needs = (["distributed"] if args.executor == "dask" else []) + (["optuna"] if optuna else [])
    missing = [m for m in needs if importlib.util.find_spec(m) is None]
    if missing:
        raise AbslabError(f"this command needs {' and '.join(missing)}: pip install "
                          "'abslab[study]'")


#: Environment variable: the draws of every ``abslab study`` (a reduced run), as ``--draws``.
STUDY_DRAWS_ENV = "ABSLAB_STUDY_DRAWS"


def _env_draws() -> int | None:
    raw = os.environ.get(STUDY_DRAWS_ENV)
    if raw is None or raw == "":
        return None
    if not raw.isdigit() or int(raw) < 1:
        raise ConfigError(f"{STUDY_DRAWS_ENV} = {raw!r}: must be an integer >= 1")
    return int(raw)


def cmd_study(args: argparse.Namespace) -> int:
    """Run a study file on the distributed engine and write its dataset and summaries."""
    _needs_study_extra(args)
    _check_html(args)
    from abslab.workflows.study import load_study, run_study, study_from_dict

    st = load_study(args.study)
    if args.sensing:
        st = study_from_dict(st.model_dump() | {"sensing": args.sensing})
    draws = args.draws if args.draws is not None else _env_draws()
    if draws is not None and draws != st.draws:
        # validated as the study's own field (its range in one place): `study.draws = 0: ...`
        st = study_from_dict(st.model_dump() | {"draws": draws})
        print(f"study {st.name}: {draws:,} draw{'s' if draws != 1 else ''} instead of the "
              "file's (a reduced run)", file=sys.stderr)
    out = Path(args.out) if args.out else default_out("study", st.name)
    df = run_study(st, out, scheduler=args.scheduler, workers=args.workers, chunk=args.chunk,
                   progress=not args.no_progress, executor=args.executor)
    bad = int((~df["status"].isin(["terminated", "truncated"])).sum())
    print((out / "summary.md").read_text().split("### lockup_time")[0])
    print(f"{len(df)} runs ({bad} did not complete); wrote rows/, runs.parquet, summary.md, "
          f"summary.csv, sensitivity.csv and box plots to {out}/")
    if args.html:
        from abslab.reporting.html_report import study_report

        print(f"wrote {study_report(df, out, name=st.name, config=st.model_dump(mode='json'))}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """Tune every controller with the same budget, then compare them on held-out tests."""
    _needs_study_extra(args, optuna=True)
    from abslab.workflows.tune import TuneConfig, tune

    fields: dict[str, Any] = {"seed": args.seed, "trials": args.trials,
                              "sampler": args.sampler, "holdout_draws": args.holdout_draws}
    if args.controllers:
        fields["controllers"] = args.controllers
    if args.train:
        fields["train"] = args.train
    if args.holdout:
        fields["holdout"] = args.holdout
    if args.sensing or args.reference:
        from abslab.core.sensors import SensorModel
        from abslab.workflows.tune import REALISTIC_SENSORS

        sensors: dict[str, Any] = ({"preset": args.sensing} if args.sensing
                                   else REALISTIC_SENSORS.model_dump())
        if args.reference:
            sensors["reference"] = args.reference
        fields["sensors"] = SensorModel(**sensors)
    if args.actuator:
        fields["actuator"] = args.actuator
    if args.hardware:
        fields["hardware"] = args.hardware
    if args.w_switch is not None:
        fields["w_switch"] = args.w_switch
    tune(TuneConfig(**fields), args.out, scheduler=args.scheduler, workers=args.workers,
         progress=not args.no_progress, executor=args.executor)
    print(f"wrote tuned.toml, trials.csv, tuning.md and holdout/ to {args.out}/")
    return 0


def _sensing_option(s: argparse.ArgumentParser, default: str) -> None:
    from abslab.core.sensors import SENSING_PRESETS

    s.add_argument("--sensing", choices=list(SENSING_PRESETS), default=None,
                   help="sensing preset: ideal (the paper's), realistic (tone wheel, noise, "
                        "delay, a ground-speed sensor) or production (what a car has: no "
                        "ground-speed sensor, an accelerometer, the fused reference speed; "
                        f"docs/production.md); default: {default}")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``abslab`` command."""
    p = _Parser(
        prog="abslab",
        description="Wheel-slip (ABS) control: the Inteco rig, the paper's neuro-fuzzy "
                    "controller with sliding-mode learning, and classical baselines.",
    )
    p.add_argument("--version", action="version", version=f"abslab {__version__}")
    p.add_argument("--debug", action="store_true",
                   help="on an error, show the Python traceback instead of one line")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           parser_class=_Parser)

    s = sub.add_parser("simulate", help="run one scenario and write its signals",
                       description="Run a built-in scenario or a scenario TOML file; write the "
                                   "signals (Parquet, CSV) and a manifest; print a summary.")
    s.add_argument("scenario", help="built-in scenario or standard test (see 'abslab "
                                    "scenarios'), or a path to a .toml")
    s.add_argument("--controller", choices=_controller_choices(),
                   help="replace the scenario's controller by this kind, or this preset, "
                        "with the plant's preset gains (constant: full brake, the 'no ABS' "
                        "reference; nf_smooth, nf_gradient, ...: the presets of abslab "
                        "compare)")
    _sensing_option(s, "the scenario's own")
    s.add_argument("--actuator", choices=_actuator_choices(),
                   help="the brake: hydraulic, torque, or valves (torque commands through "
                        "the valve driver); a controller that needs the valve modulator "
                        "(rule_based, five_phase) gets it whatever is given, as in compare")
    s.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario field, e.g. --set sim.t_max=2 "
                        "--set controller.kp=2 (repeatable; TOML values)")
    s.add_argument("--seed", type=_nonnegative_int, default=None,
                   help="override the scenario's seed (an integer >= 0)")
    s.add_argument("--out", type=_out_path,
                   help=f"output directory (default {default_out('simulate')}/"
                                 "SCENARIO_NAME); files an earlier run wrote there are "
                                 "replaced or removed")
    s.add_argument("--format", nargs="+", choices=["parquet", "csv"],
                   default=["parquet", "csv"], help="signal file formats (default both)")
    s.add_argument("--plot", action="store_true", help="also write run.png")
    _allow_python_option(s)
    _html_option(s, "run.html")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("scenarios", help="list the built-in scenarios",
                       description="List the built-in scenarios, or print one as TOML to "
                                   "start your own from.")
    s.add_argument("--show", metavar="NAME", help="print this scenario's TOML")
    s.set_defaults(func=cmd_scenarios)

    s = sub.add_parser("friction", help="plot friction curves and their peaks",
                       description="Plot μ(λ) of named surfaces with their peaks to a PNG.")
    s.add_argument("surfaces", nargs="*", help="surface names (default: a representative set)")
    s.add_argument("--out", type=_out_path, default="friction.png",
                   help="PNG file, or a folder to write friction.png into (default "
                        "friction.png)")
    s.add_argument("--list", action="store_true", help="list all surfaces, peaks and sources")
    s.set_defaults(func=cmd_friction)

    s = sub.add_parser("compare", help="controllers × standard braking tests matrix",
                       description="Run every controller on every standard braking test "
                                   "(straight stops from 20 m/s and 100 km/h on each surface, "
                                   "μ-jumps), on all cores, and write table.csv, table.md and "
                                   "plots. Finished cells are kept in the Parquet store cells/: an "
                                   "interrupted run resumes where it stopped.")
    s.add_argument("--plant", choices=plant_kinds(), default="quarter_car",
                   help="plant to run the tests on (default quarter_car)")
    s.add_argument("--tests", nargs="+", metavar="TEST",
                   help="tests to run (default all; see 'abslab scenarios')")
    s.add_argument("--controllers", nargs="+", metavar="NAME",
                   help=f"controllers (default: {' '.join(_default_controllers())})")
    s.add_argument("--workers", type=_positive_int, default=None,
                   help="worker processes, >= 1 (default: all cores)")
    _out_option(s, "compare")
    s.add_argument("--surfaces", choices=[*SURFACE_SETS, "both", "car"], default=None,
                   help="the surface set of the default tests: the paper's flat-topped "
                        "curves, the realistic set (measured Burckhardt and sharp-peaked "
                        "curves), or both (default paper; with --plant vehicle the car's "
                        "own tests, 'car')")
    _sensing_option(s, "ideal, the tests' own")
    s.add_argument("--actuator", choices=["hydraulic", "torque", "valves"], default=None,
                   help="the brake of every cell: the lagged hydraulic (brake-by-wire), the "
                        "ideal torque, or the valve modulator of production ABS (torque "
                        "commands through its valve driver); default: the tests' own "
                        "(hydraulic). The rule-based ABS always runs on the valves")
    s.add_argument("--hardware", choices=["ideal", "production"], default=None,
                   help="ideal (the paper's: instant valves, the controller every sample, "
                        "no tyre lag) or production: solenoid valves that take 2-2.5 ms, the "
                        "ECU's pressure estimate, a 5 ms ECU period, tyre relaxation "
                        "(docs/production.md; implies --actuator valves); default ideal")
    _executor_option(s, "local")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    _html_option(s, "compare.html")
    s.set_defaults(func=cmd_compare)

    s = sub.add_parser("study", help="a Monte-Carlo or grid study on the distributed engine",
                       description="Run a study file (bases x controllers x factors, see "
                                   "docs/study.md) on Dask: a LocalCluster on this machine, "
                                   "or --scheduler. Finished runs are kept in a Parquet "
                                   "dataset; running it again resumes.")
    s.add_argument("study", help="study TOML file")
    _sensing_option(s, "the study file's")
    s.add_argument("--out", type=_out_path,
                   help=f"output directory (default {default_out('study')}/NAME)")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="use this Dask scheduler (tcp://host:8786) instead of a local cluster")
    _executor_option(s, "dask")
    s.add_argument("--workers", type=_positive_int, default=None,
                   help="local cluster worker processes, >= 1 (default: all cores)")
    s.add_argument("--chunk", type=_positive_int, default=None,
                   help="runs per task (default: automatic)")
    s.add_argument("--draws", type=_integer, default=None,
                   help="run this many draws instead of the file's, for a quick look "
                        f"(default: ${STUDY_DRAWS_ENV} if set)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    _html_option(s, "report.html")
    _allow_python_option(s)
    s.set_defaults(func=cmd_study)

    s = sub.add_parser("tune", help="equal-budget tuning of every controller, then held out",
                       description="Tune each controller's gains with Optuna, the same number "
                                   "of evaluations each, on training tests (quarter car, "
                                   "hydraulic brake, noisy sensors); write tuned.toml; compare "
                                   "tuned and preset controllers on held-out tests with "
                                   "perturbed cars (docs/study.md).")
    _out_option(s, "tune")
    s.add_argument("--controllers", nargs="+", metavar="NAME",
                   help="controllers to tune (default: pid neurofuzzy smc bang_bang)")
    s.add_argument("--trials", type=_integer, default=40,
                   help="evaluations per controller (default 40)")
    s.add_argument("--sampler", choices=["tpe", "cmaes"], default="tpe")
    s.add_argument("--seed", type=_integer, default=0)
    s.add_argument("--train", nargs="+", metavar="TEST", help="training tests")
    s.add_argument("--holdout", nargs="+", metavar="TEST", help="held-out tests")
    _sensing_option(s, "realistic: tone wheel, noise, delay, a ground-speed sensor")
    s.add_argument("--actuator", choices=["hydraulic", "valves"], default=None,
                   help="the brake: the lagged hydraulic (default) or the valve modulator")
    s.add_argument("--w-switch", type=float, default=None, metavar="W",
                   help="objective weight of 100 valve changes per second (default 0)")
    s.add_argument("--reference", choices=["oracle", "estimated"], default=None,
                   help="the controllers' slip reference: the road's (oracle, default) or "
                        "the peak-slip estimator's")
    s.add_argument("--hardware", choices=["ideal", "production"], default=None,
                   help="hardware preset: production is the valves with their response, the "
                        "5 ms ECU and tyre relaxation (needs --actuator valves; default "
                        "ideal)")
    s.add_argument("--holdout-draws", type=_integer, default=20,
                   help="perturbed cars per held-out test (default 20)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="use this Dask scheduler")
    _executor_option(s, "dask")
    s.add_argument("--workers", type=_positive_int, default=None,
                   help="local cluster worker processes (default: all cores)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_tune)

    from abslab.interop.export import EXPORTERS

    s = sub.add_parser("export", help=f"the controller as {', '.join(EXPORTERS)}",
                       description="Export the controller of a scenario (as configured) or of "
                                   "a saved run's folder (the network as trained at its end) "
                                   "to one of the formats below. See docs/export-*.md.")
    s.add_argument("source", help="built-in scenario, scenario .toml, or a folder written by "
                                  "'abslab simulate'")
    s.add_argument("--format", required=True, choices=list(EXPORTERS),
                   help="; ".join(f"{e.name}: {e.description}" for e in EXPORTERS.values()))
    s.add_argument("--out", type=_out_path,
                   help=f"output directory (default {default_out('export')}/SOURCE)")
    s.add_argument("--range", action="append", metavar="NAME=LO,HI",
                   help="fll/fis: an input's range (e or de, repeatable; default its physical "
                        "range: e in [-1, 1], |de| <= 2/(derivative_tf + Ts))")
    s.add_argument("--wheel", choices=["fl", "fr", "rl", "rr"],
                   help="a car's saved run: the wheel whose trained network is exported "
                        "(each wheel trains its own)")
    _allow_python_option(s)
    s.set_defaults(func=cmd_export)

    s = sub.add_parser("reproduce", help="reproduce the paper's simulation study",
                       description="Run PID alone and the neuro-fuzzy scheme on the paper "
                                   "scenario (and from a large initial slip error) on the rig, "
                                   "and the same study on the quarter car; write "
                                   "fig3_slip.png, fig4_control.png, fig5_phase.png, "
                                   "fig6_quarter_car_slip.png, fig7_network.png, every run's "
                                   "signals, metrics.json and report.md, and print each of "
                                   "the paper's claims with the number that tests it.")
    _out_option(s, "reproduce")
    s.add_argument("--no-large-error", action="store_true",
                   help="skip the large-initial-error variant")
    _html_option(s, "report.html")
    s.set_defaults(func=cmd_reproduce)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``abslab`` console script.

    Exit codes: 0 success, 1 a run that failed (or an internal error), 2 bad input (invalid
    scenario, option or output path), 130 interrupted.  Every error is one line on stderr;
    ``--debug`` shows the traceback instead.
    """
    with lost_interrupts() as lost:
        try:
            args = build_parser().parse_args(argv)  # imports the exporters' modules
            if lost:
                raise KeyboardInterrupt
        except BaseException as exc:  # argparse's SystemExit goes on
            if not came_of_an_interrupt(exc):
                raise
            return say_interrupted()
        return _run(args, lost)


def _run(args: argparse.Namespace, lost: list[BaseException]) -> int:
    """The command of ``args``, its errors in one line; ``lost``: dropped Ctrl-Cs."""
    previous = warnings.showwarning
    if not args.debug:  # one line per warning, no internal path or source line
        warnings.showwarning = _one_line_warning
    try:
        from abslab.core.controllers.user import allow_python

        with _watch_compilation(), allow_python(getattr(args, "allow_python", False)):
            code = int(args.func(args))  # a cold compile is never silent; code only if asked
        if lost:
            raise KeyboardInterrupt
        return code
    except KeyboardInterrupt as exc:
        return say_interrupted(str(exc))
    except BrokenPipeError:  # `abslab ... | head`: the reader left; end quietly, as cat does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the exit's flush does not fail again
        return 141  # 128 + SIGPIPE, what a shell reports for a pipe's writer
    except Exception as exc:
        if args.debug:
            raise
        if lost or came_of_an_interrupt(exc):  # a Ctrl-C dropped by a callback, or turned
            return say_interrupted()  # into another error on its way
        print(f"abslab: error: {_one_line(exc, out=getattr(args, 'out', None))}",
              file=sys.stderr)
        if isinstance(exc, WorkerLostError):
            return 1
        return 2 if isinstance(exc, AbslabError | ValueError | OSError) else 1
    finally:
        warnings.showwarning = previous


def _one_line_warning(message: Warning | str, category: type[Warning], filename: str,
                      lineno: int, file: Any = None, line: str | None = None) -> None:
    """A warning as ``abslab: warning: ...`` on one line, no internal path or source line.

    Compare's torn part file was two lines of Python's warning format with a path.
    """
    text = " ".join(str(message).split())
    print(f"abslab: warning: {text}", file=file if file is not None else sys.stderr)


def _one_line(exc: BaseException, out: str | None = None) -> str:
    """The error as one line.

    An OS error names its path, and the option ``--out`` when the path is that folder or
    one above it (``afile: exists and is not a directory`` named no option); a
    multi-problem config error is joined with '; '; an unexpected one names its type and
    points to --debug.
    """
    if isinstance(exc, OSError) and exc.filename is not None:
        msg = f"{exc.filename}: {exc.strerror or exc}"
        if out and _is_at_or_above(Path(str(exc.filename)), Path(out)):
            msg = (f"--out = {out!r}: {exc.strerror or exc}" if Path(str(exc.filename))
                   == Path(out) else f"--out = {out!r}: {msg}")
    elif isinstance(exc, AbslabError | ValueError):
        msg = str(exc)
    else:
        msg = f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)"
    lines = [line.strip() for line in msg.splitlines() if line.strip()]
    # a header ("invalid study:") runs on into its first problem, the rest are '; '-joined
    text = lines[0] if lines else ""
    for prev, ln in itertools.pairwise(lines):
        text += (" " if prev.endswith(":") else "; ") + ln
    return text


def _is_at_or_above(path: Path, target: Path) -> bool:
    """Whether ``path`` is ``target`` or one of the folders above it (as given, unresolved)."""
    return path == target or path in target.parents


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Speed and memory of abslab's closed loop (not part of the test run).

Run from a fresh install with the benchmark extra:

    pip install -e ".[bench]" && python benchmarks/bench_closed_loop.py

Prints a table and writes benchmarks/results/bench_<date>.json.  The machines this runs on are
shared and noisy: every timing is the median of repeats, and comparisons are ratios measured
in the same run.  Sections (each can be picked with --only NAME):

- c:         abslab's closed loop against a plain C implementation of the same step
             (benchmarks/c_reference/paper_loop.c, compiled here with ``cc -O2``):
             neuro-fuzzy with learning, 1 RK4 step per sample, metrics-only, with full
             traces, and one ``run_scenario`` end to end, each as a ratio to C;
- loop:      closed-loop control steps per second on one core, neuro-fuzzy with learning and
             PID, at 1 RK4 step per sample and at the default 4, traced and metrics-only;
- batch:     batch throughput on all cores and its speed-up over one core;
- nojit:     the same run uncompiled (NUMBA_DISABLE_JIT=1), as the ratio compilation buys;
- simpful:   per-sample cost of the 3x3 TS network in simpful beside ours;
- step:      latency of one Python-level controller.step() call (median, 99th percentile);
- reproduce: cold (empty compile cache) and warm wall time of `abslab reproduce`;
- python:    cost per sample of a controller stepped from Python (the compiled PID called
             from Python, a user's plain-Python PI named as kind = "python") and of the
             same PI as a jitted step function (JitController) over the compiled loop.
- memory:    peak RSS of a 10,000-run metrics-only batch.
- hardware:  a sample of the production quarter car (valves, production sensing, the
             estimated reference; PID through the valve driver and the rule-based ABS;
             100 km/h on peaked ice) on
             today's ideal hardware against the production hardware preset (solenoid
             response, the ECU's pressure estimate, a 5 ms ECU period, tyre relaxation), and
             against the same preset at a 0.5 ms ECU period (what the period saves).
- vehicle:   the two-track car: a sample against a quarter-car sample with the same
             controller (PID, metrics-only, on every wheel), and the same open-loop stop
             against the CommonRoad multi-body model integrated by SciPy (LSODA at the
             tolerance of the validation, and RK45 held to abslab's RK4 step); needs
             ``commonroad-vehicle-models`` (the test extra).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from abslab.core.controllers import Measurement
from abslab.core.loop import simulate
from abslab.core.roads import RoadProfile
from abslab.workflows.config import Scenario, set_dotted
from abslab.workflows.scenarios import build_controller, build_plant, builtin_dict, get_scenario

HERE = Path(__file__).resolve().parent
LONG_ROAD = RoadProfile.constant("rough-ice")  # one surface, so one run lasts ~20,000 samples


def median_time(fn: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _timed_loop() -> tuple[Any, list[float]]:
    """Put a clock around the compiled loop (the same compiled function) inside simulate()."""
    sim_mod = importlib.import_module("abslab.core.loop")
    compiled_loop = sim_mod.run_loop
    loop_times: list[float] = []

    def timed_loop(*a: Any) -> Any:
        t0 = time.perf_counter()
        r = compiled_loop(*a)
        loop_times.append(time.perf_counter() - t0)
        return r

    sim_mod.run_loop = timed_loop
    return compiled_loop, loop_times


def bench_loop(repeats: int) -> dict[str, Any]:
    """Steps/s of whole simulate() calls, and of the compiled loop alone inside them."""
    sim_mod = importlib.import_module("abslab.core.loop")
    compiled_loop, loop_times = _timed_loop()
    out: dict[str, Any] = {}
    try:
        for name, label in (("paper", "neurofuzzy"), ("paper-pid", "pid")):
            sc = get_scenario(name)
            plant, ctrl = build_plant(sc), build_controller(sc)
            for sub in (1, sc.sim.substeps):
                for trace in (True, False):
                    def run(p: Any = plant, c: Any = ctrl, k: int = sub,
                            tr: bool = trace) -> Any:
                        return simulate(p, LONG_ROAD, c, speed=30.0, t_max=20.0, substeps=k,
                                        trace=tr)
                    simulate(plant, LONG_ROAD, ctrl, speed=30.0, t_max=0.05, substeps=sub,
                             trace=trace)  # warm
                    n = run().n_samples
                    loop_times.clear()
                    dt = median_time(run, repeats)
                    lt = statistics.median(loop_times)
                    key = f"{label}_substeps{sub}{'' if trace else '_metrics'}"
                    out[key] = {
                        "samples": n, "seconds": dt, "steps_per_s": n / dt,
                        "loop_seconds": lt, "loop_steps_per_s": n / lt,
                        "loop_steps_per_s_best": n / min(loop_times),
                    }
    finally:
        sim_mod.run_loop = compiled_loop
    return out


def _long_paper_scenario() -> Scenario:
    """The paper's scenario on one surface from 30 m/s, 1 RK4 step (the C benchmark's run)."""
    d = builtin_dict("paper")
    set_dotted(d, "road.segments", [{"surface": "rough-ice", "start": 0.0}])
    set_dotted(d, "initial.speed", 30.0)
    set_dotted(d, "sim.t_max", 20.0)
    set_dotted(d, "sim.substeps", 1)
    return Scenario.model_validate(d)


def bench_c(repeats: int) -> dict[str, Any]:
    """Compare abslab with the plain C loop of the same step, as ratios from one run."""
    from abslab.core.metrics import braking_metrics
    from abslab.workflows.scenarios import run_scenario

    cc = os.environ.get("CC", "cc")
    src = HERE / "c_reference" / "paper_loop.c"
    curve = LONG_ROAD.surfaces[0].curve
    lam_star = curve.peak[0]
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "paper_loop"
        subprocess.run([cc, "-std=c99", "-O2", "-o", str(exe), str(src), "-lm"], check=True)
        args = [str(exe), "30", "20", repr(lam_star), str(repeats),
                *(repr(float(getattr(curve, f))) for f in ("B", "C", "D", "E"))]
        fields = subprocess.run(args, check=True, capture_output=True,
                                text=True).stdout.split()
    n_c, t_c, dist_c = int(fields[0]), float(fields[1]), float(fields[2])
    best_c, median_c = float(fields[4]), float(fields[5])
    c_rate = n_c / median_c

    sc = _long_paper_scenario()
    plant, ctrl = build_plant(sc), build_controller(sc)
    compiled_loop, loop_times = _timed_loop()
    sim_mod = importlib.import_module("abslab.core.loop")
    out: dict[str, Any] = {"c": {"samples": n_c, "t_end": t_c, "distance": dist_c,
                                 "best_seconds": best_c, "median_seconds": median_c,
                                 "steps_per_s": c_rate, "compiler": f"{cc} -O2"}}
    try:
        for trace in (False, True):
            def run(tr: bool = trace) -> Any:
                return simulate(plant, LONG_ROAD, ctrl, speed=30.0, t_max=20.0, substeps=1,
                                trace=tr)
            res = run()
            loop_times.clear()
            median_time(run, repeats)
            lt = statistics.median(loop_times)
            key = "metrics_only" if not trace else "full_traces"
            out[key] = {"samples": res.n_samples, "loop_steps_per_s": res.n_samples / lt,
                        "ratio_to_c": (res.n_samples / lt) / c_rate,
                        "t_end": res.t_end, "distance": res.stop_distance}
        # one whole run_scenario call: build, loop, result assembly and metrics
        def end_to_end() -> Any:
            r = run_scenario(sc)
            braking_metrics(r)
            return r
        res = end_to_end()
        dt = median_time(end_to_end, repeats)
        out["run_scenario"] = {"samples": res.n_samples, "steps_per_s": res.n_samples / dt,
                               "ratio_to_c": (res.n_samples / dt) / c_rate}
    finally:
        sim_mod.run_loop = compiled_loop
    out["same_run_as_c"] = {
        "samples_equal": out["metrics_only"]["samples"] == n_c,
        "distance_rel_difference": abs(out["metrics_only"]["distance"] - dist_c) / dist_c,
        "note": "same step, independent code: the sign law makes the runs drift apart by "
                "rounding, so equal sample counts and a distance within 1e-5 are expected",
    }
    return out


def _variants(n: int) -> list[Scenario]:
    base = builtin_dict("paper")
    scs = []
    for i in range(n):
        d = json.loads(json.dumps(base))
        # every run distinct: the batch runs equal scenarios (same content key) only once
        set_dotted(d, "initial.speed", 15.0 + 10.0 * i / n)
        set_dotted(d, "controller.network.learning.alpha", 5.0 + (i % 7))
        if i % 2:
            d["controller"] = {"kind": "pid"}
        scs.append(Scenario.model_validate(d))
    return scs


def bench_batch(n: int) -> dict[str, Any]:
    from abslab.workflows.batch import simulate_batch

    scs = _variants(n)
    simulate_batch(scs[:4], workers=1)
    cores = os.cpu_count() or 1
    t1 = median_time(lambda: simulate_batch(scs, workers=1), 3)
    tn = median_time(lambda: simulate_batch(scs, workers=cores), 3)
    return {"runs": n, "cores": cores, "seconds_1_core": t1, "seconds_all_cores": tn,
            "runs_per_s_all_cores": n / tn, "speedup": t1 / tn}


def bench_nojit() -> dict[str, Any]:
    code = (
        "import time;"
        "from abslab.workflows.scenarios import get_scenario, build_plant, build_controller;"
        "from abslab.core.loop import simulate; from abslab.core.roads import RoadProfile;"
        "sc = get_scenario('paper'); p, c = build_plant(sc), build_controller(sc);"
        "road = RoadProfile.constant('rough-ice');"
        "t0 = time.perf_counter(); r = simulate(p, road, c, speed=30.0, t_max=2.0, substeps=1);"
        "print(len(r.t), time.perf_counter() - t0)"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    n, dt = int(out[0]), float(out[1])
    return {"samples": n, "seconds": dt, "steps_per_s": n / dt}


def bench_simpful(n: int) -> dict[str, Any]:
    try:
        import simpful  # noqa: F401
    except ImportError:
        return {"skipped": "simpful not installed (pip install -e '.[bench]')"}
    from abslab.core.fuzzy import Layout, initial_theta, output, to_simpful

    lay = Layout(3, 3)
    theta = initial_theta(lay)
    f = lay.split(theta)[4]
    f[:] = np.arange(9).reshape(3, 3) * 0.1 - 0.4
    fs = to_simpful(lay, theta)
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1.5, 1.5, (n, 2))

    def run_simpful() -> list[float]:
        res = []
        for x1, x2 in xs:
            fs.set_variable("e", x1, verbose=False)
            fs.set_variable("de", x2, verbose=False)
            res.append(fs.Sugeno_inference(["u"], ignore_warnings=True)["u"])
        return res

    def run_ours() -> list[float]:
        return [output(lay, theta, x1, x2)[0] for x1, x2 in xs]

    ours = run_ours()
    theirs = run_simpful()
    t_s = median_time(run_simpful, 3) / n
    t_o = median_time(run_ours, 5) / n
    from abslab.core.fuzzy import output_grid

    t_v = median_time(lambda: output_grid(lay, theta, xs[:, 0], xs[:, 1]), 5) / n
    return {"evaluations": n, "simpful_us": t_s * 1e6, "abslab_python_call_us": t_o * 1e6,
            "abslab_compiled_us": t_v * 1e6, "ratio_simpful_over_python_call": t_s / t_o,
            "ratio_simpful_over_compiled": t_s / t_v,
            "max_abs_difference": float(np.max(np.abs(np.array(ours) - np.array(theirs))))}


def bench_step(n: int) -> dict[str, Any]:
    sc = get_scenario("paper")
    ctrl = build_controller(sc)
    ctrl.reset(Ts=5e-4, command_range=(0.0, float("inf")))
    rng = np.random.default_rng(1)
    slips = 0.35 + 0.05 * rng.standard_normal(n)
    lat = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        m = Measurement(k * 5e-4, 180.0, 19.8, float(slips[k]), 0.389)
        t0 = clock()
        ctrl.step(m)
        lat[k] = clock() - t0
    lat = lat[n // 10:] / 1e3  # drop the first tenth (warm-up)
    return {"calls": n, "median_us": float(np.median(lat)), "p99_us": float(np.percentile(lat, 99)),
            "note": "Measurement built outside the timed call"}


def bench_python(repeats: int) -> dict[str, Any]:
    """Cost per sample of a controller stepped from Python against the compiled loop.

    The quarter car's paper scenario, metrics-only, in one process: the preset PID compiled,
    the same PID stepped from Python (its compiled step called once per sample), a user's
    plain-Python PI named in the scenario (``kind = "python"``), and the same PI as a
    numba-jitted step function (``JitController``, the middle route; its compile is the
    warm-up, not timed).
    """
    from abslab.workflows.config import scenario_from_dict
    from abslab.workflows.scenarios import build_road, run_scenario

    sys.path.insert(0, str(HERE))
    d = builtin_dict("paper-quarter-car-pid")
    pid = scenario_from_dict(d)
    # the benchmark's own module, trusted (issue 33: a data file runs Python only when allowed)
    user = scenario_from_dict(d | {"controller": {"kind": "python",
                                                  "object": "user_slip_pi:SlipPI"}},
                              allow_python=True)
    plant, road = build_plant(pid), build_road(pid)

    def stepped() -> Any:
        return simulate(plant, road, build_controller(pid, plant), speed=20.0, Ts=5e-4,
                        t_max=pid.sim.t_max, trace=False, compiled=False)

    from user_slip_pi import slip_pi_jit  # type: ignore[import-not-found]

    from abslab.core.controllers import JitController

    def jitted() -> Any:
        ctrl = JitController(slip_pi_jit, params=[3000.0, 60000.0], signal_names=("integral",))
        return simulate(plant, road, ctrl, speed=20.0, Ts=5e-4, t_max=pid.sim.t_max,
                        trace=False)

    runs = {"pid_compiled": lambda: run_scenario(pid, trace=False),
            "pid_stepped_from_python": stepped,
            "user_python_pi": lambda: run_scenario(user, trace=False, allow_python=True),
            "user_jitted_pi": jitted}
    out: dict[str, Any] = {}
    for name, fn in runs.items():
        n = fn().n_samples  # also the warm-up
        out[name] = {"samples": n, "us_per_sample": median_time(fn, repeats) / n * 1e6}
    base = out["pid_compiled"]["us_per_sample"]
    for v in out.values():
        v["over_compiled"] = v["us_per_sample"] / base
    return out


def bench_reproduce() -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cmd = [sys.executable, "-m", "abslab.cli", "reproduce", "--out", out]
        times = []
        for _ in range(3):  # first: empty cache (cold); then warm
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return {"cold_s": times[0], "warm_s": statistics.median(times[1:])}


def bench_memory(n: int) -> dict[str, Any]:
    code = (
        f"import resource, sys; sys.path.insert(0, {str(HERE)!r});"
        "from bench_closed_loop import _variants;"
        "from abslab.workflows.batch import simulate_batch;"
        f"scs = _variants({n}); br = simulate_batch(scs, trace=False);"
        "me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss;"
        "ch = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss;"
        "print(len(br.rows), br.n_failed, me, ch)"
    )
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    rows, failed, me, ch = (int(v) for v in out)
    cores = os.cpu_count() or 1
    return {"runs": rows, "failed": failed, "seconds": time.perf_counter() - t0,
            "parent_peak_rss_mb": me / 1024, "largest_worker_peak_rss_mb": ch / 1024,
            "bound_total_mb": (me + cores * ch) / 1024,
            "note": "bound_total = parent + cores x largest worker (ru_maxrss gives no sum)"}


def bench_vehicle(repeats: int) -> dict[str, Any]:
    """Cost per sample of the car against the quarter car, and against CommonRoad's model.

    ``vehicle`` is the default car (the production sedan: Magic Formula tyres, the steering
    system); ``vehicle_bmw`` the CommonRoad set (similarity tyres, rigid steering), the car
    before issue 35.
    """
    from abslab.core.controllers import Constant
    from abslab.core.plants import QuarterCar, Vehicle

    out: dict[str, Any] = {}
    pid = get_scenario("paper-quarter-car-pid")
    road = RoadProfile.constant("dry-asphalt")
    per_sample = {}
    for name, plant in (("quarter_car", QuarterCar()), ("vehicle", Vehicle()),
                        ("vehicle_bmw", Vehicle("bmw-320i"))):
        ctrl = build_controller(pid, plant)
        simulate(plant, road, ctrl, speed=30.0, t_max=0.05, trace=False)  # warm

        def run(p: Any = plant, c: Any = ctrl) -> Any:
            return simulate(p, road, c, speed=30.0, t_max=20.0, trace=False)
        n = run().n_samples
        dt = median_time(run, repeats)
        per_sample[name] = dt / n
        out[name] = {"samples": n, "seconds": dt, "us_per_sample": 1e6 * dt / n}
    out["vehicle_over_quarter_car"] = per_sample["vehicle"] / per_sample["quarter_car"]
    out["sedan_over_bmw"] = per_sample["vehicle"] / per_sample["vehicle_bmw"]

    # the same open-loop straight-line stop (fixed torques, 2 s) on both models
    from scipy.integrate import solve_ivp
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

    p = parameters_vehicle2()
    x0 = init_mb([0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0], p)
    u = [0.0, -6.0]
    tb = p.m * p.R_w * 6.0
    torques = [0.5 * p.T_sb * tb] * 2 + [0.5 * (1 - p.T_sb) * tb] * 2
    car = Vehicle("bmw-320i", actuator="torque")  # CommonRoad's own car
    ctrls = [Constant(t) for t in torques]
    simulate(car, road, ctrls, speed=20.0, t_max=0.05, trace=False)  # warm
    ts, sub, t_end = 5e-4, 4, 2.0

    def ours() -> Any:
        return simulate(car, road, ctrls, speed=20.0, t_max=t_end, trace=False,
                        v_stop=1.0, substeps=sub)  # still 8 m/s at 2 s: not reached

    def lsoda() -> Any:
        return solve_ivp(lambda t, x: vehicle_dynamics_mb(x, u, p), (0.0, t_end), x0,
                         method="LSODA", rtol=1e-8, atol=1e-8)

    def same_step() -> Any:  # SciPy's RK45 held to abslab's RK4 step
        return solve_ivp(lambda t, x: vehicle_dynamics_mb(x, u, p), (0.0, t_end), x0,
                         method="RK45", max_step=ts / sub, first_step=ts / sub)
    t_ours = median_time(ours, repeats)
    t_lsoda = median_time(lsoda, max(1, repeats // 2))
    t_same = median_time(same_step, 1)
    out["open_loop_stop"] = {
        "simulated_s": t_end, "abslab_s": t_ours, "commonroad_lsoda_s": t_lsoda,
        "commonroad_rk45_same_step_s": t_same,
        "lsoda_over_abslab": t_lsoda / t_ours, "same_step_over_abslab": t_same / t_ours,
    }
    return out


def bench_hardware(repeats: int) -> dict[str, Any]:
    """Cost per sample of the production quarter car on ideal and production hardware."""
    from abslab.workflows.scenarios import run_scenario
    from abslab.workflows.standard import configured, standard_tests

    # a long stop (100 km/h on peaked ice, about 80,000 samples): the loop, not the set-up
    test = standard_tests("realistic")["stop-100-ice-peaked"]
    out: dict[str, Any] = {}
    for ctrl in ("pid", "rule_based"):
        per: dict[str, float] = {}
        for label, hw, period in (("ideal", None, None), ("production", "production", None),
                                  ("production_every_sample", "production", 5e-4)):
            d = configured(test, controller=ctrl, sensing="production", actuator="valves",
                           hardware=hw)
            if period is not None:
                d["sim"]["control_period"] = period
            sc = Scenario.model_validate(d)
            run_scenario(sc, trace=False)  # warm: compiled and cached

            def run(s: Scenario = sc) -> Any:
                return run_scenario(s, trace=False)
            n = run().n_samples
            dt = median_time(run, repeats)
            per[label] = dt / n
            out[f"{ctrl}_{label}"] = {"samples": n, "seconds": dt, "us_per_sample": 1e6 * dt / n}
        out[f"{ctrl}_production_over_ideal"] = per["production"] / per["ideal"]
        out[f"{ctrl}_every_sample_over_ideal"] = per["production_every_sample"] / per["ideal"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", choices=["c", "loop", "batch", "nojit", "simpful",
                                                  "step", "python", "reproduce", "memory",
                                                  "vehicle", "hardware"])
    ap.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke test")
    args = ap.parse_args()
    q = args.quick
    sections = {
        "c": lambda: bench_c(3 if q else 9),
        "loop": lambda: bench_loop(3 if q else 7),
        "batch": lambda: bench_batch(40 if q else 400),
        "nojit": bench_nojit,
        "simpful": lambda: bench_simpful(200 if q else 2000),
        "step": lambda: bench_step(20_000 if q else 200_000),
        "python": lambda: bench_python(3 if q else 7),
        "reproduce": bench_reproduce,
        "memory": lambda: bench_memory(200 if q else 10_000),
        "vehicle": lambda: bench_vehicle(3 if q else 7),
        "hardware": lambda: bench_hardware(3 if q else 7),
    }
    chosen = args.only or list(sections)
    report: dict[str, Any] = {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": {"cpu": platform.processor() or platform.machine(),
                    "cores": os.cpu_count(), "python": platform.python_version(),
                    "platform": platform.platform()},
    }
    for name in chosen:
        t0 = time.perf_counter()
        report[name] = sections[name]()
        print(f"[{name} done in {time.perf_counter() - t0:.1f} s]", file=sys.stderr)
    if "loop" in report and "nojit" in report:
        report["nojit"]["compiled_over_uncompiled"] = (
            report["loop"]["neurofuzzy_substeps1"]["steps_per_s"]
            / report["nojit"]["steps_per_s"])
    print(json.dumps(report, indent=2))
    dest = HERE / "results" / f"bench_{report['date'][:10]}{'_quick' if q else ''}.json"
    dest.parent.mkdir(exist_ok=True)
    if args.only and dest.exists():  # a partial run updates its sections of the day's file,
        merged = json.loads(dest.read_text())  # each dated, keeping the file's own date
        for name in chosen:
            if isinstance(report[name], dict):
                report[name]["date"] = report["date"]
            merged[name] = report[name]
        report = merged
    dest.write_text(json.dumps(report, indent=2))
    print(f"wrote {dest}", file=sys.stderr)


if __name__ == "__main__":
    main()

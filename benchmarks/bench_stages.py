"""Where a sample's time goes: a profile of the closed loop, stage by stage (not a test).

Run from a fresh install with the benchmark extra:

    pip install -e ".[bench]" && python benchmarks/bench_stages.py

For each run below it captures the arguments ``simulate`` hands the compiled loop, runs the
compiled loop itself on a copy (the total), and runs a copy of that loop with the CPU's cycle
counter read between its stages (``llvm.readcyclecounter``: ``rdtsc`` on x86), calling the
very same compiled stage functions in the same order.  It checks that the profiled copy ends
in the same state, bit for bit, as the loop, so that it profiles the loop and not some other
code.  Stages, in nanoseconds per sample:

- ``start``: the stop checks (finite state, stop speed, horizon) and the road segment;
- ``sensors``: each channel's measurement (sensor model, slip, the reference or estimator);
- ``controller``: each channel's compiled controller step (its signals written too);
- ``actuator``: the command checks and clipping, a car's driver and axle logic, and each
  channel's actuator ``hold`` (the valves' state);
- ``trace``: the trace row's writes (the sample's start and its forces);
- ``plant``: the plant's advance over the sample (RK4) and its plausibility checks;
- ``metrics``: the accumulators of the run's metrics;
- ``loop``: what is left of the loop's total: its own bookkeeping, the calls between the
  stages and what the counter reads cost beyond the calibrated ones.

The counter is turned into ns against ``time.perf_counter`` over the run; each stage's figure
has the cost of one back-to-back counter read subtracted (measured here).  The counter does
not serialise the CPU, so stages smear into their neighbours by a few tens of cycles; the
total is the loop's own, measured without the counter.  Beside them, the plain C loop of the
neuro-fuzzy step (``benchmarks/c_reference/paper_loop.c``, ``cc -O2``) gives its total, run
between each run's repeats (the machine is shared: the two are compared in the same minutes).

Writes ``benchmarks/results/stages_<date>.json``.
"""

from __future__ import annotations

import argparse
import copy
import importlib
import json
import math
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

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from abslab.core import loop as L
from abslab.core.controllers.base import StepContext, controller_step
from abslab.core.plants.actuators import DriveSlot, actuator_direct, actuator_hold
from abslab.core.plants.core import (
    advance_plant,
    brake_gain,
    coordinate_channels,
    n_wheels,
    state_energy,
    state_speed,
    wheel_slots,
)
from abslab.core.roads import RoadProfile
from abslab.workflows.config import Scenario, set_dotted
from abslab.workflows.scenarios import build_controller, build_plant, builtin_dict

HERE = Path(__file__).resolve().parent
STAGES = ("start", "sensors", "controller", "actuator", "trace", "plant", "metrics")
N_STAGES = len(STAGES)
_START, _SENSORS, _CTRL, _ACT, _TRACE, _PLANT, _METRICS = range(N_STAGES)
_RUNNING = L.RUNNING
_M = L.SampleSlot


@intrinsic
def cycles(typingctx: Any) -> Any:
    """The CPU's cycle counter (``llvm.readcyclecounter``)."""
    sig = types.uint64()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])
    return sig, codegen


@numba.njit
def counter_cost(n: int) -> float:
    """Cycles of one counter read, back to back (the overhead each stage figure carries)."""
    t0 = cycles()
    acc = np.uint64(0)
    for _ in range(n):
        a = cycles()
        b = cycles()
        acc += b - a
    t1 = cycles()
    return (t1 - t0) / n / 2.0 if acc > 0 else 0.0


@numba.njit(_nrt=False)
def profiled_loop(world: Any, buf: Any, specs: Any, x: Any, sample: Any, trace: Any,
                  k0: int, clock: Any) -> tuple[int, int]:
    """``abslab.core.loop`` 's compiled loop, stage by stage, with the counter between stages.

    The stages are :func:`~abslab.core.loop.begin_sample`'s, the controllers' and
    :func:`~abslab.core.loop.finish_sample`'s, called in their order; ``clock`` gets each
    stage's cycles.  Valid for runs that do not pause (no noise, not traced past one block).
    """
    plant, road, timing = world.plant, world.road, world.timing
    k = k0
    n = n_wheels(plant)
    ts = timing.Ts
    while True:
        t0 = cycles()
        status, seg = L.sample_start(world, x, k)
        t1 = cycles()
        clock[_START] += t1 - t0
        if status != _RUNNING:
            return L.samples_done(k, status), status
        ok = True
        for c in range(n):
            ok = L.measure(world, buf, x, k, seg, c, sample.meas[c]) and ok
        t2 = cycles()
        clock[_SENSORS] += t2 - t1
        if not ok:
            return k, L._BAD_MEASUREMENT
        row = L.trace_row(trace, k)
        if k % timing.every == 0:
            ctx = StepContext(ts * timing.every, plant.u_min, plant.u_max)
            for c in range(len(specs)):
                sample.u[c] = controller_step(specs[c], L.measurement(sample.meas[c], k, ts),
                                              ctx, trace.ctrl[c], row)
        else:
            L.hold_signals(trace, row)
        t3 = cycles()
        clock[_CTRL] += t3 - t2
        # finish_sample, stage by stage
        for c in range(n):
            if not math.isfinite(sample.u[c]):
                return k, L._BAD_COMMAND
        direct = actuator_direct(plant.actuator)
        t = k * ts
        phase = float(k % timing.every)
        for c in range(n):
            sample.ua[c] = min(max(sample.u[c], plant.u_min), plant.u_max)
        coordinate_channels(plant, t, x, sample.ua, ts)
        for c in range(n):
            ua = sample.ua[c]
            i_t = wheel_slots(plant, c)[1]
            if direct:
                x[i_t] = ua
            gain = brake_gain(plant, c)
            sample.drive[c, DriveSlot.COMMAND] = ua / gain
            sample.drive[c, DriveSlot.PERIOD] = float(timing.every)
            sample.drive[c, DriveSlot.PHASE] = phase
            actuator_hold(plant.actuator, sample.drive[c], t, x[i_t] / gain, ts)
        seg = int(sample.meas[0, _M.SEGMENT])
        t4 = cycles()
        clock[_ACT] += t4 - t3
        L.record_start(trace, k, plant, x, sample, ts)
        t5 = cycles()
        clock[_TRACE] += t5 - t4
        energy0 = state_energy(plant, x)
        speed0 = state_speed(plant, x)
        y_rev, w_rev = advance_plant(plant, road, seg, x, sample.drive, ts, timing.substeps,
                                     sample.forces)
        t6 = cycles()
        clock[_PLANT] += t6 - t5
        span = plant.u_max - plant.u_min
        for c in range(n):
            L.record_forces(trace, k, c, sample.forces[c])
        t7 = cycles()
        clock[_TRACE] += t7 - t6
        for c in range(n):
            L.accumulate(trace, c, seg, k, sample, speed0, span)
        t8 = cycles()
        clock[_METRICS] += t8 - t7
        if state_energy(plant, x) > energy0 * (1.0 + L.ENERGY_RTOL) + 1e-12:
            status = L._ENERGY_GAIN
        elif y_rev:
            status = L._CAR_REVERSED
        elif w_rev:
            status = L._WHEEL_REVERSED
        else:
            status = _RUNNING
        clock[_PLANT] += cycles() - t8
        k = L.samples_done(k, status)
        if status != _RUNNING:
            return k, status


def capture(run: Any) -> tuple[Any, ...]:
    """The arguments ``simulate`` hands the compiled loop in ``run()`` (which then runs)."""
    got: list[tuple[Any, ...]] = []
    real = L.run_loop

    def spy(*a: Any) -> Any:
        got.append(copy.deepcopy(a))
        return real(*a)
    L.run_loop = spy
    try:
        run()
    finally:
        L.run_loop = real
    if len(got) != 1:
        raise RuntimeError(f"the run paused {len(got) - 1} times: profile runs that do not")
    return got[0]


def ticks_per_ns() -> float:
    """The counter's rate against ``time.perf_counter`` [ticks/ns]."""
    rates = []
    for _ in range(5):
        t0, a = time.perf_counter_ns(), _now()
        time.sleep(0.05)
        b, t1 = _now(), time.perf_counter_ns()
        rates.append((b - a) / (t1 - t0))
    return statistics.median(rates)


@numba.njit
def _now() -> int:
    return cycles()


def profile(name: str, run: Any, repeats: int, rate: float, read: float,
            c_loop: Any) -> dict[str, Any]:
    """Stage profile of one run (see the module docstring).

    ``c_loop()`` runs the C loop once and returns its ns per sample: it is run between the
    loop's repeats, so that the two totals are measured in the same minutes.
    """
    args = capture(run)
    # the loop itself, on copies: its total, the C loop's beside it
    totals, c_ns = [], []
    for _ in range(repeats):
        a = copy.deepcopy(args)
        t0 = time.perf_counter_ns()
        k, status = L.run_loop(*a)
        totals.append(time.perf_counter_ns() - t0)
        c_ns.append(c_loop())
    ref_x, ref_acc = a[3].copy(), a[5].acc.copy()
    n = int(k)
    per_stage: list[list[float]] = [[] for _ in STAGES]
    instrumented = []
    for _ in range(repeats):
        a = copy.deepcopy(args)
        clock = np.zeros(N_STAGES, dtype=np.uint64)
        t0 = time.perf_counter_ns()
        k2, status2 = profiled_loop(*a, clock)
        instrumented.append(time.perf_counter_ns() - t0)
        for i in range(N_STAGES):
            per_stage[i].append(float(clock[i]) / rate / n)
    same = (int(k2) == n and int(status2) == int(status)
            and np.array_equal(a[3], ref_x) and np.array_equal(a[5].acc, ref_acc))
    if not same:
        raise RuntimeError(f"{name}: the profiled loop did not end where the loop did")
    total = statistics.median(totals) / n
    # the counter reads each stage figure carries: one read per stage boundary
    stages = {s: max(statistics.median(v) - read / rate, 0.0) for s, v in zip(STAGES, per_stage,
                                                                              strict=True)}
    stages["loop"] = max(total - sum(stages.values()), 0.0)
    return {"samples": n, "total_ns": total, "instrumented_ns": statistics.median(instrumented) / n,
            "stages_ns": stages, "same_state_as_loop": same,
            "c_loop_ns_beside": statistics.median(c_ns)}


def c_loop_runner(tmp: str) -> Any:
    """Compile the plain C loop of the paper's step (1 RK4 step per sample) into ``tmp``.

    Returns a callable that runs it once (three repeats, its median) and returns its ns per
    sample.
    """
    cc = os.environ.get("CC", "cc")
    src = HERE / "c_reference" / "paper_loop.c"
    curve = RoadProfile.constant("rough-ice").surfaces[0].curve
    exe = Path(tmp) / "paper_loop"
    subprocess.run([cc, "-std=c99", "-O2", "-o", str(exe), str(src), "-lm"], check=True)
    args = [str(exe), "30", "20", repr(curve.peak[0]), "3",
            *(repr(float(getattr(curve, f))) for f in ("B", "C", "D", "E"))]

    def run() -> float:
        fields = subprocess.run(args, check=True, capture_output=True, text=True).stdout.split()
        return 1e9 * float(fields[5]) / int(fields[0])
    return run


def _paper_long(controller: str) -> Scenario:
    d = builtin_dict("paper" if controller == "neurofuzzy" else "paper-pid")
    set_dotted(d, "road.segments", [{"surface": "rough-ice", "start": 0.0}])
    set_dotted(d, "initial.speed", 30.0)
    set_dotted(d, "sim.t_max", 20.0)
    set_dotted(d, "sim.substeps", 1)
    return Scenario.model_validate(d)


def runs() -> dict[str, Any]:
    """The profiled runs: name -> a no-argument callable that runs ``simulate`` once."""
    from abslab.core.plants import QuarterCar, Vehicle
    from abslab.workflows.scenarios import get_scenario

    out: dict[str, Any] = {}
    for ctrl in ("neurofuzzy", "pid"):
        sc = _paper_long(ctrl)
        plant, c = build_plant(sc), build_controller(sc)
        for trace in (False, True):
            out[f"rig_{ctrl}_1rk4{'_traced' if trace else ''}"] = (
                lambda p=plant, c=c, tr=trace: L.simulate(
                    p, RoadProfile.constant("rough-ice"), c, speed=30.0, t_max=20.0,
                    substeps=1, trace=tr))
    pid = get_scenario("paper-quarter-car-pid")
    dry = RoadProfile.constant("dry-asphalt")
    for name, plant in (("quarter_car", QuarterCar()), ("car", Vehicle())):
        c = build_controller(pid, plant)
        out[f"{name}_pid"] = (lambda p=plant, c=c: L.simulate(
            p, dry, c, speed=30.0, t_max=20.0, trace=False))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--only", nargs="+", help="run names (default: all)")
    args = ap.parse_args()
    importlib.import_module("abslab.core.plants")
    rate = ticks_per_ns()
    read = counter_cost(1_000_000)
    table: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        c_loop = c_loop_runner(tmp)
        for name, run in runs().items():
            if args.only and name not in args.only:
                continue
            run()  # compiled and warm
            table[name] = profile(name, run, args.repeats, rate, read, c_loop)
            row = table[name]
            print(f"{name:28s} total {row['total_ns']:7.0f} ns (C beside: "
                  f"{row['c_loop_ns_beside']:4.0f})  "
                  + "  ".join(f"{s} {v:5.0f}" for s, v in row["stages_ns"].items()),
                  file=sys.stderr)
    # the C loop's total: beside the run of the same step (the rig's neuro-fuzzy loop)
    first = table.get("rig_neurofuzzy_1rk4") or next(iter(table.values()))
    table["c_loop"] = {"total_ns": first["c_loop_ns_beside"], "compiler": "cc -O2",
                       "beside": "rig_neurofuzzy_1rk4"}
    report = {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "python": platform.python_version(), "numba": numba.__version__,
                    "load": os.getloadavg()[0]},
        "counter": {"ticks_per_ns": rate, "read_ticks": read},
        "runs": table,
    }
    dest = HERE / "results" / f"stages_{report['date'][:10]}.json"
    dest.write_text(json.dumps(report, indent=2))
    print(json.dumps(report, indent=2))
    print(f"wrote {dest}", file=sys.stderr)


if __name__ == "__main__":
    main()

"""The honest evaluation of the estimated reference against the oracle.

Every slip controller with the oracle reference and with the estimated one, on the quarter
car with its hydraulic brake and realistic sensing.

Realistic sensing: a 48-tooth tone wheel read by edge timing (1 µs timer), wheel-speed noise
0.3 rad/s, vehicle-speed noise 0.05 m/s, one sample of delay; the estimator's torque gain
off by +15 % (its default).  Over all standard tests (straight stops and μ-jumps):

- stopping distance with the estimated reference against the oracle's (targets: within 3 %
  on straight stops, 5 % on μ-jumps);
- how long after entering each surface λ̂* takes to settle within 0.03 of the true λ* for
  the rest of that surface (target 0.3 s), per test the worst surface;
- the longest lock-up (slip > 0.9) above 5 m/s (target none longer than 0.1 s).

Usage:  python scripts/estimator_eval.py [--out docs/estimator_eval.md]   (about a minute)
"""

from __future__ import annotations

import argparse
import copy

import numpy as np

from abslab.core.estimator import PeakEstimator, idealised_loop
from abslab.core.result import Result
from abslab.core.roads import PAPER_SURFACES, SURFACES
from abslab.workflows.batch import simulate_batch
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import PRESETS, standard_tests

SENSORS = {"teeth": 48, "wheel_noise": 0.3, "vehicle_noise": 0.05, "delay": 1}
CONTROLLERS = ("pid", "neurofuzzy", "nf_smooth", "nf_gradient", "smc", "bang_bang")  # relay: no λd
TOL, SETTLE_TARGET, LOCK_TARGET = 0.03, 0.3, 0.1


def settle_time(res: Result, true_peaks: list[float], v_min: float = 5.0) -> tuple[float, float]:
    """How well λ̂* follows λ* while the car is faster than ``v_min`` (where ABS works).

    Worst over the surfaces: the time from entering until |λ̂* − λ*| ≤ TOL for good; and the
    share of that time within TOL.
    """
    seg = res["surface"].astype(int)
    fast = res["v_car"] > v_min
    worst, inside, total = 0.0, 0, 0
    for k in np.unique(seg):
        m = np.nonzero((seg == k) & fast)[0]
        if m.size == 0:
            continue
        err = np.abs(res["peak_slip_hat"][m] - true_peaks[k])
        inside += int(np.count_nonzero(err <= TOL))
        total += m.size
        bad = np.nonzero(err > TOL)[0]
        t_in = res.t[np.nonzero(seg == k)[0][0]]
        if bad.size == 0:
            settled = 0.0
        elif bad[-1] + 1 < m.size:
            settled = float(res.t[m[bad[-1] + 1]] - t_in)
        else:
            settled = float("inf")
        worst = max(worst, settled)
    return worst, inside / total if total else float("nan")


def longest_lock(res: Result, v_min: float = 5.0) -> float:
    """The longest interval [s] with slip > 0.9 while the car is faster than ``v_min``."""
    locked = (res["slip"] > 0.9) & (res["v_car"] > v_min)
    best = run = 0
    for x in locked:
        run = run + 1 if x else 0
        best = max(best, run)
    return best * float(res.Ts)


def _which(dd: float, limit: float, st: float, lk: float) -> str:
    miss = [n for n, bad in (("distance", dd > limit), ("λ̂*", st > SETTLE_TARGET),
                             ("lock", lk > LOCK_TARGET)) if bad]
    return "met" if not miss else "missed: " + ", ".join(miss)


def idealised_section() -> list[str]:
    """What each method finds when the loop lets it (``core.estimator.idealised_loop``)."""
    lines = ["", "## The estimator alone, in an idealised loop", "",
             "From a constant slip of 0.1 the slip follows the estimator's reference through a "
             "10 ms lag, the car speed is held at 20 m/s, the brake torque balances the road's "
             "(seen through the +15 % gain error), no noise; 3 s per surface "
             "(`abslab.core.estimator.idealised_loop`).  settle: time after which λ̂* stays within "
             f"{TOL} of λ* (target {SETTLE_TARGET} s); last 1 s: mean and largest error.", "",
             "| surface | λ* | probe: settle [s] | probe: last 1 s | slope: settle [s] | "
             "slope: last 1 s | rls: settle [s] | rls: last 1 s |",
             "|---|---|---|---|---|---|---|---|"]
    met = {"probe": 0, "slope": 0, "rls": 0}
    names = [n for n in SURFACES if n != "burckhardt-ice" and n not in PAPER_SURFACES]
    for n in names:
        curve = SURFACES[n].curve
        cells = []
        for method in ("probe", "slope", "rls"):
            run = idealised_loop(curve, PeakEstimator(method=method, tau_filter=0.005), 3.0)
            err = run.peak_slip_hat[-2000:] - run.true_peak
            met[method] += run.settle <= SETTLE_TARGET
            cells += [f"{run.settle:.2f}", f"{err.mean():+.3f} / {np.abs(err).max():.3f}"]
        lines.append(f"| {n} | {curve.peak[0]:.3f} | " + " | ".join(cells) + " |")
    lines += ["", f"Settled within {SETTLE_TARGET} s: probe {met['probe']} of {len(names)}, "
              f"slope {met['slope']} of {len(names)}, rls {met['rls']} of {len(names)}.  (The "
              "paper's three roads are aliases of the mf- curves.)"]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs/estimator_eval.md")
    args = ap.parse_args()
    tests = standard_tests()
    scen = {}
    for name, d in tests.items():
        for c in CONTROLLERS:
            for ref in ("oracle", "estimated"):
                dd = copy.deepcopy(d)
                dd["controller"] = copy.deepcopy(PRESETS["quarter_car"][c])
                dd["sensors"] = SENSORS | {"reference": ref}
                dd["name"] = f"{name}/{c}/{ref}"
                scen[dd["name"]] = scenario_from_dict(dd)
    rows = {r["name"]: r for r in simulate_batch(list(scen.values())).rows}
    lines = ["# Oracle against estimated reference", "",
             "Generated by `python scripts/estimator_eval.py`: quarter car, hydraulic brake, "
             "48-tooth tone wheel, noise, one sample of delay, torque gain +15 % in the "
             "estimator.  Δd: stopping distance with the estimated reference relative to the "
             f"oracle's; settle: worst time to bring λ̂* within {TOL} of λ* for good after "
             "entering a surface; lock: longest slip > 0.9 above 5 m/s.", "",
             "| test | controller | d oracle [m] | d estimated [m] | Δd | settle [s] | "
             "λ̂* within 0.03 | lock est. (oracle) [s] | targets |",
             "|---|---|---|---|---|---|---|---|---|"]
    misses = []
    for name in tests:
        for c in CONTROLLERS:
            o, e = rows[f"{name}/{c}/oracle"], rows[f"{name}/{c}/estimated"]
            sc = scen[f"{name}/{c}/estimated"]
            full = run_scenario(sc)  # the traces, for λ̂* and lock-up
            peaks = list(sc.road.profile().references)
            (st, share), lk = settle_time(full, peaks), longest_lock(full)
            lk_o = longest_lock(run_scenario(scen[f"{name}/{c}/oracle"]))
            dd = (e["stop_distance"] / o["stop_distance"] - 1.0
                  if e["stop_distance"] and o["stop_distance"] else float("nan"))
            limit = 0.05 if name.startswith("mujump") else 0.03
            ok = dd <= limit and st <= SETTLE_TARGET and lk <= LOCK_TARGET
            if not ok:
                misses.append((name, c, dd, st, lk))
            lines.append(f"| {name} | {c} | {o['stop_distance']:.2f} | {e['stop_distance']:.2f}"
                         f" | {100 * dd:+.1f} % | {st:.2f} | {100 * share:.0f} % | {lk:.3f} "
                         f"({lk_o:.3f}) | {_which(dd, limit, st, lk)} |")
    n = len(tests) * len(CONTROLLERS)
    by = {t: sum(1 for m in misses if _which(m[2], 0.05 if m[0].startswith("mujump") else 0.03,
                                              m[3], m[4]).find(t) >= 0)
          for t in ("distance", "λ̂*", "lock")}
    lines += ["", f"{n - len(misses)} of {n} cells meet all three targets; missed: "
              f"distance {by['distance']}, λ̂* settling {by['λ̂*']}, lock-up {by['lock']}."]
    lines += idealised_section()
    text = "\n".join(lines) + "\n"
    with open(args.out, "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()

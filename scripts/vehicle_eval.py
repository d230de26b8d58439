"""The car's tests for every controller, run the way a car runs them (issue 20).

Every controller × the car's tests (:func:`abslab.workflows.standard.vehicle_tests`: stops,
μ-jumps, ISO 14512 split μ held and corrected, ISO 7975 braking in a turn, R13-H split μ)
× two ways of running it, on the valve modulator of production ABS (the rule-based ABS
commands the valves; every other controller's torque goes through the ECU's valve driver):

- ``production``: no ground-speed sensor (the reference speed from the four wheels and the
  accelerometer), tone wheels, the peak-slip estimator's reference: the verdict;
- ``ideal``: exact speeds and the road's own peak slip (the oracle), for the gap.

The axle logic is the car's default (rear select-low, the yaw-moment build-up delay).  None of
these roads was used to choose a controller's gains (every preset is the quarter car's).

Usage:  python scripts/vehicle_eval.py [--out docs/vehicle-results.md] [--store DIR]
        [--workers N]   (resumes from the store)
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import time
from pathlib import Path
from typing import Any

import pandas as pd

from abslab.core.result import Result
from abslab.workflows.batch import run_batch
from abslab.workflows.compare import cell_metrics, with_epsilon
from abslab.workflows.config import Scenario
from abslab.workflows.standard import vehicle_tests, with_controller
from abslab.workflows.yardsticks import ideal_distance

CONTROLLERS = ("none", "relay", "bang_bang", "smc", "pid", "neurofuzzy", "nf_smooth",
               "nf_gradient", "pid_valve_tuned", "neurofuzzy_valve_tuned", "pid_production",
               "neurofuzzy_production", "pid_production_tuned", "neurofuzzy_production_tuned",
               "rule_based", "rule_based_fixed", "rule_based_tuned", "five_phase")
#: How each cell is run: (sensing preset, reference, hardware preset).
MODES: dict[str, tuple[str, str, str | None]] = {
    "hardware": ("production", "estimated", "production"),
    "production": ("production", "estimated", None),
    "ideal": ("ideal", "oracle", None),
}
#: The axle logic's variants on split μ with the driver correcting (:func:`axle_cells`):
#: plant overrides by name.
AXLE_LOGIC: dict[str, dict[str, Any]] = {
    "individual control on every wheel": {"rear_select_low": False, "yaw_delay": 0.0},
    "rear select-low": {"yaw_delay": 0.0},
    "select-low and the yaw-moment build-up delay (the default)": {},
}
AXLE_CONTROLLERS = ("rule_based", "rule_based_fixed", "pid")
#: A car whose heading was ever this far from its path's turned away [rad].
SPUN = 0.5
#: The straight-line stops and μ-jumps (their ratio to the ideal point mass is pooled).
STOPS_PREFIX = ("car-stop-", "car-mujump-")


def metrics(res: Result, sc: Scenario) -> dict[str, Any]:
    """One cell's row: the compare row, how it was run, and the ratio to the ideal."""
    row = cell_metrics(res, sc)
    test, _, mode = row["test"].partition("~")
    ideal = ideal_distance(sc)
    return row | {"test": test, "mode": mode, "status": res.status, "ideal": ideal,
                  "ratio": row["stop_distance"] / ideal if res.terminated else math.nan}


def cells() -> list[Scenario]:
    """Every controller on every car test, each way of running it, on the valves."""
    out = []
    for name, test in vehicle_tests().items():
        for mode, (sensing, ref, hardware) in MODES.items():
            t = copy.deepcopy(test)
            t["name"] = f"{name}~{mode}"
            t.setdefault("sensors", {})["reference"] = ref
            for c in CONTROLLERS:
                out.append(with_controller(t, c, "vehicle", sensing, "valves", hardware))
    return out


def axle_cells() -> list[Scenario]:
    """The axle logic one layer at a time, on split μ with the driver correcting.

    Production sensing, the estimated reference, production hardware; each cell named
    ``split-mu-100-driver~axle<i>/<controller>`` for the ``i``-th of :data:`AXLE_LOGIC`.
    """
    out = []
    sensing, ref, hardware = MODES["hardware"]
    for i, overrides in enumerate(AXLE_LOGIC.values()):
        t = copy.deepcopy(vehicle_tests()["split-mu-100-driver"])
        t["name"] = f"split-mu-100-driver~axle{i}"
        t.setdefault("sensors", {})["reference"] = ref
        for c in AXLE_CONTROLLERS:
            sc = with_controller(t, c, "vehicle", sensing, "valves", hardware)
            d = sc.model_dump(mode="json", exclude_none=True)
            d["plant"].setdefault("overrides", {}).update(overrides)
            out.append(Scenario.model_validate(d))
    return out


def axle_table(df: pd.DataFrame) -> list[str]:
    """Per axle logic and controller: the largest heading, the steering and the distance."""
    lines = ["| axle logic | " + " | ".join(
        f"{c}: largest heading off the path [rad] / steering [deg] / distance [m]"
        for c in AXLE_CONTROLLERS) + " |", "|---" * (len(AXLE_CONTROLLERS) + 1) + "|"]
    for i, label in enumerate(AXLE_LOGIC):
        row = []
        for c in AXLE_CONTROLLERS:
            r = df[(df["mode"] == f"axle{i}") & (df["controller"] == c)]
            if r.empty:
                row.append("–")
                continue
            r0 = r.iloc[0]
            row.append(f"{_f(r0['max_heading_change'], 2)} / "
                       f"{_f(r0['steering_correction'], 0)} / {_f(r0['stop_distance'], 1)}")
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    return lines


def _f(v: Any, nd: int) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, bool):
        return "pass" if v else "FAIL"
    return f"{v:.{nd}f}"


def _pivot(df: pd.DataFrame, mode: str, value: str, nd: int) -> list[str]:
    sub = df[df["mode"] == mode]
    piv = sub.pivot_table(index="test", columns="controller", values=value, aggfunc="first",
                          dropna=False)
    tests = [t for t in vehicle_tests() if t in piv.index]
    cols = [c for c in CONTROLLERS if c in piv.columns]
    lines = ["| test | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for t in tests:
        lines.append(f"| {t} | " + " | ".join(_f(piv.loc[t, c], nd) for c in cols) + " |")
    return lines


def _nostop(cell: dict[str, Any]) -> str:
    """How many of the stops did not stop within the test's time (left out of the ratios)."""
    return f"; {cell['nostop']} did not stop" if cell["nostop"] else ""


def summary(df: pd.DataFrame, main: str = "production", bracket: str = "ideal") -> list[str]:
    """One row per controller: the car's verdict in mode ``main``, ``bracket``'s in brackets."""
    def cell(c: str, mode: str) -> dict[str, Any]:
        sub = df[(df["controller"] == c) & (df["mode"] == mode)].set_index("test")
        stops = sub[[t.startswith(STOPS_PREFIX) for t in sub.index]]
        driven = sub.drop(index="split-mu-100")  # the held split-μ test spins every car
        return {
            "ratio": float(stops["ratio"].median()), "worst": float(stops["ratio"].max()),
            "nostop": int(stops["ratio"].isna().sum()),
            "lock": float(driven["longest_lock_s"].max()),
            "locks": int((driven["longest_lock_s"] > 0.1).sum()), "of": len(driven),
            "spun": int((driven["max_heading_change"] > SPUN).sum()),
            "eps": float(stops["epsilon"].min()),
            "held": float(abs(sub.loc["split-mu-100", "heading_change"])),
            "held_peak": float(sub.loc["split-mu-100", "max_heading_change"]),
            "loose_peak": float(sub.loc["split-mu-100-hands-loose", "max_heading_change"]),
            "sw100": float(sub.loc["split-mu-100-driver", "steering_correction"]),
            "dev100": float(sub.loc["split-mu-100-driver", "max_lateral_deviation"]),
            "r13": bool(sub.loc["r13h-split-50", "r13h_steering_pass"]),
            "r13_100": bool(sub.loc["split-mu-100-driver", "r13h_steering_pass"]),
            "turn": float(abs(sub.loc["brake-in-turn-80", "lateral_deviation"])),
            "turn_d": float(sub.loc["brake-in-turn-80", "stop_distance"]),
            "sw": float(stops["switches_per_s"].mean()),
        }
    lines = ["| controller | stops: distance / ideal, median (worst) | min ε | tests with a "
             "lock > 0.1 s above 5 m/s (longest) | tests where the car turned away (> 0.5 rad "
             "from its path) | "
             "split μ, steering-wheel angle held: peak heading / at the stop [rad] | split μ, "
             "hands loose: peak heading [rad] | split μ "
             "corrected: steering [deg] / largest deviation [m] | R13-H split μ at 50 / "
             "100 km/h | in the turn: distance [m] / deviation at the stop [m] | valve "
             "changes/s |", "|---" * 11 + "|"]
    for c in CONTROLLERS:
        if not ((df["controller"] == c) & (df["mode"] == main)).any():
            continue
        p, i = cell(c, main), cell(c, bracket)
        lines.append(
            f"| {c} | {p['ratio']:.2f} ({p['worst']:.2f}{_nostop(p)}) [{i['ratio']:.2f}"
            f"{_nostop(i)}] | "
            f"{_f(p['eps'], 2)} | {p['locks']} of {p['of']} ({p['lock']:.2f} s) "
            f"[{i['locks']} ({i['lock']:.2f} s)] | {p['spun']} [{i['spun']}] | "
            f"{p['held_peak']:.2f} / {p['held']:.2f} | {p['loose_peak']:.2f} | "
            f"{p['sw100']:.0f} / {p['dev100']:.2f} | {_f(p['r13'], 0)} / "
            f"{_f(p['r13_100'], 0)} | {p['turn_d']:.1f} / {p['turn']:.2f} | {p['sw']:.0f} |")
    return lines


def report(df: pd.DataFrame, seconds: float) -> str:
    """The results page."""
    md = ["# The car's tests: every controller, run the way a car runs it", "",
          "Generated by `python scripts/vehicle_eval.py` "
          f"({len(df)} cells, {seconds:.0f} s on {os.cpu_count()} cores). The production "
          "car `sedan` ([vehicle.md](vehicle.md): Magic Formula tyres, the steering system, "
          "the suspension) on the valve modulator, the car's default axle "
          "logic (rear select-low, yaw-moment build-up delay), the driver's pedal ramp of "
          "0.13 s. **production**: tone wheels, no ground-speed sensor (the reference speed "
          "from the four wheels and the accelerometer), the peak-slip estimator's reference. "
          "**ideal**: exact speeds and the road's peak slip. Both on today's ideal hardware "
          "(valves that switch at once, the controller every sample, no tyre relaxation); "
          "**hardware**: production sensing on production hardware. Every preset is the "
          "quarter car's; none of these roads was used to choose one.", "",
          "## Summary on production hardware (issue 36; [production sensing on today's "
          "ideal hardware] in brackets where given)", "",
          "**hardware**: production sensing and the estimated reference on production "
          "hardware: solenoids that take 2-2.5 ms, the 5 ms ECU period, the ECU's own "
          "pressure estimate, the tyres' relaxation ([production.md](production.md)). The "
          "`*_tuned` presets were tuned on the quarter car (docs/production.md); none on "
          "the car.", "", *summary(df, "hardware", "production"), "",
          "## Summary (production; [ideal] in brackets where given)", "", *summary(df), "",
          "Stops: the six straight-line stops and the two μ-jumps (one that did not stop "
          "within the test's time is left out of the ratios and counted); the ideal is the point "
          "mass braked at the road's μ* with the car's drag and rolling resistance "
          "(abslab.workflows.yardsticks); ε is R13-H's, k_M measured on the car axle by "
          f"axle. Locks and turning away: over the {df['test'].nunique() - 1} tests other "
          "than the split-μ one with the steering wheel's angle held. A car that turns "
          "away slides on with its wheels across its path, which counts as locked. R13-H: "
          "the driver's steering correction at most 120° in the first 2 s and 240° in all "
          "(abslab's reading, docs/vehicle.md).", ""]
    md += ["## The axle logic on split μ (production hardware)", "",
           "`split-mu-100-driver` (the driver correcting) on production hardware, the axle "
           "logic's layers one at a time ([vehicle.md](vehicle.md)); the steering wheel's "
           "stop is 550°.", "", *axle_table(df), ""]
    for mode in MODES:
        for value, title, nd in (
                ("stop_distance", "Stopping distance [m]", 1),
                ("ratio", "Stopping distance over the ideal point mass", 2),
                ("longest_lock_s", "Longest lock above 5 m/s [s]", 2),
                ("epsilon", "Adhesion utilisation ε (R13-H)", 2),
                ("peak_yaw_rate", "Peak yaw rate above 5 m/s [rad/s]", 3),
                ("heading_change", "Heading at the stop, from the path's [rad]", 3),
                ("max_heading_change", "Largest heading from the path's [rad]", 2),
                ("max_lateral_deviation", "Largest deviation from the path [m]", 2),
                ("steering_correction", "The driver's steering correction [deg]", 0),
                ("switches_per_s", "Valve state changes per second (worst wheel)", 0)):
            md += [f"## {title}: {mode}", "", *_pivot(df, mode, value, nd), ""]
    bad = df[df["status"].isin(["failed", "error"])]
    if len(bad):
        md += ["## Cells that did not complete", "",
               *[f"- {r['name']}: {r['status']}: {r.get('reason', '')}"
                 for _, r in bad.iterrows()], ""]
    return "\n".join(md)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/vehicle-results.md")
    ap.add_argument("--store", default=".vehicle-eval")
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    t0 = time.perf_counter()
    grid = cells() + axle_cells()
    br = run_batch(grid, workers=args.workers, progress=True, metrics_fn=metrics,
                   store=Path(args.store))
    # R13-H's ε: the coefficients of adhesion measured once, here, not in every worker
    df = with_epsilon(pd.DataFrame(br.rows), grid)
    df.to_csv(Path(args.store) / "table.csv", index=False)
    Path(args.out).write_text(report(df, time.perf_counter() - t0) + "\n")
    print(f"wrote {args.out} ({len(df)} cells)")


if __name__ == "__main__":
    main()

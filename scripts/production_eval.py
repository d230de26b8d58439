"""Whether a controller beats what cars use, run the way a car would run it (issue 19).

Every controller × both surface sets × {ideal, production} sensing × {oracle, estimated}
reference, on the quarter car with the valve modulator of production ABS: the rule-based ABS
commands the valves; every other controller's torque command goes through the ECU's valve
driver (docs/production.md).  Then the same on held-out roads that nothing was tuned on.
Production sensing with the estimated reference runs once more on production hardware
(issue 34: solenoid response, the ECU's pressure estimate, a 5 ms ECU period, tyre
relaxation; :data:`abslab.workflows.standard.HARDWARE`), against the same cells on today's
ideal hardware.

Per cell: the stopping distance and its ratio to the ideal point mass braked at each
segment's μ* with the plant's drag and rolling resistance (``ideal``,
:func:`abslab.workflows.yardsticks.ideal_stop`), R13-H's ε on a uniform road, the longest
lock above 5 m/s, valve state changes and command reversals per second, the mean slip above
5 m/s, the reference speed's largest error above 5 m/s, and with the estimated reference how
many surface visits (λ* ≤ 0.3) had λ̂* within 0.03 of λ* from 0.5 s after entering to the
visit's end.

Usage:  python scripts/production_eval.py [--out docs/production-results.md]
        [--store DIR] [--workers N]   (about 100 s on two cores; resumes from the store)
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abslab.core.metrics import LOCK_SPEED, adhesion_utilisation, braking_metrics
from abslab.core.result import Result
from abslab.core.roads import get_surface
from abslab.workflows.batch import run_batch
from abslab.workflows.config import Scenario
from abslab.workflows.standard import (
    V100,
    on_hardware,
    quarter_car_tests,
    standard_tests,
    with_controller,
)
from abslab.workflows.yardsticks import adhesion_coefficients, ideal_distance

CONTROLLERS = ("none", "relay", "bang_bang", "smc", "pid", "neurofuzzy", "nf_smooth",
               "nf_gradient", "pid_valve_tuned", "neurofuzzy_valve_tuned", "pid_production",
               "neurofuzzy_production", "pid_production_tuned", "neurofuzzy_production_tuned",
               "rule_based", "rule_based_fixed", "rule_based_tuned", "five_phase")
#: The rule-based controllers (valve commands, no slip reference).
RULE_BASED = ("rule_based", "rule_based_fixed", "rule_based_tuned", "five_phase")
SLIP_CONTROLLERS = ("bang_bang", "smc", "pid", "neurofuzzy", "nf_smooth", "nf_gradient",
                    "pid_valve_tuned", "neurofuzzy_valve_tuned", "pid_production",
                    "neurofuzzy_production", "pid_production_tuned",
                    "neurofuzzy_production_tuned")
#: The production designs (issue 36) and the baselines they are held against.
PRODUCTION_DESIGNS = ("pid_production", "neurofuzzy_production", "pid_production_tuned",
                      "neurofuzzy_production_tuned")
BASELINES = ("rule_based", "rule_based_fixed", "rule_based_tuned")
#: The tests the tuned presets were tuned on (``*_tuned``; scheme.py has the command):
#: reported apart from the other standard tests and the held-out roads.
TUNING_TRAIN = ("stop-100-burckhardt-dry-asphalt", "stop-20-mf-ice-sharp",
                "stop-100-compact-snow", "mujump-high-low-realistic",
                "rough-c-100-burckhardt-wet-asphalt", "stop-20-burckhardt-snow")
#: The production layers one at a time (``abslab.core.controllers.supervisor``), on
#: production sensing, the estimated reference and production hardware: each variant is the
#: preset with some layers made inert (thresholds out of reach, no ramp, the slip filter at
#: 500 Hz) or the law's gain changed.
_INERT_SUPERVISOR = {"lock_decel": 500.0, "lock_margin": 0.5, "lock_slip": 0.99}
LAYER_VARIANTS: dict[str, tuple[str, dict[str, Any] | None, float | None]] = {
    # name: (preset, its production table (None: no layers), the law's alpha (None: as is))
    "pid_production~filters": ("pid_production", {**_INERT_SUPERVISOR, "jump_rate": 0.0},
                               None),
    "pid_production~ramp": ("pid_production", {"jump_rate": 0.5}, None),
    "neurofuzzy_production~bare": ("neurofuzzy_production", None, None),
    "neurofuzzy_production~filters": ("neurofuzzy_production",
                                      {**_INERT_SUPERVISOR, "jump_rate": 0.0}, None),
    "neurofuzzy_production~ramp": ("neurofuzzy_production", {"jump_rate": 0.5}, None),
    "neurofuzzy_production~alpha10": ("neurofuzzy_production", {}, 10.0),
}
SENSING = ("ideal", "production")
REFERENCES = ("oracle", "estimated")
PEAK_TOL, PEAK_AFTER, PEAK_MAX = 0.03, 0.5, 0.3


def _segments(*pairs: tuple[str, float]) -> list[dict[str, Any]]:
    return [{"surface": s, "start": start} for s, start in pairs]


def _heldout(name: str, description: str, speed: float, by: str,
             segments: list[dict[str, Any]], slip_ref: float | None = None) -> dict[str, Any]:
    base = copy.deepcopy(standard_tests()["stop-20-dry-asphalt"])
    base.update(name=name, description=description)
    base["initial"]["speed"] = speed
    base["road"] = {"by": by, "segments": segments}
    if slip_ref is not None:
        base["road"]["slip_ref"] = slip_ref
    return base


#: Roads built for this evaluation and used for nothing else: surfaces no standard test has
#: (concrete, wet cobblestone, ice without a peak), sequences by distance and by time.
HELDOUT = {
    "ho-wet-icepeak-concrete": _heldout(
        "ho-wet-icepeak-concrete", "100 km/h: wet asphalt, peaked ice from 15 m, dry concrete "
        "from 60 m", V100, "distance",
        _segments(("burckhardt-wet-asphalt", 0.0), ("ice-peaked", 15.0),
                  ("burckhardt-dry-concrete", 60.0))),
    "ho-snow-sharpdry": _heldout(
        "ho-snow-sharpdry", "20 m/s: snow, then sharp dry asphalt after 1.5 s", 20.0, "time",
        _segments(("burckhardt-snow", 0.0), ("mf-dry-sharp", 1.5))),
    "ho-wet-cobblestone": _heldout(
        "ho-wet-cobblestone", "20 m/s on wet cobblestone", 20.0, "time",
        _segments(("burckhardt-wet-cobblestone", 0.0))),
    "ho-concrete-sharpice": _heldout(
        "ho-concrete-sharpice", "100 km/h: dry concrete, sharp ice from 30 m", V100,
        "distance", _segments(("burckhardt-dry-concrete", 0.0), ("mf-ice-sharp", 30.0))),
    "ho-ice-nopeak": _heldout(
        "ho-ice-nopeak", "20 m/s on Burckhardt ice, which has no interior peak (the oracle "
        "reference is fixed at 0.05)", 20.0, "time",
        _segments(("burckhardt-ice", 0.0)), slip_ref=0.05),
    # issue 36: surfaces whose μ rises with slip up to the lock (the oracle reference is the
    # slip above which μ gains less than 3 %: 0.5)
    "ho-loose-gravel": _heldout(
        "ho-loose-gravel", "20 m/s on loose gravel, μ rising with slip to the lock", 20.0,
        "time", _segments(("loose-gravel", 0.0)), slip_ref=0.5),
    "ho-fresh-snow": _heldout(
        "ho-fresh-snow", "20 m/s on fresh snow, μ rising with slip to the lock", 20.0,
        "time", _segments(("fresh-snow", 0.0)), slip_ref=0.5),
}
#: The held-out roads whose μ rises with slip: stops there are judged against the locked wheel.
LOOSE = ("ho-loose-gravel", "ho-fresh-snow")


def _mu_star(surface: str) -> tuple[float, float]:
    """(λ*, μ*) of a surface; for a curve without an interior peak, its largest μ on [0, 1]."""
    curve = get_surface(surface).curve
    try:
        lam, mu = curve.peak
        return float(lam), float(mu)
    except ValueError:
        grid = np.linspace(0.0, 1.0, 10_001)
        mus = np.asarray(curve.mu(grid), dtype=float)
        i = int(np.argmax(mus))
        return float(grid[i]), float(mus[i])


def peak_visits(res: Result, sc: Scenario) -> tuple[int, int]:
    """(visits with λ* ≤ 0.3 above 5 m/s, those with λ̂* within 0.03 from 0.5 s on)."""
    seg = res["surface"].astype(int)
    fast = res["v_car"] > LOCK_SPEED
    visits = converged = 0
    for k in np.unique(seg):
        lam_star = _mu_star(sc.road.segments[k].surface)[0]
        idx = np.nonzero((seg == k) & fast)[0]
        if lam_star > PEAK_MAX or idx.size == 0:
            continue
        t0 = res.t[np.nonzero(seg == k)[0][0]]
        late = idx[res.t[idx] >= t0 + PEAK_AFTER]
        if late.size == 0:
            continue
        visits += 1
        converged += int(np.all(np.abs(res["peak_slip_hat"][late] - lam_star) <= PEAK_TOL))
    return visits, converged


def cell_metrics(res: Result, sc: Scenario) -> dict[str, Any]:
    """One cell's row (a module-level function, for the worker processes)."""
    m = braking_metrics(res)
    test, _, ctrl = sc.name.partition("/")
    fast = res["v_car"] > LOCK_SPEED
    ideal = ideal_distance(sc)
    estimated = sc.sensors.reference == "estimated"
    visits, converged = peak_visits(res, sc) if estimated else (0, 0)
    uniform = len(sc.road.segments) == 1
    return {
        "test": test, "controller": ctrl, "sensing": sc.sensors.preset or "ideal",
        "hardware": "production" if sc.sim.control_period is not None else "ideal",
        "reference": sc.sensors.reference, "status": res.status,
        "stop_distance": m["stop_distance"], "ideal": ideal,
        "ratio": m["stop_distance"] / ideal if res.terminated else math.nan,
        "longest_lock_s": m["longest_lock_s"], "lockup_time_fast": m["lockup_time_fast"],
        "switches_per_s": m["switches_per_s"], "reversals_per_s": m["reversals_per_s"],
        "mean_slip": float(np.mean(res["slip"][fast])) if fast.any() else math.nan,
        "v_err_max": float(np.max(np.abs(res["v_meas"][fast] - res["v_car"][fast])))
        if fast.any() else math.nan,
        "peak_visits": visits, "peak_converged": converged,
        "epsilon": adhesion_utilisation(res, adhesion_coefficients(sc)) if uniform
        else math.nan,
    }


def cells(tests: dict[str, dict[str, Any]]) -> list[Scenario]:
    """Every controller on every test, each sensing and reference, on the valves."""
    out = []
    for name, test in tests.items():
        for sensing in SENSING:
            for ref in REFERENCES:
                t = copy.deepcopy(test)
                t["name"] = f"{name}~{sensing}~{ref}"
                t.setdefault("sensors", {})["reference"] = ref
                for c in CONTROLLERS:
                    out.append(with_controller(t, c, None, sensing, "valves"))
                    if sensing == "production" and ref == "estimated":
                        out.append(on_production(out[-1]))
    return out


def layer_cells(tests: dict[str, dict[str, Any]]) -> list[Scenario]:
    """The production layers' variants (:data:`LAYER_VARIANTS`) on every test.

    Production sensing, the estimated reference, production hardware.
    """
    out = []
    for name, test in tests.items():
        t = copy.deepcopy(test)
        t["name"] = f"{name}~production~estimated"
        t.setdefault("sensors", {})["reference"] = "estimated"
        for variant, (preset, layers, alpha) in LAYER_VARIANTS.items():
            sc = on_production(with_controller(t, preset, None, "production", "valves"))
            d = sc.model_dump(mode="json", exclude_none=True)
            d["controller"].pop("production", None)
            if layers is not None:
                d["controller"]["production"] = layers
            if alpha is not None:
                d["controller"]["network"]["learning"]["alpha"] = alpha
            d["name"] = f"{d['name'].partition('/')[0]}/{variant}"
            out.append(Scenario.model_validate(d))
    return out


def on_production(sc: Scenario) -> Scenario:
    """The cell ``sc`` on production hardware (its name marked ``~hw``)."""
    d = on_hardware(sc.model_dump(mode="json", exclude_none=True), "production")
    test, _, ctrl = d["name"].partition("/")
    d["name"] = f"{test}~hw/{ctrl}"
    return Scenario.model_validate(d)


def run(store: Path, workers: int | None) -> pd.DataFrame:
    """The grid's rows, from the store where they are (it resumes)."""
    std = quarter_car_tests()
    sets = {n: ("paper" if n in standard_tests("paper") else "realistic") for n in std}
    grid = cells(std) + cells(HELDOUT) + layer_cells({**std, **HELDOUT})
    br = run_batch(grid, workers=workers, progress=True, metrics_fn=cell_metrics, store=store)
    df = pd.DataFrame(br.rows)
    df["test"] = df["test"].str.split("~").str[0]
    df["set"] = df["test"].map(lambda n: sets.get(n, "held-out"))
    return df


def _fmt(v: float, nd: int = 2) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{nd}f}"


def headline(df: pd.DataFrame) -> list[str]:
    """Per controller and set, production sensing + estimated reference against the ideal."""
    lines = ["| set | controller | ratio, ideal sensing + oracle (median / max) | ratio, "
             "production + estimated (median / max) | longest lock > 5 m/s [s] | valve "
             "changes / s | command reversals / s | λ̂* visits converged |",
             "|---|---|---|---|---|---|---|---|"]
    for st in ("paper", "realistic", "held-out"):
        for c in CONTROLLERS:
            a = df[(df.set == st) & (df.controller == c) & (df.sensing == "ideal")
                   & (df.reference == "oracle")]
            b = df[(df.set == st) & (df.controller == c) & (df.sensing == "production")
                   & (df.reference == "estimated")]
            if a.empty or b.empty:
                continue
            vis, conv = int(b.peak_visits.sum()), int(b.peak_converged.sum())
            lines.append(
                f"| {st} | {c} | {_fmt(a.ratio.median())} / {_fmt(a.ratio.max())} | "
                f"{_fmt(b.ratio.median())} / {_fmt(b.ratio.max())} | "
                f"{_fmt(b.longest_lock_s.max())} | {_fmt(b.switches_per_s.mean(), 0)} | "
                f"{_fmt(b.reversals_per_s.mean(), 0)} | "
                f"{f'{conv}/{vis}' if vis and c in SLIP_CONTROLLERS else '–'} |")
    return lines


def targets(df: pd.DataFrame) -> list[str]:
    """The issue's targets, counted (production sensing, estimated reference, valves)."""
    prod = df[(df.sensing == "production") & (df.reference == "estimated")]
    ideal = df[(df.sensing == "ideal") & (df.reference == "oracle")].set_index(
        ["test", "controller"])
    lines = ["| controller | no lock > 0.1 s above 5 m/s (standard) | distance within 5 % of "
             "ideal+oracle (standard) | within 10 % (held-out) | valve changes ≤ 50/s | "
             "reversals ≤ 50/s |", "|---|---|---|---|---|---|"]
    for c in (*SLIP_CONTROLLERS, *RULE_BASED):
        p = prod[prod.controller == c]
        std, ho = p[p.set != "held-out"], p[p.set == "held-out"]

        def within(rows: pd.DataFrame, tol: float, c: str = c) -> str:
            ok = sum(1 for _, r in rows.iterrows()
                     if (r.test, c) in ideal.index and r.stop_distance
                     <= (1 + tol) * ideal.loc[(r.test, c)].stop_distance)
            return f"{ok}/{len(rows)}"
        lines.append(
            f"| {c} | {int((std.longest_lock_s <= 0.1).sum())}/{len(std)} | "
            f"{within(std, 0.05)} | {within(ho, 0.10)} | "
            f"{int((p.switches_per_s <= 50).sum())}/{len(p)} | "
            f"{int((p.reversals_per_s <= 50).sum())}/{len(p)} |")
    return lines


def _gm(ratios: pd.Series) -> str:
    """The geometric mean of the finite ratios, and how many runs did not stop."""
    ok = ratios[np.isfinite(ratios)]
    miss = len(ratios) - len(ok)
    gm = float(np.exp(np.log(ok).mean())) if len(ok) else math.nan
    return _fmt(gm) + (f" ({miss} did not stop)" if miss else "")


def _on_hw(full: pd.DataFrame) -> pd.DataFrame:
    """The cells of production sensing, the estimated reference and production hardware."""
    return full[(full.sensing == "production") & (full.reference == "estimated")
                & (full.hardware == "production")]


def _groups(p: pd.DataFrame) -> str:
    """Geometric-mean ratios: the tuning set / the other standard tests / the held-out roads."""
    train = p.test.isin(TUNING_TRAIN)
    std = (p.set != "held-out") & ~train
    return " / ".join(_gm(p[m].ratio) for m in (train, std, p.set == "held-out"))


def production_targets(full: pd.DataFrame) -> list[str]:
    """Issue 36's targets for the production designs, counted on production hardware.

    Production sensing, the estimated reference; every test (standard and held-out).
    """
    cells = _on_hw(full)
    base = {b: cells[cells.controller == b].set_index("test").stop_distance
            for b in BASELINES}
    lines = ["| controller | no lock > 0.1 s above 5 m/s (longest) | ratio to the ideal, "
             "geometric mean: tuning set / other standard / held-out roads | shorter than "
             "rule_based | shorter than rule_based_fixed | valve changes / s (median) |",
             "|---|---|---|---|---|---|"]
    for c in (*PRODUCTION_DESIGNS, "pid", "neurofuzzy", *BASELINES):
        p = cells[cells.controller == c]
        if not len(p):
            continue

        def shorter(b: str, p: pd.DataFrame = p, c: str = c) -> str:
            if c == b:
                return "–"
            d = p.set_index("test").stop_distance
            both = d.index.intersection(base[b].index)
            won = int(sum(1 for t in both if d[t] < base[b][t]))
            return f"{won}/{len(both)} ({100 * won / max(len(both), 1):.0f} %)"
        lines.append(
            f"| {c} | {int((p.longest_lock_s <= 0.1).sum())}/{len(p)} "
            f"({p.longest_lock_s.max():.2f} s) | {_groups(p)} | "
            f"{shorter('rule_based')} | {shorter('rule_based_fixed')} | "
            f"{p.switches_per_s.median():.0f} |")
    return lines


#: How :func:`layers_table` names each row.
LAYER_ROWS = (
    ("pid", "PID, bare (the quarter car's gains)"),
    ("pid_production~filters", "+ filtered slip (100 Hz)"),
    ("pid_production", "+ lock supervisor: `pid_production`"),
    ("pid_production~ramp", "+ μ-jump ramp (0.5 of the range per second)"),
    ("neurofuzzy", "the paper's scheme, bare (α = 10)"),
    ("neurofuzzy_production~bare", "bare, α = 1"),
    ("neurofuzzy_production~filters", "α = 1 + filtered slip"),
    ("neurofuzzy_production", "α = 1 + lock supervisor: `neurofuzzy_production`"),
    ("neurofuzzy_production~ramp", "α = 1 + μ-jump ramp (0.5 of the range per second)"),
    ("neurofuzzy_production~alpha10", "every layer, α = 10"),
)


def layers_table(full: pd.DataFrame) -> list[str]:
    """What each production layer costs or saves, one added at a time (production hardware)."""
    cells = _on_hw(full)
    lines = ["| controller and layers | locks > 0.1 s above 5 m/s (longest) | ratio, "
             "geometric mean: tuning set / other standard / held-out roads | valve changes "
             "/ s (median) |",
             "|---|---|---|---|"]
    for c, label in LAYER_ROWS:
        p = cells[cells.controller == c]
        if not len(p):
            continue
        lines.append(f"| {label} | {int((p.longest_lock_s > 0.1).sum())} of {len(p)} "
                     f"({p.longest_lock_s.max():.2f} s) | {_groups(p)} "
                     f"| {p.switches_per_s.median():.0f} |")
    return lines


def hardware_table(df: pd.DataFrame) -> list[str]:
    """Per controller and set: today's ideal hardware against production hardware.

    Production sensing, estimated reference: the stopping distance over the ideal point mass
    (median / worst), the cells with a lock above 5 m/s longer than 0.1 s and the longest,
    and the valve changes per second (mean; range).
    """
    cells = df[(df.sensing == "production") & (df.reference == "estimated")]
    lines = ["| set | controller | ratio today (median / worst) | ratio on production hardware "
             "| locks > 0.1 s today | on production hardware (longest) | valve changes / s "
             "today | on production hardware |", "|---|---|---|---|---|---|---|---|"]
    for st in ("standard", "held-out"):
        for c in CONTROLLERS:
            sub = cells[(cells.controller == c) & ((cells.set == "held-out") == (st == "held-out"))]
            a, b = sub[sub.hardware == "ideal"], sub[sub.hardware == "production"]
            if a.empty or b.empty:
                continue

            def locks(rows: pd.DataFrame) -> str:
                return f"{int((rows.longest_lock_s > 0.1).sum())} of {len(rows)}"
            lines.append(
                f"| {st} | {c} | {_fmt(a.ratio.median())} / {_fmt(a.ratio.max())} | "
                f"{_fmt(b.ratio.median())} / {_fmt(b.ratio.max())} | {locks(a)} | "
                f"{locks(b)} ({_fmt(b.longest_lock_s.max())} s) | "
                f"{_fmt(a.switches_per_s.mean(), 0)} ({_fmt(a.switches_per_s.min(), 0)}-"
                f"{_fmt(a.switches_per_s.max(), 0)}) | {_fmt(b.switches_per_s.mean(), 0)} "
                f"({_fmt(b.switches_per_s.min(), 0)}-{_fmt(b.switches_per_s.max(), 0)}) |")
    return lines


def epsilon_table(df: pd.DataFrame) -> list[str]:
    """R13-H's ε per controller on the uniform roads, production sensing + estimated reference.

    Production hardware; the standard tests and the held-out roads apart: the lowest and the
    median, and how many reach 0.75 (the regulation) and 0.85 (issue 36's target).
    """
    cells = _on_hw(df)
    cells = cells[cells.epsilon.notna()]
    lines = ["| set | controller | ε lowest | ε median | ≥ 0.75 | ≥ 0.85 |",
             "|---|---|---|---|---|---|"]
    for st in ("standard", "held-out"):
        for c in CONTROLLERS:
            sub = cells[(cells.controller == c) & ((cells.set == "held-out") == (st == "held-out"))]
            if sub.empty or c == "none":
                continue
            e = sub.epsilon
            lines.append(f"| {st} | {c} | {_fmt(e.min())} | {_fmt(e.median())} | "
                         f"{int((e >= 0.75).sum())} of {len(e)} | "
                         f"{int((e >= 0.85).sum())} of {len(e)} |")
    return lines


def loose_table(df: pd.DataFrame) -> list[str]:
    """On the loose roads: each controller's stop over the locked wheel's (``none``).

    Production sensing, estimated reference, production hardware (issue 36's target: at most
    1.3× the locked wheel).
    """
    cells = _on_hw(df)
    cells = cells[cells.test.isin(LOOSE)]
    piv = cells.pivot_table(index="test", columns="controller", values="stop_distance",
                            aggfunc="first")
    if piv.empty or "none" not in piv.columns:
        return ["(no cells)"]
    cols = [c for c in CONTROLLERS if c in piv.columns and c != "none"]
    lines = ["| test | locked wheel [m] | " + " | ".join(cols) + " |",
             "|---|---|" + "---|" * len(cols)]
    for t in LOOSE:
        if t in piv.index:
            locked = piv.loc[t, "none"]
            lines.append(f"| {t} | {_fmt(locked, 1)} | " + " | ".join(
                _fmt(piv.loc[t, c] / locked) for c in cols) + " |")
    return lines


def per_test(df: pd.DataFrame, sensing: str, ref: str) -> list[str]:
    """Stopping distance [m] per test and controller."""
    sub = df[(df.sensing == sensing) & (df.reference == ref)]
    piv = sub.pivot_table(index="test", columns="controller", values="stop_distance",
                          aggfunc="first")
    order = [t for t in [*quarter_car_tests(), *HELDOUT] if t in piv.index]
    cols = [c for c in CONTROLLERS if c in piv.columns]
    lines = ["| test | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for t in order:
        lines.append(f"| {t} | " + " | ".join(_fmt(piv.loc[t, c], 1) for c in cols) + " |")
    return lines


def main() -> None:
    """Run the grid (resuming from the store) and write the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/production-results.md")
    ap.add_argument("--store", default="production-eval")
    ap.add_argument("--workers", type=int, default=None)
    a = ap.parse_args()
    t0 = time.perf_counter()
    full = run(Path(a.store), a.workers)
    took = time.perf_counter() - t0
    Path(a.store, "table.csv").write_text(full.to_csv(index=False))
    df = full[full.hardware == "ideal"]  # today's hardware: every table but the hardware ones
    hw = full[full.hardware == "production"]
    text = ["# Production ABS: the comparison (generated)", "",
            f"Generated by `python scripts/production_eval.py` ({len(full):,} cells; this "
            f"run took {took:.0f} s on {os.cpu_count()} cores, less the cells it found in "
            "its store); every cell's row is in the store's `table.csv` (`--store`, default "
            "`production-eval/`). The choices behind it are in "
            "[production.md](production.md).", "",
            "Quarter car, valve modulator; ratios are stopping distance over the ideal point "
            "mass braked at each segment's μ* with the quarter car's own drag and rolling "
            "resistance, to the run's stop speed (`abslab.workflows.yardsticks.ideal_stop`; "
            "the earlier yardstick had neither, and flattered every low-μ stop by 5-38 %). "
            "The held-out roads were built for this evaluation and nothing was tuned on "
            "them. `rule_based` is the production baseline with its adaptations (road "
            "recognition, high-slip mode, single dump on low μ, rough-road widening; "
            "[production.md](production.md)); `rule_based_fixed` is the one calibration of "
            "issues 19-35, and `rule_based_tuned` the adaptive cycle tuned with the "
            "production designs.", "",
            "## Headline", "", *headline(df), "",
            "## On production hardware (issue 34)", "",
            "Production sensing, estimated reference: the same cells on today's ideal "
            "hardware (valves that switch at once, the controller every 0.5 ms sample, a tyre "
            "without lag, the driver told the true caliper pressure) and on production "
            "hardware (solenoids that take 2-2.5 ms, a 5 ms ECU period with the valve pulses "
            "timed within it, the ECU's own pressure estimate, tyre relaxation 0.15 m; "
            "[production.md](production.md)). The held-out roads apart.", "",
            *hardware_table(full), "",
            "### The production designs against the issue's targets (issue 36)", "",
            "Production sensing, estimated reference, production hardware, every test "
            "(standard and held-out). `pid_production` and `neurofuzzy_production` are PID "
            "and the paper's scheme inside the production layers "
            "(`abslab.core.controllers.supervisor`); `*_tuned` are them and the adaptive "
            "baseline tuned with equal budgets on the tuning set "
            f"({', '.join(TUNING_TRAIN)}), reported apart. The targets: no lock anywhere, "
            "within 10 % of the ideal on the held-out roads, shorter than the baseline on 70 % "
            "of the tests, at most 150 valve changes per second.", "",
            *production_targets(full), "",
            "### What each production layer costs or saves", "",
            "The same cells, the layers added one at a time to the same gains and law (the "
            "others inert).", "", *layers_table(full), "",
            "### Adhesion utilisation ε (UN R13-H Annex 6) on production hardware", "",
            "z_AL over 45 → 15 km/h in the run; k measured on the same quarter car braked "
            "without ABS at its best constant torque (Annex 6, Appendix 2; "
            "`abslab.workflows.yardsticks`). Uniform roads only.", "",
            *epsilon_table(full), "",
            "### Where μ rises with slip: the stop over the locked wheel's", "",
            "Production hardware; the locked wheel is `none` (the brake at its full torque).",
            "", *loose_table(full), "",
            "### Stopping distance [m] on production hardware", "",
            *per_test(hw, "production", "estimated"), "",
            "## The issue's targets (production sensing, estimated reference)", "",
            *targets(df), "",
            "## Stopping distance [m]: production sensing, estimated reference", "",
            *per_test(df, "production", "estimated"), "",
            "## Stopping distance [m]: production sensing, oracle reference", "",
            *per_test(df, "production", "oracle"), "",
            "## Stopping distance [m]: ideal sensing, oracle reference", "",
            *per_test(df, "ideal", "oracle"), ""]
    failed = full[~full.status.isin(["terminated"])]
    if len(failed):
        text += ["## Cells that did not stop", "",
                 *[f"- {r.test} / {r.controller} / {r.sensing} / {r.reference} / "
                   f"{r.hardware} hardware: {r.status}" for r in failed.itertuples()], ""]
    Path(a.out).write_text("\n".join(text))
    print(f"wrote {a.out} ({len(full)} cells)")


if __name__ == "__main__":
    main()

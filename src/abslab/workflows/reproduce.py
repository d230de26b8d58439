"""``abslab reproduce``: the paper's simulation study, its figures, metrics and report."""

from __future__ import annotations

import contextlib
import functools
import math
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from abslab.core.controllers.scheme import NeuroFuzzyConfig
from abslab.core.fuzzy import Layout
from abslab.core.metrics import braking_metrics, learning_metrics, sliding_line_distance
from abslab.core.result import (
    Result,
    atomic_write,
    default_out,
    md_cell,
    prepare_output_dir,
    strict_json,
)
from abslab.reporting.plotting import plot_control, plot_network, plot_phase, plot_slip
from abslab.workflows.config import Scenario
from abslab.workflows.scenarios import get_scenario, run_scenario
from abslab.workflows.theorem import theorem_check

#: Thresholds with which the paper's qualitative claims are stated as numbers (docs/paper.md).
PD_SHARE_MAX = 0.25          # "zero output from the PD controller" after learning
BAND_REL_MAX = 0.05          # from 0.1 s after t_h, τc stays within 5 % of |τc(0)|
SETTLED_MIN = 0.2            # s of settled time a road phase needs for the band claim
PHASE_SHRINK = 0.2           # distance to S_p = 0 in [0.11, 0.22] s below 20 % of the start
CHANGE_WINDOW = 0.05         # s after each road change excluded from "after learning"


def _phase_shrink(res: Result, chi: float) -> float:
    d = sliding_line_distance(res, chi, 0.22)
    t = res.t[res.t <= 0.22]
    late = d[t >= 0.11]
    start = float(d[1:6].max()) if len(d) > 6 else float(d.max())
    return float(late.max() / start) if start > 0 else math.nan


def evaluate(results: dict[str, Result], nf_scenario: Scenario) -> dict[str, Any]:
    """Metrics of each run, learning metrics and the theorem check of the neuro-fuzzy run."""
    c = nf_scenario.controller
    if not isinstance(c, NeuroFuzzyConfig):
        raise TypeError("the neuro-fuzzy scenario must have a neurofuzzy controller")
    chi = c.kp / c.kd
    out: dict[str, Any] = {}
    for label, r in results.items():
        m = braking_metrics(r)
        if "ctrl.tau_n" in r.signals and label == "neuro-fuzzy":
            m["learning"] = learning_metrics(r, window=CHANGE_WINDOW)
            lay = Layout(c.network.I, c.network.J)
            m["theorem"] = theorem_check(r, lay, c.network.learning.alpha)
            m["theorem_first_phase"] = theorem_check(
                r, lay, c.network.learning.alpha, first_phase_only=True
            )
        m["phase_distance_ratio"] = _phase_shrink(r, chi)
        out[label] = m
    return out


def claims(metrics: dict[str, Any]) -> list[dict[str, Any]]:
    """The paper's claims, each with the number measured and whether it holds."""
    pid, nf = metrics["PID alone"], metrics["neuro-fuzzy"]
    lm = nf["learning"]
    th = nf["theorem"]
    settled = [p["band_rel"] for p in lm["band_by_phase"].values()
               if p["settled_duration"] >= SETTLED_MIN]
    band = max(settled) if settled else math.nan
    rows = [
        {
            "claim": "NFFC improves on PID alone (Fig. 3)",
            "measure": "slip IAE, neuro-fuzzy / PID",
            "value": nf["iae"] / pid["iae"], "holds": nf["iae"] < pid["iae"],
        },
        {
            "claim": "learning error τc reaches zero in finite time t_h (Theorem 1)",
            "measure": "t_h [s]", "value": lm["t_h"], "holds": math.isfinite(lm["t_h"]),
        },
        {
            "claim": "... and stays in a small neighbourhood (sliding motion)",
            "measure": f"max |τc| / |τc(0)| from t_h + 0.1 s, phases settled ≥ {SETTLED_MIN} s",
            "value": band, "holds": band < BAND_REL_MAX,
        },
        {
            "claim": "NFFC takes over; PD output ≈ 0 except at road changes (Fig. 4)",
            "measure": "mean|τc| / mean|τ| after t_h, outside road changes",
            "value": lm["pd_share"], "holds": lm["pd_share"] < PD_SHARE_MAX,
        },
        {
            "claim": "... PD output nonzero when the road changes",
            "measure": f"mean|τc| / mean|τ| within {CHANGE_WINDOW} s after a change",
            "value": lm["pd_share_near_changes"],
            "holds": lm["pd_share_near_changes"] > lm["pd_share"],
        },
        {
            "claim": "reaching condition τc·τ̇c < 0 before t_h",
            "measure": "share of samples before t_h", "value": lm["reaching_fraction"],
            "holds": lm["reaching_fraction"] > 0.5,
        },
        {
            "claim": "S_p = 0 is attracting in the first 0.22 s (Fig. 5)",
            "measure": "max distance to S_p=0 in [0.11, 0.22] s / at start",
            "value": nf["phase_distance_ratio"], "holds": nf["phase_distance_ratio"] < PHASE_SHRINK,
        },
        *[
            {
                "claim": f"α satisfies condition (19), bounds {how}, {t['window']}",
                "measure": "α required by (19)", "value": t[key]["alpha_required_eq19"],
                "holds": t[key]["eq19_satisfied"],
            }
            for t in (nf["theorem_first_phase"], th)
            for key, how in (("eq25", "by (25)"), ("measured", "measured"))
        ],
    ]
    if "neuro-fuzzy, quarter car" in metrics:
        q, qp = metrics["neuro-fuzzy, quarter car"], metrics["PID alone, quarter car"]
        rows.append({
            "claim": "the improvement carries over to the quarter car (beyond the paper)",
            "measure": "slip IAE on the quarter car, neuro-fuzzy / PID",
            "value": q["iae"] / qp["iae"], "holds": q["iae"] < qp["iae"],
        })
    if "neuro-fuzzy, large initial error" in metrics:
        le = metrics["neuro-fuzzy, large initial error"]
        lp = metrics["PID alone, large initial error"]
        rows.append({
            "claim": "handles a large initial error (abstract)",
            "measure": "slip IAE from λ(0) = 0.9, neuro-fuzzy / PID",
            "value": le["iae"] / lp["iae"],
            "holds": le["status"] == "terminated" and le["iae"] < lp["iae"],
        })
    return rows


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if math.isinf(v) else f"{v:.4g}")
    return str(v)


def metrics_table(metrics: dict[str, Any]) -> str:
    """Markdown table of the headline metrics of each run."""
    cols = ["status", "stop_time", "stop_distance", "iae", "ise", "rmse", "reversals_per_s",
            "command_tv_per_s"]
    lines = ["| run | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for label, m in metrics.items():
        lines.append(f"| {md_cell(label)} | " + " | ".join(_fmt(m[c]) for c in cols) + " |")
    return "\n".join(lines)


def phase_table(metrics: dict[str, Any]) -> str:
    """Markdown table of the slip IAE per road phase."""
    phases = list(next(iter(metrics.values()))["phases"])
    lines = ["| run | " + " | ".join(f"IAE {p}" for p in phases) + " |",
             "|---" * (len(phases) + 1) + "|"]
    for label, m in metrics.items():
        lines.append(f"| {label} | " + " | ".join(
            _fmt(m["phases"].get(p, {}).get("iae", math.nan)) for p in phases) + " |")
    return "\n".join(lines)


def chattering_table(metrics: dict[str, Any]) -> str:
    """Markdown table of the brake command's chattering per run and road phase."""
    lines = ["| run | phase | reversals/s | command TV/s | dominant frequency [Hz] |",
             "|---|---|---|---|---|"]
    for label, m in metrics.items():
        lines.append(f"| {label} | whole run | {_fmt(m['reversals_per_s'])} | "
                     f"{_fmt(m['command_tv_per_s'])} | {_fmt(m['dominant_hz'])} |")
        for ph, d in m["phases"].items():
            lines.append(f"| | {ph} | {_fmt(d['reversals_per_s'])} | "
                         f"{_fmt(d['command_tv_per_s'])} | {_fmt(d['dominant_hz'])} |")
    return "\n".join(lines)


def _chatter(m: dict[str, Any]) -> dict[str, Any]:
    return {"reversals/s": m["reversals_per_s"], "command TV/s": m["command_tv_per_s"],
            "dominant frequency [Hz]": m["dominant_hz"]}


def _theorem_lines(th: dict[str, Any]) -> list[str]:
    b = th["bounds"]
    lines = [
        f"### Bounds over the {th['window']} (to t = {_fmt(th['window_end'])} s)", "",
        ", ".join(f"{k} = {_fmt(v)}" for k, v in b.items()), "",
        f"- learning gain α = {_fmt(th['alpha'])}; |τc(0)| = {_fmt(th['tau_c0_abs'])}; "
        f"measured t_h = {_fmt(th['t_h_measured'])} s",
    ]
    for label in ("eq25", "measured"):
        d = th[label]
        lines.append(
            f"- B_r, B_q {'by (25)' if label == 'eq25' else 'measured'}: 1 − 8 B_q B_f = "
            f"{_fmt(d['1-8BqBf'])}; (19) requires α > {_fmt(d['alpha_required_eq19'])}: "
            f"{'satisfied' if d['eq19_satisfied'] else 'NOT satisfied'}; "
            + (f"predicted t_h ≤ {_fmt(d['t_h_bound'])} s" if math.isfinite(d["t_h_bound"])
               else "no finite bound on t_h (the condition fails)")
        )
    return [*lines, ""]


def report_md(metrics: dict[str, Any], rows: list[dict[str, Any]], nf_sc: Scenario) -> str:
    """The report that sets the measured numbers against the paper's claims."""
    nf = metrics["neuro-fuzzy"]
    lines = [
        "# abslab reproduce: the paper's simulation study",
        "",
        f"Scenario `{nf_sc.name}`: {nf_sc.description}.",
        "",
        "## Runs", "", metrics_table(metrics), "", phase_table(metrics), "",
        "## What the network learned", "",
        "![network](fig7_network.png)", "",
        "Membership functions and rule surface τn(x1, x2) of the neuro-fuzzy run before "
        "(first sample) and after (last sample), and the parameters' trajectories.", "",
        "## Chattering of the brake command", "",
        "Direction reversals of the applied command per second (moves above 0.1 % of the "
        "command range), its total variation per second (command units per second) and the "
        "dominant frequency of its spectrum.  The paper reports none of these.", "",
        chattering_table(metrics), "",
        "## The paper's claims, as numbers", "",
        "| claim | measure | value | holds |", "|---|---|---|---|",
        *[f"| {md_cell(r['claim'])} | {md_cell(r['measure'])} | {_fmt(r['value'])} | "
          f"{'yes' if r['holds'] else '**no**'} |" for r in rows],
        "",
        "## Theorem 1 on this run", "",
        *_theorem_lines(nf["theorem_first_phase"]),
        *_theorem_lines(nf["theorem"]),
        "Condition (19) is sufficient, not necessary: where it fails, the convergence seen",
        "above is not covered by the theorem's guarantee. (25) divides by B_σ, an upper",
        "bound on σ, so it is no upper bound on r and q; the measured maxima of (24) are the",
        "honest figures. (19) is written with B_τ, the proof's (29)-(30) with B_τ̇; the t_h",
        "bound here uses B_τ̇ as in (29). See docs/paper.md.",
        "",
    ]
    return "\n".join(lines)


def html_report(d: Path, results: dict[str, Result], metrics: dict[str, Any],
                rows: list[dict[str, Any]], chi: float) -> Path:
    """``report.html``: Figs. 3-5, the quarter car, the network, tables, claims, manifest."""
    from abslab.reporting.html_report import (
        HtmlReport,
        fig_control,
        fig_network,
        fig_phase,
        fig_slip,
    )

    main = {k: results[k] for k in ("PID alone", "neuro-fuzzy")}
    qc = {k.removesuffix(", quarter car"): results[k]
          for k in ("PID alone, quarter car", "neuro-fuzzy, quarter car")}
    rep = HtmlReport("abslab: the paper's simulation study, reproduced",
                     "Neuro-fuzzy control of ABS with a VSS-based learning algorithm: 20 m/s, "
                     "Ts = 0.5 ms, rough ice → compact snow → dry asphalt")
    rep.heading("The paper's claims, as numbers")
    rep.claims(rows)
    rep.heading("Metrics")
    cols = ["status", "stop_time", "stop_distance", "iae", "ise", "rmse", "reversals_per_s",
            "command_tv_per_s"]
    rep.table([{"run": k} | {c: m[c] for c in cols} for k, m in metrics.items()],
              ["run", *cols])
    # every table of report.md, in the same order
    phases = list(next(iter(metrics.values()))["phases"])
    rep.table([{"run": k} | {f"IAE {p}": m["phases"].get(p, {}).get("iae", math.nan)
                             for p in phases} for k, m in metrics.items()],
              ["run", *(f"IAE {p}" for p in phases)])
    rep.heading("Chattering of the brake command")
    rep.text("Direction reversals of the applied command per second (moves above 0.1 % of "
             "the command range), its total variation per second (command units per second) "
             "and the dominant frequency of its spectrum.  The paper reports none of these.")
    chatter = []
    for k, m in metrics.items():
        chatter.append({"run": k, "phase": "whole run", **_chatter(m)})
        chatter += [{"run": "", "phase": ph, **_chatter(d)} for ph, d in m["phases"].items()]
    rep.table(chatter, ["run", "phase", "reversals/s", "command TV/s",
                        "dominant frequency [Hz]"])
    rep.heading("Theorem 1 on this run")
    nf = metrics["neuro-fuzzy"]
    for th in (nf["theorem_first_phase"], nf["theorem"]):
        lines = [line for line in _theorem_lines(th) if line]
        rep.text(lines[0].removeprefix("### "))
        for line in lines[1:]:
            rep.text(line.removeprefix("- "))
    rep.heading("Figures")
    rep.figure(fig_slip(main), "Slip of PID alone and of the neuro-fuzzy scheme with the "
                               "reference; dotted lines: road changes.  Click a legend "
                               "item to hide or show its trace.")
    rep.figure(fig_control(main), "The brake command and the scheme's signals: the pure "
                                  "sign law's chattering is visible on zooming in.")
    rep.figure(fig_phase(main, chi), "The error's phase plane and the sliding line S_p = 0.")
    rep.figure(fig_slip(qc, "The same study on the quarter car"), "")
    rep.figure(fig_network(results["neuro-fuzzy"]), "Dashed: before the run; solid: after.")
    rep.heading("Data")
    rep.files(sorted(d.glob("signals_*.parquet")) + sorted(d.glob("signals_*.csv"))
              + [d / "metrics.json", d / "report.md"], d)
    rep.manifest(results["neuro-fuzzy"].manifest())
    return rep.write(d / "report.html")


def _draw(d: Path, name: str, plot: Callable[..., Any], args: tuple[Any, ...]) -> None:
    fig = plot(*args)
    atomic_write(d / name, functools.partial(fig.savefig, dpi=120, format="png"))
    plt.close(fig)


@contextlib.contextmanager
def _side_process() -> Iterator[Any]:
    """A forked worker process beside this one, or None.

    None on one core, without ``fork``, or when this process runs other threads (a fork then
    could copy a lock another thread holds, and the child would hang instead of failing).
    """
    import multiprocessing as mp
    import threading

    if ((os.cpu_count() or 1) < 2 or "fork" not in mp.get_all_start_methods()
            or threading.active_count() > 1):
        yield None
        return
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(1, mp_context=mp.get_context("fork"))
    try:
        yield pool
    finally:
        pool.shutdown()


def _timed_run(sc: Scenario) -> tuple[Result, float]:
    t0 = time.perf_counter()
    return run_scenario(sc), time.perf_counter() - t0


def _draw_figures(d: Path, figures: list[tuple[str, Callable[..., Any], tuple[Any, ...]]]
                  ) -> None:
    """Draw and write the figures, the last ones in a forked process beside this one.

    Rendering is most of a warm ``reproduce`` (2.6 of 4.6 s here); on a machine with two or
    more cores and ``fork`` (Linux) a second process draws half of them meanwhile.  Where
    that is not possible, or the child fails, every figure is drawn here.
    """
    with _side_process() as pool:
        if pool is None:
            for f in figures:
                _draw(d, *f)
            return
        split = len(figures) // 2
        later = [pool.submit(_draw, d, *f) for f in figures[split:]]
        for f in figures[:split]:
            _draw(d, *f)
        for f, fut in zip(figures[split:], later, strict=True):
            try:
                fut.result()
            except Exception:  # the child died or failed: draw that figure here
                _draw(d, *f)


def reproduce(out: str | Path | None = None, *, large_error: bool = True,
              progress: Callable[[str], None] | None = print,
              html: bool = False) -> dict[str, Any]:
    """Run PID alone and the neuro-fuzzy scheme on the paper scenario and write all outputs.

    Writes ``fig3_slip.png``, ``fig4_control.png``, ``fig5_phase.png``, the signals of every
    run (Parquet and CSV) with manifests, ``metrics.json`` and ``report.md`` into ``out``;
    with ``html``, also the interactive ``report.html``.  Returns the metrics.
    """
    if html:
        from abslab.reporting.html_report import plotly_go

        plotly_go()  # fail before the runs if Plotly is missing
    d = prepare_output_dir(default_out("reproduce") if out is None else out)
    say = progress or (lambda _s: None)
    nf_sc = get_scenario("paper")
    plan = {"PID alone": get_scenario("paper-pid"), "neuro-fuzzy": nf_sc}
    if large_error:
        plan["neuro-fuzzy, large initial error"] = get_scenario("paper-large-error")
        plan["PID alone, large initial error"] = get_scenario("paper-large-error").model_copy(
            update={"controller": get_scenario("paper-pid").controller,
                    "name": "paper-large-error-pid"})
    plan["PID alone, quarter car"] = get_scenario("paper-quarter-car-pid")
    plan["neuro-fuzzy, quarter car"] = get_scenario("paper-quarter-car")
    results: dict[str, Result] = {}
    say(f"reproducing the paper's study into {d}/: {len(plan)} runs, then the figures, "
        "metrics and report")
    # Each plant has its own compiled loop: the quarter car's runs go to a process beside
    # this one, so that on a cold start the two plants' loops compile at the same time.
    with _side_process() as pool:
        beside = ({label: pool.submit(_timed_run, sc) for label, sc in plan.items()
                   if sc.plant.kind != nf_sc.plant.kind} if pool is not None else {})
        for label, sc in plan.items():
            try:
                r, wall = beside[label].result() if label in beside else _timed_run(sc)
            except Exception:  # the side process died: run it here
                r, wall = _timed_run(sc)
            r.save(d, stem="signals_" + sc.name.replace("-", "_"))
            results[label] = r
            say(f"ran {label:<34} {r.status:>10} at t = {r.t_end:.3f} s ({wall:.1f} s wall)")
    main = {k: results[k] for k in ("PID alone", "neuro-fuzzy")}
    c = nf_sc.controller
    chi = c.kp / c.kd if isinstance(c, NeuroFuzzyConfig) else 0.0
    qc = {k.removesuffix(", quarter car"): results[k]
          for k in ("PID alone, quarter car", "neuro-fuzzy, quarter car")}
    figures: list[tuple[str, Callable[..., Any], tuple[Any, ...]]] = [
        ("fig3_slip.png", plot_slip, (main,)),
        ("fig4_control.png", plot_control, (main,)),
        ("fig5_phase.png", plot_phase, (main, chi)),
        ("fig6_quarter_car_slip.png", plot_slip, (qc,)),
        ("fig7_network.png", plot_network, (results["neuro-fuzzy"],)),
    ]
    _draw_figures(d, figures)
    metrics = evaluate(results, nf_sc)
    rows = claims(metrics)
    payload = {"runs": metrics, "claims": rows}
    text = strict_json(payload, indent=2, nonfinite="string")
    atomic_write(d / "metrics.json", lambda tmp: tmp.write_text(text))
    report = report_md(metrics, rows, nf_sc)
    atomic_write(d / "report.md", lambda tmp: tmp.write_text(report))
    if html:
        html_report(d, results, metrics, rows, chi)
    say("")
    say(metrics_table(metrics))
    say("")
    for r_ in rows:
        say(f"  [{'ok' if r_['holds'] else 'NO'}] {r_['claim']}: {r_['measure']} = "
            f"{_fmt(r_['value'])}")
    say(f"\nwrote figures, signals, metrics.json and report.md{' and report.html' if html else ''}"
        f" to {d}/")
    return payload

"""Self-contained interactive HTML reports (Plotly), for simulate, reproduce, compare, study.

One HTML file per report, with Plotly's JavaScript inlined once in its head, so it opens
with no network.  Each figure is interactive (zoom, hover, legend items that switch traces
on and off).  Long traces are decimated for display without losing their extremes: each
trace keeps, per display bucket (:data:`BUCKETS` per trace), its first, smallest, largest
and last sample, so a 2 kHz slip trace keeps every spike; the full data are in the written
Parquet/CSV files, which the report links.  Tables, each claim with its number and verdict,
and the manifest (config, version, commit, seed) come with the figures.

Needs the optional extra ``abslab[html]`` (Plotly).
"""

from __future__ import annotations

import html
import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from abslab.core.metrics import segment_starts
from abslab.core.result import Result, atomic_write, strict_json
from abslab.errors import AbslabError
from abslab.reporting.plotting import network_parameters

if TYPE_CHECKING:
    import pandas as pd

Array = NDArray[np.float64]

#: Display buckets per trace: a trace of N samples shows at most 4 points per bucket.
BUCKETS = 1500
_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")


def plotly_go() -> Any:
    """``plotly.graph_objects``, or a one-line error saying how to install it."""
    try:
        import plotly.graph_objects as go
    except ImportError as exc:
        raise AbslabError("--html needs Plotly: pip install 'abslab[html]'") from exc
    return go


def decimate(x: Array, y: Array, buckets: int = BUCKETS) -> tuple[Array, Array]:
    """``(x, y)`` thinned for display, keeping each bucket's first, min, max and last point.

    Every extreme of ``y`` survives (so does the global min and max), in time order;
    series of at most ``4 * buckets`` samples are returned whole.  NaNs are kept where they
    are (as gaps).
    """
    n = int(y.size)
    if n <= 4 * buckets:
        return x, y
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    keep = np.zeros(n, dtype=bool)
    keep[edges[:-1]] = True
    keep[edges[1:] - 1] = True
    finite = np.where(np.isfinite(y), y, np.nan)
    for lo, hi in itertools.pairwise(edges):
        seg = finite[lo:hi]
        if np.all(np.isnan(seg)):
            continue
        keep[lo + int(np.nanargmin(seg))] = True
        keep[lo + int(np.nanargmax(seg))] = True
    keep |= ~np.isfinite(y)
    return x[keep], y[keep]


def _line(go: Any, x: Array, y: Array, name: str, **kw: Any) -> Any:
    xd, yd = decimate(np.asarray(x, float), np.asarray(y, float))
    return go.Scatter(x=xd, y=yd, name=name, mode="lines", **kw)


def _layout(fig: Any, title: str, xaxis: str, yaxis: str, **kw: Any) -> Any:
    fig.update_layout(title=title, template="plotly_white", height=kw.pop("height", 420),
                      margin={"l": 60, "r": 20, "t": 50, "b": 50},
                      legend={"orientation": "h", "y": -0.2}, **kw)
    fig.update_xaxes(title_text=xaxis)
    fig.update_yaxes(title_text=yaxis)
    return fig


def _changes(fig: Any, res: Result, *, names: bool = True, **kw: Any) -> None:
    """Dotted lines at the road's changes and, on top, each segment's surface."""
    from abslab.reporting.plotting import surface_spans

    for t in segment_starts(res):
        fig.add_vline(x=t, line_dash="dot", line_color="#999", line_width=1, **kw)
    if names:
        for t, name in surface_spans(res):
            fig.add_annotation(x=t, y=1.0, yref="paper", text=name, showarrow=False,
                               xanchor="left", yanchor="bottom", font={"size": 10,
                                                                       "color": "#555"})


def fig_slip(results: Mapping[str, Result], title: str = "Wheel slip (Fig. 3)") -> Any:
    """Slip of each run and the reference."""
    go = plotly_go()
    fig = go.Figure()
    ref = None
    for k, (label, r) in enumerate(results.items()):
        fig.add_trace(_line(go, r.t, r["slip"], label, line={"color": _COLORS[k % 10]}))
        ref = r
    if ref is not None:
        fig.add_trace(_line(go, ref.t, ref["slip_ref"], "reference λd",
                            line={"color": "black", "dash": "dash"}))
        _changes(fig, ref)
    return _layout(fig, title, "time [s]", "wheel slip λ [–]")


def fig_control(results: Mapping[str, Result],
                title: str = "Control signals (Fig. 4)") -> Any:
    """Brake command of each run; τc, τn and τ where the run has them."""
    go = plotly_go()
    from plotly.subplots import make_subplots

    from abslab.reporting.plotting import TAU_LABEL, command_label

    first = next(iter(results.values()), None)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08,
                        subplot_titles=("brake command u", "the scheme's signals"))
    for k, (label, r) in enumerate(results.items()):
        c = _COLORS[k % 10]
        fig.add_trace(_line(go, r.t, r["command_applied"], f"{label}: u", line={"color": c}),
                      row=1, col=1)
        has_net = "ctrl.tau_n" in r.signals and bool(np.any(r["ctrl.tau_n"] != 0))
        if "ctrl.tau_c" in r.signals:
            fig.add_trace(_line(go, r.t, r["ctrl.tau_c"], f"{label}: τc (PD)",
                                line={"color": c, "width": 1}), row=2, col=1)
        if has_net:
            fig.add_trace(_line(go, r.t, r["ctrl.tau_n"], f"{label}: τn (network)",
                                line={"color": c, "dash": "dot"}), row=2, col=1)
            fig.add_trace(_line(go, r.t, r["ctrl.tau"], f"{label}: τ = τc − τn",
                                line={"color": c, "dash": "dash"}), row=2, col=1)
        _changes(fig, r, names=False, row="all", col=1)
    fig.update_xaxes(title_text="time [s]", row=2, col=1)
    _layout(fig, title, "", "", height=620)
    fig.update_xaxes(title_text="time [s]", row=2, col=1)
    fig.update_yaxes(title_text=command_label(first) if first is not None else "u", row=1,
                     col=1)
    fig.update_yaxes(title_text=TAU_LABEL, row=2, col=1)
    return fig


def fig_phase(results: Mapping[str, Result], chi: float, t_until: float = 0.22,
              title: str | None = None) -> Any:
    """Phase plane (e, ė) up to ``t_until`` with the sliding line ė = −χe (Fig. 5)."""
    go = plotly_go()
    fig = go.Figure()
    emax = 0.0
    for k, (label, r) in enumerate(results.items()):
        m = r.t <= t_until
        e, de = r["ctrl.e"][m], r["ctrl.de"][m]
        fig.add_trace(go.Scatter(x=e, y=de, name=label, mode="lines",
                                 line={"color": _COLORS[k % 10]}))
        emax = max(emax, float(np.abs(e).max()) if e.size else 0.0)
    ee = np.array([-1.1 * emax, 1.1 * emax])
    fig.add_trace(go.Scatter(x=ee, y=-chi * ee, name=f"S_p = 0 (ė = −{chi:g} e)",
                             mode="lines", line={"color": "black", "dash": "dash"}))
    return _layout(fig, title or f"Phase plane, first {t_until} s (Fig. 5)", "e = λd − λ",
                   "ė [1/s]")


def fig_network(res: Result, title: str = "What the network learned", wheel: str = "") -> Any:
    """Memberships before and after the run, and the parameters' trajectories.

    ``wheel``: on a car, whose network (``fl``, ...).
    """
    go = plotly_go()
    from plotly.subplots import make_subplots

    from abslab.core.fuzzy import Layout

    i_n, j_n, theta = network_parameters(res, wheel)
    lay = Layout(i_n, j_n)
    first, last = theta[0], theta[-1]
    tail = f".{wheel}" if wheel else ""
    fig = make_subplots(rows=2, cols=2, vertical_spacing=0.15, subplot_titles=(
        "memberships of x1 = e / e_scale", "memberships of x2 = ė / de_scale",
        "centres and widths", "consequents f_ij"))
    for col, (xs, group) in enumerate(((res[f"ctrl.x1{tail}"], 0), (res[f"ctrl.x2{tail}"], 2)),
                                      start=1):
        lo, hi = float(np.percentile(xs, 1)), float(np.percentile(xs, 99))
        span = max(hi - lo, 1e-6)
        xx = np.linspace(lo - 0.5 * span, hi + 0.5 * span, 300)
        for th, when, dash in ((first, "before", "dash"), (last, "after", "solid")):
            c, s = lay.split(th)[group], lay.split(th)[group + 1]
            for k in range(c.size):
                fig.add_trace(go.Scatter(
                    x=xx, y=np.exp(-(((xx - c[k]) / s[k]) ** 2)), mode="lines",
                    name=f"x{col} m{k} {when}", legendgroup=f"x{col}m{k}",
                    line={"color": _COLORS[k % 10], "dash": dash}), row=1, col=col)
    names = lay.names()
    for k, n in enumerate(names):
        row_col = (2, 2) if n.startswith("f") else (2, 1)
        fig.add_trace(_line(go, res.t, theta[:, k], n, line={"width": 1}),
                      row=row_col[0], col=row_col[1])
    fig.update_xaxes(title_text="time [s]", row=2)
    return _layout(fig, title, "", "", height=760)


def fig_run(res: Result, title: str = "The run") -> Any:
    """Speeds, slip with its reference, brake command and torque."""
    go = plotly_go()
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=3, cols=1, shared_xaxes=True, vertical_spacing=0.06,
                        subplot_titles=("speeds [m/s]", "slip", "brake"))
    fig.add_trace(_line(go, res.t, res["v_car"], "vehicle speed"), row=1, col=1)
    fig.add_trace(_line(go, res.t, res["v_wheel"], "wheel rim speed"), row=1, col=1)
    fig.add_trace(_line(go, res.t, res["slip"], "slip λ"), row=2, col=1)
    fig.add_trace(_line(go, res.t, res["slip_meas"], "slip measured",
                        line={"width": 1}), row=2, col=1)
    fig.add_trace(_line(go, res.t, res["slip_ref"], "reference λd",
                        line={"color": "black", "dash": "dash"}), row=2, col=1)
    fig.add_trace(_line(go, res.t, res["command_applied"], "command"), row=3, col=1)
    fig.add_trace(_line(go, res.t, res["torque"], "brake torque"), row=3, col=1)
    _changes(fig, res, row="all", col=1)
    fig.update_xaxes(title_text="time [s]", row=3, col=1)
    return _layout(fig, title, "", "", height=760)


def fig_car_run(res: Result, title: str = "The car's run") -> Any:
    """The car's run: the top view beside the yaw rate, steering, slip and brake torque.

    From above: each wheel's track coloured by its slip, lock-ups marked.
    """
    go = plotly_go()
    from plotly.subplots import make_subplots

    from abslab.reporting.plotting import LOCK_ABOVE, LOCK_SLIP, wheel_tracks

    fig = make_subplots(rows=3, cols=2, column_widths=(0.5, 0.5), horizontal_spacing=0.09,
                        specs=[[{"rowspan": 3}, {}], [None, {}], [None, {}]],
                        subplot_titles=("from above: the wheels' tracks by slip",
                                        "yaw rate [rad/s], steering wheel [deg / 100]",
                                        "slip", "brake torque [N m]"))
    tracks = wheel_tracks(res)
    for i, (w, xy) in enumerate(tracks.items()):
        xs, ys = decimate(xy[:, 0], xy[:, 1])
        _, slip = decimate(xy[:, 0], np.clip(res[f"slip.{w}"], 0.0, 1.0))
        fig.add_trace(go.Scattergl(
            x=xs, y=ys, mode="markers", name=f"{w} track",
            marker={"size": 3, "color": slip, "colorscale": "Viridis", "cmin": 0, "cmax": 1,
                    "showscale": i == 0, "colorbar": {"title": "slip", "x": 0.45}}),
            row=1, col=1)
        locked = (res[f"slip.{w}"] > LOCK_SLIP) & (res["v_car"] > LOCK_ABOVE)
        if locked.any():
            fig.add_trace(go.Scattergl(x=xy[locked, 0][::20], y=xy[locked, 1][::20],
                                       mode="markers", name=f"{w} locked",
                                       marker={"symbol": "x", "color": "red", "size": 5}),
                          row=1, col=1)
    fig.add_trace(_line(go, res["x"], res["y"], "centre of gravity",
                        line={"color": "gray", "width": 1}), row=1, col=1)
    fig.add_trace(_line(go, res.t, res["yaw_rate"], "yaw rate"), row=1, col=2)
    fig.add_trace(_line(go, res.t, res["steering_wheel"] / 100.0, "steering wheel / 100"),
                  row=1, col=2)
    for w in tracks:
        fig.add_trace(_line(go, res.t, res[f"slip.{w}"], f"slip {w}", line={"width": 1}),
                      row=2, col=2)
        fig.add_trace(_line(go, res.t, res[f"torque.{w}"], f"torque {w}",
                            line={"width": 1}), row=3, col=2)
    fig.update_xaxes(title_text="x [m]", row=1, col=1)
    fig.update_yaxes(title_text="y [m] (left)", scaleanchor="x", scaleratio=1, row=1, col=1)
    fig.update_xaxes(title_text="time [s]", row=3, col=2)
    return _layout(fig, title, "", "", height=820)


def fig_matrix(df: pd.DataFrame, metric: str, title: str) -> Any:
    """One metric of a controllers × tests matrix, as grouped bars."""
    go = plotly_go()
    fig = go.Figure()
    for k, (ctrl, g) in enumerate(df.groupby("controller", sort=False)):
        fig.add_trace(go.Bar(x=g["test"], y=g[metric].astype(float), name=str(ctrl),
                             marker_color=_COLORS[k % 10]))
    return _layout(fig, title, "standard test", metric, barmode="group")


def fig_distribution(df: pd.DataFrame, metric: str, title: str) -> Any:
    """A study's distribution of one metric per base and controller (box plots)."""
    go = plotly_go()
    fig = go.Figure()
    for k, (ctrl, g) in enumerate(df.groupby("controller", sort=False)):
        fig.add_trace(go.Box(x=g["base"], y=g[metric].astype(float), name=str(ctrl),
                             marker_color=_COLORS[k % 10], boxpoints="suspectedoutliers"))
    return _layout(fig, title, "base scenario", metric, boxmode="group")


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#222}
header{background:#1f3b57;color:#fff;padding:18px 32px}header h1{margin:0;font-size:1.5em}
header p{margin:4px 0 0;opacity:.8}main{max-width:1200px;margin:0 auto;padding:8px 32px 48px}
h2{border-bottom:1px solid #ddd;padding-bottom:4px;margin-top:32px}
.table-wrap{max-width:100%;overflow-x:auto}
table{border-collapse:collapse;margin:8px 0;font-size:.9em}
th,td{border:1px solid #ddd;padding:4px 8px;text-align:right}th{background:#f3f5f7}
td:first-child,th:first-child{text-align:left}
.ok{color:#1b7f3b;font-weight:600}.no{color:#b3261e;font-weight:600}
.figure{margin:16px 0;border:1px solid #eee;border-radius:6px;padding:4px}
.caption{color:#555;font-size:.9em;margin:4px 8px 8px}
pre{background:#f6f8fa;padding:12px;overflow:auto;font-size:.8em;max-height:480px}
"""


def _cell(v: Any) -> str:
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating):
        f = float(v)
        return "nan" if math.isnan(f) else ("inf" if math.isinf(f) else f"{f:.4g}")
    return html.escape(str(v))


class HtmlReport:
    """An HTML report assembled from sections, written as one self-contained file."""

    def __init__(self, title: str, subtitle: str = "") -> None:
        self.title, self.subtitle = title, subtitle
        self.parts: list[str] = []
        self.n_figures = 0

    def heading(self, text: str) -> None:
        """A section heading."""
        self.parts.append(f"<h2>{html.escape(text)}</h2>")

    def text(self, text: str) -> None:
        """A paragraph of plain text."""
        self.parts.append(f"<p>{html.escape(text)}</p>")

    def figure(self, fig: Any, caption: str = "") -> None:
        """An interactive Plotly figure (its JavaScript is in the page head, once)."""
        self.n_figures += 1
        div = fig.to_html(full_html=False, include_plotlyjs=False,
                          div_id=f"figure-{self.n_figures}",
                          config={"displaylogo": False, "responsive": True})
        cap = f'<div class="caption">{html.escape(caption)}</div>' if caption else ""
        self.parts.append(f'<div class="figure">{div}{cap}</div>')

    def table(self, rows: Sequence[Mapping[Any, Any]], columns: Sequence[str] | None = None,
              labels: Mapping[str, str] | None = None) -> None:
        """A table of rows (dicts); ``columns`` picks and orders them."""
        if not rows:
            self.text("(no rows)")
            return
        cols = list(columns or rows[0].keys())
        lab = labels or {}
        head = "".join(f"<th>{html.escape(lab.get(c, c))}</th>" for c in cols)
        body = "".join("<tr>" + "".join(f"<td>{_cell(r.get(c, ''))}</td>" for c in cols)
                       + "</tr>" for r in rows)
        self.parts.append(f'<div class="table-wrap"><table><thead><tr>{head}</tr></thead>'
                          f"<tbody>{body}</tbody></table></div>")

    def claims(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Each claim with the measure, the number measured and the verdict."""
        body = "".join(
            f"<tr><td>{html.escape(str(r['claim']))}</td><td>{html.escape(str(r['measure']))}"
            f"</td><td>{_cell(r['value'])}</td><td class=\"{'ok' if r['holds'] else 'no'}\">"
            f"{'holds' if r['holds'] else 'does not hold'}</td></tr>" for r in rows)
        self.parts.append('<div class="table-wrap"><table><thead><tr><th>claim</th>'
                          "<th>measure</th><th>value</th><th>verdict</th></tr></thead>"
                          f"<tbody>{body}</tbody></table></div>")

    def files(self, paths: Sequence[Path], base: Path) -> None:
        """Links to the full data written next to the report."""
        items = "".join(
            f'<li><a href="{html.escape(p.relative_to(base).as_posix())}">'
            f"{html.escape(p.name)}</a></li>" for p in paths if p.exists())
        self.parts.append(f"<ul>{items}</ul>")

    def manifest(self, data: Mapping[str, Any]) -> None:
        """The manifest (config, version, commit, seed), folded."""
        text = html.escape(strict_json(dict(data), indent=2))
        self.parts.append(f"<details><summary>manifest</summary><pre>{text}</pre></details>")

    def html(self) -> str:
        """The whole page."""
        import plotly
        from plotly.offline import get_plotlyjs

        sub = f"<p>{html.escape(self.subtitle)}</p>" if self.subtitle else ""
        return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{html.escape(self.title)}</title>"
                '<meta name="viewport" content="width=device-width, initial-scale=1">'
                f"<style>{_CSS}</style>"
                f"<script type=\"text/javascript\">{get_plotlyjs()}</script></head><body>"
                f"<header><h1>{html.escape(self.title)}</h1>{sub}</header><main>"
                + "\n".join(self.parts)
                + f"<p class=\"caption\">abslab report; Plotly {plotly.__version__} inlined, "
                  "no network needed.</p></main></body></html>\n")

    def write(self, path: Path) -> Path:
        """Write the page to ``path`` (atomically)."""
        text = self.html()
        atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
        return path


def run_report(res: Result, path: Path, *, title: str = "", files: Sequence[Path] = ()) -> Path:
    """``abslab simulate --html``: one run's figures, metrics and manifest."""
    from abslab.core.metrics import braking_metrics

    plotly_go()
    name = str(res.config.get("name", "run")) if res.config else "run"
    rep = HtmlReport(title or f"abslab run: {name}",
                     f"{res.status} at t = {res.t_end:.4g} s, distance "
                     f"{res.stop_distance:.4g} m")
    rep.heading("Signals")
    from abslab.reporting.plotting import is_car_run

    rep.figure(fig_car_run(res) if is_car_run(res) else fig_run(res),
               "Long traces are decimated for display (each bucket's extremes kept); the "
               "full data are in the files below.")
    from abslab.reporting.plotting import network_wheels

    for wheel in network_wheels(res):  # a car: each wheel's own network
        title = f"What the {wheel} wheel's network learned" if wheel else \
            "What the network learned"
        rep.figure(fig_network(res, title, wheel), "Dashed: before the run; solid: after it.")
    rep.heading("Metrics")
    m = braking_metrics(res)
    rep.table([{k: v for k, v in m.items() if not isinstance(v, dict | list)}])
    if files:
        rep.heading("Data")
        rep.files(list(files), path.parent)
    rep.manifest(res.manifest())
    return rep.write(path)


def compare_report(df: pd.DataFrame, out: Path, *, plant: str) -> Path:
    """``abslab compare --html``: the controllers × tests matrix as figures and a table."""
    plotly_go()
    rep = HtmlReport(f"abslab compare: controllers × standard tests on the {plant}",
                     f"{df['controller'].nunique()} controllers, {df['test'].nunique()} tests")
    for metric, title in (("stop_distance", "Stopping distance [m]"), ("rmse", "Slip RMSE"),
                          ("lockup_time", "Wheel lock-up time (slip > 0.9) [s]"),
                          ("cycles_per_s", "Brake-command cycles per second")):
        if metric in df and df[metric].notna().any():
            rep.figure(fig_matrix(df, metric, title))
    rep.heading("Every cell")
    cols = [c for c in ("test", "controller", "status", "stop_distance", "stop_time", "rmse",
                        "lockup_time", "mfdd", "epsilon", "cycles_per_s") if c in df]
    rep.table(df[cols].to_dict("records"), cols)
    rep.heading("Data")
    rep.files([out / "table.csv", out / "table.md", out / "cells.jsonl"], out)
    return rep.write(out / "compare.html")


def study_report(df: pd.DataFrame, out: Path, *, name: str, config: Mapping[str, Any]) -> Path:
    """``abslab study --html``: each summary metric's distribution, the tables, the config."""
    import pandas as pd

    from abslab.workflows.study import SUMMARY_METRICS

    plotly_go()
    ok = df[df["status"].isin(["terminated", "truncated"])]
    rep = HtmlReport(f"abslab study: {name}",
                     f"{len(df)} runs, {len(df) - len(ok)} did not complete")
    rep.heading("Distributions")
    for m in SUMMARY_METRICS:
        if m in ok and ok[m].notna().any():
            rep.figure(fig_distribution(ok, m, m), "Box plots per base and controller; "
                                                   "click a legend item to hide it.")
    summary, sens = out / "summary.csv", out / "sensitivity.csv"
    if summary.exists():
        s = pd.read_csv(summary)
        s = s[s["factor"].isna()] if "factor" in s else s
        rep.heading("Summary: mean and percentiles")
        rep.table(s.to_dict("records"), ["base", "controller", "metric", "n", "mean", "p5",
                                          "p50", "p95"])
    if sens.exists() and sens.stat().st_size > 1:
        rep.heading("Sensitivity of stopping distance (Spearman ρ)")
        rep.table(pd.read_csv(sens).to_dict("records"))
    rep.heading("Data")
    rep.files([out / "runs.parquet", summary, sens, out / "summary.md", out / "study.json"],
              out)
    rep.manifest(dict(config))
    return rep.write(out / "report.html")

"""The paper's claims, stated as numbers, on the paper scenario.

The controller was tuned on the manual parameter set and runs on the Simulink set.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from abslab.core.metrics import braking_metrics, learning_metrics, sliding_line_distance
from abslab.workflows.config import scenario_from_dict, set_dotted
from abslab.workflows.reproduce import reproduce
from abslab.workflows.scenarios import builtin_dict, get_scenario, run_scenario


@pytest.fixture(scope="module")
def runs():
    return {"pid": run_scenario(get_scenario("paper-pid")),
            "nf": run_scenario(get_scenario("paper"))}


def test_both_stop_and_neuro_fuzzy_tracks_slip_better(runs):
    pid, nf = braking_metrics(runs["pid"]), braking_metrics(runs["nf"])
    assert pid["status"] == nf["status"] == "terminated"
    assert nf["iae"] < 0.6 * pid["iae"]
    assert nf["rmse"] < pid["rmse"]
    # on each of the two long phases (ice, snow) too
    for ph in ("0:rough-ice", "1:compact-snow"):
        assert nf["phases"][ph]["iae"] < pid["phases"][ph]["iae"]


def test_reference_follows_the_surface_peaks(runs):
    r = runs["nf"]
    for seg, lam_star in enumerate((math.tan(1) / 4, math.tan(1) / 5)):
        assert np.allclose(r["slip_ref"][r["surface"] == seg], lam_star, atol=1e-6)
    assert np.flatnonzero(np.diff(r["surface"]))[:2] * 5e-4 == pytest.approx([0.4995, 0.9995])


def test_learning_error_reaches_zero_in_finite_time_and_stays_near_it(runs):
    lm = learning_metrics(runs["nf"])
    assert 0.0 < lm["t_h"] < 0.1
    assert lm["reaching_fraction"] > 0.9  # τc·τ̇c < 0 on the way
    for ph in ("0:rough-ice", "1:compact-snow"):
        b = lm["band_by_phase"][ph]
        assert b["settled_duration"] > 0.3
        assert b["band_rel"] < 0.05  # |τc| < 5 % of |τc(0)| from t_h + 0.1 s on


def test_network_takes_over_except_near_road_changes(runs):
    lm = learning_metrics(runs["nf"])
    assert lm["pd_share"] < 0.25
    assert lm["pd_share_near_changes"] > 2 * lm["pd_share"]
    r = runs["nf"]
    quiet = (r.t > 0.2) & (r.t < 0.5)
    assert np.mean(np.abs(r["ctrl.tau_n"][quiet])) > 5 * np.mean(np.abs(r["ctrl.tau_c"][quiet]))


def test_phase_trajectory_approaches_the_sliding_line(runs):
    r = runs["nf"]
    sc = get_scenario("paper")
    chi = sc.controller.kp / sc.controller.kd
    assert np.allclose(r["ctrl.S_p"], r["ctrl.de"] + chi * r["ctrl.e"])
    d = sliding_line_distance(r, chi, 0.22)
    t = r.t[r.t <= 0.22]
    assert d[(t > 0.11)].max() < 0.05 * d[:6].max()


def test_large_initial_error_is_recovered():
    r = run_scenario(get_scenario("paper-large-error"))
    assert r.terminated and r["slip"][0] == pytest.approx(0.9)
    late = (r.t > 0.8) & (r["surface"] == 1)
    assert np.sqrt(np.mean((r["slip_ref"] - r["slip"])[late] ** 2)) < 0.01


@given(
    kp=st.floats(0.1, 10), kd=st.floats(0.002, 0.1), k_out=st.floats(0.0, 100.0),
    k_int=st.floats(0.0, 3000.0), alpha=st.floats(0.1, 50.0), slip0=st.floats(0.0, 0.95),
    speed=st.floats(5.0, 30.0), variant=st.sampled_from(["paper", "follow"]),
    bl=st.sampled_from([0.0, 0.05]),
)
def test_no_nan_or_inf_in_any_signal(kp, kd, k_out, k_int, alpha, slip0, speed, variant, bl):
    d = builtin_dict("paper")
    for k, v in {"controller.kp": kp, "controller.kd": kd, "controller.k_out": k_out,
                 "controller.k_int": k_int, "controller.network.learning.alpha": alpha,
                 "controller.network.learning.variant": variant,
                 "controller.network.learning.boundary_layer": bl,
                 "initial.slip": slip0, "initial.speed": speed, "sim.t_max": 0.6}.items():
        set_dotted(d, k, v)
    r = run_scenario(scenario_from_dict(d))
    assert r.status in ("terminated", "truncated")
    for k, v in r.signals.items():
        assert np.all(np.isfinite(v)), k


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    return out, reproduce(out, progress=None)


def test_the_docs_figures_are_what_reproduce_writes(reproduced):
    # the README's fig4 was an older layout (issue 32); scripts/update_figures.py writes them
    from figures import check_image

    tmp_path, _ = reproduced
    root = Path(__file__).resolve().parents[1]
    for name in ("fig3_slip.png", "fig4_control.png", "fig5_phase.png",
                 "fig6_quarter_car_slip.png", "fig7_network.png"):
        check_image(root / "docs" / "img" / name, tmp_path / name)


def test_the_image_check_can_fail(reproduced, tmp_path):
    from matplotlib import image

    from figures import differing_share

    out, _ = reproduced
    pixels = image.imread(out / "fig3_slip.png").copy()
    pixels[:40, :200, :3] = 0.0  # a label painted over
    image.imsave(tmp_path / "changed.png", pixels)
    assert differing_share(out / "fig3_slip.png", tmp_path / "changed.png") > 0.002


def test_reproduce_writes_figures_metrics_and_report(reproduced):
    tmp_path, payload = reproduced
    for f in ("fig3_slip.png", "fig4_control.png", "fig5_phase.png", "fig7_network.png",
              "metrics.json", "report.md", "signals_paper.parquet", "signals_paper_pid.csv",
              "signals_paper_manifest.json"):
        assert (tmp_path / f).stat().st_size > 500, f
    m = json.loads((tmp_path / "metrics.json").read_text())
    nf = m["runs"]["neuro-fuzzy"]
    for key in ("iae", "ise", "rmse", "stop_time", "stop_distance", "phases",
                "reversals_per_s", "command_tv_per_s", "dominant_hz"):
        assert key in nf and key in m["runs"]["PID alone"]
    report = (tmp_path / "report.md").read_text()
    assert "## Chattering of the brake command" in report and "fig7_network.png" in report
    for key in ("pd_share", "t_h", "reaching_fraction"):
        assert key in nf["learning"]
    th = nf["theorem"]
    assert set(th) >= {"bounds", "eq25", "measured", "t_h_measured"}
    assert "B_r_eq25" in th["bounds"] and "B_q_measured" in th["bounds"]
    report = (tmp_path / "report.md").read_text()
    assert "Theorem 1" in report and "| claim |" in report
    assert len(payload["claims"]) >= 8
    # every table renders with as many cells per row as its header (issue 21: claims such as
    # max |τc| / |τc(0)| split into extra cells); rendered by markdown-it's GFM tables
    from markdown_it import MarkdownIt

    tokens = MarkdownIt("commonmark").enable("table").parse(report)
    rows, cells, tables = [], 0, 0
    for t in tokens:
        if t.type == "table_open":
            tables += 1
        elif t.type == "tr_open":
            cells = 0
        elif t.type in ("th_open", "td_open"):
            cells += 1
        elif t.type == "tr_close":
            rows.append((tables, cells))
    assert tables >= 4
    for k in range(1, tables + 1):
        widths = {c for t, c in rows if t == k}
        assert len(widths) == 1, (k, widths)
    assert "max \\|τc\\|" in report
    # an infinite bound is the string "inf" in metrics.json, and the report says so in words
    assert "≤ inf" not in report

    def nonfinite(ours, stored):
        if isinstance(ours, dict):
            return sum(nonfinite(v, stored[k]) for k, v in ours.items())
        if isinstance(ours, list | tuple):
            return sum(nonfinite(v, w) for v, w in zip(ours, stored, strict=True))
        if isinstance(ours, float) and not np.isfinite(ours):
            assert stored == ("nan" if np.isnan(ours) else "inf" if ours > 0 else "-inf")
            return 1
        return 0

    assert nonfinite(payload, m) >= 1


def test_the_network_plot_reads_the_parameters_from_the_result():
    from abslab.core.fuzzy import Layout
    from abslab.reporting.plotting import network_parameters, plot_network

    r = run_scenario(get_scenario("paper"))
    i_n, j_n, theta = network_parameters(r)
    assert (i_n, j_n) == (3, 3) and theta.shape == (r.n_samples, Layout(3, 3).size)
    # the first sample's consequents are still near the initial f0 = 0; the last ones learned
    f = theta[:, 2 * (i_n + j_n):]
    assert np.max(np.abs(f[0])) < 0.05 and np.max(np.abs(f[-1])) > 0.05
    fig = plot_network(r)
    assert len(fig.axes) >= 6
    with pytest.raises(ValueError, match="no neuro-fuzzy network signals"):
        network_parameters(run_scenario(get_scenario("paper-pid")))


def test_reproduce_draws_every_figure_with_or_without_a_side_process(tmp_path, monkeypatch):
    # a process with other threads (this one, or a caller's) never forks: all figures are
    # drawn in-process; a quiet one draws half in a forked process; both give every file
    import threading

    from abslab.workflows import reproduce as rep

    calls = []
    monkeypatch.setattr(rep, "_draw", lambda d, name, plot, args: (
        calls.append(name), (d / name).write_bytes(b"png")))
    figures = [(f"f{i}.png", None, ()) for i in range(5)]
    monkeypatch.setattr(threading, "active_count", lambda: 2)
    rep._draw_figures(tmp_path, figures)
    assert sorted(calls) == [f"f{i}.png" for i in range(5)]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(calls)

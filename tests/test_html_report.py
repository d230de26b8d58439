"""The HTML reports: decimation keeps the extremes; every report renders in a real browser."""

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import external
from abslab.errors import AbslabError
from abslab.reporting.html_report import decimate
from external import executable

external.module("plotly")
STUDY = """
name = "tiny"
seed = 1
draws = 4
bases = ["stop-20-dry-asphalt"]
controllers = ["pid", "neurofuzzy"]
[[factors]]
field = "road.mu_scale"
dist = "uniform"
low = 0.8
high = 1.2
"""


def test_decimation_keeps_every_extreme_and_the_order():
    rng = np.random.default_rng(0)
    t = np.arange(200_000) * 5e-4
    y = np.sin(t) + 0.01 * rng.standard_normal(t.size)
    spikes = rng.choice(t.size, 25, replace=False)
    y[spikes] += rng.choice([-5, 5], 25)
    td, yd = decimate(t, y, buckets=1000)
    assert yd.size <= 4 * 1000 and np.all(np.diff(td) > 0)
    assert set(np.round(t[spikes], 9)) <= set(np.round(td, 9))  # every spike survives
    assert yd.max() == y.max() and yd.min() == y.min()
    assert td[0] == t[0] and td[-1] == t[-1]
    # within each bucket the display spans the data's range exactly
    edges = np.linspace(0, t.size, 1001).astype(int)
    for lo, hi in zip(edges[:-1:97], edges[1::97], strict=True):
        m = (td >= t[lo]) & (td <= t[hi - 1])
        assert yd[m].min() == y[lo:hi].min() and yd[m].max() == y[lo:hi].max()
    short = np.arange(100.0)
    assert decimate(short, short)[1] is short


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """One report of each command, made through the CLI as a user would."""
    d = tmp_path_factory.mktemp("reports")
    (d / "tiny.toml").write_text(STUDY)
    cmds = {
        "reproduce": ["reproduce", "--out", "rep", "--no-large-error", "--html"],
        "simulate": ["simulate", "paper", "--out", "sim", "--html"],
        "compare": ["compare", "--tests", "stop-20-dry-asphalt", "mujump-high-low",
                    "--controllers", "pid", "nf_smooth", "--out", "cmp", "--html",
                    "--no-progress", "--workers", "1"],
        "study": ["study", "tiny.toml", "--out", "stu", "--html", "--no-progress",
                  "--workers", "1"],
        "car": ["simulate", "split-mu-100-driver", "--set", "sim.t_max=1.5", "--out", "car",
                "--html", "--plot"],
    }
    for cmd in cmds.values():
        subprocess.run([sys.executable, "-m", "abslab.cli", *cmd], cwd=d, check=True,
                       capture_output=True, timeout=600)
    return {"reproduce": d / "rep" / "report.html", "simulate": d / "sim" / "run.html",
            "compare": d / "cmp" / "compare.html", "study": d / "stu" / "report.html",
            "car": d / "car" / "run.html"}


def render(path: Path, screenshot: Path):
    """Open the report in headless Chromium; return what the checks need."""
    playwright = external.module("playwright.sync_api")
    chromium = executable("chromium")
    outside, errors = [], []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))

        def guard(route):
            if route.request.url.startswith(("file:", "data:", "blob:")):
                route.continue_()
            else:  # a self-contained report asks the network for nothing
                outside.append(route.request.url)
                route.abort()

        page.route("**/*", guard)
        page.goto(path.as_uri())
        page.wait_for_function("() => [...document.querySelectorAll('.js-plotly-plot')]"
                               ".every(d => d._fullLayout)", timeout=60_000)
        figures = page.evaluate("""() => [...document.querySelectorAll('.js-plotly-plot')]
            .map(d => ({id: d.id, svg: d.querySelectorAll('svg.main-svg').length,
                        traces: d.data.length,
                        drawn: [...d.querySelectorAll('.scatterlayer path.js-line, '
                                + '.barlayer path, .boxlayer path')]
                               .filter(p => (p.getAttribute('d') || '').length > 10).length}))""")
        # switch the first trace of the first figure off and on through its legend item
        gd = "document.getElementById('figure-1')"
        visible = [page.evaluate(f"() => {gd}._fullData[0].visible")]
        toggle = page.locator("#figure-1 .legend .traces .legendtoggle").first
        toggle.click()
        page.wait_for_timeout(800)  # Plotly waits out its double-click delay first
        visible.append(page.evaluate(f"() => {gd}._fullData[0].visible"))
        toggle.click()
        page.wait_for_timeout(800)
        visible.append(page.evaluate(f"() => {gd}._fullData[0].visible"))
        page.screenshot(path=str(screenshot), full_page=False)
        # no table wider than the window: the page never scrolls sideways (issue 21)
        width = page.evaluate("() => document.documentElement.scrollWidth")
        browser.close()
    return figures, errors, outside, visible, width


@pytest.mark.slow  # runs the commands and a browser
@pytest.mark.parametrize("which", ["reproduce", "simulate", "compare", "study", "car"])
def test_the_report_renders_in_a_real_browser(reports, which, tmp_path):
    from PIL import Image

    shot = tmp_path / f"{which}.png"
    figures, errors, outside, visible, width = render(reports[which], shot)
    assert width <= 1400, width
    assert errors == [], errors
    assert outside == [], outside
    from abslab.workflows.study import SUMMARY_METRICS

    # the study report: one box figure per summary metric (six since the saturation share)
    expected = {"reproduce": 5, "simulate": 2, "compare": 4, "study": len(SUMMARY_METRICS),
                "car": 1}[which]
    assert len(figures) == expected, figures
    for f in figures:  # every figure rendered: an SVG, and drawn traces with data
        assert f["svg"] >= 1 and f["traces"] >= 1 and f["drawn"] >= 1, f
    assert visible == [True, "legendonly", True]
    img = np.asarray(Image.open(io.BytesIO(shot.read_bytes())).convert("RGB"), dtype=float)
    background = np.all(img > 245, axis=2)
    assert 0.02 < 1 - background.mean() < 0.9  # something drawn, not a blank page
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50
    if which == "reproduce":  # every table report.md has
        page = reports[which].read_text()
        for heading in ("claims, as numbers", "Chattering of the brake command",
                        "Theorem 1 on this run", "IAE 0:rough-ice", "reversals/s"):
            assert heading in page, heading


@pytest.mark.slow  # runs the commands and a browser
def test_a_report_is_one_file_with_the_data_linked(reports):
    text = reports["reproduce"].read_text()
    assert "<script src=" not in text  # plotly.js is inlined (and no request leaves: above)
    assert 'href="signals_paper.parquet"' in text and "holds</td>" in text
    assert text.count("Plotly.newPlot") == 5


def test_without_plotly_the_error_says_what_to_install(monkeypatch, tmp_path, capsys):
    from abslab.cli import main

    monkeypatch.setitem(sys.modules, "plotly.graph_objects", None)
    with pytest.raises(AbslabError, match=r"pip install 'abslab\[html\]'"):
        from abslab.reporting.html_report import plotly_go

        plotly_go()
    assert main(["simulate", "paper", "--out", str(tmp_path / "x"), "--html"]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "abslab[html]" in err
    assert not (tmp_path / "x" / "signals.parquet").exists()  # refused before the run


def test_figures_name_their_units_and_the_surfaces():
    # issue 21: Fig. 4 on a symlog axis with no unit, "controller signals" and "τ units"
    # unlabelled, Figs. 3 and 6 not naming the surfaces, the HTML Fig. 4 with no axis titles
    import matplotlib.pyplot as plt

    from abslab.reporting.html_report import fig_control, fig_slip
    from abslab.reporting.plotting import plot_control, plot_slip
    from abslab.workflows.scenarios import get_scenario, run_scenario

    runs = {"neuro-fuzzy": run_scenario(get_scenario("paper"))}
    fig = plot_control(runs)
    a0, a1 = fig.axes[:2]
    assert a0.get_yscale() == "linear" and a0.get_ylabel() == "brake command u [N m]"
    assert "[–]" in a1.get_ylabel() and "k_out" in a1.get_ylabel()
    plt.close(fig)
    fig = plot_slip(runs)
    texts = [t.get_text().strip() for t in fig.axes[0].texts]
    assert texts == ["rough-ice", "compact-snow", "dry-asphalt"]
    plt.close(fig)
    h = fig_control(runs)
    assert h.layout.yaxis.title.text == "brake command u [N m]"
    assert "[–]" in h.layout.yaxis2.title.text and h.layout.xaxis2.title.text == "time [s]"
    names = [a.text for a in fig_slip(runs).layout.annotations]
    assert names == ["rough-ice", "compact-snow", "dry-asphalt"]

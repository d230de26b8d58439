"""FLL and FIS export: checked by pyfuzzylite and by the fuzzylite command-line tool."""

import json
import subprocess

import numpy as np
import pytest

from abslab.cli import main
from abslab.core.fuzzy import Layout, output_grid
from abslab.errors import ConfigError
from abslab.interop.export import (
    FuzzyNetwork,
    export,
    from_fis,
    from_fll,
    fuzzy_network,
    import_network,
    load_source,
    to_fis,
    to_fll,
)
from external import executable, side_venv

PYFL_EVAL = """
import json, sys
import fuzzylite as fl
engine = fl.FllImporter().from_string(open(sys.argv[1]).read())
e_var, de_var, out = (engine.input_variable("e"), engine.input_variable("de"),
                      engine.output_variable("tau_n"))
values = []
for e, de in json.load(open(sys.argv[2])):
    e_var.value, de_var.value = e, de
    engine.process()
    values.append(float(out.value))
print(json.dumps(values))
"""


def trained_like(seed=3, I=3, J=3):
    """A network as training leaves it: centres moved, widths unequal, consequents nonzero."""
    rng = np.random.default_rng(seed)
    layout = Layout(I, J)
    theta = np.concatenate([np.sort(rng.uniform(-1.2, 1.2, I)), rng.uniform(0.3, 1.5, I),
                            np.sort(rng.uniform(-1.2, 1.2, J)), rng.uniform(0.3, 1.5, J),
                            rng.uniform(-2, 2, I * J)])
    return FuzzyNetwork(layout, theta, 0.2, 5.0)


def grid(net, n=41):
    """Physical (e, ė) points where every rule fires above 1e-5 (see the module docstring)."""
    ca, sa, cb, sb, _ = net.layout.split(net.theta)
    e = np.linspace(-0.25, 0.25, n)
    de = np.linspace(-6.0, 6.0, n)
    E, DE = np.meshgrid(e, de)
    x1, x2 = E / net.e_scale, DE / net.de_scale
    weakest = np.min([np.exp(-((x1 - c) / s) ** 2) for c, s in zip(ca, sa, strict=True)], 0) * \
        np.min([np.exp(-((x2 - c) / s) ** 2) for c, s in zip(cb, sb, strict=True)], 0)
    keep = weakest > 1e-5
    return E[keep], DE[keep]


def fld(e, de):
    """The data format of fuzzylite: a header, then one 'e de' line per point, full precision."""
    return "e de\n" + "\n".join(f"{float(a)!r} {float(b)!r}" for a, b in zip(e, de, strict=True))


def abslab_values(net, e, de):
    return output_grid(net.layout, net.theta, e / net.e_scale, de / net.de_scale)


@pytest.fixture(scope="module")
def pyfuzzylite(request):
    cache = request.config.cache.mkdir("side-venvs")
    return side_venv(cache, "fuzzylite", ["pyfuzzylite>=8", "numpy<2"])


@pytest.mark.parametrize("seed", [3, 4])
def test_pyfuzzylite_evaluates_the_fll_as_abslab_does(pyfuzzylite, tmp_path, seed):
    net = trained_like(seed)
    e, de = grid(net)
    assert e.size > 300
    (tmp_path / "net.fll").write_text(to_fll(net))
    (tmp_path / "pts.json").write_text(json.dumps(np.c_[e, de].tolist()))
    (tmp_path / "eval.py").write_text(PYFL_EVAL)
    out = subprocess.run([str(pyfuzzylite), str(tmp_path / "eval.py"), str(tmp_path / "net.fll"),
                          str(tmp_path / "pts.json")], capture_output=True, text=True,
                         check=True, timeout=300)
    theirs = np.array(json.loads(out.stdout))
    ours = abslab_values(net, e, de)
    assert np.max(np.abs(theirs - ours)) < 1e-12


@pytest.mark.parametrize("fmt", ["fis", "fll"])
def test_the_fuzzylite_tool_imports_the_file_and_agrees(tmp_path, fmt):
    tool = executable("fuzzylite")
    net = trained_like(5, I=4, J=3)
    e, de = grid(net, 31)
    path = tmp_path / f"net.{fmt}"
    path.write_text(to_fis(net) if fmt == "fis" else to_fll(net))
    data = tmp_path / "in.fld"
    data.write_text(fld(e, de))
    res = tmp_path / "out.fld"
    subprocess.run([tool, "-i", str(path), "-if", fmt, "-o", str(res), "-of", "fld",
                    "-d", str(data), "-decimals", "12"], check=True, capture_output=True,
                   timeout=120)
    table = np.loadtxt(res, skiprows=1)
    assert table.shape == (e.size, 3)
    # its output precision is 12 decimals; fuzzylite 6 also drops rules firing below its
    # 1e-6 tolerance, which the grid keeps clear of (every rule fires above 1e-5 there)
    assert np.max(np.abs(table[:, 2] - abslab_values(net, e, de))) < 2e-11


def test_the_tool_would_see_a_wrong_width_convention(tmp_path):
    # the check can fail: a FIS written with σ in place of σ/√2 disagrees by far more
    tool = executable("fuzzylite")
    net = trained_like(6)
    wrong = FuzzyNetwork(net.layout, net.theta.copy(), net.e_scale, net.de_scale)
    _, sa, _, sb, _ = wrong.layout.split(wrong.theta)
    sa *= np.sqrt(2)
    sb *= np.sqrt(2)
    e, de = grid(net, 11)
    (tmp_path / "w.fis").write_text(to_fis(wrong))
    (tmp_path / "in.fld").write_text(fld(e, de))
    subprocess.run([tool, "-i", str(tmp_path / "w.fis"), "-if", "fis", "-o",
                    str(tmp_path / "o.fld"), "-of", "fld", "-d", str(tmp_path / "in.fld")],
                   check=True, capture_output=True, timeout=120)
    table = np.loadtxt(tmp_path / "o.fld", skiprows=1)
    assert np.max(np.abs(table[:, 2] - abslab_values(net, e, de))) > 1e-3


@pytest.mark.parametrize("seed", range(5))
def test_round_trips_are_exact(seed):
    net = trained_like(seed, I=2 + seed, J=3)
    for write, read in ((to_fll, from_fll), (to_fis, from_fis)):
        back = read(write(net))
        assert np.array_equal(back.theta, net.theta)  # bit for bit
        assert (back.e_scale, back.de_scale) == (net.e_scale, net.de_scale)
        assert write(back) == write(net)


def test_a_file_from_elsewhere_takes_the_scales_given():
    net = trained_like(1)
    text = "\n".join(ln for ln in to_fis(net).splitlines() if not ln.startswith("%"))
    back = from_fis(text, e_scale=0.4, de_scale=10.0)
    # the same memberships in physical units: centres and widths halve in scaled units
    np.testing.assert_allclose(back.theta[:12], net.theta[:12] / 2, rtol=1e-15)
    e, de = grid(net, 9)
    np.testing.assert_allclose(abslab_values(back, e, de), abslab_values(net, e, de),
                               rtol=1e-13, atol=1e-14)


def test_export_writes_the_scenario_network_and_a_saved_run_trained(tmp_path):
    from abslab.workflows.scenarios import get_scenario, run_scenario

    files = export("paper", "fll", tmp_path / "cfg")
    assert [p.name for p in files] == ["paper.fll"]
    initial = import_network(files[0])
    assert np.array_equal(initial.theta, load_source("paper").theta)
    run = run_scenario(get_scenario("paper"))
    run.save(tmp_path / "run")
    files = export(tmp_path / "run", "fis", tmp_path / "trained")
    trained = import_network(files[0])
    # θ as the run left it: after the last sample's learning step.  The recorded rows are
    # taken before each sample's step, so the last row is one step behind; a controller
    # stepped here on the run's own measurements ends where the export says
    from abslab.core.controllers.base import Measurement
    from abslab.core.controllers.scheme import SlipControlScheme

    src = load_source("paper")
    c = src.config
    py = SlipControlScheme(kp=c.kp, kd=c.kd, k_out=c.k_out, k_int=c.k_int,
                           derivative_tf=c.derivative_tf, network=src.network)
    py.reset(Ts=src.Ts, command_range=(src.u_min, src.u_max))
    for r, s in zip(run["slip_ref"], run["slip_meas"], strict=True):
        py.step(Measurement(0.0, 0.0, 0.0, float(s), float(r)))
    assert np.array_equal(trained.theta, py.theta)
    last_row = np.array([run[f"ctrl.{c}"][-1] for c in Layout(3, 3).names()])
    assert not np.array_equal(trained.theta, last_row)
    assert not np.array_equal(trained.theta, initial.theta)


def test_bad_input_gets_one_line_errors(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"controller.kind = 'pid': export to fll needs a "
                                          r"neuro-fuzzy network"):
        fuzzy_network(load_source("stop-20-dry-asphalt"), "fll")
    with pytest.raises(ConfigError, match=r"format = 'xml': must be one of fll, fis, c, fmu"):
        export("paper", "xml", tmp_path)
    (tmp_path / "afile").write_text("x")
    assert main(["export", "--format", "fis", "paper", "--out", str(tmp_path / "afile")]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "afile" in err, err
    assert main(["export", "--format", "fll", "stop-20-dry-asphalt", "--out",
                 str(tmp_path / "o")]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "controller.kind = 'pid'" in err, err
    with pytest.raises(ConfigError, match=r"rule .*expected"):
        from_fll(to_fll(trained_like()).replace(" and de is", " or de is"))
    with pytest.raises(ConfigError, match=r"abslab imports gaussmf input memberships only"):
        from_fis(to_fis(trained_like()).replace("'gaussmf'", "'trimf'", 1))


def test_a_fis_file_can_be_a_scenarios_initial_network(tmp_path):
    import copy

    from abslab.workflows.config import scenario_from_dict
    from abslab.workflows.scenarios import (
        build_controller,
        builtin_dict,
        get_scenario,
        run_scenario,
    )

    run = run_scenario(get_scenario("paper"))
    run.save(tmp_path / "run")
    fis = export(tmp_path / "run", "fis", tmp_path / "net")[0]
    d = copy.deepcopy(builtin_dict("paper"))
    d["controller"].setdefault("network", {})["initial"] = str(fis)
    ctrl = build_controller(scenario_from_dict(d))
    manifest = json.loads((tmp_path / "run" / "signals_manifest.json").read_text())
    trained = manifest["vectors"]["ctrl.theta"]["final"]
    assert np.array_equal(ctrl.network.theta0, trained)  # type: ignore[union-attr]
    d["controller"]["network"]["I"] = 4
    with pytest.raises(ConfigError, match=r"^controller.network.initial = .*a 3x3 network; "
                                          r"controller.network.I = 4"):
        build_controller(scenario_from_dict(d))
    d["controller"]["network"].update(I=3, initial=str(tmp_path / "missing.fis"))
    with pytest.raises(ConfigError, match=r"missing.fis': cannot be read"):
        build_controller(scenario_from_dict(d))


def test_a_scenario_files_network_path_is_relative_to_the_file(tmp_path, monkeypatch):
    # the scenario and its FIS in one folder, run from another, exported from a third after
    # the FIS is gone: the path is the file's, and the run's manifest holds the network
    from abslab.workflows.scenarios import builtin_toml, get_scenario, run_scenario

    study = tmp_path / "study"
    export("paper", "fis", study)
    text = builtin_toml("paper")
    assert "[controller.network]" not in text
    (study / "nf.toml").write_text(text + '\n[controller.network]\ninitial = "paper.fis"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    sc = get_scenario(study / "nf.toml")
    assert sc.controller.network.initial == str((study / "paper.fis").resolve())  # type: ignore[union-attr]
    run = run_scenario(sc)
    run.save(elsewhere / "run")
    (study / "paper.fis").unlink()
    third = tmp_path / "third"
    third.mkdir()
    monkeypatch.chdir(third)
    got = import_network(export(elsewhere / "run", "fll", third / "out")[0])
    assert np.array_equal(got.theta, run.vector_layouts["ctrl.theta"]["final"])


# --- GNU Octave's fuzzy-logic-toolkit on a recorded run's own inputs (issue 21) ------------

OCTAVE_EVAL = """
pkg load fuzzy-logic-toolkit
fis = readfis(argv(){1});
X = dlmread(argv(){2});
y = evalfis(X, fis);
fid = fopen(argv(){3}, 'w');
fprintf(fid, '%.17g\\n', y);
fclose(fid);
"""


def octave(tmp_path, *args):
    tool = executable("octave")
    script = tmp_path / "run.m"
    script.write_text(OCTAVE_EVAL)
    res = subprocess.run([tool, "--no-gui", "--no-window-system", "-q", str(script),
                          *map(str, args)], capture_output=True, text=True, timeout=300)
    return res


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    from abslab.workflows.scenarios import get_scenario, run_scenario

    run = run_scenario(get_scenario("paper"))
    folder = tmp_path_factory.mktemp("paper-run")
    run.save(folder)
    return run, folder


def test_octave_evaluates_the_exported_fis_on_the_runs_own_inputs(tmp_path, trained_run):
    run, folder = trained_run
    path = export(folder, "fis", tmp_path / "fis")[0]
    net = import_network(path)
    e, de = run["ctrl.e"], run["ctrl.de"]
    # the ranges written before (the centres ± 3 widths) left some of the run's own inputs
    # out, and Octave refuses the whole matrix then; the physical ranges hold all of them
    mfs, _ = net.physical()
    old = [FuzzyNetwork(net.layout, net.theta, 0.2, 5.0).range_of(k, mfs[k]) for k in (0, 1)]
    outside = np.sum((e < old[0][0]) | (e > old[0][1]) | (de < old[1][0]) | (de > old[1][1]))
    assert outside > 0
    data = tmp_path / "x.txt"
    data.write_text("\n".join(f"{float(a)!r} {float(b)!r}" for a, b in zip(e, de, strict=True)))
    res = octave(tmp_path, path, data, tmp_path / "y.txt")
    assert (tmp_path / "y.txt").exists(), res.stderr[-2000:]
    theirs = np.loadtxt(tmp_path / "y.txt")
    ours = abslab_values(net, e, de)
    assert theirs.shape == ours.shape == (run.n_samples,)
    scale = max(1.0, float(np.max(np.abs(ours))))
    assert np.max(np.abs(theirs - ours)) <= 1e-12 * scale, np.max(np.abs(theirs - ours))


def test_octave_refuses_inputs_outside_the_range_so_the_check_can_fail(tmp_path, trained_run):
    _, folder = trained_run
    path = export(folder, "fis", tmp_path / "fis", ranges={"de": (-1.0, 1.0)})[0]
    data = tmp_path / "x.txt"
    data.write_text("0.01 500.0\n")  # beyond de's range (widened to the centres ± 3 widths)
    res = octave(tmp_path, path, data, tmp_path / "y.txt")
    assert not (tmp_path / "y.txt").exists()
    # the toolkit's words for an input outside its variable's Range
    assert "must be a matrix of input values" in res.stderr


def test_the_physical_ranges_and_the_range_option():
    from abslab.interop.fuzzy_files import operating_ranges

    (e_lo, e_hi), (de_lo, de_hi) = operating_ranges(0.002, 0.0005)
    assert (e_lo, e_hi) == (-1.0, 1.0) and de_hi == -de_lo == pytest.approx(800.0)
    text = to_fis(fuzzy_network(load_source("paper"), "fis"))
    assert "Range=[-1.0 1.0]" in text and "Range=[-800.0 800.0]" in text
    assert "0E-" not in text  # a zero centre is written as 0
    with pytest.raises(ConfigError, match=r"range de = 3.0,2.0: must be finite with LO < HI"):
        export("paper", "fis", "unused", ranges={"de": (3.0, 2.0)})
    with pytest.raises(ConfigError, match=r"range 'x': must be one of e, de"):
        export("paper", "fis", "unused", ranges={"x": (0.0, 1.0)})


def test_the_ė_bound_holds_on_a_run():
    # |ė| ≤ 2/(T_f + Ts) is a bound, not a fit: a run from a large error stays inside it
    from abslab.interop.fuzzy_files import operating_ranges
    from abslab.workflows.config import scenario_from_dict
    from abslab.workflows.scenarios import builtin_dict, run_scenario

    d = builtin_dict("paper")
    d["initial"]["slip"] = 0.9
    run = run_scenario(scenario_from_dict(d))
    _, (lo, hi) = operating_ranges(0.002, 0.0005)
    assert lo <= run["ctrl.de"].min() and run["ctrl.de"].max() <= hi
    assert np.max(np.abs(run["ctrl.de"])) > 50  # the bound is not trivially far away


def test_fis_files_written_by_fuzzylite_and_by_octave_import(tmp_path):
    net = trained_like(6)
    (tmp_path / "net.fll").write_text(to_fll(net))
    tool = executable("fuzzylite")
    subprocess.run([tool, "-i", str(tmp_path / "net.fll"), "-if", "fll", "-o",
                    str(tmp_path / "by_fuzzylite.fis"), "-of", "fis", "-decimals", "17"],
                   check=True, capture_output=True, timeout=120)
    text = (tmp_path / "by_fuzzylite.fis").read_text()
    assert "1.00000000000000000 1.00000000000000000 , 1.00000000000000000" in text
    got = import_network(tmp_path / "by_fuzzylite.fis", e_scale=0.2, de_scale=5.0)
    np.testing.assert_allclose(got.theta, net.theta, rtol=1e-15, atol=1e-16)
    (tmp_path / "net.fis").write_text(to_fis(net))
    script = tmp_path / "w.m"
    script.write_text("pkg load fuzzy-logic-toolkit\nwritefis(readfis(argv(){1}), argv(){2});\n")
    subprocess.run([executable("octave"), "--no-gui", "-q", str(script), str(tmp_path / "net.fis"),
                    str(tmp_path / "by_octave.fis")], capture_output=True, timeout=300)
    got = import_network(tmp_path / "by_octave.fis", e_scale=0.2, de_scale=5.0)
    # Octave's writefis keeps 15 significant digits of the memberships and 5 of the
    # constant consequents
    n = net.layout.size - net.layout.I * net.layout.J
    np.testing.assert_allclose(got.theta[:n], net.theta[:n], rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(got.theta[n:], net.theta[n:], rtol=1e-4)
    assert not np.array_equal(got.theta[n:], net.theta[n:])

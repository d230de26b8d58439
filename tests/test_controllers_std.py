"""Every controller on every plant; the new controllers' laws; μ-jumps; abslab compare."""

import json

import numpy as np
import pandas as pd
import pytest

from abslab import cli
from abslab.core.controllers import BangBang, Measurement, SlidingMode
from abslab.core.fuzzy import Layout, initial_theta, output
from abslab.core.learning import COUNTER_NAMES, LearningLaw, rates
from abslab.workflows.compare import compare
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import PRESETS, standard_tests, with_controller
from abslab.workflows.store import RowStore


# every preset of every plant (the rule-based ABS has none for the rig: it needs the car's
# valve modulator)
@pytest.mark.parametrize(("plant", "ctrl"), [(p, c) for p in sorted(PRESETS)
                                             for c in sorted(PRESETS[p])])
def test_every_controller_on_every_plant_without_nan(plant, ctrl):
    sc = with_controller(standard_tests()["mujump-low-high"], ctrl, plant)
    d = sc.model_dump()
    d["sim"]["t_max"] = 1.5
    from abslab.workflows.config import scenario_from_dict

    r = run_scenario(scenario_from_dict(d))
    assert r.status in ("terminated", "truncated")
    for k, v in r.signals.items():
        assert np.all(np.isfinite(v)), k
    assert np.all((r["slip"] >= 0) & (r["slip"] <= 1))


def test_mu_jump_switches_at_the_right_distance():
    sc = with_controller(standard_tests()["mujump-high-low"], "pid")
    r = run_scenario(sc)
    seg, dist = r["surface"], r["distance"]
    assert np.all(seg[dist < 20.0] == 0) and np.all(seg[dist >= 20.0] == 1)
    k = int(np.argmax(seg == 1))
    assert dist[k - 1] < 20.0 <= dist[k]
    assert np.all(r["slip_ref"][seg == 1] == pytest.approx(np.tan(1) / 4))


def test_bang_bang_integrates_the_sign_of_the_error():
    bb = BangBang(rate=1000.0)
    bb.reset(Ts=1e-3, command_range=(0.0, 50.0))
    us = [bb.step(Measurement(0.0, 50.0, 20.0, 0.05, 0.1)) for _ in range(10)]
    assert us == pytest.approx([1.0 * (k + 1) for k in range(10)])
    assert bb.step(Measurement(0.0, 50.0, 20.0, 0.2, 0.1)) == pytest.approx(9.0)
    for _ in range(100):
        u = bb.step(Measurement(0.0, 50.0, 20.0, 0.05, 0.1))
    assert u == 50.0  # clipped at the command range


def test_sliding_mode_law_by_hand():
    smc = SlidingMode(J=1.2, r=0.31, m=450.0, Fz=4414.5, mu_hat=0.8, k=40.0, phi=0.05)
    smc.reset(Ts=5e-4, command_range=(0.0, 3000.0))
    lam, ref, v = 0.12, 0.18, 25.0
    s = lam - ref
    f = 0.8 * 4414.5
    expect = (1.2 * v / 0.31) * (-40.0 * max(-1.0, s / 0.05)) + 0.31 * f + 1.2 * (1 - lam) * f / (
        450.0 * 0.31)
    assert smc.step(Measurement(0.0, v * (1 - lam) / 0.31, v, lam, ref)) == pytest.approx(expect)
    assert smc.signals()[0] == pytest.approx(s)


def test_gradient_variant_is_minus_eta_tau_c_times_the_gradient():
    lay = Layout(3, 3)
    rng = np.random.default_rng(3)
    th = initial_theta(lay)
    th += rng.normal(0, 0.1, th.size)
    x1, x2, tau_c, eta = 0.3, -0.4, 0.2, 7.0
    law = LearningLaw(variant="gradient", eta=eta)
    d = rates(law, lay, th, 1.0, x1, x2, 0.0, 0.0, tau_c,
              np.zeros(len(COUNTER_NAMES), dtype=np.int64))
    h = 1e-6
    grad = np.empty_like(th)
    for k in range(th.size):
        up, dn = th.copy(), th.copy()
        up[k] += h
        dn[k] -= h
        grad[k] = (output(lay, up, x1, x2)[0] - output(lay, dn, x1, x2)[0]) / (2 * h)
    assert np.allclose(d, -eta * tau_c * grad, rtol=1e-6, atol=1e-8)


def test_compare_writes_the_matrix_and_resumes(tmp_path, capsys):
    tests = ["stop-20-dry-asphalt", "mujump-low-high"]
    df = compare(tmp_path, tests=tests, controllers=["none", "pid"], workers=1, progress=False)
    assert len(df) == 4 and set(df["controller"]) == {"none", "pid"}
    for f in ("table.csv", "table.md", "cells", "stop_distance.png"):
        assert (tmp_path / f).exists(), f
    md = (tmp_path / "table.md").read_text()
    assert "| stop-20-dry-asphalt |" in md and "Stopping distance" in md
    none = df[(df["test"] == "stop-20-dry-asphalt") & (df["controller"] == "none")].iloc[0]
    pid = df[(df["test"] == "stop-20-dry-asphalt") & (df["controller"] == "pid")].iloc[0]
    assert none["lockup_time"] > 1.0 and pid["lockup_time"] == 0.0
    assert pid["stop_distance"] < none["stop_distance"]
    store = RowStore(tmp_path / "cells")
    assert len(store.keys()) == 4
    parts = store.parts()
    # a second run finds every cell done and runs nothing new
    compare(tmp_path, tests=tests, controllers=["none", "pid"], workers=1, progress=False)
    assert store.parts() == parts
    # a wider matrix runs only the missing cells
    compare(tmp_path, tests=tests, controllers=["none", "pid", "smc"], workers=1,
            progress=False)
    rows = list(store.rows().values())
    assert len(rows) == 6 and sum(r["controller"] == "smc" for r in rows) == 2
    assert cli.main(["compare", "--out", str(tmp_path), "--tests", *tests, "--controllers",
                     "pid", "--workers", "1", "--no-progress"]) == 0
    assert "Stopping distance" in capsys.readouterr().out


def test_compare_the_way_a_car_runs_it(tmp_path, capsys):
    # production sensing and the valves for every cell; the rule-based ABS in valve mode
    assert cli.main(["compare", "--out", str(tmp_path), "--tests", "stop-20-mf-dry-sharp",
                     "--controllers", "pid", "rule_based", "--sensing", "production",
                     "--actuator", "valves", "--workers", "1", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "production sensing, valves brake" in out
    df = pd.read_csv(tmp_path / "table.csv").set_index("controller")
    assert (df["switches_per_s"] > 0).all()  # both switch valves
    assert (df["longest_lock_s"] == 0.0).all()
    md = (tmp_path / "table.md").read_text()
    assert "Longest lock above 5 m/s" in md and "Valve state changes per second" in md
    with pytest.raises(ValueError, match="sensing = 'x'"):
        compare(tmp_path / "bad", sensing="x")


def test_compare_on_the_rig_gives_no_car_metrics_and_its_mu_jumps_happen(tmp_path):
    # issue 21: ε of 6.6-13.3 and MFDD of 76-130 m/s² on the rig, and a μ-jump at 20 m
    # that a 3 m rig stop never reaches
    from abslab.workflows.config import scenario_from_dict
    from abslab.workflows.scenarios import run_scenario
    from abslab.workflows.standard import on_plant

    df = compare(tmp_path, tests=["stop-100-dry-asphalt", "mujump-high-low"],
                 controllers=["pid"], plant="inteco", workers=1, progress=False)
    assert df["mfdd"].isna().all() and df["epsilon"].isna().all()
    md = (tmp_path / "table.md").read_text()
    assert "not given on the inteco" in md and "Mean fully developed" not in md
    d = on_plant(standard_tests()["mujump-high-low"], "inteco")
    assert d["road"]["segments"][1]["start"] == 1.0 and "for 1 m" in d["description"]
    r = run_scenario(scenario_from_dict(d))
    assert r.stop_distance > 1.0 and len(set(r["surface"])) == 2  # the jump happens
    # on the quarter car they stay
    q = compare(tmp_path / "q", tests=["stop-100-dry-asphalt"], controllers=["pid"],
                workers=1, progress=False)
    assert q["mfdd"].notna().all() and q["epsilon"].notna().all()


def test_quarter_car_config_validation():
    from abslab.errors import ConfigError
    from abslab.workflows.config import scenario_from_dict

    d = standard_tests()["stop-20-dry-asphalt"]
    d = json.loads(json.dumps(d))
    d["plant"]["actuator"] = "pwm"
    with pytest.raises(ConfigError, match="rig's only"):
        scenario_from_dict(d)
    d["plant"]["actuator"] = "hydraulic"
    d["plant"]["overrides"] = {"m": -5.0}
    with pytest.raises(ConfigError, match=r"plant.overrides.m = -5.0"):
        scenario_from_dict(d)
    d["plant"]["overrides"] = {}
    d["sensors"] = {"counts": 4096, "lag": 1}
    with pytest.raises(ConfigError, match=r"sensors\.lag: unknown key"):
        scenario_from_dict(d)

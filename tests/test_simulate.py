import json
import math

import numpy as np
import pandas as pd
import pytest

from abslab import cli
from abslab.core.controllers import PID, Constant, Measurement, Relay
from abslab.core.loop import simulate
from abslab.core.plants import IdealTorque, IntecoRig
from abslab.core.plants.core import RIG_TORQUE_LIMIT
from abslab.core.roads import RoadProfile
from abslab.errors import SensorError
from abslab.workflows.scenarios import build_controller, get_scenario, run_scenario


def test_seeded_runs_are_bit_identical_and_reset_clears_state():
    sc = get_scenario("paper")
    a = run_scenario(sc, seed=3)
    # reuse one controller object for two different runs: reset() must clear all its state
    ctrl = build_controller(sc)
    plant = IntecoRig("simulink")
    road = RoadProfile(("rough-ice", "compact-snow", "dry-asphalt"), (0.0, 0.5, 1.0))
    simulate(plant, road, ctrl, speed=12.0, t_max=0.3, seed=9)
    b = simulate(plant, road, ctrl, speed=20.0, t_max=3.0, seed=3)
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert a.status == b.status and a.t_end == b.t_end


def test_relay_demo_switches_at_its_switch_point():
    r = run_scenario(get_scenario("relay-demo"))
    assert r.terminated
    below = r["slip"] < 0.1
    assert np.all(r["command"][below] == 1.0)
    assert np.all(r["command"][~below] == 0.0)
    late = r.t > 0.3
    assert abs(np.mean(r["slip"][late]) - 0.1) < 0.01
    assert np.max(r["slip"][late]) < 0.2  # relay keeps the wheel from locking
    assert 1.0 < r.t_end < 2.0
    # road wheel at 1800 rpm
    assert r["omega_road"][0] == pytest.approx(1800 * 2 * math.pi / 60)


def test_constant_torque_locks_the_wheel():
    r = run_scenario(get_scenario("constant-torque"))
    assert r.terminated
    # 5 N m exceeds the largest friction torque r1 μ Fn ≈ 3.5 N m, so the wheel locks
    locked = r["omega_wheel"] < 1e-6
    assert locked.any() and np.all(locked[np.argmax(locked):])  # once locked, stays locked
    assert np.all(r["slip"][locked] == 1.0)


def test_pid_tracks_a_fixed_reference_on_the_rig():
    plant = IntecoRig("manual")
    road = RoadProfile.constant("rig", slip_ref=0.15)
    pid = PID(kp=1.0, kd=0.02, k_out=30.0, k_int=1000.0)
    r = simulate(plant, road, pid, speed=18.0, t_max=2.0)
    late = r.t > 0.4
    err = r["slip_ref"][late] - r["slip"][late]
    assert np.sqrt(np.mean(err**2)) < 0.005
    # its internal signals are the PD law and the integrating block
    tc = r["ctrl.tau_c"]
    assert np.allclose(tc, 0.02 * r["ctrl.de"] + 1.0 * r["ctrl.e"])
    assert np.allclose(r["ctrl.tau"], tc)  # no network
    unsat = r["command_applied"] == r["command"]
    assert np.allclose(r["command"][unsat],
                       30.0 * r["ctrl.tau"][unsat] + 1000.0 * r["ctrl.integral"][unsat])
    # the integral freezes while the command is clipped at zero torque with τ < 0
    assert np.all(r["command_applied"] >= 0)


def test_measurement_nan_is_a_clear_error():
    m = Measurement(0.1, float("nan"), 100.0, 0.1, 0.2)
    with pytest.raises(SensorError, match=r"measurement.wheel_speed = nan at t = 0.1"):
        m.check()
    relay = Relay(0.1)
    relay.reset(Ts=5e-4, command_range=(0.0, 1.0))
    with pytest.raises(SensorError):
        relay.step(m)


def test_relay_needs_a_finite_on_command():
    plant = IntecoRig("manual", actuator=IdealTorque())  # torque input without limit
    assert IntecoRig("manual").command_range == (0.0, RIG_TORQUE_LIMIT)  # the default has one
    with pytest.raises(ValueError, match=r"controller\.on"):
        simulate(plant, RoadProfile.constant("rig", 0.1), Relay(0.1), speed=10.0, t_max=0.01)


def test_truncated_run_and_result_files(tmp_path):
    plant = IntecoRig("manual")
    r = simulate(plant, RoadProfile.constant("rig", 0.1), Constant(0.5), speed=10.0, t_max=0.1)
    assert r.truncated and not r.terminated
    assert r.t_end == pytest.approx(0.1)
    assert len(r.t) == 200 and r.t[-1] == pytest.approx(0.0995)
    paths = r.save(tmp_path, stem="x")
    assert {p.name for p in paths} == {"x.parquet", "x.csv", "x_manifest.json"}
    df = pd.read_parquet(tmp_path / "x.parquet")
    pd.testing.assert_frame_equal(df, r.to_dataframe())
    csv = pd.read_csv(tmp_path / "x.csv")
    assert np.allclose(csv["slip"], r["slip"], rtol=1e-12)
    man = json.loads((tmp_path / "x_manifest.json").read_text())
    assert man["status"] == "truncated" and man["seed"] == 0 and man["n_samples"] == 200
    assert man["abslab_version"]


def test_stop_distance_is_the_integral_of_road_speed():
    r = run_scenario(get_scenario("relay-demo"))
    ts = r.t[1] - r.t[0]
    trap = np.sum(0.5 * (r["v_car"][1:] + r["v_car"][:-1])) * ts
    assert r["distance"][-1] == pytest.approx(trap, rel=1e-4)


def test_cli_simulate_relay_demo(tmp_path, capsys):
    rc = cli.main(["simulate", "relay-demo", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "terminated" in out and "stop time" in out and "distance" in out
    assert (tmp_path / "signals.parquet").exists() and (tmp_path / "signals_manifest.json").exists()


def test_cli_overrides_and_errors(tmp_path, capsys):
    rc = cli.main(["simulate", "paper", "--controller", "pid", "--set", "sim.t_max=0.05",
                   "--out", str(tmp_path), "--format", "csv"])
    assert rc == 0
    assert "pid on inteco/simulink, torque actuator" in capsys.readouterr().out
    rc = cli.main(["simulate", "paper", "--set", "sim.Ts=-1", "--out", str(tmp_path)])
    assert rc == 2
    assert "sim.Ts = -1" in capsys.readouterr().err


def test_cli_scenarios_and_friction(tmp_path, capsys):
    assert cli.main(["scenarios"]) == 0
    listing = capsys.readouterr().out
    assert "relay-demo" in listing and "split-mu-100-driver" in listing
    assert cli.main(["scenarios", "--show", "paper"]) == 0
    shown = capsys.readouterr().out
    assert "rough-ice" in shown
    # the gains the scenario runs with, though its file names only the kind
    assert "# kp = 1.0" in shown and "# [controller.network.learning]" in shown
    assert "# alpha = 10.0" in shown
    png = tmp_path / "f.png"
    assert cli.main(["friction", "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert cli.main(["friction", "--list"]) == 0
    assert "no interior peak" in capsys.readouterr().out


def test_cli_plot_and_standard_tests(tmp_path, capsys):
    rc = cli.main(["simulate", "stop-20-dry-asphalt", "--controller", "smc", "--out",
                   str(tmp_path), "--plot", "--format", "csv"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "smc on quarter_car/passenger-car, hydraulic actuator" in out
    assert (tmp_path / "run.png").stat().st_size > 10_000
    man = json.loads((tmp_path / "signals_manifest.json").read_text())
    assert man["config"]["controller"]["k"] == 200.0  # the quarter car's preset, not defaults
    rc = cli.main(["simulate", "relay-demo", "--out", str(tmp_path / "r"), "--plot"])
    assert rc == 0 and (tmp_path / "r" / "run.png").exists()


class GoesBad(Relay):
    """A user controller that returns NaN after 100 samples."""

    def step(self, m):
        self.k = getattr(self, "k", 0) + 1
        return float("nan") if self.k > 100 else super().step(m)


def test_a_run_that_goes_bad_keeps_what_it_finished():
    plant = IntecoRig("manual", actuator="pwm")
    r = simulate(plant, RoadProfile.constant("rig", 0.1), GoesBad(0.1), speed=18.0, t_max=1.0)
    assert r.status == "failed"
    assert "non-finite command" in r.reason and "t = 0.05" in r.reason
    assert len(r.t) == 100 and np.all(np.isfinite(r["slip"]))
    man = r.manifest()
    assert man["status"] == "failed" and man["reason"] == r.reason


def test_cli_controller_presets_and_error_paths(tmp_path, capsys):
    # the presets of compare (nf_smooth, nf_gradient) run from simulate too
    for preset in ("nf_smooth", "nf_gradient"):
        assert cli.main(["simulate", "paper", "--controller", preset, "--out",
                         str(tmp_path / preset), "--format", "csv"]) == 0
        manifest = (tmp_path / preset / "signals_manifest.json").read_text()
        assert '"variant": "gradient"' in manifest if preset == "nf_gradient" else \
            '"boundary_layer": 0.005' in manifest
    capsys.readouterr()
    # a preset the plant lacks is refused by name (rule_based needs the valves: no rig preset)
    assert cli.main(["simulate", "paper", "--controller", "pid_production"]) == 2
    err = capsys.readouterr().err
    assert "--controller 'pid_production': a preset the inteco plant does not have" in err
    # the error names the key as the user wrote it, not pydantic's union tag
    assert cli.main(["simulate", "paper", "--set", "controller.kp=-1"]) == 2
    err = capsys.readouterr().err
    assert "controller.kp = -1" in err and "neurofuzzy" not in err

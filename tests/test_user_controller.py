"""Controllers from outside abslab: a Python controller in a scenario, and a kind registered late.

``[controller] kind = "python"`` must run a user's class with the scenario's sensors, seed and
timing through run_scenario and the batch (bit for bit the hand-wired run), its key must follow
the user's code, and a compiled kind registered after ``abslab.workflows.config`` was imported must
be usable from scenario files and the batch.
"""

from __future__ import annotations

import copy
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import toy_controller as toy
from abslab.core.controllers import CONTROLLERS, register, unregister
from abslab.core.loop import simulate
from abslab.core.metrics import braking_metrics
from abslab.errors import ConfigError
from abslab.workflows.batch import scenario_key, simulate_batch
from abslab.workflows.config import load_toml, scenario_from_dict
from abslab.workflows.scenarios import build_plant, build_road, builtin_dict, run_scenario

#: A small rule-based ABS in plain Python, written against the public interface only: it
#: dumps while the wheel decelerates faster than ``decel`` (from the wheel speed alone),
#: then re-applies in steps.
USER_MODULE = '''
class Threshold:
    """Dump on strong wheel deceleration, re-apply in steps of ``step`` N m."""

    def __init__(self, decel=60.0, step=300.0, full=3000.0):
        self.decel, self.step_size, self.full = decel, step, full

    def reset(self, *, Ts, command_range, rng):
        self.Ts, self.u, self.w_prev, self.n = Ts, self.full, None, 0

    def step(self, m):
        self.n += 1
        if self.w_prev is not None:
            a = (m.wheel_speed - self.w_prev) * 0.31 / self.Ts
            self.u = 0.0 if a < -self.decel else min(self.full, self.u + self.step_size)
        self.w_prev = m.wheel_speed
        return self.u

    signal_names = ("samples",)

    def signals(self):
        return (float(self.n),)
'''


@pytest.fixture
def user_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    path = tmp_path / "user_abs_demo.py"
    path.write_text(textwrap.dedent(USER_MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "user_abs_demo", raising=False)  # this test's file
    monkeypatch.setenv("ABSLAB_ALLOW_PYTHON", "user_abs_demo")  # the module is trusted
    return path


def scenario_dict(**controller: object) -> dict[str, object]:
    d = copy.deepcopy(builtin_dict("stop-20-compact-snow"))
    d["sim"]["t_max"] = 1.0
    d["seed"] = 7
    d["sensors"] = {"teeth": 48, "wheel_noise": 0.2, "vehicle_noise": 0.05, "delay": 1}
    d["controller"] = {"kind": "python", "object": "user_abs_demo:Threshold", **controller}
    return d


def test_a_python_controller_runs_from_a_scenario_with_its_sensors_and_seed(user_module):
    sc = scenario_from_dict(scenario_dict(options={"decel": 40.0}))
    res = run_scenario(sc)
    import user_abs_demo

    ctrl = user_abs_demo.Threshold(decel=40.0)
    plant = build_plant(sc)
    by_hand = simulate(plant, build_road(sc), ctrl, sensors=sc.sensors, seed=7,
                       speed=sc.initial.speed, slip0=sc.initial.slip, Ts=sc.sim.Ts,
                       substeps=sc.sim.substeps, t_max=sc.sim.t_max, v_stop=sc.sim.v_stop)
    assert res.n_samples == by_hand.n_samples > 1000
    for k in by_hand.signals:
        assert np.array_equal(res[k], by_hand[k]), k
    # the sensors were the scenario's: the measured wheel speed is noisy and quantised
    assert not np.array_equal(res["omega_meas"], res["omega_wheel"])
    # the rule dumped and re-applied: the command moved both ways
    u = res["command"]
    assert u.min() == 0.0 and u.max() == 3000.0
    assert res["ctrl.samples"][-1] == res.n_samples
    # another seed draws other noise, so the run differs
    other = run_scenario(sc, seed=8)
    assert not np.array_equal(other["omega_meas"], res["omega_meas"])


def test_python_controllers_run_in_parallel_and_rows_follow_the_code(user_module):
    dicts = [scenario_dict(options={"decel": d}) for d in (30.0, 60.0)]
    batch = simulate_batch(dicts, workers=2)
    assert [r["status"] for r in batch.rows] == ["truncated", "truncated"]  # t_max = 1 s
    for d, row in zip(dicts, batch.rows, strict=True):
        single = braking_metrics(run_scenario(scenario_from_dict(d), trace=False))
        assert row["iae"] == single["iae"] and row["command_tv"] == single["command_tv"]
    assert batch.rows[0]["command_tv"] != batch.rows[1]["command_tv"]
    # editing the user's module changes the run key (a resumed batch recomputes the row)
    sc = scenario_from_dict(dicts[0])
    key = scenario_key(sc)
    user_module.write_text(user_module.read_text() + "\n# tuned the rule\n")
    assert scenario_key(sc) != key


def test_python_controller_errors_name_the_field(user_module):
    cases = [
        ({"object": "no_such_module_xyz:Threshold"}, r"controller.object = "
         r"'no_such_module_xyz:Threshold': no module 'no_such_module_xyz'"),
        ({"object": "user_abs_demo:Nope"}, r"has no attribute 'Nope'"),
        ({"object": "user_abs_demo"}, r"controller.object = 'user_abs_demo': String "
         r"should match pattern"),
        ({"options": {"decel": float("inf")}}, r"controller.options = .*decel = inf"),
    ]
    for ctrl, pattern in cases:
        d = scenario_dict()
        d["controller"] = {**d["controller"], **ctrl}
        with pytest.raises(ConfigError, match=pattern):
            scenario_from_dict(d, allow_python=True)
    with pytest.raises(ConfigError, match=r"controller.options = \{'bogus': 1\}: "
                                          r"user_abs_demo:Threshold refused them"):
        run_scenario(scenario_from_dict(scenario_dict(options={"bogus": 1})))


def test_a_kind_registered_after_import_works_from_toml_and_the_batch(tmp_path):
    d = scenario_dict()
    d["controller"] = {"kind": "toy_p", "gain": 8000.0, "bias": 500.0}
    with pytest.raises(ConfigError, match=r"controller.kind = 'toy_p': unknown"):
        scenario_from_dict(d)
    register(toy.ENTRY)
    try:
        assert "toy_p" in CONTROLLERS
        sc = scenario_from_dict(d)
        assert isinstance(sc.controller, toy.ToyConfig)
        assert sc.model_dump(mode="json")["controller"] == {"kind": "toy_p", "gain": 8000.0,
                                                            "bias": 500.0}
        toml = tmp_path / "toy.toml"
        toml.write_text(
            "[road]\nsegments = [{ surface = 'dry-asphalt' }]\n[initial]\nspeed = 20.0\n"
            "[sim]\nt_max = 0.2\n[plant]\nkind = 'quarter_car'\n"
            "[controller]\nkind = 'toy_p'\ngain = 8000.0\n")
        assert load_toml(toml).controller.gain == 8000.0
        with pytest.raises(ConfigError, match=r"controller.gain = -1.0: .*greater"):
            scenario_from_dict({**d, "controller": {"kind": "toy_p", "gain": -1.0}})
        batch = simulate_batch([d, d | {"seed": 3}], workers=2)
        single = braking_metrics(run_scenario(sc, trace=False))
        assert batch.rows[0]["status"] == "truncated" and batch.rows[1]["status"] == "truncated"
        assert batch.rows[0]["iae"] == single["iae"] != batch.rows[1]["iae"]
    finally:
        unregister("toy_p")
    with pytest.raises(ConfigError, match=r"controller.kind = 'toy_p': unknown"):
        scenario_from_dict(d)

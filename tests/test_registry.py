"""Adding a compiled controller: one module plus one registry line, on both plants."""

import numpy as np
import pytest

import toy_controller as toy
from abslab.core.controllers import register, unregister
from abslab.core.controllers.registry import build_controller
from abslab.core.loop import simulate
from abslab.core.plants import IntecoRig, QuarterCar
from abslab.core.roads import RoadProfile
from abslab.errors import ConfigError


@pytest.fixture(scope="module", autouse=True)
def registered():
    register(toy.ENTRY)
    yield
    unregister("toy_p")


@pytest.mark.parametrize(("plant", "gain", "bias", "speed"), [
    (IntecoRig("simulink", actuator="torque", torque_limit=20.0), 40.0, 2.0, 20.0),
    (QuarterCar(), 8000.0, 800.0, 27.8),
])
def test_toy_compiled_controller_runs_on_both_plants(plant, gain, bias, speed):
    road = RoadProfile(("dry-asphalt", "compact-snow"), (0.0, 0.5))
    ctrl = build_controller(toy.ToyConfig(kind="toy_p", gain=gain, bias=bias), plant)
    a = simulate(plant, road, ctrl, speed=speed, t_max=1.0)
    assert isinstance(ctrl.compiled_spec(), toy.ToySpec)  # it ran in the compiled loop
    # the same controller stepped from Python (its Python step runs the same compiled law)
    b = simulate(plant, road, build_controller(toy.ToyConfig(kind="toy_p", gain=gain,
                                                             bias=bias), plant),
                 speed=speed, t_max=1.0, compiled=False)
    assert a.status == b.status and a.n_samples == b.n_samples > 100
    for k in a.signals:
        assert np.array_equal(a[k], b[k]), k
    # the law did act: the command follows bias + gain * error, clipped
    e = a["slip_ref"] - a["slip_meas"]
    lo, hi = plant.command_range
    assert np.array_equal(a["command"], np.clip(bias + gain * e, lo, hi))
    assert np.array_equal(a["ctrl.steps"], np.arange(1, a.n_samples + 1, dtype=float))
    assert a.accumulated["segments"][1]["samples"] > 0  # it reached the second surface


def test_registry_refuses_a_kind_twice_and_names_unknown_kinds():
    with pytest.raises(ValueError, match="registered already"):
        register(toy.ENTRY)
    with pytest.raises(ConfigError, match=r"controller\.kind = None"):
        build_controller(object(), QuarterCar())


def test_registry_refuses_a_tuning_parameter_its_config_lacks():
    import dataclasses

    unregister("toy_p")
    try:
        for bad in ("no_such_gain", "gain.inner"):
            entry = dataclasses.replace(toy.ENTRY, tuning={bad: (0.1, 1.0, True)})
            with pytest.raises(ValueError, match=rf"tuning parameter '{bad}' is not a field"):
                register(entry)
        register(dataclasses.replace(toy.ENTRY, tuning={"gain": (0.1, 1.0, True)}))
        unregister("toy_p")
    finally:
        register(toy.ENTRY)
    # every built-in kind's search space names its own fields, nested ones included
    from abslab.core.controllers import CONTROLLERS
    assert "network.learning.alpha" in CONTROLLERS["neurofuzzy"].tuning
    assert "reapply_max" in CONTROLLERS["five_phase"].tuning


def test_builtin_registry_is_complete():
    from abslab.core.controllers import CONTROLLERS
    from abslab.workflows.standard import PRESETS

    assert list(CONTROLLERS)[:9] == ["constant", "relay", "bang_bang", "smc", "pid",
                                     "neurofuzzy", "rule_based", "five_phase", "python"]
    assert list(PRESETS["quarter_car"]) == [
        "none", "relay", "bang_bang", "smc", "pid", "pid_valve_tuned", "pid_production",
        "pid_production_tuned", "neurofuzzy", "nf_smooth", "nf_gradient",
        "neurofuzzy_valve_tuned", "neurofuzzy_production", "neurofuzzy_production_tuned",
        "rule_based", "rule_based_fixed", "rule_based_tuned", "five_phase"]


@pytest.mark.slow  # cold-compile subprocesses
def test_a_user_controller_does_not_poison_the_compile_cache(tmp_path):
    # A loop compiled for a spec type from outside abslab must not enter abslab's cache
    # index: a later process without that module would fail to load the index.
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    here = str(Path(__file__).parent)
    use_toy = (
        f"import sys; sys.path.insert(0, {here!r}); import toy_controller as t;"
        "from abslab.core.controllers import register; register(t.ENTRY);"
        "from abslab.core.plants import QuarterCar; from abslab.core.roads import RoadProfile;"
        "from abslab.core.loop import simulate;"
        "simulate(QuarterCar(), RoadProfile.constant('dry-asphalt'), t.Toy(8000.0),"
        " speed=20.0, t_max=0.01)"
    )
    plain = ("from abslab.workflows.scenarios import get_scenario, run_scenario;"
             "print(run_scenario(get_scenario('paper')).status)")
    for code in (plain, use_toy, plain):
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=600, cwd=tmp_path)
        assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "terminated"

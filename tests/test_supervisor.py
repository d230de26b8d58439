"""The production layers around the paper's scheme and PID (issue 36, item 3).

What each layer is for, shown on a run where it must act: the lock supervisor catches the lock
that the bare scheme makes when its reference is past the road's peak; the μ-jump detector's
ramp builds the torque of a higher-grip road faster than the integral alone; with the layers
off the scheme is the paper's, signal for signal.
"""

import numpy as np
import pytest

from abslab.core.controllers.scheme import PIDConfig, SlipControlScheme
from abslab.core.controllers.supervisor import (
    DUMPING,
    JUMP_RAMP,
    SUPERVISOR_SIGNALS,
    SupervisorConfig,
)
from abslab.core.metrics import LOCK_SPEED, LOCKUP_SLIP, braking_metrics
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import standard_tests, with_controller


def _scenario(test, preset, *, slip_ref=None, production=None, hardware=None,
              sensing=None, reference=None):
    sc = with_controller(standard_tests(None)[test], preset, None, sensing, "valves", hardware)
    d = sc.model_dump(mode="json", exclude_none=True, by_alias=True)
    if slip_ref is not None:
        d["road"]["slip_ref"] = slip_ref
    if reference is not None:
        d["sensors"]["reference"] = reference
    if production is not None:
        d["controller"]["production"] = production
    return scenario_from_dict(d)


def _lock_s(res):
    fast = res["v_car"] > LOCK_SPEED
    return float(np.sum((res["slip"] > LOCKUP_SLIP) & fast)) * float(res["t"][1] - res["t"][0])


@pytest.mark.parametrize("test", ["stop-100-ice-peaked", "stop-20-mf-ice-sharp"])
@pytest.mark.parametrize("preset", ["pid_production", "neurofuzzy_production"])
def test_the_supervisor_catches_the_lock_the_bare_scheme_makes(preset, test):
    """A reference far past an icy road's peak (λ* 0.02-0.05), on production hardware.

    The preset's own gains and law without the layers drive the wheel into a lock (1.4-2.5 s;
    the paper's scheme on sharp ice to the stop); inside the layers the wheel never locks
    for 0.1 s: the supervisor bounds the reference at lock_slip − lock_margin and dumps on
    every dive, and the stop is shorter.
    """
    def run(layers):
        sc = _scenario(test, preset, slip_ref=0.6, hardware="production")
        d = sc.model_dump(mode="json", exclude_none=True)
        if not layers:
            del d["controller"]["production"]
        return run_scenario(scenario_from_dict(d))
    bare, sup = run(False), run(True)
    assert bare.terminated and sup.terminated
    assert "ctrl.interventions" not in bare.signals
    assert braking_metrics(bare)["longest_lock_s"] > 1.0
    assert braking_metrics(sup)["longest_lock_s"] < 0.1
    assert _lock_s(sup) < 0.05 * _lock_s(bare)
    assert sup["ctrl.interventions"][-1] >= 1
    assert np.any(sup["ctrl.supervisor"] == DUMPING)
    cfg = SupervisorConfig()
    assert np.max(sup["ctrl.slip_ref_used"]) == pytest.approx(cfg.lock_slip - cfg.lock_margin)
    assert sup.stop_distance < 0.95 * bare.stop_distance


def test_the_supervisor_leaves_a_stable_stop_to_the_law():
    """On dry asphalt at the oracle's reference the wheel never dives: no intervention."""
    res = run_scenario(_scenario("stop-100-dry-asphalt", "pid", production={}))
    assert res.terminated
    assert res["ctrl.interventions"][-1] == 0


def test_the_mu_jump_ramp_builds_a_higher_grip_roads_torque_sooner():
    """Ice to asphalt with low-gain PID (``pid_valve_tuned``: k_int ≈ 9,300).

    Its integral alone climbs to the asphalt's torque in about 0.3 s; with the μ-jump ramp
    the torque over the first 0.2 s on asphalt is higher, and the stop shorter.
    """
    def after_jump(production):
        res = run_scenario(_scenario("mujump-low-high", "pid_valve_tuned",
                                     production=production))
        k = np.flatnonzero(np.diff(res["surface"]) != 0)[0] + 1
        n = round(0.2 / float(res["t"][1] - res["t"][0]))
        return float(np.mean(res["torque"][k:k + n])), res
    slow, bare = after_jump({"jump_rate": 0.0})
    fast, res = after_jump({"jump_rate": 0.5})
    assert np.any(res["ctrl.supervisor"] == JUMP_RAMP)
    assert fast > 1.05 * slow
    assert res.stop_distance < bare.stop_distance


def test_without_the_layers_the_scheme_is_the_papers():
    """``production = None`` records no supervisor signal and runs the bare law bit for bit."""
    bare = run_scenario(_scenario("stop-20-compact-snow", "pid"))
    assert not any(f"ctrl.{s}" in bare.signals for s in SUPERVISOR_SIGNALS)
    same = run_scenario(_scenario("stop-20-compact-snow", "pid"))
    np.testing.assert_array_equal(bare["torque"], same["torque"])
    # layers that can never act (thresholds out of reach, no ramp, a filter far above the
    # loop's bandwidth) change the stop by well under a per cent
    inert = {"slip_filter_hz": 500.0, "lock_decel": 500.0, "lock_margin": 0.5,
             "lock_slip": 0.99, "jump_rate": 0.0}
    res = run_scenario(_scenario("stop-20-compact-snow", "pid", production=inert))
    assert res["ctrl.interventions"][-1] == 0
    assert res.stop_distance == pytest.approx(bare.stop_distance, rel=0.01)


def test_bad_layers_are_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"controller\.production\.lock_margin"):
        SupervisorConfig(lock_margin=0.6, lock_slip=0.5)
    with pytest.raises(ValueError, match="dump_rate"):
        PIDConfig(kind="pid", production={"dump_rate": -1.0})
    ctrl = SlipControlScheme(production=SupervisorConfig())
    assert ctrl.signal_names[-len(SUPERVISOR_SIGNALS):] == SUPERVISOR_SIGNALS
    assert ctrl.describe()["production"]["lock_decel"] == SupervisorConfig().lock_decel


def test_tune_searches_a_production_presets_layers_and_runs_it_on_production_hardware():
    from abslab.workflows.study import StudyConfig
    from abslab.workflows.tune import TuneConfig, _holdout_study, controller_space

    space = controller_space("pid_production")
    assert {"kp", "k_int", "production.lock_margin", "production.dump_rate"} <= set(space)
    assert "production.lock_margin" not in controller_space("pid")
    assert set(controller_space("rule_based_fixed")) == set(controller_space("rule_based"))
    with pytest.raises(ConfigError, match="'five' has no tuning space"):
        controller_space("five")
    with pytest.raises(ValueError, match="hardware = 'production'"):
        TuneConfig(hardware="production")  # the hydraulic brake
    cfg = TuneConfig(hardware="production", actuator="valves", controllers=["pid_production"])
    study = _holdout_study(cfg, "tuned.toml")  # type: ignore[arg-type]
    assert isinstance(study, StudyConfig) and study.hardware == "production"


def test_a_study_on_production_hardware_runs_every_run_there():
    from abslab.workflows.standard import PRODUCTION_CONTROL_PERIOD
    from abslab.workflows.study import StudyConfig, expand

    st = StudyConfig(name="hw", draws=1, bases=["stop-20-dry-asphalt"],
                     controllers=["pid", "rule_based"], hardware="production",
                     fixed={"plant.actuator": "valves",
                            "plant.actuator_params": {"command": "torque"}})
    runs = expand(st)
    assert len(runs) == 2
    for r in runs:
        assert r.scenario.sim.control_period == PRODUCTION_CONTROL_PERIOD
        assert r.scenario.plant.actuator_params["driver_pressure"] == "estimated"
    rb = next(r for r in runs if r.scenario.controller.kind == "rule_based")
    assert rb.scenario.plant.actuator_params["command"] == "valves"


def test_an_export_that_would_drop_the_layers_is_refused(tmp_path):
    from abslab.interop.export import export

    sc = _scenario("stop-20-dry-asphalt", "neurofuzzy_production")
    d = sc.model_dump(mode="json", exclude_none=True)
    with pytest.raises(ConfigError, match=r"controller\.production: format = 'c'"):
        export(d, "c", tmp_path / "c")
    assert not (tmp_path / "c").exists()
    files = export(d, "fll", tmp_path / "fll")  # the network alone is the network
    assert files and files[0].suffix == ".fll"

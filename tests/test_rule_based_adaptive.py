"""The rule-based ABS's production adaptations (issue 36): each acts where it is meant to.

Every run here is production sensing, the estimated reference and production hardware (the
valves with their response, the ECU's pressure estimate, a 5 ms ECU period, tyre
relaxation): where the adaptations are meant to act.
"""

import numpy as np
import pytest

from abslab.core.controllers.rule_based import (
    MODE_HIGH_SLIP,
    MODE_LOW_MU,
    MODE_ROUGH,
    RuleBasedConfig,
)
from abslab.core.metrics import LOCK_SPEED, braking_metrics
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import standard_tests, with_controller


def _run(test, preset):
    """``preset`` on ``test`` (a standard test's name or dict) on production hardware."""
    if isinstance(test, str):
        test = standard_tests(None)[test]
    sc = with_controller(test, preset, None, "production", "valves", "production")
    d = sc.model_dump(mode="json", exclude_none=True, by_alias=True)
    d["sensors"]["reference"] = "estimated"
    d["sim"]["t_max"] = 60.0
    return run_scenario(scenario_from_dict(d))


def test_the_adaptive_cycle_is_the_default_and_the_fixed_one_a_preset():
    assert RuleBasedConfig(kind="rule_based").adaptive is True
    sc = with_controller(standard_tests(None)["stop-20-dry-asphalt"], "rule_based_fixed")
    assert sc.controller.adaptive is False  # type: ignore[union-attr]


@pytest.mark.parametrize("test", ["stop-100-compact-snow", "stop-20-rough-ice"])
def test_it_finds_the_high_peak_slip_of_the_papers_snow_and_ice(test):
    """The paper's compact snow and rough ice peak at 31 % and 39 % slip.

    The fixed cycle dumps at 10 % slip and stops 1.9-2.1× the ideal there; the adaptive one
    learns a threshold of 30 % or more (three times its start) and stops at least 25 %
    shorter.
    """
    fixed, adaptive = _run(test, "rule_based_fixed"), _run(test, "rule_based")
    assert fixed.terminated and adaptive.terminated
    assert adaptive.stop_distance < 0.75 * fixed.stop_distance
    fast = adaptive["v_car"] > LOCK_SPEED
    assert adaptive["ctrl.slip_threshold"][fast].max() >= 0.3 - 1e-9
    assert float(np.max(fixed["ctrl.slip_threshold"])) == pytest.approx(0.1)


def _mode_share(res, bit):
    fast = res["v_car"] > LOCK_SPEED
    return float(np.mean((res["ctrl.mode"][fast].astype(int) & int(bit)) > 0))


def test_rough_road_widening_acts_on_rough_roads_only():
    def rough_share(test):
        return _mode_share(_run(test, "rule_based"), MODE_ROUGH)
    assert rough_share("stop-100-burckhardt-dry-asphalt") == 0.0
    assert rough_share("washboard-20-burckhardt-dry-asphalt") > 0.5
    assert rough_share("rough-c-100-burckhardt-wet-asphalt") > 0.3
    res = _run("stop-100-burckhardt-dry-asphalt", "rule_based")
    assert braking_metrics(res)["longest_lock_s"] == 0.0


def _run_on(surface, preset="rule_based", speed=20.0):
    """``preset`` from ``speed`` on a uniform road of ``surface``."""
    d = standard_tests(None)["stop-20-dry-asphalt"]
    d = {**d, "name": f"stop-{surface}",
         # slip_ref: the loose surfaces have no peak to track (the rule-based cycle uses none)
         "road": {**d["road"], "slip_ref": 0.5,
                  "segments": [{**d["road"]["segments"][0], "surface": surface}]},
         "initial": {**d.get("initial", {}), "speed": speed}}
    return _run(d, preset)


def _mean_slip(res):
    return float(np.mean(res["slip"][res["v_car"] > LOCK_SPEED]))


def test_where_mu_rises_with_slip_it_runs_deep_slip_and_meets_the_locked_wheel_target():
    """Loose gravel's μ rises to the lock.

    The adaptive cycle stops within issue 36's target of 1.3× the locked wheel's, the fixed
    one does not; it runs the wheel at a quarter or more of slip there, and at under 15 % on
    dry asphalt. The high-slip mode's flag (λ1 past 30 %) is rarely what does it on
    production hardware: the dives cap λ1 near 18 % (docs/production.md). It never comes on
    on the 20 m/s dry-asphalt and sharp-ice stops (peaks at 17 % and 3 %); on wet asphalt
    it does (docs/production.md: a known miss, not asserted here).
    """
    gravel = _run_on("loose-gravel")
    locked = _run_on("loose-gravel", "none").stop_distance
    assert gravel.stop_distance <= 1.3 * locked
    assert _run_on("loose-gravel", "rule_based_fixed").stop_distance > 1.3 * locked
    assert _mean_slip(gravel) > 0.25
    dry = _run_on("burckhardt-dry-asphalt")
    assert _mean_slip(dry) < 0.15
    for res in (dry, _run_on("mf-ice-sharp")):
        assert _mode_share(res, MODE_HIGH_SLIP) == 0.0


def test_the_single_dump_acts_on_low_mu_only():
    """On sharp ice (μ* = 0.1) the cycle recognises low μ and dumps once, fully.

    On dry asphalt it never does.
    """
    assert _mode_share(_run_on("mf-ice-sharp"), MODE_LOW_MU) > 0.3
    assert _mode_share(_run_on("burckhardt-dry-asphalt"), MODE_LOW_MU) == 0.0


def test_the_pressure_steps_grow_where_the_re_apply_runs_long():
    """The stepped re-apply's build pulses lengthen while it lasts past its 0.1 s target.

    The valve duty in the stepped phase (phase 6) reads the pulses' length: the fixed
    cycle's is its 2 ms in 17 ms (0.11); the adaptive one's is longer on dry asphalt and on
    sharp ice (measured 0.16 and 0.14), where its re-apply would otherwise take longer.
    """
    def stepped_duty(res):
        on = (res["ctrl.phase"] == 6) & (res["v_car"] > LOCK_SPEED)
        return float(np.mean(np.clip(res["command"][on], 0.0, None)))
    for surface in ("burckhardt-dry-asphalt", "mf-ice-sharp"):
        fixed = stepped_duty(_run_on(surface, "rule_based_fixed"))
        assert fixed == pytest.approx(0.002 / 0.017, rel=0.15)
        assert stepped_duty(_run_on(surface)) > 1.15 * fixed, surface

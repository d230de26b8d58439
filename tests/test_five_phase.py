"""The five-phase wheel-acceleration ABS: what it needs, its cycle, its adaptation, no lock."""

import numpy as np
import pytest

from abslab import QuarterCar, RoadProfile, simulate
from abslab.core.controllers import FivePhase
from abslab.core.controllers.five_phase import (
    FAST_REAPPLY,
    HOLD_REAPPLY,
    HOLD_RECOVER,
    RELEASE,
    SLOW_REAPPLY,
)
from abslab.core.metrics import LOCK_SPEED, braking_metrics
from abslab.core.roads import get_surface
from abslab.errors import ConfigError
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import quarter_car_tests, standard_tests, with_controller


def cycles_per_s(res):
    """Releases entered from a re-apply phase (a new cycle), per second above 5 m/s."""
    ph, fast = res["ctrl.phase"], res["v_car"] > LOCK_SPEED
    new = (ph[1:] == RELEASE) & np.isin(ph[:-1], (FAST_REAPPLY, HOLD_REAPPLY, SLOW_REAPPLY, 0))
    return np.count_nonzero(new & fast[1:]) / (np.count_nonzero(fast) * res.Ts)


def test_it_needs_the_valves_in_valve_mode():
    with pytest.raises(ConfigError, match=r"controller\.kind = 'five_phase' commands the valves"):
        simulate(QuarterCar(), RoadProfile.constant("dry-asphalt"), FivePhase(), speed=20.0,
                 t_max=0.1)
    sc = with_controller(standard_tests()["stop-20-dry-asphalt"], "five_phase")
    assert sc.plant.actuator_name == "valves"


@pytest.mark.parametrize("name", ["stop-20-dry-asphalt", "stop-100-burckhardt-dry-asphalt"])
@pytest.mark.parametrize("sensing", [None, "production"])
def test_a_few_cycles_per_second_on_asphalt(name, sensing):
    res = run_scenario(with_controller(standard_tests(None)[name], "five_phase", None, sensing))
    f = cycles_per_s(res)
    assert 3.0 <= f <= 15.0, f  # several cycles per second on high grip (abs-practice.md)
    assert braking_metrics(res)["lockup_time_fast"] == 0.0
    mu = get_surface(standard_tests(None)[name]["road"]["segments"][0]["surface"]).curve.peak[1]
    v0 = res["v_car"][0]
    # it uses most of the grip, not all: measured 1.1-1.37 of the ideal point mass (the
    # Bosch cycle 1.16-1.18); the bound guards against a cycle that stops working
    assert res.stop_distance < 1.4 * v0 ** 2 / (2 * 9.81 * mu)


def test_the_phases_run_in_their_order():
    # every phase change is one the cycle allows: 0→1, 1→2, 2→{1,3}, 3→{1,4}, 4→{1,5}, 5→1
    res = run_scenario(with_controller(standard_tests(None)["stop-20-burckhardt-snow"],
                                       "five_phase", None, "production"))
    ph = res["ctrl.phase"].astype(int)
    fast = res["v_car"] > 2.5  # above v_off, where the ABS is on
    allowed = {(0, 1), (1, 2), (2, 1), (2, 3), (3, 1), (3, 4), (4, 1), (4, 5), (5, 1)}
    i = np.flatnonzero((np.diff(ph) != 0) & fast[1:])
    seen = {(int(ph[k]), int(ph[k + 1])) for k in i}
    assert seen <= allowed, seen - allowed
    assert {(1, 2), (2, 3), (3, 4), (4, 5), (5, 1)} <= seen  # the whole cycle, not a part


def test_the_fast_reapply_adapts_to_the_grip():
    # on ice the fast re-apply shrinks (it overshoots the low lock pressure), on asphalt it
    # stays longer: the adaptation replaces the pressure that is not measured
    def mean_fast_reapply(name):
        res = run_scenario(with_controller(standard_tests(None)[name], "five_phase", None,
                                           "production"))
        ph = res["ctrl.phase"]
        runs = np.diff(np.flatnonzero(np.diff(np.r_[0, ph == FAST_REAPPLY, 0]) != 0))[::2]
        return runs.mean() * res.Ts, res
    ice, res_ice = mean_fast_reapply("stop-20-mf-ice-sharp")
    dry, _ = mean_fast_reapply("stop-20-burckhardt-dry-asphalt")
    assert ice < 0.5 * dry, (ice, dry)
    assert np.any(res_ice["ctrl.phase"] == HOLD_RECOVER)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(quarter_car_tests()))
def test_no_lock_above_5_m_s_with_production_sensing(name):
    res = run_scenario(with_controller(standard_tests(None)[name], "five_phase", None,
                                       "production"), trace=False)
    m = braking_metrics(res)
    assert m["longest_lock_s"] <= 0.1, m["longest_lock_s"]

"""The rule-based (Bosch-type) ABS: what it needs, its cycle, and no lock on any standard test."""

import numpy as np
import pytest

from abslab import QuarterCar, RoadProfile, simulate
from abslab.core.controllers import RuleBased
from abslab.core.controllers.rule_based import DUMP, HOLD_RECOVER
from abslab.core.metrics import LOCK_SPEED, braking_metrics
from abslab.core.plants import Valves
from abslab.core.roads import get_surface
from abslab.errors import ConfigError
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import quarter_car_tests, standard_tests, with_controller


def cycles_per_s(res):
    """New ABS cycles per second above the lock speed.

    A new cycle is a dump entered from anything but the recovery hold.
    """
    ph, fast = res["ctrl.phase"], res["v_car"] > LOCK_SPEED
    new = (ph[1:] == DUMP) & (ph[:-1] != DUMP) & (ph[:-1] != HOLD_RECOVER) & fast[1:]
    return np.count_nonzero(new) / (np.count_nonzero(fast) * res.Ts)


def test_it_needs_the_valves_in_valve_mode():
    road = RoadProfile.constant("dry-asphalt")
    with pytest.raises(ConfigError, match=r"controller\.kind = 'rule_based' commands the valves"):
        simulate(QuarterCar(), road, RuleBased(), speed=20.0, t_max=0.1)
    with pytest.raises(ConfigError, match="command range"):
        simulate(QuarterCar(actuator=Valves(command="torque")), road, RuleBased(), speed=20.0,
                 t_max=0.1)
    sc = with_controller(standard_tests()["stop-20-dry-asphalt"], "rule_based")
    assert sc.plant.actuator_name == "valves"  # the standard tests give it the valves


@pytest.mark.parametrize("name", ["stop-20-dry-asphalt", "stop-100-burckhardt-dry-asphalt"])
@pytest.mark.parametrize("sensing", [None, "production"])
@pytest.mark.parametrize("preset", ["rule_based", "rule_based_fixed"])
def test_a_few_cycles_per_second_on_asphalt(name, sensing, preset):
    res = run_scenario(with_controller(standard_tests(None)[name], preset, None, sensing))
    f = cycles_per_s(res)
    # production ABS cycles several times per second on high grip (abs-practice.md)
    assert 3.0 <= f <= 15.0, f
    m = braking_metrics(res)
    if preset == "rule_based_fixed":
        assert m["lockup_time_fast"] == 0.0
    else:  # the adaptive cycle, nearer the peak, may touch 90 % slip briefly (17 ms measured)
        assert m["longest_lock_s"] <= 0.1, m["longest_lock_s"]
    # it uses the grip: within 20 % of the ideal point mass braked at the peak
    mu = get_surface(standard_tests(None)[name]["road"]["segments"][0]["surface"]).curve.peak[1]
    v0 = res["v_car"][0]
    assert res.stop_distance < 1.2 * v0 ** 2 / (2 * 9.81 * mu)


@pytest.mark.slow
@pytest.mark.parametrize("name", [*quarter_car_tests(), *(
    t for t in standard_tests("car") if t != "split-mu-100")])
def test_no_lock_above_5_m_s_with_production_sensing(name):
    # on the car: every test but split μ with the steering held, which turns every car away
    # (its wheels then slide across the path: docs/vehicle.md)
    res = run_scenario(with_controller(standard_tests(None)[name], "rule_based", None,
                                       "production"), trace=False)
    m = braking_metrics(res)
    assert m["longest_lock_s"] <= 0.1, m["longest_lock_s"]

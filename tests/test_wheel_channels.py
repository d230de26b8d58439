"""Wheel channels: a plant with two braked wheels, each with its own controller.

The toy plant of ``tests/toy_two_wheels.py`` (two wheels under one block) runs through the
same loop, sample protocol and drivers as the one-wheel plants: against the analytic stops of
one and of two locked wheels, against the one-wheel toy plant (two equal wheels under twice
the mass brake as one wheel does), compiled against stepped from Python bit for bit, and
through the Stepper with one command per wheel.  Its loops are compiled afresh in each
process (a type from outside abslab), so the tests are slow.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import toy_plant
import toy_two_wheels
from abslab.core.controllers import Constant
from abslab.core.loop import simulate
from abslab.core.metrics import braking_metrics
from abslab.core.plants import register_plant, unregister_plant
from abslab.core.roads import RoadProfile
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import (
    build_controller,
    build_plant,
    build_road,
    build_sensors,
    build_stepper,
    run_scenario,
)
from abslab.workflows.standard import standard_tests, with_controller

pytestmark = pytest.mark.slow  # the loops are compiled afresh for the toy plants

G = 9.81


@pytest.fixture
def pair():
    register_plant(toy_two_wheels.ENTRY)
    yield toy_two_wheels
    unregister_plant("toy_pair")


def _road():
    return RoadProfile.constant("dry-asphalt")


def test_two_locked_wheels_and_one_stop_the_block_as_the_analytic_solutions_say(pair):
    plant = toy_two_wheels.WheelPair()
    road = _road()
    mu1 = float(road.surfaces[0].curve.mu(1.0))
    kw = dict(speed=20.0, t_max=10.0, v_stop=0.5)
    both = simulate(plant, road, Constant(3000.0), **kw)
    one = simulate(plant, road, [Constant(3000.0), Constant(0.0)], **kw)
    assert both.status == one.status == "terminated"
    # both locked: v' = -mu(1) g.  The front alone: mu(1) m g / 2 brakes the block and the
    # rear wheel, which rolls free (ω = v / r, J ω' = r F): a = mu(1) m g / 2 / (m + J / r²)
    p = plant.params
    for res, a in ((both, mu1 * G), (one, 0.5 * mu1 * p.m * G / (p.m + p.J / p.r**2))):
        assert res.stop_distance == pytest.approx((20.0**2 - 0.5**2) / (2 * a), rel=2e-3)
    # each wheel's own signals, named by wheel; the body's once
    assert {"slip.front", "slip.rear", "torque.front", "command.rear", "v_car", "t"} <= set(
        one.signals)
    assert "slip" not in one.signals
    assert (one["slip.front"][100:] > 0.999).all() and (one["slip.rear"] < 0.01).all()
    assert (one["command.rear"] == 0.0).all() and (one["command.front"] == 3000.0).all()
    # the accumulated metrics per wheel, and summed
    acc = one.accumulated
    n = one.n_samples
    assert acc["wheels"]["front"]["segments"][0]["samples"] == n
    assert acc["segments"][0]["samples"] == 2 * n
    assert acc["wheels"]["front"]["segments"][0]["lockup_samples"] > 0.9 * n
    assert acc["wheels"]["rear"]["segments"][0]["lockup_samples"] == 0
    # summarised from the sums, each wheel's too
    summary = braking_metrics(one)
    dt = 5e-4
    assert summary["wheels"]["front"]["lockup_time"] == pytest.approx(
        acc["wheels"]["front"]["segments"][0]["lockup_samples"] * dt)
    assert summary["wheels"]["rear"]["lockup_time"] == 0.0
    assert summary["status"] == "terminated"


def test_two_equal_wheels_under_twice_the_mass_brake_as_the_one_wheel_toy(pair):
    # each wheel of the pair carries m g / 2 of a block of mass m: the one-wheel toy with
    # mass m / 2, under the same slip controller, brakes the same way (to RK4's rounding)
    register_plant(toy_plant.ENTRY)
    try:
        test = standard_tests()["stop-20-compact-snow"]
        d = with_controller(test, "pid", "toy_block").model_dump(mode="json")
        single = scenario_from_dict(d | {"plant": {
            "kind": "toy_block", "actuator": "hydraulic", "overrides": {"m": 300.0}}})
        double = scenario_from_dict(d | {"plant": {
            "kind": "toy_pair", "actuator": "hydraulic", "overrides": {"m": 600.0}}})
        a, b = run_scenario(single), run_scenario(double)
    finally:
        unregister_plant("toy_block")
    assert b.status == a.status == "terminated"
    assert b.n_samples == a.n_samples
    for wheel in ("front", "rear"):
        for sig in ("slip", "torque", "command"):
            np.testing.assert_allclose(b[f"{sig}.{wheel}"], a[sig], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(b[f"ctrl.e.{wheel}"], a["ctrl.e"], rtol=1e-6, atol=1e-9)
    assert b.stop_distance == pytest.approx(a.stop_distance, rel=1e-6)


def test_each_wheel_its_own_controller_compiled_and_from_python_bit_for_bit(pair):
    test = standard_tests()["stop-20-compact-snow"]
    d = with_controller(test, "pid", "quarter_car").model_dump(mode="json")
    sc = scenario_from_dict(d | {"plant": {"kind": "toy_pair", "actuator": "hydraulic"},
                                 "sensors": {"teeth": 48, "wheel_noise": 0.5, "delay": 1}})
    plant = build_plant(sc)
    road = build_road(sc)
    kw = dict(speed=sc.initial.speed, t_max=1.0, sensors=build_sensors(sc), seed=3)
    # a different gain per wheel: the channels must not share controller state
    ctl = [build_controller(sc, plant), build_controller(sc, plant)]
    ctl[1].kp *= 0.5
    a = simulate(plant, road, ctl, **kw)
    ctl = [build_controller(sc, plant), build_controller(sc, plant)]
    ctl[1].kp *= 0.5
    b = simulate(plant, road, ctl, compiled=False, **kw)
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert a.accumulated == b.accumulated
    # the two wheels' noise, sensors and commands differ
    assert not np.array_equal(a["omega_meas.front"], a["omega_meas.rear"])
    assert not np.array_equal(a["command.front"], a["command.rear"])


def test_the_stepper_takes_one_command_per_wheel_as_simulate_runs_them(pair):
    test = standard_tests()["stop-20-compact-snow"]
    d = copy.deepcopy(test) | {
        "plant": {"kind": "toy_pair", "actuator": "hydraulic"},
        "controller": {"kind": "constant", "value": 0.0}, "sensors": {"wheel_noise": 0.3}}
    d["sim"]["t_max"] = 0.4
    sc = scenario_from_dict(d)
    plant, road = build_plant(sc), build_road(sc)
    ref = simulate(plant, road, [Constant(900.0), Constant(400.0)],
                   speed=sc.initial.speed, t_max=0.4, sensors=build_sensors(sc),
                   seed=sc.seed)
    st = build_stepper(sc)
    st.reset()
    assert st.measurements.shape == (2, 7)
    rows = []
    while st.step([900.0, 400.0]) is None:
        rows.append(st.sample())
    rows.append(st.sample())
    assert len(rows) == ref.n_samples
    for name in ("slip.front", "slip.rear", "omega_meas.rear", "torque.front", "v_car"):
        assert np.array_equal([r[name] for r in rows], ref[name]), name
    assert st.metrics() == ref.accumulated


def test_the_wrong_number_of_controllers_is_refused_by_name(pair):
    with pytest.raises(ConfigError, match=r"controller: 3 controllers for the 2 wheel channels "
                                          r"of the toy_pair \(front, rear\)"):
        simulate(toy_two_wheels.WheelPair(), _road(), [Constant(1.0)] * 3, speed=10.0)
    with pytest.raises(NotImplementedError, match="a plant with 2 wheels is advanced by"):
        toy_two_wheels.WheelPair().rhs(np.zeros(9), 0.0, _road().surfaces[0].curve)
    assert math.isfinite(toy_two_wheels.WheelPair().params.m)

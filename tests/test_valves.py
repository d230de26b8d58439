"""The valve modulator against analytic fills and dumps of a fixed volume, and its own limits.

With no take-up volume the caliper is a fixed volume of constant compliance C, and an open
valve's turbulent flow Q = k √Δp gives d√Δp/dt = −k/(2C): √Δp falls linearly in time; below
the laminar drop the flow is linear and Δp decays exponentially at k/(C √Δp_lam).
"""

import math

import numpy as np
import pytest

from abslab import Constant, QuarterCar, RoadProfile, simulate
from abslab.core.plants.actuators import DriveSlot, actuator_deriv, new_drive
from abslab.core.plants.valves import P_ACC, P_MASTER, V_ACC, Valves
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import standard_tests

FIXED = {"v_takeup": 0.0, "v_linear": 0.01, "pedal_rate": 1e9, "acc_stiffness": 0.0,
         "pump_flow": 0.0, "acc_capacity": 100.0}
ROAD = RoadProfile.constant("dry-asphalt")


def _build_run(**kw):
    act = Valves(command="valves", **(FIXED | kw))
    res = simulate(QuarterCar(actuator=act), ROAD, Constant(1.0), speed=20.0, t_max=0.3)
    return act, res


def test_a_fill_of_a_fixed_volume_is_the_analytic_one():
    act, res = _build_run()
    k, c, pm, lam = act.k_inlet, act.v_linear, act.p_max, act.dp_laminar
    t, p = res.t, res["torque"] / act.torque_per_bar
    t1 = 2 * c * (math.sqrt(pm) - math.sqrt(lam)) / k  # where the drop reaches the laminar one
    turb = t < t1
    expect = pm - (math.sqrt(pm) - k * t[turb] / (2 * c)) ** 2
    assert np.allclose(p[turb], expect, rtol=1e-6, atol=1e-6)
    lamin = (t > t1 + 1e-3) & (t < t1 + 0.05)
    tau = c * math.sqrt(lam) / k
    expect = pm - lam * np.exp(-(t[lamin] - t1) / tau)
    assert np.allclose(p[lamin], expect, rtol=0, atol=2e-3)
    assert p.max() <= pm * (1 + 1e-12)  # never above the master cylinder


def test_a_dump_of_a_fixed_volume_is_the_analytic_one():
    act = Valves(command="valves", **FIXED)
    plant = QuarterCar(actuator=act)
    p0, pa, k, c = 80.0, act.acc_pressure, act.k_outlet, act.v_linear
    x = plant.initial_state(20.0)
    x[2] = p0 * act.torque_per_bar
    drive, ts, ps = new_drive(), 5e-4, []  # carried from sample to sample
    for _ in range(100):
        ps.append(x[2] / act.torque_per_bar)
        plant.advance(x, -1.0, ROAD.surfaces[0].curve, ts, 4, drive=drive)
    t = np.arange(100) * ts
    expect = pa + (math.sqrt(p0 - pa) - k * t / (2 * c)) ** 2
    ok = expect - pa > act.dp_laminar
    assert np.allclose(np.array(ps)[ok], expect[ok], rtol=1e-6)
    # every cm³ that left the caliper is in the accumulator (no pump here)
    plant.drive(-1.0, x, ts=ts, drive=drive)  # the next sample's bookkeeping
    assert drive[V_ACC] == pytest.approx(act.caliper_volume(p0) - act.caliper_volume(
        x[2] / act.torque_per_bar), rel=1e-9)


def test_hold_holds_and_dump_stops_at_the_accumulator():
    act = Valves(command="valves")
    k = act.kernel()
    d = new_drive(0.0)
    d[P_MASTER], d[P_ACC] = 130.0, 1.0
    assert actuator_deriv(k, d, 50.0 * act.torque_per_bar) == 0.0  # hold: both closed
    d[DriveSlot.OWN0] = -1.0  # the duty: dump
    assert actuator_deriv(k, d, 0.5 * act.torque_per_bar) == 0.0  # below the accumulator
    assert actuator_deriv(k, d, 50.0 * act.torque_per_bar) < 0.0
    d[V_ACC] = act.acc_capacity  # full: no more dumping
    assert actuator_deriv(k, d, 50.0 * act.torque_per_bar) == 0.0


def test_the_pump_empties_the_accumulator_and_a_full_one_stops_dumping():
    act = Valves(command="valves", acc_capacity=0.1, pump_flow=0.5)
    plant = QuarterCar(actuator=act)
    x = plant.initial_state(20.0)
    x[2] = 100.0 * act.torque_per_bar
    drive, ts = new_drive(), 5e-4
    for _ in range(400):  # 0.2 s of dumping into a 0.1 cm³ accumulator
        plant.advance(x, -1.0, ROAD.surfaces[0].curve, ts, 4, t=1.0, drive=drive)
    # the caliper holds about 1 cm³ at 100 bar: the accumulator filled, and then only the
    # pump's 0.5 cm³/s made room, so the pressure fell by far less than a free dump's
    p_end = x[2] / act.torque_per_bar
    freed = act.caliper_volume(100.0) - act.caliper_volume(p_end)
    assert freed == pytest.approx(0.1 + 0.5 * 0.2, abs=0.02)
    assert drive[V_ACC] <= act.acc_capacity + 0.02


def test_gradients_are_the_documented_ones():
    act = Valves(command="valves")
    k = act.kernel()
    d = new_drive(0.0)
    d[P_MASTER], d[P_ACC] = act.p_max, act.acc_pressure
    d[DriveSlot.OWN0] = 1.0
    build = actuator_deriv(k, d, 50.0 * act.torque_per_bar) / act.torque_per_bar
    d[DriveSlot.OWN0] = -1.0
    dump = -actuator_deriv(k, d, 50.0 * act.torque_per_bar) / act.torque_per_bar
    assert 1000.0 < build < 3000.0 and 1000.0 < dump < 3000.0  # bar/s at 50 bar


def test_the_pedal_ramps_the_master_cylinder():
    act = Valves(command="valves")
    res = simulate(QuarterCar(actuator=act), ROAD, Constant(1.0), speed=20.0, t_max=0.05)
    p = res["torque"] / act.torque_per_bar
    # the pressure cannot run ahead of the ramp's mean over the sample
    assert np.all(p <= act.pedal_rate * (res.t + 5e-4) + 1e-9)


def test_torque_commands_go_through_the_valve_driver():
    act = Valves(command="torque")
    assert act.command_range == (0.0, pytest.approx(act.torque_per_bar * act.p_max))
    res = simulate(QuarterCar(actuator=act), RoadProfile.constant("compact-snow"),
                   Constant(400.0), speed=20.0, t_max=0.6)
    late = res.t > 0.3
    # held within the deadband (plus one sample's overshoot) of the target pressure
    assert np.all(np.abs(res["torque"][late] - 400.0) < 2.0 * act.torque_per_bar)
    assert set(np.unique(res["valve"])) <= {-1.0, 0.0, 1.0}


def test_valves_from_a_scenario_and_their_errors():
    d = standard_tests()["stop-20-dry-asphalt"]
    d["plant"] |= {"actuator": "valves", "actuator_params": {"command": "torque"}}
    r = run_scenario(scenario_from_dict(d))
    assert r.status == "terminated" and r["valve"].any()
    d["plant"]["actuator_params"] = {"p_max": -1.0}
    with pytest.raises(ConfigError, match=r"plant\.actuator_params\.p_max"):
        scenario_from_dict(d)
    rig = {"name": "x", "plant": {"kind": "inteco", "actuator": "valves"},
           "road": {"segments": [{"surface": "rig"}]}, "initial": {"speed": 10.0},
           "controller": {"kind": "constant", "value": 0.0}}
    with pytest.raises(ConfigError, match="actuator = 'valves'"):
        scenario_from_dict(rig)

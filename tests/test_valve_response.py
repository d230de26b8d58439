"""Solenoid valves that take time (issue 34, item 1): pull-in and drop-out delay and stroke.

Each valve's armature waits its delay after a command change, then moves at 1/stroke; the
flow follows the mean opening over the sample.  Checked against the armature's piecewise
linear motion integrated by hand, a pulse shorter than the delay, and the analytic dump of a
fixed volume once the valves have switched.
"""

import math

import numpy as np
import pytest

from abslab import Constant, QuarterCar, RoadProfile, simulate
from abslab.core.plants.actuators import DriveSlot, new_drive
from abslab.core.plants.valves import Valves

FIXED = {"v_takeup": 0.0, "v_linear": 0.01, "pedal_rate": 1e9, "acc_stiffness": 0.0,
         "pump_flow": 0.0, "acc_capacity": 100.0}
ROAD = RoadProfile.constant("dry-asphalt")
TS = 5e-4
#: 1.5 ms to the first motion, 1 ms of stroke: the valves have switched after 5 samples
RESPONSE = {"pull_in_delay": 1.5e-3, "pull_in_stroke": 1.0e-3, "drop_out_delay": 1.0e-3,
            "drop_out_stroke": 1.5e-3}


def _mean_position(k: int, delay: float, stroke: float) -> float:
    """The armature's mean position over sample k after a command at t = 0 (by hand)."""
    grid = np.linspace(k * TS, (k + 1) * TS, 200_001)
    a = np.clip((grid - delay) / stroke, 0.0, 1.0)
    return float(np.trapezoid(a, grid) / TS)


def _dump(act: Valves, commands: list[float], p0: float = 80.0):
    plant = QuarterCar(actuator=act)
    x = plant.initial_state(20.0)
    x[2] = p0 * act.torque_per_bar
    drive, ps, opens = new_drive(), [], []
    for u in commands:
        ps.append(x[2] / act.torque_per_bar)
        plant.advance(x, u, ROAD.surfaces[0].curve, TS, 4, drive=drive)
        opens.append((drive[DriveSlot.INLET_OPEN], drive[DriveSlot.OUTLET_OPEN]))
    return np.array(ps), np.array(opens)


def test_a_step_gives_the_delay_and_the_stroke_to_the_sample():
    act = Valves(command="valves", **FIXED, **RESPONSE)
    _, opens = _dump(act, [-1.0] * 12)
    for k in range(12):  # both valves pulled in from t = 0: inlet closing, outlet opening
        a = _mean_position(k, RESPONSE["pull_in_delay"], RESPONSE["pull_in_stroke"])
        assert opens[k, 1] == pytest.approx(a, abs=1e-9), k
        assert opens[k, 0] == pytest.approx(1.0 - a, abs=1e-9), k
    assert opens[2, 1] == 0.0 and opens[5, 1] == 1.0  # nothing before 1.5 ms, open at 2.5 ms
    # then held: the outlet drops out after its own delay and stroke
    _, opens = _dump(act, [-1.0] * 10 + [0.0] * 12)
    for k in range(12):
        a = _mean_position(k, RESPONSE["drop_out_delay"], RESPONSE["drop_out_stroke"])
        assert opens[10 + k, 1] == pytest.approx(1.0 - a, abs=1e-9), k


def test_a_pulse_shorter_than_the_delay_moves_no_fluid():
    act = Valves(command="valves", **FIXED, **RESPONSE)
    # a dump pulse of 0.25 ms, then hold: the armature never moved, the pressure stayed
    # (the inlet was pulled in by the hold before it could close: it stays closed from 1.5 ms)
    ps, opens = _dump(act, [0.0] * 8 + [-0.5] + [0.0] * 8)
    assert np.all(opens[8:, 1] == 0.0)
    assert ps[-1] == ps[8]
    # instant valves dump in the same pulse
    ps_instant, _ = _dump(Valves(command="valves", **FIXED), [0.0] * 8 + [-0.5] + [0.0] * 8)
    assert ps_instant[-1] < ps_instant[8] - 0.4  # 0.47 bar in 0.25 ms


def test_once_switched_the_dump_is_the_analytic_one():
    act = Valves(command="valves", **FIXED, **RESPONSE)
    ps, opens = _dump(act, [-1.0] * 100)
    assert np.all(opens[5:, 1] == 1.0) and np.all(opens[5:, 0] == 0.0)
    pa, k, c = act.acc_pressure, act.k_outlet, act.v_linear
    t = (np.arange(100) - 5) * TS
    expect = pa + (math.sqrt(ps[5] - pa) - k * t / (2 * c)) ** 2
    ok = (t >= 0) & (expect - pa > act.dp_laminar)
    assert ok.sum() > 20
    assert np.allclose(ps[ok], expect[ok], rtol=1e-6)


def test_instant_valves_record_the_duty_as_their_opening():
    act = Valves(command="valves", **FIXED)
    _, opens = _dump(act, [-1.0, -0.25, 0.0, 0.5, 1.0])
    assert opens.tolist() == [[0.0, 1.0], [0.0, 0.25], [0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]
    res = simulate(QuarterCar(actuator=Valves(command="valves")), ROAD, Constant(1.0),
                   speed=20.0, t_max=0.01)
    assert np.all(res["inlet_open"] == 1.0) and np.all(res["outlet_open"] == 0.0)

"""The car's suspension (issue 35, item 3) against analytic values.

- the bounce, pitch, roll and wheel-hop frequencies: the eigenvalues of the car's own
  equations, linearised about rest by finite differences, against those of the undamped
  7-degree-of-freedom model built here from its potential energy (springs, bars, tyres);
- the steady roll gradient: m h / Σ K_eff, each axle's suspension and tyre roll
  stiffnesses in series;
- the steady loads in a turn and under braking: the quasi-static transfer with the same
  front roll share (K_eff,f / Σ K_eff);
- rough roads under the car.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from abslab import simulate
from abslab.core.controllers import Constant
from abslab.core.plants import Vehicle
from abslab.core.plants.actuators import new_drive
from abslab.core.plants.vehicle import (
    HUB_RATE_SLOTS,
    HUB_SLOTS,
    VEHICLE_SETS,
    VehicleSlot,
    WheelRoad,
    vehicle_deriv,
    wheel_loads,
    wheel_position,
)
from abslab.core.roads import RoadProfile
from abslab.errors import ConfigError

V = VehicleSlot
POS = (V.HEAVE, V.PITCH, V.ROLL, *HUB_SLOTS)
RATES = (V.HEAVE_RATE, V.PITCH_RATE, V.ROLL_RATE, *HUB_RATE_SLOTS)


def _undamped():
    return VEHICLE_SETS["sedan"].model_copy(update={"c_damper_front": 0.0,
                                                     "c_damper_rear": 0.0})


def _model_frequencies(p):
    """Natural frequencies [Hz] of the 7-DOF model from its energies (independent of the car)."""
    k = p.kernel()
    m_s = p.m - 2 * (p.unsprung_mass_front + p.unsprung_mass_rear)
    mass = np.diag([m_s, p.I_pitch, p.I_roll, p.unsprung_mass_front, p.unsprung_mass_front,
                    p.unsprung_mass_rear, p.unsprung_mass_rear])
    stiff = np.zeros((7, 7))
    travel = []  # d_i = z − x_i θ + y_i φ − z_u,i as a row over (z, θ, φ, z_u1..4)
    for c in range(4):
        xi, yi = wheel_position(k, c)
        g = np.zeros(7)
        g[:3] = (1.0, -xi, yi)
        g[3 + c] = -1.0
        travel.append(g)
        ks = p.k_spring_front if c < 2 else p.k_spring_rear
        stiff += ks * np.outer(g, g)
        t = np.zeros(7)
        t[3 + c] = 1.0
        stiff += p.k_tyre_vertical * np.outer(t, t)
    for axle, kb in ((0, p.k_bar_front), (2, p.k_bar_rear)):
        g = travel[axle] - travel[axle + 1]
        stiff += kb * np.outer(g, g)
    w2 = np.linalg.eigvals(np.linalg.solve(mass, stiff))
    return np.sort(np.sqrt(w2.real)) / (2 * math.pi)


def _car_frequencies(p):
    """Natural frequencies [Hz] of the car's own equations, linearised at rest."""
    car = Vehicle(p, actuator="torque")
    curve = RoadProfile.constant("dry-asphalt").surfaces[0].curve.kernel()
    road = WheelRoad(curve, curve, 1.0, 1.0, np.zeros(0), 1.0)
    slots = [*POS, *RATES]
    n = len(slots)
    jac = np.zeros((n, n))
    h = 1e-6
    for j, sj in enumerate(slots):
        cols = []
        for sign in (1.0, -1.0):
            x = car.initial_state(0.0)
            x[sj] += sign * h
            dx = np.zeros_like(x)
            vehicle_deriv(car.kernel, road, new_drive(0.0, 4), x, dx, np.zeros((4, 4)), False)
            cols.append(dx[slots])
        jac[:, j] = (cols[0] - cols[1]) / (2 * h)
    lam = np.linalg.eigvals(jac)
    return np.sort(np.abs(lam.imag[lam.imag > 0])) / (2 * math.pi), lam


def test_natural_frequencies_are_the_7_dof_models():
    p = _undamped()
    car, lam = _car_frequencies(p)
    model = _model_frequencies(p)
    assert np.allclose(car, model, rtol=1e-6), (car, model)
    assert np.max(np.abs(lam.real)) < 1e-6 * np.max(np.abs(lam.imag))  # undamped: no decay
    # bounce and pitch near 1.4-1.5 Hz, roll 2.6 Hz (the CommonRoad body's small roll inertia),
    # the four wheel hops near 8-9 Hz
    body, hop = model[:3], model[3:]
    assert np.all((body > 1.0) & (body < 3.0)) and np.all((hop > 7.0) & (hop < 10.0))


def test_the_frequency_check_can_fail():
    p = _undamped()
    stiffer = p.model_copy(update={"k_bar_front": p.k_bar_front * 2})
    assert not np.allclose(_car_frequencies(p)[0], _model_frequencies(stiffer), rtol=1e-3)


def _roll_stiffness(p):
    """Each axle's effective roll stiffness [N m/rad]: suspension and tyres in series."""
    out = []
    for t, ks, kb in ((p.t_f, p.k_spring_front, p.k_bar_front),
                      (p.t_r, p.k_spring_rear, p.k_bar_rear)):
        susp = t * t * (0.5 * ks + kb)
        tyre = 0.5 * p.k_tyre_vertical * t * t
        out.append(susp * tyre / (susp + tyre))
    return out


def test_steady_roll_gradient_and_loads_in_a_turn():
    p = VEHICLE_SETS["sedan"].model_copy(update={"path_radius": 100.0,
                                                  "driver_preview": 1.0})
    car = Vehicle(p, actuator="torque")
    res = simulate(car, RoadProfile.constant("burckhardt-dry-asphalt"), Constant(0.0),
                   speed=20.0, t_max=0.02)
    x = car.settle(car.initial_state(20.0), RoadProfile.constant(
        "burckhardt-dry-asphalt").kernel())
    ay, ax = float(x[V.AY]), float(x[V.AX])
    assert ay == pytest.approx(4.0, rel=0.03)
    kf, kr = _roll_stiffness(p)
    # the body rolls outwards (to the right, the left side up: φ > 0) by m h a_y / ΣK
    assert float(x[V.ROLL]) == pytest.approx(p.m * p.h * ay / (kf + kr), rel=2e-3)
    assert res["roll"][0] == pytest.approx(float(x[V.ROLL]), rel=1e-3)
    # the loads are the quasi-static transfer with the suspension's own front share
    share = kf / (kf + kr)
    qs = p.model_copy(update={"suspension": False, "roll_share_front": share}).kernel()
    for c, w in enumerate(car.wheel_names):
        assert res[f"Fn.{w}"][0] == pytest.approx(wheel_loads(qs, ax, ay, c), rel=3e-3), w
    assert 0.6 < share < 0.7  # the sedan's front-biased roll stiffness


def test_a_rigid_body_without_suspension_keeps_its_states_at_rest():
    car = Vehicle("bmw-320i", actuator="torque")
    res = simulate(car, RoadProfile.constant("dry-asphalt"), Constant(800.0), speed=20.0,
                   t_max=1.0)
    assert np.all(res["pitch"] == 0.0) and np.all(res["roll"] == 0.0)


def test_braking_pitches_the_nose_down_less_with_anti_dive():
    road = RoadProfile.constant("dry-asphalt")
    pitch = {}
    for anti in (0.0, 0.5):
        p = VEHICLE_SETS["sedan"].model_copy(update={"anti_dive": anti, "anti_lift": anti})
        res = simulate(Vehicle(p, actuator="torque"), road, Constant(600.0), speed=25.0,
                       t_max=2.0)
        pitch[anti] = float(res["pitch"][-1])
    assert pitch[0.0] > 0.005  # nose down, some tenths of a degree
    assert 0.3 * pitch[0.0] < pitch[0.5] < 0.8 * pitch[0.0]


def test_rough_roads_under_the_car():
    from abslab.workflows.scenarios import run_scenario

    base = {"plant": {"kind": "vehicle", "actuator": "torque"},
            "road": {"segments": [{"surface": "burckhardt-dry-asphalt"}],
                     "profile": {"kind": "iso8608", "class": "C"}},
            "controller": {"kind": "constant", "value": 500.0},
            "initial": {"speed": 20.0}, "sim": {"t_max": 2.0}}
    res = run_scenario(base)
    fn = res["Fn.fl"]
    assert np.std(fn) > 0.05 * np.mean(fn)  # the load varies with the road
    smooth = run_scenario(base | {"road": {"segments": base["road"]["segments"]}})
    assert np.std(smooth["Fn.fl"][2000:]) < 0.2 * np.std(fn[2000:])
    rigid = base | {"plant": {"kind": "vehicle", "params": "bmw-320i", "actuator": "torque"}}
    with pytest.raises(ConfigError, match="needs a vertical model"):
        run_scenario(rigid)

"""The car's steering system and the production car, against analytic values.

- the static steer a front brake-force difference gives through the compliance and the scrub
  radius, and the steer the self-aligning torque takes off, both against the linearised
  moment balance about the kingpins with the tyre's own forces;
- the steering ratio and Ackermann's condition at small angles;
- the torque-holding driver's wheel and steering wheel;
- the production car's understeer gradient, and CommonRoad's model matched with its own tyre.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from abslab import simulate
from abslab.core.controllers import Constant
from abslab.core.plants import Vehicle, VehicleParams
from abslab.core.plants.actuators import new_drive
from abslab.core.plants.vehicle import (
    VEHICLE_SETS,
    VehicleSlot,
    WheelRoad,
    front_angles,
    vehicle_deriv,
)
from abslab.core.roads import RoadProfile
from abslab.core.tyre import TyreParams, mf_forces, mf_trail
from abslab.errors import ConfigError

V = 20.0
C, SCRUB, CASTER, RATIO = 1e-4, -0.01, 0.03, 16.0


def _car(**kw):
    base = dict(tyre="mf61-205-60r15", CdA=0.0, C_rr=0.0, steering_compliance=C,
                scrub_radius=SCRUB, caster_trail=CASTER, steering_ratio=RATIO, yaw_delay=0.0)
    return Vehicle(VehicleParams(**base | kw), actuator="torque")


def _steer_balance(car, slips, handwheel=0.0):
    """The road wheels' angle at which the steering's rate is zero, the body held straight."""
    k = car.kernel
    road = RoadProfile.constant("burckhardt-dry-asphalt").kernel()
    lam = road.mu_peak[0] / k.params.tyre.p_dx1
    curve = RoadProfile.constant("burckhardt-dry-asphalt").surfaces[0].curve.kernel()
    x = car.initial_state(V)
    x[VehicleSlot.HANDWHEEL] = handwheel
    dx, out = np.zeros_like(x), np.zeros((4, 4))

    def rate(delta):
        x[VehicleSlot.STEER] = delta
        for c, slot in enumerate((VehicleSlot.OMEGA_FL, VehicleSlot.OMEGA_FR)):
            x[slot] = V * math.cos(delta) * (1.0 - slips[c]) / car.params.R
        vehicle_deriv(k, WheelRoad(curve, curve, lam, lam, np.zeros(0), 1.0), new_drive(0.0, 4),
                      x, dx, out, False)
        return dx[VehicleSlot.STEER]

    return brentq(rate, -0.05, 0.05, xtol=1e-14), lam


def _linear_balance(car, slips, lam, handwheel=0.0):
    """δ from C (M_kp(δ) + (δ_sw/i − δ)/C·C...) linearised: Fy_i ≈ Fy_i(0) + K_i α_i, α_i = −δ."""
    p = car.params
    t = TyreParams.named(p.tyre).kernel()
    fz = car.static_load(0)
    moment0, slope = 0.0, 0.0  # M_kp = moment0 + slope δ near δ = 0
    h = 1e-6
    for c, s in enumerate(slips):
        m = -1.0 if c == 1 else 1.0  # the right tyre is mounted mirrored: Fy(α) = −Fy_MF(−α)
        fx, fy0 = mf_forces(t, -s, 0.0, fz, lam)
        fy0 *= m
        dfy = (mf_forces(t, -s, h, fz, lam)[1] - mf_forces(t, -s, -h, fz, lam)[1]) / (2 * h)
        arm = p.caster_trail + mf_trail(t, 0.0, fz, lam)
        darm = m * (mf_trail(t, h, fz, lam) - mf_trail(t, -h, fz, lam)) / (2 * h)
        outboard = p.scrub_radius if c == 0 else -p.scrub_radius
        moment0 += -arm * fy0 - outboard * fx
        # α = −δ: d(−arm Fy)/dδ = arm dFy/dα + Fy darm/dα
        slope += arm * dfy + fy0 * darm
    # c δ' = M_kp + (δ_sw/i − δ)/C = 0
    return (moment0 + handwheel / p.steering_ratio / p.steering_compliance) / (
        1.0 / p.steering_compliance - slope)


@pytest.mark.parametrize(("slips", "handwheel"), [
    ((0.08, 0.01), 0.0),  # split μ's front axle: the left wheel brakes much harder
    ((0.01, 0.08), 0.0),
    ((0.0, 0.0), math.radians(20.0)),  # unbraked, the steering wheel at 20°
])
def test_static_steer_against_the_linear_moment_balance(slips, handwheel):
    car = _car()
    got, lam = _steer_balance(car, slips, handwheel)
    want = _linear_balance(car, slips, lam, handwheel)
    assert got == pytest.approx(want, rel=0.02, abs=2e-6)
    if handwheel == 0.0:
        # a negative scrub radius steers the car away from the harder-braked side
        assert (got < 0) == (slips[0] > slips[1])
        assert abs(got) > 1e-4  # a tenth of a milliradian: the effect is there
        # with the right tyre mirrored the car is symmetric: the mirrored case steers as much
        mirrored, _ = _steer_balance(car, slips[::-1], handwheel)
        assert mirrored == pytest.approx(-got, rel=1e-6)
    else:
        # the self-aligning torque (and the caster) takes steer off: δ < δ_sw / i
        assert 0 < got < handwheel / RATIO
        assert handwheel / RATIO - got > 0.01 * handwheel / RATIO


def test_a_rigid_steering_has_no_compliance_steer():
    car = _car(steering_compliance=0.0)
    k = car.kernel
    x = car.initial_state(V)
    dx, out = np.zeros_like(x), np.zeros((4, 4))
    curve = RoadProfile.constant("burckhardt-dry-asphalt").surfaces[0].curve.kernel()
    x[VehicleSlot.OMEGA_FL] *= 0.9
    vehicle_deriv(k, WheelRoad(curve, curve, 1.0, 1.0, np.zeros(0), 1.0), new_drive(0.0, 4), x,
                  dx, out, False)
    assert dx[VehicleSlot.STEER] == 0.0


def test_steering_ratio_and_ackermann_at_small_angles():
    p = VehicleParams(ackermann=1.0).kernel()
    for delta in (0.002, 0.01, -0.01):
        dl, dr = front_angles(p, delta)
        assert 0.5 * (dl + dr) == pytest.approx(delta, rel=1e-4)
        # Ackermann's condition: cot δ_outer − cot δ_inner = t_f / L
        assert (1 / math.tan(dr) - 1 / math.tan(dl)) == pytest.approx(
            VehicleParams().t_f / (VehicleParams().a + VehicleParams().b), rel=1e-9)
    half = VehicleParams(ackermann=0.5).kernel()
    dl, dr = front_angles(half, 0.2)
    fl, fr = front_angles(p, 0.2)
    assert dl == pytest.approx(0.5 * (0.2 + fl)) and dr == pytest.approx(0.5 * (0.2 + fr))
    # the steering wheel's angle over the road wheels' is the ratio (rigid, no Ackermann)
    car = Vehicle(VehicleParams(steer=0.01), actuator="torque")
    res = simulate(car, RoadProfile.constant("dry-asphalt"), Constant(0.0), speed=20.0,
                   t_max=0.05)
    assert res["steering_wheel"][0] == pytest.approx(math.degrees(0.01) * 16.0, rel=1e-12)


def test_a_torque_holding_driver_lets_the_wheels_find_their_moment_balance():
    tau = 2.0  # N m to the left at the steering wheel
    car = _car(steering_hold="torque", steering_torque=tau)
    res = simulate(car, RoadProfile.constant("burckhardt-dry-asphalt"), Constant(0.0),
                   speed=V, t_max=3.0)
    steer, hw = res["steer"][-1], res["handwheel"][-1]
    assert steer > 0  # it turns the car to the left
    assert hw == pytest.approx(RATIO * (steer + C * RATIO * tau), rel=1e-9)
    assert res["yaw_rate"][-1] > 0


def test_torque_hold_needs_a_compliant_steering():
    with pytest.raises(ConfigError, match="steering_hold = 'torque' needs a steering_compliance"):
        VehicleParams(steering_hold="torque")
    with pytest.raises(ConfigError, match="tyre = 'slick': unknown tyre"):
        VehicleParams(tyre="slick")


def _understeer(params: VehicleParams) -> float:
    """The understeer gradient [deg/g] on a 100 m bend, from 8 to 20 m/s.

    SAE J266's constant radius: the slope of the steering wheel's angle over the ratio
    against a_y.
    """
    radius = 100.0
    road = RoadProfile.constant("burckhardt-dry-asphalt")
    pts = []
    for v in (8.0, 12.0, 16.0, 20.0):
        car = Vehicle(params.model_copy(update={"path_radius": radius, "driver_preview": 1.0}),
                      actuator="torque")
        res = simulate(car, road, Constant(0.0), speed=v, t_max=0.02)
        pts.append((v * v / radius, float(res["handwheel"][0]) / params.steering_ratio))
    a = np.array(pts)
    return math.degrees(float(np.polyfit(a[:, 0], a[:, 1], 1)[0])) * 9.81


def test_the_production_car_understeers_as_a_mid_size_car():
    sedan = _understeer(VEHICLE_SETS["sedan"])
    assert 1.5 <= sedan <= 3.0, sedan  # measured 1.93 deg/g
    # the CommonRoad set is (nearly) neutral, as the issue measured
    assert abs(_understeer(VEHICLE_SETS["bmw-320i"])) < 0.3


def test_commonroads_model_with_its_own_tyre(validation_script):
    # abslab's car on CommonRoad's tyre (the Magic Formula at its set) still matches
    # CommonRoad's multi-body model: the straight stop closer than with the similarity tyre
    mod = validation_script
    cases = {c.name: mod.agreement(c, "magic-formula") for c in mod.CASES}
    g = cases["straight-braking"]
    assert g["vx"] < 0.01 and g["vy"] < 0.005 and g["path_gap"] < 0.02  # 0.005, 0.001, 0.006
    g = cases["braking-in-a-turn"]
    assert g["yaw_rate"] < 0.1 * g["yaw_rate_peak"] and g["path_gap"] < 0.3  # 8.4 %, 0.17 m
    g = cases["steering-step"]
    assert g["yaw_rate_end"] < 0.02 * g["yaw_rate_peak"] and g["path_gap"] < 0.5  # 1.6 %, 0.31


@pytest.fixture(scope="module")
def validation_script():
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "vehicle_validation.py"
    spec = importlib.util.spec_from_file_location("vehicle_validation_mf", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    yield mod
    del sys.modules[spec.name]

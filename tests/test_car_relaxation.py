"""The car's tyre relaxation, both directions (issue 35, item 1).

- a held hub's transient slips follow first-order lags of time constant σ/V to the kinematic
  slips, so the force settles on the unrelaxed tyre's;
- on the car a steering step builds its yaw rate later but settles where the unrelaxed car
  does;
- an ABS stop to standstill on production hardware passes the loop's energy check (the tyres'
  stored work counted) and the low-speed damping keeps the wheels from ringing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from abslab import simulate
from abslab.core.controllers import Constant
from abslab.core.plants import Vehicle
from abslab.core.plants.vehicle import VEHICLE_SETS, mf_wheel
from abslab.core.roads import RoadProfile
from abslab.errors import ConfigError
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import configured, vehicle_tests

SIGMA_X, SIGMA_Y = 0.15, 0.48


def _relaxed(**kw):
    return VEHICLE_SETS["sedan"].model_copy(update={"relaxation_length_x": SIGMA_X,
                                                     "relaxation_length_y": SIGMA_Y} | kw)


@pytest.mark.parametrize("speed", [8.0, 20.0])
def test_a_held_hubs_slips_lag_by_sigma_over_v(speed):
    k = _relaxed().kernel()
    fz = 3000.0
    u, w = speed * math.cos(0.02), speed * math.sin(0.02)
    omega = 0.9 * u / k.R  # 10 % braking slip
    z = (0.0, 0.0)
    h = 1e-5
    t_end = 5 * SIGMA_Y / u
    zs = []
    for i in range(round(t_end / h)):  # RK2 on the two deflections, the hub held
        d1 = mf_wheel(k, 1.0, u, w, omega, fz, False, z)
        zm = (z[0] + 0.5 * h * d1[4], z[1] + 0.5 * h * d1[5])
        d2 = mf_wheel(k, 1.0, u, w, omega, fz, False, zm)
        z = (z[0] + h * d2[4], z[1] + h * d2[5])
        zs.append(((i + 1) * h, *z))
    t, zx, zy = np.array(zs).T
    lam, tan_a = 1.0 - omega * k.R / u, w / u
    # first-order lags: z(t) = z_ss (1 − exp(−t V / σ))
    assert np.allclose(zx, lam * (1 - np.exp(-t * u / SIGMA_X)), atol=1e-6 * lam)
    assert np.allclose(zy, tan_a * (1 - np.exp(-t * u / SIGMA_Y)), atol=1e-6 * tan_a)
    # settled, the forces are the unrelaxed tyre's
    plain = VEHICLE_SETS["sedan"].kernel()
    fx0, fy0 = mf_wheel(plain, 1.0, u, w, omega, fz, False, (0.0, 0.0))[:2]
    z_ss = (lam, tan_a)
    fx1, fy1 = mf_wheel(k, 1.0, u, w, omega, fz, False, z_ss)[:2]
    assert fx1 == pytest.approx(fx0, rel=1e-9) and fy1 == pytest.approx(fy0, rel=1e-9)


def test_a_steering_step_builds_later_and_settles_the_same():
    road = RoadProfile.constant("burckhardt-dry-asphalt")
    runs = {}
    for name, p in (("plain", VEHICLE_SETS["sedan"]), ("relaxed", _relaxed())):
        car = Vehicle(p.model_copy(update={"steer": 0.02, "steering_compliance": 0.0}),
                      actuator="torque")
        runs[name] = simulate(car, road, Constant(0.0), speed=20.0, t_max=3.0)
    plain, relaxed = runs["plain"], runs["relaxed"]
    i = np.searchsorted(plain.t, 0.05)
    assert relaxed["yaw_rate"][i] < 0.8 * plain["yaw_rate"][i]  # lagging early
    assert relaxed["yaw_rate"][-1] == pytest.approx(plain["yaw_rate"][-1], rel=2e-3)


def test_an_abs_stop_on_production_hardware_passes_the_energy_check():
    test = vehicle_tests()["car-stop-100-burckhardt-dry-asphalt"]
    sc = configured(test, controller="rule_based", plant="vehicle", sensing="production",
                    actuator="valves", hardware="production")
    assert sc["plant"]["overrides"]["relaxation_length_y"] == SIGMA_Y
    res = run_scenario(sc)
    assert res.terminated, res.status  # not failed by the energy check
    # no wheel spun backwards or rang at standstill
    for w in ("fl", "fr", "rl", "rr"):
        assert np.all(res[f"omega_wheel.{w}"] >= 0.0)


def test_relaxation_needs_the_magic_formula():
    from abslab.core.plants import VehicleParams

    with pytest.raises(ConfigError, match="tyre relaxation needs a Magic Formula tyre"):
        VehicleParams.named("bmw-320i", relaxation_length_x=0.1)
    with pytest.raises(ConfigError, match="tyre relaxation needs a Magic Formula tyre"):
        VehicleParams(relaxation_length_y=0.3)

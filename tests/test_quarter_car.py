import math

import numpy as np
import pytest

from abslab.core.controllers import Constant
from abslab.core.loop import simulate
from abslab.core.plants import Hydraulic, IdealTorque, QuarterCar, QuarterCarParams
from abslab.core.roads import RoadProfile, get_surface


def test_locked_wheel_decelerates_at_mu_of_one_times_g():
    prm = QuarterCarParams(CdA=0.0, C_rr=0.0)
    qc = QuarterCar(prm, actuator=IdealTorque(5000.0))
    r = simulate(qc, RoadProfile.constant("dry-asphalt"), Constant(5000.0), speed=20.0,
                 t_max=5.0, v_stop=0.5)
    mu1 = get_surface("dry-asphalt").curve.mu(1.0)
    locked = r["omega_wheel"] == 0.0
    assert locked[200:].all()  # locked from 0.1 s on
    t, v = r.t[locked], r["v"][locked]
    a = -np.polyfit(t, v, 1)[0]
    assert a == pytest.approx(mu1 * 9.81, rel=1e-9)
    # the stop: v0²/(2 μ(1) g) plus the short rolling phase before the lock, within 1 %
    assert r.stop_distance == pytest.approx((20.0**2 - 0.5**2) / (2 * mu1 * 9.81), rel=1e-2)


def test_free_rolling_with_drag_matches_analytic_solution():
    # no brake: the wheel rolls, (m + J/r²) v' = −½ρCdA v² − C_rr m g, solved in closed form
    prm = QuarterCarParams()
    qc = QuarterCar(prm, actuator="torque")
    r = simulate(qc, RoadProfile.constant("dry-asphalt"), Constant(0.0), speed=30.0,
                 t_max=20.0, v_stop=0.5)
    m_eff = prm.m + prm.J / prm.r**2
    a = prm.C_rr * prm.m * 9.81 / m_eff
    b = 0.5 * prm.rho * prm.CdA / m_eff
    exact = math.sqrt(a / b) * np.tan(math.atan(30.0 * math.sqrt(b / a)) - math.sqrt(a * b) * r.t)
    assert r.truncated
    assert np.max(np.abs(r["v"] - exact)) < 1e-3  # the tyre's tiny rolling slip
    assert r["slip"].max() < 1e-4


def test_hydraulic_lag_and_rate_limit():
    road = RoadProfile.constant("dry-asphalt")
    slow = QuarterCar(actuator=Hydraulic(time_constant=0.02, rate_limit=1e9, limit=3000.0))
    r = simulate(slow, road, Constant(500.0), speed=20.0, t_max=0.1)
    assert np.allclose(r["torque"], 500.0 * (1 - np.exp(-r.t / 0.02)), atol=1e-6, rtol=1e-6)
    ramp = QuarterCar(actuator=Hydraulic(time_constant=0.001, rate_limit=5000.0, limit=3000.0))
    r = simulate(ramp, road, Constant(2000.0), speed=20.0, t_max=0.2)
    early = r.t < 0.3
    assert np.allclose(r["torque"][early][:300], 5000.0 * r.t[:300], atol=1e-6)
    assert r["torque"].max() <= 2000.0 + 1e-9


def test_quarter_car_stays_physical_at_standstill():
    qc = QuarterCar()
    r = simulate(qc, RoadProfile.constant("rough-ice"), Constant(3000.0), speed=3.0,
                 t_max=10.0, v_stop=0.01)
    assert r.terminated
    for k, v in r.signals.items():
        assert np.all(np.isfinite(v)), k
    assert np.all((r["slip"] >= 0) & (r["slip"] <= 1))


def test_load_transfer_raises_normal_force_while_braking():
    road = RoadProfile.constant(get_surface("dry-asphalt").name)
    base = simulate(QuarterCar(), road, Constant(1000.0), speed=20.0, t_max=0.5)
    lt = simulate(QuarterCar(QuarterCarParams(chi=0.3)), road, Constant(1000.0), speed=20.0,
                  t_max=0.5)
    assert np.allclose(base["Fn"], 450 * 9.81, rtol=1e-12)  # χ = 0: static load only
    # χ > 0: Fz = m g + χ m a with a the deceleration; check against the recorded forces
    prm = QuarterCarParams(chi=0.3)
    resist = 0.5 * prm.rho * prm.CdA * lt["v"] ** 2 + prm.C_rr * prm.m * 9.81
    decel = (lt["Ft"] + resist) / prm.m
    assert np.allclose(lt["Fn"], prm.m * 9.81 + 0.3 * prm.m * decel, rtol=1e-9)
    assert lt["Fn"][-1] > base["Fn"][-1] * 1.05

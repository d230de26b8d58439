import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from abslab.core.controllers import Constant
from abslab.core.friction import Burckhardt, RigCurve
from abslab.core.loop import simulate
from abslab.core.plants import IntecoRig
from abslab.core.plants.core import plant_advance
from abslab.core.plants.inteco import (
    PARAMETER_SETS,
    IntecoParams,
    slip_and_sign,
)
from abslab.core.roads import RoadProfile
from abslab.errors import ConfigError

RIG = RigCurve()


def rhs(plant, x, u=0.0, curve=RIG):
    """Derivative at x = [ω1, ω2, M1, s] (angles appended as zeros)."""
    return plant.rhs(np.asarray([*x, 0.0, 0.0], float), u, curve)


def test_rhs_at_zero_slip_is_bearing_friction_and_brake_only():
    # λ = 0 -> μ(0) = 0: no road force; numbers from the manual's table
    plant = IntecoRig("manual")
    w2 = 200.0
    w1 = w2 * 0.099 / 0.0995
    dx = rhs(plant, [w1, w2, 2.0, 0.0])
    assert dx[0] == pytest.approx(-(1.1874e-4 * w1 + 0.0032 + 2.0) / 7.53e-3, rel=1e-12)
    assert dx[1] == pytest.approx(-(2.1468e-4 * 200.0 + 0.0925) / 25.60e-3, rel=1e-12)
    assert dx[1] == pytest.approx(-5.290468750, rel=1e-9)
    assert dx[2] == 0.0  # torque mode: the torque is held
    assert dx[3] == pytest.approx(0.099 * 200.0)


def test_rhs_while_braking_matches_equations_1_to_4():
    plant = IntecoRig("manual")
    w1, w2, m1 = 180.0, 200.0, 2.0
    lam = (0.099 * w2 - 0.0995 * w1) / (0.099 * w2)
    assert lam == pytest.approx(0.0954545454, rel=1e-9)
    # the rig curve written out independently of abslab.core.friction
    p = 2.09945271667129
    mu = (0.40662691102315 * lam**p / (0.00025724985785 + lam**p)
          + 0.03508217905067 * lam**3 + 0.00000000029375 * lam**2 - 0.04240011450454 * lam)
    phi = math.radians(65.61)
    fn = (19.62 + m1 + 0.0032 + 1.1874e-4 * w1) / (0.370 * (math.sin(phi) - mu * math.cos(phi)))
    dw1 = (fn * 0.0995 * mu - 1.1874e-4 * w1 - 0.0032 - m1) / 7.53e-3
    dw2 = -(fn * 0.099 * mu + 2.1468e-4 * w2 + 0.0925) / 25.60e-3
    dx = rhs(plant, [w1, w2, m1, 0.0])
    assert dx[0] == pytest.approx(dw1, rel=1e-12)
    assert dx[1] == pytest.approx(dw2, rel=1e-12)
    lam_o, mu_o, fn_o, ft_o = plant.forces(np.array([w1, w2, m1, 0.0]), RIG)
    assert (lam_o, mu_o, fn_o) == pytest.approx((lam, mu, fn), rel=1e-12)
    assert ft_o == pytest.approx(mu * fn, rel=1e-12)


def test_pwm_actuator_dead_zone_and_gain():
    plant = IntecoRig("manual", actuator="pwm")
    x = [150.0, 160.0, 3.0, 0.0]
    assert rhs(plant, x, u=0.3)[2] == pytest.approx(-20.37 * 3.0)  # below u0 = 0.415: b = 0
    assert rhs(plant, x, u=1.0)[2] == pytest.approx(20.37 * (15.24 - 6.21 - 3.0))
    assert rhs(plant, x, u=0.5)[2] == pytest.approx(20.37 * (15.24 * 0.5 - 6.21 - 3.0))
    assert plant.params.max_brake_torque == pytest.approx(9.03)


def test_slip_piecewise_definition():
    assert slip_and_sign(20.0, 15.0) == (0.25, 1.0)
    assert slip_and_sign(15.0, 20.0) == (0.25, -1.0)  # wheel faster than road: driving slip
    assert slip_and_sign(10.0, -1.0) == (1.0, 1.0)  # a wheel turning backwards
    assert slip_and_sign(0.0, 0.0) == (0.0, 0.0)  # both at rest: no division by zero
    assert slip_and_sign(5.0, 0.0) == (1.0, 1.0)  # locked wheel


def test_driving_slip_pushes_the_road_wheel_forward():
    plant = IntecoRig("manual")
    w2 = 100.0
    rolling = rhs(plant, [w2 * 0.099 / 0.0995, w2, 0.0, 0.0])[1]
    driving = rhs(plant, [1.2 * w2, w2, 0.0, 0.0])[1]
    assert driving > rolling


def test_rhs_finite_at_rest_and_locked():
    for plant in (IntecoRig("manual"), IntecoRig("simulink", actuator="pwm")):
        for x in ([0, 0, 0, 0], [0, 50.0, 9.0, 1.0], [1e-12, 1e-12, 5.0, 0.0]):
            assert np.all(np.isfinite(rhs(plant, x, u=1.0)))


def test_free_run_down_matches_analytic_solution():
    # no road contact force (μ ≡ 0): J ω' = −d ω − M0, solved exactly by
    # ω(t) = (ω0 + M0/d) exp(−d t / J) − M0/d
    plant = IntecoRig("manual")
    zero = Burckhardt(c1=1e-300, c2=1.0, c3=0.0)  # μ ≈ 0 (c1 must be > 0)
    x = np.array([150.0, 120.0, 0.0, 0.0, 0.0, 0.0])
    h, n = 1e-3, 5000
    for _ in range(n // 10):  # 10 RK4 sub-steps per call, as the simulator does per sample
        plant_advance(plant.kernel, zero.kernel(), x, 0.0, 10 * h, 10, 0.0)
    t = h * n
    prm = plant.params
    for w0, d, m0, j, got in ((150.0, prm.d1, prm.M10, prm.J1, x[0]),
                              (120.0, prm.d2, prm.M20, prm.J2, x[1])):
        exact = (w0 + m0 / d) * math.exp(-d * t / j) - m0 / d
        assert got == pytest.approx(exact, rel=1e-10)
    exact_s = prm.r2 * ((120.0 + prm.M20 / prm.d2) * prm.J2 / prm.d2
                        * (1 - math.exp(-prm.d2 * t / prm.J2)) - prm.M20 / prm.d2 * t)
    assert x[3] == pytest.approx(exact_s, rel=1e-10)
    # the road wheel's angle integrates its speed: θ2 = s / r2
    assert x[5] == pytest.approx(exact_s / prm.r2, rel=1e-10)


def test_rk4_error_falls_at_fourth_order():
    plant = IntecoRig("manual")
    road = RoadProfile.constant("rig", slip_ref=0.2)

    def final(substeps):
        # a smooth braking transient: slip falls from 0.3 through the curve's steep part
        r = simulate(plant, road, Constant(3.5), speed=15.0, slip0=0.3, Ts=0.02,
                     substeps=substeps, t_max=0.4)
        return r.final_state[:2]

    ref = final(1024)
    # from 2 sub-steps: at Ts = 20 ms one step is stiff enough that the simulator takes two
    # (stable_substeps), so that 1 and 2 give the same run
    assert np.array_equal(final(1), final(2))
    errs = [np.max(np.abs(final(n) - ref)) for n in (2, 4, 8, 16, 32)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(4)]
    assert all(o == pytest.approx(4.0, abs=0.15) for o in orders), (errs, orders)


@given(
    speed=st.floats(2.0, 40.0),
    torque=st.floats(0.0, 400.0),
    slip0=st.floats(0.0, 0.99),
    surface=st.sampled_from(["rig", "rough-ice", "compact-snow", "dry-asphalt",
                             "burckhardt-dry-asphalt"]),
)
def test_slip_in_unit_interval_and_speeds_nonnegative(speed, torque, slip0, surface):
    plant = IntecoRig("manual")
    r = simulate(plant, RoadProfile.constant(surface, slip_ref=0.2), Constant(torque),
                 speed=speed, slip0=slip0, t_max=0.15, v_stop=0.1)
    assert r.status in ("terminated", "truncated")
    for k in ("slip", "mu", "Fn", "omega_wheel", "omega_road"):
        assert np.all(np.isfinite(r[k])), k
    assert np.all((r["slip"] >= 0) & (r["slip"] <= 1))
    assert np.all(r["omega_wheel"] >= 0) and np.all(r["omega_road"] >= 0)
    assert np.all(r["Fn"] > 0)
    assert np.all(r.final_state[:3] >= 0)


@given(speed=st.floats(2.0, 30.0), duty=st.floats(0.0, 1.0))
def test_pwm_runs_stay_physical(speed, duty):
    plant = IntecoRig("simulink", actuator="pwm")
    r = simulate(plant, RoadProfile.constant("rig", slip_ref=0.2), Constant(duty),
                 speed=speed, t_max=0.2, v_stop=0.1)
    assert np.all((r["slip"] >= 0) & (r["slip"] <= 1))
    assert np.all(r["omega_wheel"] >= 0) and np.all(r["omega_road"] >= 0)
    assert np.all((r["torque"] >= 0) & (r["torque"] <= plant.params.max_brake_torque + 1e-9))


def test_parameter_sets_and_validation():
    assert set(PARAMETER_SETS) == {"manual", "simulink"}
    assert PARAMETER_SETS["simulink"].J1 == 7.5281e-3
    assert PARAMETER_SETS["simulink"].c31 == pytest.approx(1 / 0.048)
    with pytest.raises(ConfigError, match=r"plant.overrides.J1 = -1.0: .*greater than 0"):
        IntecoParams.named("manual", J1=-1.0)
    with pytest.raises(ConfigError, match="unknown rig parameter set; known: manual, simulink"):
        IntecoParams.named("lab")
    with pytest.raises(ConfigError, match="torque_limit"):
        IntecoRig("manual", torque_limit=-3.0)


def test_torque_limit_clips_the_command():
    plant = IntecoRig("manual", torque_limit=5.0)
    r = simulate(plant, RoadProfile.constant("rig", slip_ref=0.2), Constant(50.0), speed=10.0,
                 t_max=0.05)
    assert np.all(r["command"] == 50.0)
    assert np.all(r["command_applied"] == 5.0)
    assert np.all(r["torque"] == 5.0)

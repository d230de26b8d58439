"""The Magic Formula tyre against CommonRoad's own tyre functions and the MF's definitions.

CommonRoad's ``vehiclemodels.utils.tire_model`` is an independent implementation of the
PAC2002 equations; at its parameter set (``"commonroad"``, written in the MF convention) the
pure and combined forces must agree to 1e-9 relative over loads, slips and slip angles.  The
one term its code applies differently (S_Vx inside the sine) is zeroed on both sides and
checked to matter.  The MF 6.1 example set is checked against what its coefficients are
defined to mean (peak μ at Fz0, slip stiffness, the load at which Ky peaks).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from abslab.core.tyre import (
    COMMONROAD,
    TYRE_SETS,
    TyreParams,
    mf_cornering_stiffness,
    mf_forces,
    mf_fx0,
    mf_fy0,
    mf_trail,
)
from abslab.errors import ConfigError

tire_model = pytest.importorskip("vehiclemodels.utils.tire_model")
vehicle2 = pytest.importorskip("vehiclemodels.parameters_vehicle2")

LOADS = (800.0, 2500.0, 4000.0, 6200.0, 9000.0)
SLIPS = tuple(np.linspace(-1.0, 0.3, 27))  # κ, ISO: braking negative
ANGLES = tuple(np.linspace(-0.4, 0.4, 17))


def _cr_params(p_vx1: float = 0.0):
    p = copy.copy(vehicle2.parameters_vehicle2().tire)
    p.p_vx1 = p_vx1
    return p


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-6)


def test_pure_forces_equal_commonroads_to_1e9():
    k, p = COMMONROAD.kernel(), _cr_params()
    worst = 0.0
    for fz in LOADS:
        for kappa in SLIPS:
            ref = tire_model.formula_longitudinal(-kappa, 0.0, fz, p)
            worst = max(worst, _rel(mf_fx0(k, kappa, fz, 1.0), ref))
        for alpha in ANGLES:
            ref_y, ref_mu = tire_model.formula_lateral(alpha, 0.0, fz, p)
            fy, mu = mf_fy0(k, alpha, fz, 1.0)
            worst = max(worst, _rel(fy, ref_y), _rel(mu, ref_mu))
    assert worst < 1e-9, worst


def test_combined_forces_equal_commonroads_to_1e9():
    k, p = COMMONROAD.kernel(), _cr_params()
    worst = 0.0
    for fz in LOADS:
        for kappa in SLIPS[::2]:
            for alpha in ANGLES[::2]:
                s = -kappa
                fx0 = tire_model.formula_longitudinal(s, 0.0, fz, p)
                fy0, mu_y = tire_model.formula_lateral(alpha, 0.0, fz, p)
                ref_x = tire_model.formula_longitudinal_comb(s, alpha, fx0, p)
                ref_y = tire_model.formula_lateral_comb(s, alpha, 0.0, mu_y, fz, fy0, p)
                fx, fy = mf_forces(k, kappa, alpha, fz, 1.0)
                worst = max(worst, _rel(fx, ref_x), _rel(fy, ref_y))
    assert worst < 1e-9, worst


def test_the_check_can_fail():
    # CommonRoad's own p_Vx1 (applied inside the sine) moves its force near zero slip by more
    # than the check allows: the comparison sees a coefficient's difference
    k, p = COMMONROAD.kernel(), _cr_params(vehicle2.parameters_vehicle2().tire.p_vx1)
    ref = tire_model.formula_longitudinal(0.01, 0.0, 4000.0, p)
    assert _rel(mf_fx0(k, -0.01, 4000.0, 1.0), ref) > 1e-3
    # and a sign error in the combined side force's κ would show
    wrong = COMMONROAD.model_copy(update={"r_vy6": -COMMONROAD.r_vy6}).kernel()
    s, alpha, fz = 0.1, 0.03, 4000.0
    fy0, mu_y = tire_model.formula_lateral(alpha, 0.0, fz, p)
    ref_y = tire_model.formula_lateral_comb(s, alpha, 0.0, mu_y, fz, fy0, p)
    assert _rel(mf_forces(wrong, -s, alpha, fz, 1.0)[1], ref_y) > 1e-2


def test_issue_35s_combined_side_forces():
    # the issue's figures of CommonRoad's tyre at α = 0.02 rad: 1,049 N of side force at
    # λ = 0.10 and 841 N at 0.15 (its load not stated; this tyre's forces are proportional to
    # load, so their ratio is the check)
    k = COMMONROAD.kernel()
    fy10 = abs(mf_forces(k, -0.10, 0.02, 3000.0, 1.0)[1])
    fy15 = abs(mf_forces(k, -0.15, 0.02, 3000.0, 1.0)[1])
    assert fy15 / fy10 == pytest.approx(841 / 1049, rel=0.01)


def test_mf61_coefficients_mean_what_they_say():
    t = TyreParams()
    k = t.kernel()
    fz0 = t.fz0
    # the peak of pure braking at Fz0 is μx = p_Dx1 (up to the small shifts)
    kap = np.linspace(-1.0, 0.0, 20001)
    peak = max(abs(mf_fx0(k, float(x), fz0, 1.0)) for x in kap)
    assert peak == pytest.approx(t.p_dx1 * fz0, rel=2e-3)
    # degressive: at 2 Fz0 the peak coefficient is p_Dx1 + p_Dx2
    peak2 = max(abs(mf_fx0(k, float(x), 2 * fz0, 1.0)) for x in kap[::10])
    assert peak2 / (2 * fz0) == pytest.approx(t.p_dx1 + t.p_dx2, rel=3e-3)
    assert peak2 / (2 * fz0) < peak / fz0
    # slip stiffness Kx = p_Kx1 Fz0 at Fz0 (a central difference about the shifted origin)
    h = 1e-6
    x0 = -t.p_hx1
    kx = (mf_fx0(k, x0 + h, fz0, 1.0) - mf_fx0(k, x0 - h, fz0, 1.0)) / (2 * h)
    assert kx == pytest.approx(t.p_kx1 * fz0, rel=1e-6)
    # Ky peaks at Fz = p_Ky2 Fz0 tan(π / (2 p_Ky4)) and its value there is p_Ky1 Fz0
    fz_peak = t.p_ky2 * fz0 * math.tan(math.pi / (2 * t.p_ky4))
    loads = np.linspace(0.5 * fz_peak, 1.5 * fz_peak, 2001)
    ky = [mf_cornering_stiffness(k, float(f)) for f in loads]
    assert float(loads[int(np.argmin(ky))]) == pytest.approx(fz_peak, rel=1e-3)
    assert min(ky) == pytest.approx(t.p_ky1 * fz0, rel=1e-9)
    # cornering stiffness per unit load falls with load (what makes a front-heavy car understeer)
    assert (mf_cornering_stiffness(k, 6000.0) / 6000.0) > (mf_cornering_stiffness(k, 3000.0)
                                                            / 3000.0)  # negative numbers


def test_road_scaling_scales_the_peak_not_the_stiffness():
    k = TyreParams().kernel()
    kap = np.linspace(-1.0, 0.0, 5001)
    for lam in (0.1, 0.4, 1.0):
        f = np.array([mf_fx0(k, float(x), 4000.0, lam) for x in kap])
        assert np.max(np.abs(f)) == pytest.approx(lam * np.max(np.abs(
            [mf_fx0(k, float(x), 4000.0, 1.0) for x in kap])), rel=5e-3)
        lam_peak = -kap[int(np.argmax(np.abs(f)))]
        if lam == 0.1:
            assert lam_peak < 0.03  # on ice the force peaks at a smaller slip
    h = 1e-7
    for lam in (0.1, 1.0):
        x0 = -TyreParams().p_hx1
        kx = (mf_fx0(k, x0 + h, 4000.0, lam) - mf_fx0(k, x0 - h, 4000.0, lam)) / (2 * h)
        assert kx == pytest.approx(TyreParams().p_kx1 * 4000.0, rel=1e-5)


def test_combined_slip_reduces_both_forces():
    k = TyreParams().kernel()
    fx_pure, _ = mf_forces(k, -0.1, 0.0, 4000.0, 1.0)
    fx_comb, fy_comb = mf_forces(k, -0.1, 0.05, 4000.0, 1.0)
    _, fy_pure = mf_forces(k, 0.0, 0.05, 4000.0, 1.0)
    assert abs(fx_comb) < abs(fx_pure) and abs(fy_comb) < abs(fy_pure)
    assert math.hypot(fx_comb, fy_comb) < 1.1 * 4000.0


def test_trail_falls_with_slip_angle():
    k = TyreParams().kernel()
    t0 = mf_trail(k, 0.0, 4000.0, 1.0)
    assert 0.02 < t0 < 0.05  # a few centimetres at small slip
    assert mf_trail(k, 0.15, 4000.0, 1.0) < 0.3 * t0


def test_sets_and_bad_coefficients():
    assert set(TYRE_SETS) == {"mf61-205-60r15", "commonroad"}
    assert TyreParams.named("commonroad").p_kx1 == 22.303
    with pytest.raises(ConfigError, match=r"p_ky1.*-0\.1"):
        TyreParams(p_ky1=5.0)
    with pytest.raises(ConfigError, match="unknown tyre parameter set"):
        TyreParams.named("slick")

"""Pacejka's Magic Formula tyre: load-dependent pure slip, combined slip, pneumatic trail.

The steady-state force model of MF-Tyre 5.2 / PAC2002 and 6.1 (Pacejka, *Tyre and Vehicle
Dynamics*, 2nd ed. 2006, §4.3.2, eqs. 4.E1-4.E67; the MF 6.1 forms of Besselink, Schmeitz
and Pacejka, VSD 48 S1, 2010, which reduce to these at nominal inflation pressure) at zero
camber (the car has no camber states), nominal pressure and no turn slip.  Sign convention of
the MF (ISO / TYDEX W axes): the longitudinal slip κ = −(V_x − Ωr)/|V_x| is negative under
braking and the force Fx then negative; the slip angle α = atan(V_sy/|V_x|), and the
coefficients' signs (p_Ky1 < 0) make Fy oppose it.  With dfz = (Fz − Fz0)/Fz0::

    pure longitudinal  Fx0 = Dx sin(Cx atan(Bx κx − Ex (Bx κx − atan Bx κx))) + S_Vx
        κx = κ + S_Hx,  S_Hx = p_Hx1 + p_Hx2 dfz,  S_Vx = Fz (p_Vx1 + p_Vx2 dfz) λ_μ
        Cx = p_Cx1,  Dx = (p_Dx1 + p_Dx2 dfz) λ_μ Fz
        Ex = (p_Ex1 + p_Ex2 dfz + p_Ex3 dfz²)(1 − p_Ex4 sgn κx)
        Kx = Fz (p_Kx1 + p_Kx2 dfz) exp(p_Kx3 dfz),  Bx = Kx / (Cx Dx)
    pure lateral       Fy0 = Dy sin(Cy atan(By αy − Ey (By αy − atan By αy))) + S_Vy
        αy = α + S_Hy,  S_Hy = p_Hy1 + p_Hy2 dfz,  S_Vy = Fz (p_Vy1 + p_Vy2 dfz) λ_μ
        Cy = p_Cy1,  μy = (p_Dy1 + p_Dy2 dfz) λ_μ,  Dy = μy Fz
        Ey = (p_Ey1 + p_Ey2 dfz)(1 − p_Ey3 sgn αy)
        Ky = p_Ky1 Fz0 sin(p_Ky4 atan(Fz / (p_Ky2 Fz0)))   (p_Ky4 = 2 in MF 5.2),  By = Ky/(Cy Dy)
    combined           Fx = Gxα Fx0,  Fy = Gyκ Fy0 + S_Vyκ
        Gxα = cos(Cxα atan(Bxα αs − Exα (Bxα αs − atan Bxα αs))) / (the same at αs = S_Hxα)
        Bxα = r_Bx1 cos(atan(r_Bx2 κ)),  Cxα = r_Cx1,  Exα = r_Ex1 + r_Ex2 dfz,  αs = α + r_Hx1
        Gyκ = cos(Cyκ atan(Byκ κs − Eyκ (Byκ κs − atan Byκ κs))) / (the same at κs = S_Hyκ)
        Byκ = r_By1 cos(atan(r_By2 (α − r_By3))),  Cyκ = r_Cy1,  Eyκ = r_Ey1 + r_Ey2 dfz
        κs = κ + S_Hyκ,  S_Hyκ = r_Hy1 + r_Hy2 dfz
        S_Vyκ = μy Fz (r_Vy1 + r_Vy2 dfz) cos(atan(r_Vy4 α)) sin(r_Vy5 atan(r_Vy6 κ))
    pneumatic trail    t = Dt cos(Ct atan(Bt αt − Et (Bt αt − atan Bt αt))) cos α,  αt = α + S_Ht
        Bt = (q_Bz1 + q_Bz2 dfz + q_Bz3 dfz²) / λ_μ,  Ct = q_Cz1
        Dt = Fz (R0/Fz0)(q_Dz1 + q_Dz2 dfz),  S_Ht = q_Hz1 + q_Hz2 dfz
        Et = (q_Ez1 + q_Ez2 dfz + q_Ez3 dfz²)(1 + q_Ez4 (2/π) atan(Bt Ct αt))

The aligning torque the steering feels is −t Fy (the residual torque M_zr and the combined
slip's Fx moment arm are left out: the kingpin's scrub radius carries Fx's moment).

**The road's friction** scales the tyre as PAC2002's λ_μx = λ_μy do (``lam_mu``): the peak
friction coefficients and the vertical shifts scale, the slip stiffnesses do not, so on a
slippery road the force peaks at a smaller slip (as a brush model's does).  The car sets
λ_μ = (the road's peak μ) / p_Dx1, so that at its nominal load the tyre reaches the road's peak
μ in pure braking (docs/vehicle.md, "Tyres").

One deviation from the MF as written, chosen for a use the MF was not fitted for: Dx and Dy
are kept above a floor (:data:`D_FLOOR` of Fz) so that a degressive peak μ (p_Dx2 < 0) at an
extreme load never reaches zero and divides Bx by it.

Sets (:data:`TYRE_SETS`): ``"commonroad"``, the tyre of the CommonRoad vehicle models
(``parameters_tire.yaml``, written in this convention: see :data:`COMMONROAD`), whose
``tire_model`` functions these equal to 1e-9 (tests/test_tyre.py); ``"mf61-205-60r15"``, the
MF 6.1 example passenger-car tyre (205/60 R15 dimensions, Fz0 = 4 kN, 2 bar) distributed as
``sample.tir`` with the Modelica ExternData library.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal, NamedTuple

from pydantic import Field

from abslab.core._jit import jit, jit_inline
from abslab.core.params import ParamModel, kernel_struct, named_set

#: The lowest peak force coefficient Dx/Fz, Dy/Fz a degressive tyre is given (see the module).
D_FLOOR = 1e-3


class TyreKernel(NamedTuple):
    """A Magic Formula tyre's coefficients as the compiled core takes them."""

    fz0: float
    r0: float
    ky_proportional: bool
    p_cx1: float
    p_dx1: float
    p_dx2: float
    p_ex1: float
    p_ex2: float
    p_ex3: float
    p_ex4: float
    p_kx1: float
    p_kx2: float
    p_kx3: float
    p_hx1: float
    p_hx2: float
    p_vx1: float
    p_vx2: float
    p_cy1: float
    p_dy1: float
    p_dy2: float
    p_ey1: float
    p_ey2: float
    p_ey3: float
    p_ky1: float
    p_ky2: float
    p_ky4: float
    p_hy1: float
    p_hy2: float
    p_vy1: float
    p_vy2: float
    r_bx1: float
    r_bx2: float
    r_cx1: float
    r_ex1: float
    r_ex2: float
    r_hx1: float
    r_by1: float
    r_by2: float
    r_by3: float
    r_cy1: float
    r_ey1: float
    r_ey2: float
    r_hy1: float
    r_hy2: float
    r_vy1: float
    r_vy2: float
    r_vy4: float
    r_vy5: float
    r_vy6: float
    q_bz1: float
    q_bz2: float
    q_bz3: float
    q_cz1: float
    q_dz1: float
    q_dz2: float
    q_ez1: float
    q_ez2: float
    q_ez3: float
    q_ez4: float
    q_hz1: float
    q_hz2: float


def _c(default: float, what: str, lo: float = -1e3, hi: float = 1e3) -> float:
    return Field(default, ge=lo, le=hi, description=what)


class TyreParams(ParamModel):
    """A Magic Formula tyre (MF 5.2 / 6.1 names, lower case; see :mod:`abslab.core.tyre`).

    Defaults: the MF 6.1 example tyre (``"mf61-205-60r15"``).
    """

    error_prefix: ClassVar[str] = "plant.tyre"
    fz0: float = Field(4000.0, gt=0, le=1e6, description="nominal load Fz0 (FNOMIN) [N]")
    r0: float = Field(0.3135, gt=0, le=2, description="unloaded radius R0 [m] (the trail's scale)")
    cornering_stiffness: Literal["pacejka", "proportional"] = Field(
        "pacejka", description="Ky's load dependence: Pacejka's p_Ky1 Fz0 sin(p_Ky4 atan(Fz / "
                               "(p_Ky2 Fz0))), or CommonRoad's simplification p_Ky1 Fz")
    p_cx1: float = _c(1.579, "shape factor Cx", 0.1, 10)
    p_dx1: float = _c(1.0422, "longitudinal friction μx at Fz0", 0.01, 10)
    p_dx2: float = _c(-0.08285, "variation of μx with load")
    p_ex1: float = _c(0.11113, "curvature Ex at Fz0")
    p_ex2: float = _c(0.3143, "variation of Ex with load")
    p_ex3: float = _c(0.0, "variation of Ex with load squared")
    p_ex4: float = _c(0.001719, "Ex's factor while driving")
    p_kx1: float = _c(21.687, "slip stiffness Kx/Fz at Fz0", 0.1, 1e3)
    p_kx2: float = _c(13.728, "variation of Kx/Fz with load")
    p_kx3: float = _c(-0.4098, "exponent of Kx/Fz's variation with load")
    p_hx1: float = _c(2.1615e-4, "horizontal shift S_Hx at Fz0")
    p_hx2: float = _c(0.0011598, "variation of S_Hx with load")
    p_vx1: float = _c(2.20283e-5, "vertical shift S_Vx/Fz at Fz0")
    p_vx2: float = _c(1.0568e-4, "variation of S_Vx/Fz with load")
    p_cy1: float = _c(1.337, "shape factor Cy", 0.1, 10)
    p_dy1: float = _c(0.8785, "lateral friction μy at Fz0", 0.01, 10)
    p_dy2: float = _c(-0.06452, "variation of μy with load")
    p_ey1: float = _c(-0.8057, "curvature Ey at Fz0")
    p_ey2: float = _c(-0.6046, "variation of Ey with load")
    p_ey3: float = _c(0.09854, "Ey's asymmetry (sign of the slip angle)")
    p_ky1: float = _c(-15.324, "peak cornering stiffness Ky/Fz0 (negative: Fy opposes α)",
                      -1e3, -0.1)
    p_ky2: float = _c(1.715, "Fz/Fz0 where Ky peaks (p_Ky4 = 2)", 0.01, 100)
    p_ky4: float = _c(2.0005, "Ky's curvature (2 in MF 5.2)", 0.1, 10)
    p_hy1: float = _c(-0.001806, "horizontal shift S_Hy at Fz0")
    p_hy2: float = _c(0.00352, "variation of S_Hy with load")
    p_vy1: float = _c(-0.00661, "vertical shift S_Vy/Fz at Fz0")
    p_vy2: float = _c(0.03592, "variation of S_Vy/Fz with load")
    r_bx1: float = _c(13.046, "combined slip: slope of Fx's reduction")
    r_bx2: float = _c(9.718, "combined slip: its variation with κ")
    r_cx1: float = _c(0.9995, "combined slip: shape of Fx's reduction", 0.01, 10)
    r_ex1: float = _c(-0.4403, "combined slip: curvature of Fx's reduction")
    r_ex2: float = _c(-0.4663, "combined slip: its variation with load")
    r_hx1: float = _c(-9.968e-5, "combined slip: shift of Fx's reduction")
    r_by1: float = _c(10.622, "combined slip: slope of Fy's reduction")
    r_by2: float = _c(7.82, "combined slip: its variation with α")
    r_by3: float = _c(0.002037, "combined slip: shift of α in it")
    r_cy1: float = _c(1.0587, "combined slip: shape of Fy's reduction", 0.01, 10)
    r_ey1: float = _c(0.3148, "combined slip: curvature of Fy's reduction")
    r_ey2: float = _c(0.004867, "combined slip: its variation with load")
    r_hy1: float = _c(0.009472, "combined slip: shift of Fy's reduction")
    r_hy2: float = _c(0.009754, "combined slip: its variation with load")
    r_vy1: float = _c(0.05187, "κ-induced side force S_Vyκ/(μy Fz) at Fz0")
    r_vy2: float = _c(4.853e-4, "its variation with load")
    r_vy4: float = _c(94.63, "its variation with α")
    r_vy5: float = _c(1.8914, "its variation with κ")
    r_vy6: float = _c(23.8, "its variation with atan(κ)")
    q_bz1: float = _c(12.035, "trail slope B_t at Fz0")
    q_bz2: float = _c(-1.33, "variation of B_t with load")
    q_bz3: float = _c(0.0, "variation of B_t with load squared")
    q_cz1: float = _c(1.2923, "trail shape C_t", 0.01, 10)
    q_dz1: float = _c(0.09068, "peak trail D_t/R0 at Fz0")
    q_dz2: float = _c(-0.00565, "variation of the peak trail with load")
    q_ez1: float = _c(-1.7924, "trail curvature E_t at Fz0")
    q_ez2: float = _c(0.8975, "variation of E_t with load")
    q_ez3: float = _c(0.0, "variation of E_t with load squared")
    q_ez4: float = _c(0.2895, "variation of E_t with the sign of α_t")
    q_hz1: float = _c(0.0014333, "trail horizontal shift S_Ht at Fz0")
    q_hz2: float = _c(0.0024087, "variation of S_Ht with load")

    def kernel(self) -> TyreKernel:
        """The coefficients for the compiled core."""
        return kernel_struct(TyreKernel, self, omit=("cornering_stiffness",),
                             ky_proportional=self.cornering_stiffness == "proportional")

    @classmethod
    def named(cls, name: str, **overrides: float) -> TyreParams:
        """A named set (:data:`TYRE_SETS`) with optional overrides."""
        return named_set(TYRE_SETS, name, overrides, "tyre")


#: The CommonRoad tyre (``vehiclemodels/parameters/parameters_tire.yaml``, "from the ADAMS
#: handbook"), as its ``tire_model`` functions apply it at zero camber, in the MF convention
#: above: those functions take the slip as s = −κ (positive braking) in the combined side
#: force, so r_Hy1 and r_Vy6 change sign here; they apply p_Hy1, p_Vy1 only with camber
#: (0 here); Ky is proportional to load (``cornering_stiffness = "proportional"``, their
#: simplification); their coefficients have no load dependence.  One term cannot be carried
#: over: their S_Vx = p_Vx1 Fz is added inside the sine, not to the force, so p_Vx1 (−8.8e-6)
#: is 0 here (at 4 kN their phase of −0.035 rad moves Fx0 by up to 3.5 % of Dx near zero slip;
#: the check and the reason are in tests/test_tyre.py and docs/vehicle.md).
COMMONROAD = TyreParams(
    fz0=4000.0, r0=0.344, cornering_stiffness="proportional",
    p_cx1=1.6411, p_dx1=1.1739, p_dx2=0.0, p_ex1=0.46403, p_ex2=0.0, p_ex3=0.0, p_ex4=0.0,
    p_kx1=22.303, p_kx2=0.0, p_kx3=0.0, p_hx1=0.0012297, p_hx2=0.0, p_vx1=0.0, p_vx2=0.0,
    p_cy1=1.3507, p_dy1=1.0489, p_dy2=0.0, p_ey1=-0.0074722, p_ey2=0.0, p_ey3=0.0,
    p_ky1=-21.92, p_ky2=1.0, p_ky4=2.0, p_hy1=0.0, p_hy2=0.0, p_vy1=0.0, p_vy2=0.0,
    r_bx1=13.276, r_bx2=-13.778, r_cx1=1.2568, r_ex1=0.65225, r_ex2=0.0, r_hx1=0.0050722,
    r_by1=7.1433, r_by2=9.1916, r_by3=-0.027856, r_cy1=1.0719, r_ey1=-0.27572, r_ey2=0.0,
    r_hy1=-5.7448e-06, r_hy2=0.0, r_vy1=-0.027825, r_vy2=0.0, r_vy4=12.12, r_vy5=1.9,
    r_vy6=10.704, q_bz1=10.0, q_bz2=0.0, q_bz3=0.0, q_cz1=1.25, q_dz1=0.08, q_dz2=0.0,
    q_ez1=-1.5, q_ez2=0.0, q_ez3=0.0, q_ez4=0.0, q_hz1=0.0, q_hz2=0.0)
"""The CommonRoad tyre.  Its aligning-torque coefficients (q_*) are not in CommonRoad's set
(its model has no steering system): these are round values of the MF 6.1 example's."""

TYRE_SETS: dict[str, TyreParams] = {"mf61-205-60r15": TyreParams(), "commonroad": COMMONROAD}


@jit_inline
def _mf(b: float, c: float, d: float, e: float, x: float) -> float:
    """The Magic Formula D sin(C atan(B x − E (B x − atan B x)))."""
    bx = b * x
    return d * math.sin(c * math.atan(bx - e * (bx - math.atan(bx))))


@jit_inline
def _weight(b: float, c: float, e: float, x: float, shift: float) -> float:
    """A combined-slip weighting G = cos(C atan(B x − E(...))) / (the same at ``shift``)."""
    bx, bs = b * x, b * shift
    return (math.cos(c * math.atan(bx - e * (bx - math.atan(bx))))
            / math.cos(c * math.atan(bs - e * (bs - math.atan(bs)))))


@jit_inline
def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@jit_inline
def mf_fx0(t: TyreKernel, kappa: float, fz: float, lam_mu: float) -> float:
    """The pure longitudinal force Fx0 [N] at slip ``kappa`` (ISO: negative braking)."""
    if fz <= 0.0:
        return 0.0
    dfz = (fz - t.fz0) / t.fz0
    kx = kappa + t.p_hx1 + t.p_hx2 * dfz
    dx = max((t.p_dx1 + t.p_dx2 * dfz) * lam_mu, D_FLOOR) * fz
    ex = min((t.p_ex1 + t.p_ex2 * dfz + t.p_ex3 * dfz * dfz) * (1.0 - t.p_ex4 * _sgn(kx)), 1.0)
    k = fz * (t.p_kx1 + t.p_kx2 * dfz) * math.exp(t.p_kx3 * dfz)
    return _mf(k / (t.p_cx1 * dx), t.p_cx1, dx, ex, kx) + fz * (t.p_vx1 + t.p_vx2 * dfz) * lam_mu


@jit_inline
def mf_cornering_stiffness(t: TyreKernel, fz: float) -> float:
    """Ky [N/rad] at load ``fz`` (negative with the MF's sign: Fy ≈ Ky α)."""
    if t.ky_proportional:
        return t.p_ky1 * fz
    return t.p_ky1 * t.fz0 * math.sin(t.p_ky4 * math.atan(fz / (t.p_ky2 * t.fz0)))


@jit_inline
def mf_fy0(t: TyreKernel, alpha: float, fz: float, lam_mu: float) -> tuple[float, float]:
    """(Fy0 [N], μy) of pure side slip at slip angle ``alpha`` [rad]."""
    if fz <= 0.0:
        return 0.0, 0.0
    dfz = (fz - t.fz0) / t.fz0
    ay = alpha + t.p_hy1 + t.p_hy2 * dfz
    mu_y = max((t.p_dy1 + t.p_dy2 * dfz) * lam_mu, D_FLOOR)
    dy = mu_y * fz
    ey = min((t.p_ey1 + t.p_ey2 * dfz) * (1.0 - t.p_ey3 * _sgn(ay)), 1.0)
    by = mf_cornering_stiffness(t, fz) / (t.p_cy1 * dy)
    return _mf(by, t.p_cy1, dy, ey, ay) + fz * (t.p_vy1 + t.p_vy2 * dfz) * lam_mu, mu_y


@jit  # called, not inlined: the car's four wheels and RK4 stages compiled it 4× larger
def mf_forces(t: TyreKernel, kappa: float, alpha: float, fz: float,
              lam_mu: float) -> tuple[float, float]:
    """(Fx, Fy) [N] of combined slip ``kappa``, ``alpha`` at load ``fz``, road scale ``lam_mu``."""
    if fz <= 0.0:
        return 0.0, 0.0
    dfz = (fz - t.fz0) / t.fz0
    fx0 = mf_fx0(t, kappa, fz, lam_mu)
    fy0, mu_y = mf_fy0(t, alpha, fz, lam_mu)
    # cos(atan x) = 1 / √(1 + x²): the same number, three transcendental calls fewer
    bk, ba = t.r_bx2 * kappa, t.r_by2 * (alpha - t.r_by3)
    gx = _weight(t.r_bx1 / math.sqrt(1.0 + bk * bk), t.r_cx1, t.r_ex1 + t.r_ex2 * dfz,
                 alpha + t.r_hx1, t.r_hx1)
    shy = t.r_hy1 + t.r_hy2 * dfz
    gy = _weight(t.r_by1 / math.sqrt(1.0 + ba * ba), t.r_cy1, t.r_ey1 + t.r_ey2 * dfz,
                 kappa + shy, shy)
    va = t.r_vy4 * alpha
    svy = (mu_y * fz * (t.r_vy1 + t.r_vy2 * dfz) / math.sqrt(1.0 + va * va)
           * math.sin(t.r_vy5 * math.atan(t.r_vy6 * kappa)))
    return gx * fx0, gy * fy0 + svy


@jit
def mf_trail(t: TyreKernel, alpha: float, fz: float, lam_mu: float) -> float:
    """The pneumatic trail t [m] at slip angle ``alpha``: the aligning torque is −t Fy."""
    if fz <= 0.0:
        return 0.0
    dfz = (fz - t.fz0) / t.fz0
    at = alpha + t.q_hz1 + t.q_hz2 * dfz
    bt = (t.q_bz1 + t.q_bz2 * dfz + t.q_bz3 * dfz * dfz) / max(lam_mu, D_FLOOR)
    ct = t.q_cz1
    dt = fz * (t.r0 / t.fz0) * (t.q_dz1 + t.q_dz2 * dfz)
    et = min((t.q_ez1 + t.q_ez2 * dfz + t.q_ez3 * dfz * dfz)
             * (1.0 + t.q_ez4 * (2.0 / math.pi) * math.atan(bt * ct * at)), 1.0)
    bta = bt * at
    return dt * math.cos(ct * math.atan(bta - et * (bta - math.atan(bta)))) * math.cos(alpha)

"""A quarter-car braking model: one wheel carrying a quarter of the vehicle.

States (see :mod:`abslab.plants.core`) ``x = [ω, v, T, s, θ, ·]``: wheel speed [rad/s],
vehicle speed [m/s], brake torque [N m] (the actuator's state), distance [m], wheel angle::

    m v' = −σμ(λ) Fz − ½ ρ CdA v² − C_rr m g          (while v > 0)
    J ω' =  r σμ(λ) Fz − T − d ω
    Fz   = m g + χ m a,   a = −v'  (χ = 0: static load; χ > 0: load transfer onto this wheel)

with λ = (v − rω)/v (the same piecewise definition as the rig, so λ ∈ [0, 1]).  The algebraic
loop of the load transfer is solved exactly: Fz = (m g + χ (F_aero + F_roll))/(1 − χ σμ).  A
wheel at rest is held by the brake while r μ Fz ≤ T (stiction, as on the rig); the vehicle at
rest stays at rest, and a run ends at ``v_stop`` before that.

Defaults: a typical mid-size passenger car of 1,800 kg (a front quarter of 450 kg), 205/55 R16
tyre (r = 0.31 m), wheel and brake-disc inertia 1.2 kg m², Cd A = 0.68 m² shared by four
corners, C_rr = 0.010.  Sources: textbook values (Kiencke & Nielsen, *Automotive Control
Systems*; Gillespie, *Fundamentals of Vehicle Dynamics*).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from abslab._jit import jit_inline
from abslab.friction import mu_scalar
from abslab.plants.inteco import slip_and_sign

G = 9.81


class QuarterCarParams(BaseModel):
    """Quarter-car parameters (SI units); defaults for a typical passenger car."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    r: float = Field(0.31, gt=0, description="rolling radius [m]")
    J: float = Field(1.2, gt=0, description="wheel, hub and disc inertia [kg m^2]")
    m: float = Field(450.0, gt=0, description="quarter mass [kg]")
    d: float = Field(0.0, ge=0, description="wheel bearing viscous friction [N m s]")
    CdA: float = Field(0.17, ge=0, description="this corner's share of drag area Cd·A [m^2]")
    rho: float = Field(1.225, gt=0, description="air density [kg/m^3]")
    C_rr: float = Field(0.010, ge=0, description="rolling-resistance coefficient [-]")
    chi: float = Field(0.0, ge=0, lt=1, description="dynamic load transfer Fz = m g + χ m a [-]")

    def as_array(self) -> NDArray[np.float64]:
        """Flat vector for the compiled core: [r, J, m, d, ½ρCdA, C_rr, χ, g]."""
        return np.array([self.r, self.J, self.m, self.d, 0.5 * self.rho * self.CdA,
                         self.C_rr, self.chi, G])

    @classmethod
    def named(cls, name: str, **overrides: float) -> QuarterCarParams:
        """A named parameter set (only ``"passenger-car"``) with optional overrides."""
        from abslab.config import named_set

        return named_set(QUARTER_CAR_SETS, name, overrides, "quarter-car")


QUARTER_CAR_SETS: dict[str, QuarterCarParams] = {"passenger-car": QuarterCarParams()}


@jit_inline
def qc_forces(
    p: NDArray[np.float64], kind: int, cp: NDArray[np.float64], w: float, v: float, torque: float
) -> tuple[float, float, float, float, bool]:
    """Slip, signed μ, Fz [N], Fx = μ Fz [N] and whether the brake holds the wheel locked."""
    r, m, kaero, crr, chi, g = p[0], p[2], p[4], p[5], p[6], p[7]
    lam, sig = slip_and_sign(v, r * max(w, 0.0))
    mu = sig * mu_scalar(kind, cp, lam)
    vp = max(v, 0.0)
    resist = kaero * vp * vp + (crr * m * g if vp > 0.0 else 0.0)
    fz = (m * g + chi * resist) / max(1.0 - chi * mu, 0.1)
    fx = mu * fz
    stuck = w <= 0.0 and r * fx <= torque
    return lam, mu, fz, fx, stuck


@jit_inline
def qc_deriv(
    p: NDArray[np.float64], kind: int, cp: NDArray[np.float64], w: float, v: float, torque: float
) -> tuple[float, float, float]:
    """(ω', v', s') of the quarter car."""
    r, jw, m, d, kaero, crr, g = p[0], p[1], p[2], p[3], p[4], p[5], p[7]
    _, _, _, fx, stuck = qc_forces(p, kind, cp, w, v, torque)
    vp = max(v, 0.0)
    dv = -(fx + kaero * vp * vp + crr * m * g) / m if v > 0.0 else 0.0
    dw = 0.0 if stuck else (r * fx - torque - d * max(w, 0.0)) / jw
    return dw, dv, vp

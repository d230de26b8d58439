"""A toy friction curve, added the way a user adds one: a model, two functions, one call.

The rational curve μ = k λ / (1 + (λ/λp)²): its peak is at λ* = λp with μ* = k λp / 2, and
μ(1) falls towards k λp² for a small λp (a sharp peak at low slip, as measured ice curves
have).  Used by test_friction.py.
"""

from typing import ClassVar

from pydantic import Field

from abslab.core.friction import FrictionCurve, register_curve
from abslab.core.roads import Surface, register_surface


class RationalCurve(FrictionCurve):                   # 1. the model: fields, ranges, once
    fields: ClassVar[tuple[str, ...]] = ("k", "lp")
    amplitude_fields: ClassVar[tuple[str, ...]] = ("k",)
    k: float = Field(gt=0, description="initial slope [-]")
    lp: float = Field(gt=0, lt=1, description="peak slip [-]")


def rational_mu(cp, lam):                             # 2. μ(λ) and dμ/dλ, plain functions
    k, lp = cp[0], cp[1]
    q = lam / lp
    return k * lam / (1.0 + q * q)


def rational_dmu(cp, lam):
    k, lp = cp[0], cp[1]
    q = lam / lp
    return k * (1.0 - q * q) / (1.0 + q * q) ** 2


KIND = register_curve(RationalCurve, rational_mu, rational_dmu)   # 3. one registry line
#: A sharp, low-slip peak: λ* = 0.06, μ* = 0.3, μ(1) = 0.036.
SURFACE = Surface("toy-sharp-ice", RationalCurve(k=10.0, lp=0.06), "tests/toy_curve.py")
register_surface(SURFACE)

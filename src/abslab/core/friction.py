"""Tyre-road friction curves μ(λ): the Inteco rig's curve, Burckhardt and the magic formula.

Each curve is a frozen parameter object with vectorized :meth:`FrictionCurve.mu` and
:meth:`FrictionCurve.dmu` (the slope dμ/dλ) and a numerically located peak
:attr:`FrictionCurve.peak`.  The formulas themselves are compiled scalar functions
(:func:`mu_scalar`, :func:`dmu_scalar`) selected by a :class:`~abslab.core.kinds.CurveKind` and a
flat parameter vector whose layout each curve names once (:data:`RIG_FIELDS`,
:data:`BURCKHARDT_FIELDS`, :data:`MAGIC_FIELDS`), so
that the closed-loop simulator, the plots and the batch runner evaluate the very same code.

The slip argument is the braking slip λ ∈ [0, 1]; values outside are clipped to that interval.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field
from scipy.optimize import minimize_scalar

from abslab.core._jit import jit, jit_inline
from abslab.core.kinds import CurveKind
from abslab.errors import NoInteriorPeakError

#: Slip interval on which :attr:`FrictionCurve.peak` searches for the maximum.  The upper end
#: 0.6 is chosen because the rig's curve dips after its peak (≈0.187) and rises again slightly
#: towards λ = 1, so a global arg-max over [0, 1] would find the wrong point; every curve of
#: the named-surface library has its peak well below 0.6.
PEAK_SEARCH_INTERVAL: tuple[float, float] = (0.0, 0.6)

#: Layout of each curve's parameter vector: one tuple of field names, used by the pydantic
#: models below, by :attr:`FrictionCurve.params` and by the compiled formulas (which unpack
#: the parameters into variables of these names, in this order).
RIG_FIELDS = ("w1", "w2", "w3", "w4", "a", "p")
BURCKHARDT_FIELDS = ("c1", "c2", "c3")
MAGIC_FIELDS = ("B", "C", "D", "E")
#: Length of every curve's parameter vector (the longest layout; shorter ones are 0-padded).
N_CURVE_PARAMS = max(len(RIG_FIELDS), len(BURCKHARDT_FIELDS), len(MAGIC_FIELDS))

FloatOrArray = float | NDArray[np.float64]


class CurveKernel(NamedTuple):
    """A friction curve as the compiled core takes it.

    Attributes
    ----------
    kind
        A :class:`~abslab.core.kinds.CurveKind` (as int).
    params
        The curve's parameters, a tuple of :data:`N_CURVE_PARAMS` floats (layout
        :data:`RIG_FIELDS`, :data:`BURCKHARDT_FIELDS` or :data:`MAGIC_FIELDS`); a tuple rather
        than an array, so that the compiled loop can switch curves without allocating.
    """

    kind: int
    params: tuple[float, float, float, float, float, float]


@jit_inline
def curve_kernel(kind: int, params: NDArray[np.float64]) -> CurveKernel:
    """The curve of ``kind`` with the parameter vector ``params`` as a :class:`CurveKernel`."""
    return CurveKernel(kind, (params[0], params[1], params[2], params[3], params[4],
                              params[5]))


if N_CURVE_PARAMS != 6:  # pragma: no cover - curve_kernel spells out six parameters
    raise RuntimeError("curve_kernel must list N_CURVE_PARAMS parameters")

CurveParams = tuple[float, float, float, float, float, float]


@jit_inline
def mu_scalar(kind: int, cp: CurveParams, lam: float) -> float:
    """μ(λ) of the curve given by its kind and parameters.

    Parameters
    ----------
    kind
        A :class:`~abslab.core.kinds.CurveKind`.
    cp
        The :data:`N_CURVE_PARAMS` parameters (see each curve's ``params``).
    lam
        Slip; clipped to [0, 1].
    """
    lam = min(max(lam, 0.0), 1.0)
    if kind == CurveKind.RIG:
        w1, w2, w3, w4, a, p = cp  # RIG_FIELDS
        lp = lam**p
        return float(w4 * lp / (a + lp) + w3 * lam**3 + w2 * lam**2 + w1 * lam)
    if kind == CurveKind.BURCKHARDT:
        c1, c2, c3, _, _, _ = cp  # BURCKHARDT_FIELDS
        return float(c1 * (1.0 - math.exp(-c2 * lam)) - c3 * lam)
    if kind == CurveKind.MAGIC:
        b, c, d, e, _, _ = cp  # MAGIC_FIELDS
        z = b * lam
        return float(d * math.sin(c * math.atan(z - e * (z - math.atan(z)))))
    return math.nan  # no such curve kind: the run fails (non-finite), never as another curve


@jit_inline
def dmu_scalar(kind: int, cp: CurveParams, lam: float) -> float:
    """Slope dμ/dλ (same arguments as :func:`mu_scalar`)."""
    lam = min(max(lam, 0.0), 1.0)
    if kind == CurveKind.RIG:
        w1, w2, w3, w4, a, p = cp  # RIG_FIELDS
        lp = lam**p
        # d/dλ [λ^p / (a + λ^p)] = a p λ^(p-1) / (a + λ^p)^2, written without λ^(p-1) so that
        # λ = 0 needs no special case (p > 1 for the rig, so the slope there is w1).
        frac = a * p * lp / max(lam, 1e-300) / (a + lp) ** 2
        return float(w4 * frac + 3.0 * w3 * lam**2 + 2.0 * w2 * lam + w1)
    if kind == CurveKind.BURCKHARDT:
        c1, c2, c3, _, _, _ = cp  # BURCKHARDT_FIELDS
        return float(c1 * c2 * math.exp(-c2 * lam) - c3)
    if kind == CurveKind.MAGIC:
        b, c, d, e, _, _ = cp  # MAGIC_FIELDS
        z = b * lam
        phi = z - e * (z - math.atan(z))
        dphi = b * (1.0 - e + e / (1.0 + z * z))
        return float(d * math.cos(c * math.atan(phi)) * c / (1.0 + phi * phi) * dphi)
    return math.nan


@jit
def _map_curve(kind: int, cp: CurveParams, lam: NDArray[np.float64],
               slope: bool) -> NDArray[np.float64]:
    out = np.empty(lam.size)
    flat = lam.ravel()
    for i in range(flat.size):
        out[i] = dmu_scalar(kind, cp, flat[i]) if slope else mu_scalar(kind, cp, flat[i])
    return out


def _as_params(cp: ArrayLike) -> CurveParams:
    v = [float(x) for x in np.asarray(cp, dtype=float).ravel()]
    if len(v) != N_CURVE_PARAMS:
        raise ValueError(f"curve parameters: {len(v)} given, {N_CURVE_PARAMS} expected")
    return (v[0], v[1], v[2], v[3], v[4], v[5])


def curve_mu(kind: int, cp: ArrayLike, lam: ArrayLike) -> FloatOrArray:
    """Vectorized :func:`mu_scalar`: a float for a scalar, an array of the same shape else."""
    cp = _as_params(cp)
    a = np.asarray(lam, dtype=float)
    if a.ndim == 0:
        return float(mu_scalar(kind, cp, float(a)))
    return _map_curve(kind, cp, a, False).reshape(a.shape)


def curve_dmu(kind: int, cp: ArrayLike, lam: ArrayLike) -> FloatOrArray:
    """Vectorized :func:`dmu_scalar`."""
    cp = _as_params(cp)
    a = np.asarray(lam, dtype=float)
    if a.ndim == 0:
        return float(dmu_scalar(kind, cp, float(a)))
    return _map_curve(kind, cp, a, True).reshape(a.shape)


class FrictionCurve(BaseModel):
    """Base class of a friction curve μ(λ); use one of the concrete subclasses."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    kind: ClassVar[CurveKind]
    fields: ClassVar[tuple[str, ...]]
    #: The parameters μ is proportional to (:meth:`scaled` multiplies them).
    amplitude_fields: ClassVar[tuple[str, ...]]

    @property
    def params(self) -> NDArray[np.float64]:
        """The flat parameter vector passed to :func:`curve_mu`, in the order of ``fields``.

        Length :data:`N_CURVE_PARAMS`, zero-padded.
        """
        p = np.zeros(N_CURVE_PARAMS)
        p[:len(self.fields)] = [getattr(self, f) for f in self.fields]
        return p

    def mu(self, lam: ArrayLike) -> FloatOrArray:
        """Adhesion coefficient μ at slip ``lam`` (scalar or array)."""
        return curve_mu(int(self.kind), self.params, lam)

    def dmu(self, lam: ArrayLike) -> FloatOrArray:
        """Slope dμ/dλ at slip ``lam`` (scalar or array)."""
        return curve_dmu(int(self.kind), self.params, lam)

    def kernel(self) -> CurveKernel:
        """The curve for the compiled core."""
        return CurveKernel(int(self.kind), _as_params(self.params))

    def scaled(self, factor: float) -> FrictionCurve:
        """The curve with μ multiplied by ``factor`` (> 0).

        The same shape and peak slip λ*, and μ* times ``factor``: a road's grip perturbed,
        e.g. in a study.
        """
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"mu_scale = {factor!r}: must be a finite number > 0")
        if factor == 1.0:
            return self
        return self.model_copy(update={f: getattr(self, f) * factor
                                       for f in self.amplitude_fields})

    @cached_property
    def max_slope(self) -> float:
        """The largest |dμ/dλ| on λ ∈ [0, 1] (on a grid of 20,001 points).

        It bounds the stiffness of the wheel dynamics, from which the simulator chooses its
        RK4 sub-steps near standstill (:func:`abslab.core.plants.core.stable_substeps`).
        """
        grid = np.linspace(0.0, 1.0, 20_001)
        return float(np.max(np.abs(np.asarray(self.dmu(grid)))))

    @cached_property
    def peak(self) -> tuple[float, float]:
        """The peak (λ*, μ*) on :data:`PEAK_SEARCH_INTERVAL`.

        Found by a grid of 2001 points followed by bounded Brent refinement between the grid
        neighbours of the best point (tolerance 1e-10 in λ).

        Raises
        ------
        NoInteriorPeakError
            If the maximum on the interval lies at its upper end (the curve is monotone there,
            as Burckhardt's ice is), so that no peak slip exists to track.
        """
        lo, hi = PEAK_SEARCH_INTERVAL
        grid = np.linspace(lo, hi, 2001)
        vals = np.asarray(self.mu(grid))
        k = int(np.argmax(vals))
        # A maximum at the end, or a plateau that never falls again (Burckhardt's ice with
        # c3 = 0 saturates to c1 in floating point), is no peak slip to track.
        if k >= len(grid) - 2 or vals[k] - vals[-1] <= 1e-6 * abs(vals[k]):
            raise NoInteriorPeakError(
                f"{type(self).__name__} has no interior peak on λ ∈ {PEAK_SEARCH_INTERVAL}: "
                f"μ does not fall again before λ = {hi}"
            )
        a, b = grid[max(k - 1, 0)], grid[k + 1]
        res = minimize_scalar(
            lambda x: -float(self.mu(x)), bounds=(a, b), method="bounded",
            options={"xatol": 1e-10},
        )
        lam_star = float(res.x)
        return lam_star, float(self.mu(lam_star))


class RigCurve(FrictionCurve):
    """The Inteco rig's identified curve μ = w4 λ^p/(a + λ^p) + w3 λ³ + w2 λ² + w1 λ.

    Source: Inteco "ABS — Laboratory Antilock Braking System, User's Manual", section 5.2.5.
    """

    kind: ClassVar[CurveKind] = CurveKind.RIG
    fields: ClassVar[tuple[str, ...]] = RIG_FIELDS
    amplitude_fields: ClassVar[tuple[str, ...]] = ("w1", "w2", "w3", "w4")
    w1: float = Field(-0.04240011450454, description="linear coefficient [-]")
    w2: float = Field(0.00000000029375, description="quadratic coefficient [-]")
    w3: float = Field(0.03508217905067, description="cubic coefficient [-]")
    w4: float = Field(0.40662691102315, description="rational-term gain [-]")
    a: float = Field(0.00025724985785, gt=0, description="rational-term offset [-]")
    p: float = Field(2.09945271667129, gt=1, description="rational-term exponent [-]")



class Burckhardt(FrictionCurve):
    """Burckhardt's curve μ = c1 (1 − exp(−c2 λ)) − c3 λ.

    Its peak has the closed form λ* = ln(c1 c2 / c3) / c2 (when c1 c2 > c3 > 0).
    Source: Burckhardt (1993); Kiencke and Nielsen, *Automotive Control Systems*.
    """

    kind: ClassVar[CurveKind] = CurveKind.BURCKHARDT
    fields: ClassVar[tuple[str, ...]] = BURCKHARDT_FIELDS
    amplitude_fields: ClassVar[tuple[str, ...]] = ("c1", "c3")
    c1: float = Field(gt=0, description="saturation level [-]")
    c2: float = Field(gt=0, description="initial-slope shape factor [-]")
    c3: float = Field(ge=0, description="post-peak linear decrease [-]")



class MagicFormula(FrictionCurve):
    """Pacejka's longitudinal magic formula μ = D sin(C arctan(Bλ − E(Bλ − arctan Bλ))).

    Source of the typical per-road values: MathWorks Simscape documentation of the
    Tire-Road Interaction (Magic Formula) block.
    """

    kind: ClassVar[CurveKind] = CurveKind.MAGIC
    fields: ClassVar[tuple[str, ...]] = MAGIC_FIELDS
    amplitude_fields: ClassVar[tuple[str, ...]] = ("D",)
    B: float = Field(gt=0, description="stiffness factor [-]")
    C: float = Field(gt=0, lt=4, description="shape factor [-]")
    D: float = Field(gt=0, description="peak value [-]")
    E: float = Field(le=1, description="curvature factor [-]")


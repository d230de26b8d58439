"""Tyre-road friction curves μ(λ): the Inteco rig's curve, Burckhardt and the magic formula.

Each curve is a frozen parameter object with vectorized :meth:`FrictionCurve.mu` and
:meth:`FrictionCurve.dmu` (the slope dμ/dλ) and a numerically located peak
:attr:`FrictionCurve.peak`.  The formulas themselves are compiled scalar functions selected by
the curve's kind and a flat parameter vector whose layout each curve names once
(:data:`RIG_FIELDS`, :data:`BURCKHARDT_FIELDS`, :data:`MAGIC_FIELDS`), so that the closed-loop
simulator, the plots and the batch runner evaluate the very same code.

Every curve kind is an entry of :data:`CURVES` (its model, its compiled μ and dμ/dλ).  The
built-in kinds (:class:`~abslab.core.kinds.CurveKind`) are dispatched statically by
:func:`mu_scalar` and :func:`dmu_scalar`, inlined into the cached loop.  A curve registered at
run time (:func:`register_curve`, kinds from :data:`USER_CURVE_KIND_BASE` on) is reached
through one compiled dispatch function whose machine address every :class:`CurveKernel`
carries as an integer (:func:`dispatch_at` turns it back into a callable function value inside
compiled code): its type never changes, so the cached loop runs registered curves too, a road
may mix built-in and registered curves, and a call from Python into compiled code unboxes one
integer, not a function object.

The slip argument is the braking slip λ ∈ [0, 1]; values outside are clipped to that interval.
"""

from __future__ import annotations

import hashlib
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar, NamedTuple, cast

import numba
import numpy as np
from numba.core import cgutils as _cgutils
from numba.core import types as _nbt
from numba.extending import intrinsic, overload
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field
from scipy.optimize import minimize_scalar

from abslab.core._jit import jit, jit_inline, jit_options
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


#: The first kind number of the curves registered at run time; below it, the built-in ones.
USER_CURVE_KIND_BASE = 16
#: The numba signature of a registered curve's μ(λ) and dμ/dλ: ``f(params, lam) -> float``.
CURVE_FN_SIGNATURE = "float64(UniTuple(float64, 6), float64)"
#: The numba signature of the dispatch of registered curves: ``f(kind, params, lam, slope)``.
DISPATCH_SIGNATURE = "float64(int64, UniTuple(float64, 6), float64, boolean)"

CurveParams = tuple[float, float, float, float, float, float]


def _no_curve(kind: int, cp: CurveParams, lam: float, slope: bool) -> float:
    return math.nan  # no registered curve has this kind: the run fails, never as another


#: The dispatch while no curve is registered: every registered kind is unknown (NaN).
NO_REGISTERED_CURVES: Any = numba.cfunc(DISPATCH_SIGNATURE, **jit_options())(_no_curve)
#: Every dispatch made in this process, by address (kept alive: a kernel may hold any of them).
_DISPATCHES: dict[int, Any] = {int(NO_REGISTERED_CURVES.address): NO_REGISTERED_CURVES}
cgutils: Any = _cgutils  # numba's code-generation helpers and types carry no annotations
nbt: Any = _nbt
_DISPATCH_TYPE = nbt.FunctionType(nbt.float64(nbt.int64, nbt.UniTuple(nbt.float64, 6),
                                              nbt.float64, nbt.boolean))


def dispatch_at(address: int) -> Any:
    """The dispatch of registered curves at ``address`` (a callable; in compiled code too)."""
    return _DISPATCHES[address]


def _dispatch_value_typer(typingctx: Any, address: Any) -> Any:
    """A first-class function value calling the C function at ``address`` (no Python object)."""
    if not isinstance(address, nbt.Integer):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fn = cgutils.create_struct_proxy(_DISPATCH_TYPE)(context, builder)
        voidptr = context.get_value_type(nbt.voidptr)
        fn.c_addr = builder.inttoptr(args[0], voidptr)  # the cfunc's C entry point
        fn.py_addr = cgutils.get_null_value(voidptr)
        fn.jit_addr = cgutils.get_null_value(voidptr)
        return fn._getvalue()
    return _DISPATCH_TYPE(address), codegen


_dispatch_value: Any = intrinsic(_dispatch_value_typer)


@overload(dispatch_at, inline="always")
def _dispatch_at(address: Any) -> Any:
    def impl(address: Any) -> Any:  # pragma: no cover
        return _dispatch_value(address)
    return impl


class CurveKernel(NamedTuple):
    """A friction curve as the compiled core takes it.

    Attributes
    ----------
    kind
        The curve's kind: a :class:`~abslab.core.kinds.CurveKind` (as int), or a kind of
        :func:`register_curve` (from :data:`USER_CURVE_KIND_BASE` on).
    params
        The curve's parameters, a tuple of :data:`N_CURVE_PARAMS` floats (layout
        :data:`RIG_FIELDS`, :data:`BURCKHARDT_FIELDS` or :data:`MAGIC_FIELDS`); a tuple rather
        than an array, so that the compiled loop can switch curves without allocating.
    registered
        The address of the compiled dispatch of the registered curves
        (:func:`registered_dispatch`), called for a kind from :data:`USER_CURVE_KIND_BASE` on.
        An address of this process: a kernel is made where it runs (as every run does), and
        is never sent to another process.
    """

    kind: int
    params: tuple[float, float, float, float, float, float]
    registered: int


@jit_inline
def curve_kernel(kind: int, params: NDArray[np.float64], registered: int) -> CurveKernel:
    """The curve of ``kind`` with the parameter vector ``params`` as a :class:`CurveKernel`."""
    return CurveKernel(kind, (params[0], params[1], params[2], params[3], params[4],
                              params[5]), registered)


if N_CURVE_PARAMS != 6:  # pragma: no cover - curve_kernel spells out six parameters
    raise RuntimeError("curve_kernel must list N_CURVE_PARAMS parameters")


@jit_inline
def mu_of(curve: CurveKernel, lam: float) -> float:
    """μ(λ) of a curve as the compiled core holds it (built-in or registered kind)."""
    if curve.kind < USER_CURVE_KIND_BASE:
        return mu_scalar(curve.kind, curve.params, lam)
    f = dispatch_at(curve.registered)
    return float(f(curve.kind, curve.params, min(max(lam, 0.0), 1.0), False))


@jit_inline
def dmu_of(curve: CurveKernel, lam: float) -> float:
    """dμ/dλ of a curve as the compiled core holds it (built-in or registered kind)."""
    if curve.kind < USER_CURVE_KIND_BASE:
        return dmu_scalar(curve.kind, curve.params, lam)
    f = dispatch_at(curve.registered)
    return float(f(curve.kind, curve.params, min(max(lam, 0.0), 1.0), True))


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
def _map_builtin(kind: int, cp: CurveParams, lam: NDArray[np.float64],
                 slope: bool) -> NDArray[np.float64]:
    out = np.empty(lam.size)
    flat = lam.ravel()
    for i in range(flat.size):
        out[i] = dmu_scalar(kind, cp, flat[i]) if slope else mu_scalar(kind, cp, flat[i])
    return out


@jit
def _map_curve(curve: CurveKernel, lam: NDArray[np.float64],
               slope: bool) -> NDArray[np.float64]:
    out = np.empty(lam.size)
    flat = lam.ravel()
    for i in range(flat.size):
        out[i] = dmu_of(curve, flat[i]) if slope else mu_of(curve, flat[i])
    return out


def _evaluate(kind: int, cp: ArrayLike, lam: ArrayLike, slope: bool) -> FloatOrArray:
    params = _as_params(cp)
    a = np.asarray(lam, dtype=float)
    if kind < USER_CURVE_KIND_BASE:  # the built-in kinds: plain arguments, cheap to call
        if a.ndim == 0:
            f = dmu_scalar if slope else mu_scalar
            return float(f(int(kind), params, float(a)))
        return _map_builtin(int(kind), params, a, slope).reshape(a.shape)
    curve = CurveKernel(int(kind), params, registered_dispatch())
    out = _map_curve(curve, a.reshape(-1), slope).reshape(a.shape)
    return float(out) if a.ndim == 0 else out


def _as_params(cp: ArrayLike) -> CurveParams:
    v = [float(x) for x in np.asarray(cp, dtype=float).ravel()]
    if len(v) != N_CURVE_PARAMS:
        raise ValueError(f"curve parameters: {len(v)} given, {N_CURVE_PARAMS} expected")
    return (v[0], v[1], v[2], v[3], v[4], v[5])


def curve_mu(kind: int, cp: ArrayLike, lam: ArrayLike) -> FloatOrArray:
    """Vectorized μ(λ) of a curve kind: a float for a scalar, an array of the same shape else."""
    return _evaluate(kind, cp, lam, False)


def curve_dmu(kind: int, cp: ArrayLike, lam: ArrayLike) -> FloatOrArray:
    """Vectorized dμ/dλ of a curve kind."""
    return _evaluate(kind, cp, lam, True)


class FrictionCurve(BaseModel):
    """Base class of a friction curve μ(λ); use one of the concrete subclasses."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    #: The curve's kind: a :class:`~abslab.core.kinds.CurveKind`, or the one
    #: :func:`register_curve` gave it.
    kind: ClassVar[int]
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
        return CurveKernel(int(self.kind), _as_params(self.params), registered_dispatch())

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

    kind: ClassVar[int] = CurveKind.RIG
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

    kind: ClassVar[int] = CurveKind.BURCKHARDT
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

    kind: ClassVar[int] = CurveKind.MAGIC
    fields: ClassVar[tuple[str, ...]] = MAGIC_FIELDS
    amplitude_fields: ClassVar[tuple[str, ...]] = ("D",)
    B: float = Field(gt=0, description="stiffness factor [-]")
    C: float = Field(gt=0, lt=4, description="shape factor [-]")
    D: float = Field(gt=0, description="peak value [-]")
    E: float = Field(le=1, description="curvature factor [-]")


# --- the registry of curve kinds ---------------------------------------------------------

CurveFunction = Callable[[CurveParams, float], float]


@dataclass(frozen=True)
class CurveEntry:
    """A curve kind: its model, and its μ(λ) and dμ/dλ as plain functions.

    ``mu`` and ``dmu`` take the :data:`N_CURVE_PARAMS` parameters (in the order of the model's
    ``fields``, zero-padded) and the slip λ, already clipped to [0, 1]; numba compiles them.
    A built-in kind has none: :func:`mu_scalar` and :func:`dmu_scalar` dispatch it by its
    number, inlined into the cached loop.
    """

    kind: int
    model: type[FrictionCurve]
    mu: CurveFunction | None = None
    dmu: CurveFunction | None = None

    @property
    def builtin(self) -> bool:
        """Whether the kind ships with abslab (dispatched by :func:`mu_scalar`)."""
        return self.mu is None

    @property
    def code_fingerprint(self) -> str:
        """A hash of the source of ``mu`` and ``dmu`` (empty for a built-in: the package's)."""
        if self.mu is None or self.dmu is None:
            return ""
        h = hashlib.sha256()
        for f in (self.mu, self.dmu):
            fn = getattr(f, "py_func", f)
            try:
                h.update(inspect.getsource(fn).encode())
            except (OSError, TypeError):  # no source (built in a REPL): the code object
                h.update(fn.__code__.co_code)
        return h.hexdigest()[:16]


#: Every curve kind by its number: the built-in ones, then those of :func:`register_curve`.
CURVES: dict[int, CurveEntry] = {
    int(k): CurveEntry(int(k), m)
    for k, m in ((CurveKind.RIG, RigCurve), (CurveKind.BURCKHARDT, Burckhardt),
                 (CurveKind.MAGIC, MagicFormula))
}
if {int(k) for k in CurveKind} != set(CURVES):  # pragma: no cover - one entry per kind
    raise RuntimeError("every CurveKind needs its CURVES entry")

_DISPATCH: list[Any] = [NO_REGISTERED_CURVES]


def registered_dispatch() -> int:
    """The address of the compiled dispatch of the registered curves, as kernels carry it.

    The function at the address, ``f(kind, params, lam, slope)`` (:func:`dispatch_at`), gives
    the registered kind's μ(λ), or dμ/dλ with ``slope``; NaN for a kind that is not
    registered.  Rebuilt (compiled in this process, never cached on disk) each time a curve is
    registered or removed.
    """
    return int(_DISPATCH[0].address)


def _compiled(f: CurveFunction) -> Any:
    """``f`` compiled for :data:`CURVE_FN_SIGNATURE` now, so that a bad one fails here."""
    if hasattr(f, "py_func"):
        return f
    return numba.njit(CURVE_FN_SIGNATURE, **jit_options(cache=False))(f)


def _rebuild_dispatch() -> None:
    user = [(e.kind, e.mu, e.dmu) for e in CURVES.values()
            if e.mu is not None and e.dmu is not None]
    if not user:
        _DISPATCH[0] = NO_REGISTERED_CURVES
        return
    # one branch per registered kind, over the compiled functions: kinds are the registry's
    # own integers, the functions are passed by name in the namespace (no user text here)
    ns: dict[str, Any] = {"math": math}
    lines = ["def dispatch(kind, cp, lam, slope):"]
    for kind, mu, dmu in user:
        ns[f"mu_{kind}"], ns[f"dmu_{kind}"] = _compiled(mu), _compiled(dmu)
        lines += [f"    if kind == {kind}:",
                  f"        return dmu_{kind}(cp, lam) if slope else mu_{kind}(cp, lam)"]
    lines.append("    return math.nan")
    exec(compile("\n".join(lines), "<abslab registered curves>", "exec"), ns)
    made = numba.cfunc(DISPATCH_SIGNATURE, **jit_options(cache=False))(ns["dispatch"])
    _DISPATCHES[int(cast(int, made.address))] = made
    _DISPATCH[0] = made


def register_curve(model: type[FrictionCurve], mu: CurveFunction, dmu: CurveFunction) -> int:
    """Add a curve kind: its model (a :class:`FrictionCurve` subclass) and its μ and dμ/dλ.

    ``mu(params, lam)`` and ``dmu(params, lam)`` are plain functions numba can compile (or
    already jitted ones): ``params`` is the tuple of :data:`N_CURVE_PARAMS` floats in the order
    of ``model.fields``, ``lam`` the slip clipped to [0, 1].  Sets and returns ``model.kind``.
    Named surfaces that use the curve are added with
    :func:`abslab.core.roads.register_surface`; from then on scenario files, batches and
    studies can use them (worker processes must import the module that registers them).
    """
    if not (isinstance(model, type) and issubclass(model, FrictionCurve)):
        raise TypeError(f"register_curve: {model!r} is not a FrictionCurve subclass")
    if any(e.model is model for e in CURVES.values()):
        raise ValueError(f"curve {model.__name__} is registered already")
    fields = tuple(getattr(model, "fields", ()))
    if not 1 <= len(fields) <= N_CURVE_PARAMS or not set(fields) <= set(model.model_fields):
        raise ValueError(f"curve {model.__name__}.fields = {fields!r}: 1 to {N_CURVE_PARAMS} "
                         "names of its parameter fields")
    amp = tuple(getattr(model, "amplitude_fields", ()))
    if not amp or not set(amp) <= set(fields):
        raise ValueError(f"curve {model.__name__}.amplitude_fields = {amp!r}: the fields μ is "
                         "proportional to, a non-empty subset of its fields")
    for what, f in (("mu", mu), ("dmu", dmu)):
        if not callable(f):
            raise TypeError(f"register_curve: {what} = {f!r} is not a function")
    kind = max(max(CURVES) + 1, USER_CURVE_KIND_BASE)
    before = model.__dict__.get("kind")
    model.kind = kind
    CURVES[kind] = CurveEntry(kind, model, mu, dmu)
    try:
        _rebuild_dispatch()
    except Exception:  # functions numba cannot compile: nothing is registered
        del CURVES[kind]
        if before is None:
            del model.kind
        else:
            model.kind = before
        _rebuild_dispatch()
        raise
    return kind


def unregister_curve(model: type[FrictionCurve]) -> None:
    """Remove a curve registered with :func:`register_curve` (built-in ones stay)."""
    for kind, e in list(CURVES.items()):
        if e.model is model:
            if e.builtin:
                raise ValueError(f"curve {model.__name__} is built in; it cannot be removed")
            del CURVES[kind]
            _rebuild_dispatch()
            return
    raise KeyError(f"curve {model.__name__} is not registered")


def curve_entry(kind: int) -> CurveEntry:
    """The entry of a curve kind; a ``KeyError`` naming the known kinds if none."""
    try:
        return CURVES[int(kind)]
    except KeyError:
        known = ", ".join(f"{k} ({e.model.__name__})" for k, e in CURVES.items())
        raise KeyError(f"curve kind {kind}: not registered; known: {known}") from None

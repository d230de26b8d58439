"""Sliding-mode (variable-structure) learning laws for the Takagi-Sugeno network.

The paper's Theorem 1, eqs. (16)-(18), for membership i of input 1 (input 2 alike)::

    ċ_Ai  = −(1/σ_Ai) α sgn(τc)                       (16)   σ/(σᵀσ) for a scalar σ
    σ̇_Ai  = −(1/(x1 − c_Ai)) α sgn(τc)                (17)   s/(sᵀs) with s = x1 − c_Ai
    ḟ_ij  = −(W̄_ij / W̄ᵀW̄) α sgn(τc)                  (18)   W̄ the vector of all I·J strengths

(18) is read with W̄ᵀW̄ = Σ W̄², the vector product: that is what the proof uses, since then
Σ ḟ_ij W̄_ij = −α sgn(τc) exactly (eq. 23, first term).  Read per rule (1/W̄_ij) the sum would
be −IJ·α sgn(τc) and would blow up for weakly firing rules.

Options: ``boundary_layer`` φ > 0 replaces sgn(τc) by sat(τc/φ); ``variant="follow"`` is the
law of the group's later work: centres follow the inputs (ċ = ẋ) and
σ̇ = −σ³/((x − c)² + ε) α sgn(τc), consequents as (18); ``gamma`` > 0 adapts α by
α̇ = γ|τc| − γνα.

``variant="gradient"`` is the comparison learner of classical ANFIS-style feedback-error
learning: the same network trained by gradient descent on E = ½ τc², θ̇ = −η τc ∂τn/∂θ, with
∂τn/∂f_ij = W̄_ij, ∂τn/∂c_Ai = Σ_j (f_ij − τn) W̄_ij 2A_i/σ_Ai and
∂τn/∂σ_Ai = Σ_j (f_ij − τn) W̄_ij 2A_i²/σ_Ai (input 2 alike); the same projection applies.

Guards, each counted: (17) divides by x − c, so |x − c| is kept at least ``eps``; σ is kept in
[sigma_min, B_sigma]; centres in [−B_c, B_c]; consequents in [−B_f, B_f] (elementwise boxes,
the simplest projection that keeps the norms of (10)-(11) bounded).  The laws are integrated
by forward Euler once per sample.

The compiled functions (:func:`law_rates`, :func:`law_project`, :func:`law_step`) take the law
as a :class:`LawKernel` (:meth:`LearningLaw.kernel`) and the network as a
:class:`~abslab.core.fuzzy.Net`; the Python functions of the same names without ``law_`` wrap
them.
"""

from __future__ import annotations

from typing import ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from abslab.core._jit import jit_inline
from abslab.core.fuzzy import Layout, Net, theta_offsets, ts_firing
from abslab.core.kinds import LawVariant
from abslab.core.params import ParamModel, kernel_struct

Array = NDArray[np.float64]

#: Names of the guard/projection counters, in the order of the count vector.
COUNTER_NAMES = ("guard_x_c", "proj_sigma", "proj_c", "proj_f")
GUARD_X_C, PROJ_SIGMA, PROJ_C, PROJ_F = range(len(COUNTER_NAMES))
VARIANTS = tuple(v.name.lower() for v in LawVariant)
#: The learning gain of the paper study (docs/paper.md says how it was chosen).
PAPER_ALPHA = 10.0


class LearningLaw(ParamModel):
    """Options of the sliding-mode learning law (defaults: the paper study's).

    Attributes
    ----------
    alpha
        Learning gain α > 0 [units of τ per second] (the initial value when adaptive).
    variant
        ``"paper"`` for eqs. (16)-(18); ``"follow"`` for centres following the inputs;
        ``"gradient"`` for gradient descent on ½τc² (the ANFIS-style comparison).
    boundary_layer
        φ ≥ 0; 0 uses sgn(τc), φ > 0 uses sat(τc/φ).
    eps
        Guard ε > 0 on |x − c| in (17) and the ε of the ``"follow"`` variant's σ law.
    sigma_min, B_sigma, B_c, B_f
        Projection bounds: σ ∈ [sigma_min, B_sigma], |c| ≤ B_c, |f| ≤ B_f.
    gamma, nu
        Adaptive α: α̇ = γ|τc| − γνα when γ > 0 (ν ≥ 0 is the leakage).
    eta
        Learning rate η of the ``"gradient"`` variant [1/(τ² s)].
    """

    error_prefix: ClassVar[str] = "learning"
    alpha: float = Field(PAPER_ALPHA, gt=0, description="learning gain α [τ/s]")
    variant: Literal["paper", "follow", "gradient"] = Field(
        "paper", description="learning law: eqs. (16)-(18), following centres, or gradient")
    boundary_layer: float = Field(0.0, ge=0, description="φ of sat(τc/φ); 0: sgn(τc)")
    eps: float = Field(1e-3, gt=0, description="guard on |x − c| in (17)")
    sigma_min: float = Field(0.05, gt=0, description="smallest membership width")
    B_sigma: float = Field(10.0, gt=0, description="largest membership width")
    B_c: float = Field(5.0, gt=0, description="bound on |centre|")
    B_f: float = Field(100.0, gt=0, description="bound on |consequent|")
    gamma: float = Field(0.0, ge=0, description="adaptation rate of α; 0: fixed α")
    nu: float = Field(0.0, ge=0, description="leakage of the adaptive α")
    eta: float = Field(100.0, gt=0, description="learning rate of the gradient variant")

    @model_validator(mode="after")
    def _bounds(self) -> LearningLaw:
        if not self.B_sigma > self.sigma_min:
            raise ValueError(
                f"B_sigma = {self.B_sigma}: must be greater than sigma_min = {self.sigma_min}")
        return self

    def kernel(self) -> LawKernel:
        """The law for the compiled functions."""
        return kernel_struct(LawKernel, self, variant=int(LawVariant[self.variant.upper()]))

    def switching(self, tau_c: float) -> float:
        """sgn(τc), or sat(τc/φ) with a boundary layer."""
        return float(switching(self.boundary_layer, float(tau_c)))


class LawKernel(NamedTuple):
    """The learning law as the compiled functions take it.

    Fields as in :class:`LearningLaw`; ``variant`` a :class:`~abslab.core.kinds.LawVariant` (int).
    """

    alpha: float
    variant: int
    boundary_layer: float
    eps: float
    sigma_min: float
    B_sigma: float
    B_c: float
    B_f: float
    gamma: float
    nu: float
    eta: float


class LawInput(NamedTuple):
    """What one learning step sees: the network inputs, their rates and the error τc."""

    x1: float
    x2: float
    dx1: float
    dx2: float
    tau_c: float


@jit_inline
def switching(boundary_layer: float, tau_c: float) -> float:
    """sgn(τc) for φ = 0, else sat(τc/φ)."""
    if boundary_layer > 0.0:
        return min(1.0, max(-1.0, tau_c / boundary_layer))
    return 1.0 if tau_c > 0.0 else (-1.0 if tau_c < 0.0 else 0.0)


@jit_inline
def law_rates(law: LawKernel, net: Net, alpha: float, inp: LawInput,
              counts: NDArray[np.int64], have_firing: bool) -> None:
    """Write dθ/dt into ``net.buf.rates``; ``counts[GUARD_X_C]`` counts guarded divisors.

    ``inp.dx1``, ``inp.dx2`` are used only by the ``"follow"`` variant; with ``have_firing``
    the buffers already hold W̄ for this θ and input (the controller has just evaluated τn),
    else they are filled.
    """
    if not have_firing:
        ts_firing(net, inp.x1, inp.x2)
    I, J, theta, out = net.I, net.J, net.theta, net.buf.rates
    wbar = net.buf.wbar
    if law.variant == LawVariant.GRADIENT:
        _gradient_rates(law.eta * inp.tau_c, net)
        return
    g = alpha * switching(law.boundary_layer, inp.tau_c)
    eps = law.eps
    follow = law.variant == LawVariant.FOLLOW
    o = theta_offsets(I, J)
    for which in range(2):
        n = I if which == 0 else J
        c0 = o.cA if which == 0 else o.cB
        s0 = o.sA if which == 0 else o.sB
        x = inp.x1 if which == 0 else inp.x2
        dx = inp.dx1 if which == 0 else inp.dx2
        for k in range(n):
            c, s = theta[c0 + k], theta[s0 + k]
            d = x - c
            if follow:
                out[c0 + k] = dx
                out[s0 + k] = -(s**3) / (d * d + eps) * g
            else:
                if abs(d) < eps:
                    counts[GUARD_X_C] += 1
                    d = eps if d >= 0.0 else -eps
                out[c0 + k] = -g / s
                out[s0 + k] = -g / d
    ww = 0.0
    for m in range(I * J):
        ww += wbar[m] * wbar[m]
    off = o.f
    gw = -g / ww
    for m in range(I * J):
        out[off + m] = gw * wbar[m]


@jit_inline
def _gradient_rates(g: float, net: Net) -> None:
    """θ̇ = −g ∂τn/∂θ (g = η τc); the buffers hold A, B and W̄ for this θ and x."""
    I, J, theta, out = net.I, net.J, net.theta, net.buf.rates
    wbar, a, b = net.buf.wbar, net.buf.a, net.buf.b
    o = theta_offsets(I, J)
    off = o.f
    tau_n = 0.0
    for m in range(I * J):
        tau_n += theta[off + m] * wbar[m]
    for i in range(I):
        acc = 0.0
        for j in range(J):
            acc += (theta[off + i * J + j] - tau_n) * wbar[i * J + j]
        out[o.cA + i] = -g * acc * 2.0 * a[i] / theta[o.sA + i]
        out[o.sA + i] = -g * acc * 2.0 * a[i] * a[i] / theta[o.sA + i]
    for j in range(J):
        acc = 0.0
        for i in range(I):
            acc += (theta[off + i * J + j] - tau_n) * wbar[i * J + j]
        out[o.cB + j] = -g * acc * 2.0 * b[j] / theta[o.sB + j]
        out[o.sB + j] = -g * acc * 2.0 * b[j] * b[j] / theta[o.sB + j]
    for m in range(I * J):
        out[off + m] = -g * wbar[m]


@jit_inline
def law_project(law: LawKernel, net: Net, counts: NDArray[np.int64]) -> None:
    """Clip θ into the bounds in place, counting each clipped σ, c and f."""
    I, J, theta = net.I, net.J, net.theta
    smin, bsig, bc, bf = law.sigma_min, law.B_sigma, law.B_c, law.B_f
    o = theta_offsets(I, J)
    for k in range(I + J):
        ci = o.cA + k if k < I else o.cB + (k - I)
        si = o.sA + k if k < I else o.sB + (k - I)
        if theta[si] < smin or theta[si] > bsig:
            counts[PROJ_SIGMA] += 1
            theta[si] = min(max(theta[si], smin), bsig)
        if theta[ci] < -bc or theta[ci] > bc:
            counts[PROJ_C] += 1
            theta[ci] = min(max(theta[ci], -bc), bc)
    off = o.f
    for m in range(I * J):
        if theta[off + m] < -bf or theta[off + m] > bf:
            counts[PROJ_F] += 1
            theta[off + m] = min(max(theta[off + m], -bf), bf)


@jit_inline
def law_step(law: LawKernel, net: Net, alpha: float, inp: LawInput, ts: float,
             counts: NDArray[np.int64], have_firing: bool) -> float:
    """One Euler step of the law over ``ts``, in place on θ (then projected); returns new α."""
    law_rates(law, net, alpha, inp, counts, have_firing)
    theta, rates = net.theta, net.buf.rates
    for m in range(theta.size):
        theta[m] += ts * rates[m]
    law_project(law, net, counts)
    if law.gamma > 0.0:
        alpha = max(alpha + ts * law.gamma * (abs(inp.tau_c) - law.nu * alpha), 1e-12)
    return alpha


def _input(x1: float, x2: float, dx1: float, dx2: float, tau_c: float) -> LawInput:
    return LawInput(float(x1), float(x2), float(dx1), float(dx2), float(tau_c))


def rates(
    law: LearningLaw, layout: Layout, theta: Array, alpha: float, x1: float, x2: float,
    dx1: float, dx2: float, tau_c: float, counts: NDArray[np.int64],
) -> Array:
    """Time derivative of ``theta`` under the law (a new array); see :func:`law_rates`."""
    net = layout.net(theta)
    law_rates(law.kernel(), net, float(alpha), _input(x1, x2, dx1, dx2, tau_c), counts, False)
    return net.buf.rates.copy()


def project(law: LearningLaw, layout: Layout, theta: Array, counts: NDArray[np.int64]) -> None:
    """Clip ``theta`` into the law's bounds in place (see :func:`law_project`)."""
    law_project(law.kernel(), layout.net(theta), counts)


def learn_step(
    law: LearningLaw, layout: Layout, theta: Array, alpha: float, x1: float, x2: float,
    dx1: float, dx2: float, tau_c: float, Ts: float, counts: NDArray[np.int64],
) -> tuple[Array, float]:
    """One Euler step of the law over ``Ts``: returns the new (projected) θ and α."""
    new = theta.copy()
    a = law_step(law.kernel(), layout.net(new), float(alpha), _input(x1, x2, dx1, dx2, tau_c),
                 float(Ts), counts, False)
    return new, float(a)

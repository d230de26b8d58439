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
packed by :meth:`LearningLaw.packed`; the Python functions of the same names without ``law_``
wrap them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from abslab._jit import jit_inline
from abslab.errors import check_range
from abslab.fuzzy import Layout, ts_firing

Array = NDArray[np.float64]

#: Names of the guard/projection counters, in the order of the count vector.
COUNTER_NAMES = ("guard_x_c", "proj_sigma", "proj_c", "proj_f")

# positions in the packed law vector
_VARIANT, _BL, _EPS, _SMIN, _BSIG, _BC, _BF, _GAMMA, _NU, _ETA = range(1, 11)
VARIANTS = ("paper", "follow", "gradient")


@dataclass(frozen=True)
class LearningLaw:
    """Options of the sliding-mode learning law.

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

    alpha: float = 1.0
    variant: Literal["paper", "follow", "gradient"] = "paper"
    boundary_layer: float = 0.0
    eps: float = 1e-3
    sigma_min: float = 0.05
    B_sigma: float = 10.0
    B_c: float = 5.0
    B_f: float = 100.0
    gamma: float = 0.0
    nu: float = 0.0
    eta: float = 100.0

    def __post_init__(self) -> None:
        check_range("learning.alpha", self.alpha, gt=0.0)
        if self.variant not in VARIANTS:
            raise ValueError(
                f"learning.variant = {self.variant!r}: must be one of {', '.join(VARIANTS)}"
            )
        check_range("learning.eta", self.eta, gt=0.0)
        check_range("learning.boundary_layer", self.boundary_layer, ge=0.0)
        check_range("learning.eps", self.eps, gt=0.0)
        check_range("learning.sigma_min", self.sigma_min, gt=0.0)
        check_range("learning.B_sigma", self.B_sigma, gt=self.sigma_min)
        check_range("learning.B_c", self.B_c, gt=0.0)
        check_range("learning.B_f", self.B_f, gt=0.0)
        check_range("learning.gamma", self.gamma, ge=0.0)
        check_range("learning.nu", self.nu, ge=0.0)

    def packed(self) -> Array:
        """The law as the flat vector the compiled functions take."""
        return np.array([
            self.alpha, float(VARIANTS.index(self.variant)), self.boundary_layer, self.eps,
            self.sigma_min, self.B_sigma, self.B_c, self.B_f, self.gamma, self.nu, self.eta,
        ])

    def switching(self, tau_c: float) -> float:
        """sgn(τc), or sat(τc/φ) with a boundary layer."""
        return float(switching(self.boundary_layer, float(tau_c)))


@jit_inline
def switching(boundary_layer: float, tau_c: float) -> float:
    """sgn(τc) for φ = 0, else sat(τc/φ)."""
    if boundary_layer > 0.0:
        return min(1.0, max(-1.0, tau_c / boundary_layer))
    return 1.0 if tau_c > 0.0 else (-1.0 if tau_c < 0.0 else 0.0)


@jit_inline
def law_rates(
    lawp: Array, I: int, J: int, theta: Array, alpha: float, x1: float, x2: float,
    dx1: float, dx2: float, tau_c: float, counts: NDArray[np.int64],
    wbar: Array, a: Array, b: Array, out: Array, have_firing: bool,
) -> None:
    """Write dθ/dt into ``out``; ``counts[0]`` counts guarded divisors of (17).

    ``dx1``, ``dx2`` are the input derivatives, used only by the ``"follow"`` variant;
    ``wbar``, ``a``, ``b`` are buffers of sizes I·J, I, 2J; with ``have_firing`` they already
    hold W̄ for this θ and input (the controller has just evaluated τn), else they are filled.
    """
    if not have_firing:
        ts_firing(I, J, theta, x1, x2, wbar, a, b)
    if lawp[_VARIANT] > 1.5:
        _gradient_rates(lawp[_ETA] * tau_c, I, J, theta, wbar, a, b, out)
        return
    g = alpha * switching(lawp[_BL], tau_c)
    eps = lawp[_EPS]
    follow = lawp[_VARIANT] > 0.5
    for inp in range(2):
        n = I if inp == 0 else J
        c0 = 0 if inp == 0 else 2 * I
        s0 = I if inp == 0 else 2 * I + J
        x = x1 if inp == 0 else x2
        dx = dx1 if inp == 0 else dx2
        for k in range(n):
            c, s = theta[c0 + k], theta[s0 + k]
            d = x - c
            if follow:
                out[c0 + k] = dx
                out[s0 + k] = -(s**3) / (d * d + eps) * g
            else:
                if abs(d) < eps:
                    counts[0] += 1
                    d = eps if d >= 0.0 else -eps
                out[c0 + k] = -g / s
                out[s0 + k] = -g / d
    ww = 0.0
    for m in range(I * J):
        ww += wbar[m] * wbar[m]
    off = 2 * I + 2 * J
    gw = -g / ww
    for m in range(I * J):
        out[off + m] = gw * wbar[m]


@jit_inline
def _gradient_rates(g: float, I: int, J: int, theta: Array, wbar: Array, a: Array, b: Array,
                    out: Array) -> None:
    """θ̇ = −g ∂τn/∂θ (g = η τc); ``a``, ``b`` hold A, B and ``wbar`` W̄ for this θ and x."""
    off = 2 * I + 2 * J
    tau_n = 0.0
    for m in range(I * J):
        tau_n += theta[off + m] * wbar[m]
    for i in range(I):
        acc = 0.0
        for j in range(J):
            acc += (theta[off + i * J + j] - tau_n) * wbar[i * J + j]
        out[i] = -g * acc * 2.0 * a[i] / theta[I + i]
        out[I + i] = -g * acc * 2.0 * a[i] * a[i] / theta[I + i]
    for j in range(J):
        acc = 0.0
        for i in range(I):
            acc += (theta[off + i * J + j] - tau_n) * wbar[i * J + j]
        out[2 * I + j] = -g * acc * 2.0 * b[j] / theta[2 * I + J + j]
        out[2 * I + J + j] = -g * acc * 2.0 * b[j] * b[j] / theta[2 * I + J + j]
    for m in range(I * J):
        out[off + m] = -g * wbar[m]


@jit_inline
def law_project(lawp: Array, I: int, J: int, theta: Array, counts: NDArray[np.int64]) -> None:
    """Clip θ into the bounds in place, counting each clipped σ, c and f."""
    smin, bsig, bc, bf = lawp[_SMIN], lawp[_BSIG], lawp[_BC], lawp[_BF]
    for k in range(I + J):
        ci = k if k < I else 2 * I + (k - I)
        si = I + k if k < I else 2 * I + J + (k - I)
        if theta[si] < smin or theta[si] > bsig:
            counts[1] += 1
            theta[si] = min(max(theta[si], smin), bsig)
        if theta[ci] < -bc or theta[ci] > bc:
            counts[2] += 1
            theta[ci] = min(max(theta[ci], -bc), bc)
    off = 2 * I + 2 * J
    for m in range(I * J):
        if theta[off + m] < -bf or theta[off + m] > bf:
            counts[3] += 1
            theta[off + m] = min(max(theta[off + m], -bf), bf)


@jit_inline
def law_step(
    lawp: Array, I: int, J: int, theta: Array, alpha: float, x1: float, x2: float,
    dx1: float, dx2: float, tau_c: float, ts: float, counts: NDArray[np.int64],
    wbar: Array, a: Array, b: Array, rates_buf: Array, have_firing: bool,
) -> float:
    """One Euler step of the law over ``ts``, in place on θ (then projected); returns new α."""
    law_rates(lawp, I, J, theta, alpha, x1, x2, dx1, dx2, tau_c, counts, wbar, a, b,
              rates_buf, have_firing)
    for m in range(theta.size):
        theta[m] += ts * rates_buf[m]
    law_project(lawp, I, J, theta, counts)
    if lawp[_GAMMA] > 0.0:
        alpha = max(alpha + ts * lawp[_GAMMA] * (abs(tau_c) - lawp[_NU] * alpha), 1e-12)
    return alpha


def _buffers(layout: Layout) -> tuple[Array, Array, Array]:
    return np.empty(layout.I * layout.J), np.empty(layout.I), np.empty(2 * layout.J)


def rates(
    law: LearningLaw, layout: Layout, theta: Array, alpha: float, x1: float, x2: float,
    dx1: float, dx2: float, tau_c: float, counts: NDArray[np.int64],
) -> Array:
    """Time derivative of ``theta`` under the law (a new array); see :func:`law_rates`."""
    out = np.empty_like(theta)
    law_rates(law.packed(), layout.I, layout.J, theta, float(alpha), float(x1), float(x2),
              float(dx1), float(dx2), float(tau_c), counts, *_buffers(layout), out, False)
    return out


def project(law: LearningLaw, layout: Layout, theta: Array, counts: NDArray[np.int64]) -> None:
    """Clip ``theta`` into the law's bounds in place (see :func:`law_project`)."""
    law_project(law.packed(), layout.I, layout.J, theta, counts)


def learn_step(
    law: LearningLaw, layout: Layout, theta: Array, alpha: float, x1: float, x2: float,
    dx1: float, dx2: float, tau_c: float, Ts: float, counts: NDArray[np.int64],
) -> tuple[Array, float]:
    """One Euler step of the law over ``Ts``: returns the new (projected) θ and α."""
    new = theta.copy()
    a = law_step(law.packed(), layout.I, layout.J, new, float(alpha), float(x1), float(x2),
                 float(dx1), float(dx2), float(tau_c), float(Ts), counts, *_buffers(layout),
                 np.empty_like(theta), False)
    return new, float(a)

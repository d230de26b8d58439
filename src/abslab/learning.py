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

Guards, each counted: (17) divides by x − c, so |x − c| is kept at least ``eps``; σ is kept in
[sigma_min, B_sigma]; centres in [−B_c, B_c]; consequents in [−B_f, B_f] (elementwise boxes,
the simplest projection that keeps the norms of (10)-(11) bounded).  The laws are integrated
by forward Euler once per sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from abslab.errors import check_range
from abslab.fuzzy import Layout, firing

Array = NDArray[np.float64]

#: Names of the guard/projection counters, in the order of :func:`learn_step`'s count vector.
COUNTER_NAMES = ("guard_x_c", "proj_sigma", "proj_c", "proj_f")


@dataclass(frozen=True)
class LearningLaw:
    """Options of the sliding-mode learning law.

    Attributes
    ----------
    alpha
        Learning gain α > 0 [units of τ per second].
    variant
        ``"paper"`` for eqs. (16)-(18); ``"follow"`` for centres following the inputs.
    boundary_layer
        φ ≥ 0; 0 uses sgn(τc), φ > 0 uses sat(τc/φ).
    eps
        Guard ε > 0 on |x − c| in (17) and the ε of the ``"follow"`` variant's σ law.
    sigma_min, B_sigma, B_c, B_f
        Projection bounds: σ ∈ [sigma_min, B_sigma], |c| ≤ B_c, |f| ≤ B_f.
    gamma, nu
        Adaptive α: α̇ = γ|τc| − γνα when γ > 0 (ν ≥ 0 is the leakage).
    """

    alpha: float = 1.0
    variant: Literal["paper", "follow"] = "paper"
    boundary_layer: float = 0.0
    eps: float = 1e-3
    sigma_min: float = 0.05
    B_sigma: float = 10.0
    B_c: float = 5.0
    B_f: float = 100.0
    gamma: float = 0.0
    nu: float = 0.0

    def __post_init__(self) -> None:
        check_range("learning.alpha", self.alpha, gt=0.0)
        if self.variant not in ("paper", "follow"):
            raise ValueError(f"learning.variant = {self.variant!r}: must be 'paper' or 'follow'")
        check_range("learning.boundary_layer", self.boundary_layer, ge=0.0)
        check_range("learning.eps", self.eps, gt=0.0)
        check_range("learning.sigma_min", self.sigma_min, gt=0.0)
        check_range("learning.B_sigma", self.B_sigma, gt=self.sigma_min)
        check_range("learning.B_c", self.B_c, gt=0.0)
        check_range("learning.B_f", self.B_f, gt=0.0)
        check_range("learning.gamma", self.gamma, ge=0.0)
        check_range("learning.nu", self.nu, ge=0.0)

    def switching(self, tau_c: float) -> float:
        """sgn(τc), or sat(τc/φ) with a boundary layer."""
        if self.boundary_layer > 0.0:
            return float(min(1.0, max(-1.0, tau_c / self.boundary_layer)))
        return float(np.sign(tau_c))


def rates(
    law: LearningLaw,
    layout: Layout,
    theta: Array,
    alpha: float,
    x1: float,
    x2: float,
    dx1: float,
    dx2: float,
    tau_c: float,
    counts: NDArray[np.int64],
) -> Array:
    """Time derivative of ``theta`` under the law; increments ``counts[0]`` per guarded divisor.

    ``dx1``, ``dx2`` are the input derivatives, used only by the ``"follow"`` variant.
    """
    ca, sa, cb, sb, _ = layout.split(theta)
    wbar, _, _ = firing(layout, theta, x1, x2)
    g = alpha * law.switching(tau_c)
    out = np.empty_like(theta)
    dca, dsa, dcb, dsb, df = layout.split(out)
    eps = law.eps
    for x, dx, c, s, dc, ds in ((x1, dx1, ca, sa, dca, dsa), (x2, dx2, cb, sb, dcb, dsb)):
        d = x - c
        if law.variant == "paper":
            small = np.abs(d) < eps
            counts[0] += int(small.sum())
            d_safe = np.where(small, np.where(d >= 0.0, eps, -eps), d)
            dc[:] = -g / s
            ds[:] = -g / d_safe
        else:
            dc[:] = dx
            ds[:] = -(s**3) / (d * d + eps) * g
    df[:] = -g * wbar / float((wbar * wbar).sum())
    return out


def project(law: LearningLaw, layout: Layout, theta: Array, counts: NDArray[np.int64]) -> None:
    """Clip ``theta`` into the bounds in place, counting each group where a clip acted."""
    ca, sa, cb, sb, f = layout.split(theta)
    for k, (arr, lo, hi) in enumerate(
        (
            (np.concatenate([sa, sb]), law.sigma_min, law.B_sigma),
            (np.concatenate([ca, cb]), -law.B_c, law.B_c),
            (f.ravel(), -law.B_f, law.B_f),
        ),
        start=1,
    ):
        counts[k] += int(((arr < lo) | (arr > hi)).sum())
    np.clip(sa, law.sigma_min, law.B_sigma, out=sa)
    np.clip(sb, law.sigma_min, law.B_sigma, out=sb)
    np.clip(ca, -law.B_c, law.B_c, out=ca)
    np.clip(cb, -law.B_c, law.B_c, out=cb)
    np.clip(f, -law.B_f, law.B_f, out=f)


def learn_step(
    law: LearningLaw,
    layout: Layout,
    theta: Array,
    alpha: float,
    x1: float,
    x2: float,
    dx1: float,
    dx2: float,
    tau_c: float,
    Ts: float,
    counts: NDArray[np.int64],
) -> tuple[Array, float]:
    """One Euler step of the law over ``Ts``: returns the new (projected) θ and α."""
    new = theta + Ts * rates(law, layout, theta, alpha, x1, x2, dx1, dx2, tau_c, counts)
    project(law, layout, new, counts)
    if law.gamma > 0.0:
        alpha = max(alpha + Ts * law.gamma * (abs(tau_c) - law.nu * alpha), 1e-12)
    return new, alpha

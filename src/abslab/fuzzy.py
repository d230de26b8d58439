"""Takagi-Sugeno fuzzy network with two inputs, Gaussian memberships and constant consequents.

Rule R_ij: if x1 is A_i and x2 is B_j then f_ij, for i < I, j < J.  Memberships
μ(x) = exp(−((x − c)/σ)²) (the paper's K = A² + B² with A = (x1 − c_A)/σ_A), product T-norm
W_ij = μ_Ai(x1) μ_Bj(x2) (eq. 7) and normalized weighted average τn = Σ f_ij W̄_ij (eq. 8).

Parameters are one flat vector ``theta = [c_A (I), σ_A (I), c_B (J), σ_B (J), f (I·J, row-major)]``
passed in and out explicitly, so the same functions serve one run and many.  W̄ is computed as
a softmax of −K, which equals W/ΣW exactly but cannot turn into 0/0 when an input lies far
from every centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Layout:
    """Where each parameter group sits in ``theta`` for an I×J network."""

    I: int
    J: int

    def __post_init__(self) -> None:
        if self.I < 1 or self.J < 1:
            raise ValueError(f"network size I = {self.I}, J = {self.J}: both must be >= 1")

    @property
    def size(self) -> int:
        """Length of ``theta``."""
        return 2 * self.I + 2 * self.J + self.I * self.J

    def split(self, theta: Array) -> tuple[Array, Array, Array, Array, Array]:
        """Views (c_A, σ_A, c_B, σ_B, f as I×J) into ``theta``."""
        i, j = self.I, self.J
        return (
            theta[0:i], theta[i:2 * i], theta[2 * i:2 * i + j], theta[2 * i + j:2 * i + 2 * j],
            theta[2 * i + 2 * j:].reshape(i, j),
        )

    def names(self) -> list[str]:
        """Column names of the parameters, in ``theta`` order."""
        return (
            [f"cA{i}" for i in range(self.I)] + [f"sA{i}" for i in range(self.I)]
            + [f"cB{j}" for j in range(self.J)] + [f"sB{j}" for j in range(self.J)]
            + [f"f{i}{j}" for i in range(self.I) for j in range(self.J)]
        )


def initial_theta(
    layout: Layout,
    *,
    span: float = 1.0,
    sigma: float | None = None,
    f0: float = 0.0,
) -> Array:
    """Evenly spread centres on [−span, span], equal widths, consequents ``f0``.

    The default width is the centre spacing (or ``span`` for a single membership), so that
    neighbouring memberships cross at exp(−1) ≈ 0.37.
    """
    th = np.empty(layout.size)
    ca, sa, cb, sb, f = layout.split(th)
    for c, s, n in ((ca, sa, layout.I), (cb, sb, layout.J)):
        c[:] = np.linspace(-span, span, n) if n > 1 else 0.0
        s[:] = sigma if sigma is not None else (2 * span / (n - 1) if n > 1 else span)
    f[:] = f0
    return th


def firing(layout: Layout, theta: Array, x1: float, x2: float) -> tuple[Array, Array, Array]:
    """Normalized firing strengths W̄ (I×J) and the scaled offsets A = (x1−c_A)/σ_A, B.

    Raises no error for any finite input: W̄ is a softmax and sums to 1.
    """
    ca, sa, cb, sb, _ = layout.split(theta)
    a = (x1 - ca) / sa
    b = (x2 - cb) / sb
    k = a[:, None] ** 2 + b[None, :] ** 2
    w = np.exp(-(k - k.min()))
    return w / w.sum(), a, b


def output(layout: Layout, theta: Array, x1: float, x2: float) -> tuple[float, Array]:
    """Network output τn = Σ f_ij W̄_ij (eq. 8) and W̄."""
    wbar, _, _ = firing(layout, theta, x1, x2)
    f = layout.split(theta)[4]
    return float((f * wbar).sum()), wbar


def output_grid(layout: Layout, theta: Array, x1: Array, x2: Array) -> Array:
    """Vectorized τn over arrays of inputs (any broadcastable shapes)."""
    ca, sa, cb, sb, f = layout.split(theta)
    x1b, x2b = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x2, float))
    a = (x1b[..., None] - ca) / sa
    b = (x2b[..., None] - cb) / sb
    k = a[..., :, None] ** 2 + b[..., None, :] ** 2
    k = k - k.min(axis=(-2, -1), keepdims=True)
    w = np.exp(-k)
    return np.asarray((w * f).sum(axis=(-2, -1)) / w.sum(axis=(-2, -1)))

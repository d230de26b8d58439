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

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from abslab.core._jit import jit, jit_inline

Array = NDArray[np.float64]


class NetBuffers(NamedTuple):
    """Scratch space of one network, allocated once per run.

    Attributes
    ----------
    wbar
        The I·J normalized firing strengths W̄ (row-major).
    a
        The I offsets A_i = (x1 − c_Ai)/σ_Ai.
    b
        2J values: the offsets B_j, then exp(−B_j²) (shifted) as scratch.
    rates
        dθ/dt of the learning law (length of θ).
    """

    wbar: Array
    a: Array
    b: Array
    rates: Array


class Net(NamedTuple):
    """A network as the compiled functions take it.

    Its size, its parameters θ (updated in place by learning) and its scratch buffers.
    """

    I: int
    J: int
    theta: Array
    buf: NetBuffers


class ThetaOffsets(NamedTuple):
    """Where each parameter group starts in ``theta`` (the one place the layout is written).

    ``theta = [c_A (I), σ_A (I), c_B (J), σ_B (J), f (I·J, row-major: f_ij at f + i J + j)]``.
    """

    cA: int
    sA: int
    cB: int
    sB: int
    f: int
    size: int


def _theta_offsets(I: int, J: int) -> ThetaOffsets:
    return ThetaOffsets(0, I, 2 * I, 2 * I + J, 2 * I + 2 * J, 2 * I + 2 * J + I * J)


#: :func:`_theta_offsets` for the compiled functions (``Layout.offsets`` in Python).
theta_offsets = jit_inline(_theta_offsets)


@dataclass(frozen=True)
class Layout:
    """Where each parameter group sits in ``theta`` for an I×J network."""

    I: int
    J: int

    def __post_init__(self) -> None:
        if self.I < 1 or self.J < 1:
            raise ValueError(f"network size I = {self.I}, J = {self.J}: both must be >= 1")

    @property
    def offsets(self) -> ThetaOffsets:
        """Where each group starts in ``theta`` (the same offsets the compiled code uses)."""
        return _theta_offsets(self.I, self.J)

    @property
    def size(self) -> int:
        """Length of ``theta``."""
        return self.offsets.size

    def split(self, theta: Array) -> tuple[Array, Array, Array, Array, Array]:
        """Views (c_A, σ_A, c_B, σ_B, f as I×J) into ``theta``, along its last axis.

        ``theta`` may also be a 2-D history (samples × size): the views are then columns,
        and ``f`` is samples × I × J.
        """
        o = self.offsets
        return (theta[..., o.cA:o.sA], theta[..., o.sA:o.cB], theta[..., o.cB:o.sB],
                theta[..., o.sB:o.f],
                theta[..., o.f:o.size].reshape(*theta.shape[:-1], self.I, self.J))

    def buffers(self) -> NetBuffers:
        """Fresh scratch buffers for this size."""
        i, j = self.I, self.J
        return NetBuffers(np.zeros(i * j), np.zeros(i), np.zeros(2 * j), np.zeros(self.size))

    def net(self, theta: Array) -> Net:
        """``theta`` with fresh buffers, for the compiled functions."""
        return Net(self.I, self.J, theta, self.buffers())

    def names(self) -> list[str]:
        """Column names of the parameters, in ``theta`` order."""
        return (
            [f"cA{i}" for i in range(self.I)] + [f"sA{i}" for i in range(self.I)]
            + [f"cB{j}" for j in range(self.J)] + [f"sB{j}" for j in range(self.J)]
            + [f"f{i}_{j}" for i in range(self.I) for j in range(self.J)]
        )

    @classmethod
    def from_names(cls, names: Iterable[str], prefix: str = "") -> Layout:
        """The layout of recorded signals (``ctrl.cA0``, ...): I and J from their names.

        Raises ``ValueError`` when the names are not exactly one network's :meth:`names`.
        """
        names = [n.removeprefix(prefix) for n in names if n.startswith(prefix)]
        i_n = sum(1 for n in names if re.fullmatch(r"cA\d+", n))
        j_n = sum(1 for n in names if re.fullmatch(r"cB\d+", n))
        if not (i_n and j_n):
            raise ValueError(f"no neuro-fuzzy network signals ({prefix}cA0, ...)")
        lay = cls(i_n, j_n)
        missing = sorted(set(lay.names()) - set(names))
        if missing:
            raise ValueError(f"network signals {prefix}{missing[0]} ... missing for a "
                             f"{i_n}x{j_n} network")
        return lay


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


@jit_inline
def ts_firing(net: Net, x1: float, x2: float) -> None:
    """Write W̄ and the offsets A = (x1 − c_A)/σ_A, B into the network's buffers.

    The product T-norm (7) factorizes, W_ij = exp(−A_i²) exp(−B_j²), so I + J exponentials
    suffice.  Each factor is shifted by its input's smallest A², B² before exponentiating,
    which W/ΣW cancels exactly, so W̄ sums to 1 and never turns into 0/0 for any finite input.
    """
    I, J, theta = net.I, net.J, net.theta
    wbar, a, b = net.buf.wbar, net.buf.a, net.buf.b
    amin = math.inf
    o = theta_offsets(I, J)
    for i in range(I):
        a[i] = (x1 - theta[o.cA + i]) / theta[o.sA + i]
        amin = min(amin, a[i] * a[i])
    bmin = math.inf
    for j in range(J):
        b[j] = (x2 - theta[o.cB + j]) / theta[o.sB + j]
        bmin = min(bmin, b[j] * b[j])
    for j in range(J):
        b[J + j] = math.exp(-(b[j] * b[j] - bmin))
    total = 0.0
    for i in range(I):
        ea = math.exp(-(a[i] * a[i] - amin))
        for j in range(J):
            w = ea * b[J + j]
            wbar[i * J + j] = w
            total += w
    inv = 1.0 / total
    for n in range(I * J):
        wbar[n] *= inv


@jit_inline
def ts_output(net: Net, x1: float, x2: float) -> float:
    """Network output τn = Σ f_ij W̄_ij (eq. 8); W̄, A, B are left in the buffers."""
    ts_firing(net, x1, x2)
    off = theta_offsets(net.I, net.J).f
    tau = 0.0
    for n in range(net.I * net.J):
        tau += net.theta[off + n] * net.buf.wbar[n]
    return tau


@jit
def _output_many(net: Net, x1: Array, x2: Array) -> Array:
    out = np.empty(x1.size)
    for n in range(x1.size):
        out[n] = ts_output(net, x1[n], x2[n])
    return out


def firing(layout: Layout, theta: Array, x1: float, x2: float) -> tuple[Array, Array, Array]:
    """Normalized firing strengths W̄ (I×J) and the scaled offsets A = (x1−c_A)/σ_A, B."""
    net = layout.net(theta)
    ts_firing(net, float(x1), float(x2))
    return net.buf.wbar.reshape(layout.I, layout.J), net.buf.a, net.buf.b[:layout.J]


def output(layout: Layout, theta: Array, x1: float, x2: float) -> tuple[float, Array]:
    """Network output τn = Σ f_ij W̄_ij (eq. 8) and W̄ (I×J)."""
    net = layout.net(theta)
    tau = ts_output(net, float(x1), float(x2))
    return float(tau), net.buf.wbar.reshape(layout.I, layout.J)


def output_grid(layout: Layout, theta: Array, x1: ArrayLike, x2: ArrayLike) -> Array:
    """τn over arrays of inputs (any broadcastable shapes), e.g. for a control-surface plot."""
    x1b, x2b = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x2, float))
    flat = _output_many(layout.net(theta), np.ascontiguousarray(x1b).ravel(),
                        np.ascontiguousarray(x2b).ravel())
    return np.asarray(flat.reshape(x1b.shape))


def to_simpful(layout: Layout, theta: Array, *, universe: tuple[float, float] = (-3.0, 3.0),
               inputs: tuple[str, str] = ("e", "de"), output_name: str = "u") -> Any:
    """The same network as a simpful ``FuzzySystem`` (zero-order Sugeno, product AND).

    simpful's Gaussian is exp(−(x−μ)²/(2s²)) and ours exp(−((x−c)/σ)²), so s = σ/√2.  Needs
    simpful (``pip install simpful``); for interoperability and independent cross-checks.
    """
    import simpful as sf

    ca, sa, cb, sb, f = layout.split(theta)
    fs = sf.FuzzySystem(operators=["AND_PRODUCT"], show_banner=False, verbose=False)
    for var, c, s, n in ((inputs[0], ca, sa, layout.I), (inputs[1], cb, sb, layout.J)):
        sets = [sf.FuzzySet(function=sf.Gaussian_MF(float(c[k]), float(s[k]) / math.sqrt(2)),
                            term=f"m{k}") for k in range(n)]
        fs.add_linguistic_variable(var, sf.LinguisticVariable(
            sets, universe_of_discourse=list(universe)))
    rules = []
    for i in range(layout.I):
        for j in range(layout.J):
            fs.set_crisp_output_value(f"f{i}_{j}", float(f[i, j]))
            rules.append(f"IF ({inputs[0]} IS m{i}) AND ({inputs[1]} IS m{j}) "
                         f"THEN ({output_name} IS f{i}_{j})")
    fs.add_rules(rules, verbose=False)
    return fs

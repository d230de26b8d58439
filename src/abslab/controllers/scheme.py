"""The paper's block diagram (its Fig. 2), used with and without the neuro-fuzzy network.

Per sample, with e = λd − λ::

    ė  = filtered backward difference of e     (first order, time constant derivative_tf)
    τc = kD ė + kP e                           PD law (6), also the learning error
    τn = TS network of (e/e_scale, ė/de_scale) eq. (8); 0 without the network
    τ  = τc − τn                               eq. (12)
    u  = k_out τ + k_int ∫τ dt                 the common integrating block

The integrating block is the one the paper places "after the summing junction"; its Fig. 2
calls its two gains α and β, which are *not* the learning gain α of eqs. (16)-(19): here they
are ``k_out`` (pass-through) and ``k_int`` (integral).  The integral is updated by backward
Euler and frozen while the command is saturated in the direction τ pushes it (conditional
integration, a standard anti-windup; the paper does not say).

Without the network the same class is "PID alone": PD followed by the integrating block.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from abslab._jit import jit
from abslab.controllers.base import KIND_SCHEME, Controller, ControllerSpec, Measurement
from abslab.errors import check_range
from abslab.fuzzy import Layout, initial_theta, ts_output
from abslab.learning import COUNTER_NAMES, LearningLaw, law_step


class NetworkSpec:
    """The neuro-fuzzy feedback controller's network, its initial parameters and its law.

    Parameters
    ----------
    I, J
        Number of memberships on e and on ė.
    law
        The sliding-mode learning law and its bounds.
    e_scale, de_scale
        Input scaling: x1 = e / e_scale, x2 = ė / de_scale (the slip error is only about
        ±0.2 wide, so unscaled memberships on [−1, 1] would be mostly idle).
    theta0
        Initial parameters; default: centres evenly on [−1, 1], widths equal to the spacing,
        consequents 0 (the network starts silent and the PD controller in charge).
    freeze_when_saturated
        Skip the learning step while the command is saturated on the side the step would push
        it (the anti-windup of the network, like the integral's).  Not in the paper, whose
        theorem assumes the loop unsaturated; counted in the ``frozen_sat`` signal.
    """

    def __init__(
        self,
        I: int = 3,
        J: int = 3,
        *,
        law: LearningLaw | None = None,
        e_scale: float = 0.2,
        de_scale: float = 5.0,
        theta0: NDArray[np.float64] | None = None,
        freeze_when_saturated: bool = True,
    ) -> None:
        self.freeze_when_saturated = freeze_when_saturated
        self.layout = Layout(I, J)
        self.law = law if law is not None else LearningLaw()
        self.e_scale = check_range("network.e_scale", e_scale, gt=0.0)
        self.de_scale = check_range("network.de_scale", de_scale, gt=0.0)
        th = initial_theta(self.layout) if theta0 is None else np.array(theta0, dtype=float)
        if th.shape != (self.layout.size,):
            raise ValueError(
                f"network.theta0 has shape {th.shape}: expected ({self.layout.size},) for "
                f"I = {I}, J = {J}"
            )
        self.theta0 = th


# layout of the parameter and state vectors of scheme_step
_KP, _KD, _KOUT, _KINT, _AF, _NET, _ESC, _DESC, _FREEZE = range(9)
_EPREV, _HAVE, _DE, _X2PREV, _INT, _ALPHA, _FROZEN = range(7)
N_BASE_SIGNALS = 7
N_NET_SIGNALS = 4 + len(COUNTER_NAMES)


@jit
def scheme_step(
    cp: NDArray[np.float64],
    st: NDArray[np.float64],
    counts: NDArray[np.int64],
    theta: NDArray[np.float64],
    lawp: NDArray[np.float64],
    I: int,
    J: int,
    slip: float,
    slip_ref: float,
    ts: float,
    lo: float,
    hi: float,
    sig: NDArray[np.float64],
    row: int,
    wbar: NDArray[np.float64],
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    rbuf: NDArray[np.float64],
) -> float:
    """One sample of the block diagram; returns the command and writes the signals to ``sig``.

    ``sig`` is 2-D and gets the signals in row ``row``; ``wbar``, ``a``, ``b``, ``rbuf`` are
    the network's scratch buffers (sizes I·J, I, 2J, len(θ)).

    ``cp`` and ``st`` are the parameter and state vectors (layouts ``_KP``… and ``_EPREV``…);
    ``theta`` is updated in place by the learning law when the network is on.  ``sig`` gets
    e, ė, τc, τn, τ, ∫τ, S_p and, with the network, x1, x2, α, frozen count, the guard counts
    and θ as used in this sample.
    """
    e = slip_ref - slip
    if st[_HAVE] > 0.5:
        st[_DE] = cp[_AF] * st[_DE] + (1.0 - cp[_AF]) * (e - st[_EPREV]) / ts
    st[_EPREV] = e
    st[_HAVE] = 1.0
    de = st[_DE]
    tau_c = cp[_KD] * de + cp[_KP] * e
    net = cp[_NET] > 0.5
    x1 = 0.0
    x2 = 0.0
    tau_n = 0.0
    if net:
        x1 = e / cp[_ESC]
        x2 = de / cp[_DESC]
        tau_n = ts_output(I, J, theta, x1, x2, wbar, a, b)
    tau = tau_c - tau_n
    integral = st[_INT] + ts * tau
    u = cp[_KOUT] * tau + cp[_KINT] * integral
    sat_hi = u > hi
    sat_lo = u < lo
    if (sat_hi and tau > 0.0) or (sat_lo and tau < 0.0):
        integral = st[_INT]
        u = cp[_KOUT] * tau + cp[_KINT] * integral
    st[_INT] = integral
    sig[row, 0], sig[row, 1], sig[row, 2], sig[row, 3] = e, de, tau_c, tau_n
    sig[row, 4], sig[row, 5], sig[row, 6] = tau, integral, de + cp[_KP] / cp[_KD] * e
    if net:
        dx1 = de / cp[_ESC]
        dx2 = (x2 - st[_X2PREV]) / ts
        st[_X2PREV] = x2
        off = N_BASE_SIGNALS + N_NET_SIGNALS
        for m in range(theta.size):
            sig[row, off + m] = theta[m]
        # Learning moves τ towards sgn(τc); while the command is saturated on that side the
        # move cannot act and would only wind the network up (see freeze_when_saturated).
        if cp[_FREEZE] > 0.5 and ((sat_hi and tau_c > 0.0) or (sat_lo and tau_c < 0.0)):
            st[_FROZEN] += 1.0
        else:
            st[_ALPHA] = law_step(lawp, I, J, theta, st[_ALPHA], x1, x2, dx1, dx2, tau_c, ts,
                                  counts, wbar, a, b, rbuf, True)
        sig[row, 7], sig[row, 8], sig[row, 9], sig[row, 10] = x1, x2, st[_ALPHA], st[_FROZEN]
        for m in range(counts.size):
            sig[row, 11 + m] = float(counts[m])
    return float(u)


class SlipControlScheme(Controller):
    """PD + optional neuro-fuzzy feedback controller + common integrating block.

    Parameters
    ----------
    kp, kd
        PD gains of eq. (6) (kd > 0 so that χ = kp/kd is defined).
    k_out, k_int
        Gains of the common integrating block (the paper's Fig. 2 α, β; see module doc).
    derivative_tf
        Time constant of the first-order filter on the backward difference of e [s];
        0 for the raw difference.
    network
        ``None`` for "PID alone"; otherwise the network to train online.
    """

    def __init__(
        self,
        *,
        kp: float,
        kd: float,
        k_out: float,
        k_int: float,
        derivative_tf: float = 0.002,
        network: NetworkSpec | None = None,
    ) -> None:
        self.kp = check_range("controller.kp", kp, ge=0.0)
        self.kd = check_range("controller.kd", kd, gt=0.0)
        self.k_out = check_range("controller.k_out", k_out, ge=0.0)
        self.k_int = check_range("controller.k_int", k_int, ge=0.0)
        self.derivative_tf = check_range("controller.derivative_tf", derivative_tf, ge=0.0)
        self.network = network
        self.name = "pid" if network is None else "neurofuzzy"
        names = ["e", "de", "tau_c", "tau_n", "tau", "integral", "S_p"]
        if network is not None:
            names += ["x1", "x2", "alpha", "frozen_sat", *COUNTER_NAMES,
                      *network.layout.names()]
        self.signal_names = tuple(names)

    @property
    def chi(self) -> float:
        """Slope χ = kP/kD of the sliding line S_p = ė + χ e (eq. 15, 31)."""
        return self.kp / self.kd

    def reset(self, *, Ts: float, command_range: tuple[float, float],  # noqa: D102
              rng: np.random.Generator | None = None) -> None:
        super().reset(Ts=Ts, command_range=command_range, rng=rng)
        net = self.network
        af = self.derivative_tf / (self.derivative_tf + Ts)
        self._cp = np.array([
            self.kp, self.kd, self.k_out, self.k_int, af, 0.0 if net is None else 1.0,
            1.0 if net is None else net.e_scale, 1.0 if net is None else net.de_scale,
            1.0 if net is not None and net.freeze_when_saturated else 0.0,
        ])
        self._st = np.zeros(7)
        self._counts = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
        if net is None:
            self._I = self._J = 0
            self.theta = np.zeros(0)
            self._law = np.zeros(1)
        else:
            self._I, self._J = net.layout.I, net.layout.J
            self.theta = net.theta0.copy()
            self._law = net.law.packed()
            self._st[_ALPHA] = net.law.alpha
        self._work = (np.zeros(max(self._I * self._J, 1)), np.zeros(max(self._I, 1)),
                      np.zeros(max(2 * self._J, 1)), np.zeros(max(self.theta.size, 1)))
        self._sig = np.zeros((1, len(self.signal_names)))

    @property
    def alpha(self) -> float:
        """Current learning gain (changes only with an adaptive law)."""
        return float(self._st[_ALPHA])

    @property
    def counts(self) -> NDArray[np.int64]:
        """Guard and projection counts so far (see :data:`abslab.learning.COUNTER_NAMES`)."""
        return self._counts

    def step(self, m: Measurement) -> float:  # noqa: D102
        m.check()
        lo, hi = self.command_range
        return float(scheme_step(
            self._cp, self._st, self._counts, self.theta, self._law, self._I, self._J,
            m.slip, m.slip_ref, self.Ts, lo, hi, self._sig, 0, *self._work,
        ))

    def compiled_spec(self) -> ControllerSpec:  # noqa: D102
        return ControllerSpec(KIND_SCHEME, self._cp, self._st, self._counts, self.theta,
                              self._law, self._I, self._J, *self._work)

    def signals(self) -> tuple[float, ...]:  # noqa: D102
        return tuple(self._sig[0].tolist())

    def describe(self) -> dict[str, object]:  # noqa: D102
        d: dict[str, object] = {
            "kind": self.name, "kp": self.kp, "kd": self.kd, "k_out": self.k_out,
            "k_int": self.k_int, "derivative_tf": self.derivative_tf,
        }
        if self.network is not None:
            net = self.network
            law = net.law
            d["network"] = {
                "I": net.layout.I, "J": net.layout.J, "e_scale": net.e_scale,
                "de_scale": net.de_scale, "theta0": net.theta0.tolist(),
                "freeze_when_saturated": net.freeze_when_saturated,
                "law": {k: getattr(law, k) for k in law.__dataclass_fields__},
            }
        return d


def PID(*, kp: float, kd: float, k_out: float, k_int: float,
        derivative_tf: float = 0.002) -> SlipControlScheme:
    """The paper's "PID alone": PD law (6) followed by the common integrating block."""
    return SlipControlScheme(kp=kp, kd=kd, k_out=k_out, k_int=k_int, derivative_tf=derivative_tf)


def NeuroFuzzy(*, kp: float, kd: float, k_out: float, k_int: float,
               derivative_tf: float = 0.002,
               network: NetworkSpec | None = None) -> SlipControlScheme:
    """The paper's scheme: PD + neuro-fuzzy feedback controller + common integrating block."""
    return SlipControlScheme(kp=kp, kd=kd, k_out=k_out, k_int=k_int,
                             derivative_tf=derivative_tf,
                             network=network if network is not None else NetworkSpec())

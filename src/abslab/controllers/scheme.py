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

from abslab.controllers.base import Controller, Measurement
from abslab.errors import check_range
from abslab.fuzzy import Layout, initial_theta, output
from abslab.learning import COUNTER_NAMES, LearningLaw, learn_step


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
        self._e_prev: float | None = None
        self._x2_prev = 0.0
        self._de = 0.0
        self._integral = 0.0
        self._a = self.derivative_tf / (self.derivative_tf + Ts)
        self._last: tuple[float, ...] = ()
        if self.network is not None:
            self.theta = self.network.theta0.copy()
            self.alpha = self.network.law.alpha
            self.counts = np.zeros(len(COUNTER_NAMES), dtype=np.int64)
            self.frozen = 0

    def step(self, m: Measurement) -> float:  # noqa: D102
        m.check()
        e = m.slip_ref - m.slip
        if self._e_prev is not None:
            self._de = self._a * self._de + (1.0 - self._a) * (e - self._e_prev) / self.Ts
        self._e_prev = e
        de = self._de
        tau_c = self.kd * de + self.kp * e
        tau_n = 0.0
        net = self.network
        if net is not None:
            x1, x2 = e / net.e_scale, de / net.de_scale
            tau_n, _ = output(net.layout, self.theta, x1, x2)
        tau = tau_c - tau_n
        lo, hi = self.command_range
        integral = self._integral + self.Ts * tau
        u = self.k_out * tau + self.k_int * integral
        sat_hi, sat_lo = u > hi, u < lo
        if (sat_hi and tau > 0.0) or (sat_lo and tau < 0.0):
            integral = self._integral
            u = self.k_out * tau + self.k_int * integral
        self._integral = integral
        extra: tuple[float, ...] = ()
        if net is not None:
            dx1, dx2 = de / net.e_scale, (x2 - self._x2_prev) / self.Ts
            self._x2_prev = x2
            theta_used = self.theta
            # Learning moves τ towards sgn(τc); while the command is saturated on that side the
            # move cannot act and would only wind the network up (see freeze_when_saturated).
            frozen = net.freeze_when_saturated and (
                (sat_hi and tau_c > 0.0) or (sat_lo and tau_c < 0.0)
            )
            if frozen:
                self.frozen += 1
            else:
                self.theta, self.alpha = learn_step(
                    net.law, net.layout, self.theta, self.alpha, x1, x2, dx1, dx2, tau_c,
                    self.Ts, self.counts,
                )
            extra = (x1, x2, self.alpha, float(self.frozen), *self.counts.astype(float),
                     *theta_used)
        self._last = (e, de, tau_c, tau_n, tau, integral, de + self.chi * e, *extra)
        return u

    def signals(self) -> tuple[float, ...]:  # noqa: D102
        return self._last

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

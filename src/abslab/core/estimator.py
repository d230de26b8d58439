"""An online estimator of the road's peak slip λ* (and μ), from what an ABS ECU really has.

No production ABS is told the road's peak slip.  With ``sensors.reference = "estimated"`` the
controller's reference comes from this estimator instead of the road (the oracle), and the
estimator is never told the surface.  Its inputs are the *measured* wheel speed and slip
(through the sensor model: tone wheel, noise, delay, speed estimate) and the brake torque
known only through a gain with an error (``torque_gain_error``, default +15 %: pad friction
is known to some tens of per cent).

Method (recursive least squares with forgetting on a local friction model, after Kiencke and
Nielsen, *Automotive Control Systems*, and the peak seeking of extremum-seeking ABS, Zhang
and Ordóñez 2007):

1. Friction from the wheel's dynamics: μ̂ = (J ω̇ + T̂ + d ω) / (r F̂z), with ω̇ from the
   measured wheel speed and T̂ = (1 + gain error) T, both through the same first-order
   low-pass (``tau_filter``), and F̂z the plant's nominal load.
2. RLS with exponential forgetting (``forgetting`` per sample) of μ̂ ≈ θ0 + θ1 λ + θ2 λ² on
   the measured slip, updated while the car is faster than ``v_min`` and the slip is inside
   (0.005, 0.95).
3. The peak of the fitted parabola, λ = −θ1 / (2 θ2), when it is concave (θ2 < 0) and the
   peak lies inside [``slip_min``, ``slip_max``]; while the data show no peak (μ still
   rising with slip) the target moves up by ``explore`` per second, so the controller goes
   looking for it.  λ̂* follows the target with time constant ``tau_ref``.
4. The reference handed to the controller is λ̂* plus a small dither (``dither`` at
   ``dither_hz``), which keeps the slip, and so the fit, excited around the estimate.

``method = "slope"`` replaces steps 2-3 by climbing the measured slope dμ/dλ (the slip-slope
idea of Gustafsson 1997 as the gradient of an extremum-seeking loop): μ̂ is regressed, over a
running window ``tau_slope``, on the high-passed slip and on the wheel acceleration (which
takes up the torque-gain error's J ω̇ term), and λ̂* climbs the relative slope at ``climb``
per second.  With the slip following its reference through a 10 ms lag and no noise it
finds λ* on every named curve with a peak (:func:`idealised_loop`, tested; 0.02-1.6 s to
settle, a ±0.04 limit cycle on wet tarmac); in the closed loop with the tone wheel, noise
and delay its stopping distances are worse than the default's (PID: +1.6 to +24 % against
the oracle, ice worst), so it is not the default.

Recorded per sample: ``mu_hat`` (μ̂ of step 1) and ``peak_slip_hat`` (λ̂*).

What it achieves, measured by ``scripts/estimator_eval.py`` (docs/estimator_eval.md): the
stopping distance of most controllers within 3 % of the oracle's, but λ̂* itself is far
from λ* much of the time: a local parabola is a poor model of these curves, and the
closed loop's slip excites it little.  The defaults of ``tau_filter``, ``explore`` and
``tau_ref`` come from a small sweep on the standard tests with PID (so those numbers are
not independent of the choice); a test runs the estimator on a surface that sweep never saw.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numba.extending import overload
from numpy.typing import NDArray
from pydantic import Field

from abslab.core._jit import jit_inline
from abslab.core.friction import FrictionCurve
from abslab.core.kinds import slots
from abslab.core.params import ParamModel, kernel_struct
from abslab.errors import ConfigError

Array = NDArray[np.float64]

#: The estimator's state vector: previous measured wheel speed, filtered ω̇ and T̂, the RLS
#: parameters θ0..θ2 and covariance P (3 × 3, row-major), λ̂*, μ̂, started flag.
EstimatorSlot = slots("EstimatorSlot", (
    "prev_w", "dw", "tq", "th0", "th1", "th2", "p00", "p01", "p02", "p10", "p11", "p12",
    "p20", "p21", "p22", "peak", "mu", "started",
    # the slope method: low-passed slip, means of the high-passed signals, covariances
    "lam_f", "m_mu", "m_lam", "m_dw", "c11", "c12", "c22", "c1y", "c2y", "slope"))
_E = EstimatorSlot


class PeakEstimator(ParamModel):
    """Parameters of the peak-slip estimator (see the module docstring)."""

    error_prefix: ClassVar[str] = "sensors.estimator"
    method: Literal["rls", "slope"] = Field(
        "rls", description="rls: vertex of a local parabola; slope: climb the measured slope")
    torque_gain_error: float = Field(0.15, ge=-0.5, le=0.5,
                                     description="relative error of the ECU's torque gain")
    forgetting: float = Field(0.998, gt=0.9, le=1.0, description="RLS forgetting per sample")
    tau_filter: float = Field(0.03, gt=0, le=0.1,
                              description="low-pass of the wheel deceleration and torque [s]")
    initial_peak: float = Field(0.1, gt=0, lt=1, description="λ̂* before any data")
    slip_min: float = Field(0.04, gt=0, lt=1, description="smallest λ̂*")
    slip_max: float = Field(0.45, gt=0, lt=1, description="largest λ̂*")
    explore: float = Field(1.0, ge=0, description="rise of λ̂* per second while no peak shows")
    tau_ref: float = Field(0.06, gt=0, description="time constant of λ̂* [s]")
    dither: float = Field(0.01, ge=0, lt=0.2, description="dither amplitude on λ [-]")
    dither_hz: float = Field(12.0, gt=0, description="dither frequency [Hz]")
    v_min: float = Field(2.0, ge=0, description="no update below this car speed [m/s]")
    tau_slope: float = Field(0.05, gt=0, le=1.0,
                             description="slope method: window of its high-pass and means [s]")
    climb: float = Field(1.0, gt=0,
                         description="slope method: rise of λ̂* per unit relative slope [1/s]")

    def kernel(self, J: float, r: float, d: float, fz: float, on: bool) -> EstimatorKernel:
        """The estimator for the compiled core, with the plant's nominal J, r, d and load."""
        return kernel_struct(EstimatorKernel, self, omit=("method", "torque_gain_error"),
                             on=on, gain=1.0 + self.torque_gain_error, J=J, r=r, d=d, fz=fz,
                             slope_method=self.method == "slope")


class EstimatorKernel(NamedTuple):
    """The estimator as the compiled core takes it (fields as in :class:`PeakEstimator`)."""

    on: bool
    gain: float
    forgetting: float
    tau_filter: float
    initial_peak: float
    slip_min: float
    slip_max: float
    explore: float
    tau_ref: float
    dither: float
    dither_hz: float
    v_min: float
    J: float
    r: float
    d: float
    fz: float
    slope_method: bool
    tau_slope: float
    climb: float


class NoEstimator(NamedTuple):
    """The oracle reference (the road's peak): no estimator is compiled into the loop.

    The loop is specialised by the estimator's type (:func:`reference_slip`), so a run with the
    oracle reference compiles none of the estimator's code, which shortens a cold start.
    """

    on: bool


def new_state() -> Array:
    """A fresh estimator state."""
    return np.zeros(len(EstimatorSlot))


def reference_slip(est: Any, st: Array, t: float, ts: float, w_m: float, v_m: float,
                   lam_m: float, torque: float, oracle: float) -> float:
    """The controller's reference slip: the estimator's step, or ``oracle`` without one.

    Compiled code resolves this by the type of ``est`` (:class:`EstimatorKernel` or
    :class:`NoEstimator`) when it is compiled; uncompiled, it tests ``est.on``.
    """
    if est.on:
        return float(estimate_reference(est, st, t, ts, w_m, v_m, lam_m, torque))
    return float(oracle)


@overload(reference_slip, inline="always")
def _reference_slip_typed(est: Any, st: Any, t: Any, ts: Any, w_m: Any, v_m: Any,
                          lam_m: Any, torque: Any, oracle: Any) -> Any:
    if getattr(est, "instance_class", None) is NoEstimator:  # NamedUniTuple or NamedTuple
        def oracle_only(est: Any, st: Any, t: Any, ts: Any, w_m: Any, v_m: Any,  # pragma: no cover
                        lam_m: Any, torque: Any, oracle: Any) -> float:
            return float(oracle)
        return oracle_only

    def estimated(est: Any, st: Any, t: Any, ts: Any, w_m: Any, v_m: Any,  # pragma: no cover
                  lam_m: Any, torque: Any, oracle: Any) -> float:
        if est.on:
            return float(estimate_reference(est, st, t, ts, w_m, v_m, lam_m, torque))
        return float(oracle)
    return estimated


@jit_inline
def estimate_reference(est: EstimatorKernel, st: Array, t: float, ts: float, w_m: float,
                       v_m: float, lam_m: float, torque: float) -> float:
    """One estimator step at time ``t``; returns the reference slip for the controller."""
    if st[_E.STARTED] < 0.5:
        st[_E.PREV_W] = w_m
        st[_E.DW] = 0.0
        st[_E.TQ] = est.gain * torque
        for i in range(9):
            st[_E.P00 + i] = 0.0
        st[_E.P00] = st[_E.P11] = st[_E.P22] = 1000.0
        st[_E.TH0] = st[_E.TH1] = st[_E.TH2] = 0.0
        st[_E.PEAK] = est.initial_peak
        st[_E.MU] = 0.0
        st[_E.LAM_F] = lam_m
        st[_E.M_MU] = st[_E.TQ] / (est.r * est.fz)
        st[_E.M_LAM] = lam_m
        st[_E.M_DW] = 0.0
        for i in range(6):
            st[_E.C11 + i] = 0.0
        st[_E.STARTED] = 1.0
    a = ts / (est.tau_filter + ts)
    dw = (w_m - st[_E.PREV_W]) / ts
    st[_E.PREV_W] = w_m
    st[_E.DW] += a * (dw - st[_E.DW])
    st[_E.TQ] += a * (est.gain * torque - st[_E.TQ])
    mu = (est.J * st[_E.DW] + st[_E.TQ] + est.d * max(w_m, 0.0)) / (est.r * est.fz)
    st[_E.MU] = mu
    if est.slope_method:
        return _slope_step(est, st, t, ts, lam_m, v_m, mu, a)
    target = st[_E.PEAK]
    if v_m > est.v_min and 0.005 < lam_m < 0.95:
        # RLS with forgetting on phi = (1, λ, λ²)
        f0, f1, f2 = 1.0, lam_m, lam_m * lam_m
        p00, p01, p02 = st[_E.P00], st[_E.P01], st[_E.P02]
        p10, p11, p12 = st[_E.P10], st[_E.P11], st[_E.P12]
        p20, p21, p22 = st[_E.P20], st[_E.P21], st[_E.P22]
        q0 = p00 * f0 + p01 * f1 + p02 * f2
        q1 = p10 * f0 + p11 * f1 + p12 * f2
        q2 = p20 * f0 + p21 * f1 + p22 * f2
        lf = est.forgetting
        den = lf + f0 * q0 + f1 * q1 + f2 * q2
        k0, k1, k2 = q0 / den, q1 / den, q2 / den
        err = mu - (st[_E.TH0] * f0 + st[_E.TH1] * f1 + st[_E.TH2] * f2)
        st[_E.TH0] += k0 * err
        st[_E.TH1] += k1 * err
        st[_E.TH2] += k2 * err
        # P = (P - k q^T) / lf  (q = P phi, P symmetric)
        st[_E.P00] = (p00 - k0 * q0) / lf
        st[_E.P01] = (p01 - k0 * q1) / lf
        st[_E.P02] = (p02 - k0 * q2) / lf
        st[_E.P10] = (p10 - k1 * q0) / lf
        st[_E.P11] = (p11 - k1 * q1) / lf
        st[_E.P12] = (p12 - k1 * q2) / lf
        st[_E.P20] = (p20 - k2 * q0) / lf
        st[_E.P21] = (p21 - k2 * q1) / lf
        st[_E.P22] = (p22 - k2 * q2) / lf
        th1, th2 = st[_E.TH1], st[_E.TH2]
        if th2 < 0.0:
            vertex = -th1 / (2.0 * th2)
            target = vertex if est.slip_min <= vertex <= est.slip_max else st[_E.PEAK]
            if vertex > est.slip_max:
                target = est.slip_max
        else:  # no peak in the data yet: look for it at larger slip
            target = st[_E.PEAK] + est.explore * ts * (1.0 + est.tau_ref / ts)
        target = min(max(target, est.slip_min), est.slip_max)
    st[_E.PEAK] += ts / (est.tau_ref + ts) * (target - st[_E.PEAK])
    peak = st[_E.PEAK]
    return float(peak + est.dither * math.sin(2.0 * math.pi * est.dither_hz * t))


@jit_inline
def _slope_step(est: EstimatorKernel, st: Array, t: float, ts: float, lam_m: float,
                v_m: float, mu: float, a: float) -> float:
    """The slope method: climb dμ/dλ measured by a two-regressor running covariance.

    μ̂ is regressed on the (equally low-passed) slip and on the filtered wheel acceleration,
    both high-passed: the second regressor takes up the torque-gain error's J ω̇ / (r F̂z)
    term, which is in quadrature with the slip before the filter and partly in phase after
    it, and would otherwise bias the slope by tens of per cent of μ.
    """
    st[_E.LAM_F] += a * (lam_m - st[_E.LAM_F])
    b = ts / (est.tau_slope + ts)
    y = mu - st[_E.M_MU]
    x1 = st[_E.LAM_F] - st[_E.M_LAM]
    x2 = (st[_E.DW] - st[_E.M_DW]) * est.J / (est.r * est.fz)
    st[_E.M_MU] += b * y
    st[_E.M_LAM] += b * x1
    st[_E.M_DW] += b * (st[_E.DW] - st[_E.M_DW])
    st[_E.C11] += b * (x1 * x1 - st[_E.C11])
    st[_E.C12] += b * (x1 * x2 - st[_E.C12])
    st[_E.C22] += b * (x2 * x2 - st[_E.C22])
    st[_E.C1Y] += b * (x1 * y - st[_E.C1Y])
    st[_E.C2Y] += b * (x2 * y - st[_E.C2Y])
    det = st[_E.C11] * st[_E.C22] - st[_E.C12] * st[_E.C12]
    enough = st[_E.C11] > 0.125 * (0.25 * est.dither) ** 2
    if v_m > est.v_min and 0.005 < lam_m < 0.95 and enough and det > 1e-18:
        slope = (st[_E.C22] * st[_E.C1Y] - st[_E.C12] * st[_E.C2Y]) / det
        st[_E.SLOPE] = slope
        rel = slope / max(abs(st[_E.M_MU]), 0.02)
        rel = min(max(rel, -2.0), 2.0)
        st[_E.PEAK] = min(max(st[_E.PEAK] + ts * est.climb * rel, est.slip_min),
                          est.slip_max)
    peak = st[_E.PEAK]
    return float(peak + est.dither * math.sin(2.0 * math.pi * est.dither_hz * t))


class IdealisedRun(NamedTuple):
    """What :func:`idealised_loop` returns: λ̂* per sample and when it settled."""

    peak_slip_hat: Array
    true_peak: float
    settle: float  # first time after which λ̂* stays within ``tol`` of λ* (inf: never)


def idealised_loop(curve: FrictionCurve, estimator: PeakEstimator, seconds: float = 2.0,
                   slip0: float = 0.1, lag: float = 0.01, tol: float = 0.03, v: float = 20.0,
                   J: float = 1.2, r: float = 0.31, fz: float = 4414.5,
                   ts: float = 5e-4) -> IdealisedRun:
    """The estimator alone on one friction curve, from a constant slip ``slip0``.

    The slip follows the estimator's reference through a first-order lag ``lag``, the car
    speed is held at ``v``, and the brake torque balances the road's exactly (what the
    estimator sees of it is still off by its ``torque_gain_error``); no noise.  This
    separates what the estimator can find from what a closed loop lets it see.
    """
    est = estimator.kernel(J, r, 0.0, fz, True)
    st, lam = new_state(), slip0
    if not seconds >= ts:
        raise ConfigError(f"seconds = {seconds!r}: must be at least one sample ({ts} s)")
    n = round(seconds / ts)
    out = np.empty(n)
    w_prev = v * (1.0 - lam) / r
    for k in range(n):
        w = v * (1.0 - lam) / r
        torque = r * float(curve.mu(lam)) * fz - J * (w - w_prev) / ts
        w_prev = w
        ref = estimate_reference(est, st, k * ts, ts, w, v, lam, torque)
        lam += ts / lag * (ref - lam)
        out[k] = st[_E.PEAK]
    true = curve.peak[0]
    bad = np.nonzero(np.abs(out - true) >= tol)[0]
    settle = 0.0 if bad.size == 0 else (math.inf if bad[-1] == n - 1 else (bad[-1] + 1) * ts)
    return IdealisedRun(out, true, settle)

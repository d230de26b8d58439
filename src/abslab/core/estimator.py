"""An online estimator of the road's peak slip λ* (and μ), from what an ABS ECU really has.

No production ABS is told the road's peak slip.  With ``sensors.reference = "estimated"`` the
controller's reference comes from this estimator instead of the road (the oracle), and the
estimator is never told the surface.  Its inputs are the *measured* wheel speed and slip
(through the sensor model: tone wheel, noise, delay, speed estimate) and the brake torque
known only through a gain with an error (``torque_gain_error``, default +15 %: pad friction
is known to some tens of per cent).

Friction from the wheel's dynamics, for every method: μ̂ = (J ω̇ + T̂ + d ω) / (r F̂z), with
ω̇ from the measured wheel speed and T̂ = (1 + gain error) T, both through the same
first-order low-pass (``tau_filter``), and F̂z the plant's nominal load.

``method = "probe"`` (the default since issue 19; :func:`_probe_step`): perturb and observe,
the discrete form of extremum-seeking ABS (Zhang and Ordóñez 2007). Each cycle of
``probe_period`` (0.25 s) holds the reference at λ̂* (1 − 0.15) and then λ̂* (1 + 0.15);
over the settled end of each half it averages μ̂ and the slip, and steps λ̂* by exp(1.5 e),
e the curve's elasticity (Δμ/μ̄)/(Δλ/λ̄) between the two probes (clipped to ±1): positive
below the peak, negative above it, zero at it, and unchanged by a scale error of μ̂. A curve
still rising at ``probe_cap`` (0.35) has no interior peak within reach: the reference is
then ``no_peak_slip`` (0.12), not the clamp, and stays there until a probe around it finds
the curve falling (a peak below it, after a change of road). In the idealised loop below
(from λ = 0.1, no noise, torque gain 15 % off) it is within 0.03 of λ* 0.5 s in on 9 of the
12 named curves with λ* ≤ 0.3 (tested); it misses peaked ice (λ* = 0.022: the tail past the
peak is nearly flat, so the elasticity there is −0.04 and the wheel-acceleration term of the
torque-gain error outweighs it), Burckhardt snow (0.094 for 0.060) and the rig's flat-topped
curve (its upper probe passes the cap: no_peak_slip, 0.12 for 0.187). The settled share of
each half (``probe_settle`` 0.75) is long because μ̂ carries −g J ω̇ / (r F̂z) of the gain
error g while the slip steps: after 40 % of a half the residue lifted λ̂* on ice towards
0.2.

``method = "rls"`` (the default before; recursive least squares with forgetting on a local
friction model, after Kiencke and Nielsen, *Automotive Control Systems*):

1. μ̂ as above.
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
and delay its stopping distances are worse than rls's (PID: +1.6 to +24 % against the
oracle, ice worst).

Recorded per sample: ``mu_hat`` (μ̂) and ``peak_slip_hat`` (λ̂*).

What they achieve, measured by ``scripts/estimator_eval.py`` (docs/estimator_eval.md, the
paper's surfaces, hydraulic brake, realistic sensing) and ``scripts/production_eval.py``
(docs/production-results.md, both sets, the valves, production sensing): rls keeps most
stopping distances within 3 % of the oracle's on the paper's flat-topped curves (51 of 60
cells) but loses up to 75 % on the realistic set's sharp low peaks (PID on sharp ice); probe
costs 2-24 % on the flat-topped curves (23 of 60 cells within the target) and loses at most
a few per cent on the sharp ones (PID on sharp ice −4 %), which is why it is the default.
rls's ``tau_filter``, ``explore`` and ``tau_ref`` come from a small sweep on the standard
tests with PID; probe's period, depth, settle share, gain and cap from a handful of runs of
its idealised loop and of PID on ten stops of both sets (so neither set of numbers is
independent of its choice); the held-out roads of the production comparison were used by
neither.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numba.extending import overload
from numpy.typing import NDArray
from pydantic import Field, model_validator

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
    "lam_f", "m_mu", "m_lam", "m_dw", "c11", "c12", "c22", "c1y", "c2y", "slope",
    # the probe method: time in the cycle, and per half (low, high) the sums of μ̂ and the
    # slip over its settled part and their count
    "probe_t", "probe_mu_lo", "probe_lam_lo", "probe_n_lo", "probe_mu_hi", "probe_lam_hi",
    "probe_n_hi", "probe_no_peak",
    # the channel's nominal load over the estimator's Fz (a car's wheels carry their own)
    "load"))
_E = EstimatorSlot


#: The fields only some methods use, and which (the others are every method's).
METHOD_FIELDS: dict[str, tuple[str, ...]] = {
    "forgetting": ("rls",), "explore": ("rls",), "tau_ref": ("rls",),
    "dither": ("rls", "slope"), "dither_hz": ("rls", "slope"),
    "tau_slope": ("slope",), "climb": ("slope",),
    **{f: ("probe",) for f in ("probe_period", "probe_depth", "probe_settle", "probe_gain",
                               "probe_cap", "no_peak_slip")},
}


class PeakEstimator(ParamModel):
    """Parameters of the peak-slip estimator (see the module docstring)."""

    error_prefix: ClassVar[str] = "sensors.estimator"
    method: Literal["probe", "rls", "slope"] = Field(
        "probe", description="probe (default): step towards the peak by the curve's elasticity "
                             "between two probe slips; rls: vertex of a local parabola; "
                             "slope: climb the measured slope")
    torque_gain_error: float = Field(0.15, ge=-0.5, le=0.5,
                                     description="relative error of the ECU's torque gain")
    forgetting: float = Field(0.998, gt=0.9, le=1.0, description="RLS forgetting per sample")
    tau_filter: float = Field(0.03, gt=0, le=0.1,
                              description="low-pass of the wheel deceleration and torque [s]")
    initial_peak: float = Field(0.1, gt=0, lt=1, description="λ̂* before any data")
    slip_min: float | None = Field(
        None, gt=0, lt=1, description="smallest λ̂*; None: 0.01 for the probe method, 0.04 "
                                      "for rls and slope (which must not follow their own "
                                      "noise to zero)")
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
    probe_period: float = Field(0.25, gt=0, le=5,
                                description="probe method: period of the probe cycle [s]")
    probe_depth: float = Field(0.15, gt=0, lt=1,
                               description="probe method: the probes at λ̂* (1 ± depth) [-]")
    probe_settle: float = Field(0.75, ge=0, lt=1,
                                description="probe method: share of each half left to settle")
    probe_gain: float = Field(1.5, gt=0, le=5,
                              description="probe method: log-step of λ̂* per unit elasticity")
    probe_cap: float = Field(0.35, gt=0, lt=1,
                             description="probe method: a curve still rising at this slip has "
                                         "no interior peak here [-]")
    no_peak_slip: float = Field(0.12, gt=0, lt=1,
                                description="probe method: the reference on a curve without "
                                            "an interior peak [-]")

    @model_validator(mode="after")
    def _fields_the_method_uses(self) -> PeakEstimator:
        """Refuse what the method would ignore (issue 33: accepted without a word).

        A field of another method given a value other than its default (a saved scenario
        lists every field, at its default), and a ``slip_min`` at or above ``slip_max`` (the
        clamp of λ̂* would then pin it to ``slip_max``).
        """
        for field in sorted(self.model_fields_set):
            users = METHOD_FIELDS.get(field)
            default = type(self).model_fields[field].default
            if users is not None and self.method not in users and getattr(self, field) != default:
                raise ValueError(
                    f"{field} = {getattr(self, field)!r}: used by the "
                    f"{' and '.join(users)} method{'s' if len(users) > 1 else ''} only; this "
                    f"estimator's method is {self.method!r} (leave it out, or set method)")
        if self.lower >= self.slip_max:
            raise ValueError(f"slip_min = {self.lower:g}: must be below slip_max = "
                             f"{self.slip_max:g}")
        return self

    @property
    def lower(self) -> float:
        """The smallest λ̂*: ``slip_min``, or the method's default when it is None."""
        if self.slip_min is not None:
            return float(self.slip_min)
        return 0.01 if self.method == "probe" else 0.04

    def kernel(self, J: float, r: float, d: float, fz: float, on: bool) -> EstimatorKernel:
        """The estimator for the compiled core, with the plant's nominal J, r, d and load."""
        return kernel_struct(EstimatorKernel, self, omit=("method", "torque_gain_error"),
                             slip_min=self.lower,
                             on=on, gain=1.0 + self.torque_gain_error, J=J, r=r, d=d, fz=fz,
                             slope_method=self.method == "slope",
                             probe_method=self.method == "probe")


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
    probe_method: bool
    probe_period: float
    probe_depth: float
    probe_settle: float
    probe_gain: float
    probe_cap: float
    no_peak_slip: float


class NoEstimator(NamedTuple):
    """The oracle reference (the road's peak): no estimator is compiled into the loop.

    The loop is specialised by the estimator's type (:func:`reference_slip`), so a run with the
    oracle reference compiles none of the estimator's code, which shortens a cold start.
    """

    on: bool


def new_state() -> Array:
    """A fresh estimator state (the channel's load at the estimator's own Fz)."""
    st = np.zeros(len(EstimatorSlot))
    st[_E.LOAD] = 1.0
    return st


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
        st[_E.M_MU] = st[_E.TQ] / (est.r * est.fz * st[_E.LOAD])
        st[_E.M_LAM] = lam_m
        st[_E.M_DW] = 0.0
        for i in range(6):
            st[_E.C11 + i] = 0.0
        for i in range(8):
            st[_E.PROBE_T + i] = 0.0
        st[_E.STARTED] = 1.0
    a = ts / (est.tau_filter + ts)
    dw = (w_m - st[_E.PREV_W]) / ts
    st[_E.PREV_W] = w_m
    st[_E.DW] += a * (dw - st[_E.DW])
    st[_E.TQ] += a * (est.gain * torque - st[_E.TQ])
    mu = ((est.J * st[_E.DW] + st[_E.TQ] + est.d * max(w_m, 0.0))
          / (est.r * est.fz * st[_E.LOAD]))
    st[_E.MU] = mu
    if est.slope_method:
        return _slope_step(est, st, t, ts, lam_m, v_m, mu, a)
    if est.probe_method:
        return _probe_step(est, st, ts, lam_m, v_m, mu, a)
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
    x2 = (st[_E.DW] - st[_E.M_DW]) * est.J / (est.r * est.fz * st[_E.LOAD])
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


@jit_inline
def _probe_step(est: EstimatorKernel, st: Array, ts: float, lam_m: float, v_m: float,
                mu: float, a: float) -> float:
    """The probe method: perturb and observe, the peak found by its sign of slope.

    Each cycle of ``probe_period`` holds the reference at λ̂* (1 − depth) for its first half
    and λ̂* (1 + depth) for its second.  Over the settled part of each half (after
    ``probe_settle`` of it) the estimator averages μ̂ and the slip (low-passed as μ̂ is), and
    at the cycle's end steps λ̂* by exp(gain · e), e = (Δμ/μ̄) / (Δλ/λ̄) clipped to ±1: the
    curve's elasticity between the two probes, zero at the peak, positive below it, negative
    above.  A scale error of μ̂ (the torque gain's) leaves e unchanged.  The excitation is
    the probes, not the braking transient; on a curve still rising at ``probe_cap`` the curve
    has no interior peak within reach and the reference is ``no_peak_slip``, a documented
    safe value, not the clamp.
    """
    st[_E.LAM_F] += a * (lam_m - st[_E.LAM_F])
    period = est.probe_period
    half = 0.5 * period
    tc = st[_E.PROBE_T]
    hi = tc >= half
    settled = (tc - (half if hi else 0.0)) >= est.probe_settle * half
    if settled and v_m > est.v_min and 0.005 < lam_m < 0.95:
        if hi:
            st[_E.PROBE_MU_HI] += mu
            st[_E.PROBE_LAM_HI] += st[_E.LAM_F]
            st[_E.PROBE_N_HI] += 1.0
        else:
            st[_E.PROBE_MU_LO] += mu
            st[_E.PROBE_LAM_LO] += st[_E.LAM_F]
            st[_E.PROBE_N_LO] += 1.0
    tc += ts
    if tc >= period - 1e-12:  # the cycle's end: step towards the peak
        n_lo, n_hi = st[_E.PROBE_N_LO], st[_E.PROBE_N_HI]
        if n_lo > 0.0 and n_hi > 0.0:
            mu_lo, mu_hi = st[_E.PROBE_MU_LO] / n_lo, st[_E.PROBE_MU_HI] / n_hi
            l_lo, l_hi = st[_E.PROBE_LAM_LO] / n_lo, st[_E.PROBE_LAM_HI] / n_hi
            mu_bar, l_bar = 0.5 * (mu_lo + mu_hi), 0.5 * (l_lo + l_hi)
            if l_hi - l_lo > 1e-4 and mu_bar > 1e-3:
                e = ((mu_hi - mu_lo) / mu_bar) / ((l_hi - l_lo) / l_bar)
                e = min(max(e, -1.0), 1.0)
                peak = st[_E.PEAK] * math.exp(est.probe_gain * e)
                if e > 0.0 and (st[_E.PROBE_NO_PEAK] > 0.5 or peak > est.probe_cap):
                    # still rising past the cap: no interior peak; held until a probe at
                    # the safe reference finds the curve falling (a peak below it)
                    st[_E.PROBE_NO_PEAK] = 1.0
                    peak = est.no_peak_slip
                elif e <= 0.0:
                    st[_E.PROBE_NO_PEAK] = 0.0
                st[_E.PEAK] = min(max(peak, est.slip_min), est.slip_max)
        for i in range(1, 7):
            st[_E.PROBE_T + i] = 0.0
        tc = 0.0
    st[_E.PROBE_T] = tc
    sign = 1.0 if tc >= half else -1.0
    return float(st[_E.PEAK] * (1.0 + sign * est.probe_depth))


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
    try:
        true = float(curve.peak[0])
    except ValueError:  # no interior peak: nothing to settle on
        return IdealisedRun(out, math.nan, math.nan)
    bad = np.nonzero(np.abs(out - true) >= tol)[0]
    settle = 0.0 if bad.size == 0 else (math.inf if bad[-1] == n - 1 else (bad[-1] + 1) * ts)
    return IdealisedRun(out, true, settle)

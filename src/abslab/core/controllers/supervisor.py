"""The production layers around a slip controller: what makes the paper's scheme buildable.

The paper's PD + neuro-fuzzy scheme (and PID alone) commands a brake torque every 0.5 ms from
the true slip.  A car's ECU runs it every 5 ms on a tone wheel's noisy speeds, through valves
that take milliseconds, and must never lock a wheel.  ``controller.production`` (the presets
``pid_production`` and ``neurofuzzy_production``) wraps the scheme in the layers production
ABS has; the paper's law stays at its core, untouched: every layer acts on what goes into the
law or on what comes out of it.

1. **Filtered slip** (``slip_filter_hz``): the slip error the law sees is that of the
   measured slip through a critically damped second-order low-pass
   (:func:`~abslab.core.controllers.base.filter_step`), since the backward difference
   of the raw slip (tone-wheel staircase, noise) makes ė hundreds per second.  Its cost is
   its lag, about 1/(π f): at 25 Hz (13 ms) the paper's scheme (α = 10) stopped 1.77× the
   ideal on sharp ice against 1.31× bare, so the default is 100 Hz (3 ms, under the 5 ms
   ECU period), which takes the tone wheel's staircase and leaves the loop's bandwidth
   alone.
2. **Wheel acceleration** a_w = r ω̇ from the same filter on the wheel speed (``filter_hz``),
   the rule-based cycle's signal, for the supervisor.
3. **Lock supervisor** (the rule-based cycle's dive detection as a safety layer): when the
   wheel dives (a_w < −``lock_decel``) with the slip ``lock_margin`` past the reference, or
   the slip passes ``lock_slip`` whatever a_w says, it takes over.  Its pressure target falls
   from the last command at ``dump_rate`` × the command range per second (the valve driver
   dumps to follow it) until the wheel re-accelerates (a_w > ``release_accel``) or the slip
   is back below the reference; then it hands back with the integrator set so that the law
   resumes at the supervisor's last target, the pressure at which the wheel recovered (what
   this road carries: on a jump to ice it is ice's, not the asphalt's the law had reached).
   While it holds the brake the integrator and the network's learning are frozen: the
   command is not theirs, and learning from it would teach the network the supervisor's
   dump.  It also bounds the reference the law is given at ``lock_slip − lock_margin``: a
   reference nearer the lock than that cannot be tracked at a 5 ms period without a dive
   each time (with 0.6 on peaked ice the bare law locked the wheel for 1.4-2.5 s).
4. **μ-jump detector.**  *Up* (a higher-grip road): a slip error above ``jump_margin`` for
   ``jump_time`` means the torque is far below what the road carries; the integrator then
   ramps the command at ``jump_rate`` × the command range per second while it lasts (a
   low-gain integral alone takes about 0.3 s to climb from ice's torque to asphalt's).  The
   same rule gives the first build of a stop its pace.  Off by default (``jump_rate = 0``):
   with the quarter car's gains (k_out 3,000) the law's own step is as fast, and at 0.5 the
   ramp cost the paper's scheme about 1 % on the standard tests (docs/production.md); the tuned
   presets, with lower gains, ramp at 3.3-3.9.  *Down* (a lower-grip road): the
   dive it causes is the supervisor's, whose hand-back resets the law's operating point to
   the new road's.  ``ref_cap`` > 0 also caps the reference, after a dive, at that share of
   the slip at which the dive began, relaxing at ``ref_recover`` per second (relative); it
   is off by default, since with the estimated reference the cap starves the estimator's
   probes (it is told a reference the controller does not follow) and λ̂* collapses: with
   it on at 0.85, PID's 100 km/h dry-asphalt stop ran at 0.05-0.1 slip instead of 0.2-0.35
   and took 54 m instead of 42 m.  The estimator's own λ̂* is not reset: it is the
   sensing layer's, and its probe finds a new road's peak within a period or two
   (:mod:`abslab.core.estimator`).
5. **Pressure-target output with a valve schedule**: the command is a brake torque, i.e. a
   caliper-pressure target u / k_T, that the ECU's valve driver (``actuator_params.command
   = "torque"`` on the valve modulator, :mod:`abslab.core.plants.valves`) meets with one
   build or dump pulse per control period, timed within it, from its own pressure estimate,
   and holds within its dead band.  That layer is the valve modulator's, not this module's.

Below ``v_off`` (the measured vehicle speed, 4 m/s) the supervisor and the μ-jump detector
are off and the bare scheme acts, as production ABS lets the wheel lock near standstill.  It
is 1 m/s under the speed where the lock criteria stop counting (5 m/s), a margin for the
reference speed's error; and above where the tyre's
relaxation lag σ/v passes 40 ms: at 3.4 m/s (with ``v_off`` at 2) a dump on dry asphalt let
the lagged tyre force spin the wheel past the car's speed and back within 15 ms, which the
plant's plausibility check stopped as implausible.

Every rule and number here is abslab's own, within what the rule-based cycle's sources
describe (Bosch Automotive Handbook; Burckhardt 1993): the thresholds are the rule-based
cycle's −a and +a, the margins a few per cent of slip.  What each layer costs or saves is
measured in docs/production.md.

Signals (``ctrl.<name>``, after the scheme's own): ``slip_filtered``, ``wheel_accel``,
``slip_ref_used`` (the reference after the bound and the cap), ``supervisor`` (0: the law
acts, 1: the supervisor dumps, 2: the μ-jump-up ramp), ``interventions`` (dives caught so
far).
"""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from abslab.core._jit import jit_inline
from abslab.core.controllers.base import filter_step
from abslab.core.kinds import slots
from abslab.core.params import ParamModel, kernel_struct
from abslab.errors import ConfigError

#: The supervisor's state: the filtered slip and its derivative, the filtered wheel speed and
#: its derivative, the mode, the command of the last step, the slip where the wheel began to
#: dive, the reference cap, how long the μ-jump-up condition has held, the interventions.
SupervisorSlot = slots("SupervisorSlot", ("lam_f", "dlam_f", "w_f", "dw_f", "mode", "u_prev",
                                          "lam_onset", "cap", "jump_t", "count",
                                          "started"))
#: The supervisor's recorded signals, in order.
SUPERVISOR_SIGNALS = ("slip_filtered", "wheel_accel", "slip_ref_used", "supervisor",
                      "interventions")
SupervisorSignal = slots("SupervisorSignal", SUPERVISOR_SIGNALS)
#: The ``supervisor`` signal's values.
LAW, DUMPING, JUMP_RAMP = 0.0, 1.0, 2.0
#: A cap at or above this is off (no slip reference reaches it).
NO_CAP = 1.0
#: What :func:`holding` says: the law acts, the supervisor holds the brake, or it has just
#: handed back (the law resumes at :func:`handed_back`).
ACTS, HOLDS, HANDS_BACK = 0, 1, 2


class SupervisorConfig(ParamModel):
    """``controller.production``: the layers that make a slip controller buildable."""

    error_prefix: ClassVar[str] = "controller.production"
    slip_filter_hz: float = Field(100.0, gt=0, le=500,
                                  description="filter of the measured slip [Hz]")
    filter_hz: float = Field(20.0, gt=0, le=500,
                             description="filter of the wheel speed, for a_w [Hz]")
    lock_decel: float = Field(25.0, gt=0, le=500,
                              description="a dive: wheel deceleration beyond this [m/s^2]")
    lock_margin: float = Field(0.15, ge=0, lt=1,
                               description="a dive: with the slip this far past the "
                                           "reference [-]")
    lock_slip: float = Field(0.4, gt=0, lt=1,
                             description="slip at which the supervisor dumps whatever the "
                                         "wheel's acceleration [-]")
    release_accel: float = Field(4.0, gt=0, le=500,
                                 description="the dump ends when the wheel re-accelerates "
                                             "past this [m/s^2]")
    dump_rate: float = Field(30.0, gt=0, le=1000,
                             description="while the supervisor dumps, its pressure target "
                                         "falls at this share of the command range per "
                                         "second [1/s]")
    ref_cap: float = Field(0.0, ge=0, le=1,
                           description="after a dive the reference is at most this share of "
                                       "the slip where the dive began [-]; 0: no cap")
    ref_recover: float = Field(1.0, ge=0, le=100,
                               description="relative rate at which the reference cap "
                                           "relaxes [1/s]")
    jump_margin: float = Field(0.05, gt=0, lt=1,
                               description="a μ jump up: slip error above this [-]")
    jump_time: float = Field(0.04, ge=0, le=1,
                             description="a μ jump up: for this long [s]")
    jump_rate: float = Field(0.0, ge=0, le=100,
                             description="a μ jump up: the command ramps at this share of "
                                         "the command range per second [1/s]; 0: no ramp")
    v_off: float = Field(4.0, ge=0, le=30,
                         description="vehicle speed below which the layers are off [m/s]")
    radius: float | None = Field(None, gt=0, le=2,
                                 description="wheel radius [m]; None: the plant's")

    @model_validator(mode="after")
    def _margins(self) -> SupervisorConfig:
        if self.lock_margin >= self.lock_slip:
            raise ConfigError(f"controller.production.lock_margin = {self.lock_margin}: must "
                              f"be below lock_slip = {self.lock_slip}")
        return self


#: The layers' fields ``abslab tune`` searches for a preset that has them: field ->
#: (low, high, log scale).
TUNING: dict[str, tuple[float, float, bool]] = {
    "lock_margin": (0.05, 0.3, False), "dump_rate": (5.0, 100.0, True),
    "jump_rate": (0.05, 5.0, True), "slip_filter_hz": (20.0, 300.0, True),
}


class SupervisorKernel(NamedTuple):
    """The compiled layers (:class:`SupervisorConfig`'s fields of the same names).

    ``on`` says whether they are there at all; ``slip_wn`` and ``wheel_wn`` are the filters'
    angular frequencies; ``signals_at`` is the column of the first supervisor signal.
    """

    on: bool
    slip_wn: float
    wheel_wn: float
    lock_decel: float
    lock_margin: float
    lock_slip: float
    release_accel: float
    dump_rate: float
    ref_cap: float
    ref_recover: float
    jump_margin: float
    jump_time: float
    jump_rate: float
    v_off: float
    radius: float
    signals_at: int


def supervisor_kernel(cfg: SupervisorConfig | None, *, radius: float,
                      signals_at: int) -> SupervisorKernel:
    """The compiled layers of ``cfg`` (``None``: off) for a wheel of ``radius`` [m]."""
    on = cfg is not None
    c = cfg if cfg is not None else SupervisorConfig()
    return kernel_struct(SupervisorKernel, c, omit=("slip_filter_hz", "filter_hz"), on=on,
                         slip_wn=2.0 * math.pi * c.slip_filter_hz,
                         wheel_wn=2.0 * math.pi * c.filter_hz,
                         radius=float(c.radius if c.radius is not None else radius),
                         signals_at=signals_at)


def supervisor_state() -> NDArray[np.float64]:
    """A fresh state vector (:data:`SupervisorSlot`)."""
    st = np.zeros(len(SupervisorSlot))
    st[SupervisorSlot.CAP] = NO_CAP
    return st


_S = SupervisorSlot


@jit_inline
def sense(sup: SupervisorKernel, st: NDArray[np.float64], slip: float, wheel_speed: float,
          slip_ref: float, ts: float) -> tuple[float, float, float]:
    """Filter the measurements; returns (slip for the law, a_w [m/s²], reference for the law).

    Off, the measured slip and the given reference, and a_w = 0.
    """
    if not sup.on:
        return slip, 0.0, slip_ref
    if st[_S.STARTED] < 0.5:
        st[_S.LAM_F], st[_S.W_F], st[_S.STARTED] = slip, wheel_speed, 1.0
    st[_S.LAM_F], st[_S.DLAM_F] = filter_step(st[_S.LAM_F], st[_S.DLAM_F], slip, sup.slip_wn,
                                              ts)
    st[_S.W_F], st[_S.DW_F] = filter_step(st[_S.W_F], st[_S.DW_F], wheel_speed, sup.wheel_wn,
                                          ts)
    a_w = sup.radius * st[_S.DW_F]
    if st[_S.CAP] < NO_CAP:
        st[_S.CAP] = st[_S.CAP] * (1.0 + sup.ref_recover * ts)
        if st[_S.CAP] >= slip_ref:
            st[_S.CAP] = NO_CAP
    if a_w >= -sup.lock_decel:
        st[_S.LAM_ONSET] = st[_S.LAM_F]
    return st[_S.LAM_F], a_w, min(slip_ref, st[_S.CAP], sup.lock_slip - sup.lock_margin)


@jit_inline
def holding(sup: SupervisorKernel, st: NDArray[np.float64], lam: float, a_w: float,
            ref: float, speed: float) -> int:
    """:data:`ACTS`, :data:`HOLDS` (the supervisor dumps this step) or :data:`HANDS_BACK`."""
    if not sup.on:
        return ACTS
    if speed < sup.v_off:
        if st[_S.MODE] == DUMPING:
            st[_S.MODE] = LAW
            return HANDS_BACK
        return ACTS
    if st[_S.MODE] == DUMPING:
        if a_w > sup.release_accel or lam < ref:
            st[_S.MODE] = LAW
            st[_S.JUMP_T] = 0.0
            return HANDS_BACK
        return HOLDS
    if (a_w < -sup.lock_decel and lam > ref + sup.lock_margin) or lam > sup.lock_slip:
        st[_S.MODE] = DUMPING
        st[_S.COUNT] += 1.0
        if sup.ref_cap > 0.0:
            st[_S.CAP] = min(st[_S.CAP], max(sup.ref_cap * st[_S.LAM_ONSET], 1e-3))
        return HOLDS
    return ACTS


@jit_inline
def dump_target(sup: SupervisorKernel, st: NDArray[np.float64], u_min: float, span: float,
                ts: float) -> float:
    """The supervisor's command while it holds: the last one, less ``dump_rate`` of the range.

    On a command range without a finite span it is ``u_min`` at once.
    """
    if not math.isfinite(span):
        return u_min
    return max(u_min, float(st[_S.U_PREV]) - sup.dump_rate * span * ts)


@jit_inline
def handed_back(st: NDArray[np.float64]) -> float:
    """The command the law resumes at after a dump: the supervisor's last.

    That is the pressure target at which the wheel recovered: what this road carries.
    """
    return float(st[_S.U_PREV])


@jit_inline
def jump_ramp(sup: SupervisorKernel, st: NDArray[np.float64], e: float, speed: float,
              span: float, ts: float) -> float:
    """The μ-jump-up ramp's command increment this step (0 when it is not on)."""
    if not sup.on or speed < sup.v_off or not math.isfinite(span):
        return 0.0
    if e > sup.jump_margin:
        st[_S.JUMP_T] += ts
    else:
        st[_S.JUMP_T] = 0.0
    if st[_S.JUMP_T] > sup.jump_time:
        st[_S.MODE] = JUMP_RAMP
        return sup.jump_rate * span * ts
    st[_S.MODE] = LAW
    return 0.0


@jit_inline
def record(sup: SupervisorKernel, st: NDArray[np.float64], u: float, a_w: float, ref: float,
           sig: NDArray[np.float64], row: int) -> None:
    """Remember the command; write the supervisor's signals to ``sig[row]``."""
    if not sup.on:
        return
    st[_S.U_PREV] = u
    at = sup.signals_at
    sig[row, at + SupervisorSignal.SLIP_FILTERED] = st[_S.LAM_F]
    sig[row, at + SupervisorSignal.WHEEL_ACCEL] = a_w
    sig[row, at + SupervisorSignal.SLIP_REF_USED] = ref
    sig[row, at + SupervisorSignal.SUPERVISOR] = st[_S.MODE]
    sig[row, at + SupervisorSignal.INTERVENTIONS] = st[_S.COUNT]

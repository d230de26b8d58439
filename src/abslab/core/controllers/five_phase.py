"""A five-phase ABS on wheel-acceleration thresholds only, in the class Pasillas-Lépine analysed.

W. Pasillas-Lépine ("Hybrid modeling and limit cycle analysis for a class of five-phase
anti-lock brake algorithms", Vehicle System Dynamics 44, 2006) studies ABS cycles of five
phases (release, hold, fast re-apply, hold, slow re-apply) switched by thresholds on the
*wheel acceleration offset* x2 = r ω' − v', the wheel's circumferential acceleration minus
the vehicle's, and not on the slip; Gerard, Pasillas-Lépine, de Vries and Verhaegen ("Adaptation
of hybrid five-phase ABS algorithms for experimental validation", IFAC AAC 2010) ran such a
cycle on a tyre-in-the-loop rig.  The published phase table and thresholds could not be
consulted where this was written: this controller keeps the class's defining traits (five
phases in that order, switched on x2 alone, no slip threshold, no peak slip, no μ) and its
thresholds, timings and re-apply rule are abslab's own, tuned by hand on the standard tests
(docs/production.md says which).  It is *not* a transcription of the paper's algorithm.

Phases (the ``phase`` signal), with the valve command (+1 build, 0 hold, −1 dump):

0. **initial build** (+1): at x2 < −ε → 1 (the wheel decelerates faster than the car: it is
   past the friction peak);
1. **release** (−1): until the wheel re-accelerates, x2 > +a → 2 (a release that ended when
   the dive stopped left the wheel slipping on ice);
2. **hold** (0): the wheel recovers.  Once x2 has passed 2a, the recovery ends when x2 falls
   below the larger of +a and ``recovered`` times its peak in this hold → 3: with the brake
   released the wheel's re-acceleration follows μ(λ), which falls as the slip returns below
   the peak, so the fall marks the stable side on any grip.  Diving again (x2 < −ε), or not
   past 2a within ``hold_max`` (barely re-accelerating: the brake is still too high) → 1;
3. **fast re-apply** (+1) for the re-apply time → 4; diving (x2 < −ε) → 1;
4. **hold** (0) for ``hold`` seconds → 5; diving → 1;
5. **slow re-apply**: pulses of ``pulse_build`` of build and ``pulse_hold`` of hold, until
   x2 < −ε → 1 (the next cycle).

The fast re-apply time adapts from cycle to cycle, since the pressure at which the wheel
dived is not measured: it starts at half of ``reapply_max``, is halved whenever the wheel
dives during the fast re-apply or the hold after it (the step overshot the lock pressure), and
grows by ``reapply_grow`` (up to ``reapply_max``) after a slow re-apply that took longer than
``slow_target`` (the step fell short).

Below ``v_off`` (reference speed) it is off and the brake builds.  Both accelerations come
from critically damped second-order filters (``filter_hz``) of the measured wheel speed and of
the reference speed, as in the Bosch cycle of :mod:`abslab.core.controllers.rule_based`.
Runs on ``plant.actuator = "valves"`` with ``actuator_params.command = "valves"``.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from abslab.core.controllers.base import Measurement, StepContext, filter_step, register_step
from abslab.core.controllers.registry import ControllerEntry, register
from abslab.core.controllers.rule_based import (
    BUILD,
    DUMP_CMD,
    HOLD,
    VALVE_COMMANDS,
    ValveCycle,
    ValveCycleConfig,
    pulse_command,
)
from abslab.core.kinds import slots

#: The five-phase controller's state vector: the two filters, the phase and its timers.
FiveSlot = slots("FiveSlot", ("phase", "w_filt", "dw_filt", "v_filt", "dv_filt", "started",
                              "phase_t", "reapply_t", "x2_peak"))
_F = FiveSlot
INITIAL_BUILD, RELEASE, HOLD_RECOVER, FAST_REAPPLY, HOLD_REAPPLY, SLOW_REAPPLY = range(6)


class FivePhaseConfig(ValveCycleConfig):
    """Five phases on the wheel acceleration offset x2 (see the module docstring)."""

    kind: Literal["five_phase"]
    decel: float = Field(15.0, gt=0, le=200,
                         description="epsilon: wheel deceleration offset threshold [m/s^2]")
    decel_gain: float = Field(0.0, ge=0, le=10,
                              description="growth of epsilon with the reference "
                                          "deceleration [-]")
    accel: float = Field(1.5, gt=0, le=200,
                         description="+a: wheel re-acceleration threshold [m/s^2]")
    reapply_max: float = Field(0.03, gt=0, le=1,
                               description="longest fast re-apply [s]")
    reapply_grow: float = Field(1.5, ge=1, le=10,
                                description="growth of the fast re-apply after a slow "
                                            "re-apply longer than slow_target [-]")
    slow_target: float = Field(0.1, gt=0, le=5,
                               description="slow re-apply time the fast step aims at [s]")
    recovered: float = Field(0.25, ge=0, lt=1,
                             description="the recovery ends when x2 falls below this share "
                                         "of its peak in the recovery (and below +a) [-]")
    hold_max: float = Field(0.03, gt=0, le=1,
                            description="recovery hold: longest wait for a re-acceleration "
                                        "past 2 a before releasing again [s]")
    hold: float = Field(0.02, ge=0, le=0.5, description="hold after the fast re-apply [s]")


class FivePhaseSpec(NamedTuple):
    """The compiled five-phase cycle: thresholds, timing, filter, wheel radius and its state."""

    decel: float
    decel_gain: float
    accel: float
    reapply_max: float
    reapply_grow: float
    slow_target: float
    recovered: float
    hold_max: float
    hold: float
    pulse_build: float
    pulse_hold: float
    omega_n: float
    v_off: float
    radius: float
    state: NDArray[np.float64]


@register_step(FivePhaseSpec)
def five_phase_step(spec: FivePhaseSpec, m: Measurement, ctx: StepContext,
                    sig: NDArray[np.float64], row: int) -> float:
    """One sample: filter both speeds, switch the phase on x2, command the valves."""
    st = spec.state
    ts = ctx.Ts
    if st[_F.STARTED] < 0.5:
        st[_F.W_FILT], st[_F.DW_FILT] = m.wheel_speed, 0.0
        st[_F.V_FILT], st[_F.DV_FILT], st[_F.STARTED] = m.vehicle_speed, 0.0, 1.0
    wf, dwf = filter_step(st[_F.W_FILT], st[_F.DW_FILT], m.wheel_speed, spec.omega_n, ts)
    vf, dvf = filter_step(st[_F.V_FILT], st[_F.DV_FILT], m.vehicle_speed, spec.omega_n, ts)
    st[_F.W_FILT], st[_F.DW_FILT], st[_F.V_FILT], st[_F.DV_FILT] = wf, dwf, vf, dvf
    x2 = spec.radius * dwf - dvf
    # the deceleration threshold grows with the car's deceleration (the grip it is using)
    eps = spec.decel + spec.decel_gain * max(-dvf, 0.0)
    phase = int(st[_F.PHASE])
    old = phase
    t_in = st[_F.PHASE_T]
    if m.vehicle_speed < spec.v_off:
        phase = INITIAL_BUILD
    elif phase == INITIAL_BUILD:
        if x2 < -eps:
            phase = RELEASE
            st[_F.REAPPLY_T] = 0.5 * spec.reapply_max
    elif phase == SLOW_REAPPLY:
        if x2 < -eps:
            phase = RELEASE
            if t_in > spec.slow_target:  # the re-apply fell short of the lock pressure
                st[_F.REAPPLY_T] = min(spec.reapply_grow * st[_F.REAPPLY_T],
                                       spec.reapply_max)
    elif phase == RELEASE:
        if x2 > spec.accel:
            phase = HOLD_RECOVER
            st[_F.X2_PEAK] = x2
    elif phase == HOLD_RECOVER:
        st[_F.X2_PEAK] = max(st[_F.X2_PEAK], x2)
        if x2 < -eps:
            phase = RELEASE
        elif st[_F.X2_PEAK] > 2.0 * spec.accel:  # it did re-accelerate: wait for the end
            if x2 < max(spec.accel, spec.recovered * st[_F.X2_PEAK]):
                phase = FAST_REAPPLY
        elif t_in >= spec.hold_max - 1e-12:  # barely re-accelerating: release more
            phase = RELEASE
    elif phase == FAST_REAPPLY:
        if x2 < -eps:  # the step overshot the lock pressure: halve the next one
            phase = RELEASE
            st[_F.REAPPLY_T] = max(0.5 * st[_F.REAPPLY_T], ts)
        elif t_in >= st[_F.REAPPLY_T] - 1e-12:
            phase = HOLD_REAPPLY
    elif phase == HOLD_REAPPLY:
        if x2 < -eps:
            phase = RELEASE
            st[_F.REAPPLY_T] = max(0.5 * st[_F.REAPPLY_T], ts)
        elif t_in >= spec.hold - 1e-12:
            phase = SLOW_REAPPLY
    if phase != old:
        t_in = 0.0
    if phase == INITIAL_BUILD or phase == FAST_REAPPLY:
        u = BUILD
    elif phase == RELEASE:
        u = DUMP_CMD
    elif phase == SLOW_REAPPLY:  # build pulses with holds between
        period = spec.pulse_build + spec.pulse_hold
        u = pulse_command(t_in % period, spec.pulse_build, ts)
    else:
        u = HOLD
    st[_F.PHASE_T] = t_in + ts
    st[_F.PHASE] = float(phase)
    sig[row, 0] = float(phase)
    sig[row, 1] = x2
    return u


class FivePhase(ValveCycle[FivePhaseConfig]):
    """The five-phase wheel-acceleration ABS on the valve modulator (module docstring)."""

    name = "five_phase"
    config_type = FivePhaseConfig
    signal_names = ("phase", "accel_offset")
    step_fn = five_phase_step

    def make_spec(self) -> FivePhaseSpec:  # noqa: D102
        c = self.config
        return FivePhaseSpec(c.decel, c.decel_gain, c.accel, c.reapply_max, c.reapply_grow,
                             c.slow_target, c.recovered, c.hold_max, c.hold, c.pulse_build,
                             c.pulse_hold, 2.0 * math.pi * c.filter_hz, c.v_off, self.radius,
                             np.zeros(len(FiveSlot)))


register(ControllerEntry("five_phase", FivePhaseConfig, FivePhase.build, presets={
    "quarter_car": {"five_phase": {"kind": "five_phase"}},
}, tuning={"decel": (3.0, 60.0, True), "accel": (0.5, 20.0, True),
           "reapply_max": (0.005, 0.1, True), "pulse_hold": (0.002, 0.05, True)},
    plant=VALVE_COMMANDS))

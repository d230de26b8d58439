"""The rule-based ABS of production cars: the Bosch phase cycle on the valve modulator.

What production ABS runs (Bosch Automotive Handbook, "ABS control cycle"; M. Burckhardt,
*Fahrwerktechnik: Radschlupf-Regelsysteme*, Vogel 1993): a cycle of valve phases switched by
thresholds on the wheel's circumferential acceleration a_w = r ω' (−a, +a, +A) and on the
slip against the reference speed (λ1).  It needs neither the road's peak slip nor μ: only the
wheel speed and the reference speed (the fused estimate of production sensing).

Phases (the ``phase`` signal), with the valve command (+1 build, 0 hold, −1 dump):

0. **initial build** (+1): the driver's pressure goes through; at a_w < −a → 1;
1. **hold** (0): the wheel decelerates past −a; at λ > λ1 → 2 (it is slipping); back above
   −a without slipping → 6 (the wheel was stable: go on building, in steps);
2. **dump** (−1): until the wheel no longer dives (a_w > −a) and either re-accelerates
   (a_w > +a) or no longer slips (λ < λ1) → 3 (on low grip the wheel re-accelerates slowly,
   and a dump that ended at −a alone would leave it slipping deeper, a little dump at a time);
3. **hold** (0): the wheel recovers; at a_w > +A → 4 (so fast that the pressure is far too
   low); at a_w < +a after it was above it → 6; slipping and slowing again (λ > λ1 and
   a_w < 0) → 2;
   still below +a after ``hold_max``: → 2 if still slipping (λ > λ1), else → 6 (a wheel that
   neither slips nor re-accelerates is stable);
4. **build** (+1): until a_w < +A → 5;
5. **hold** (0): until a_w < +a → 6;
6. **stepped build**: pulses of ``pulse_build`` seconds of build and ``pulse_hold`` of hold,
   the slow re-apply towards the lock pressure; at a_w < −a or λ > λ1 → 2 (the next cycle
   dumps at once).

Below ``v_off`` (reference speed) the ABS is off and the brake builds (production ABS lets the
wheel lock near standstill).  a_w is taken from a critically damped second-order filter of the
measured wheel speed (``filter_hz``; the tone wheel's staircase and noise differentiated raw
would be hundreds of m/s²).  The thresholds are this module's choices within the ranges the
sources describe, tuned by hand on the realistic dry-asphalt and sharp-ice stops
(docs/production.md): a few cycles per second on asphalt.

The command is the valve duty, so it runs on ``plant.actuator = "valves"`` with
``actuator_params.command = "valves"`` (the standard tests set this for it).

**The adaptations** (``adaptive = true``, the default since issue 36; ``adaptive = false``,
the preset ``rule_based_fixed``, is the fixed calibration above).  What production ABS
adapts (Bosch Automotive Handbook; Burckhardt 1993; ``abs-practice.md``), built here from
what the ECU has, the wheel speed and the reference speed; every rule and number is
abslab's own:

- **road recognition of λ1**: λ1 starts at ``slip``.  Crossing it, the cycle holds (phase 7,
  **probe**) for ``probe_time`` and watches the reference speed's deceleration (filtered at
  ``decel_hz``; it dead-reckons on the accelerometer while the wheel slips, so its slope is
  the car's): if it has fallen from this cycle's best by ``decel_tol`` + ``decel_rel`` of it,
  with the slip ``probe_rise`` past where it was best, the slip is past the peak: dump, and λ1
  becomes the smaller of ``slip_shrink`` × the probe's slip and ``dive_margin`` × the slip of
  the best deceleration (a fall counts only above ``slip_min``: below it, on the car, the
  rear wheels took the car's falling deceleration for their own).  Otherwise the wheel is
  stable there and λ1 grows by ``slip_grow``.
  A dive (−a) that slips past λ1 caps λ1 at ``dive_margin`` × the slip where it began.  So λ1
  climbs to 30-50 % on the paper's snow and ice, whose curves peak there, and stays near 10 %
  on sharp low peaks.
- **high-slip mode**: λ1 may climb to ``slip_max`` (0.5) where the car still decelerates more
  with more slip (loose gravel, fresh snow); on low μ (the last cycle's best deceleration
  below ``low_mu_decel``) only to ``slip_high``, since a flat curve past a low peak lets the
  wheel creep to a lock.  The ``mode`` signal's bit 1 says λ1 is above ``slip_high``.
- **low μ and μ-jumps**: on low μ a dump goes on until the slip is back below λ1 (or +A), once,
  instead of ending at +a with the wheel still slipping and dumping again in pulses (bit 4).
  The road's grip is the last cycle's best deceleration; a cycle whose build found none
  (the wheel dived again before it recovered, as after a jump onto ice) leaves the
  reference deceleration at its dump instead (before, it left the high-μ road's, and on
  ``ho-concrete-sharpice`` the high-slip mode then let λ1 climb to 50 % on the ice: 274 m
  against 196 m).
- **rough road**: the wheel acceleration above an 8 Hz low-pass, its RMS measured in the
  quiet re-apply, widens −a, +a, +A and the deceleration tolerance in proportion above
  ``rough_rms`` (bit 2): wheel hop is not taken for a dive.
- **pressure steps**: the stepped re-apply's pulses grow by a quarter for every
  ``step_target`` it lasts beyond 1.5 of them, and shrink by a fifth after one shorter than
  2/3 of it.
- **a lock guard**: above 60 % slip it dumps whatever the phase (at 80 %, its first value,
  the wheel locked on ``stop-100-ice-peaked`` and ``ho-ice-nopeak``; at 60 %, over the 34
  roads of the production comparison, it locks on 1 instead of 3, and no stop is more than
  1.1 % longer; the high-slip mode's ceiling, 50 %, stays below it).

Signals: ``slip_threshold`` (λ1), ``mode`` (the bits), ``decel`` and ``decel_best`` (the
reference deceleration, and this cycle's best: 0 for the fixed calibration).  What it
achieves, and what it does not (ε ≥ 0.85 on every road; no lock on the jump from concrete
onto sharp ice), is in docs/production.md.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Generic, Literal, NamedTuple, TypeVar, cast

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from abslab.core._jit import jit_inline
from abslab.core.controllers.base import (
    CompiledController,
    Measurement,
    StepContext,
    filter_step,
    register_step,
)
from abslab.core.controllers.registry import ControllerEntry, register
from abslab.core.kinds import slots
from abslab.core.params import ParamModel, kernel_struct
from abslab.errors import ConfigError

#: The rule-based controller's state vector.
RuleSlot = slots("RuleSlot", ("phase", "w_filt", "dw_filt", "started", "pulse_t",
                              "seen_plus_a",
                              # the adaptations: the slip threshold λ1, the filtered slip,
                              # the slip where a probe began, the wheel acceleration's
                              # low-passed value and the mean square of the rest (rough
                              # road), the stepped re-apply's pulse scale and how long it has
                              # lasted, the low-μ flag
                              "lam1", "lam_f", "lam_probe", "aw_slow", "aw_ms", "step_scale",
                              "stepped_t", "low_mu",
                              # the reference speed through a filter, its deceleration's
                              # largest value in this cycle and the slip there
                              "v_filt", "dv_filt", "d_max", "lam_dmax", "d_min",
                              # time since this cycle's re-apply began; the last cycle's
                              # best deceleration (the road's grip, recognised)
                              "build_t", "d_last"))
_R = RuleSlot
INITIAL_BUILD, HOLD_DECEL, DUMP, HOLD_RECOVER, BUILD_A, HOLD_A, STEPPED, PROBE = range(8)
#: The adaptive cycle releases at once above this slip, whatever its phase (a lock guard).
LOCK_GUARD = 0.6
#: The ``mode`` signal's bits: the high-slip (off-road) mode, the rough-road widening, the
#: low-μ (single-dump) logic.
MODE_HIGH_SLIP, MODE_ROUGH, MODE_LOW_MU = 1.0, 2.0, 4.0
#: The valve commands.
BUILD, HOLD, DUMP_CMD = 1.0, 0.0, -1.0


@jit_inline
def pulse_command(t_in: float, build: float, ts: float) -> float:
    """The valve command of the control period that starts ``t_in`` into a build pulse.

    The pulse lasts ``build`` seconds: a whole period of it is :data:`BUILD`; the share of a
    period that ends it, the duty of that share (the valve modulator times it from the
    period's start: an ECU's 5 ms loop can build for 2 ms, then hold); after it,
    :data:`HOLD`.  At a period that divides the pulse (0.5 ms) every command is whole.
    """
    rest = build - t_in
    if rest <= 1e-12:
        return HOLD
    return BUILD if rest >= ts - 1e-12 else rest / ts


class ValveCycleConfig(ParamModel):
    """What every valve-commanding cycle's configuration has.

    The kind, the stepped (slow) re-apply's pulses, the acceleration filter, the speed below
    which the ABS is off, and the wheel radius.
    """

    error_prefix: ClassVar[str] = "controller"
    kind: str
    pulse_build: float = Field(0.002, gt=0, le=0.1,
                               description="stepped re-apply: build pulse [s]")
    pulse_hold: float = Field(0.015, ge=0, le=0.5,
                              description="stepped re-apply: hold between pulses [s]")
    filter_hz: float = Field(20.0, gt=0, le=500,
                             description="acceleration filter frequency [Hz]")
    v_off: float = Field(2.0, ge=0, le=30,
                         description="reference speed below which the ABS is off [m/s]")
    radius: float | None = Field(None, gt=0, le=2,
                                 description="wheel radius [m]; None: the plant's")


class RuleBasedConfig(ValveCycleConfig):
    """The Bosch-type phase cycle (thresholds on wheel acceleration and slip)."""

    kind: Literal["rule_based"]
    decel: float = Field(25.0, gt=0, le=200,
                         description="-a: wheel deceleration threshold [m/s^2]")
    accel: float = Field(4.0, gt=0, le=200,
                         description="+a: wheel acceleration threshold [m/s^2]")
    accel_high: float = Field(40.0, gt=0, le=1000,
                              description="+A: high wheel acceleration threshold [m/s^2]")
    slip: float = Field(0.1, gt=0, lt=1, description="lambda1: slip threshold [-]")
    hold_max: float = Field(0.05, gt=0, le=1,
                            description="recovery hold: longest wait for +a before the "
                                        "stepped re-apply [s]")
    adaptive: bool = Field(True, description="the production adaptations (road recognition "
                                            "of λ1, high-slip mode, single dump on low μ, "
                                            "rough-road widening, pressure-step "
                                            "adaptation; docs/production.md); false: one "
                                            "fixed calibration (the preset "
                                            "rule_based_fixed)")
    slip_min: float = Field(0.05, gt=0, lt=1, description="adaptive λ1: lowest [-]")
    slip_max: float = Field(0.5, gt=0, lt=1, description="adaptive λ1: highest [-]")
    slip_high: float = Field(0.3, gt=0, lt=1,
                             description="λ1 above this: the high-slip (off-road) mode [-]")
    slip_grow: float = Field(1.25, gt=1, le=3,
                             description="λ1 times this after a probe found the wheel stable")
    slip_shrink: float = Field(0.9, gt=0, le=1,
                               description="λ1: the probe's slip times this after it found "
                                           "the wheel running away")
    dive_margin: float = Field(1.3, ge=1, le=3,
                               description="λ1 at most this times the slip of a dive")
    probe_time: float = Field(0.08, gt=0, le=0.5,
                              description="probe: hold at λ1 this long, watching the slip [s]")
    probe_rise: float = Field(0.015, gt=0, le=0.5,
                              description="the deceleration's fall counts only with the "
                                          "slip this far above where it was best [-]")
    rough_rms: float = Field(10.0, gt=0, le=1000,
                             description="rough road: the wheel acceleration's RMS above "
                                         "its 8 Hz low-pass, in the stepped re-apply, "
                                         "beyond which the thresholds widen in proportion "
                                         "[m/s^2]")
    step_target: float = Field(0.1, gt=0, le=2,
                               description="the stepped re-apply's target length; its "
                                           "pulses lengthen or shorten towards it [s]")
    decel_hz: float = Field(10.0, gt=0, le=100,
                            description="filter of the reference speed's deceleration [Hz]")
    decel_tol: float = Field(0.05, ge=0, le=5,
                             description="the deceleration has fallen from this cycle's "
                                         "best once it is this [m/s^2] plus decel_rel of "
                                         "it below: the slip is past the peak")
    decel_rel: float = Field(0.03, ge=0, le=1, description="see decel_tol [-]")
    low_mu_decel: float = Field(3.0, gt=0, le=20,
                                description="a cycle whose best deceleration stays below "
                                            "this is low μ: its dumps go on until the slip "
                                            "is back below λ1 [m/s^2]")


class RuleAdaptation(NamedTuple):
    """The compiled cycle's adaptations (:class:`RuleBasedConfig`'s fields of the same names)."""

    on: bool
    slip_min: float
    slip_max: float
    slip_high: float
    slip_grow: float
    slip_shrink: float
    dive_margin: float
    probe_time: float
    probe_rise: float
    rough_rms: float
    step_target: float
    decel_wn: float
    decel_tol: float
    decel_rel: float
    low_mu_decel: float


class RuleBasedSpec(NamedTuple):
    """The compiled phase cycle: thresholds, timing, filter, wheel radius and its state."""

    decel: float
    accel: float
    accel_high: float
    slip: float
    pulse_build: float
    pulse_hold: float
    hold_max: float
    omega_n: float
    v_off: float
    radius: float
    adapt: RuleAdaptation
    state: NDArray[np.float64]


def check_valve_range(kind: str, command_range: tuple[float, float]) -> None:
    """Refuse, in one line, a plant whose command is not the valve duty in [−1, 1]."""
    if tuple(command_range) != (-1.0, 1.0):
        raise ConfigError(
            f"controller.kind = {kind!r} commands the valves (-1 dump, 0 hold, +1 "
            f"build), but the plant's command range is {tuple(command_range)}: use "
            "plant.actuator = 'valves' with plant.actuator_params.command = 'valves'")


@jit_inline
def _fixed_phase(spec: RuleBasedSpec, st: NDArray[np.float64], a_w: float, lam: float,
                 phase: int) -> int:
    """The next phase of the fixed calibration (the cycle of the module docstring)."""
    if phase == INITIAL_BUILD:
        if a_w < -spec.decel:
            phase = HOLD_DECEL
    elif phase == HOLD_DECEL:
        if lam > spec.slip:
            phase = DUMP
        elif a_w > -spec.decel:
            phase = STEPPED
    elif phase == DUMP:  # until the wheel stops diving and either recovers or no longer slips
        if a_w > -spec.decel and (a_w > spec.accel or lam < spec.slip):
            phase = HOLD_RECOVER
            st[_R.SEEN_PLUS_A] = 0.0
    elif phase == HOLD_RECOVER:
        if a_w > spec.accel:
            st[_R.SEEN_PLUS_A] = 1.0
        if a_w > spec.accel_high:
            phase = BUILD_A
        elif lam > spec.slip and a_w < 0.0:  # slipping and slowing again: dump more
            phase = DUMP
        elif st[_R.SEEN_PLUS_A] > 0.5 and a_w < spec.accel:
            phase = STEPPED
        elif st[_R.SEEN_PLUS_A] < 0.5 and st[_R.PULSE_T] >= spec.hold_max:
            # neither re-accelerating nor diving: still slipping, dump more; else stable
            phase = DUMP if lam > spec.slip else STEPPED
    elif phase == BUILD_A:
        if a_w < spec.accel_high:
            phase = HOLD_A
    elif phase == HOLD_A:
        if a_w < spec.accel:
            phase = STEPPED
    elif phase == STEPPED:
        if a_w < -spec.decel or lam > spec.slip:
            phase = DUMP
    return phase


@jit_inline
def _adapt_steps(ad: RuleAdaptation, st: NDArray[np.float64], dumping: bool) -> None:
    """Scale the stepped re-apply's pulses towards its target length.

    Longer than 1.5 targets: the pulses grow by a quarter, once per target (the pressure
    rises too slowly for this road); a cycle whose stepped phase was shorter than 2/3 of it
    when the dump begins: they shrink by a fifth.
    """
    if dumping:
        if 0.0 < st[_R.STEPPED_T] < ad.step_target / 1.5:
            st[_R.STEP_SCALE] = max(st[_R.STEP_SCALE] * 0.8, 0.5)
        st[_R.STEPPED_T] = 0.0
    elif st[_R.STEPPED_T] > 1.5 * ad.step_target:
        st[_R.STEP_SCALE] = min(st[_R.STEP_SCALE] * 1.25, 4.0)
        st[_R.STEPPED_T] -= ad.step_target


@jit_inline
def _adaptive_phase(spec: RuleBasedSpec, st: NDArray[np.float64], a_w: float, phase: int,
                    rough: float) -> int:
    """The next phase of the adaptive cycle (module docstring, "The adaptations")."""
    ad = spec.adapt
    lam = st[_R.LAM_F]
    lam1 = st[_R.LAM1]
    dec, acc = spec.decel * rough, spec.accel * rough
    # the car decelerates less than it did at a lower slip in this cycle: past the peak
    d_now = -st[_R.DV_FILT]
    fallen = (st[_R.D_MAX] > 0.0
              and st[_R.D_MAX] - d_now > (ad.decel_tol + ad.decel_rel * st[_R.D_MAX]) * rough
              and lam > max(st[_R.LAM_DMAX] + ad.probe_rise, ad.slip_min))
    if phase == INITIAL_BUILD:
        if a_w < -dec:
            phase = HOLD_DECEL
        elif lam > lam1 or fallen:
            phase = PROBE
    elif phase == HOLD_DECEL:  # hold: the wheel dives; a dive that slips on is the peak
        if lam > lam1 or fallen:
            st[_R.LAM1] = max(ad.slip_min, min(lam1, ad.dive_margin * st[_R.LAM_PROBE]))
            phase = DUMP
        elif a_w > -dec:
            phase = STEPPED
    elif phase == PROBE:  # hold at λ1: does the slip settle (stable) or run away?
        if fallen:
            st[_R.LAM1] = max(ad.slip_min, min(ad.slip_shrink * st[_R.LAM_PROBE],
                                               ad.dive_margin * st[_R.LAM_DMAX]))
            phase = DUMP
        elif st[_R.PULSE_T] >= ad.probe_time:
            # the highest slip allowed: the high-slip mode's on a grippy road, slip_high on
            # low μ (a flat curve past a low peak would let the wheel creep to a lock)
            top = ad.slip_max if st[_R.D_LAST] >= ad.low_mu_decel else ad.slip_high
            if lam1 >= top:  # release
                phase = DUMP
            else:  # stable past λ1: the peak lies beyond; go on building
                st[_R.LAM1] = min(top, ad.slip_grow * max(lam, lam1))
                phase = STEPPED
    elif phase == DUMP:
        if st[_R.D_LAST] < ad.low_mu_decel:
            # low μ recognised: once and fully, until the slip is back below λ1 (at +a alone
            # the wheel still slips there, and the dump is chopped into pulses)
            done = (a_w > -dec and lam < lam1) or a_w > spec.accel_high * rough
        else:  # high μ: until the dive ends and the wheel re-accelerates, or slips less
            done = a_w > -dec and (a_w > acc or lam < lam1)
        if done:
            phase = HOLD_RECOVER
            st[_R.SEEN_PLUS_A] = 0.0
            st[_R.LOW_MU] = 1.0 if st[_R.D_LAST] < ad.low_mu_decel else 0.0
    elif phase == HOLD_RECOVER:
        if a_w > acc:
            st[_R.SEEN_PLUS_A] = 1.0
        if a_w > spec.accel_high * rough:
            phase = BUILD_A
        elif st[_R.SEEN_PLUS_A] > 0.5 and a_w < acc:
            phase = STEPPED
        elif st[_R.SEEN_PLUS_A] < 0.5 and st[_R.PULSE_T] >= spec.hold_max:
            phase = DUMP if lam > lam1 else STEPPED
    elif phase == BUILD_A:
        if a_w < spec.accel_high * rough:
            phase = HOLD_A
    elif phase == HOLD_A:
        if a_w < acc:
            phase = STEPPED
    elif phase == STEPPED:
        if a_w < -dec:  # a dive, or a pulse's transient: hold and watch
            phase = HOLD_DECEL
        elif lam > lam1 or fallen:
            phase = PROBE
    return phase


@register_step(RuleBasedSpec)
def rule_based_step(spec: RuleBasedSpec, m: Measurement, ctx: StepContext,
                    sig: NDArray[np.float64], row: int) -> float:
    """One sample of the phase cycle: filter the wheel speed, switch the phase, command."""
    st = spec.state
    ad = spec.adapt
    ts = ctx.Ts
    w = m.wheel_speed
    if st[_R.STARTED] < 0.5:
        st[_R.W_FILT], st[_R.DW_FILT], st[_R.STARTED] = w, 0.0, 1.0
        st[_R.LAM1], st[_R.LAM_F], st[_R.STEP_SCALE] = spec.slip, m.slip, 1.0
        st[_R.D_LAST] = 1e9  # high μ until a cycle says otherwise
    st[_R.W_FILT], st[_R.DW_FILT] = filter_step(st[_R.W_FILT], st[_R.DW_FILT], w,
                                                spec.omega_n, ts)
    a_w = spec.radius * st[_R.DW_FILT]
    lam = m.slip
    phase = int(st[_R.PHASE])
    rough = 1.0
    # the reference speed's deceleration (a signal of either calibration; the adaptive one
    # learns from it)
    if st[_R.V_FILT] == 0.0:
        st[_R.V_FILT] = m.vehicle_speed
    st[_R.V_FILT], st[_R.DV_FILT] = filter_step(st[_R.V_FILT], st[_R.DV_FILT],
                                                m.vehicle_speed, ad.decel_wn, ts)
    if ad.on:
        # the slip through the acceleration filter's bandwidth, and the wheel acceleration
        # above 8 Hz (wheel hop on a rough road; the ABS's own cycle is slower)
        st[_R.LAM_F] += (lam - st[_R.LAM_F]) * min(1.0, ts * spec.omega_n)
        st[_R.AW_SLOW] += (a_w - st[_R.AW_SLOW]) * min(1.0, ts * 2.0 * math.pi * 8.0)
        hp = a_w - st[_R.AW_SLOW]
        if (phase == STEPPED or phase == PROBE) and st[_R.BUILD_T] > 0.05:
            # measured where the cycle itself is quiet (not while dumping or recovering)
            st[_R.AW_MS] += (hp * hp - st[_R.AW_MS]) * min(1.0, ts / 0.2)
        rough = max(1.0, math.sqrt(st[_R.AW_MS]) / ad.rough_rms)
        d_now = -st[_R.DV_FILT]
        st[_R.D_MIN] = min(st[_R.D_MIN], d_now)
        tol = (ad.decel_tol + ad.decel_rel * st[_R.D_MAX]) * rough
        if phase == STEPPED or phase == PROBE or phase == INITIAL_BUILD:
            st[_R.BUILD_T] += ts
            # the best deceleration of this cycle's build, once it rises, the filter has
            # settled (3 / ωn) and the wheel slips past the reference speed's free-rolling
            # band (the estimate then dead-reckons on the accelerometer: its slope is the
            # car's deceleration, not the wheel's recovery)
            settled = st[_R.BUILD_T] > 3.0 / ad.decel_wn and st[_R.LAM_F] > ad.slip_min / 2
            if settled and d_now > st[_R.D_MAX] and d_now > st[_R.D_MIN] + tol:
                st[_R.D_MAX], st[_R.LAM_DMAX] = d_now, st[_R.LAM_F]
    if m.vehicle_speed < spec.v_off:
        phase = INITIAL_BUILD
    elif ad.on and st[_R.LAM_F] > LOCK_GUARD and phase != DUMP:
        phase = DUMP  # the lock guard: whatever the cycle thought, release now
    elif ad.on:
        phase = _adaptive_phase(spec, st, a_w, phase, rough)
    else:
        phase = _fixed_phase(spec, st, a_w, lam, phase)
    if phase != int(st[_R.PHASE]):
        if ad.on and phase == DUMP:
            _adapt_steps(ad, st, True)
            # a new cycle
            # the road's grip: this cycle's best deceleration, or where the build found
            # none (a wheel that dives again before it recovered), the deceleration now
            st[_R.D_LAST] = st[_R.D_MAX] if st[_R.D_MAX] > 0.0 else -st[_R.DV_FILT]
            st[_R.D_MAX], st[_R.LAM_DMAX], st[_R.D_MIN] = 0.0, 0.0, -st[_R.DV_FILT]
            st[_R.BUILD_T] = 0.0
        if phase == PROBE or phase == HOLD_DECEL:
            st[_R.LAM_PROBE] = st[_R.LAM_F]
        st[_R.PULSE_T] = 0.0
    elif phase == HOLD_RECOVER or phase == PROBE or phase == DUMP:
        st[_R.PULSE_T] += ts
    if ad.on and (phase == STEPPED or phase == PROBE or phase == HOLD_DECEL):
        st[_R.STEPPED_T] += ts
        _adapt_steps(ad, st, False)
    st[_R.PHASE] = float(phase)
    if phase == INITIAL_BUILD or phase == BUILD_A:
        u = BUILD
    elif phase == DUMP:
        u = DUMP_CMD
    elif phase == STEPPED:  # build pulses with holds between
        build = spec.pulse_build * st[_R.STEP_SCALE] if ad.on else spec.pulse_build
        period = build + spec.pulse_hold
        u = pulse_command(st[_R.PULSE_T], build, ts)
        st[_R.PULSE_T] += ts
        if st[_R.PULSE_T] >= period - 1e-12:
            st[_R.PULSE_T] = 0.0
    else:
        u = HOLD
    sig[row, 0] = float(phase)
    sig[row, 1] = a_w
    if ad.on:
        mode = MODE_HIGH_SLIP if st[_R.LAM1] > ad.slip_high else 0.0
        mode += (MODE_ROUGH if rough > 1.0 else 0.0) + (
            MODE_LOW_MU if st[_R.LOW_MU] > 0.5 else 0.0)
        sig[row, 2] = st[_R.LAM1]
        sig[row, 3] = mode
        sig[row, 4] = -st[_R.DV_FILT]
        sig[row, 5] = st[_R.D_MAX]
    else:
        sig[row, 2] = spec.slip
        sig[row, 3] = 0.0
        sig[row, 4] = -st[_R.DV_FILT]
        sig[row, 5] = 0.0
    return u


ConfigT = TypeVar("ConfigT", bound=ValveCycleConfig)


class ValveCycle(CompiledController, Generic[ConfigT]):
    """Base of the rule-based cycles: valve commands, a config model, the plant's wheel radius.

    A subclass sets :attr:`name`, :attr:`config_type`, :attr:`signal_names`,
    :attr:`step_fn` and :meth:`make_spec`.
    """

    config_type: ClassVar[type[ValveCycleConfig]]
    config: ConfigT

    def __init__(self, config: ConfigT | None = None, *, radius: float = 0.31,
                 **fields: Any) -> None:
        self.config = config or cast(ConfigT, self.config_type(kind=self.name, **fields))
        self.radius = float(self.config.radius if self.config.radius is not None else radius)

    def reset(self, *, Ts: float, command_range: tuple[float, float],  # noqa: D102
              rng: np.random.Generator | None = None) -> None:
        check_valve_range(self.name, command_range)
        super().reset(Ts=Ts, command_range=command_range, rng=rng)

    def describe(self) -> dict[str, object]:  # noqa: D102
        return self.config.model_dump()

    @classmethod
    def build(cls, cfg: Any, plant: Any) -> ValveCycle[Any]:
        """The registry's builder: this cycle for ``plant``'s wheel radius."""
        return cls(cfg, radius=float(plant.r_wheel))


class RuleBased(ValveCycle[RuleBasedConfig]):
    """The Bosch-type rule-based ABS on the valve modulator (see the module docstring)."""

    name = "rule_based"
    config_type = RuleBasedConfig
    signal_names = ("phase", "wheel_accel", "slip_threshold", "mode", "decel", "decel_best")
    step_fn = rule_based_step

    def make_spec(self) -> RuleBasedSpec:  # noqa: D102
        c = self.config
        # by field name: the cycle's own fields go to the spec below, the rest to the struct
        adapt = kernel_struct(
            RuleAdaptation, c, omit=("kind", "pulse_build", "pulse_hold", "filter_hz", "v_off",
                                     "radius", "decel", "accel", "accel_high", "slip",
                                     "hold_max", "adaptive", "decel_hz"),
            on=c.adaptive, decel_wn=2.0 * math.pi * c.decel_hz)
        return RuleBasedSpec(c.decel, c.accel, c.accel_high, c.slip, c.pulse_build,
                             c.pulse_hold, c.hold_max, 2.0 * math.pi * c.filter_hz, c.v_off,
                             self.radius, adapt, np.zeros(len(RuleSlot)))


#: What the rule-based ABS needs of the plant: the valve modulator, commanded by valve state.
VALVE_COMMANDS = {"actuator": "valves", "actuator_params": {"command": "valves"}}

register(ControllerEntry("rule_based", RuleBasedConfig, RuleBased.build, presets={
    "quarter_car": {"rule_based": {"kind": "rule_based"},
                    # the one calibration of issues 19-35, before the adaptations
                    "rule_based_fixed": {"kind": "rule_based", "adaptive": False},
                    # tuned with the production designs, the same budget (scheme.py's
                    # _TUNED_PID gives the command), with the lock guard then at 80 %
                    "rule_based_tuned": {"kind": "rule_based", "adaptive": True,
                                         "decel": 5.718, "accel": 14.55,
                                         "slip": 0.2391, "pulse_hold": 0.03487}},
}, tuning={"decel": (5.0, 60.0, True), "accel": (1.0, 20.0, True),
           "slip": (0.03, 0.3, True), "pulse_hold": (0.002, 0.05, True)},
    plant=VALVE_COMMANDS))

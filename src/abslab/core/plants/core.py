"""The plants behind one interface, and the compiled functions the closed loop calls.

Every plant has the same state layout, named by :data:`StateSlot`:
``x = [ω, y, T, s, θ_w, θ_y, z, W]``: wheel speed [rad/s]; ``y`` = the road wheel's speed
[rad/s] on the rig, the vehicle speed [m/s] on the quarter car; brake torque [N m] (the
actuator's state); distance [m]; the angles of the wheel and of y [rad] (for encoder models);
the tyre's transient slip z and the work W [J] stored in its deflection (a tyre with
relaxation, the quarter car's ``relaxation_length``; 0 otherwise); on a rough road, the
vertical model's body and hub heights [m] and speeds [m/s] and the wheel load's deviation
from the static load, as a fraction of it (held over each sample; 0 on a smooth road).  The
closed loop calls the plant through the generic functions of :mod:`abslab.core.plants.kernel`,
which numba resolves by the kernel's type to that plant's own registered functions, and the
actuator's the same way (:mod:`abslab.core.plants.actuators`), so any controller, actuator and
sensor runs on any plant unchanged.

To add a plant: one module with its parameter model, kernel structs and the functions of
:class:`~abslab.core.plants.kernel.PlantFunctions` (registered for its kernel type), a
:class:`Plant` subclass and a :class:`~abslab.core.plants.registry.PlantEntry`
(``tests/toy_plant.py``; docs/architecture.md).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numba.extending import overload
from numpy.typing import NDArray
from pydantic import BaseModel

from abslab.core._jit import jit_inline
from abslab.core.elevation import elevation_at
from abslab.core.friction import CurveKernel, FrictionCurve
from abslab.core.kinds import slots
from abslab.core.plants.actuators import (
    Actuator,
    Hydraulic,
    IdealTorque,
    RigDCMotor,
    actuator_deriv,
    actuator_hold,
    new_drive,
)
from abslab.core.plants.inteco import PARAMETER_SETS, IntecoParams, RigPlantKernel
from abslab.core.plants.kernel import (
    PlantKernel,
    body_deriv,
    car_speed,
    hold_offset,
    inv_mass,
    kinetic_energy,
    plant_functions,
    plant_vertical,
    typed_functions,
    tyre_forces,
    wheel_radius,
)
from abslab.core.plants.kernel import (
    StateSlot as StateSlot,  # re-exported: the state layout is core's API
)
from abslab.core.plants.quarter_car import QUARTER_CAR_SETS, CarPlantKernel, QuarterCarParams
from abslab.core.plants.registry import PlantEntry, register_plant
from abslab.core.roads import LEFT, RoadKernel, segment_curve
from abslab.errors import ConfigError

_X = StateSlot  # the one-wheel state layout, defined in plants.kernel
N_STATES = len(StateSlot)

Array = NDArray[np.float64]


@jit_inline
def plant_deriv(plant: PlantKernel, curve: CurveKernel, drive: Array, w: float, y: float,
                torque: float, z: float, load: float) -> tuple[float, float, float, float,
                                                               float, float, float, float,
                                                               float, float]:
    """(ω', y', T', s') of the plant with its actuator under the held drive row ``drive``.

    Followed by the slip, signed μ, normal force and friction force at this state, then the
    tyre's z' and the power into its deflection (0 and 0 for a tyre without relaxation:
    :func:`~abslab.core.plants.kernel.tyre_forces`).  ``load``: the wheel load's deviation
    from the static one, a fraction of it (a rough road's; 0 on a smooth one).
    """
    lam, mu, fn, ft, stuck, dz, power = tyre_forces(plant, curve, w, y, torque, z, load)
    dw, dy, ds = body_deriv(plant, w, y, torque, ft, stuck)
    return dw, dy, actuator_deriv(plant.actuator, drive, torque), ds, lam, mu, fn, ft, dz, power


#: The stiffness step product h·k at which :func:`stable_substeps` adds RK4 sub-steps.  RK4
#: is stable on the real axis for h·k < 2.785, but its damping vanishes there (the amplification
#: R(−2.785) = 1, a slip that does not decay: a false equilibrium); at 2 it is R = 1/3 per step.
STIFF_STEP = 2.0
#: The most RK4 steps :func:`stable_substeps` takes per sample.
MAX_SUBSTEPS = 10_000


#: The margin on the nominal load in :func:`check_stiffness`: a run's normal force rises above
#: the static one under load transfer and, on the rig, the self-energising lever.
LOAD_MARGIN = 4.0


#: RK4's stability limit on the real axis, h·k < 2.785: the bound for a plant that takes fixed
#: sub-steps (the car), whose steps cannot grow near rest.
RK4_EDGE = 2.785
#: The load margin of the fixed-step check: the heaviest wheel's static load times this
#: (braking moves load forward; 1.3 leaves every standard car test inside RK4's limit).
FIXED_LOAD_MARGIN = 1.3


def check_stiffness(plant: Plant, road: Any, Ts: float, v_stop: float, speed: float,
                    substeps: int = 1) -> None:
    """Refuse a run whose slip dynamics need more RK4 sub-steps than :data:`MAX_SUBSTEPS`.

    :func:`stable_substeps` caps its steps at :data:`MAX_SUBSTEPS`; a wheel so light (or a
    road so steep, or a sample so long) that the cap binds above the stop speed would run
    with h·k far outside RK4's stable region and no guard would notice: a quarter car with
    J = 1e-6 kg m² needs 100,756 steps per sample at 20 m/s and ran "truncated" with its
    slip frozen at 0.43 and its deceleration a fiftieth of its tyre force's.  The stiffness
    grows as 1/v, so the check is at ``v_stop``, the lowest speed a run simulates, with the
    nominal load times :data:`LOAD_MARGIN` and the road's steepest slope.  ``speed`` is the
    run's initial speed (a higher ``v_stop`` is suggested only below it).

    A plant that takes fixed sub-steps (``adaptive_substeps = False``: the four-wheel car)
    has ``substeps`` RK4 steps per sample whatever the speed: it is refused when h·k at
    ``v_stop`` exceeds :data:`RK4_EDGE` with its heaviest wheel's static load times
    :data:`FIXED_LOAD_MARGIN` (issue 33: the car with J = 1e-3 kg m² ran unstable, slip
    0.865 at zero torque, "truncated" with no reason).
    """
    nominal = plant.nominal_model()
    slope = float(np.max(road.mu_slope)) if len(road.mu_slope) else 0.0
    # r²/J + 1/m of the nominal quarter car: inv_mass's factor (the rig's road wheel as m)
    im = nominal["r"] ** 2 / nominal["J"] + 1.0 / nominal["m"]
    sigma = plant.relaxation_length if plant.n_wheels == 1 else 0.0
    if sigma > 0.0:
        # the tyre's lag V/σ at the run's highest speed, and the wheel on the tyre's
        # longitudinal spring, ω² = Fz S (r²/J) / σ: neither gets sub-steps of its own
        k_tyre = max(speed / sigma,
                     math.sqrt(LOAD_MARGIN * abs(nominal["Fz"]) * slope * im / sigma))
        hk = Ts / substeps * k_tyre
        if not hk <= STIFF_STEP:
            need = math.ceil(Ts * k_tyre / STIFF_STEP) if math.isfinite(k_tyre) else math.inf
            raise ConfigError(
                f"plant.overrides.relaxation_length = {sigma:g}: the tyre responds within "
                f"{1.0 / k_tyre:.3g} s at {speed:g} m/s, too fast for RK4 steps of "
                f"{Ts / substeps:.3g} s (h·k = {hk:.3g} > {STIFF_STEP:g}); use sim.substeps ≥ "
                f"{need:,}, a longer relaxation length, or 0 (no relaxation)")
    if not plant.adaptive_substeps:
        load = max(float(plant.static_load(c)) for c in range(plant.n_wheels)) \
            if hasattr(plant, "static_load") else abs(nominal["Fz"])
        k_fixed = FIXED_LOAD_MARGIN * load * slope * im / v_stop
        hk = Ts / substeps * k_fixed
        if not hk <= RK4_EDGE:
            need = math.ceil(Ts * k_fixed / RK4_EDGE) if math.isfinite(k_fixed) else math.inf
            raise ConfigError(
                f"plant: the slip dynamics are too stiff for Ts = {Ts:g} s with sim.substeps "
                f"= {substeps}: at sim.v_stop = {v_stop:g} m/s an RK4 step has h·k = {hk:.3g}, "
                f"above RK4's stable {RK4_EDGE:g} ({FIXED_LOAD_MARGIN:g} × the heaviest "
                f"wheel's static load, the wheel J = {nominal['J']:g} kg m²); this plant "
                f"takes fixed sub-steps: use sim.substeps ≥ {need:,}, a heavier wheel or a "
                "higher sim.v_stop")
        return
    k = LOAD_MARGIN * abs(nominal["Fz"]) * slope * im / v_stop
    need = math.ceil(Ts * k / STIFF_STEP) if math.isfinite(k) else math.inf
    if need > MAX_SUBSTEPS:
        v_min = v_stop * need / MAX_SUBSTEPS
        fix = (f"a heavier wheel, a smaller Ts, or sim.v_stop ≥ {v_min:.3g} m/s"
               if v_min < speed else "a heavier wheel or a smaller Ts")
        raise ConfigError(
            f"plant: the slip dynamics are too stiff for Ts = {Ts:g} s: at sim.v_stop = "
            f"{v_stop:g} m/s stable RK4 needs {need:,} sub-steps per sample (h·k ≤ "
            f"{STIFF_STEP:g} at {LOAD_MARGIN:g} × the nominal load, the wheel J = "
            f"{nominal['J']:g} kg m²), above the cap of {MAX_SUBSTEPS:,}; use {fix}")


@jit_inline
def stable_substeps(plant: PlantKernel, mu_slope: float, y: float, fn: float, ts: float,
                    substeps: int) -> int:
    """RK4 steps for one sample: ``substeps``, or more where the wheel dynamics are stiff.

    Near standstill the slip dynamics stiffen as 1/v: linearised about the current state the
    fastest rate is k = Fn S (r_w²/J_w + r_y²/J_y) / v on the rig (both wheels) and
    k = Fz S (r²/J + 1/m) / v on the quarter car, with S the road's largest slope |dμ/dλ|.
    The step h = ts/n is then chosen so that h·k ≤ :data:`STIFF_STEP` (at most
    :data:`MAX_SUBSTEPS`).  Above a few m/s this is just ``substeps``, so runs there are
    unchanged.
    """
    v = car_speed(plant, y)
    if v <= 0.0:
        return substeps
    k = abs(fn) * mu_slope * inv_mass(plant) / v
    need = math.ceil(ts * k / STIFF_STEP)
    return min(max(substeps, need), MAX_SUBSTEPS)


#: A wheel reaching standstill within an RK4 step is a physical lock unless the road's torque
#: on it at rest exceeds the brake's by more than this factor (:class:`Advance`).  The margin
#: lets a wheel that hovers at the lock threshold (brake torque within a few per cent of the
#: road's, as a controller on ice holds it) touch zero without failing the run.
LOCK_MARGIN = 1.05


class Advance(NamedTuple):
    """What one sample's integration reports: forces at its start, and sign reversals.

    Attributes
    ----------
    slip, mu, fn, ft
        Slip, signed μ, normal and friction force at the state the sample started from.
    y_reversed
        An RK4 step ended with y (the car's, or the road wheel's, speed) below zero although
        the deceleration at the step's start would not have stopped it within the step: the
        later RK4 stages, evaluated past the true state, drove it through standstill (a car
        cannot reverse while braking); the step is too large for the forces.
    w_reversed
        An RK4 step ended with the braked wheel's speed below zero although the brake
        could not have stopped it: the road's torque on the wheel at standstill (at the
        last stage that reached it, else at the step's start) exceeded :data:`LOCK_MARGIN`
        times the most brake torque of any stage.  The step overshot; no physical lock.
    """

    slip: float
    mu: float
    fn: float
    ft: float
    y_reversed: bool
    w_reversed: bool


@jit_inline
def plant_advance(plant: PlantKernel, curve: CurveKernel, x: Array, drive: Array, ts: float,
                  substeps: int, mu_slope: float) -> Advance:
    """Advance ``x`` in place over one sample ``ts`` with the drive row held (zero-order hold).

    ``drive`` is the channel's :data:`~abslab.core.plants.actuators.DriveSlot` row: the
    command and what the actuator's ``hold`` made of it for this sample.

    Classical RK4 steps, ``substeps`` of them or more where the slip dynamics are stiff: the
    first stage's forces give :func:`stable_substeps` its normal force, with ``mu_slope``
    the road's largest |dμ/dλ| (0: exactly ``substeps``).  Wheel speed, y and torque are
    clipped at zero after each step (a wheel that reaches standstill within a step is locked
    there; see :class:`Advance` for the checks of that).  The four stages run through one
    call site of :func:`plant_deriv` (which numba inlines), which keeps the compiled code,
    and its compile time, a quarter of four separate calls'.
    """
    n = substeps
    h = ts / n
    radius = wheel_radius(plant)
    m10 = hold_offset(plant)
    w, y, tq, s = x[_X.WHEEL], x[_X.Y], x[_X.TORQUE], x[_X.DISTANCE]
    tw, ty = x[_X.WHEEL_ANGLE], x[_X.Y_ANGLE]
    z, work = x[_X.TYRE], x[_X.TYRE_WORK]
    load = x[_X.LOAD]  # a rough road's load, held over the sample
    lam0 = mu0 = fn0 = ft0 = ky0 = 0.0
    y_rev = w_rev = False
    sub = 0
    while sub < n:
        # stage inputs (ws, ys, ts_) and the weighted sums of the stage slopes and inputs
        ws, ys, qs, zs = w, y, tq, z
        road_rest = hold_max = 0.0
        kw = ky = kq = ks = kz = 0.0
        sw = sy = sq = ss = sz = se = 0.0
        iw = iy = 0.0
        for stage in range(4):
            if stage == 1 or stage == 2:
                ws, ys, qs = w + 0.5 * h * kw, y + 0.5 * h * ky, tq + 0.5 * h * kq
                zs = z + 0.5 * h * kz
            elif stage == 3:
                ws, ys, qs = w + h * kw, y + h * ky, tq + h * kq
                zs = z + h * kz
            kw, ky, kq, ks, lam, mu, fn, ft, kz, ke = plant_deriv(plant, curve, drive, ws, ys,
                                                                  qs, zs, load)
            # for the lock check: the road's torque on the wheel at (or, before any stage
            # reaches it, nearest) standstill, and the most the brake held during the step
            if stage == 0 or ws <= 0.0:
                road_rest = abs(ft) * radius
            hold_max = max(hold_max, qs + m10)
            if stage == 0:
                if sub == 0:  # the sample's start: its forces, and from them the step
                    lam0, mu0, fn0, ft0 = lam, mu, fn, ft
                    n = stable_substeps(plant, mu_slope, y, fn, ts, substeps)
                    h = ts / n
                sw, sy, sq, ss, iw, iy = kw, ky, kq, ks, ws, ys
                sz, se = kz, ke
                ky0 = ky
            elif stage == 3:
                sw, sy, sq, ss = sw + kw, sy + ky, sq + kq, ss + ks
                iw, iy = iw + ws, iy + ys
                sz, se = sz + kz, se + ke
            else:
                sw, sy = sw + 2.0 * kw, sy + 2.0 * ky
                sq, ss = sq + 2.0 * kq, ss + 2.0 * ks
                iw, iy = iw + 2.0 * ws, iy + 2.0 * ys
                sz, se = sz + 2.0 * kz, se + 2.0 * ke
        # the angles integrate the speeds with the same RK4 weights
        tw += (h / 6.0) * iw
        ty += (h / 6.0) * iy
        w_new = w + (h / 6.0) * sw
        y_new = y + (h / 6.0) * sy
        tq = max(tq + (h / 6.0) * sq, 0.0)
        s = s + (h / 6.0) * ss
        z += (h / 6.0) * sz
        work += (h / 6.0) * se
        if y_new < 0.0 < y + h * ky0:
            y_rev = True
        y = max(y_new, 0.0)
        if w_new < 0.0 < w and road_rest > LOCK_MARGIN * hold_max + 1e-9:
            w_rev = True
        w = max(w_new, 0.0)
        sub += 1
    x[_X.WHEEL], x[_X.Y], x[_X.TORQUE], x[_X.DISTANCE] = w, y, tq, s
    x[_X.WHEEL_ANGLE], x[_X.Y_ANGLE] = tw, ty
    x[_X.TYRE], x[_X.TYRE_WORK] = z, work
    return Advance(lam0, mu0, fn0, ft0, y_rev, w_rev)


#: The columns of a sample's per-channel forces (the ``out`` of :func:`advance_plant`): slip,
#: signed μ, normal and friction force [N] at the state the sample started from.
ForceSlot = slots("ForceSlot", ("slip", "mu", "fn", "ft"))
_F = ForceSlot


# The wheel channels (plants.kernel.WheelChannels): generic functions that numba resolves by
# the plant kernel's type, to the plant's own functions or, for a plant that registers none,
# to the one-wheel layout and the RK4 above.

def _channels(plant: Any) -> Any:
    return plant_functions(type(plant)).channels


def n_wheels(plant: Any) -> int:
    """The plant's wheel channels (1 for a plant that registers no ``channels``)."""
    ch = _channels(plant)
    return 1 if ch is None else int(ch.n_wheels(plant.params))


@overload(n_wheels, inline="always")
def _n_wheels(plant: Any) -> Any:
    ch = typed_functions(plant).channels
    if ch is None:
        def one(plant: Any) -> Any:  # pragma: no cover
            return 1
        return one
    f = ch.n_wheels

    def impl(plant: Any) -> Any:  # pragma: no cover
        return f(plant.params)
    return impl


def wheel_slots(plant: Any, c: int) -> tuple[int, int, int]:
    """Where channel ``c``'s wheel speed, brake torque and wheel angle are in the state."""
    ch = _channels(plant)
    if ch is None:
        return _X.WHEEL, _X.TORQUE, _X.WHEEL_ANGLE
    return ch.slots(plant.params, c)  # type: ignore[no-any-return]


@overload(wheel_slots, inline="always")
def _wheel_slots(plant: Any, c: Any) -> Any:
    ch = typed_functions(plant).channels
    if ch is None:
        iw, it, ia = int(_X.WHEEL), int(_X.TORQUE), int(_X.WHEEL_ANGLE)

        def one(plant: Any, c: Any) -> Any:  # pragma: no cover
            return iw, it, ia
        return one
    f = ch.slots

    def impl(plant: Any, c: Any) -> Any:  # pragma: no cover
        return f(plant.params, c)
    return impl


def wheel_side(plant: Any, c: int) -> int:
    """The road side channel ``c`` runs on (:data:`abslab.core.roads.LEFT` or ``RIGHT``)."""
    ch = _channels(plant)
    if ch is None or ch.side is None:
        return LEFT
    return int(ch.side(plant.params, c))


@overload(wheel_side, inline="always")
def _wheel_side(plant: Any, c: Any) -> Any:
    ch = typed_functions(plant).channels
    if ch is None or ch.side is None:
        def left(plant: Any, c: Any) -> Any:  # pragma: no cover
            return LEFT
        return left
    f = ch.side

    def impl(plant: Any, c: Any) -> Any:  # pragma: no cover
        return f(plant.params, c)
    return impl


def body_slot(plant: Any, j: int) -> int:
    """The state slot of the plant's recorded body signal ``j`` (-1: the plant has none)."""
    ch = _channels(plant)
    if ch is None or ch.body_slot is None:
        return -1
    return int(ch.body_slot(plant.params, j))


@overload(body_slot, inline="always")
def _body_slot(plant: Any, j: Any) -> Any:
    ch = typed_functions(plant).channels
    if ch is None or ch.body_slot is None:
        def none(plant: Any, j: Any) -> Any:  # pragma: no cover
            return -1
        return none
    f = ch.body_slot

    def impl(plant: Any, j: Any) -> Any:  # pragma: no cover
        return f(plant.params, j)
    return impl


def coordinate_channels(plant: Any, t: float, x: Array, ua: Array, ts: float) -> None:
    """The plant's driver and axle logic on the applied commands ``ua`` at time ``t``."""
    ch = _channels(plant)
    if ch is not None and ch.coordinate is not None:
        ch.coordinate(plant, t, x, ua, ts)


@overload(coordinate_channels, inline="always")
def _coordinate_channels(plant: Any, t: Any, x: Any, ua: Any, ts: Any) -> Any:
    ch = typed_functions(plant).channels
    if ch is None or ch.coordinate is None:
        def nothing(plant: Any, t: Any, x: Any, ua: Any, ts: Any) -> Any:  # pragma: no cover
            return None
        return nothing
    f = ch.coordinate

    def impl(plant: Any, t: Any, x: Any, ua: Any, ts: Any) -> Any:  # pragma: no cover
        f(plant, t, x, ua, ts)
    return impl


def brake_gain(plant: Any, c: int) -> float:
    """Channel ``c``'s brake torque per unit of its actuator's (1 without a brake split)."""
    ch = _channels(plant)
    if ch is None or ch.brake_gain is None:
        return 1.0
    return float(ch.brake_gain(plant.params, c))


@overload(brake_gain, inline="always")
def _brake_gain(plant: Any, c: Any) -> Any:
    ch = typed_functions(plant).channels
    if ch is None or ch.brake_gain is None:
        def one(plant: Any, c: Any) -> Any:  # pragma: no cover
            return 1.0
        return one
    f = ch.brake_gain

    def impl(plant: Any, c: Any) -> Any:  # pragma: no cover
        return f(plant.params, c)
    return impl


def state_speed(plant: Any, x: Array) -> float:
    """The vehicle speed [m/s] of state ``x``."""
    ch = _channels(plant)
    if ch is None:
        return float(car_speed(plant, x[_X.Y]))
    return float(ch.speed(plant.params, x))


@overload(state_speed, inline="always")
def _state_speed(plant: Any, x: Any) -> Any:
    ch = typed_functions(plant).channels
    iy = int(_X.Y)
    if ch is None:
        def one(plant: Any, x: Any) -> Any:  # pragma: no cover
            return car_speed(plant, x[iy])
        return one
    f = ch.speed

    def impl(plant: Any, x: Any) -> Any:  # pragma: no cover
        return f(plant.params, x)
    return impl


def state_energy(plant: Any, x: Array) -> float:
    """The kinetic energy [J] of state ``x`` (and the work stored in a relaxing tyre)."""
    ch = _channels(plant)
    if ch is None:
        e = float(kinetic_energy(plant, x[_X.WHEEL], x[_X.Y]))
        if plant_functions(type(plant)).transient is not None:
            e += float(x[_X.TYRE_WORK])
        return e
    return float(ch.energy(plant.params, x))


@overload(state_energy, inline="always")
def _state_energy(plant: Any, x: Any) -> Any:
    fns = typed_functions(plant)
    ch = fns.channels
    iw, iy, ie = int(_X.WHEEL), int(_X.Y), int(_X.TYRE_WORK)
    if ch is None and fns.transient is not None:
        def relaxed(plant: Any, x: Any) -> Any:  # pragma: no cover
            return kinetic_energy(plant, x[iw], x[iy]) + x[ie]
        return relaxed
    if ch is None:
        def one(plant: Any, x: Any) -> Any:  # pragma: no cover
            return kinetic_energy(plant, x[iw], x[iy])
        return one
    f = ch.energy

    def impl(plant: Any, x: Any) -> Any:  # pragma: no cover
        return f(plant.params, x)
    return impl


@jit_inline
def one_wheel_advance(plant: PlantKernel, road: RoadKernel, seg: int, x: Array, drive: Array,
                      ts: float, substeps: int, out: Array) -> tuple[bool, bool]:
    """:func:`advance_plant` of a one-wheel plant: :func:`plant_advance` on the segment's curve."""
    curve = segment_curve(road, seg)
    s0 = x[_X.DISTANCE]
    adv = plant_advance(plant, curve, x, drive[0], ts, substeps, road.mu_slope[seg])
    if road.elevation.size > 0:  # a rough road: the vertical model over the same sample
        plant_vertical(plant, road, x, s0, ts, substeps)
    out[0, _F.SLIP], out[0, _F.MU], out[0, _F.FN], out[0, _F.FT] = (adv.slip, adv.mu, adv.fn,
                                                                    adv.ft)
    return adv.y_reversed, adv.w_reversed


def advance_plant(plant: Any, road: RoadKernel, seg: int, x: Array, drive: Array, ts: float,
                  substeps: int, out: Array) -> tuple[bool, bool]:
    """Advance ``x`` over one sample on segment ``seg`` with the drive rows ``drive`` held.

    ``drive`` is channels × :data:`~abslab.core.plants.actuators.DriveSlot`: each channel's
    applied command and what its actuator's ``hold`` made of it.

    Writes each channel's forces at the sample's start into ``out`` (:data:`ForceSlot`);
    returns the (y reversed, wheel reversed) flags of :class:`Advance`.
    """
    ch = _channels(plant)
    if ch is None:
        return one_wheel_advance(plant, road, seg, x, drive, ts, substeps, out)
    return ch.advance(plant, road, seg, x, drive, ts, substeps,  # type: ignore[no-any-return]
                      out)


# Not inlined: the RK4 is compiled once, as this function, and called once per sample.  An
# inlined overload is compiled on its own for typing and then again inside its caller, which
# took the cold start of the wheel-channel loop from 15 s to 30 s (measured with numba's
# compile events); the call costs nothing measurable beside the RK4's four stages.
@overload(advance_plant)
def _advance_plant(plant: Any, road: Any, seg: Any, x: Any, drive: Any, ts: Any,
                   substeps: Any, out: Any) -> Any:
    ch = typed_functions(plant).channels
    f = one_wheel_advance if ch is None else ch.advance

    def impl(plant: Any, road: Any, seg: Any, x: Any, drive: Any, ts: Any, substeps: Any,
             out: Any) -> Any:  # pragma: no cover
        return f(plant, road, seg, x, drive, ts, substeps, out)
    return impl


ActuatorName = Literal["torque", "pwm", "hydraulic"]
#: Default limit [N m] of the rig's direct-torque input (``actuator = "torque"``).  The paper's
#: controllers command at most 45 N m in its study; the rig's own DC-motor brake gives at most
#: b(1) ≈ 9 N m.  Without a limit a command of 1e12 N m is applied as given, and the rig's
#: self-energising lever (Fn grows with the brake torque) turns it into meganewtons.  Lift it
#: with any larger ``torque_limit``.
RIG_TORQUE_LIMIT = 100.0
#: Default limit [N m] of the quarter car's direct-torque input: the hydraulic brake's.
CAR_TORQUE_LIMIT = 3000.0


class Plant:
    """Base of the plant objects: parameters, actuator and the compiled functions above."""

    kernel_type: ClassVar[type]
    name: ClassVar[str]
    y_name: ClassVar[str]
    #: The braked wheels (wheel channels), by name; one for the rig and the quarter car.  A
    #: plant with several registers :class:`~abslab.core.plants.kernel.WheelChannels` for its
    #: kernel type and gives its own :meth:`initial_state`.
    wheel_names: ClassVar[tuple[str, ...]] = ("wheel",)
    #: State variables of the body recorded besides the common signals, by name (a plant
    #: with wheel channels gives their slots with ``WheelChannels.body_slot``).
    body_signals: ClassVar[tuple[str, ...]] = ()
    #: Whether the plant's advance takes :func:`stable_substeps` (the one-wheel plants), so
    #: that :func:`check_stiffness` applies to it.
    adaptive_substeps: ClassVar[bool] = True
    params: BaseModel
    actuator: Actuator

    @property
    def n_wheels(self) -> int:
        """The wheel channels."""
        return len(self.wheel_names)

    @property
    def kernel(self) -> PlantKernel:
        """The plant for the compiled core."""
        lo, hi = self.command_range
        prm: Any = self.params
        return self.kernel_type(prm.kernel(), self.actuator.kernel(),  # type: ignore[no-any-return]
                                lo, hi)

    @property
    def r_wheel(self) -> float:
        """Radius of the braked wheel [m]."""
        raise NotImplementedError

    @property
    def command_range(self) -> tuple[float, float]:
        """Admissible command range of the actuator."""
        return self.actuator.command_range

    def y_of_speed(self, speed: float) -> float:
        """The state y for vehicle speed ``speed`` [m/s]."""
        raise NotImplementedError

    def nominal_model(self) -> dict[str, float]:
        """The nominal quarter-car model (J, r, m, Fz) a model-based controller is told."""
        raise NotImplementedError

    def estimator_model(self) -> dict[str, float]:
        """What the slip-peak estimator is told: the nominal model and the wheel's friction.

        ``d`` [N m s] is the braked wheel's viscous friction (the rig's d1, the car's d).
        """
        return self.nominal_model() | {"d": 0.0}

    def initial_state(self, speed: float, slip: float = 0.0) -> Array:
        """State with vehicle speed ``speed`` [m/s] and braking slip ``slip``."""
        x = np.zeros(N_STATES)
        x[_X.WHEEL] = speed * (1.0 - slip) / self.r_wheel
        x[_X.Y] = self.y_of_speed(speed)
        if self.relaxation_length > 0.0:  # the tyre starts in its steady state
            x[_X.TYRE] = slip
        return x

    @property
    def relaxation_length(self) -> float:
        """The tyre's longitudinal relaxation length σ [m] (0: the force follows the slip)."""
        return float(getattr(self.params, "relaxation_length", 0.0))

    def derived_signals(self, signals: dict[str, Array]) -> dict[str, Array]:
        """Signals computed from a run's recorded ones after it (none here)."""
        return {}

    def channel_loads(self) -> list[float]:
        """Each wheel channel's nominal load over the nominal model's ``Fz`` (1 for each).

        The estimator divides its μ̂ by the channel's load; a car's wheels carry their own.
        """
        return [1.0] * self.n_wheels

    def settle(self, x: Array, road: RoadKernel) -> Array:
        """The run's first state from :meth:`initial_state`'s ``x`` on the run's ``road``.

        For a plant whose start depends on the road (the car's steady cornering on a bend);
        the others return ``x``.
        """
        return x

    def speeds(self, x: Array) -> tuple[float, float]:
        """Vehicle speed and wheel rim speed [m/s]."""
        return (float(car_speed(self.kernel, float(x[_X.Y]))),
                self.r_wheel * float(x[_X.WHEEL]))

    def forces(self, x: Array, curve: FrictionCurve) -> tuple[float, float, float, float]:
        """Slip, signed μ, normal force [N] and friction force [N] at state ``x``.

        A tyre with relaxation gives its force at the transient slip ``x[StateSlot.TYRE]``.
        """
        z = float(x[_X.TYRE]) if len(x) > _X.TYRE else 0.0
        load = float(x[_X.LOAD]) if len(x) > _X.LOAD else 0.0
        lam, mu, fn, ft = tyre_forces(self.kernel, curve.kernel(), float(x[_X.WHEEL]),
                                      float(x[_X.Y]), float(x[_X.TORQUE]), z, load)[:4]
        return float(lam), float(mu), float(fn), float(ft)

    def _one_wheel(self, what: str) -> None:
        if self.n_wheels != 1:
            raise NotImplementedError(
                f"{type(self).__name__}.{what}: the one-wheel step API; a plant with "
                f"{self.n_wheels} wheels is advanced by simulate() or stepping.Stepper")

    def drive(self, u: float, x: Array, *, t: float = math.inf, ts: float = 5e-4,
              drive: Array | None = None) -> Array:
        """The drive row for command ``u`` at state ``x`` and time ``t`` (one-wheel plants).

        The actuator's ``hold`` fills it as the loop does (``t = inf``: the driver's pedal
        fully applied); pass the previous sample's ``drive`` to carry the actuator's own
        state (a valve modulator's accumulator) from sample to sample.
        """
        row = new_drive(float(u)) if drive is None else drive
        row[0] = float(u)
        actuator_hold(self.kernel.actuator, row, float(t), float(x[_X.TORQUE]), float(ts))
        return row

    def rhs(self, x: Array, u: float, curve: FrictionCurve, *, t: float = math.inf) -> Array:
        """(ω', y', T', s', θ_w', θ_y', z', W') at ``x`` under the command ``u`` (one wheel).

        ``t``: the time, for an actuator whose source follows it (the valves' pedal ramp).
        A state of the first six slots only (no tyre) gets the first six derivatives; the
        vertical model's slots get 0 (it is advanced sample by sample on a rough road only).
        """
        self._one_wheel("rhs")
        z = float(x[_X.TYRE]) if len(x) > _X.TYRE else 0.0
        load = float(x[_X.LOAD]) if len(x) > _X.LOAD else 0.0
        d = plant_deriv(self.kernel, curve.kernel(), self.drive(u, x, t=t), float(x[_X.WHEEL]),
                        float(x[_X.Y]), float(x[_X.TORQUE]), z, load)
        out = np.zeros(len(x))
        out[:6] = [*d[:4], x[_X.WHEEL], x[_X.Y]]
        if len(x) > _X.TYRE:
            out[_X.TYRE], out[_X.TYRE_WORK] = d[8], d[9]
        return out

    def advance(self, x: Array, u: float, curve: FrictionCurve, ts: float,
                substeps: int, *, adaptive: bool = False, t: float = math.inf,
                drive: Array | None = None) -> tuple[float, float, float, float]:
        """Advance over one sample with ``u`` held (see :func:`plant_advance`).

        ``adaptive``: add sub-steps where the slip dynamics are stiff, as the simulator does;
        else exactly ``substeps``.  ``t`` and ``drive`` as in :meth:`drive`.  Returns slip,
        μ, normal and friction force at the initial state.
        """
        self._one_wheel("advance")
        slope = curve.max_slope if adaptive else 0.0
        row = self.drive(u, x, t=t, ts=ts, drive=drive)
        a = plant_advance(self.kernel, curve.kernel(), x, row, float(ts), int(substeps),
                          slope)
        return float(a[0]), float(a[1]), float(a[2]), float(a[3])

    def describe(self) -> dict[str, object]:
        """Plain-data description for manifests."""
        return {"kind": self.name, "actuator": self.actuator.describe(),
                "params": self.params.model_dump()}


def make_actuator(actuator: ActuatorName | Actuator, torque_limit: float | None,
                  dc: RigDCMotor | None, hyd_default: Hydraulic,
                  ideal_limit: float) -> Actuator:
    """The actuator named ``actuator`` with an optional torque limit (checked here once).

    ``ideal_limit`` is the direct-torque input's limit when ``torque_limit`` is None.
    """
    if torque_limit is not None and not torque_limit > 0:
        raise ConfigError(f"plant.torque_limit = {torque_limit}: must be > 0 or omitted")
    if isinstance(actuator, Actuator):
        return actuator
    if actuator == "torque":
        return IdealTorque(ideal_limit if torque_limit is None else torque_limit)
    if actuator == "pwm":
        if dc is None:
            raise ConfigError("plant.actuator = 'pwm': only the rig has the PWM DC-motor brake")
        return dc
    if actuator == "hydraulic":
        return hyd_default if torque_limit is None else hyd_default.model_copy(
            update={"limit": torque_limit})
    raise ConfigError(
        f"plant.actuator = {actuator!r}: must be 'torque', 'pwm' (rig only) or 'hydraulic'"
    )


class IntecoRig(Plant):
    """The Inteco two-wheel ABS rig (the paper's equations (1)-(5)).

    Parameters
    ----------
    params
        A name of :data:`abslab.core.plants.inteco.PARAMETER_SETS` or an :class:`IntecoParams`.
    actuator
        ``"torque"`` (ideal torque input, eq. (1)), ``"pwm"`` (the rig's DC motor, input a
        duty in [0, 1]), ``"hydraulic"`` or an :class:`~abslab.core.plants.actuators.Actuator`.
    torque_limit
        Torque limit of the ideal or hydraulic actuator [N m]; ``None``: the default,
        :data:`RIG_TORQUE_LIMIT` (100 N m) for the ideal input, 300 N m for the hydraulic
        brake.
    """

    kernel_type = RigPlantKernel
    name = "inteco"
    y_name = "omega_road"
    params: IntecoParams

    def __init__(self, params: IntecoParams | str = "manual", *,
                 actuator: ActuatorName | Actuator = "torque",
                 torque_limit: float | None = None) -> None:
        self.params = IntecoParams.named(params) if isinstance(params, str) else params
        prm = self.params
        dc = RigDCMotor(c31=prm.c31, b1=prm.b1, b2=prm.b2, u0=prm.u0)
        self.actuator = make_actuator(actuator, torque_limit, dc,
                                      Hydraulic(time_constant=0.01, rate_limit=2000.0,
                                                limit=300.0), RIG_TORQUE_LIMIT)

    @property
    def r_wheel(self) -> float:  # noqa: D102
        return self.params.r1

    def y_of_speed(self, speed: float) -> float:  # noqa: D102
        return speed / self.params.r2

    def nominal_model(self) -> dict[str, float]:
        """The rig as a quarter car: the "vehicle" is the road wheel.

        Mass J2/r2², load Mg/(L sin φ) (the lever's load without friction or brake torque).
        """
        q = self.params
        return {"J": q.J1, "r": q.r1, "m": q.J2 / q.r2**2, "Fz": q.lever_load}

    def estimator_model(self) -> dict[str, float]:  # noqa: D102
        return self.nominal_model() | {"d": float(self.params.d1)}


class QuarterCar(Plant):
    """The quarter-car braking model (see :mod:`abslab.core.plants.quarter_car`).

    Parameters
    ----------
    params
        ``"passenger-car"`` or a :class:`QuarterCarParams`.
    actuator
        ``"hydraulic"`` (default), ``"torque"`` or an actuator object.
    torque_limit
        Torque limit [N m] of the actuator (default: 3,000 N m, the hydraulic brake's, also
        for the ideal input).
    """

    kernel_type = CarPlantKernel
    name = "quarter_car"
    y_name = "v"
    params: QuarterCarParams

    def __init__(self, params: QuarterCarParams | str = "passenger-car", *,
                 actuator: ActuatorName | Actuator = "hydraulic",
                 torque_limit: float | None = None) -> None:
        self.params = QuarterCarParams.named(params) if isinstance(params, str) else params
        self.actuator = make_actuator(actuator, torque_limit, None, Hydraulic(),
                                      CAR_TORQUE_LIMIT)

    @property
    def r_wheel(self) -> float:  # noqa: D102
        return self.params.r

    def y_of_speed(self, speed: float) -> float:  # noqa: D102
        return speed

    def nominal_model(self) -> dict[str, float]:  # noqa: D102
        c = self.params
        return {"J": c.J, "r": c.r, "m": c.m, "Fz": c.m * c.kernel().g}

    def settle(self, x: Array, road: RoadKernel) -> Array:
        """On a rough road, the body and hub at rest on the road's height at the start."""
        if road.elevation.size:
            x[_X.BODY_Z] = x[_X.HUB_Z] = elevation_at(road.elevation, road.elevation_dx,
                                                      float(x[_X.DISTANCE]))
        return x

    def estimator_model(self) -> dict[str, float]:  # noqa: D102
        return self.nominal_model() | {"d": float(self.params.d)}


register_plant(PlantEntry(
    "inteco", IntecoParams, dict(PARAMETER_SETS), "manual",
    build=lambda prm, act, lim: IntecoRig(prm, actuator=act, torque_limit=lim),
    actuators=("torque", "pwm", "hydraulic"), default_actuator="torque",
    standard_plant={"kind": "inteco", "params": "simulink", "actuator": "torque",
                    "torque_limit": 300.0},
    description="the Inteco two-wheel ABS laboratory rig (the paper's plant)",
    road_vehicle=False, mujump_distance=1.0))
register_plant(PlantEntry(
    "quarter_car", QuarterCarParams, dict(QUARTER_CAR_SETS), "passenger-car",
    build=lambda prm, act, lim: QuarterCar(prm, actuator=act, torque_limit=lim),
    actuators=("torque", "hydraulic"), default_actuator="hydraulic",
    standard_plant={"kind": "quarter_car", "actuator": "hydraulic"},
    description="one wheel carrying a quarter of a passenger car"))

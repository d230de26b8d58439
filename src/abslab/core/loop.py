"""The closed loop: a sampled controller with zero-order hold, the plant integrated by RK4.

At each sampling instant t_k = k Ts the simulator (1) looks up the road segment in force at
t_k (by time or by travelled distance), (2) stops if the car's rim speed is below ``v_stop``
or t_k has reached ``t_max``, (3) hands the controller a :class:`Measurement`, (4) holds its
command over [t_k, t_k + Ts) and integrates the plant there by RK4 with the surface of step
(1): ``substeps`` steps, more where the slip dynamics are stiff (near standstill, see
:func:`~abslab.core.plants.core.stable_substeps`).  Wheel speeds are clipped at 0 after each RK4
step.  (5) checks that the sample is plausible (the kinetic energy did not rise, no speed
changed sign within a step beyond a physical lock), else the run fails with its reason and
the samples up to that one kept (docs/robustness.md).

One sample protocol serves every driver: :func:`begin_sample` ((1)-(3): the stop checks,
the measurement and the reference, written into an explicit sample state :data:`SampleSlot`),
the controller's step, and :func:`finish_sample` ((4)-(5): advance, :func:`record` the row,
:func:`accumulate` the metrics, check).  Compiled controllers run the whole sample as
:func:`advance_sample` inside one compiled loop (:func:`run_loop`, specialised by numba for
the controller's spec type); any other controller is stepped from Python between the same
two compiled functions by :func:`_python_loop`, and :class:`abslab.core.stepping.Stepper` opens
the loop at the controller with them.  Tests run scenarios through every path and compare
every signal.

Every run accumulates its metrics while it runs (:data:`AccSlot`, per road segment); with
``trace=False`` nothing else is written per sample, which is the batch runner's default.
Traces and sensor noise are held in blocks of :data:`BLOCK` samples, so memory follows the
samples a run takes, not its horizon.
"""

from __future__ import annotations

import copy
import math
import numbers
import os
import threading
import time
from collections.abc import Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from abslab.core._jit import jit_inline, kernel, uncached
from abslab.core.controllers.base import (
    Controller,
    Measurement,
    StepContext,
    controller_step,
    is_builtin_spec,
)
from abslab.core.estimator import EstimatorSlot, reference_slip
from abslab.core.kinds import RunStatus, slots
from abslab.core.metrics import (
    ACC_FIELDS,
    LOCK_SPEED,
    LOCKUP_SLIP,
    REVERSAL_TOL,
    SATURATION_TOL,
)
from abslab.core.params import ParamModel
from abslab.core.plants.actuators import DriveSlot, actuator_direct, actuator_hold
from abslab.core.plants.core import (
    ForceSlot,
    Plant,
    StateSlot,
    advance_plant,
    body_slot,
    brake_gain,
    check_stiffness,
    coordinate_channels,
    n_wheels,
    state_energy,
    state_speed,
    wheel_side,
    wheel_slots,
)
from abslab.core.plants.inteco import slip_and_sign
from abslab.core.plants.kernel import (
    PlantKernel,
    is_builtin_plant,
    plant_functions,
    wheel_radius,
)
from abslab.core.result import Result, short_repr
from abslab.core.roads import RoadKernel, RoadProfile, segment_index, segment_slip_ref
from abslab.core.sensors import (
    SensingPreset,
    SensorBuffers,
    SensorKernel,
    SensorModel,
    is_builtin_sensor,
    sense,
    sensor_functions,
)
from abslab.errors import AbslabError, ConfigError

Array = NDArray[np.float64]

#: Recorded plant signals; ``y`` is renamed per plant (``omega_road`` on the rig, ``v`` on the
#: quarter car).  ``*_meas`` are what the controller saw (after sensors).  The order of a
#: one-wheel run's signals.
PLANT_SIGNALS = (
    "t", "omega_wheel", "y", "torque", "distance", "v_car", "v_wheel", "slip", "slip_ref",
    "mu", "Fn", "Ft", "command", "command_applied", "surface", "omega_meas", "v_meas",
    "slip_meas", "mu_hat", "peak_slip_hat", "valve", "inlet_open", "outlet_open",
)
#: The signals of the body, recorded once per sample, and those of each wheel channel.  A
#: plant with several wheels names the latter ``<signal>.<wheel>`` (``slip.fl``); with one,
#: as in :data:`PLANT_SIGNALS`.
BODY_SIGNALS = ("t", "y", "distance", "v_car")
WHEEL_SIGNALS = tuple(n for n in PLANT_SIGNALS if n not in BODY_SIGNALS)
WheelSignal = slots("WheelSignal", WHEEL_SIGNALS)
N_BODY = len(BODY_SIGNALS)
#: The trace columns of a one-wheel run by name: the body's, then the wheel's (channel ``c``'s
#: wheel signal ``j`` is column ``N_BODY + c * len(WHEEL_SIGNALS) + j``).
PlantSignal = slots("PlantSignal", BODY_SIGNALS + WHEEL_SIGNALS)
N_PLANT_SIGNALS = len(PLANT_SIGNALS)

#: Index constants of the per-segment accumulators (fields :data:`abslab.core.metrics.ACC_FIELDS`).
AccSlot = slots("AccSlot", ACC_FIELDS)
#: Whether a run that ends with each :class:`RunStatus` (by value) keeps the sample that ended
#: it (:attr:`RunStatus.keeps_sample`), as a tuple the compiled loop indexes.
KEEPS_SAMPLE = tuple(s.keeps_sample for s in sorted(RunStatus))
# RunStatus values as plain ints, for the compiled functions' returns (numba types an IntEnum
# member apart from an int, and a loop's status must be one type); -1 means "still running",
# -2 "paused at the end of a block".
RUNNING = -1
_RUNNING = RUNNING
_PAUSED = -2
_TRUNCATED, _TERMINATED = int(RunStatus.TRUNCATED), int(RunStatus.TERMINATED)
_BAD_STATE, _BAD_COMMAND = int(RunStatus.BAD_STATE), int(RunStatus.BAD_COMMAND)
_BAD_MEASUREMENT = int(RunStatus.BAD_MEASUREMENT)
_ENERGY_GAIN, _CAR_REVERSED = int(RunStatus.ENERGY_GAIN), int(RunStatus.CAR_REVERSED)
_WHEEL_REVERSED = int(RunStatus.WHEEL_REVERSED)
#: The kinetic energy may rise over one sample by this fraction (RK4's own error) before the
#: run is failed as implausible: no part of either plant adds energy while it brakes.
ENERGY_RTOL = 1e-6
_X, _P, _A, _ES = StateSlot, PlantSignal, AccSlot, EstimatorSlot


#: The lowest stop speed [m/s].  The slip dynamics stiffen as 1/v near standstill; the
#: simulator adds RK4 sub-steps there (:func:`~abslab.core.plants.core.stable_substeps`), about
#: 300 per 0.5 ms sample at 0.01 m/s on dry asphalt, and the slip itself, (v − rω)/v, loses
#: its meaning as v → 0.
V_STOP_MIN = 0.01
#: The wall-clock limit [s] of a run whose controller is stepped from Python when
#: ``sim.wall_limit`` is not set (issue 33: such a controller that never returned hung a
#: study for ever).  A compiled run needs none: its samples and sub-steps are bounded.
PYTHON_WALL_LIMIT = 600.0
#: The largest ``sim.wall_limit`` [s]: 30 days.
MAX_WALL_LIMIT = 30 * 86_400.0
#: The most samples one run may take (t_max / Ts): 100 million, 14 hours at 0.5 ms.  A
#: larger budget is refused before anything is allocated, with the memory it would need.
MAX_SAMPLES = 100_000_000
#: Samples per block: traces are allocated, and sensor noise drawn, one block at a time, so
#: a run's memory follows the samples it takes, not its horizon.
BLOCK = 65_536


#: The highest initial speed a run takes [m/s] (540 km/h, above any road vehicle's): beyond
#: it nothing brakes, and far beyond it ½mv² overflows and disables the energy guard.
MAX_SPEED = 150.0


#: The longest ECU control period [s]: production ABS loops run every 5-10 ms; 0.1 s leaves
#: room for a slow study, beyond it no ABS cycle can be told.
MAX_CONTROL_PERIOD = 0.1
#: The production hardware's ECU period [s] (``hardware = "production"``): the fast end of
#: the 5-10 ms of production ABS/ESC control loops (MathWorks' ABS example runs at 10 ms):
#: the most a production ECU gives a slip controller.
PRODUCTION_CONTROL_PERIOD = 0.005


def control_samples(period: float | None, ts: float) -> int:
    """The control period ``period`` [s] in samples of ``ts``: 1 for ``None``.

    A ``ValueError`` naming ``control_period`` for one that is not a whole multiple of ``ts``
    (to 1e-9 relative).
    """
    if period is None:
        return 1
    n = round(period / ts)
    if n < 1 or abs(n * ts - period) > 1e-9 * period:
        raise ValueError(f"control_period = {period!r}: must be a whole multiple of Ts = "
                         f"{ts!r} (the plant's sample), e.g. {max(n, 1) * ts:.6g}")
    return int(n)


class InitialConfig(ParamModel):
    """Initial car (road-wheel rim) speed [m/s] and slip."""

    error_prefix: ClassVar[str] = "initial"
    speed: float = Field(gt=0, le=MAX_SPEED, description="initial speed [m/s], at most 150")
    slip: float = Field(0.0, ge=0, lt=1)


class SimConfig(ParamModel):
    """Sampling period, RK4 sub-steps, horizon and stop speed."""

    error_prefix: ClassVar[str] = "sim"
    Ts: float = Field(5e-4, gt=0, le=0.1)
    substeps: int = Field(4, ge=1, le=10_000, description="RK4 steps per sample")
    t_max: float = Field(5.0, gt=0)
    v_stop: float = Field(0.5, ge=V_STOP_MIN, description="stop speed [m/s]")
    wall_limit: float | None = Field(
        None, gt=0, le=MAX_WALL_LIMIT,
        description="wall-clock limit of one run [s]: the run fails there, its samples kept "
                    "(None: no limit)")
    control_period: float | None = Field(
        None, gt=0, le=MAX_CONTROL_PERIOD,
        description="the ECU's control period [s], a whole multiple of Ts: the controller "
                    "is stepped once a period and its command held in between (None: Ts)")

    @property
    def n_samples(self) -> int:
        """The sample budget, t_max / Ts (the run is truncated there)."""
        return math.floor(self.t_max / self.Ts + 1e-9)

    @property
    def control_every(self) -> int:
        """The control period in samples (1 unless ``control_period`` is set)."""
        return control_samples(self.control_period, self.Ts)

    @model_validator(mode="after")
    def _budget(self) -> SimConfig:
        if self.t_max < self.Ts:
            raise ValueError(f"t_max = {self.t_max}: must be at least Ts = {self.Ts}")
        control_samples(self.control_period, self.Ts)  # a period that is no multiple: refused
        n = self.n_samples
        if n > MAX_SAMPLES:
            need = n * (N_PLANT_SIGNALS + 32) * 8  # plant and ~32 controller signals
            raise ValueError(
                f"t_max = {self.t_max}: {n:.3g} samples at Ts = {self.Ts}, above the limit "
                f"of {MAX_SAMPLES:,} samples per run (recording them all would need about "
                f"{_bytes(need)}); shorten sim.t_max or lengthen sim.Ts")
        return self


#: The share of the machine's physical memory a traced run's recording may need
#: (:func:`check_trace_memory`).
TRACE_MEMORY_SHARE = 0.5
#: Copies of a traced run's recording held at once at its end: the finished blocks and the
#: signals made of them.
TRACE_COPIES = 2


def physical_memory() -> int:
    """The machine's physical memory [bytes] (8 GiB where it cannot be read)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return 8 << 30


def check_trace_memory(plant: Plant, n_max: int, n_ctrl: int) -> None:
    """Refuse a traced run whose recording, at its sample budget, would not fit in memory.

    The budget is in bytes, per plant: the plant's recorded columns (the car's four wheels
    and body: about 110) and the controllers' signals, 8 bytes each, per sample, times
    :data:`TRACE_COPIES`, against :data:`TRACE_MEMORY_SHARE` of the machine's memory
    (issue 33: a car run inside the 10⁸-sample budget grew 170 MB/s, and its 10⁸ samples
    needed about 40 GB on a 23 GB machine).  The check is at the budget, since a run may
    use all of it; a metrics-only run (``trace=False``) records nothing per sample.
    """
    columns = N_BODY + plant.n_wheels * _N_WHEEL + len(plant.body_signals) + n_ctrl
    need = TRACE_COPIES * 8 * columns * n_max
    limit = TRACE_MEMORY_SHARE * physical_memory()
    if need > limit:
        raise ConfigError(
            f"sim.t_max: a traced run of the {plant.name} records {columns} values per sample; "
            f"its {n_max:,} samples would need about {_bytes(need)}, above "
            f"{TRACE_MEMORY_SHARE:.0%} of this machine's memory ({_bytes(limit)}); shorten "
            "sim.t_max, lengthen sim.Ts, or run it metrics-only (trace=False: what studies "
            "and compare do)")


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


class Timing(NamedTuple):
    """The run's timing.

    Sampling period [s], RK4 steps per sample, sample budget, stop speed [m/s], the block
    length ``block`` [samples]: the loop returns to Python every ``block`` samples (0: never)
    to store the traces' block and draw the next block of sensor noise; and the ECU's control
    period ``every`` [samples]: the controllers are stepped at the samples k with
    k mod every = 0 and their commands held in between.
    """

    Ts: float
    substeps: int
    n_max: int
    v_stop: float
    block: int
    every: int = 1


class Trace(NamedTuple):
    """Where a run writes.

    Attributes
    ----------
    record
        Whether the per-sample rows are written (else row 0 is reused as scratch).
    plant
        Rows × columns (:data:`PlantSignal`: the body's signals, then each wheel channel's):
        sample ``k`` in row ``k mod rows`` (one block of samples, see :data:`BLOCK`; one row
        when not recording).
    ctrl
        Channels × rows × the controllers' signals (at least one column).
    acc
        Channels × segments × :data:`AccSlot`, the accumulated metrics.
    prev
        Per channel (:data:`PrevSlot`): the applied command of the previous sample (NaN
        before the first), the direction of the command's last move (+1, −1; 0 before the
        first), the samples the wheel has been locked in a row with the car above
        :data:`~abslab.core.metrics.LOCK_SPEED`, and the actuator's previous discrete state.
    """

    record: bool
    plant: Array
    ctrl: Array
    acc: Array
    prev: Array


#: The columns of :attr:`Trace.prev`.
PrevSlot = slots("PrevSlot", ("command", "direction", "lock_run", "discrete"))
_PV = PrevSlot


@jit_inline
def trace_row(trace: Trace, k: int) -> int:
    """The trace row of sample ``k``: its place in the current block, or 0 (scratch)."""
    return k % trace.plant.shape[0] if trace.record else 0


class World(NamedTuple):
    """What a run happens in, as one struct: the plant, the road, the timing and the sensors.

    Every per-sample function takes it first, so that none takes more than eight arguments.
    """

    plant: PlantKernel
    road: RoadKernel
    timing: Timing
    sensors: SensorKernel  # or a registered sensor model's own kernel type


#: The measurement of one wheel channel in a sample (a row of :attr:`Sample.meas`): what the
#: controller was given, the road segment and the estimator's outputs.  The first four are
#: the :class:`~abslab.core.controllers.base.Measurement`'s speeds, slip and reference.
SAMPLE_FIELDS = ("wheel_speed", "vehicle_speed", "slip", "slip_ref", "segment", "mu_hat",
                 "peak_slip_hat")
SampleSlot = slots("SampleSlot", SAMPLE_FIELDS)
_M = SampleSlot
_F = ForceSlot
_W = WheelSignal
_N_WHEEL = len(WHEEL_SIGNALS)


class Sample(NamedTuple):
    """The explicit state of one sample between :func:`begin_sample` and :func:`finish_sample`.

    One row per wheel channel.

    Attributes
    ----------
    meas
        Channels × :data:`SampleSlot`: each channel's measurement (written by
        :func:`begin_sample` when the sample goes on, so after a run's end it holds the last
        sample's).
    u
        The controllers' commands (written by the driver before :func:`finish_sample`).
    ua
        The applied commands (clipped to the command range).
    drive
        Channels × :data:`~abslab.core.plants.actuators.DriveSlot`: each channel's drive row,
        the applied command and what its actuator made of it (the valves' state and
        pressures), carried from sample to sample.
    forces
        Channels × :data:`~abslab.core.plants.core.ForceSlot`: slip, μ and forces at the
        sample's start (written by the plant's advance).
    """

    meas: Array
    u: Array
    ua: Array
    drive: Array
    forces: Array


def new_sample(n_wheels: int = 1) -> Sample:
    """A zeroed :class:`Sample` for ``n_wheels`` channels."""
    n = int(n_wheels)
    return Sample(np.zeros((n, len(SampleSlot))), np.zeros(n), np.zeros(n),
                  np.zeros((n, len(DriveSlot))), np.zeros((n, len(ForceSlot))))


@jit_inline
def wheel_column(c: int, j: int) -> int:
    """The trace column of channel ``c``'s wheel signal ``j`` (:data:`WheelSignal`)."""
    return N_BODY + c * _N_WHEEL + j


@jit_inline
def sample_start(world: World, x: Array, k: int) -> tuple[int, int]:
    """Before sample ``k``: (``_RUNNING`` or the :class:`RunStatus` that ends the run, segment)."""
    plant, road, timing = world.plant, world.road, world.timing
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return _BAD_STATE, 0
    seg = segment_index(road, k * timing.Ts, x[_X.DISTANCE])
    if state_speed(plant, x) < timing.v_stop:
        return _TERMINATED, seg
    if k == timing.n_max:
        return _TRUNCATED, seg
    return _RUNNING, seg


@jit_inline
def measure(world: World, buf: SensorBuffers, x: Array, k: int, seg: int, c: int,
            meas: Array) -> bool:
    """Write channel ``c``'s view at sample ``k`` into ``meas``; whether it is all finite."""
    plant, road, timing, sensors = world.plant, world.road, world.timing, world.sensors
    w_m, v_m = sense(plant, sensors, buf, c, k, x, timing.Ts)
    lam_m, _ = slip_and_sign(v_m, wheel_radius(plant) * w_m)
    # the controller is never told the road when the estimator is on: its reference
    est = buf.est[c]
    ref = reference_slip(sensors.est, est, k * timing.Ts, timing.Ts, w_m, v_m, lam_m,
                         x[wheel_slots(plant, c)[1]],
                         segment_slip_ref(road, seg, wheel_side(plant, c)))
    meas[_M.WHEEL_SPEED], meas[_M.VEHICLE_SPEED], meas[_M.SLIP] = w_m, v_m, lam_m
    meas[_M.SLIP_REF], meas[_M.SEGMENT] = ref, float(seg)
    if sensors.est.on:
        meas[_M.MU_HAT], meas[_M.PEAK_SLIP_HAT] = est[_ES.MU], est[_ES.PEAK]
    else:
        meas[_M.MU_HAT], meas[_M.PEAK_SLIP_HAT] = 0.0, ref
    return (math.isfinite(lam_m) and math.isfinite(ref) and math.isfinite(w_m)
            and math.isfinite(v_m))


@jit_inline
def sample_begin(world: World, buf: SensorBuffers, x: Array, k: int, sample: Sample) -> int:
    """Start sample ``k``: ``_RUNNING`` (every channel's measurement in ``sample``) or its end.

    Nothing is written when the run ends before measuring (stop speed, horizon, a bad
    state); a non-finite measurement (``BAD_MEASUREMENT``) is left in ``sample.meas``.
    """
    status, seg = sample_start(world, x, k)
    if status != _RUNNING:
        return status
    ok = True
    for c in range(n_wheels(world.plant)):
        ok = measure(world, buf, x, k, seg, c, sample.meas[c]) and ok
    return _RUNNING if ok else _BAD_MEASUREMENT


@jit_inline
def measurement(meas: Array, k: int, ts: float) -> Measurement:
    """The :class:`Measurement` of sample ``k`` from a channel's row of :attr:`Sample.meas`."""
    return Measurement(k * ts, meas[_M.WHEEL_SPEED], meas[_M.VEHICLE_SPEED], meas[_M.SLIP],
                       meas[_M.SLIP_REF])


@jit_inline
def record_start(trace: Trace, k: int, plant: PlantKernel, x: Array, sample: Sample,
                 ts: float) -> None:
    """Write sample ``k``'s trace row as the sample starts (before the plant is advanced)."""
    rows = trace.plant
    row = trace_row(trace, k)
    rows[row, _P.T], rows[row, _P.Y], rows[row, _P.DISTANCE] = k * ts, x[_X.Y], x[_X.DISTANCE]
    rows[row, _P.V_CAR] = state_speed(plant, x)
    n = n_wheels(plant)
    base = N_BODY + n * _N_WHEEL
    for j in range(rows.shape[1] - base):  # the plant's own body signals, if it has any
        rows[row, base + j] = x[body_slot(plant, j)]
    for c in range(n):
        i_w, i_t, _ = wheel_slots(plant, c)
        meas = sample.meas[c]
        rows[row, wheel_column(c, _W.OMEGA_WHEEL)] = x[i_w]
        rows[row, wheel_column(c, _W.TORQUE)] = x[i_t]
        rows[row, wheel_column(c, _W.V_WHEEL)] = wheel_radius(plant) * x[i_w]
        rows[row, wheel_column(c, _W.COMMAND)] = sample.u[c]
        rows[row, wheel_column(c, _W.COMMAND_APPLIED)] = sample.ua[c]
        rows[row, wheel_column(c, _W.SURFACE)] = meas[_M.SEGMENT]
        rows[row, wheel_column(c, _W.OMEGA_MEAS)] = meas[_M.WHEEL_SPEED]
        rows[row, wheel_column(c, _W.V_MEAS)] = meas[_M.VEHICLE_SPEED]
        rows[row, wheel_column(c, _W.SLIP_MEAS)] = meas[_M.SLIP]
        rows[row, wheel_column(c, _W.SLIP_REF)] = meas[_M.SLIP_REF]
        rows[row, wheel_column(c, _W.MU_HAT)] = meas[_M.MU_HAT]
        rows[row, wheel_column(c, _W.PEAK_SLIP_HAT)] = meas[_M.PEAK_SLIP_HAT]
        rows[row, wheel_column(c, _W.VALVE)] = sample.drive[c, DriveSlot.DISCRETE]
        rows[row, wheel_column(c, _W.INLET_OPEN)] = sample.drive[c, DriveSlot.INLET_OPEN]
        rows[row, wheel_column(c, _W.OUTLET_OPEN)] = sample.drive[c, DriveSlot.OUTLET_OPEN]


@jit_inline
def record_forces(trace: Trace, k: int, c: int, forces: Array) -> None:
    """Write channel ``c``'s slip, μ and forces at sample ``k``'s start into its trace row."""
    rows = trace.plant
    row = trace_row(trace, k)
    rows[row, wheel_column(c, _W.SLIP)] = forces[_F.SLIP]
    rows[row, wheel_column(c, _W.MU)] = forces[_F.MU]
    rows[row, wheel_column(c, _W.FN)] = forces[_F.FN]
    rows[row, wheel_column(c, _W.FT)] = forces[_F.FT]


@jit_inline
def accumulate(trace: Trace, c: int, seg: int, k: int, sample: Sample, speed: float,
               span: float) -> None:
    """Add channel ``c``'s sample ``k`` to its segment ``seg``'s accumulators (:data:`AccSlot`).

    From ``sample``: the error (reference minus slip), the slip, the asked and the applied
    command (a clamped one counts as saturated) and the actuator's discrete state;
    ``speed`` is the car's true speed at the sample's start, ``span`` the command range's
    width (for what counts as a reversal).
    """
    acc = trace.acc[c]
    prev = trace.prev[c]
    slip = sample.forces[c, _F.SLIP]
    error = sample.meas[c, _M.SLIP_REF] - slip
    ua = sample.ua[c]
    discrete = sample.drive[c, DriveSlot.DISCRETE]
    acc[seg, _A.SAMPLES] += 1.0
    acc[seg, _A.ABS_ERROR] += abs(error)
    acc[seg, _A.SQ_ERROR] += error * error
    run = 0.0
    if slip > LOCKUP_SLIP:
        acc[seg, _A.LOCKUP_SAMPLES] += 1.0
        if speed > LOCK_SPEED:
            acc[seg, _A.LOCK_FAST_SAMPLES] += 1.0
            run = prev[_PV.LOCK_RUN] + 1.0
    prev[_PV.LOCK_RUN] = run
    acc[seg, _A.LONGEST_LOCK_FAST] = max(acc[seg, _A.LONGEST_LOCK_FAST], run)
    if k > 0:
        du = ua - prev[_PV.COMMAND]
        acc[seg, _A.COMMAND_TV] += abs(du)
        if abs(du) > (REVERSAL_TOL * span if math.isfinite(span) else 0.0):
            move = 1.0 if du > 0.0 else -1.0
            if prev[_PV.DIRECTION] != 0.0 and move != prev[_PV.DIRECTION]:
                acc[seg, _A.REVERSALS] += 1.0
            prev[_PV.DIRECTION] = move
        if discrete != prev[_PV.DISCRETE]:
            acc[seg, _A.SWITCHES] += 1.0
    asked = sample.u[c]
    if abs(asked - ua) > SATURATION_TOL * max(1.0, abs(ua)):  # clamped to the plant's range
        acc[seg, _A.SATURATED_SAMPLES] += 1.0
    prev[_PV.COMMAND] = ua
    prev[_PV.DISCRETE] = discrete


@jit_inline
def sample_finish(world: World, x: Array, k: int, sample: Sample, trace: Trace) -> int:
    """Apply the commands ``sample.u`` to sample ``k``: advance ``x``, record, accumulate.

    The plant is advanced by its own advance (a one-wheel plant: by
    :func:`~abslab.core.plants.core.stable_substeps` RK4 steps, more than ``timing.substeps``
    only where the wheel dynamics are stiff, near standstill).  Returns ``_RUNNING``;
    ``RunStatus.BAD_COMMAND`` for a non-finite command (nothing done); or a failed
    plausibility check (the sample is recorded first): ``ENERGY_GAIN`` if the kinetic energy
    rose by more than :data:`ENERGY_RTOL` (relative), ``CAR_REVERSED`` or ``WHEEL_REVERSED``
    for a sign change within one RK4 step (see :class:`~abslab.core.plants.core.Advance`).
    """
    plant, road, timing = world.plant, world.road, world.timing
    n = n_wheels(plant)
    for c in range(n):
        if not math.isfinite(sample.u[c]):
            return _BAD_COMMAND
    direct = actuator_direct(plant.actuator)  # the command is the torque at once
    t = k * timing.Ts
    phase = float(k % timing.every)  # the sample's place in the control period
    for c in range(n):
        sample.ua[c] = min(max(sample.u[c], plant.u_min), plant.u_max)
    coordinate_channels(plant, t, x, sample.ua, timing.Ts)  # a car's driver and axle logic
    for c in range(n):
        ua = sample.ua[c]
        i_t = wheel_slots(plant, c)[1]
        if direct:
            x[i_t] = ua
        # the actuator's sample: the command, then what it makes of it (the valves' state),
        # in its own units (a smaller rear caliper: the torque over its gain)
        gain = brake_gain(plant, c)
        sample.drive[c, DriveSlot.COMMAND] = ua / gain
        sample.drive[c, DriveSlot.PERIOD] = float(timing.every)
        sample.drive[c, DriveSlot.PHASE] = phase
        actuator_hold(plant.actuator, sample.drive[c], t, x[i_t] / gain, timing.Ts)
    seg = int(sample.meas[0, _M.SEGMENT])
    record_start(trace, k, plant, x, sample, timing.Ts)
    energy0 = state_energy(plant, x)
    speed0 = state_speed(plant, x)
    y_rev, w_rev = advance_plant(plant, road, seg, x, sample.drive, timing.Ts,
                                 timing.substeps, sample.forces)
    span = plant.u_max - plant.u_min
    for c in range(n):
        record_forces(trace, k, c, sample.forces[c])
        accumulate(trace, c, seg, k, sample, speed0, span)
    # plausibility: no energy source while braking, no reversal within an RK4 step
    if state_energy(plant, x) > energy0 * (1.0 + ENERGY_RTOL) + 1e-12:
        return _ENERGY_GAIN
    if y_rev:
        return _CAR_REVERSED
    if w_rev:
        return _WHEEL_REVERSED
    return _RUNNING


# The compiled loop inlines the two halves of a sample (:func:`sample_begin`,
# :func:`sample_finish`); a driver in Python calls them as these kernels.  numba passes a
# struct argument as its flattened fields (a World is 121 of them, a sample's call about 210
# in all): the two calls per sample had cost the loop about half its time (issue 37,
# benchmarks/bench_stages.py).
@kernel
def begin_sample(world: World, buf: SensorBuffers, x: Array, k: int, sample: Sample) -> int:
    """:func:`sample_begin`, compiled on its own: for drivers in Python."""
    return sample_begin(world, buf, x, k, sample)


@kernel
def finish_sample(world: World, x: Array, k: int, sample: Sample, trace: Trace) -> int:
    """:func:`sample_finish`, compiled on its own: for drivers in Python."""
    return sample_finish(world, x, k, sample, trace)


@jit_inline
def samples_done(k: int, status: int) -> int:
    """The samples done when sample ``k`` ended with ``status`` (``k + 1`` if it was kept)."""
    if status == _RUNNING or (status >= 0 and KEEPS_SAMPLE[status]):
        return k + 1
    return k


@jit_inline
def block_ends(timing: Timing, k: int, k0: int) -> bool:
    """Whether the loop, started at ``k0``, must pause before sample ``k`` (a new block)."""
    return timing.block > 0 and k != k0 and k % timing.block == 0


@jit_inline
def advance_sample(world: World, buf: SensorBuffers, specs: Any, x: Array, k: int,
                   sample: Sample, trace: Trace) -> int:
    """One whole sample ``k``: begin, step each channel's compiled controller, finish.

    ``specs`` holds one controller spec per channel; returns the sample's status.  The
    controllers are stepped once per control period (``timing.every`` samples, with the
    period as their ``Ts``); in between their commands and signals are held.
    """
    status = sample_begin(world, buf, x, k, sample)
    if status != _RUNNING:
        return status
    timing = world.timing
    ts = timing.Ts
    row = trace_row(trace, k)
    if k % timing.every == 0:
        ctx = StepContext(ts * timing.every, world.plant.u_min, world.plant.u_max)
        for c in range(len(specs)):
            sample.u[c] = controller_step(specs[c], measurement(sample.meas[c], k, ts), ctx,
                                          trace.ctrl[c], row)
    else:
        hold_signals(trace, row)
    return sample_finish(world, x, k, sample, trace)


@jit_inline
def hold_signals(trace: Trace, row: int) -> None:
    """Copy the controllers' signals of the row before ``row`` into it (a held sample).

    The row before row 0 of a block is the block's last row: the trace array is reused from
    block to block, so it still holds the previous block's last sample.
    """
    if not trace.record:
        return
    prev = row - 1 if row > 0 else trace.ctrl.shape[1] - 1
    for c in range(trace.ctrl.shape[0]):
        for j in range(trace.ctrl.shape[2]):
            trace.ctrl[c, row, j] = trace.ctrl[c, prev, j]


def _run_loop(world: World, buf: SensorBuffers, specs: Any, x: Array, sample: Sample,
              trace: Trace, k0: int) -> tuple[int, int]:
    """The run from sample ``k0``, compiled.  Returns (samples done, :class:`RunStatus`).

    ``specs`` holds one compiled controller per wheel channel (a tuple of one type).  ``x``
    is advanced in place; ``trace`` gets the signals and the metrics.  Returns ``_PAUSED``
    at the end of a block (see :class:`Timing`); called again with ``k0`` = the samples done,
    it goes on.
    """
    k = k0
    while True:
        if block_ends(world.timing, k, k0):
            return k, _PAUSED
        status = advance_sample(world, buf, specs, x, k, sample, trace)
        k = samples_done(k, status)
        if status != _RUNNING:
            return k, status


#: The compiled loop, cached on disk, for the built-in controllers' specs.
run_loop = kernel(_run_loop)
#: The same loop, compiled afresh in each process, for controllers defined outside abslab.
run_loop_uncached = kernel(_run_loop, cache=False)


def is_builtin_world(world: World) -> bool:
    """Whether the plant and the sensors are abslab's own: their loops may be cached on disk.

    A cache index that named a type from outside abslab could not be loaded by a later
    process without that module; such types run on :func:`uncached_loop_functions`.
    """
    return is_builtin_plant(world.plant) and is_builtin_sensor(world.sensors)


def uncached_loop_functions() -> tuple[Any, Any, Any]:
    """``(run_loop, begin_sample, finish_sample)`` compiled afresh in this process.

    For a plant or sensor model defined outside abslab: none of them, nor anything they
    call, enters the disk cache, whose index would otherwise name a type a later process
    could not load.
    """
    begin, finish = uncached(begin_sample), uncached(finish_sample)
    step = uncached(advance_sample, sample_begin=begin, sample_finish=finish)
    return uncached(run_loop, advance_sample=step), begin, finish


class WallLimitReached(BaseException):
    """Raised in a Python controller's call that is still running at the run's wall limit.

    A :class:`BaseException`, so that a controller's own ``except Exception`` cannot swallow
    it.
    """


class _Watchdog:
    """Interrupts a Python controller call that runs past ``deadline`` (``time.monotonic``).

    While :attr:`inside` is set (the loop is in a controller's code) and the deadline has
    passed, a thread raises :class:`WallLimitReached` in the simulating thread, once
    (``PyThreadState_SetAsyncExc``: CPython delivers it at that thread's next Python
    instruction).  ``inside`` is changed under :attr:`lock`, so the exception is set only
    while the loop is in a controller call.  Without a finite deadline no thread starts.
    """

    POLL = 0.05  # [s]

    def __init__(self, deadline: float) -> None:
        self.deadline = deadline
        self.inside = False
        self.k = 0  # the sample in progress
        self.lock = threading.Lock()
        self._target = threading.get_ident()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        if math.isfinite(deadline):
            self._thread = threading.Thread(target=self._watch, daemon=True,
                                            name="abslab-wall-limit")
            self._thread.start()

    def _watch(self) -> None:
        while not self._done.wait(self.POLL):
            with self.lock:
                if self.inside and time.monotonic() > self.deadline:
                    _async_raise(self._target, WallLimitReached)
                    return

    def stop(self) -> None:
        """End the watch and clear an exception set but not yet delivered."""
        self._done.set()
        if self._thread is not None:
            self._thread.join()
            _async_raise(self._target, None)

    @property
    def watching(self) -> bool:
        """Whether there is a deadline to watch."""
        return self._thread is not None

    @property
    def expired(self) -> bool:
        """Whether the deadline has passed."""
        return time.monotonic() > self.deadline


def _async_raise(thread_id: int, exc: type[BaseException] | None) -> None:
    import ctypes

    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id),
                                               ctypes.py_object(exc) if exc else None)


def _python_loop(world: World, buf: SensorBuffers, controllers: list[Controller], x: Array,
                 sample: Sample, trace: Trace, k0: int,
                 deadline: float = math.inf) -> tuple[int, int, str]:
    """:func:`run_loop` with the controllers (one per channel) stepped from Python.

    Returns (samples done, :class:`RunStatus`, detail).  A controller that raises, or returns
    anything but a real number, ends the run as failed, with the samples before kept and the
    detail naming the exception or the value.  Past ``deadline`` (``time.monotonic``) the
    run ends with ``WALL_LIMIT``: before its next sample, or in a controller call that has
    not returned (that sample is not kept).
    """
    dog = _Watchdog(deadline)
    result = None
    try:
        try:
            result = _python_samples(world, buf, controllers, x, sample, trace, k0, dog)
        finally:
            dog.stop()  # after it nothing is pending: every delivery lands in this try
    except WallLimitReached:
        pass
    return result if result is not None else (dog.k, int(RunStatus.WALL_LIMIT), "")


def _python_samples(world: World, buf: SensorBuffers, controllers: list[Controller], x: Array,
                    sample: Sample, trace: Trace, k0: int, dog: _Watchdog) -> tuple[int, int, str]:
    k = k0
    watched = dog.watching  # no limit: no lock or clock on the per-sample path
    ncols = [len(getattr(ctl, "signal_names", ())) for ctl in controllers]
    timing = world.timing
    begin, finish = ((begin_sample, finish_sample) if is_builtin_world(world)
                     else uncached_loop_functions()[1:])
    while True:
        dog.k = k
        if block_ends(timing, k, k0):
            return k, _PAUSED, ""
        if watched and dog.expired:
            return k, int(RunStatus.WALL_LIMIT), ""
        status = begin(world, buf, x, k, sample)
        if status != _RUNNING:
            return k, status, ""
        if k % timing.every:  # within the control period: the commands are held
            if trace.record:  # as hold_signals does in the compiled loop
                row = trace_row(trace, k)
                trace.ctrl[:, row] = trace.ctrl[:, row - 1 if row else -1]
            status = finish(world, x, k, sample, trace)
            k = samples_done(k, status)
            if status != _RUNNING:
                return k, status, ""
            continue
        for c, controller in enumerate(controllers):
            try:
                if watched:
                    with dog.lock:
                        dog.inside = True
                try:
                    raw = controller.step(measurement(sample.meas[c], k, timing.Ts))
                    sig = (np.asarray(controller.signals(), dtype=float).reshape(-1)
                           if ncols[c] else None)
                finally:
                    if watched:
                        with dog.lock:
                            dog.inside = False
                if sig is not None:
                    if sig.size != ncols[c]:  # would broadcast one value into every column
                        return k, int(RunStatus.CONTROLLER_ERROR), (
                            f"{type(controller).__name__}.signals() returned {sig.size} "
                            f"values for its {ncols[c]} signal_names")
                    trace.ctrl[c, trace_row(trace, k), :ncols[c]] = sig
            except Exception as exc:  # the run fails with its samples kept, the cause named
                return k, int(RunStatus.CONTROLLER_ERROR), f"{type(exc).__name__}: {exc}"
            u = command_value(raw)
            if u is None:
                return k, int(RunStatus.BAD_COMMAND_TYPE), (
                    f"{type(controller).__name__}.step returned {short_repr(raw)} "
                    f"({type(raw).__name__})")
            sample.u[c] = u
        status = finish(world, x, k, sample, trace)
        k = samples_done(k, status)
        if status != _RUNNING:
            return k, status, ""


def command_value(raw: object) -> float | None:
    """``raw`` as a command if it is a real number (Python or NumPy), else ``None``.

    Booleans, strings (even "5"), complex numbers, arrays and ``None`` are not commands: the
    simulator refuses them rather than guess.
    """
    if isinstance(raw, bool | np.bool_) or not isinstance(raw, numbers.Real):
        return None
    try:
        return float(raw)
    except OverflowError:  # an integer beyond any double (10**400): a non-finite command
        return math.inf if str(raw).lstrip()[:1] != "-" else -math.inf


def check_seed(seed: object) -> int | None:
    """A run's seed: an integer >= 0 or None; a one-line error naming it otherwise."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)
                             or int(seed) < 0):
        raise ConfigError(f"seed = {seed!r}: must be an integer >= 0 (or None: fresh noise)")
    return None if seed is None else int(seed)


def run_settings(*, speed: float, slip0: float, Ts: float, substeps: int, t_max: float,
                 v_stop: float, wall_limit: float | None = None,
                 control_period: float | None = None) -> tuple[SimConfig, InitialConfig]:
    """A run's timing and initial state, checked against the scenario file's ranges.

    The same models, and so the same ranges and messages, as the ``[sim]`` and ``[initial]``
    tables; ``v_stop`` must also be below the initial speed.
    """
    sim = SimConfig(Ts=Ts, substeps=substeps, t_max=t_max, v_stop=v_stop, wall_limit=wall_limit,
                    control_period=control_period)
    init = InitialConfig(speed=speed, slip=slip0)
    if sim.v_stop >= init.speed:
        raise ConfigError(f"sim.v_stop = {sim.v_stop}: must be below initial.speed = "
                          f"{init.speed}")
    return sim, init


def simulate(
    plant: Plant,
    road: RoadProfile,
    controller: Controller | Sequence[Controller],
    *,
    sensors: SensorModel | None = None,
    sensing: SensingPreset | None = None,
    speed: float,
    slip0: float = 0.0,
    Ts: float = 5e-4,
    substeps: int = 4,
    t_max: float = 5.0,
    v_stop: float = 0.5,
    seed: int | None = 0,
    config: dict[str, object] | None = None,
    compiled: bool = True,
    trace: bool = True,
    wall_limit: float | None = None,
    control_period: float | None = None,
) -> Result:
    """Run one closed-loop braking manoeuvre.

    Parameters
    ----------
    plant, road, controller
        The plant, the road profile and the controller (reset here).  A plant with several
        wheel channels takes one controller per wheel (a sequence in the order of
        ``plant.wheel_names``), or one controller that is copied for each wheel.
    sensors
        What the measurements go through; default ideal (the paper's assumption).
    sensing
        Or a sensing preset by name, ``"ideal"``, ``"realistic"`` or ``"production"``
        (:data:`abslab.core.sensors.SENSING_PRESETS`), as ``--sensing`` on the command line;
        give ``sensors`` or ``sensing``, not both.
    speed
        Initial car (road-wheel rim) speed [m/s].
    slip0
        Initial slip in [0, 1).
    Ts
        Sampling period of the controller [s].
    substeps
        RK4 steps per sample (≥ 1).
    t_max
        Longest simulated time [s]; the run is *truncated* there.
    v_stop
        The run *terminates* when the car's rim speed falls below this [m/s]; must be below
        ``speed``.
    seed
        Seed of the run's random generator (sensor noise; handed to the controller).
    config
        Plain-data description stored in the result's manifest.
    compiled
        Use the compiled loop when the controller supports it (built-in controllers do);
        ``False`` steps the controller from Python (same results, slower).
    trace
        Record every signal of every sample; ``False`` keeps only the metrics accumulated
        during the run (``Result.summary``; no per-sample memory).
    wall_limit
        Wall-clock limit of the run [s] (``sim.wall_limit``); ``None``: none for a compiled
        run, :data:`PYTHON_WALL_LIMIT` (10 min) for a controller stepped from Python.  It counts
        from this call, compiling included.  The run fails there with its samples kept
        (:attr:`RunStatus.WALL_LIMIT`).  It is checked before
        each sample of a controller stepped from Python, and a Python controller call that
        has not returned by then is interrupted (an exception raised in its thread, which
        takes effect at its next Python instruction: a call blocked in C, a ``sleep``, ends
        first); the compiled loop is checked between its blocks of
        :data:`BLOCK` samples when it pauses (a traced or noisy run).
    control_period
        The ECU's control period [s] (``sim.control_period``), a whole multiple of ``Ts``:
        the controller is reset with it as its ``Ts``, stepped at every period's first sample
        and its command (and signals) held over the period's samples; the plant, sensors and
        estimator keep the sample ``Ts``.  ``None``: ``Ts`` (every sample).

    Returns
    -------
    Result
        Every plant signal of :data:`PLANT_SIGNALS` and the controller's internal signals
        (prefixed ``ctrl.``) at each sampling instant, and the run's accumulated metrics.
    """
    if sensing is not None:
        if sensors is not None:
            raise ConfigError(f"sensing = {sensing!r}: give sensors= or sensing=, not both")
        sensors = SensorModel(preset=sensing)
    check_run_objects(plant, road, sensors)
    sim, init = run_settings(speed=speed, slip0=slip0, Ts=Ts, substeps=substeps, t_max=t_max,
                             v_stop=v_stop, wall_limit=wall_limit,
                             control_period=control_period)
    Ts, substeps, t_max, v_stop = sim.Ts, sim.substeps, sim.t_max, sim.v_stop
    every = sim.control_every
    started = time.monotonic()
    speed, slip0 = init.speed, init.slip
    rng = np.random.default_rng(check_seed(seed))
    n_max = sim.n_samples
    n_ch = plant.n_wheels
    controllers = wheel_controllers(controller, plant)
    sensor_model = sensors or SensorModel()
    block = min(n_max, BLOCK)
    paused = (trace or sensor_model.noisy) and n_max > block
    timing = Timing(float(Ts), int(substeps), int(n_max), float(v_stop),
                    block if paused else 0, every)
    buf = sensor_model.buffers(block, rng, n_ch, plant.channel_loads())
    for ctl in controllers:
        _reset_controller(ctl, Ts * every, plant.command_range, rng)
    road_k = road.kernel()
    check_stiffness(plant, road_k, Ts, v_stop, speed, substeps)
    x = plant.settle(plant.initial_state(speed, slip0), road_k)
    # any object with reset() and step() is a controller: signal names are optional
    ctrl_names = [tuple(getattr(ctl, "signal_names", ())) for ctl in controllers]
    if trace:
        check_trace_memory(plant, n_max, n_ch * max(map(len, ctrl_names), default=1))
    rows = block if trace else 1
    out = new_trace(bool(trace), rows, max(map(len, ctrl_names)), len(road.names), n_ch,
                    len(plant.body_signals))
    specs = compiled_specs(controllers) if compiled else None
    # a controller stepped from Python may never return: it gets a limit even if none is set
    wall_limit = (sim.wall_limit if sim.wall_limit is not None or specs is not None
                  else PYTHON_WALL_LIMIT)
    deadline = math.inf if wall_limit is None else started + wall_limit
    plant_k = plant.kernel
    sens_k = sensor_model.kernel(estimator_nominal(plant))
    world = World(plant_k, road_k, timing, sens_k)
    plant_functions(type(plant_k))  # a plant kernel nobody registered fails here, by name
    sensor_functions(type(sens_k))  # and a sensor kernel
    loop = ((run_loop if specs is None or is_builtin_spec(specs[0]) else run_loop_uncached)
            if is_builtin_world(world) else uncached_loop_functions()[0])
    sample = new_sample(n_ch)
    blocks: list[tuple[Array, Array]] = []  # the traces of the finished blocks
    k, detail = 0, ""
    while True:
        if specs is not None:
            k, code = loop(world, buf, specs, x, sample, out, k)
        else:
            k, code, detail = _python_loop(world, buf, controllers, x, sample, out, k, deadline)
        if code == _PAUSED and time.monotonic() > deadline:
            code = int(RunStatus.WALL_LIMIT)
        if code != _PAUSED:
            break
        if trace:
            blocks.append((out.plant.copy(), out.ctrl.copy()))
        sensor_model.draw_noise(buf, rng)
    k, status = int(k), RunStatus(int(code))
    if status is RunStatus.BAD_STATE:
        detail = str(x.tolist())
    elif status is RunStatus.WALL_LIMIT:
        detail = f"{wall_limit:g} s" + (
            "" if sim.wall_limit is not None else
            " (the default for a controller stepped from Python; set sim.wall_limit)")
    reason = (f"{status.message} at t = {k * Ts:.6g} s" + (f": {detail}" if detail else "")
              if status.message else "")
    signals: dict[str, Array] = {}
    vectors: dict[str, Array] = {}
    layouts: dict[str, dict[str, Any]] = {}
    if trace:
        rest = k - len(blocks) * rows
        if blocks:
            plant_rows = np.concatenate([b[0] for b in blocks] + [out.plant[:rest]])
            ctrl_rows = np.concatenate([b[1] for b in blocks] + [out.ctrl[:, :rest]], axis=1)
        else:  # one block: its rows as they are (trace_signals copies them column-major)
            plant_rows, ctrl_rows = out.plant[:rest], out.ctrl[:, :rest]
        signals = trace_signals(plant, plant_rows, ctrl_rows, ctrl_names)
        vectors, layouts = trace_vectors(plant, controllers, ctrl_names, signals)
    return Result(
        signals=signals, status=status.outcome, t_end=k * Ts,  # type: ignore[arg-type]
        final_state=x.copy(), config=config or {}, seed=seed, reason=reason,
        surface_names=road.names,
        accumulated=accumulated_metrics(out.acc, plant.wheel_names),
        n_samples=k, Ts=float(Ts),
        command_range=(float(plant.command_range[0]), float(plant.command_range[1])),
        vectors=vectors, vector_layouts=layouts,
    )


def trace_vectors(plant: Plant, controllers: list[Controller],
                  ctrl_names: list[tuple[str, ...]], signals: dict[str, Array]
                  ) -> tuple[dict[str, Array], dict[str, dict[str, Any]]]:
    """The controllers' vector-valued signals (``signal_vectors``) as samples × size arrays.

    Where a vector's columns lie side by side in the controller's signal block (as θ's do),
    the array is a view of that block (no copy); else a copy, and its columns in ``signals``
    become views into it.  Returns the arrays and their layouts, by ``ctrl.<name>``
    (``ctrl.<name>.<wheel>`` with several wheels).  A layout holds ``final``, the vector at
    the run's end, where the controller has it as the attribute ``name`` (the scheme's
    ``theta``): the rows are sampled before each sample's update, so the last row is one
    update behind.
    """
    vectors: dict[str, Array] = {}
    layouts: dict[str, dict[str, Any]] = {}
    for c, ctl in enumerate(controllers):
        suffix = "" if plant.n_wheels == 1 else f".{plant.wheel_names[c]}"
        for name, meta in getattr(ctl, "signal_vectors", {}).items():
            cols = [f"ctrl.{n}{suffix}" for n in meta["columns"]]
            missing = [n for n in meta["columns"] if n not in ctrl_names[c]]
            if missing:
                raise ValueError(f"{type(ctl).__name__}.signal_vectors[{name!r}]: columns "
                                 f"{missing} are not among its signal_names")
            first, last = signals[cols[0]], signals[cols[-1]]
            base = first.base
            idx = [ctrl_names[c].index(n) for n in meta["columns"]]
            if (base is not None and base is last.base and base.ndim == 2
                    and idx == list(range(idx[0], idx[0] + len(idx)))):
                arr = base[:, idx[0]:idx[0] + len(idx)]
            else:
                arr = np.asfortranarray(np.column_stack([signals[n] for n in cols]))
                for j, n in enumerate(cols):
                    signals[n] = arr[:, j]
            key = f"ctrl.{name}{suffix}"
            vectors[key] = arr
            layouts[key] = {**meta, "columns": cols}
            # the recorded rows hold the state *before* each sample's update: the state the
            # run ends with (θ after the last learning step) comes from the controller
            final = getattr(ctl, name, None)
            if final is not None and np.shape(final) == (len(cols),):
                layouts[key]["final"] = [float(v) for v in np.asarray(final, dtype=float)]
    return vectors, layouts


def _reset_controller(ctl: Controller, Ts: float, command_range: tuple[float, float],
                      rng: np.random.Generator) -> None:
    """``ctl.reset(...)``; a user's reset that fails is said as its, in one line.

    ``def reset(self)`` (no keywords) was an "internal error: TypeError" naming no controller.
    """
    try:
        ctl.reset(Ts=Ts, command_range=command_range, rng=rng)
    except AbslabError:
        raise
    except Exception as exc:
        raise ConfigError(f"controller {type(ctl).__name__}: reset(*, Ts, command_range, rng) "
                          f"raised {type(exc).__name__}: {' '.join(str(exc).split())}"
                          ) from exc


def check_run_objects(plant: object, road: object, sensors: object) -> None:
    """A one-line error for a run's objects of the wrong type (a name where an object goes).

    ``simulate("inteco", ...)`` raised ``AttributeError: 'str' object has no attribute
    'n_wheels'`` from inside the loop.
    """
    for name, value, kind, example in (
            ("plant", plant, Plant, "IntecoRig() or build_plant(scenario)"),
            ("road", road, RoadProfile, "RoadProfile.constant('dry-asphalt')"),
            ("sensors", sensors, SensorModel, "SensorModel() or None")):
        if not (isinstance(value, kind) or (name == "sensors" and value is None)):
            raise TypeError(f"{name} = {short_repr(value)}: must be a {kind.__name__} "
                            f"object, e.g. {example}")


def wheel_controllers(controller: Controller | Sequence[Controller],
                      plant: Plant) -> list[Controller]:
    """One controller per wheel channel of ``plant``: those given, or copies of the one given.

    Any object with ``reset()`` and ``step()`` is a controller; anything else is refused
    in one line naming it.
    """
    n = plant.n_wheels
    if isinstance(controller, Sequence) and not isinstance(controller, str):
        given = list(controller)
        if len(given) != n:
            raise ConfigError(f"controller: {len(given)} controllers for the {n} wheel "
                              f"channels of the {plant.name} ({', '.join(plant.wheel_names)})")
    else:
        given = [controller] + [copy.deepcopy(controller) for _ in range(n - 1)]
    for ctl in given:
        if not (callable(getattr(ctl, "reset", None)) and callable(getattr(ctl, "step", None))):
            raise TypeError(f"controller = {short_repr(ctl)}: must be a controller (an object "
                            "with reset() and step(), e.g. Constant(10.0))")
    return given


def compiled_specs(controllers: list[Controller]) -> tuple[Any, ...] | None:
    """The controllers' compiled specs, one per channel, or ``None``: step them from Python.

    Compiled only when every controller has one, none overrides ``step`` below it, and all
    are of one type (one compiled loop steps them all).
    """
    if not all(hasattr(ctl, "compiled_spec") and not _step_overridden(ctl)
               for ctl in controllers):
        return None
    specs = tuple(ctl.compiled_spec() for ctl in controllers)
    if len(specs) > 1:
        import numba

        typeof: Any = numba.typeof
        if len({typeof(sp) for sp in specs}) != 1:  # e.g. networks of other sizes
            return None
    return specs


def signal_columns(plant: Plant) -> dict[str, int]:
    """The recorded plant signals by name and their trace columns (:data:`PlantSignal`).

    A one-wheel run's in the order of :data:`PLANT_SIGNALS`; with several wheels, the body's,
    then each wheel's as ``<signal>.<wheel>``.  ``y`` is named per plant.
    """
    def name(n: str) -> str:
        return plant.y_name if n == "y" else n

    if plant.n_wheels == 1:
        return {name(n): int(PlantSignal[n.upper()]) for n in PLANT_SIGNALS}
    out = {name(n): i for i, n in enumerate(BODY_SIGNALS)}
    for c, wheel in enumerate(plant.wheel_names):
        out.update({f"{n}.{wheel}": N_BODY + c * _N_WHEEL + j
                    for j, n in enumerate(WHEEL_SIGNALS)})
    base = N_BODY + plant.n_wheels * _N_WHEEL
    out.update({n: base + j for j, n in enumerate(plant.body_signals)})
    return out


def trace_signals(plant: Plant, plant_rows: Array, ctrl_rows: Array,
                  ctrl_names: list[tuple[str, ...]]) -> dict[str, Array]:
    """The recorded signals by name: :func:`signal_columns`, then the controllers'.

    ``ctrl.<name>``, or with several wheels ``ctrl.<name>.<wheel>``.
    """
    # one column-major copy of each block, the signals its columns (views: one copy in all)
    rows = np.asfortranarray(plant_rows)
    out = {n: rows[:, i] for n, i in signal_columns(plant).items()}
    for c, names in enumerate(ctrl_names):
        ctrl = np.asfortranarray(ctrl_rows[c])
        suffix = "" if plant.n_wheels == 1 else f".{plant.wheel_names[c]}"
        out.update({f"ctrl.{n}{suffix}": ctrl[:, i] for i, n in enumerate(names)})
    out.update(plant.derived_signals(out))
    return out


def estimator_nominal(plant: Plant) -> dict[str, float]:
    """The plant's nominal model as the estimator is told it, the wheel's viscous friction too."""
    return plant.estimator_model()


def new_trace(record: bool, rows: int, n_ctrl: int, n_segments: int,
              n_wheels: int = 1, n_body: int = 0) -> Trace:
    """A zeroed :class:`Trace`: ``rows`` rows, ``n_ctrl`` controller columns (≥ 1) per channel.

    ``n_body``: the plant's own body signals (:attr:`Plant.body_signals`), recorded after the
    wheels' columns.
    """
    n = int(n_wheels)
    prev = np.zeros((n, len(PrevSlot)))
    prev[:, PrevSlot.COMMAND] = math.nan
    return Trace(record, np.zeros((rows, N_BODY + n * _N_WHEEL + int(n_body))),
                 np.zeros((n, rows, max(n_ctrl, 1))),
                 np.zeros((n, n_segments, len(AccSlot))), prev)


def accumulated_metrics(acc: Array, wheel_names: Sequence[str] = ("",)) -> dict[str, Any]:
    """The accumulators as plain numbers per segment (see :func:`abslab.core.metrics`).

    With several wheel channels, ``segments`` holds the sums over the wheels and ``wheels``
    each wheel's own, by name.
    """
    def segments(a: Array) -> list[dict[str, float]]:
        return [{f: float(a[s, i]) for i, f in enumerate(ACC_FIELDS)}
                for s in range(a.shape[0])]

    if acc.shape[0] == 1:
        return {"segments": segments(acc[0])}
    total = acc.sum(axis=0)
    total[:, AccSlot.LONGEST_LOCK_FAST] = acc[:, :, AccSlot.LONGEST_LOCK_FAST].max(axis=0)
    return {"segments": segments(total),
            "wheels": {w: {"segments": segments(acc[c])} for c, w in enumerate(wheel_names)}}


def _step_overridden(controller: Controller) -> bool:
    """Whether a subclass redefines ``step`` below the class that gives ``compiled_spec``.

    The compiled loop runs the built-in law, so a subclass that changes ``step`` must be
    stepped from Python, or its change would be silently ignored.
    """
    mro = type(controller).__mro__
    step_owner = next((k for k in mro if "step" in k.__dict__), None)
    spec_owner = next((k for k in mro if "compiled_spec" in k.__dict__), None)
    if step_owner is None or spec_owner is None:
        return False
    return step_owner is not spec_owner and issubclass(step_owner, spec_owner)

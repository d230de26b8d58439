"""Wheel-speed and vehicle-speed sensing, usable with either plant; all off by default.

- Encoder quantization: the wheel angle (and on the rig the road wheel's) is read as an
  integer count, ``counts`` per revolution (the rig has 4,096), and the speed is the simplest
  Euler difference of counts over one sample, as on the rig.
- Tone wheel (``teeth > 0``, the braked wheel; replaces ``counts`` for it): a wheel of
  ``teeth`` teeth whose speed the ECU derives from edge timing, as production ABS does: each
  tooth edge is time-stamped to ``timer`` seconds, the speed is the tooth pitch 2π/teeth over
  the time between the last two edges, held between edges (a staircase updated at the edge
  rate), and bounded by pitch / (time since the last edge) when edges stop coming (a
  slowing or locked wheel).  Edge times are interpolated linearly in the wheel angle within
  the sample.
- White noise: Gaussian, standard deviations ``wheel_noise`` [rad/s] and ``vehicle_noise``
  [m/s], drawn from the run's seeded generator.
- Delay: the controller sees the measurement ``delay`` samples late.
- Vehicle speed: ``"measured"`` (the rig's road-wheel encoder; a ground-speed sensor on the
  quarter car), ``"estimated"``: v̂_k = max(r ω_meas, v̂_{k−1} − a_max Ts), the classic
  reference speed from the wheel with a fixed deceleration bound (exact until the wheel
  slips, an under-estimate while it does), or ``"fused"``: the reference speed of a
  production ECU from the wheel speed and a longitudinal accelerometer
  (:func:`fused_speed`).  Either estimate is the result's ``v_meas``; the true speed stays
  ``v_car``.
- Accelerometer (used by ``"fused"``): it reads a_x + g sin(grade) + offset + noise, with
  a_x the car's true acceleration over the last sample (the backward difference of the true
  speed) and the road ``grade`` (rise over run) felt only by the sensor: the plant is flat,
  so the grade is the reading's error term, as an unmodelled slope is to the ECU.
- Presets (``preset``): ``"ideal"`` (the paper's), ``"realistic"`` (tone wheel, noise, one
  sample of delay, a ground-speed sensor) and ``"production"`` (what a car has: the same tone
  wheel, no ground-speed sensor, the accelerometer and the fused reference speed;
  :data:`SENSING_PRESETS`).  Fields given beside a preset override its values.

Sensor models are plug-ins, as controllers and plants are: :class:`SensorModel` is the
``"standard"`` kind.  Another kind is a subclass with its own ``kind`` literal, kernel type
and compiled ``sense`` (registered with :func:`register_sensor_model` and
:func:`register_sensor_kernel`); ``[sensors] kind = "..."`` picks it in a scenario file
(``tests/toy_sensor.py``; docs/architecture.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numba.extending import overload
from numpy.typing import NDArray
from pydantic import Field, model_validator

from abslab.core._jit import TypeRegistry, jit_inline
from abslab.core.estimator import (
    EstimatorKernel,
    EstimatorSlot,
    NoEstimator,
    PeakEstimator,
    new_state,
)
from abslab.core.kinds import slots
from abslab.core.params import ParamModel, kernel_struct
from abslab.core.plants.core import StateSlot, state_speed, wheel_slots
from abslab.core.plants.kernel import (
    PlantKernel,
    plant_functions,
    sensed_vehicle_speed,
    typed_functions,
    wheel_radius,
)

Array = NDArray[np.float64]

#: The sensor state vector: the previous encoder counts of the wheel and of y, the vehicle
#: speed estimate, and whether a first sample has been taken.
SensorSlot = slots("SensorSlot", ("prev_wheel_count", "prev_y_count", "speed_estimate",
                                  "started", "prev_wheel_angle", "last_edge_t",
                                  "prev_edge_t", "edges", "tone_speed", "prev_true_speed",
                                  "bias_estimate", "filtered_error", "wheel_meas",
                                  "y_meas"))
_S = SensorSlot
_X = StateSlot

#: The vehicle-speed source (``SensorKernel.speed_mode``): a sensor, the wheel with a fixed
#: deceleration bound, or the wheel fused with the accelerometer.
SPEED_MEASURED, SPEED_ENVELOPE, SPEED_FUSED = 0, 1, 2
_SPEED_MODES = {"measured": SPEED_MEASURED, "estimated": SPEED_ENVELOPE, "fused": SPEED_FUSED}
#: Standard gravity [m/s²], for the accelerometer's grade term.
GRAVITY = 9.81

#: The named sensing presets (``[sensors] preset``): the fields each sets.  ``production`` is
#: what a car's ABS ECU has (docs/production.md): a 48-tooth tone wheel (Toyota, Hyundai
#: service manuals) with edge timing, 0.3 rad/s of noise and one sample of delay; no
#: ground-speed sensor; a longitudinal accelerometer with 0.05 m/s² of noise, an offset of
#: 0.05 m/s² (a MEMS sensor after the ECU's temperature compensation) and a 2 % grade the
#: plant does not have (the error an unmodelled slope makes), of which the ECU learnt 90 %
#: while the car cruised before the stop (0.025 m/s² left); the fused reference speed.
#: The names of :data:`SENSING_PRESETS`, as a type.
SensingPreset = Literal["ideal", "realistic", "production"]

SENSING_PRESETS: dict[str, dict[str, Any]] = {
    "ideal": {},
    "realistic": {"teeth": 48, "wheel_noise": 0.3, "vehicle_noise": 0.05, "delay": 1},
    "production": {"teeth": 48, "wheel_noise": 0.3, "delay": 1, "vehicle_speed": "fused",
                   "accel_noise": 0.05, "accel_offset": 0.05, "grade": 0.02,
                   "accel_calibration": 0.9},
}


class SensorModel(ParamModel):
    """What the controller's measurements go through (defaults: ideal, as in the paper)."""

    error_prefix: ClassVar[str] = "sensors"
    kind: Literal["standard"] = Field(
        "standard", description="the sensor model (a registered kind; see SENSOR_MODELS)")
    counts: int = Field(0, ge=0, le=1_000_000,
                        description="encoder counts per revolution; 0: exact speeds")
    teeth: int = Field(0, ge=0, le=1000,
                       description="tone-wheel teeth of the braked wheel; 0: no tone wheel")
    timer: float = Field(1e-6, gt=0, le=1e-3,
                         description="resolution of the tone wheel's edge time stamps [s]")
    # bounded where the signal drowns (issue 33: unbounded): 100 rad/s is 30 m/s at a car's
    # rim, 20 m/s beside a run's speed of at most 150 m/s
    wheel_noise: float = Field(0.0, ge=0, le=100, description="wheel-speed noise std [rad/s]")
    vehicle_noise: float = Field(0.0, ge=0, le=20, description="vehicle-speed noise std [m/s]")
    delay: int = Field(0, ge=0, le=1000, description="measurement delay [samples]")
    preset: SensingPreset | None = Field(
        None, description="a named sensing preset (SENSING_PRESETS); fields given beside it "
                          "override its values")
    vehicle_speed: Literal["measured", "estimated", "fused"] = Field(
        "measured", description="vehicle speed from a sensor, estimated from the wheel with a "
                                "fixed deceleration bound, or fused from the wheel and the "
                                "accelerometer")
    max_decel: float = Field(12.0, gt=0, le=100,
                             description="deceleration bound of the speed estimate [m/s^2]")
    accel_noise: float = Field(0.0, ge=0, le=10,
                               description="accelerometer noise std [m/s^2]")
    accel_offset: float = Field(0.0, ge=-5, le=5, description="accelerometer offset [m/s^2]")
    grade: float = Field(0.0, ge=-0.3, le=0.3,
                         description="road grade the accelerometer feels (rise/run) [-]")
    accel_calibration: float = Field(
        0.0, ge=0, le=1, description="fraction of the accelerometer's constant error (offset "
                                     "and grade) the ECU learnt while the car cruised before "
                                     "the stop: the fused estimate's initial bias [-]")
    fusion_gain: float = Field(
        10.0, gt=0, le=1000, description="fused estimate: rate of its pull towards a "
                                         "free-rolling wheel [1/s]")
    fusion_pull_up: float = Field(
        0.02, gt=0, le=10, description="fused estimate: time constant of the pull-up to a "
                                       "wheel faster than the estimate [s]")
    fusion_trust_slip: float = Field(
        0.01, ge=0, le=0.2, description="fused estimate: the wheel is trusted as free rolling "
                                        "when it is within this slip of the estimate [-]")
    fusion_filter: float = Field(
        0.01, gt=0, le=1, description="fused estimate: time constant of the low-pass on the "
                                      "wheel/estimate difference [s]")
    reference: Literal["oracle", "estimated"] = Field(
        "oracle", description="the controller's reference slip: the road's peak (oracle) or "
                              "the online estimator's (abslab.core.estimator)")
    estimator: PeakEstimator = Field(default_factory=PeakEstimator)

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, data: Any) -> Any:
        # a preset that is no string (a damaged manifest's list) is left to the field's
        # own check, which names it: `in` on the dict raised "unhashable type: 'list'"
        preset = data.get("preset") if isinstance(data, dict) else None
        if isinstance(preset, str) and preset in SENSING_PRESETS:
            return SENSING_PRESETS[preset] | data
        return data

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the true speeds at once."""
        return self.model_copy(update={"preset": None}) == SensorModel()

    @property
    def noisy(self) -> bool:
        """Whether random numbers are needed."""
        return self.wheel_noise > 0 or self.vehicle_noise > 0 or self.accel_noise > 0

    @property
    def accel_error(self) -> float:
        """The accelerometer's constant error [m/s²]: offset + g sin(atan(grade))."""
        return self.accel_offset + GRAVITY * math.sin(math.atan(self.grade))

    @property
    def noise_columns(self) -> int:
        """Noise draws per sample: wheel and vehicle, and the accelerometer's when it is noisy.

        Without accelerometer noise the stream is the one of every earlier version.
        """
        return 3 if self.accel_noise > 0 else 2

    def kernel(self, nominal: dict[str, float] | None = None) -> Any:
        """The sensor model for the compiled core (a :class:`SensorKernel` for this kind).

        ``nominal``: the plant's nominal J, r, d and Fz, which the estimator is told.
        """
        return kernel_struct(
            SensorKernel, self,
            omit=("kind", "preset", "vehicle_speed", "reference", "estimator", "accel_offset",
                  "grade", "accel_calibration"),
            speed_mode=_SPEED_MODES[self.vehicle_speed],
            accel_error=self.accel_error,
            initial_bias=self.accel_calibration * self.accel_error,
            est=self.estimator_kernel(nominal))

    def estimator_kernel(self, nominal: dict[str, float] | None = None
                         ) -> EstimatorKernel | NoEstimator:
        """The peak-slip estimator's kernel (``NoEstimator`` for the oracle reference)."""
        nm = nominal or {"J": 1.0, "r": 1.0, "d": 0.0, "Fz": 1.0}
        if self.reference == "estimated":
            return self.estimator.kernel(nm["J"], nm["r"], nm.get("d", 0.0), nm["Fz"], True)
        return NoEstimator(False)

    def buffers(self, n_samples: int, rng: np.random.Generator,
                n_wheels: int = 1, loads: Sequence[float] | None = None) -> SensorBuffers:
        """Fresh state, delay ring and this run's first ``n_samples`` noise draws.

        One of each per wheel channel (``n_wheels``, the first axis).  ``loads``: each
        channel's nominal load over the estimator's (:meth:`Plant.channel_loads`; 1 each
        by default), which the estimator's μ̂ divides by.  The simulator draws
        the noise in blocks (:meth:`draw_noise`), so that a long run needs one block of
        memory, not one row per sample of its horizon.
        """
        n = int(n_wheels)
        buf = SensorBuffers(np.zeros((n, len(SensorSlot))), np.zeros((n, self.delay + 1, 2)),
                            np.zeros((n, n_samples if self.noisy else 1,
                                      self.noise_columns)),
                            np.stack([new_state() for _ in range(n)]))
        if loads is not None:
            buf.est[:, EstimatorSlot.LOAD] = np.asarray(loads, dtype=float)
        self.draw_noise(buf, rng)
        return buf

    def draw_noise(self, buf: SensorBuffers, rng: np.random.Generator) -> None:
        """Fill the noise block with the next draws of ``rng``.

        Consecutive blocks continue one stream: they equal one draw of all their rows.  With
        several channels each block is drawn channel by channel (one wheel's rows, then the
        next's); with one it is the same stream as a draw of its rows alone.
        """
        if self.noisy:
            buf.noise[:] = rng.standard_normal(buf.noise.shape)


class SensorKernel(NamedTuple):
    """The sensor model as the compiled core takes it (fields as in :class:`SensorModel`)."""

    counts: float
    wheel_noise: float
    vehicle_noise: float
    delay: int
    speed_mode: int
    max_decel: float
    teeth: float
    timer: float
    accel_noise: float
    accel_error: float
    initial_bias: float
    fusion_gain: float
    fusion_pull_up: float
    fusion_trust_slip: float
    fusion_filter: float
    est: EstimatorKernel | NoEstimator


class SensorBuffers(NamedTuple):
    """The sensors' mutable state during a run, one row (the first axis) per wheel channel.

    Attributes
    ----------
    state
        Channels × :data:`SensorSlot`.
    ring
        Channels × (delay + 1) × 2 ring buffer of (wheel, vehicle) speeds for the delay.
    est
        Channels × the peak-slip estimator's state (:data:`abslab.core.estimator.EstimatorSlot`).
    noise
        Channels × rows × 2 (3 with accelerometer noise) standard normal draws, row
        ``k mod rows`` for sample ``k`` (one block of samples; one row of zeros without
        noise).
    """

    state: Array
    ring: Array
    noise: Array
    est: Array


@jit_inline
def tone_wheel_speed(sensors: SensorKernel, st: Array, angle: float, w: float, t: float,
                     ts: float) -> float:
    """The braked wheel's speed [rad/s] from tone-wheel edge timing at time ``t``."""
    pitch = 2.0 * math.pi / sensors.teeth
    if st[_S.STARTED] < 0.5:  # before the first sample: as if turning at w for ever
        st[_S.PREV_WHEEL_ANGLE] = angle
        st[_S.EDGES] = math.floor(angle / pitch)
        st[_S.TONE_SPEED] = w
        st[_S.LAST_EDGE_T] = t - (angle - st[_S.EDGES] * pitch) / w if w > 0 else t
        st[_S.PREV_EDGE_T] = st[_S.LAST_EDGE_T] - pitch / w if w > 0 else t
        return w
    a0 = st[_S.PREV_WHEEL_ANGLE]
    n_new = math.floor(angle / pitch) - st[_S.EDGES]
    if n_new > 0 and angle > a0:
        for j in range(1, int(n_new) + 1):
            edge_angle = (st[_S.EDGES] + j) * pitch
            te = t - ts + (edge_angle - a0) / (angle - a0) * ts
            te = math.floor(te / sensors.timer) * sensors.timer  # the timer's resolution
            st[_S.PREV_EDGE_T], st[_S.LAST_EDGE_T] = st[_S.LAST_EDGE_T], te
        st[_S.EDGES] += n_new
        gap = st[_S.LAST_EDGE_T] - st[_S.PREV_EDGE_T]
        if gap > 0.0:
            st[_S.TONE_SPEED] = pitch / gap
    st[_S.PREV_WHEEL_ANGLE] = angle
    since = t - st[_S.LAST_EDGE_T]
    held = float(st[_S.TONE_SPEED])
    if since > 0.0:  # no edge for a while: the wheel is at most this fast
        return float(min(held, pitch / since))
    return held


@jit_inline
def fused_speed(sensors: SensorKernel, st: Array, v_wheel: float, a_meas: float,
                ts: float) -> float:
    """The reference speed [m/s] from the wheel's rim speed ``v_wheel`` and the accelerometer.

    A complementary filter of the wheel speed and the accelerometer (the fusion of ECU
    reference-speed estimators: U. Kiencke, L. Nielsen, *Automotive Control Systems*,
    Springer 2005; with the wheel-speed envelope of the Bosch Automotive Handbook), run once
    per sample with the estimate v̂ as its state:

    1. predict: v̂ ← v̂ + clip(a_meas − b̂, −a_max, 0) Ts, with b̂ the accelerometer bias the
       ECU learnt before the stop (``accel_calibration``; a braking car does not speed up,
       nor slow faster than ``max_decel``);
    2. the difference e = v_wheel − v̂, low-passed (``fusion_filter``) against the tone wheel's
       noise;
    3. a wheel faster than the estimate (e > 0): a braked wheel never runs faster than the car,
       so v̂ is pulled up to it (``fusion_pull_up``); a wheel within ``fusion_trust_slip`` of
       it rolls freely and is trusted: v̂ follows it at ``fusion_gain``; a wheel further below
       slips and says nothing of the car: v̂ dead-reckons on the accelerometer alone.

    The bias is not adapted during the stop: the braked wheel cannot tell a bias from slip
    (adapting it in the free-rolling band, as the brake came on, learnt the slip build-up as
    bias and drove the estimate low by 1.6 m/s on the 20 m/s sharp-ice stop, which the
    controller then took for low slip).  With one wheel, a controller that holds the slip
    constant gives the filter nothing to re-anchor on, and the bias left at the start
    integrates into the estimate (docs/production.md); a rule-based ABS, which lets the
    wheel spin up every cycle, re-anchors it each time.
    """
    if st[_S.STARTED] < 0.5:
        st[_S.SPEED_ESTIMATE], st[_S.FILTERED_ERROR] = v_wheel, 0.0
        st[_S.BIAS_ESTIMATE] = sensors.initial_bias
        return v_wheel
    v = st[_S.SPEED_ESTIMATE]
    v += min(max(a_meas - st[_S.BIAS_ESTIMATE], -sensors.max_decel), 0.0) * ts
    ef = st[_S.FILTERED_ERROR]
    ef += (v_wheel - v - ef) * min(ts / sensors.fusion_filter, 1.0)
    if ef > 0.0:  # the wheel runs faster than the estimate: the estimate is low
        v += ef * min(ts / sensors.fusion_pull_up, 1.0)
        ef = 0.0
    elif ef > -sensors.fusion_trust_slip * v:  # free rolling: trust the wheel
        v += sensors.fusion_gain * ef * ts
    v = max(v, 0.0)
    st[_S.SPEED_ESTIMATE], st[_S.FILTERED_ERROR] = v, ef
    return float(v)


@jit_inline
def accelerometer(sensors: SensorKernel, st: Array, v_true: float, noise: float,
                  ts: float) -> float:
    """The accelerometer's reading [m/s²]: the true a_x over the last sample, plus its errors."""
    a = (v_true - st[_S.PREV_TRUE_SPEED]) / ts if st[_S.STARTED] > 0.5 else 0.0
    st[_S.PREV_TRUE_SPEED] = v_true
    return a + sensors.accel_error + sensors.accel_noise * noise


@jit_inline
def wheel_measurement(plant: PlantKernel, sensors: SensorKernel, buf: SensorBuffers, c: int,
                      k: int, x: Array, ts: float) -> None:
    """Channel ``c``'s wheel speed [rad/s] and encoded ``y`` at sample ``k``, before the delay.

    Into its sensor state (``WHEEL_MEAS``, ``Y_MEAS``): the encoder or tone wheel and the
    noise.
    """
    st = buf.state[c]
    i_w, _, i_angle = wheel_slots(plant, c)
    w, y, angle = x[i_w], x[_X.Y], x[i_angle]
    if sensors.counts > 0.0:
        q = sensors.counts / (2.0 * math.pi)
        cw = math.floor(angle * q)
        cy = math.floor(x[_X.Y_ANGLE] * q)
        if st[_S.STARTED] < 0.5:  # the first sample: as if the speeds had been constant before
            st[_S.PREV_WHEEL_COUNT] = math.floor((angle - w * ts) * q)
            st[_S.PREV_Y_COUNT] = math.floor((x[_X.Y_ANGLE] - y * ts) * q)
        w_m = (cw - st[_S.PREV_WHEEL_COUNT]) / (q * ts)
        y_m = (cy - st[_S.PREV_Y_COUNT]) / (q * ts)
        st[_S.PREV_WHEEL_COUNT], st[_S.PREV_Y_COUNT] = cw, cy
    else:
        w_m, y_m = w, y
    if sensors.teeth > 0.0:
        w_m = tone_wheel_speed(sensors, st, angle, w, k * ts, ts)
    noise = buf.noise[c]
    w_m += sensors.wheel_noise * noise[k % noise.shape[0], 0]
    st[_S.WHEEL_MEAS], st[_S.Y_MEAS] = w_m, y_m


@jit_inline
def reference_speed(plant: PlantKernel, sensors: SensorKernel, buf: SensorBuffers, k: int,
                    x: Array, ts: float) -> None:
    """The vehicle reference speed of an estimating mode, once per sample, in channel 0's state.

    From the fastest wheel (the least slipping one bounds the car's speed from below during
    braking; one wheel: that wheel) and, fused, the accelerometer: the ECU's one estimate for
    every channel.
    """
    st = buf.state[0]
    n = buf.state.shape[0]
    v_wheel = wheel_radius(plant) * st[_S.WHEEL_MEAS]
    for c in range(1, n):
        v_wheel = max(v_wheel, wheel_radius(plant) * buf.state[c, _S.WHEEL_MEAS])
    noise = buf.noise[0]
    row = k % noise.shape[0]
    if sensors.speed_mode == SPEED_ENVELOPE:
        if st[_S.STARTED] > 0.5:
            v = max(v_wheel, st[_S.SPEED_ESTIMATE] - sensors.max_decel * ts)
        else:
            v = (sensed_vehicle_speed(plant, st[_S.Y_MEAS], x[_X.Y])
                 + sensors.vehicle_noise * noise[row, 1])
        st[_S.SPEED_ESTIMATE] = v
    else:
        a_noise = noise[row, 2] if sensors.accel_noise > 0.0 else 0.0
        a_m = accelerometer(sensors, st, state_speed(plant, x), a_noise, ts)
        fused_speed(sensors, st, v_wheel, a_m, ts)


@jit_inline
def one_wheel_sense(plant: PlantKernel, sensors: SensorKernel, buf: SensorBuffers, c: int,
                   k: int, x: Array, ts: float) -> tuple[float, float]:
    """:func:`standard_sense` for a plant without wheel channels (``SensorFunctions.one_wheel``).

    The same measurement for one wheel without the pass over the channels (the code before
    the car's four-wheel reference: bit for bit the same, and about 3 s less of the cold
    compile).
    """
    st = buf.state[c]
    i_w, _, i_angle = wheel_slots(plant, c)
    w, y, angle = x[i_w], x[_X.Y], x[i_angle]
    if sensors.counts > 0.0:
        q = sensors.counts / (2.0 * math.pi)
        cw = math.floor(angle * q)
        cy = math.floor(x[_X.Y_ANGLE] * q)
        if st[_S.STARTED] < 0.5:  # the first sample: as if the speeds had been constant before
            st[_S.PREV_WHEEL_COUNT] = math.floor((angle - w * ts) * q)
            st[_S.PREV_Y_COUNT] = math.floor((x[_X.Y_ANGLE] - y * ts) * q)
        w_m = (cw - st[_S.PREV_WHEEL_COUNT]) / (q * ts)
        y_m = (cy - st[_S.PREV_Y_COUNT]) / (q * ts)
        st[_S.PREV_WHEEL_COUNT], st[_S.PREV_Y_COUNT] = cw, cy
    else:
        w_m, y_m = w, y
    if sensors.teeth > 0.0:
        w_m = tone_wheel_speed(sensors, st, angle, w, k * ts, ts)
    noise = buf.noise[c]
    row = k % noise.shape[0]
    w_m += sensors.wheel_noise * noise[row, 0]
    # the rig reads its "vehicle" speed from the road wheel's encoder, a car from a speed
    # sensor (the plant decides: PlantFunctions.sensed_vehicle_speed)
    v_m = sensed_vehicle_speed(plant, y_m, y) + sensors.vehicle_noise * noise[row, 1]
    if sensors.speed_mode == SPEED_ENVELOPE:
        if st[_S.STARTED] > 0.5:
            v_m = max(wheel_radius(plant) * w_m, st[_S.SPEED_ESTIMATE] - sensors.max_decel * ts)
        st[_S.SPEED_ESTIMATE] = v_m
    elif sensors.speed_mode == SPEED_FUSED:
        a_noise = noise[row, 2] if sensors.accel_noise > 0.0 else 0.0
        a_m = accelerometer(sensors, st, state_speed(plant, x), a_noise, ts)
        v_m = fused_speed(sensors, st, wheel_radius(plant) * w_m, a_m, ts)
    st[_S.STARTED] = 1.0
    d = sensors.delay
    if d == 0:
        return w_m, v_m
    ring = buf.ring[c]
    slot = k % (d + 1)
    ring[slot, 0], ring[slot, 1] = w_m, v_m
    old = (k - d) % (d + 1) if k >= d else 0
    return ring[old, 0], ring[old, 1]


@jit_inline
def standard_sense(plant: PlantKernel, sensors: SensorKernel, buf: SensorBuffers, c: int,
                   k: int, x: Array, ts: float) -> tuple[float, float]:
    """Wheel channel ``c``'s measured wheel speed [rad/s] and vehicle speed [m/s] at sample ``k``.

    Each channel has its own wheel sensor, delay ring and noise.  The vehicle speed: with a
    speed sensor each channel reads the body's ``y`` (and its angle) with its own noise; an
    estimated or fused reference speed is one for the car, formed from all wheels
    (:func:`reference_speed`).  The channels are sensed in order in each sample: channel
    0's call senses every wheel and forms the reference.
    """
    st = buf.state[c]
    if c == 0:
        for cc in range(buf.state.shape[0]):
            wheel_measurement(plant, sensors, buf, cc, k, x, ts)
        if sensors.speed_mode != SPEED_MEASURED:
            reference_speed(plant, sensors, buf, k, x, ts)
    w_m = st[_S.WHEEL_MEAS]
    if sensors.speed_mode == SPEED_MEASURED:
        # the rig reads its "vehicle" speed from the road wheel's encoder, a car from a speed
        # sensor (the plant decides: PlantFunctions.sensed_vehicle_speed)
        noise = buf.noise[c]
        v_m = (sensed_vehicle_speed(plant, st[_S.Y_MEAS], x[_X.Y])
               + sensors.vehicle_noise * noise[k % noise.shape[0], 1])
    else:
        v_m = buf.state[0, _S.SPEED_ESTIMATE]
    st[_S.STARTED] = 1.0
    d = sensors.delay
    if d == 0:
        return w_m, v_m
    ring = buf.ring[c]
    slot = k % (d + 1)
    ring[slot, 0], ring[slot, 1] = w_m, v_m
    old = (k - d) % (d + 1) if k >= d else 0
    return ring[old, 0], ring[old, 1]


# The registry of sensor models: a kind's parameter model (a SensorModel subclass) for
# scenario files, and its kernel type's compiled functions for the loop.

class SensorFunctions(NamedTuple):
    """The compiled functions of a sensor model, registered for its kernel type.

    Attributes
    ----------
    sense
        ``(plant, sensors, buf, c, k, x, ts) -> (ω_meas, v_meas)``: wheel channel ``c``'s
        measured wheel speed [rad/s] and vehicle speed [m/s] at sample ``k`` of state ``x``,
        with ``buf`` the channel-indexed :class:`SensorBuffers` (as :func:`standard_sense`).
    one_wheel
        The same for a plant without wheel channels, if the model has a leaner one (compiled
        in their loops instead of ``sense``); None: ``sense`` for every plant.
    """

    sense: Callable[..., Any]
    one_wheel: Callable[..., Any] | None = None


_FUNCTIONS: TypeRegistry[SensorFunctions] = TypeRegistry(
    "sensor kernel", "compiled sensor functions", "register_sensor_kernel")


def register_sensor_kernel(kernel_type: type, functions: SensorFunctions) -> None:
    """Give the sensor kernel struct ``kernel_type`` its compiled functions (once per type).

    The struct must have a field ``est``: the peak-slip estimator the loop steps after it.
    """
    if "est" not in getattr(kernel_type, "_fields", ()):
        raise ValueError(f"sensor kernel {kernel_type.__name__} lacks the field 'est' (the "
                         "estimator's kernel: SensorModel.estimator_kernel())")
    _FUNCTIONS.register(kernel_type, functions)


def sensor_functions(kernel_type: type) -> SensorFunctions:
    """The functions registered for ``kernel_type``; a ``TypeError`` naming it if none are."""
    return _FUNCTIONS.get(kernel_type)


def sense(plant: PlantKernel, sensors: Any, buf: SensorBuffers, c: int, k: int, x: Array,
          ts: float) -> tuple[float, float]:
    """Channel ``c``'s measured wheel and vehicle speed, by the sensor kernel's own function."""
    fns = sensor_functions(type(sensors))
    f = fns.sense if fns.one_wheel is None or plant_functions(
        type(plant)).channels is not None else fns.one_wheel
    return f(plant, sensors, buf, c, k, x, ts)  # type: ignore[no-any-return]


# Not inlined, as plants.core.advance_plant: compiled once, called once per channel and sample.
@overload(sense)
def _sense(plant: Any, sensors: Any, buf: Any, c: Any, k: Any, x: Any, ts: Any) -> Any:
    fns = _FUNCTIONS.typed(sensors)
    f = fns.sense if fns.one_wheel is None or typed_functions(
        plant).channels is not None else fns.one_wheel

    def impl(plant: Any, sensors: Any, buf: Any, c: Any, k: Any, x: Any,
             ts: Any) -> Any:  # pragma: no cover
        return f(plant, sensors, buf, c, k, x, ts)
    return impl


register_sensor_kernel(SensorKernel, SensorFunctions(sense=standard_sense,
                                                     one_wheel=one_wheel_sense))

#: The sensor models by ``kind``: ``[sensors] kind`` of scenario files.
SENSOR_MODELS: dict[str, type[SensorModel]] = {"standard": SensorModel}
_LISTENERS: list[Callable[[], None]] = []


def on_change(listener: Callable[[], None]) -> None:
    """Call ``listener`` whenever a sensor model is registered or removed (the schema's)."""
    _LISTENERS.append(listener)


def _kind_of(model: type[SensorModel]) -> str:
    default = model.model_fields["kind"].default
    if not isinstance(default, str):
        raise ValueError(f"sensor model {model.__name__}: its kind field needs a default")
    return default


def register_sensor_model(model: type[SensorModel]) -> type[SensorModel]:
    """Add a sensor model kind: a :class:`SensorModel` subclass with its own ``kind`` literal.

    Its kernel type must be registered with :func:`register_sensor_kernel` too.  Usable as a
    class decorator.
    """
    if not (isinstance(model, type) and issubclass(model, SensorModel)):
        raise TypeError(f"{model!r}: a sensor model is a SensorModel subclass")
    kind = _kind_of(model)
    if kind in SENSOR_MODELS:
        raise ValueError(f"sensor model kind {kind!r} is registered already")
    SENSOR_MODELS[kind] = model
    for listener in _LISTENERS:
        listener()
    return model


def unregister_sensor_model(kind: str) -> type[SensorModel]:
    """Remove a sensor model kind (not the standard one)."""
    if kind == "standard":
        raise ValueError("the standard sensor model cannot be removed")
    model = SENSOR_MODELS.pop(kind)
    for listener in _LISTENERS:
        listener()
    return model


def is_builtin_sensor(kernel: Any) -> bool:
    """Whether a sensor kernel (and its estimator's) is abslab's own (may be cached on disk)."""
    return all(type(part).__module__.startswith("abslab.") for part in (kernel, kernel.est))

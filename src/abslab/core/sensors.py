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
  quarter car) or ``"estimated"``: v̂_k = max(r ω_meas, v̂_{k−1} − a_max Ts), the classic
  reference speed from the wheel with a deceleration bound (exact until the wheel slips,
  an under-estimate while it does), stated in the result as ``v_meas``.

Sensor models are plug-ins, as controllers and plants are: :class:`SensorModel` is the
``"standard"`` kind.  Another kind is a subclass with its own ``kind`` literal, kernel type
and compiled ``sense`` (registered with :func:`register_sensor_model` and
:func:`register_sensor_kernel`); ``[sensors] kind = "..."`` picks it in a scenario file
(``tests/toy_sensor.py``; docs/architecture.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numba.extending import overload
from numpy.typing import NDArray
from pydantic import Field

from abslab.core._jit import TypeRegistry, jit_inline
from abslab.core.estimator import EstimatorKernel, NoEstimator, PeakEstimator, new_state
from abslab.core.kinds import slots
from abslab.core.params import ParamModel, kernel_struct
from abslab.core.plants.core import StateSlot, wheel_slots
from abslab.core.plants.kernel import PlantKernel, sensed_vehicle_speed, wheel_radius

Array = NDArray[np.float64]

#: The sensor state vector: the previous encoder counts of the wheel and of y, the vehicle
#: speed estimate, and whether a first sample has been taken.
SensorSlot = slots("SensorSlot", ("prev_wheel_count", "prev_y_count", "speed_estimate",
                                  "started", "prev_wheel_angle", "last_edge_t",
                                  "prev_edge_t", "edges", "tone_speed"))
_S = SensorSlot
_X = StateSlot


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
    wheel_noise: float = Field(0.0, ge=0, description="wheel-speed noise std [rad/s]")
    vehicle_noise: float = Field(0.0, ge=0, description="vehicle-speed noise std [m/s]")
    delay: int = Field(0, ge=0, le=1000, description="measurement delay [samples]")
    vehicle_speed: Literal["measured", "estimated"] = Field(
        "measured", description="vehicle speed from a sensor, or estimated from the wheel")
    max_decel: float = Field(12.0, gt=0,
                             description="deceleration bound of the speed estimate [m/s^2]")
    reference: Literal["oracle", "estimated"] = Field(
        "oracle", description="the controller's reference slip: the road's peak (oracle) or "
                              "the online estimator's (abslab.core.estimator)")
    estimator: PeakEstimator = Field(default_factory=PeakEstimator)

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the true speeds at once."""
        return self == SensorModel()

    @property
    def noisy(self) -> bool:
        """Whether random numbers are needed."""
        return self.wheel_noise > 0 or self.vehicle_noise > 0

    def kernel(self, nominal: dict[str, float] | None = None) -> Any:
        """The sensor model for the compiled core (a :class:`SensorKernel` for this kind).

        ``nominal``: the plant's nominal J, r, d and Fz, which the estimator is told.
        """
        return kernel_struct(SensorKernel, self,
                             omit=("kind", "vehicle_speed", "reference", "estimator"),
                             estimate_speed=self.vehicle_speed == "estimated",
                             est=self.estimator_kernel(nominal))

    def estimator_kernel(self, nominal: dict[str, float] | None = None
                         ) -> EstimatorKernel | NoEstimator:
        """The peak-slip estimator's kernel (``NoEstimator`` for the oracle reference)."""
        nm = nominal or {"J": 1.0, "r": 1.0, "d": 0.0, "Fz": 1.0}
        if self.reference == "estimated":
            return self.estimator.kernel(nm["J"], nm["r"], nm.get("d", 0.0), nm["Fz"], True)
        return NoEstimator(False)

    def buffers(self, n_samples: int, rng: np.random.Generator,
                n_wheels: int = 1) -> SensorBuffers:
        """Fresh state, delay ring and this run's first ``n_samples`` noise draws.

        One of each per wheel channel (``n_wheels``, the first axis).  The simulator draws
        the noise in blocks (:meth:`draw_noise`), so that a long run needs one block of
        memory, not one row per sample of its horizon.
        """
        n = int(n_wheels)
        buf = SensorBuffers(np.zeros((n, len(SensorSlot))), np.zeros((n, self.delay + 1, 2)),
                            np.zeros((n, n_samples if self.noisy else 1, 2)),
                            np.stack([new_state() for _ in range(n)]))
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
    estimate_speed: bool
    max_decel: float
    teeth: float
    timer: float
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
        Channels × rows × 2 standard normal draws, row ``k mod rows`` for sample ``k`` (one
        block of samples; one row of zeros without noise).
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
def standard_sense(plant: PlantKernel, sensors: SensorKernel, buf: SensorBuffers, c: int,
                   k: int, x: Array, ts: float) -> tuple[float, float]:
    """Wheel channel ``c``'s measured wheel speed [rad/s] and vehicle speed [m/s] at sample ``k``.

    Each channel has its own sensor state, delay ring and noise; the vehicle speed is read
    from the body's ``y`` (and its angle) by every channel alike.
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
    if sensors.estimate_speed:
        if st[_S.STARTED] > 0.5:
            v_m = max(wheel_radius(plant) * w_m, st[_S.SPEED_ESTIMATE] - sensors.max_decel * ts)
        st[_S.SPEED_ESTIMATE] = v_m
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
    """

    sense: Callable[..., Any]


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
    return sensor_functions(type(sensors)).sense(  # type: ignore[no-any-return]
        plant, sensors, buf, c, k, x, ts)


# Not inlined, as plants.core.advance_plant: compiled once, called once per channel and sample.
@overload(sense)
def _sense(plant: Any, sensors: Any, buf: Any, c: Any, k: Any, x: Any, ts: Any) -> Any:
    f = _FUNCTIONS.typed(sensors).sense

    def impl(plant: Any, sensors: Any, buf: Any, c: Any, k: Any, x: Any,
             ts: Any) -> Any:  # pragma: no cover
        return f(plant, sensors, buf, c, k, x, ts)
    return impl


register_sensor_kernel(SensorKernel, SensorFunctions(sense=standard_sense))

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

"""Wheel-speed and vehicle-speed sensing, usable with either plant; all off by default.

- Encoder quantization: the wheel angle (and on the rig the road wheel's) is read as an
  integer count, ``counts`` per revolution (the rig has 4,096), and the speed is the simplest
  Euler difference of counts over one sample, as on the rig.
- White noise: Gaussian, standard deviations ``wheel_noise`` [rad/s] and ``vehicle_noise``
  [m/s], drawn from the run's seeded generator.
- Delay: the controller sees the measurement ``delay`` samples late.
- Vehicle speed: ``"measured"`` (the rig's road-wheel encoder; a ground-speed sensor on the
  quarter car) or ``"estimated"``: v̂_k = max(r ω_meas, v̂_{k−1} − a_max Ts), the classic
  reference speed from the wheel with a deceleration bound (exact until the wheel slips,
  an under-estimate while it does), stated in the result as ``v_meas``.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from abslab._jit import jit_inline
from abslab.kinds import PlantKind, slots
from abslab.params import ParamModel
from abslab.plants.core import PlantKernel, StateSlot, car_speed, wheel_radius

Array = NDArray[np.float64]

#: The sensor state vector: the previous encoder counts of the wheel and of y, the vehicle
#: speed estimate, and whether a first sample has been taken.
SensorSlot = slots("SensorSlot", ("prev_wheel_count", "prev_y_count", "speed_estimate",
                                  "started"))
_S = SensorSlot
_X = StateSlot


class SensorModel(ParamModel):
    """What the controller's measurements go through (defaults: ideal, as in the paper)."""

    error_prefix: ClassVar[str] = "sensors"
    counts: int = Field(0, ge=0, le=1_000_000,
                        description="encoder counts per revolution; 0: exact speeds")
    wheel_noise: float = Field(0.0, ge=0, description="wheel-speed noise std [rad/s]")
    vehicle_noise: float = Field(0.0, ge=0, description="vehicle-speed noise std [m/s]")
    delay: int = Field(0, ge=0, le=1000, description="measurement delay [samples]")
    vehicle_speed: Literal["measured", "estimated"] = Field(
        "measured", description="vehicle speed from a sensor, or estimated from the wheel")
    max_decel: float = Field(12.0, gt=0,
                             description="deceleration bound of the speed estimate [m/s^2]")

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the true speeds at once."""
        return self == SensorModel()

    @property
    def noisy(self) -> bool:
        """Whether random numbers are needed."""
        return self.wheel_noise > 0 or self.vehicle_noise > 0

    def kernel(self) -> SensorKernel:
        """The sensor model for the compiled core."""
        return SensorKernel(float(self.counts), self.wheel_noise, self.vehicle_noise,
                            int(self.delay), self.vehicle_speed == "estimated", self.max_decel)

    def buffers(self, n_samples: int, rng: np.random.Generator) -> SensorBuffers:
        """Fresh state, delay ring and this run's first ``n_samples`` noise draws.

        The simulator draws the noise in blocks (:meth:`draw_noise`), so that a long run needs
        one block of memory, not one row per sample of its horizon.
        """
        buf = SensorBuffers(np.zeros(len(SensorSlot)), np.zeros((self.delay + 1, 2)),
                            np.zeros((n_samples if self.noisy else 1, 2)))
        self.draw_noise(buf, rng)
        return buf

    def draw_noise(self, buf: SensorBuffers, rng: np.random.Generator) -> None:
        """Fill the noise block with the next draws of ``rng``.

        Consecutive blocks continue one stream: they equal one draw of all their rows.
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


class SensorBuffers(NamedTuple):
    """The sensors' mutable state during a run.

    Attributes
    ----------
    state
        Layout :data:`SensorSlot`.
    ring
        (delay + 1) × 2 ring buffer of (wheel, vehicle) speeds for the delay.
    noise
        Standard normal draws, row ``k mod rows`` for sample ``k`` (one block of samples;
        (1, 2) zeros without noise).
    """

    state: Array
    ring: Array
    noise: Array


@jit_inline
def sense(plant: PlantKernel, sensors: SensorKernel, buf: SensorBuffers, k: int, x: Array,
          ts: float) -> tuple[float, float]:
    """Measured wheel speed [rad/s] and vehicle speed [m/s] at sample ``k``."""
    st = buf.state
    w, y = x[_X.WHEEL], x[_X.Y]
    if sensors.counts > 0.0:
        q = sensors.counts / (2.0 * math.pi)
        cw = math.floor(x[_X.WHEEL_ANGLE] * q)
        cy = math.floor(x[_X.Y_ANGLE] * q)
        if st[_S.STARTED] < 0.5:  # the first sample: as if the speeds had been constant before
            st[_S.PREV_WHEEL_COUNT] = math.floor((x[_X.WHEEL_ANGLE] - w * ts) * q)
            st[_S.PREV_Y_COUNT] = math.floor((x[_X.Y_ANGLE] - y * ts) * q)
        w_m = (cw - st[_S.PREV_WHEEL_COUNT]) / (q * ts)
        y_m = (cy - st[_S.PREV_Y_COUNT]) / (q * ts)
        st[_S.PREV_WHEEL_COUNT], st[_S.PREV_Y_COUNT] = cw, cy
    else:
        w_m, y_m = w, y
    row = k % buf.noise.shape[0]
    w_m += sensors.wheel_noise * buf.noise[row, 0]
    if plant.kind == PlantKind.RIG:
        v_m = car_speed(plant, y_m) + sensors.vehicle_noise * buf.noise[row, 1]
    else:  # the quarter car's vehicle speed comes from a speed sensor, not an encoder
        v_m = y + sensors.vehicle_noise * buf.noise[row, 1]
    if sensors.estimate_speed:
        if st[_S.STARTED] > 0.5:
            v_m = max(wheel_radius(plant) * w_m, st[_S.SPEED_ESTIMATE] - sensors.max_decel * ts)
        st[_S.SPEED_ESTIMATE] = v_m
    st[_S.STARTED] = 1.0
    d = sensors.delay
    if d == 0:
        return w_m, v_m
    ring = buf.ring
    slot = k % (d + 1)
    ring[slot, 0], ring[slot, 1] = w_m, v_m
    old = (k - d) % (d + 1) if k >= d else 0
    return ring[old, 0], ring[old, 1]

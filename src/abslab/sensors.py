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
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from abslab._jit import jit_inline
from abslab.errors import ConfigError, check_range
from abslab.plants.core import PLANT_RIG, car_speed

Array = NDArray[np.float64]
N_SENSOR_STATE = 4


@dataclass(frozen=True)
class SensorModel:
    """What the controller's measurements go through (defaults: ideal, as in the paper)."""

    counts: int = 0
    wheel_noise: float = 0.0
    vehicle_noise: float = 0.0
    delay: int = 0
    vehicle_speed: Literal["measured", "estimated"] = "measured"
    max_decel: float = 12.0

    def __post_init__(self) -> None:
        if int(self.counts) != self.counts or self.counts < 0:
            raise ConfigError(f"sensors.counts = {self.counts!r}: must be an integer >= 0")
        if int(self.delay) != self.delay or not 0 <= self.delay <= 1000:
            raise ConfigError(f"sensors.delay = {self.delay!r}: must be an integer in [0, 1000]")
        check_range("sensors.wheel_noise", self.wheel_noise, ge=0.0)
        check_range("sensors.vehicle_noise", self.vehicle_noise, ge=0.0)
        check_range("sensors.max_decel", self.max_decel, gt=0.0)
        if self.vehicle_speed not in ("measured", "estimated"):
            raise ConfigError(
                f"sensors.vehicle_speed = {self.vehicle_speed!r}: 'measured' or 'estimated'"
            )

    @property
    def ideal(self) -> bool:
        """Whether the controller sees the true speeds at once."""
        return self == SensorModel()

    @property
    def noisy(self) -> bool:
        """Whether random numbers are needed."""
        return self.wheel_noise > 0 or self.vehicle_noise > 0

    def packed(self) -> Array:
        """Flat vector for :func:`sense`."""
        return np.array([float(self.counts), self.wheel_noise, self.vehicle_noise,
                         float(self.delay), 1.0 if self.vehicle_speed == "estimated" else 0.0,
                         self.max_decel])


@jit_inline
def sense(pk: int, p: Array, sp: Array, sst: Array, ring: Array, k: int, x: Array, ts: float,
          nz_w: float, nz_v: float) -> tuple[float, float]:
    """Measured wheel speed [rad/s] and vehicle speed [m/s] at sample ``k``.

    ``sst`` is the sensor state (previous counts, estimate, initialized flag) and ``ring`` a
    (delay + 1) × 2 buffer; ``nz_w``, ``nz_v`` are this sample's standard normal draws.
    """
    counts = sp[0]
    w, y = x[0], x[1]
    if counts > 0.0:
        q = counts / (2.0 * math.pi)
        cw = math.floor(x[4] * q)
        cy = math.floor(x[5] * q)
        if sst[3] < 0.5:  # the first sample: as if the speeds had been constant before
            sst[0] = math.floor((x[4] - w * ts) * q)
            sst[1] = math.floor((x[5] - y * ts) * q)
        w_m = (cw - sst[0]) / (q * ts)
        y_m = (cy - sst[1]) / (q * ts)
        sst[0], sst[1] = cw, cy
    else:
        w_m, y_m = w, y
    w_m += sp[1] * nz_w
    if pk == PLANT_RIG:
        v_m = car_speed(pk, p, y_m) + sp[2] * nz_v
    else:  # the quarter car's vehicle speed comes from a speed sensor, not an encoder
        v_m = y + sp[2] * nz_v
    if sp[4] > 0.5:
        v_m = max(p[0] * w_m, sst[2] - sp[5] * ts) if sst[3] > 0.5 else v_m
        sst[2] = v_m
    sst[3] = 1.0
    d = int(sp[3])
    if d == 0:
        return w_m, v_m
    slot = k % (d + 1)
    ring[slot, 0], ring[slot, 1] = w_m, v_m
    old = (k - d) % (d + 1) if k >= d else 0
    return ring[old, 0], ring[old, 1]

"""Brake actuators, usable with either plant: ideal torque, the rig's DC motor, a hydraulic brake.

The actuator owns the brake-torque state ``T = x[2]``.  Its input is the controller's held
command ``u``: a torque [N m] for the ideal and hydraulic actuators, a PWM duty in [0, 1] for
the rig's DC motor.

- ``IdealTorque``: T = clip(u, 0, limit), applied at once (the paper's eq. (1)).
- ``RigDCMotor``: T' = c31 (b(u) − T), b(u) = b1 u + b2 for u ≥ u0, else 0 (rig manual).
- ``Hydraulic``: a first-order lag with rate and torque limits,
  T' = clip((clip(u, 0, limit) − T)/τ, −rate, rate).  τ = 10 ms is the lag of MathWorks'
  ABS example; the rate limit stands for the valve and pump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from abslab._jit import jit_inline
from abslab.errors import check_range

ACT_IDEAL, ACT_DC_MOTOR, ACT_HYDRAULIC = 0, 1, 2


@jit_inline
def actuator_deriv(ak: int, ap: NDArray[np.float64], u: float, torque: float) -> float:
    """dT/dt of the brake torque under the held command ``u``."""
    if ak == ACT_DC_MOTOR:
        c31, b1, b2, u0 = ap[0], ap[1], ap[2], ap[3]
        b = b1 * u + b2 if u >= u0 else 0.0
        return float(c31 * (b - torque))
    if ak == ACT_HYDRAULIC:
        tau, rate, limit = ap[0], ap[1], ap[2]
        target = min(max(u, 0.0), limit)
        return float(min(max((target - torque) / tau, -rate), rate))
    return 0.0


@dataclass(frozen=True)
class Actuator:
    """Base of the actuator descriptions (kind and flat parameter vector for the core)."""

    @property
    def kind(self) -> int:
        """Integer kind for the compiled core."""
        raise NotImplementedError

    @property
    def params(self) -> NDArray[np.float64]:
        """Flat parameter vector for :func:`actuator_deriv`."""
        raise NotImplementedError

    @property
    def command_range(self) -> tuple[float, float]:
        """Admissible command range."""
        raise NotImplementedError

    @property
    def ideal(self) -> bool:
        """Whether the command is applied as the torque at once (no actuator state)."""
        return self.kind == ACT_IDEAL

    def describe(self) -> dict[str, object]:
        """Plain-data description for manifests."""
        return {"kind": type(self).__name__, **self.__dict__}


@dataclass(frozen=True)
class IdealTorque(Actuator):
    """The command is the brake torque [N m], clipped to [0, limit] (``None``: no limit)."""

    limit: float | None = None

    def __post_init__(self) -> None:
        if self.limit is not None:
            check_range("plant.torque_limit", self.limit, gt=0.0)

    @property
    def kind(self) -> int:  # noqa: D102
        return ACT_IDEAL

    @property
    def params(self) -> NDArray[np.float64]:  # noqa: D102
        return np.array([math.inf if self.limit is None else self.limit])

    @property
    def command_range(self) -> tuple[float, float]:  # noqa: D102
        return 0.0, math.inf if self.limit is None else self.limit


@dataclass(frozen=True)
class RigDCMotor(Actuator):
    """The Inteco rig's PWM-driven DC-motor brake (defaults from the rig manual)."""

    c31: float = 20.37
    b1: float = 15.24
    b2: float = -6.21
    u0: float = 0.415

    def __post_init__(self) -> None:
        check_range("actuator.c31", self.c31, gt=0.0)
        check_range("actuator.u0", self.u0, ge=0.0, lt=1.0)

    @property
    def kind(self) -> int:  # noqa: D102
        return ACT_DC_MOTOR

    @property
    def params(self) -> NDArray[np.float64]:  # noqa: D102
        return np.array([self.c31, self.b1, self.b2, self.u0])

    @property
    def command_range(self) -> tuple[float, float]:  # noqa: D102
        return 0.0, 1.0

    @property
    def max_torque(self) -> float:
        """b(1) [N m]."""
        return self.b1 + self.b2


@dataclass(frozen=True)
class Hydraulic(Actuator):
    """Hydraulic brake: first-order lag τ [s], rate limit [N m/s], torque limit [N m]."""

    time_constant: float = 0.01
    rate_limit: float = 30_000.0
    limit: float = 3000.0

    def __post_init__(self) -> None:
        check_range("actuator.time_constant", self.time_constant, gt=0.0)
        check_range("actuator.rate_limit", self.rate_limit, gt=0.0)
        check_range("actuator.limit", self.limit, gt=0.0)

    @property
    def kind(self) -> int:  # noqa: D102
        return ACT_HYDRAULIC

    @property
    def params(self) -> NDArray[np.float64]:  # noqa: D102
        return np.array([self.time_constant, self.rate_limit, self.limit])

    @property
    def command_range(self) -> tuple[float, float]:  # noqa: D102
        return 0.0, self.limit

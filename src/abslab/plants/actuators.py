"""Brake actuators, usable with either plant: ideal torque, the rig's DC motor, a hydraulic brake.

The actuator owns the brake-torque state ``T = x[StateSlot.TORQUE]``.  Its input is the
controller's held command ``u``: a torque [N m] for the ideal and hydraulic actuators, a PWM
duty in [0, 1] for the rig's DC motor.

- ``IdealTorque``: T = clip(u, 0, limit), applied at once (the paper's eq. (1)).
- ``RigDCMotor``: T' = c31 (b(u) − T), b(u) = b1 u + b2 for u ≥ u0, else 0 (rig manual).
- ``Hydraulic``: a first-order lag with rate and torque limits,
  T' = clip((clip(u, 0, limit) − T)/τ, −rate, rate).  τ = 10 ms is the lag of MathWorks'
  ABS example; the rate limit stands for the valve and pump.

Each actuator is a parameter model (defaults and ranges defined once, in its fields) and gives
the compiled core an :class:`ActuatorKernel`.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, NamedTuple

from pydantic import Field

from abslab._jit import jit_inline
from abslab.kinds import ActuatorKind
from abslab.params import ParamModel


class ActuatorKernel(NamedTuple):
    """An actuator as the compiled core takes it; only the fields of ``kind`` are used.

    Attributes
    ----------
    kind
        An :class:`~abslab.kinds.ActuatorKind` (as int).
    limit
        Torque limit [N m] of the ideal and hydraulic actuators (inf: none).
    time_constant
        Hydraulic lag τ [s].
    rate_limit
        Hydraulic torque-rate limit [N m/s].
    c31, b1, b2, u0
        The rig DC motor's bandwidth [1/s], gain [N m], offset [N m] and dead zone [-].
    """

    kind: int
    limit: float
    time_constant: float
    rate_limit: float
    c31: float
    b1: float
    b2: float
    u0: float


def _kernel(kind: ActuatorKind, **fields: float) -> ActuatorKernel:
    base = {"limit": math.inf, "time_constant": 1.0, "rate_limit": math.inf, "c31": 0.0,
            "b1": 0.0, "b2": 0.0, "u0": 0.0}
    return ActuatorKernel(int(kind), **(base | fields))


@jit_inline
def actuator_deriv(act: ActuatorKernel, u: float, torque: float) -> float:
    """dT/dt of the brake torque under the held command ``u``."""
    if act.kind == ActuatorKind.DC_MOTOR:
        b = act.b1 * u + act.b2 if u >= act.u0 else 0.0
        return float(act.c31 * (b - torque))
    if act.kind == ActuatorKind.HYDRAULIC:
        target = min(max(u, 0.0), act.limit)
        rate = act.rate_limit
        return float(min(max((target - torque) / act.time_constant, -rate), rate))
    return 0.0


class Actuator(ParamModel):
    """Base of the actuator models."""

    kind: ClassVar[ActuatorKind]
    error_prefix: ClassVar[str] = "actuator"

    def kernel(self) -> ActuatorKernel:
        """The actuator for the compiled core."""
        raise NotImplementedError

    @property
    def command_range(self) -> tuple[float, float]:
        """Admissible command range."""
        raise NotImplementedError

    @property
    def ideal(self) -> bool:
        """Whether the command is applied as the torque at once (no actuator state)."""
        return self.kind == ActuatorKind.IDEAL

    def describe(self) -> dict[str, object]:
        """Plain-data description for manifests."""
        return {"kind": type(self).__name__, **self.model_dump()}


class IdealTorque(Actuator):
    """The command is the brake torque [N m], clipped to [0, limit] (``None``: no limit)."""

    kind: ClassVar[ActuatorKind] = ActuatorKind.IDEAL
    error_prefix: ClassVar[str] = "plant"
    limit: float | None = Field(None, gt=0,
                                description="torque limit [N m]; None: none")

    def __init__(self, limit: float | None = None, **kw: Any) -> None:
        super().__init__(**({"limit": limit} | kw))

    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]

    def kernel(self) -> ActuatorKernel:  # noqa: D102
        return _kernel(ActuatorKind.IDEAL,
                       limit=math.inf if self.limit is None else float(self.limit))

    @property
    def command_range(self) -> tuple[float, float]:  # noqa: D102
        return 0.0, math.inf if self.limit is None else float(self.limit)


class RigDCMotor(Actuator):
    """The Inteco rig's PWM-driven DC-motor brake (defaults from the rig manual)."""

    kind: ClassVar[ActuatorKind] = ActuatorKind.DC_MOTOR
    c31: float = Field(20.37, gt=0, description="brake-actuator bandwidth [1/s]")
    b1: float = Field(15.24, gt=0, description="brake-actuator gain [N m]")
    b2: float = Field(-6.21, description="brake-actuator offset [N m]")
    u0: float = Field(0.415, ge=0, lt=1, description="brake-actuator dead zone [-]")

    def kernel(self) -> ActuatorKernel:  # noqa: D102
        return _kernel(ActuatorKind.DC_MOTOR, c31=self.c31, b1=self.b1, b2=self.b2, u0=self.u0)

    @property
    def command_range(self) -> tuple[float, float]:  # noqa: D102
        return 0.0, 1.0

    @property
    def max_torque(self) -> float:
        """b(1) [N m]."""
        return self.b1 + self.b2


class Hydraulic(Actuator):
    """Hydraulic brake: first-order lag, rate limit and torque limit."""

    kind: ClassVar[ActuatorKind] = ActuatorKind.HYDRAULIC
    time_constant: float = Field(0.01, gt=0, description="lag τ [s]")
    rate_limit: float = Field(30_000.0, gt=0, description="torque-rate limit [N m/s]")
    limit: float = Field(3000.0, gt=0, description="torque limit [N m]")

    def kernel(self) -> ActuatorKernel:  # noqa: D102
        return _kernel(ActuatorKind.HYDRAULIC, limit=self.limit,
                       time_constant=self.time_constant, rate_limit=self.rate_limit)

    @property
    def command_range(self) -> tuple[float, float]:  # noqa: D102
        return 0.0, self.limit

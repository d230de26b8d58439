"""Two reference controllers: the rig maker's relay on slip and a constant command."""

from __future__ import annotations

import numpy as np

from abslab._jit import jit
from abslab.controllers.base import (
    KIND_CONSTANT,
    KIND_RELAY,
    Controller,
    ControllerSpec,
    Measurement,
    _empty_spec,
)
from abslab.errors import check_range


@jit
def relay_step(switch_slip: float, on: float, off: float, slip: float) -> float:
    """The relay law: ``on`` below the switch point, ``off`` at or above it."""
    return on if slip < switch_slip else off


class Relay(Controller):
    """The rig maker's demo controller: brake fully on below ``switch_slip``, off above it.

    Parameters
    ----------
    switch_slip
        Switch point in (0, 1).
    on
        Command while the slip is below the switch point; ``None`` takes the plant's largest
        command (duty 1 on the PWM actuator).
    off
        Command above the switch point.
    """

    name = "relay"

    def __init__(self, switch_slip: float = 0.1, *, on: float | None = None, off: float = 0.0):
        self.switch_slip = check_range("controller.switch_slip", switch_slip, gt=0.0, lt=1.0)
        self.on = on
        self.off = off

    def reset(self, *, Ts: float, command_range: tuple[float, float],  # noqa: D102
              rng: np.random.Generator | None = None) -> None:
        super().reset(Ts=Ts, command_range=command_range, rng=rng)
        self._params = np.array([self.switch_slip, self._finite_on(self.on), self.off])

    def step(self, m: Measurement) -> float:  # noqa: D102
        m.check()
        p = self._params
        return float(relay_step(p[0], p[1], p[2], m.slip))

    def compiled_spec(self) -> ControllerSpec:  # noqa: D102
        return _empty_spec(KIND_RELAY, self._params)

    def describe(self) -> dict[str, object]:  # noqa: D102
        return {"kind": self.name, "switch_slip": self.switch_slip, "on": self.on, "off": self.off}


class Constant(Controller):
    """A constant command (torque in N m, or PWM duty)."""

    name = "constant"

    def __init__(self, value: float):
        self.value = check_range("controller.value", value, ge=0.0)

    def step(self, m: Measurement) -> float:  # noqa: D102
        return self.value

    def compiled_spec(self) -> ControllerSpec:  # noqa: D102
        return _empty_spec(KIND_CONSTANT, np.array([self.value]))

    def describe(self) -> dict[str, object]:  # noqa: D102
        return {"kind": self.name, "value": self.value}

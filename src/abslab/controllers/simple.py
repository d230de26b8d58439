"""Two reference controllers: the rig maker's relay on slip and a constant command."""

from __future__ import annotations

from abslab.controllers.base import Controller, Measurement
from abslab.errors import check_range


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

    def step(self, m: Measurement) -> float:  # noqa: D102
        m.check()
        return self._finite_on(self.on) if m.slip < self.switch_slip else self.off

    def describe(self) -> dict[str, object]:  # noqa: D102
        return {"kind": self.name, "switch_slip": self.switch_slip, "on": self.on, "off": self.off}


class Constant(Controller):
    """A constant command (torque in N m, or PWM duty)."""

    name = "constant"

    def __init__(self, value: float):
        self.value = check_range("controller.value", value, ge=0.0)

    def step(self, m: Measurement) -> float:  # noqa: D102
        return self.value

    def describe(self) -> dict[str, object]:  # noqa: D102
        return {"kind": self.name, "value": self.value}

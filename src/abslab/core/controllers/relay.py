"""The rig maker's demo controller: a relay on slip."""

from __future__ import annotations

from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from abslab.core.controllers.base import CompiledController, Measurement, StepContext, register_step
from abslab.core.controllers.registry import ControllerEntry, register
from abslab.core.params import ParamModel


class RelayConfig(ParamModel):
    """The maker's relay on slip."""

    error_prefix: ClassVar[str] = "controller"
    kind: Literal["relay"]
    switch_slip: float = Field(0.1, gt=0, lt=1, description="switch point [-]")
    on: float | None = Field(None, ge=0,
                             description="command below the switch point; None: the largest")
    off: float = Field(0.0, ge=0, description="command at or above the switch point")


class RelaySpec(NamedTuple):
    """The compiled relay: switch point and the two commands."""

    switch_slip: float
    on: float
    off: float


@register_step(RelaySpec)
def relay_step(spec: RelaySpec, m: Measurement, ctx: StepContext, sig: NDArray[np.float64],
               row: int) -> float:
    """The relay law: ``on`` below the switch point, ``off`` at or above it."""
    return spec.on if m.slip < spec.switch_slip else spec.off


class Relay(CompiledController):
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
    step_fn = relay_step

    def __init__(self, switch_slip: float = 0.1, *, on: float | None = None, off: float = 0.0):
        self.config = RelayConfig(kind="relay", switch_slip=switch_slip, on=on, off=off)
        self.switch_slip, self.on, self.off = (self.config.switch_slip, self.config.on,
                                               self.config.off)

    def make_spec(self) -> RelaySpec:  # noqa: D102
        return RelaySpec(self.switch_slip, self.finite_on(self.on), self.off)

    def describe(self) -> dict[str, object]:  # noqa: D102
        return self.config.model_dump()


def _build(cfg: RelayConfig, plant: Any) -> Relay:
    return Relay(cfg.switch_slip, on=cfg.on, off=cfg.off)


register(ControllerEntry("relay", RelayConfig, _build, presets={
    "quarter_car": {"relay": {"kind": "relay", "switch_slip": 0.1, "on": 3000.0}},
    "inteco": {"relay": {"kind": "relay", "switch_slip": 0.1, "on": 300.0}},
}, tuning={"switch_slip": (0.02, 0.3, False)}))

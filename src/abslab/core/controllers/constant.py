"""A constant command (torque in N m, or PWM duty): the "no ABS" reference when saturated."""

from __future__ import annotations

from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from abslab.core.controllers.base import CompiledController, Measurement, StepContext, register_step
from abslab.core.controllers.registry import ControllerEntry, register
from abslab.core.params import ParamModel


class ConstantConfig(ParamModel):
    """A constant command."""

    error_prefix: ClassVar[str] = "controller"
    kind: Literal["constant"]
    value: float = Field(ge=0, description="the command (N m, or PWM duty)")


class ConstantSpec(NamedTuple):
    """The compiled constant controller: just its value."""

    value: float


@register_step(ConstantSpec)
def constant_step(spec: ConstantSpec, m: Measurement, ctx: StepContext,
                  sig: NDArray[np.float64], row: int) -> float:
    """The held command."""
    return spec.value


class Constant(CompiledController):
    """A constant command (torque in N m, or PWM duty)."""

    name = "constant"
    step_fn = constant_step

    def __init__(self, value: float):
        self.config = ConstantConfig(kind="constant", value=value)
        self.value = self.config.value

    def make_spec(self) -> ConstantSpec:  # noqa: D102
        return ConstantSpec(self.value)

    def describe(self) -> dict[str, object]:  # noqa: D102
        return self.config.model_dump()


def _build(cfg: ConstantConfig, plant: Any) -> Constant:
    return Constant(cfg.value)


register(ControllerEntry("constant", ConstantConfig, _build, presets={
    "quarter_car": {"none": {"kind": "constant", "value": 3000.0}},
    "inteco": {"none": {"kind": "constant", "value": 300.0}},
}))

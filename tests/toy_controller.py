"""A toy compiled controller, added the way a built-in one is.

Config model, spec, registered step, class, registry entry.  Used by test_registry.py.
"""

from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from pydantic import Field

from abslab.core.controllers import CompiledController, ControllerEntry, register_step
from abslab.core.params import ParamModel


class ToyConfig(ParamModel):
    error_prefix: ClassVar[str] = "controller"
    kind: Literal["toy_p"]
    gain: float = Field(gt=0)
    bias: float = Field(0.0, ge=0)


class ToySpec(NamedTuple):
    gain: float
    bias: float
    steps: np.ndarray  # one value: how many steps were taken


@register_step(ToySpec)
def toy_step(spec, m, ctx, sig, row):
    # proportional on the slip error, plus a bias; counts its own steps
    spec.steps[0] += 1.0
    u = min(max(spec.bias + spec.gain * (m.slip_ref - m.slip), ctx.u_min), ctx.u_max)
    sig[row, 0] = spec.steps[0]
    return u


class Toy(CompiledController):
    name = "toy_p"
    signal_names = ("steps",)
    step_fn = toy_step

    def __init__(self, gain: float, bias: float = 0.0):
        self.config = ToyConfig(kind="toy_p", gain=gain, bias=bias)

    def make_spec(self) -> ToySpec:
        return ToySpec(self.config.gain, self.config.bias, np.zeros(1))


def _build(cfg: ToyConfig, plant: Any) -> Toy:
    return Toy(cfg.gain, cfg.bias)


ENTRY = ControllerEntry("toy_p", ToyConfig, _build)

"""Bang-bang slip control as in MathWorks' ABS example (Simulink "sldemo_absbrake")."""

from __future__ import annotations

from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from abslab.core.controllers.base import CompiledController, Measurement, StepContext, register_step
from abslab.core.controllers.registry import ControllerEntry, register
from abslab.core.params import ParamModel


class BangBangConfig(ParamModel):
    """MathWorks-style bang-bang slip control (torque ramp ± rate)."""

    error_prefix: ClassVar[str] = "controller"
    kind: Literal["bang_bang"]
    rate: float = Field(20_000.0, gt=0, description="torque ramp [N m/s] (duty/s on PWM)")


class BangBangSpec(NamedTuple):
    """The compiled bang-bang controller: its ramp and its integrator (1 value)."""

    rate: float
    command: NDArray[np.float64]


@register_step(BangBangSpec)
def bang_bang_step(spec: BangBangSpec, m: Measurement, ctx: StepContext,
                   sig: NDArray[np.float64], row: int) -> float:
    """Integrate ±rate by the sign of the slip error into the torque command (clipped)."""
    e = m.slip_ref - m.slip
    sgn = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
    spec.command[0] = min(max(spec.command[0] + ctx.Ts * spec.rate * sgn, ctx.u_min), ctx.u_max)
    sig[row, 0] = spec.command[0]
    return float(spec.command[0])


class BangBang(CompiledController):
    """Bang-bang slip control as in MathWorks' ABS example (Simulink "sldemo_absbrake").

    The controller's ±1 output (the sign of the slip error) drives the brake pressure through
    an integrator; here the integrator is inside the controller and gives the torque command,
    ``T_cmd' = rate · sgn(λd − λ)``, clipped to the command range.  The example's hydraulic
    lag is the plant's ``hydraulic`` actuator.

    Parameters
    ----------
    rate
        Torque ramp [N m/s] (or duty per second on the rig's PWM actuator).
    """

    name = "bang_bang"
    signal_names = ("torque_cmd",)
    step_fn = bang_bang_step

    def __init__(self, rate: float = 20_000.0):
        self.config = BangBangConfig(kind="bang_bang", rate=rate)
        self.rate = self.config.rate

    def make_spec(self) -> BangBangSpec:  # noqa: D102
        return BangBangSpec(self.rate, np.zeros(1))

    def describe(self) -> dict[str, object]:  # noqa: D102
        return self.config.model_dump()


def _build(cfg: BangBangConfig, plant: Any) -> BangBang:
    return BangBang(cfg.rate)


register(ControllerEntry("bang_bang", BangBangConfig, _build, presets={
    "quarter_car": {"bang_bang": {"kind": "bang_bang", "rate": 2000.0}},
    "inteco": {"bang_bang": {"kind": "bang_bang", "rate": 200.0}},
}, tuning={"rate": (100.0, 1e5, True)}))

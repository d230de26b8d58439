"""Adding an actuator: its kernel type, its compiled dT/dt, its model (one module's worth).

A toy first-order lag without rate or torque limit, T' = (u - T)/tau, run on the quarter car
under a constant command, must follow the analytic T(t) = u (1 - exp(-t/tau)).
"""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple

import numpy as np
import pytest
from pydantic import Field

from abslab import Constant, QuarterCar, RoadProfile, simulate
from abslab._jit import jit_inline
from abslab.plants.actuators import (
    Actuator,
    ActuatorFunctions,
    actuator_functions,
    register_actuator_kernel,
)


class LagKernel(NamedTuple):
    tau: float


@jit_inline
def lag_deriv(act, u, torque):
    return (u - torque) / act.tau


register_actuator_kernel(LagKernel, ActuatorFunctions(lag_deriv, direct=False))


class Lag(Actuator):
    kind: ClassVar = None
    tau: float = Field(0.02, gt=0)

    def kernel(self) -> LagKernel:
        return LagKernel(self.tau)

    @property
    def command_range(self) -> tuple[float, float]:
        return 0.0, 2000.0


@pytest.mark.slow  # compiles the loop afresh for a type from outside abslab
def test_a_registered_actuator_follows_its_analytic_step_response():
    u, tau = 400.0, 0.02
    res = simulate(QuarterCar(actuator=Lag(tau=tau)), RoadProfile.constant("dry-asphalt"),
                   Constant(u), speed=20.0, t_max=0.1, substeps=4)
    t, torque = res.t, res["torque"]
    exact = u * (1.0 - np.exp(-t / tau))
    # RK4 with h = Ts/4 = 0.125 ms on a 20 ms lag: error far below 1e-9 of u
    assert np.max(np.abs(torque - exact)) < 1e-9 * u
    assert torque[-1] == pytest.approx(u * (1 - math.exp(-t[-1] / tau)), rel=1e-12)


def test_an_unregistered_actuator_kernel_is_named():
    class Stray(NamedTuple):
        x: float

    with pytest.raises(TypeError, match="actuator kernel Stray: no compiled actuator"):
        actuator_functions(Stray)
    with pytest.raises(ValueError, match="registered already"):
        register_actuator_kernel(LagKernel, ActuatorFunctions(lag_deriv, direct=False))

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
from abslab.core._jit import jit_inline
from abslab.core.plants.actuators import (
    Actuator,
    ActuatorEntry,
    ActuatorFunctions,
    DriveSlot,
    actuator_functions,
    register_actuator,
    register_actuator_kernel,
    unregister_actuator,
)
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import build_plant, run_scenario
from abslab.workflows.standard import standard_tests, with_controller


class LagKernel(NamedTuple):
    tau: float


@jit_inline
def lag_deriv(act, drive, torque):
    return (drive[DriveSlot.COMMAND] - torque) / act.tau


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


@pytest.fixture
def lag_by_name():
    register_actuator(ActuatorEntry("toy_lag", Lag, None, "a first-order lag (test)"))
    yield
    unregister_actuator("toy_lag")


def _scenario(plant: dict) -> dict:
    d = with_controller(standard_tests()["stop-20-compact-snow"], "pid",
                        "quarter_car").model_dump(mode="json")
    d["plant"] = plant
    d["controller"] = {"kind": "constant", "value": 400.0}
    d["sim"]["t_max"] = 0.1
    return d


@pytest.mark.slow  # compiles the loop afresh for a type from outside abslab
def test_a_registered_actuator_is_named_in_scenario_files(lag_by_name):
    sc = scenario_from_dict(_scenario({"kind": "quarter_car", "actuator": "toy_lag",
                                       "actuator_params": {"tau": 0.01}}))
    plant = build_plant(sc)
    assert isinstance(plant.actuator, Lag) and plant.actuator.tau == 0.01
    res = run_scenario(sc)
    exact = 400.0 * (1.0 - np.exp(-res.t / 0.01))
    assert np.max(np.abs(res["torque"] - exact)) < 1e-9 * 400.0


def test_a_named_actuator_is_validated_by_name_and_field(lag_by_name):
    for plant, message in (
        ({"kind": "quarter_car", "actuator": "valve"},
         r"plant.actuator = 'valve': not an actuator of the quarter_car; one of torque, "
         r"hydraulic, valves, toy_lag"),
        ({"kind": "quarter_car", "actuator": "toy_lag", "actuator_params": {"tau": -1.0}},
         r"plant.actuator_params.tau = -1.0: .*greater than 0"),
        ({"kind": "quarter_car", "actuator": "toy_lag", "torque_limit": 100.0},
         r"plant.actuator = 'toy_lag': a registered actuator takes its limits from "
         r"plant.actuator_params"),
        ({"kind": "quarter_car", "actuator": "hydraulic", "actuator_params": {"tau": 1.0}},
         r"plant.actuator_params = \{'tau': 1.0\}: for a registered actuator; the "
         r"'hydraulic' actuator"),
    ):
        with pytest.raises(ConfigError, match=message):
            scenario_from_dict(_scenario(plant))
    with pytest.raises(ValueError, match="cannot be removed"):
        unregister_actuator("hydraulic")
    with pytest.raises(ValueError, match="registered already"):
        register_actuator(ActuatorEntry("toy_lag", Lag))

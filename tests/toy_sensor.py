"""A toy sensor model, added the way a built-in one is: one module plus one registry line.

A wheel-speed sensor that reads the true wheel speed rounded to a step of ``step`` rad/s
(``floor(ω / step + 1/2) step``) and the true vehicle speed, with no noise, delay or state.
Its parameter model is a ``SensorModel`` subclass with its own ``kind`` (the estimator and
its fields come with it), its kernel type carries the estimator's kernel as ``est``, and its
compiled ``sense`` is registered for that type.  Used by test_sensor_registry.py.
"""

import math
from typing import Any, ClassVar, Literal, NamedTuple

from pydantic import Field

from abslab.core._jit import jit_inline
from abslab.core.estimator import EstimatorKernel, NoEstimator
from abslab.core.plants.core import StateSlot, wheel_slots
from abslab.core.plants.kernel import car_speed
from abslab.core.sensors import (
    SensorFunctions,
    SensorModel,
    register_sensor_kernel,
    register_sensor_model,
)


class QuantisedModel(SensorModel):                  # 1. the parameter model: kind and fields
    error_prefix: ClassVar[str] = "sensors"
    kind: Literal["toy_quantised"] = "toy_quantised"
    step: float = Field(0.5, gt=0, le=100, description="wheel-speed step [rad/s]")

    def kernel(self, nominal: dict[str, float] | None = None) -> "QuantisedKernel":
        return QuantisedKernel(self.step, self.estimator_kernel(nominal))


class QuantisedKernel(NamedTuple):                  # 2. its kernel type (with the estimator)
    step: float
    est: EstimatorKernel | NoEstimator


@jit_inline                                          # 3. its compiled sense
def quantised_sense(plant, sensors, buf, c, k, x, ts):
    w = x[wheel_slots(plant, c)[0]]
    w_m = math.floor(w / sensors.step + 0.5) * sensors.step
    return w_m, car_speed(plant, x[StateSlot.Y])


register_sensor_kernel(QuantisedKernel, SensorFunctions(sense=quantised_sense))


def register() -> Any:                               # 4. the registry line (the tests call it)
    return register_sensor_model(QuantisedModel)

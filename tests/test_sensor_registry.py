"""Adding a sensor model: one module plus one registry line (tests/toy_sensor.py).

The toy model is picked by ``[sensors] kind`` in a scenario, runs through the compiled loop
and the Python loop (its loops are compiled afresh: a type from outside abslab), reads what
its formula says to the bit, and an unknown kind or an unregistered kernel is refused by name.
"""

from __future__ import annotations

import copy
from typing import Any, NamedTuple

import numpy as np
import pytest

import toy_sensor
from abslab.core.loop import simulate
from abslab.core.sensors import (
    SENSOR_MODELS,
    SensorFunctions,
    SensorModel,
    register_sensor_kernel,
    unregister_sensor_model,
)
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import build_controller, build_plant, build_road, build_sensors
from abslab.workflows.standard import standard_tests, with_controller


@pytest.fixture
def toy():
    toy_sensor.register()
    yield toy_sensor
    unregister_sensor_model("toy_quantised")


def _scenario(sensors: dict[str, Any]) -> dict[str, Any]:
    d = with_controller(standard_tests()["stop-20-compact-snow"], "pid",
                        "quarter_car").model_dump(mode="json")
    d["sensors"] = sensors
    d["sim"]["t_max"] = 0.5
    return d


def test_an_unknown_sensor_kind_is_refused_by_name():
    with pytest.raises(ConfigError, match=r"sensors.kind = 'toy_quantised': unknown; one of "
                                          r"'standard'"):
        scenario_from_dict(_scenario({"kind": "toy_quantised", "step": 1.0}))
    # the standard model's fields still validate, with or without its kind
    sc = scenario_from_dict(_scenario({"teeth": 48}))
    assert type(sc.sensors) is SensorModel and sc.sensors.kind == "standard"
    with pytest.raises(ValueError, match="cannot be removed"):
        unregister_sensor_model("standard")


@pytest.mark.slow  # compiles the loops afresh for the toy sensor model
def test_the_toy_sensor_model_runs_from_a_scenario_and_reads_its_formula(toy):
    assert "toy_quantised" in SENSOR_MODELS
    sc = scenario_from_dict(_scenario({"kind": "toy_quantised", "step": 2.0}))
    assert type(sc.sensors).__name__ == "QuantisedModel" and sc.sensors.step == 2.0
    with pytest.raises(ConfigError, match=r"sensors.step = -1.0: .*greater than 0"):
        scenario_from_dict(_scenario({"kind": "toy_quantised", "step": -1.0}))
    plant, road = build_plant(sc), build_road(sc)
    kw = dict(speed=sc.initial.speed, t_max=0.5, sensors=build_sensors(sc))
    a = simulate(plant, road, build_controller(sc, plant), **kw)
    b = simulate(plant, road, build_controller(sc, plant), compiled=False, **kw)
    for k in a.signals:
        assert np.array_equal(a[k], b[k]), k
    # the measurement is the formula applied to the true wheel speed, sample by sample
    step = 2.0
    expected = np.floor(a["omega_wheel"] / step + 0.5) * step
    assert np.array_equal(a["omega_meas"], expected)
    assert np.array_equal(a["v_meas"], a["v_car"])
    assert len(np.unique(a["omega_meas"])) < len(np.unique(a["omega_wheel"])) / 10
    # and it changes the run: the standard ideal sensors brake differently
    ideal = simulate(plant, road, build_controller(sc, plant), speed=sc.initial.speed,
                     t_max=0.5)
    assert not np.array_equal(ideal["command"], a["command"][:ideal.n_samples])


class _Stray(NamedTuple):
    step: float


def test_an_unregistered_or_malformed_sensor_kernel_is_refused_by_name(toy):
    with pytest.raises(ValueError, match="lacks the field 'est'"):
        register_sensor_kernel(_Stray, SensorFunctions(sense=None))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="registered already"):
        register_sensor_kernel(toy_sensor.QuantisedKernel, SensorFunctions(sense=None))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="registered already"):
        toy_sensor.register()

    class Unregistered(toy_sensor.QuantisedModel):
        def kernel(self, nominal: Any = None) -> Any:
            return copy.copy(_StrayWithEst(1.0, self.estimator_kernel(nominal)))

    sc = scenario_from_dict(_scenario({"kind": "toy_quantised"}))
    plant = build_plant(sc)
    with pytest.raises(TypeError, match=r"sensor kernel _StrayWithEst: no compiled sensor "
                                        r"functions are registered"):
        simulate(plant, build_road(sc), build_controller(sc, plant), speed=10.0,
                 t_max=0.01, sensors=Unregistered())


class _StrayWithEst(NamedTuple):
    step: float
    est: Any

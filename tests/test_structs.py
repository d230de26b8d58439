"""Kernel structs are filled by field name from their parameter models (abslab.core.params)."""

from __future__ import annotations

from typing import Any, NamedTuple, get_type_hints

import pytest
from pydantic import BaseModel, ValidationError, model_validator

from abslab.core.estimator import EstimatorKernel
from abslab.core.learning import LawKernel, LearningLaw
from abslab.core.params import ParamModel, kernel_struct
from abslab.core.plants.inteco import IntecoParams, RigKernel
from abslab.core.plants.quarter_car import CarKernel, QuarterCarParams
from abslab.core.sensors import PeakEstimator, SensorKernel, SensorModel


def distinct(model: type[BaseModel]) -> Any:
    """The model with every number moved off its default by its own small step.

    So that two fields with equal defaults no longer look alike: a struct filled from the
    wrong field would show it.
    """
    m = model()
    for i, name in enumerate(model.model_fields):
        v = getattr(m, name)
        if isinstance(v, bool) or not isinstance(v, float | int):
            continue
        candidates = ((v + 8 * (i + 1), v + i + 1) if isinstance(v, int)
                      else (v * (1 - 1e-3 * (i + 1)), v + 1e-3 * (i + 1)))
        for candidate in candidates:
            if candidate == v:
                continue
            try:
                m = model.model_validate(m.model_dump() | {name: candidate})
                break
            except ValidationError:
                continue
    return m


class _EveryMethodsEstimator(PeakEstimator):
    """The estimator without its cross-check, so that :func:`distinct` can move every field.

    (A field of another method than the configured one is refused off its default.)
    """

    @model_validator(mode="after")
    def _fields_the_method_uses(self) -> _EveryMethodsEstimator:
        return self


# (model, what makes the struct, the struct, struct fields that come from other values)
PAIRS = [
    (LearningLaw, lambda m: m.kernel(), LawKernel, {"variant"}),
    (_EveryMethodsEstimator, lambda m: m.kernel(1.1, 0.3, 0.01, 4000.0, True), EstimatorKernel,
     {"on", "gain", "J", "r", "d", "fz", "slope_method", "probe_method", "slip_min"}),
    (SensorModel, lambda m: m.kernel(), SensorKernel,
     {"speed_mode", "accel_error", "initial_bias", "est"}),
    (IntecoParams, lambda m: m.kernel(), RigKernel, {"sin_phi", "cos_phi"}),
    (QuarterCarParams, lambda m: m.kernel(), CarKernel, {"k_aero", "g"}),
]


@pytest.mark.parametrize(("model", "make", "struct", "derived"), PAIRS,
                         ids=[p[2].__name__ for p in PAIRS])
def test_every_struct_field_comes_from_its_namesake(model, make, struct, derived):
    m = distinct(model)
    k = make(m)
    assert type(k) is struct
    hints = get_type_hints(struct)
    for f in struct._fields:
        v = getattr(k, f)
        if hints[f] in (float, int, bool):
            assert type(v) is hints[f], f"{struct.__name__}.{f}: {type(v).__name__}"
        if f not in derived:
            assert f in model.model_fields, f"{struct.__name__}.{f} has no namesake"
            assert v == getattr(m, f), f"{struct.__name__}.{f}"
    floats = [getattr(k, f) for f in struct._fields if hints[f] is float and f not in derived]
    # the perturbation made the namesakes distinct, so the test above can see a swap
    assert len(set(floats)) == len(floats)


def test_derived_values():
    est = PeakEstimator(torque_gain_error=0.1, method="slope").kernel(1.0, 0.3, 0.0, 1.0, True)
    assert est.gain == 1.1 and est.slope_method and est.on
    car = QuarterCarParams(rho=1.2, CdA=0.5).kernel()
    assert car.k_aero == pytest.approx(0.3) and car.g == 9.81


class _Cfg(ParamModel):
    a: float = 1.0
    b: float = 2.0
    note: str = "x"


class _S(NamedTuple):
    b: float
    a: float
    n: int


def test_the_helper_fills_by_name_and_names_what_is_wrong():
    s = kernel_struct(_S, _Cfg(a=3.0, b=4.0), omit=("note",), n=2.0)
    assert s == _S(b=4.0, a=3.0, n=2) and type(s.n) is int
    with pytest.raises(TypeError, match=r"model fields \['note'\] reach no struct field"):
        kernel_struct(_S, _Cfg(), n=1)
    with pytest.raises(TypeError, match=r"struct field 'n' is given by neither"):
        kernel_struct(_S, _Cfg(), omit=("note",))
    with pytest.raises(TypeError, match=r"derived \['zz'\] are not fields of _S"):
        kernel_struct(_S, _Cfg(), omit=("note",), n=1, zz=3)
    with pytest.raises(TypeError, match=r"omit \['nope'\] are not fields of _Cfg"):
        kernel_struct(_S, _Cfg(), omit=("note", "nope"), n=1)

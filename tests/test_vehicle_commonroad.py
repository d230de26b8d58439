"""The two-track vehicle against the CommonRoad multi-body model, open loop.

The manoeuvres and the runs are those of ``scripts/vehicle_validation.py`` (which writes the
table in docs/vehicle-validation.md); here the agreement is checked against bounds a little
above what was measured, so that a change to either model that moves them fails.  Every
difference that remains has a reason in docs/vehicle.md (CommonRoad's suspension, camber and
tyre offsets; abslab's one friction curve for both directions).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "vehicle_validation.py"


@pytest.fixture(scope="module")
def validation():
    spec = importlib.util.spec_from_file_location("vehicle_validation", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    yield mod
    del sys.modules[spec.name]


def _case(mod, name):
    return next(c for c in mod.CASES if c.name == name)


def test_straight_line_braking_agrees(validation):
    g = validation.agreement(_case(validation, "straight-braking"))
    assert g["vx"] < 0.02  # measured 0.006 m/s
    assert g["path_gap"] < 0.1  # 0.02 m after 28 m
    assert g["wheel_rel"] < 0.03  # 1.3 %: CommonRoad's pitch and tyre deflection at the start
    assert g["yaw_rate"] < 0.005  # CommonRoad yaws a little from its tyres' lateral offsets


def test_a_steering_step_agrees(validation):
    g = validation.agreement(_case(validation, "steering-step"))
    peak = g["yaw_rate_peak"]
    assert peak > 0.2  # it did turn: about v δ / L
    assert g["yaw_rate_end"] < 0.02 * peak  # measured 1.6 %
    assert g["yaw_rate"] < 0.06 * peak  # 4.9 %, in the first tenths of a second (its roll)
    assert g["path_gap"] < 0.5  # 0.26 m after 59 m
    assert g["vy"] < 0.1 and g["vx"] < 0.05 and g["wheel_rel"] < 0.01


def test_braking_in_a_turn_agrees(validation):
    g = validation.agreement(_case(validation, "braking-in-a-turn"))
    peak = g["yaw_rate_peak"]
    assert g["yaw_rate_end"] < 0.03 * peak  # measured 1.4 %
    assert g["yaw_rate"] < 0.12 * peak  # 9.5 %, early, while CommonRoad's body pitches and rolls
    assert g["path_gap"] < 0.5  # 0.25 m after 30 m
    assert g["vy"] < 0.1 and g["vx"] < 0.03 and g["wheel_rel"] < 0.04


def test_the_comparison_can_fail(validation):
    # the check is sensitive: abslab's first draft (a softer front, κ_f = 0.5, κ_r = 0.75)
    # turns a third less than CommonRoad in the steering step
    from abslab.core.plants import vehicle

    case = _case(validation, "steering-step")
    real = vehicle.VehicleParams
    try:
        validation.VehicleParams = lambda **kw: real(**kw, kappa_f=0.5, kappa_r=0.75)
        g = validation.agreement(case)
    finally:
        validation.VehicleParams = real
    assert g["yaw_rate_end"] > 0.2 * g["yaw_rate_peak"]


def test_with_commonroads_tyre_and_the_suspension_it_agrees_closer(validation):
    # CommonRoad's own tyre and abslab's suspension at CommonRoad's suspension parameters:
    # the path in the turn and the pitch under braking (measured 0.02 m after 30 m, 28.2
    # against 30.4 mrad), the roll in the steering step (78.0 against 73.6 mrad)
    g = validation.agreement(_case(validation, "braking-in-a-turn"), "suspension")
    assert g["path_gap"] < 0.06 and g["yaw_rate"] < 0.05 * g["yaw_rate_peak"]
    s = validation.agreement(_case(validation, "straight-braking"), "suspension")
    assert s["pitch_end"] == pytest.approx(s["pitch_end_cr"], rel=0.12)
    assert s["pitch_end"] > 0.02  # nose down, about 1.6°
    r = validation.agreement(_case(validation, "steering-step"), "suspension")
    assert r["roll_end"] == pytest.approx(r["roll_end_cr"], rel=0.1)
    assert r["roll_end"] > 0.05  # the left side up in a left turn

"""The standard braking tests as named scenarios, and controller presets for each plant.

Tests (on the quarter car, hydraulic brake, ideal sensors), each with the "no ABS" reference
in the controller matrix (``none``: full brake torque, the wheel locks):

- ``stop-20-<surface>`` and ``stop-100-<surface>``: straight-line stops from 20 m/s and from
  100 km/h on each surface of a set;
- ``mujump-high-low``: dry asphalt for the first 20 m, then rough ice; ``mujump-low-high``:
  rough ice for the first 20 m, then dry asphalt; both from 100 km/h, switching by travelled
  distance as a test track does.

Two surface sets (:data:`abslab.core.roads.SURFACE_SETS`): ``paper`` (the tests above, on the
paper's flat-topped curves) and ``realistic`` (measured Burckhardt curves and sharp-peaked
ones; its μ-jumps are ``mujump-high-low-realistic`` and ``mujump-low-high-realistic``, on its
dry asphalt and peaked ice).

Controller presets: the gains of each controller for each plant, defined in each controller's
module.  The rig's are the paper scenario's; the quarter car's were chosen by a small grid on
the dry-asphalt 100 km/h and compact-snow 20 m/s stops (docs/standard-tests.md).
"""

from __future__ import annotations

import copy
from typing import Any

from abslab.core.controllers.registry import CONTROLLERS, presets
from abslab.core.loop import PRODUCTION_CONTROL_PERIOD
from abslab.core.plants.actuators import accepted_actuators
from abslab.core.plants.quarter_car import PRODUCTION_RELAXATION_LENGTH
from abslab.core.plants.registry import plant_entry, plant_kinds
from abslab.core.plants.valves import PRODUCTION_VALVES
from abslab.core.plants.vehicle import (
    PRODUCTION_RELAXATION_X,
    PRODUCTION_RELAXATION_Y,
    SIMILARITY_TYRE,
    VEHICLE_SETS,
)
from abslab.core.roads import SURFACE_SETS
from abslab.core.sensors import SENSING_PRESETS
from abslab.errors import ConfigError
from abslab.workflows.config import Scenario, controller_kinds, scenario_from_dict

#: The paper set's stop surfaces.
SURFACES = SURFACE_SETS["paper"][0]
V100 = 100 / 3.6
#: Where a μ-jump test switches surface on a car [m] (each plant kind may move it:
#: :attr:`abslab.core.plants.registry.PlantEntry.mujump_distance`).
MUJUMP_DISTANCE = 20.0

#: Controller presets of the built-in plant kinds: name -> controller table, from each
#: registered controller's entry (:mod:`abslab.core.controllers.registry`), as at import;
#: :func:`plant_presets` is live and covers every registered plant.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    kind: presets(kind) for kind in ("quarter_car", "inteco")
}


def plant_presets(plant_kind: str) -> dict[str, dict[str, Any]]:
    """Every controller preset for a plant kind, from the registries as they are now.

    A plant may borrow another kind's presets
    (:attr:`~abslab.core.plants.registry.PlantEntry.presets_from`); a preset whose kind needs
    an actuator the plant does not take (the rule-based ABS: the valves) is left out.
    """
    entry = plant_entry(plant_kind)
    accepted = accepted_actuators(plant_kind, entry.actuators)

    def fits(table: dict[str, Any]) -> bool:
        name = table.get("kind")
        kind = CONTROLLERS.get(name) if isinstance(name, str) else None
        need = kind.plant if kind is not None else None
        return need is None or need.get("actuator") in accepted
    return {n: t for n, t in presets(entry.preset_kind).items() if fits(t)}


def _base(name: str, description: str, speed: float, segments: list[dict[str, Any]],
          by: str) -> dict[str, Any]:
    return {
        "name": name, "description": description, "seed": 0,
        "plant": {"kind": "quarter_car", "actuator": "hydraulic"},
        "road": {"by": by, "segments": segments},
        "initial": {"speed": speed, "slip": 0.0},
        "sim": {"Ts": 5e-4, "substeps": 4, "t_max": 60.0, "v_stop": 0.5},
        "controller": copy.deepcopy(PRESETS["quarter_car"]["pid"]),
    }


#: The name of the car's tests among the test sets (:func:`vehicle_tests`).
CAR_TESTS = "car"
#: Every test set: the quarter car's surface sets, then the car's.
TEST_SETS = (*SURFACE_SETS, CAR_TESTS)
#: The car's surfaces (the realistic set's): the high- and low-μ sides of its split-μ tests
#: and the bend's.  The low side is snow: R13-H's split-μ test asks k_H ≥ 0.5 and
#: k_H / k_L ≥ 2 (here 1.17 / 0.19); ISO 14512 leaves the pair open.
CAR_HIGH, CAR_LOW = "burckhardt-dry-asphalt", "burckhardt-snow"
#: The driver of the tests that correct the steering: pure pursuit, 0.5 s of preview (at
#: least 5 m).
CAR_DRIVER = {"driver_preview": 0.5}
#: The driver's pedal in every car test: full demand after 0.13 s (the valves' own pedal
#: ramp, for the torque-commanded brakes).
CAR_PEDAL = {"pedal_time": 0.13}


def _car(name: str, description: str, speed: float, segments: list[dict[str, Any]], *,
         by: str = "time", overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    d = _base(name, description, speed, segments, by)
    d["plant"] = {"kind": "vehicle", "actuator": "hydraulic",
                  "overrides": CAR_PEDAL | (overrides or {})}
    return d


def vehicle_tests() -> dict[str, dict[str, Any]]:
    """The car's tests (the two-track vehicle, hydraulic brake), as scenario dicts.

    - ``car-stop-100-<surface>``: straight-line stops from 100 km/h on each surface of the
      realistic set, the driver keeping the car on its line (as on a test track: held, the
      car this set describes turns away on ice under every controller that cycles its
      wheels out of step);
    - ``car-mujump-high-low``, ``car-mujump-low-high``: its μ-jump pair, 20 m then the other,
      the driver keeping the line;
    - ``split-mu-100`` (ISO 14512): from 100 km/h with the left wheels on dry asphalt and the
      right ones on snow, the steering wheel's angle held; ``split-mu-100-hands-loose``: the
      same with the driver's hands loosely on it (no torque: the steering system and the
      scrub radius steer the wheels); ``split-mu-100-driver``: the same with the driver
      keeping the car on its straight line;
    - ``brake-in-turn-80`` (ISO 7975): from steady cornering at 80 km/h on a 100 m radius
      on dry asphalt (a_y ≈ 4.9 m/s²), the steering then held;
    - ``r13h-split-50``: UN R13-H Annex 6's split-μ test as abslab reads it, from 50 km/h,
      the driver correcting (its steering corrections are the verdict).

    The driver ramps the pedal in 0.13 s (:data:`CAR_PEDAL`).  None of these roads was used
    to choose any controller's gains (the presets are the quarter car's).
    """
    tests: dict[str, dict[str, Any]] = {}
    for surf in SURFACE_SETS["realistic"][0]:
        name = f"car-stop-100-{surf}"
        tests[name] = _car(name, f"car: straight-line stop from 100 km/h on {surf}, the "
                           "driver keeping the line", V100, [{"surface": surf}],
                           overrides=CAR_DRIVER)
    high, low = SURFACE_SETS["realistic"][1]
    for a, b, label in ((high, low, "high-low"), (low, high, "low-high")):
        name = f"car-mujump-{label}"
        tests[name] = _car(name, f"car: μ-jump {label.replace('-', ' -> ')}: {a} for 20 m, "
                           f"then {b}, from 100 km/h, the driver keeping the line", V100,
                           [{"surface": a}, {"surface": b, "start": 20.0}], by="distance",
                           overrides=CAR_DRIVER)
    split = [{"surface": CAR_HIGH, "right": CAR_LOW}]
    tests["split-mu-100"] = _car(
        "split-mu-100", f"car, ISO 14512: split μ ({CAR_HIGH} left, {CAR_LOW} right) from "
        "100 km/h, steering held", V100, split)
    tests["split-mu-100-hands-loose"] = _car(
        "split-mu-100-hands-loose", f"car, ISO 14512: split μ ({CAR_HIGH} left, {CAR_LOW} "
        "right) from 100 km/h, the driver's hands loosely on the steering wheel (no torque)",
        V100, split, overrides={"steering_hold": "torque", "steering_torque": 0.0})
    tests["split-mu-100-driver"] = _car(
        "split-mu-100-driver", f"car, ISO 14512: split μ ({CAR_HIGH} left, {CAR_LOW} "
        "right) from 100 km/h, the driver keeping the line", V100, split, overrides=CAR_DRIVER)
    tests["brake-in-turn-80"] = _car(
        "brake-in-turn-80", f"car, ISO 7975: braking from steady cornering at 80 km/h on a "
        f"100 m radius, {CAR_HIGH}, steering held", 80 / 3.6, [{"surface": CAR_HIGH}],
        overrides={"path_radius": 100.0})
    tests["r13h-split-50"] = _car(
        "r13h-split-50", f"car, UN R13-H Annex 6 split μ ({CAR_HIGH} left, {CAR_LOW} right) "
        "from 50 km/h, the driver correcting", 50 / 3.6, split, overrides=CAR_DRIVER)
    for t in tests.values():
        t["controller"] = copy.deepcopy(PRESETS["quarter_car"]["pid"])
    return tests


def standard_tests(surfaces: str | None = "paper") -> dict[str, dict[str, Any]]:
    """The standard tests of a test set as scenario dicts (``None``: every set).

    The sets: the quarter car's surface sets (``"paper"``, ``"realistic"``) and the car's
    (``"car"``, :func:`vehicle_tests`).  The controller is the PID preset; compare swaps it.
    """
    if surfaces is None:
        return {n: t for s in TEST_SETS for n, t in standard_tests(s).items()}
    if surfaces == CAR_TESTS:
        return vehicle_tests()
    if surfaces not in SURFACE_SETS:
        raise ConfigError(f"surfaces = {surfaces!r}: must be one of {', '.join(TEST_SETS)}")
    stops, (high, low) = SURFACE_SETS[surfaces]
    suffix = "" if surfaces == "paper" else f"-{surfaces}"
    tests: dict[str, dict[str, Any]] = {}
    for surf in stops:
        for label, v in (("20", 20.0), ("100", V100)):
            unit = "m/s" if label == "20" else "km/h"
            name = f"stop-{label}-{surf}"
            tests[name] = _base(name, f"straight-line stop from {label} {unit} on {surf}", v,
                                [{"surface": surf, "start": 0.0}], "time")
    for a, b, label in ((high, low, "high-low"), (low, high, "low-high")):
        name = f"mujump-{label}{suffix}"
        tests[name] = _base(
            name, f"μ-jump {label.replace('-', ' -> ')}: {a} for 20 m, then {b}, "
            "from 100 km/h", V100, [{"surface": a, "start": 0.0},
                                    {"surface": b, "start": MUJUMP_DISTANCE}], "distance")
    for name, description, speed, surf, profile in ROUGH_TESTS.get(surfaces, ()):
        tests[name] = _base(name, description, speed, [{"surface": surf, "start": 0.0}],
                            "time")
        tests[name]["road"]["profile"] = dict(profile)
    return tests


#: The rough-road tests of a surface set (the quarter car's vertical model; issue 34): ISO
#: 8608 class B and C roads from 100 km/h, and a washboard whose 1.5 m corrugation excites
#: the wheel hop (13.3 Hz) at the 20 m/s it starts from.
ROUGH_TESTS: dict[str, tuple[tuple[str, str, float, str, dict[str, Any]], ...]] = {
    "realistic": (
        ("rough-b-100-burckhardt-dry-asphalt", "straight-line stop from 100 km/h on "
         "burckhardt-dry-asphalt, an ISO 8608 class B road", V100, "burckhardt-dry-asphalt",
         {"kind": "iso8608", "class": "B"}),
        ("rough-c-100-burckhardt-wet-asphalt", "straight-line stop from 100 km/h on "
         "burckhardt-wet-asphalt, an ISO 8608 class C road", V100, "burckhardt-wet-asphalt",
         {"kind": "iso8608", "class": "C"}),
        ("washboard-20-burckhardt-dry-asphalt", "straight-line stop from 20 m/s on "
         "burckhardt-dry-asphalt over a washboard (1.5 m, 15 mm) at wheel hop", 20.0,
         "burckhardt-dry-asphalt",
         {"kind": "washboard", "wavelength": 1.5, "amplitude": 0.015}),
    ),
}


def quarter_car_tests() -> dict[str, dict[str, Any]]:
    """The tests of the quarter car's surface sets (every set but the car's)."""
    return {n: t for s in SURFACE_SETS for n, t in standard_tests(s).items()}


def on_plant(test: dict[str, Any], plant_kind: str | None) -> dict[str, Any]:
    """A copy of a scenario dict, on ``plant_kind`` if given and different.

    Each plant kind takes the road with its entry's ``standard_plant`` table: the rig with
    torque input (limit 300 N m) on the Simulink parameter set, the quarter car with its
    hydraulic brake.
    """
    d = copy.deepcopy(test)
    d.setdefault("plant", {})
    current = d["plant"].get("kind", "inteco")
    d["plant"].setdefault("kind", current)
    if current == "vehicle" and plant_kind not in (None, "vehicle"):
        raise ConfigError(f"test {d.get('name')!r} is a car test (split μ, the driver, the "
                          f"bend): it runs on the vehicle plant, not the {plant_kind}")
    if (d.get("road") or {}).get("profile") and plant_kind not in (None, current):
        raise ConfigError(f"test {d.get('name')!r} is a rough-road test: it runs on the "
                          f"quarter car's vertical model, not the {plant_kind}")
    if plant_kind is not None and plant_kind != current:
        entry = plant_entry(plant_kind)
        d["plant"] = copy.deepcopy(entry.standard_plant) or {"kind": plant_kind}
        road = d.get("road") or {}
        if road.get("by") == "distance" and entry.mujump_distance != MUJUMP_DISTANCE:
            # a μ-jump where this plant's stop reaches it (the rig stops in about 3 m)
            for seg in road.get("segments", []):
                if seg.get("start") == MUJUMP_DISTANCE:
                    seg["start"] = entry.mujump_distance
            if "description" in d:
                d["description"] = d["description"].replace(
                    f"for {MUJUMP_DISTANCE:g} m", f"for {entry.mujump_distance:g} m")
    return d


#: The ``[sensors]`` fields a sensing preset does not replace: the controller's reference
#: slip (oracle or estimated) and the estimator's settings are choices of their own.
KEPT_BY_SENSING = ("kind", "reference", "estimator")


def on_sensing(test: dict[str, Any], sensing: str | None) -> dict[str, Any]:
    """A copy of a scenario dict with the sensing preset ``sensing`` (``None``: as it is).

    The scenario's own sensing fields give way to the preset's
    (:data:`abslab.core.sensors.SENSING_PRESETS`); its reference and estimator stay.
    """
    d = copy.deepcopy(test)
    if sensing is None:
        return d
    if sensing not in SENSING_PRESETS:
        raise ConfigError(f"sensing = {sensing!r}: must be one of {', '.join(SENSING_PRESETS)}")
    old = d.get("sensors") or {}
    d["sensors"] = {k: v for k, v in old.items() if k in KEPT_BY_SENSING} | {"preset": sensing}
    return d


#: The ``[plant]`` fields of the valve modulator with a torque command through its valve
#: driver: how ``actuator = "valves"`` runs a continuous controller.
VALVE_DRIVER: dict[str, Any] = {"actuator": "valves", "actuator_params": {"command": "torque"}}


def on_actuator(d: dict[str, Any], controller: dict[str, Any],
                actuator: str | None) -> dict[str, Any]:
    """The scenario dict ``d`` with the actuator its ``controller`` table needs, or ``actuator``.

    A kind whose registry entry names ``plant`` fields (the rule-based ABS: the valve
    modulator commanded by valve state) gets them; otherwise ``actuator = "valves"`` puts a
    torque-commanding controller on the valve modulator through the ECU's valve driver
    (``actuator_params.command = "torque"``).  ``None``: the scenario's own.
    """
    d = copy.deepcopy(d)
    kind = controller.get("kind")
    need = CONTROLLERS[kind].plant if isinstance(kind, str) and kind in CONTROLLERS else None
    if need is not None:
        fields = copy.deepcopy(need)
    elif actuator == "valves":
        fields = copy.deepcopy(VALVE_DRIVER)
    elif actuator is not None:
        fields = {"actuator": actuator}
    else:
        return d
    # the brake's own fields go with the brake they belong to (a torque limit stays with a
    # brake that takes one)
    drop = ("actuator", "actuator_params", "hydraulic") + (
        ("torque_limit",) if fields.get("actuator") == "valves" else ())
    d["plant"] = {k: v for k, v in d["plant"].items() if k not in drop} | fields
    return d


#: The hardware presets (``abslab compare --hardware``): ``"ideal"``, the scenario's own (the
#: paper's: valves that switch at once, a controller stepped every sample, a tyre without
#: lag); ``"production"``, what a car's ABS runs on (docs/production.md): the valve modulator
#: with solenoid response and the ECU's pressure estimate, an ECU period of 5 ms, and the
#: tyres' relaxation (the quarter car's, and the car's on its Magic Formula tyres).
HARDWARE = ("ideal", "production")


def _car_tyre(plant: dict[str, Any]) -> str:
    """The tyre of a car scenario's plant table (its set's, or its override)."""
    base = VEHICLE_SETS.get(plant.get("params") or "sedan")
    own = (plant.get("overrides") or {}).get("tyre")
    return str(own if own is not None else (base.tyre if base is not None else ""))


def on_hardware(d: dict[str, Any], hardware: str | None) -> dict[str, Any]:
    """A copy of a scenario dict on the hardware preset ``hardware`` (``None``, ``"ideal"``: as is).

    ``"production"`` needs the valve modulator (the scenario must be on it: put it there with
    ``actuator="valves"``); it sets the valves' response and pressure estimate, the ECU's
    ``sim.control_period`` and, on the quarter car, the tyre's relaxation length, over the
    scenario's own values.
    """
    d = copy.deepcopy(d)
    if hardware is None or hardware == "ideal":
        return d
    if hardware not in HARDWARE:
        raise ConfigError(f"hardware = {hardware!r}: must be one of {', '.join(HARDWARE)}")
    plant = d.setdefault("plant", {})
    if plant.get("actuator") != "valves":
        raise ConfigError(f"hardware = 'production': the scenario's brake is "
                          f"{plant.get('actuator') or 'its plant default'!r}; production "
                          "hardware is the valve modulator (actuator = 'valves')")
    plant["actuator_params"] = {**(plant.get("actuator_params") or {}), **PRODUCTION_VALVES}
    if plant.get("kind") == "quarter_car":
        plant["overrides"] = {**(plant.get("overrides") or {}),
                              "relaxation_length": PRODUCTION_RELAXATION_LENGTH}
    if plant.get("kind") == "vehicle" and _car_tyre(plant) != SIMILARITY_TYRE:
        plant["overrides"] = {**(plant.get("overrides") or {}),
                              "relaxation_length_x": PRODUCTION_RELAXATION_X,
                              "relaxation_length_y": PRODUCTION_RELAXATION_Y}
    d.setdefault("sim", {})["control_period"] = PRODUCTION_CONTROL_PERIOD
    return d


def configured(test: dict[str, Any], *, controller: str | None = None,
               plant: str | None = None, sensing: str | None = None,
               actuator: str | None = None, hardware: str | None = None) -> dict[str, Any]:
    """A copy of a scenario dict on ``plant``, with ``sensing``, ``controller`` and its brake.

    The dict-level half of :func:`abslab.workflows.scenarios.configure` (which see): the plant
    (:func:`on_plant`), the sensing preset (:func:`on_sensing`), the controller as the plant's
    preset of that name or as a bare kind, then the brake it needs (:func:`on_actuator`) and
    the hardware preset (:func:`on_hardware`; ``"production"`` puts every controller on the
    valves).
    """
    d = on_sensing(on_plant(test, plant), sensing)
    if controller is not None:
        kind = d.get("plant", {}).get("kind", "inteco")
        tables = plant_presets(kind)
        preset = "none" if controller == "constant" else controller
        if preset in tables:
            d["controller"] = copy.deepcopy(tables[preset])
        elif controller in controller_kinds():
            d["controller"] = {"kind": controller}
            need = (CONTROLLERS[controller].plant or {}).get("actuator")
            entry = plant_entry(kind)
            if need is not None and need not in accepted_actuators(kind, entry.actuators):
                takes = [k for k in plant_kinds()
                         if need in accepted_actuators(k, plant_entry(k).actuators)]
                raise ConfigError(f"controller = {controller!r}: runs on the {need} "
                                  f"actuator, which the {kind} plant does not take; plants "
                                  f"that do: {', '.join(takes)}")
        else:
            raise ConfigError(f"controller = {controller!r}: a preset the {kind} plant does "
                              f"not have, and no controller kind; its presets: "
                              f"{', '.join(sorted(tables))}")
    if hardware == "production" and actuator is None:
        actuator = "valves"
    return on_hardware(on_actuator(d, d.get("controller") or {}, actuator), hardware)


def with_controller(test: dict[str, Any], controller: str, plant_kind: str | None = None,
                    sensing: str | None = None, actuator: str | None = None,
                    hardware: str | None = None) -> Scenario:
    """A test (scenario dict) with a preset controller, as a validated scenario.

    ``plant_kind`` replaces the plant (``"inteco"`` runs the same road on the rig with torque
    input and the rig's own presets); ``sensing`` sets a sensing preset (:func:`on_sensing`);
    ``actuator`` the brake (:func:`on_actuator`; a kind that needs the valve modulator gets it
    whatever is given); ``hardware`` a hardware preset (:func:`on_hardware`).
    """
    tables = plant_presets(on_plant(test, plant_kind)["plant"]["kind"])
    if controller not in tables:
        raise ValueError(
            f"controller = {controller!r}: no preset; known: {', '.join(tables)}"
        )
    d = configured(test, controller=controller, plant=plant_kind, sensing=sensing,
                   actuator=actuator, hardware=hardware)
    d["name"] = f"{d['name']}/{controller}"
    return scenario_from_dict(d)

"""The registry of plants: what a ``[plant] kind`` means, for scenarios, the CLI and workflows.

Each plant module registers one :class:`PlantEntry`: its kind, parameter model and named
parameter sets, :class:`~abslab.core.plants.core.Plant` class, actuators and defaults.  The scenario
schema validates ``plant.kind`` against the registry as it is when the scenario is read, the
builder makes the plant from the entry, the CLI's ``--plant`` choices and the presets of the
standard tests, compare, studies and tuning are read from it.  The compiled side of a plant
(its kernel type and functions) is registered in :mod:`abslab.core.plants.kernel`.

Plants may have several wheel channels (``n_wheels``): each channel is a braked wheel with its
own actuator state, sensor, estimator and controller instance (``tests/toy_two_wheels.py``;
docs/architecture.md).  The built-in plants have one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from abslab.core.params import ParamModel, named_set
from abslab.errors import ConfigError


@dataclass(frozen=True)
class PlantEntry:
    """One plant kind.

    Attributes
    ----------
    kind
        The ``plant.kind`` of scenario files.
    params
        Its parameter model.
    parameter_sets
        Named parameter sets (``plant.params``); ``default_params`` is the default name.
    build
        ``build(params, actuator, torque_limit) -> Plant`` with ``actuator`` a name of
        ``actuators`` or an actuator object.
    actuators
        The actuator names the plant accepts; ``default_actuator`` is the default.
    standard_plant
        The ``[plant]`` table the standard tests use on this kind (``abslab compare --plant``).
    presets_from
        Whose controller presets (gains) fit this plant: its own kind by default; a plant
        scaled like another may borrow that one's (``"quarter_car"``).
    n_wheels
        Braked wheels, each a channel with its own actuator, sensor and controller instance.
    description
        One line for listings.
    road_vehicle
        Whether its "vehicle speed" is a road vehicle's, so that the vehicle metrics (MFDD,
        R13-H's adhesion utilisation ε) mean something; the rig's is a drum's rim, and its
        "deceleration" and ε are not a car's (compare marks them n/a there).
    mujump_distance
        Where its standard μ-jump tests switch surface [m]: 20 m on a car; on the rig, whose
        100 km/h stop on dry asphalt is about 3 m long, 1 m, so that the jump happens.
    """

    kind: str
    params: type[ParamModel]
    parameter_sets: dict[str, ParamModel]
    default_params: str
    build: Callable[[Any, Any, float | None], Any]
    actuators: tuple[str, ...]
    default_actuator: str
    standard_plant: dict[str, Any] = field(default_factory=dict)
    presets_from: str | None = None
    n_wheels: int = 1
    description: str = ""
    road_vehicle: bool = True
    mujump_distance: float = 20.0

    def parameter_set(self, name: str | None, overrides: dict[str, Any]) -> ParamModel:
        """Parameter set ``name`` (default: ``default_params``) with ``overrides``, validated."""
        return named_set(self.parameter_sets, name or self.default_params, overrides,
                         self.kind.replace("_", "-"))

    @property
    def preset_kind(self) -> str:
        """The plant kind whose controller presets this plant uses."""
        return self.presets_from or self.kind


PLANTS: dict[str, PlantEntry] = {}
#: The most wheel channels a plant may have.
MAX_WHEELS = 16


def register_plant(entry: PlantEntry) -> PlantEntry:
    """Add a plant kind (once per kind)."""
    if entry.kind in PLANTS:
        raise ValueError(f"plant kind {entry.kind!r} is registered already")
    if entry.default_params not in entry.parameter_sets:
        raise ValueError(f"plant kind {entry.kind!r}: default_params = "
                         f"{entry.default_params!r} is not one of its parameter sets")
    if entry.default_actuator not in entry.actuators:
        raise ValueError(f"plant kind {entry.kind!r}: default_actuator = "
                         f"{entry.default_actuator!r} is not one of {entry.actuators}")
    if not 1 <= entry.n_wheels <= MAX_WHEELS:
        raise ValueError(f"plant kind {entry.kind!r}: n_wheels = {entry.n_wheels}; must be "
                         f"in [1, {MAX_WHEELS}]")
    PLANTS[entry.kind] = entry
    return entry


def unregister_plant(kind: str) -> PlantEntry:
    """Remove a plant kind (a test's)."""
    return PLANTS.pop(kind)


def plant_entry(kind: str) -> PlantEntry:
    """The entry of ``kind``; a :class:`ConfigError` listing the known kinds otherwise."""
    if kind not in PLANTS:
        raise ConfigError(f"plant.kind = {kind!r}: unknown; one of "
                          f"{', '.join(repr(k) for k in PLANTS)}")
    return PLANTS[kind]


def plant_kinds() -> tuple[str, ...]:
    """The plant kinds registered now."""
    return tuple(PLANTS)

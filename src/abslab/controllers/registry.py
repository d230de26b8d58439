"""The registry of built-in controllers: config model, builder and presets of each kind.

Each controller module registers one :class:`ControllerEntry` per ``kind`` it offers (the
scheme offers ``pid`` and ``neurofuzzy``).  The scenario schema's ``[controller]`` table is
the union of the registered config models, the builder turns a validated table into a
controller, and ``abslab compare`` takes its presets from here.  Adding a compiled controller
is one new module (config model, spec, registered step, class, entry) plus its name in
:data:`abslab.controllers.BUILTIN_MODULES`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from abslab.controllers.base import Controller
from abslab.errors import ConfigError
from abslab.params import ParamModel

if TYPE_CHECKING:
    from abslab.plants.core import Plant

PlantKindName = str  # "inteco" or "quarter_car"


@dataclass(frozen=True)
class ControllerEntry:
    """One controller kind.

    Attributes
    ----------
    kind
        The ``controller.kind`` of scenario files.
    config
        Its config model (a :class:`~abslab.params.ParamModel` with ``kind: Literal[...]``).
    build
        ``build(config, plant) -> Controller``; the plant is given for model-based
        controllers.
    presets
        Named controller tables per plant kind, for ``abslab compare``.
    """

    kind: str
    config: type[ParamModel]
    build: Callable[[Any, Plant], Controller]
    presets: dict[PlantKindName, dict[str, dict[str, Any]]] = field(default_factory=dict)


CONTROLLERS: dict[str, ControllerEntry] = {}


def register(entry: ControllerEntry) -> ControllerEntry:
    """Add a controller kind to the registry (a kind can be registered once)."""
    if entry.kind in CONTROLLERS:
        raise ValueError(f"controller kind {entry.kind!r} is registered already")
    CONTROLLERS[entry.kind] = entry
    return entry


def build_controller(config: Any, plant: Plant) -> Controller:
    """The controller of a validated ``[controller]`` table."""
    kind = getattr(config, "kind", None)
    if kind not in CONTROLLERS:
        raise ConfigError(f"controller.kind = {kind!r}: must be one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[kind].build(config, plant)


def presets(plant_kind: PlantKindName) -> dict[str, dict[str, Any]]:
    """Every registered preset for ``plant_kind``, in registration order."""
    out: dict[str, dict[str, Any]] = {}
    for entry in CONTROLLERS.values():
        out.update(entry.presets.get(plant_kind, {}))
    return out

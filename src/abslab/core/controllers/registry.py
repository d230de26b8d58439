"""The registry of controllers: config model, builder, presets and workflow facts of each kind.

Each controller module registers one :class:`ControllerEntry` per ``kind`` it offers (the
scheme offers ``pid`` and ``neurofuzzy``).  The scenario schema's ``[controller]`` table is
the union of the registered config models **as the registry is when a scenario is read**:
registering a kind later (an out-of-tree package, or one found through the entry-point group
``abslab.core.controllers``) tells the schema at once (:func:`on_change`), so the kind works from
TOML, batch, study, tune and compare.  The builder turns a validated table into a
controller; ``abslab compare`` and studies take their presets from here, ``abslab tune`` its
search space, the batch its extra metrics, and run keys the fingerprint of code the kind
runs from outside abslab.  No workflow tests for a particular config type.

Adding a compiled controller is one new module (config model, spec, registered step, class,
entry) plus its name in :data:`abslab.core.controllers.BUILTIN_MODULES`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, get_args

from pydantic import BaseModel

from abslab.core.controllers.base import Controller
from abslab.core.params import ParamModel
from abslab.errors import ConfigError

if TYPE_CHECKING:
    from abslab.core.plants.core import Plant
    from abslab.core.result import Result

PlantKindName = str  # "inteco" or "quarter_car"


@dataclass(frozen=True)
class ControllerEntry:
    """One controller kind.

    Attributes
    ----------
    kind
        The ``controller.kind`` of scenario files.
    config
        Its config model (a :class:`~abslab.core.params.ParamModel` with ``kind: Literal[...]``).
    build
        ``build(config, plant) -> Controller``; the plant is given for model-based
        controllers.
    presets
        Named controller tables per plant kind, for ``abslab compare`` and studies.
    tuning
        The search space of ``abslab tune``: dotted config field -> (low, high, log scale);
        empty: the kind is not tunable.
    metrics
        ``metrics(result) -> dict`` of extra batch/study columns for a traced run (the
        neuro-fuzzy scheme's learning metrics), or None.
    code_fingerprint
        ``code_fingerprint(config) -> str``: a hash of code outside abslab that the run
        executes (a user's Python controller), added to run keys so that editing it
        recomputes resumed rows; None for code inside abslab (its own fingerprint covers it).
    plant
        ``[plant]`` fields the kind needs, which the standard tests and compare set for it
        (the rule-based ABS commands valve states: the valve modulator in valve mode); None:
        any plant.
    """

    kind: str
    config: type[ParamModel]
    build: Callable[[Any, Plant], Controller]
    presets: dict[PlantKindName, dict[str, dict[str, Any]]] = field(default_factory=dict)
    tuning: dict[str, tuple[float, float, bool]] = field(default_factory=dict)
    metrics: Callable[[Result], dict[str, Any]] | None = None
    code_fingerprint: Callable[[Any], str] | None = None
    plant: dict[str, Any] | None = None


CONTROLLERS: dict[str, ControllerEntry] = {}
_LISTENERS: list[Callable[[], None]] = []


def on_change(listener: Callable[[], None]) -> None:
    """Call ``listener()`` whenever a kind is registered or removed (the scenario schema)."""
    _LISTENERS.append(listener)


def _changed() -> None:
    for listener in _LISTENERS:
        listener()


def register(entry: ControllerEntry) -> ControllerEntry:
    """Add a controller kind to the registry (a kind can be registered once)."""
    if entry.kind in CONTROLLERS:
        raise ValueError(f"controller kind {entry.kind!r} is registered already")
    tag = entry.config.model_fields.get("kind")
    if tag is None or entry.kind not in getattr(tag.annotation, "__args__", ()):
        raise ValueError(f"controller kind {entry.kind!r}: its config model "
                         f"{entry.config.__name__} needs the field kind: "
                         f"Literal[{entry.kind!r}]")
    for path in entry.tuning:
        _check_field_path(entry.kind, entry.config, path)
    CONTROLLERS[entry.kind] = entry
    _changed()
    return entry


def _check_field_path(kind: str, model: type[BaseModel], path: str) -> None:
    """Refuse a tuning name that is not a (dotted) field of the kind's config model."""
    cur: Any = model
    for name in path.split("."):
        fields = getattr(cur, "model_fields", None)
        if fields is None or name not in fields:
            raise ValueError(f"controller kind {kind!r}: tuning parameter {path!r} is not a "
                             f"field of {model.__name__}")
        ann = fields[name].annotation
        # a nested model (or an optional one) is walked into; anything else ends the path
        cur = next((a for a in (ann, *get_args(ann))
                    if isinstance(a, type) and issubclass(a, BaseModel)), None)


def unregister(kind: str) -> ControllerEntry:
    """Remove a kind (a test's, say) from the registry and the scenario schema."""
    entry = CONTROLLERS.pop(kind)
    _changed()
    return entry


def entry_of(config: Any) -> ControllerEntry:
    """The registry entry of a validated ``[controller]`` table."""
    kind = getattr(config, "kind", None)
    if kind not in CONTROLLERS:
        raise ConfigError(f"controller.kind = {kind!r}: must be one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[kind]


def tuning_spaces() -> dict[str, dict[str, tuple[float, float, bool]]]:
    """Every tunable kind's search space, in registration order."""
    return {k: e.tuning for k, e in CONTROLLERS.items() if e.tuning}


def load_plugins(group: str = "abslab.core.controllers") -> list[str]:
    """Import the controller plug-ins installed under the entry-point ``group``.

    Each entry point names a module (which registers its kinds when imported) or a
    :class:`ControllerEntry` (registered here).  A plug-in that fails to load is reported
    with a warning naming it, and abslab goes on without it.  Returns the names loaded.
    """
    import warnings
    from importlib.metadata import entry_points

    loaded = []
    for ep in entry_points(group=group):
        try:
            obj = ep.load()
            if isinstance(obj, ControllerEntry) and obj.kind not in CONTROLLERS:
                register(obj)
        except Exception as exc:  # a broken plug-in must not break abslab
            warnings.warn(f"controller plug-in {ep.name!r} ({ep.value}) failed to load: "
                          f"{type(exc).__name__}: {exc}", stacklevel=2)
            continue
        loaded.append(ep.name)
    return loaded


def build_controller(config: Any, plant: Plant) -> Controller:
    """The controller of a validated ``[controller]`` table."""
    return entry_of(config).build(config, plant)


def presets(plant_kind: PlantKindName) -> dict[str, dict[str, Any]]:
    """Every registered preset for ``plant_kind``, in registration order."""
    out: dict[str, dict[str, Any]] = {}
    for entry in CONTROLLERS.values():
        out.update(entry.presets.get(plant_kind, {}))
    return out

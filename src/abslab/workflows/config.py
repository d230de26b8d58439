"""Scenario configuration: a validated, plain-data description of one closed-loop run.

A scenario is plant + road + initial condition + timing + controller.  It loads from TOML (or
a dict) and is validated on load: an unknown key, a wrong type or an out-of-range value raises
:class:`~abslab.errors.ConfigError` naming the field, its value and the allowed range.

The schema composes the components' own parameter models (:class:`~abslab.core.plants.Hydraulic`,
:class:`~abslab.core.sensors.SensorModel`, each registered controller's config model, and through
them :class:`~abslab.core.learning.LearningLaw`), so every range and default is defined once, next
to the code that uses it.  This module imports the components; none of them imports it.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic.fields import FieldInfo

from abslab.core.controllers import CONTROLLERS
from abslab.core.controllers.registry import on_change
from abslab.core.controllers.user import allow_python as allow_python_code
from abslab.core.elevation import ElevationProfile
from abslab.core.loop import InitialConfig, SimConfig
from abslab.core.params import ParamModel, check_regular_file, format_validation_error
from abslab.core.plants import PLANTS, PlantEntry, plant_entry
from abslab.core.plants.actuators import (
    ACTUATORS,
    BUILTIN_ACTUATORS,
    Actuator,
    Hydraulic,
    accepted_actuators,
)
from abslab.core.roads import SURFACES, RoadProfile
from abslab.core.sensors import SENSOR_MODELS, SensorModel
from abslab.core.sensors import on_change as on_sensor_change
from abslab.errors import ConfigError

#: The built-in controller kinds (the registry's at import; :func:`controller_kinds` is live).
CONTROLLER_KINDS = tuple(CONTROLLERS)


def controller_kinds() -> tuple[str, ...]:
    """The controller kinds a scenario may name now (the registry's, in registration order)."""
    return tuple(CONTROLLERS)


def _controller_union() -> Any:
    return Annotated[Union[tuple(e.config for e in CONTROLLERS.values())],  # noqa: UP007
                     Field(discriminator="kind")]


if TYPE_CHECKING:
    ControllerConfig = BaseModel
else:
    ControllerConfig = _controller_union()


class PlantConfig(ParamModel):
    """Which plant, which parameter set, which actuator.

    ``params`` defaults to ``"manual"`` for the rig and ``"passenger-car"`` for the quarter
    car; ``actuator`` to ``"torque"`` for the rig and ``"hydraulic"`` for the quarter car.
    """

    kind: str = Field("inteco", description="a registered plant kind (abslab.core.plants.PLANTS)")
    params: str | None = None
    overrides: dict[str, Any] = Field(
        default_factory=dict, description="fields of the parameter set: numbers (true/false "
                                          "for a switch), checked by the set's own model")
    actuator: str | None = Field(
        None, description="a registered actuator (abslab.core.plants.actuators.ACTUATORS)")
    torque_limit: float | None = Field(None, gt=0)
    hydraulic: Hydraulic | None = None
    actuator_params: dict[str, Any] = Field(
        default_factory=dict, description="fields of the actuator's model (a registered one's)")

    @field_validator("overrides")
    @classmethod
    def _numbers(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key, value in v.items():
            if not isinstance(value, int | float | str):  # bool is an int
                raise ValueError(f"{key} = {value!r}: must be a number, true/false or a name "
                                 "(the car's tyre, its steering hold)")
        return v

    @field_validator("kind")
    @classmethod
    def _registered(cls, v: str) -> str:
        if v not in PLANTS:  # the registry as it is now: a plant registered late counts
            raise ValueError(f"kind = {v!r}: unknown; one of "
                             f"{', '.join(repr(k) for k in PLANTS)}")
        return v

    @model_validator(mode="after")
    def _kind_checks(self) -> PlantConfig:
        entry = PLANTS[self.kind]
        accepted = accepted_actuators(self.kind, entry.actuators)
        if self.actuator is not None and self.actuator not in accepted:
            only = " (the PWM DC-motor brake is the rig's only)" if self.actuator == "pwm" else ""
            raise ValueError(f"actuator = {self.actuator!r}: not an actuator of the "
                             f"{self.kind}; one of {', '.join(accepted)}{only}")
        if self.actuator_params:
            if self.actuator_name in BUILTIN_ACTUATORS:
                raise ValueError(f"actuator_params = {self.actuator_params!r}: for a "
                                 f"registered actuator; the "
                                 f"{self.actuator_name!r} actuator takes plant.torque_limit"
                                 " (and plant.hydraulic)")
        if self.actuator_name not in BUILTIN_ACTUATORS:
            if self.torque_limit is not None or self.hydraulic is not None:
                raise ValueError(f"actuator = {self.actuator!r}: a registered actuator takes "
                                 "its limits from plant.actuator_params, not torque_limit "
                                 "or hydraulic")
            self.actuator_model()  # its fields, validated now
        if self.hydraulic is not None and self.actuator not in (None, "hydraulic"):
            raise ValueError(f"actuator = {self.actuator!r}: plant.hydraulic is given, which "
                             "needs actuator = 'hydraulic'")
        return self

    @property
    def entry(self) -> PlantEntry:
        """The plant's registry entry."""
        return plant_entry(self.kind)

    @property
    def params_name(self) -> str:
        """The parameter set's name, with the per-kind default."""
        return self.params if self.params is not None else self.entry.default_params

    @property
    def actuator_name(self) -> str:
        """The actuator, with the per-kind default."""
        if self.actuator is not None:
            return self.actuator
        if self.hydraulic is not None:
            return "hydraulic"
        return self.entry.default_actuator

    def actuator_model(self) -> Actuator | None:
        """A registered (not built-in) actuator's model from ``actuator_params``, else None."""
        name = self.actuator_name
        if name in BUILTIN_ACTUATORS:
            return None
        model = ACTUATORS[name].model
        try:
            return model.model_validate(self.actuator_params)
        except ValidationError as exc:
            raise ValueError(format_validation_error(exc, prefix="plant.actuator_params",
                                                     model=model)) from None

    def parameter_set(self) -> ParamModel:
        """The named parameter set with the overrides (validated)."""
        return self.entry.parameter_set(self.params_name, self.overrides)


class SegmentConfig(ParamModel):
    """One road segment: ``surface`` applies from ``start`` (s or m) on.

    With ``right``, the segment is split (split μ): ``surface`` is under the vehicle's left
    wheels, ``right`` under its right ones.
    """

    surface: str
    right: str | None = Field(None, description="the right side's surface (split μ)")
    start: float = Field(0.0, ge=0)

    @field_validator("surface", "right")
    @classmethod
    def _known_surface(cls, v: str | None, info: ValidationInfo) -> str | None:
        # named by its field (road.segments[0].surface = 'lava'), not as a bare `surface`
        if v is not None and v not in SURFACES:
            raise ValueError(f"{info.field_name} = {v!r}: unknown surface; known: "
                             f"{', '.join(sorted(SURFACES))}")
        return v


class RoadConfig(ParamModel):
    """The road profile; ``slip_ref`` fixes the reference, else it follows each peak."""

    by: Literal["time", "distance"] = "time"
    segments: list[SegmentConfig] = Field(min_length=1)
    slip_ref: float | None = Field(None, gt=0, lt=1)
    mu_scale: float = Field(1.0, gt=0, le=3, description="every surface's μ times this")
    elevation: ElevationProfile | None = Field(
        None, alias="profile", description="a rough road's height along the distance "
                                           "([road.profile]: iso8608 or washboard); none: smooth")

    model_config = ConfigDict(populate_by_name=True)  # [road.profile] or road.elevation

    def profile(self, seed: int = 0) -> RoadProfile:
        """The road profile (validates surfaces, starts and that each has a peak to track).

        ``seed`` draws a random elevation profile's phases (the scenario's seed).
        """
        right = tuple(s.right for s in self.segments)
        return RoadProfile(tuple(s.surface for s in self.segments),
                           tuple(s.start for s in self.segments), self.by, self.slip_ref,
                           self.mu_scale, right if any(r is not None for r in right) else None,
                           self.elevation, int(seed))


class Scenario(ParamModel):
    """A complete closed-loop run.

    Build the objects with :mod:`abslab.workflows.scenarios` or run it with
    :func:`abslab.run_scenario`.
    """

    name: str = "custom"
    description: str = ""
    seed: int = Field(0, ge=0)
    plant: PlantConfig = Field(default_factory=PlantConfig)
    sensors: SensorModel = Field(default_factory=SensorModel)  # a union of SENSOR_MODELS
    road: RoadConfig
    initial: InitialConfig
    sim: SimConfig = Field(default_factory=SimConfig)
    controller: ControllerConfig

    @field_validator("sensors", mode="before")
    @classmethod
    def _sensor_kind(cls, v: Any) -> Any:
        kind = v.get("kind", "standard") if isinstance(v, dict) else None
        if kind is not None and (not isinstance(kind, str) or kind not in SENSOR_MODELS):
            raise ValueError(f"sensors.kind = {kind!r}: unknown; one of "
                             f"{', '.join(repr(k) for k in SENSOR_MODELS)}")
        return v

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        if self.sim.v_stop >= self.initial.speed:
            raise ValueError(
                f"sim.v_stop = {self.sim.v_stop}: must be below initial.speed = "
                f"{self.initial.speed}"
            )
        wheels = PLANTS[self.plant.kind].n_wheels
        if (self.road.elevation is not None and self.plant.kind != "quarter_car"
                and not getattr(self.plant.parameter_set(), "suspension", False)):
            raise ValueError(
                f"road.profile: a rough road needs a vertical model (the quarter car's, or "
                f"the car's suspension: plant.overrides.suspension = true); the "
                f"{self.plant.kind} here has none")
        for i, seg in enumerate(self.road.segments):
            if seg.right is not None and wheels == 1:  # ignored without a word before
                raise ValueError(
                    f"road.segments[{i}].right = {seg.right!r}: split μ needs a plant with "
                    f"left and right wheels (vehicle); the {self.plant.kind} has one wheel "
                    "(leave right out)")
        return self


def _sensor_union() -> Any:
    """``[sensors]``: the sensor models registered now, told apart by ``kind``."""
    models = list(SENSOR_MODELS.items())
    if len(models) == 1:
        return models[0][1]

    def kind_of(v: Any) -> str:
        return str(v.get("kind", "standard") if isinstance(v, dict) else v.kind)
    return Annotated[Union[tuple(Annotated[m, Tag(k)] for k, m in models)],  # noqa: UP007
                     Discriminator(kind_of)]


def _refresh_schema() -> None:
    """Make ``[controller]`` and ``[sensors]`` the unions of the kinds registered now.

    Called on each change of either registry.
    """
    Scenario.model_fields["controller"] = FieldInfo.from_annotation(_controller_union())
    Scenario.model_fields["sensors"] = FieldInfo.from_annotated_attribute(
        _sensor_union(), Field(default_factory=SensorModel))
    Scenario.model_rebuild(force=True)


on_change(_refresh_schema)
on_sensor_change(_refresh_schema)


def scenario_from_dict(data: dict[str, Any], *, allow_python: bool = False) -> Scenario:
    """Validate a plain dict (e.g. parsed TOML) into a :class:`Scenario`.

    Besides the schema this checks what needs the components: the parameter set and its
    overrides, the road's surfaces and their peaks.  A controller of ``kind = "python"`` is
    refused unless ``allow_python`` (or :func:`~abslab.core.controllers.user.allow_python`).
    """
    try:
        with allow_python_code(allow_python):
            sc = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, model=Scenario)) from None
    sc.plant.parameter_set()
    sc.road.profile()
    return sc


def read_toml(path: str | Path, what: str = "scenario file") -> dict[str, Any]:
    """The plain data of a TOML file; a :class:`ConfigError` naming the file if unreadable.

    ``what`` names the file in the messages (``"study file"``, ``"study.presets file"``).
    """
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{what} {p}: is a directory, not a TOML file")
    check_regular_file(p, what)
    try:
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{what} {p}: does not exist") from None
    except OSError as exc:
        raise ConfigError(f"{what} {p}: cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {p}: not a text (UTF-8) file: byte "
                          f"{exc.object[exc.start]:#04x} at offset {exc.start}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {p}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{what} {p}: nested too deeply (tables or arrays inside "
                          "one another beyond what a scenario needs)") from None


#: Scenario fields that name a file: a relative path in a scenario file is relative to it.
FILE_FIELDS = (("controller", "network", "initial"),)


def resolve_files(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """``data`` with each relative path of :data:`FILE_FIELDS` made absolute under ``folder``.

    A scenario file's paths are read as relative to the file, not to the working directory,
    so a run started from any folder finds them, and its manifest (which keeps the absolute
    path) can be exported from any other.
    """
    for keys in FILE_FIELDS:
        table: Any = data
        for key in keys[:-1]:
            table = table.get(key) if isinstance(table, dict) else None
        value = table.get(keys[-1]) if isinstance(table, dict) else None
        if isinstance(value, str) and value and not Path(value).expanduser().is_absolute():
            table[keys[-1]] = str((folder / value).resolve())
    return data


def names_a_file(name_or_path: str | Path) -> bool:
    """Whether a scenario argument names a TOML file (else a built-in scenario or test).

    A folder is never a scenario file: ``simulate split-mu-100 --out split-mu-100`` leaves a
    folder of the built-in's name, and the next ``simulate split-mu-100`` runs the built-in.
    """
    p = Path(name_or_path)
    return p.suffix == ".toml" or (p.exists() and not p.is_dir())


def read_scenario_toml(path: str | Path) -> dict[str, Any]:
    """A scenario file's plain data, its file paths made absolute (:func:`resolve_files`)."""
    return resolve_files(read_toml(path), Path(path).resolve().parent)


def load_toml(path: str | Path, *, allow_python: bool = False) -> Scenario:
    """Load and validate a scenario TOML file (its file paths relative to it).

    Its problems are said as the file's: ``scenario file s.toml: sim.Ts = -1: ...``.
    ``allow_python``: as :func:`scenario_from_dict`'s.
    """
    data = read_scenario_toml(path)
    try:
        return scenario_from_dict(data, allow_python=allow_python)
    except ConfigError as exc:
        raise problems_in(f"scenario file {path}", exc) from None


def problems_in(where: str, exc: Exception) -> ConfigError:
    """``exc``'s problems on one line, headed by where the scenario came from.

    ``invalid scenario:`` and its indented lines become ``WHERE: a; b``; a scenario read
    from a file or a manifest named neither before.
    """
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    if lines and lines[0].startswith("invalid ") and lines[0].endswith(":"):
        lines = lines[1:]
    return ConfigError(f"{where}: {'; '.join(lines)}")


_INDEX = re.compile(r"\[(\d+)\]")


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data["a"]["b"] = value`` for ``key = "a.b"``, creating tables as needed.

    List items are addressed by index: ``road.segments[1].start`` (the item must exist).
    Errors name ``key``: a :class:`ConfigError`.
    """
    parts = _INDEX.sub(r".\1", key).split(".")
    if not all(p.strip() for p in parts):
        raise ConfigError(f"{key!r}: the key must be a dotted field name, e.g. sim.t_max")
    if any("[" in p or "]" in p for p in parts):  # [-1], [x]: taken for a key's name before
        raise ConfigError(f"{key}: a list index must be a whole number >= 0 in brackets, e.g. "
                          "road.segments[1].start")
    cur: Any = data
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(cur, list):
            if not p.isdigit():
                raise ConfigError(f"{key}: '{parts[i - 1]}' is a list; give an index, e.g. "
                                  f"{'.'.join(parts[:i])}[0]")
            idx = int(p)
            if idx >= len(cur):
                raise ConfigError(f"{key}: index {idx} is beyond the {len(cur)} items")
            if last:
                cur[idx] = value
            else:
                cur = cur[idx]
        elif isinstance(cur, dict) and not p.isdigit():
            if last:
                cur[p] = value
            else:
                cur = cur.setdefault(p, [] if parts[i + 1].isdigit() else {})
        else:
            raise ConfigError(f"{key}: '{parts[i - 1] if i else p}' is not a table")

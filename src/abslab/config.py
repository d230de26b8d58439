"""Scenario configuration: a validated, plain-data description of one closed-loop run.

A scenario is plant + road + initial condition + timing + controller.  It loads from TOML (or
a dict) and is validated on load: an unknown key, a wrong type or an out-of-range value raises
:class:`~abslab.errors.ConfigError` naming the field, its value and the allowed range.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from abslab.errors import ConfigError

# --- how the paper's scheme is configured by default (see docs/paper.md for how chosen) ----
PAPER_KP = 1.0
PAPER_KD = 0.02
PAPER_K_OUT = 30.0
PAPER_K_INT = 1000.0
PAPER_DERIVATIVE_TF = 0.002
PAPER_ALPHA = 10.0


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class HydraulicConfig(_Model):
    """The hydraulic brake actuator: lag, rate limit and torque limit."""

    time_constant: float = Field(0.01, gt=0)
    rate_limit: float = Field(30_000.0, gt=0)
    limit: float = Field(3000.0, gt=0)


class PlantConfig(_Model):
    """Which plant, which parameter set, which actuator.

    ``params`` defaults to ``"manual"`` for the rig and ``"passenger-car"`` for the quarter
    car; ``actuator`` to ``"torque"`` for the rig and ``"hydraulic"`` for the quarter car.
    """

    kind: Literal["inteco", "quarter_car"] = "inteco"
    params: str | None = None
    overrides: dict[str, float] = Field(default_factory=dict)
    actuator: Literal["torque", "pwm", "hydraulic"] | None = None
    torque_limit: float | None = Field(None, gt=0)
    hydraulic: HydraulicConfig | None = None

    @model_validator(mode="after")
    def _kind_checks(self) -> PlantConfig:
        if self.kind == "quarter_car" and self.actuator == "pwm":
            raise ValueError("plant.actuator = 'pwm': the PWM DC-motor brake is the rig's only")
        if self.hydraulic is not None and self.actuator not in (None, "hydraulic"):
            raise ValueError(f"plant.hydraulic: given, but plant.actuator = {self.actuator!r}")
        return self

    @property
    def params_name(self) -> str:
        """The parameter set's name, with the per-kind default."""
        if self.params is not None:
            return self.params
        return "manual" if self.kind == "inteco" else "passenger-car"

    @property
    def actuator_name(self) -> str:
        """The actuator, with the per-kind default."""
        if self.actuator is not None:
            return self.actuator
        if self.hydraulic is not None:
            return "hydraulic"
        return "torque" if self.kind == "inteco" else "hydraulic"


class SensorConfig(_Model):
    """Sensor models (see :mod:`abslab.sensors`); all off by default."""

    counts: int = Field(0, ge=0, le=1_000_000)
    wheel_noise: float = Field(0.0, ge=0)
    vehicle_noise: float = Field(0.0, ge=0)
    delay: int = Field(0, ge=0, le=1000)
    vehicle_speed: Literal["measured", "estimated"] = "measured"
    max_decel: float = Field(12.0, gt=0)


class SegmentConfig(_Model):
    """One road segment: ``surface`` applies from ``start`` (s or m) on."""

    surface: str
    start: float = Field(0.0, ge=0)


class RoadConfig(_Model):
    """The road profile; ``slip_ref`` fixes the reference, else it follows each peak."""

    by: Literal["time", "distance"] = "time"
    segments: list[SegmentConfig] = Field(min_length=1)
    slip_ref: float | None = Field(None, gt=0, lt=1)


class InitialConfig(_Model):
    """Initial car (road-wheel rim) speed [m/s] and slip."""

    speed: float = Field(gt=0)
    slip: float = Field(0.0, ge=0, lt=1)


class SimConfig(_Model):
    """Sampling period, RK4 sub-steps, horizon and stop speed."""

    Ts: float = Field(5e-4, gt=0, le=0.1)
    substeps: int = Field(4, ge=1, le=1000)
    t_max: float = Field(5.0, gt=0)
    v_stop: float = Field(0.5, gt=0)


class RelayConfig(_Model):
    """The maker's relay on slip."""

    kind: Literal["relay"]
    switch_slip: float = Field(0.1, gt=0, lt=1)
    on: float | None = Field(None, ge=0)
    off: float = Field(0.0, ge=0)


class ConstantConfig(_Model):
    """A constant command."""

    kind: Literal["constant"]
    value: float = Field(ge=0)


class BangBangConfig(_Model):
    """MathWorks-style bang-bang slip control (torque ramp ± rate)."""

    kind: Literal["bang_bang"]
    rate: float = Field(20_000.0, gt=0)


class SMCConfig(_Model):
    """Kachroo-Tomizuka sliding-mode slip control; nominal model from the plant if omitted."""

    kind: Literal["smc"]
    J: float | None = Field(None, gt=0)
    r: float | None = Field(None, gt=0)
    m: float | None = Field(None, gt=0)
    Fz: float | None = Field(None, gt=0)
    mu_hat: float = Field(0.5, ge=0, le=2)
    k: float = Field(50.0, gt=0)
    phi: float = Field(0.02, gt=0, lt=1)


class PIDConfig(_Model):
    """The paper's PD law followed by the common integrating block ("PID alone")."""

    kind: Literal["pid"]
    kp: float = Field(PAPER_KP, ge=0)
    kd: float = Field(PAPER_KD, gt=0)
    k_out: float = Field(PAPER_K_OUT, ge=0)
    k_int: float = Field(PAPER_K_INT, ge=0)
    derivative_tf: float = Field(PAPER_DERIVATIVE_TF, ge=0)


class LearningConfig(_Model):
    """The sliding-mode learning law (see :class:`abslab.learning.LearningLaw`)."""

    alpha: float = Field(PAPER_ALPHA, gt=0)
    variant: Literal["paper", "follow", "gradient"] = "paper"
    boundary_layer: float = Field(0.0, ge=0)
    eps: float = Field(1e-3, gt=0)
    sigma_min: float = Field(0.05, gt=0)
    B_sigma: float = Field(10.0, gt=0)
    B_c: float = Field(5.0, gt=0)
    B_f: float = Field(100.0, gt=0)
    gamma: float = Field(0.0, ge=0)
    nu: float = Field(0.0, ge=0)
    eta: float = Field(100.0, gt=0)


class NetworkConfig(_Model):
    """Size, input scaling and initial parameters of the TS network."""

    I: int = Field(3, ge=1, le=15)
    J: int = Field(3, ge=1, le=15)
    e_scale: float = Field(0.2, gt=0)
    de_scale: float = Field(5.0, gt=0)
    span: float = Field(1.0, gt=0)
    sigma0: float | None = Field(None, gt=0)
    f0: float = 0.0
    freeze_when_saturated: bool = True
    learning: LearningConfig = Field(default_factory=LearningConfig)


class NeuroFuzzyConfig(PIDConfig):
    """The paper's scheme: PID diagram plus the neuro-fuzzy feedback controller."""

    kind: Literal["neurofuzzy"]  # type: ignore[assignment]
    network: NetworkConfig = Field(default_factory=NetworkConfig)


ControllerConfig = Annotated[
    RelayConfig | ConstantConfig | PIDConfig | NeuroFuzzyConfig | BangBangConfig | SMCConfig,
    Field(discriminator="kind"),
]
CONTROLLER_KINDS = ("relay", "constant", "pid", "neurofuzzy", "bang_bang", "smc")
CONTROLLER_CONFIGS: dict[str, type[BaseModel]] = {}


class Scenario(_Model):
    """A complete closed-loop run.

    Build the objects with :meth:`build` or run it with :func:`abslab.run_scenario`.
    """

    name: str = "custom"
    description: str = ""
    seed: int = Field(0, ge=0)
    plant: PlantConfig = Field(default_factory=PlantConfig)
    sensors: SensorConfig = Field(default_factory=SensorConfig)
    road: RoadConfig
    initial: InitialConfig
    sim: SimConfig = Field(default_factory=SimConfig)
    controller: ControllerConfig

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        if self.sim.v_stop >= self.initial.speed:
            raise ValueError(
                f"sim.v_stop = {self.sim.v_stop}: must be below initial.speed = "
                f"{self.initial.speed}"
            )
        if self.sim.t_max < self.sim.Ts:
            raise ValueError(f"sim.t_max = {self.sim.t_max}: must be at least sim.Ts")
        return self


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """Field names of the sub-model at ``loc`` (the parent of an unknown key), if resolvable."""
    cur: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(cur, "model_fields", None)
        if fields is None:
            return None
        if part in fields:
            ann = fields[part].annotation
            args = getattr(ann, "__args__", ())
            cand = [a for a in (ann, *args) if isinstance(a, type) and issubclass(a, BaseModel)]
            if not cand and args:
                inner = [a for x in args for a in getattr(x, "__args__", ())]
                cand = [a for a in inner if isinstance(a, type) and issubclass(a, BaseModel)]
            if not cand:
                return None
            cur = cand[0]
        else:  # discriminator tag of a union, e.g. controller.pid
            if part not in CONTROLLER_CONFIGS:
                return None
            cur = CONTROLLER_CONFIGS[part]
    return sorted(cur.model_fields) if hasattr(cur, "model_fields") else None


def format_validation_error(
    exc: ValidationError, *, prefix: str = "", model: type[BaseModel] | None = None
) -> str:
    """One line per problem: ``field = value: what is allowed``."""
    lines = []
    for err in exc.errors():
        loc = tuple(err["loc"])
        path = ".".join(str(p) for p in ((prefix,) if prefix else ()) + loc)
        if err["type"] == "extra_forbidden":
            allowed = _allowed_keys(model, loc[:-1]) if model is not None else None
            hint = f"; allowed keys: {', '.join(allowed)}" if allowed else ""
            lines.append(f"{path}: unknown key{hint}")
        elif err["type"] == "missing":
            lines.append(f"{path}: required field is missing")
        else:
            msg = err["msg"].removeprefix("Value error, ")
            if msg.startswith(path.split(".")[-1]) or " = " in msg.split(":")[0]:
                lines.append(msg)
            else:
                lines.append(f"{path} = {err.get('input')!r}: {msg}")
    return "invalid scenario:\n  " + "\n  ".join(lines) if len(lines) > 1 else lines[0]


M = TypeVar("M", bound=BaseModel)


def named_set(sets: dict[str, M], name: str, overrides: dict[str, float], what: str) -> M:
    """Parameter set ``name`` of ``sets`` with field ``overrides``, validated.

    Raises :class:`ConfigError` naming an unknown set (with the known ones) or the overridden
    field, its value and the allowed range.
    """
    if name not in sets:
        raise ConfigError(
            f"plant.params = {name!r}: unknown {what} parameter set; known: {', '.join(sets)}"
        )
    base = sets[name]
    try:
        return type(base).model_validate(base.model_dump() | overrides)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, prefix="plant.overrides")) from None


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Validate a plain dict (e.g. parsed TOML) into a :class:`Scenario`."""
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, model=Scenario)) from None
    from abslab.scenarios import build_plant

    build_plant(sc)  # validates the parameter set, the overrides and the actuator
    from abslab.roads import RoadProfile

    RoadProfile(  # validates surfaces, starts and that every surface has a peak to track
        tuple(s.surface for s in sc.road.segments), tuple(s.start for s in sc.road.segments),
        sc.road.by, sc.road.slip_ref,
    )
    return sc


def load_toml(path: str | Path) -> Scenario:
    """Load and validate a scenario TOML file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return scenario_from_dict(data)


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data["a"]["b"] = value`` for ``key = "a.b"``, creating tables as needed."""
    parts = key.split(".")
    cur = data
    for p in parts[:-1]:
        nxt = cur.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"--set {key}: '{p}' is not a table")
        cur = nxt
    cur[parts[-1]] = value


CONTROLLER_CONFIGS.update({
    "relay": RelayConfig, "constant": ConstantConfig, "pid": PIDConfig,
    "neurofuzzy": NeuroFuzzyConfig, "bang_bang": BangBangConfig, "smc": SMCConfig,
})

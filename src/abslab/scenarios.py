"""Named built-in scenarios and turning a :class:`~abslab.config.Scenario` into a run."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from abslab.config import (
    ConstantConfig,
    NeuroFuzzyConfig,
    PIDConfig,
    RelayConfig,
    Scenario,
    load_toml,
    scenario_from_dict,
)
from abslab.controllers import Constant, Controller, NetworkSpec, Relay, SlipControlScheme
from abslab.errors import ConfigError
from abslab.fuzzy import Layout, initial_theta
from abslab.learning import LearningLaw
from abslab.plants.inteco import IntecoParams, IntecoRig
from abslab.result import Result
from abslab.roads import RoadProfile
from abslab.simulate import simulate


def _files() -> dict[str, Any]:
    d = resources.files("abslab") / "data" / "scenarios"
    return {p.name.removesuffix(".toml"): p for p in d.iterdir() if p.name.endswith(".toml")}


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(_files())


def builtin_toml(name: str) -> str:
    """The TOML text of a built-in scenario."""
    files = _files()
    if name not in files:
        raise ConfigError(
            f"scenario = {name!r}: not a built-in scenario nor a file; built-ins: "
            f"{', '.join(sorted(files))}"
        )
    return str(files[name].read_text())


def builtin_dict(name: str) -> dict[str, Any]:
    """A built-in scenario as a plain dict (to modify before validation)."""
    return tomllib.loads(builtin_toml(name))


def get_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a scenario TOML file by path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise ConfigError(f"scenario file {p} does not exist")
        return load_toml(p)
    return scenario_from_dict(builtin_dict(str(name_or_path)))


def build_plant(sc: Scenario) -> IntecoRig:
    """The plant object of a scenario."""
    params = IntecoParams.named(sc.plant.params, **sc.plant.overrides)
    return IntecoRig(params, actuator=sc.plant.actuator, torque_limit=sc.plant.torque_limit)


def build_road(sc: Scenario) -> RoadProfile:
    """The road profile of a scenario."""
    segs = sc.road.segments
    return RoadProfile(
        tuple(s.surface for s in segs), tuple(s.start for s in segs), sc.road.by, sc.road.slip_ref
    )


def build_controller(sc: Scenario) -> Controller:
    """The controller object of a scenario."""
    c = sc.controller
    if isinstance(c, RelayConfig):
        return Relay(c.switch_slip, on=c.on, off=c.off)
    if isinstance(c, ConstantConfig):
        return Constant(c.value)
    net = None
    if isinstance(c, NeuroFuzzyConfig):
        n = c.network
        layout = Layout(n.I, n.J)
        net = NetworkSpec(
            n.I, n.J, law=LearningLaw(**n.learning.model_dump()), e_scale=n.e_scale,
            de_scale=n.de_scale, theta0=initial_theta(layout, span=n.span, sigma=n.sigma0,
                                                      f0=n.f0),
            freeze_when_saturated=n.freeze_when_saturated,
        )
    if not isinstance(c, PIDConfig):  # pragma: no cover - the union above is exhaustive
        raise TypeError(f"controller config of unknown type {type(c).__name__}")
    return SlipControlScheme(
        kp=c.kp, kd=c.kd, k_out=c.k_out, k_int=c.k_int, derivative_tf=c.derivative_tf,
        network=net,
    )


def run_scenario(sc: Scenario, *, seed: int | None = None) -> Result:
    """Simulate a scenario; ``seed`` overrides the scenario's own."""
    s = sc.sim
    return simulate(
        build_plant(sc), build_road(sc), build_controller(sc), speed=sc.initial.speed,
        slip0=sc.initial.slip, Ts=s.Ts, substeps=s.substeps, t_max=s.t_max, v_stop=s.v_stop,
        seed=sc.seed if seed is None else seed, config=sc.model_dump(mode="json"),
    )

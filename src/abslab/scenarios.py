"""Named built-in scenarios and turning a :class:`~abslab.config.Scenario` into a run."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from abslab.config import (
    BangBangConfig,
    ConstantConfig,
    NeuroFuzzyConfig,
    PIDConfig,
    RelayConfig,
    Scenario,
    SMCConfig,
    load_toml,
    scenario_from_dict,
)
from abslab.controllers import (
    BangBang,
    Constant,
    Controller,
    NetworkSpec,
    Relay,
    SlidingMode,
    SlipControlScheme,
)
from abslab.errors import ConfigError
from abslab.fuzzy import Layout, initial_theta
from abslab.learning import LearningLaw
from abslab.plants import (
    Hydraulic,
    IntecoParams,
    IntecoRig,
    Plant,
    QuarterCar,
    QuarterCarParams,
)
from abslab.plants.quarter_car import G
from abslab.result import Result
from abslab.roads import RoadProfile
from abslab.sensors import SensorModel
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
            f"{', '.join(sorted(files))}; standard tests: see 'abslab scenarios'"
        )
    return str(files[name].read_text())


def builtin_dict(name: str) -> dict[str, Any]:
    """A built-in scenario (or standard test, with its PID preset) as a plain dict."""
    from abslab.standard import standard_tests

    tests = standard_tests()
    if name in tests and name not in _files():
        return tests[name]
    return tomllib.loads(builtin_toml(name))


def get_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a scenario TOML file by path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise ConfigError(f"scenario file {p} does not exist")
        return load_toml(p)
    return scenario_from_dict(builtin_dict(str(name_or_path)))


def build_plant(sc: Scenario) -> Plant:
    """The plant object of a scenario."""
    pc = sc.plant
    hyd = pc.hydraulic
    act: object = pc.actuator_name
    if act == "hydraulic" and hyd is not None:
        act = Hydraulic(hyd.time_constant, hyd.rate_limit,
                        pc.torque_limit if pc.torque_limit is not None else hyd.limit)
    if pc.kind == "inteco":
        return IntecoRig(IntecoParams.named(pc.params_name, **pc.overrides),
                         actuator=act, torque_limit=pc.torque_limit)  # type: ignore[arg-type]
    return QuarterCar(QuarterCarParams.named(pc.params_name, **pc.overrides),
                      actuator=act, torque_limit=pc.torque_limit)  # type: ignore[arg-type]


def build_sensors(sc: Scenario) -> SensorModel:
    """The sensor model of a scenario."""
    return SensorModel(**sc.sensors.model_dump())


def nominal_model(plant: Plant) -> dict[str, float]:
    """The nominal quarter-car model a model-based controller is told for ``plant``.

    On the rig the "vehicle" is the road wheel: mass J2/r2², load Mg/(L sin φ) (the lever's
    load without friction or brake torque).
    """
    if isinstance(plant, IntecoRig):
        q = plant.params
        return {"J": q.J1, "r": q.r1, "m": q.J2 / q.r2**2,
                "Fz": q.Mg / (q.L * float(plant.p[14]))}
    if not isinstance(plant, QuarterCar):
        raise TypeError(f"no nominal model for plant {type(plant).__name__}")
    c = plant.params
    return {"J": c.J, "r": c.r, "m": c.m, "Fz": c.m * G}


def build_road(sc: Scenario) -> RoadProfile:
    """The road profile of a scenario."""
    segs = sc.road.segments
    return RoadProfile(
        tuple(s.surface for s in segs), tuple(s.start for s in segs), sc.road.by, sc.road.slip_ref
    )


def build_controller(sc: Scenario, plant: Plant | None = None) -> Controller:
    """The controller object of a scenario (``plant`` for model-based controllers)."""
    c = sc.controller
    if isinstance(c, RelayConfig):
        return Relay(c.switch_slip, on=c.on, off=c.off)
    if isinstance(c, ConstantConfig):
        return Constant(c.value)
    if isinstance(c, BangBangConfig):
        return BangBang(c.rate)
    if isinstance(c, SMCConfig):
        nom = nominal_model(plant if plant is not None else build_plant(sc))
        given = {k: getattr(c, k) for k in ("J", "r", "m", "Fz") if getattr(c, k) is not None}
        return SlidingMode(**(nom | given), mu_hat=c.mu_hat, k=c.k, phi=c.phi)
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
    plant = build_plant(sc)
    return simulate(
        plant, build_road(sc), build_controller(sc, plant), sensors=build_sensors(sc),
        speed=sc.initial.speed,
        slip0=sc.initial.slip, Ts=s.Ts, substeps=s.substeps, t_max=s.t_max, v_stop=s.v_stop,
        seed=sc.seed if seed is None else seed, config=sc.model_dump(mode="json"),
    )

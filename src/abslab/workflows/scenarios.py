"""Named built-in scenarios, and the builders that turn a scenario into a run.

A :class:`~abslab.workflows.config.Scenario` becomes plant, road, sensors and controller objects,
then one :func:`~abslab.core.loop.simulate` call.
"""

from __future__ import annotations

import inspect
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, cast

from abslab.core.controllers import Controller
from abslab.core.controllers.registry import build_controller as _build_from_config
from abslab.core.loop import simulate
from abslab.core.plants import Plant
from abslab.core.result import Result, short_repr
from abslab.core.roads import RoadProfile
from abslab.core.sensors import SensorModel
from abslab.core.stepping import Stepper
from abslab.errors import ConfigError
from abslab.workflows.config import Scenario, load_toml, names_a_file, scenario_from_dict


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
        folder = f" ({name} is a folder, not a scenario file)" if Path(name).is_dir() else ""
        raise ConfigError(
            f"scenario = {name!r}: not a built-in scenario nor a file{folder}; built-ins: "
            f"{', '.join(sorted(files))}; standard tests: see 'abslab scenarios'"
        )
    return str(files[name].read_text())


def builtin_dict(name: str) -> dict[str, Any]:
    """A built-in scenario (or standard test, with its PID preset) as a plain dict."""
    from abslab.workflows.standard import standard_tests

    tests = standard_tests(None)
    if name in tests and name not in _files():
        return tests[name]
    return tomllib.loads(builtin_toml(name))


def get_scenario(name_or_path: str | Path, *, allow_python: bool = False) -> Scenario:
    """A built-in scenario by name, or a scenario TOML file by path.

    ``allow_python``: a file may name a Python controller (:func:`scenario_from_dict`).
    """
    if not isinstance(name_or_path, str | Path):
        raise TypeError(f"scenario = {short_repr(name_or_path)}: must be a built-in scenario's "
                        "name or a TOML file's path (str or Path)")
    p = Path(name_or_path)
    if names_a_file(p):
        if not p.exists():
            raise ConfigError(f"scenario file {p} does not exist")
        return load_toml(p, allow_python=allow_python)
    return scenario_from_dict(builtin_dict(str(name_or_path)))


def scenario_dict(scenario: Scenario | dict[str, Any] | str | Path) -> dict[str, Any]:
    """A scenario's plain data: a validated one's, a dict's copy, a built-in's or a file's."""
    import copy

    from abslab.workflows.config import read_scenario_toml

    if isinstance(scenario, Scenario):
        return scenario.model_dump(mode="json", exclude_none=True)
    if isinstance(scenario, dict):
        return copy.deepcopy(scenario)
    if not isinstance(scenario, str | Path):
        raise TypeError(f"scenario = {short_repr(scenario)}: must be a Scenario, a dict, a "
                        "built-in scenario's name or a TOML file's path")
    if names_a_file(scenario):
        return read_scenario_toml(scenario)
    return builtin_dict(str(scenario))


def configured_dict(scenario: Scenario | dict[str, Any] | str | Path, *,
                    controller: str | None = None, plant: str | None = None,
                    sensing: str | None = None, actuator: str | None = None) -> dict[str, Any]:
    """The plain data :func:`configure` validates (for callers that change it further)."""
    from abslab.workflows.standard import configured

    return configured(scenario_dict(scenario), controller=controller, plant=plant,
                      sensing=sensing, actuator=actuator)


def configure(scenario: Scenario | dict[str, Any] | str | Path, *,
              controller: str | None = None, plant: str | None = None,
              sensing: str | None = None, actuator: str | None = None,
              overrides: dict[str, Any] | None = None) -> Scenario:
    """A scenario or standard test, with a controller, a plant, sensing and a brake: validated.

    The one function behind ``abslab simulate --controller ... --sensing ... --set ...`` and
    ``abslab compare``'s cells, for the Python API.

    Parameters
    ----------
    scenario
        A :class:`Scenario`, its plain data, a built-in scenario or standard test by name
        (``abslab scenarios``), or a TOML file's path.
    controller
        A preset of the plant (``pid``, ``nf_smooth``, ``rule_based``, ...: the plant's preset
        gains) or a bare controller kind (its defaults); ``constant`` is the full-brake "no
        ABS" reference.  ``None``: the scenario's own.
    plant
        Another plant kind for the same road (``"inteco"``, ``"quarter_car"``; a car test stays
        on ``"vehicle"``).
    sensing
        A sensing preset, ``"ideal"``, ``"realistic"`` or ``"production"``
        (:data:`abslab.core.sensors.SENSING_PRESETS`).
    actuator
        The brake (``"hydraulic"``, ``"torque"``, ``"valves"``: torque commands through the
        ECU's valve driver).  A controller that needs the valve modulator (the rule-based
        ABS) gets it whatever is given, as in ``abslab compare``.
    overrides
        Dotted fields set last, as ``--set`` does: ``{"sim.t_max": 2.0}``.

    Examples
    --------
    >>> sc = configure("stop-100-dry-asphalt", controller="rule_based", sensing="production")
    >>> sc.plant.actuator, sc.sensors.preset
    ('valves', 'production')
    """
    from abslab.workflows.config import set_dotted

    d = configured_dict(scenario, controller=controller, plant=plant, sensing=sensing,
                        actuator=actuator)
    for key, value in (overrides or {}).items():
        set_dotted(d, key, value)
    return scenario_from_dict(d)


def build_plant(sc: Scenario) -> Plant:
    """The plant object of a scenario."""
    pc = sc.plant
    prm = pc.parameter_set()
    act: Any = pc.actuator_model() or pc.actuator_name
    if act == "hydraulic" and pc.hydraulic is not None:
        act = (pc.hydraulic if pc.torque_limit is None
               else pc.hydraulic.model_copy(update={"limit": pc.torque_limit}))
    plant: Plant = pc.entry.build(prm, act, pc.torque_limit)
    return plant


def build_sensors(sc: Scenario) -> SensorModel:
    """The sensor model of a scenario."""
    return sc.sensors


def build_road(sc: Scenario) -> RoadProfile:
    """The road profile of a scenario."""
    return sc.road.profile(seed=sc.seed)


class _WheelView:
    """A plant of several wheels as one wheel's controller is built on: its own nominal model."""

    def __init__(self, plant: Plant, wheel: int) -> None:
        self._plant, self._wheel = plant, wheel

    def __getattr__(self, name: str) -> Any:
        return getattr(self._plant, name)

    def nominal_model(self) -> dict[str, float]:
        return self._plant.nominal_model(self._wheel)  # type: ignore[call-arg]


def build_controller(sc: Scenario, plant: Plant | None = None) -> Controller:
    """The controller object of a scenario (``plant`` for model-based controllers)."""
    return _build_from_config(sc.controller, plant if plant is not None else build_plant(sc))


def build_wheel_controllers(sc: Scenario, plant: Plant) -> Controller | list[Controller]:
    """The scenario's controller for each wheel channel of ``plant``.

    On a plant whose wheels have nominal models of their own (``nominal_model(wheel)``: the
    car's), one controller per wheel, each built on its wheel's (issue 35: the SMC's mass and
    load were the front left's on every wheel); otherwise one, which the run copies for each
    wheel.
    """
    if plant.n_wheels == 1 or "wheel" not in inspect.signature(plant.nominal_model).parameters:
        return build_controller(sc, plant)
    return [build_controller(sc, cast(Plant, _WheelView(plant, c)))
            for c in range(plant.n_wheels)]


def build_stepper(sc: Scenario) -> Stepper:
    """The scenario's plant, road and sensors, stepped from outside (its controller unused)."""
    s, init = sc.sim, sc.initial
    return Stepper(build_plant(sc), build_road(sc), sensors=build_sensors(sc), speed=init.speed,
                   slip0=init.slip, Ts=s.Ts, substeps=s.substeps, t_max=s.t_max,
                   v_stop=s.v_stop, seed=sc.seed, control_period=s.control_period)


def run_scenario(sc: Scenario | dict[str, Any] | str | Path, *, seed: int | None = None,
                 trace: bool = True, allow_python: bool = False) -> Result:
    """Simulate a scenario; ``seed`` overrides the scenario's own.

    ``sc`` is a validated :class:`Scenario`, its plain data (validated here), a built-in
    scenario's name or a TOML file's path.  ``trace=False`` keeps only the metrics
    accumulated during the run (no per-sample memory).  ``allow_python``: plain data or a
    file may name a Python controller (``kind = "python"``; refused otherwise).
    """
    if isinstance(sc, dict):
        sc = scenario_from_dict(sc, allow_python=allow_python)
    elif isinstance(sc, str | Path):
        sc = get_scenario(sc, allow_python=allow_python)
    elif not isinstance(sc, Scenario):
        raise TypeError(f"scenario = {short_repr(sc)}: must be a Scenario, its plain data "
                        "(a dict), a built-in scenario's name or a TOML file's path")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ConfigError(f"seed = {seed!r}: must be an integer >= 0")
    s = sc.sim
    plant = build_plant(sc)
    run_seed = sc.seed if seed is None else seed
    config = sc.model_dump(mode="json") | {"seed": run_seed}  # the manifest: the seed used
    return simulate(
        plant, build_road(sc), build_wheel_controllers(sc, plant), sensors=build_sensors(sc),
        speed=sc.initial.speed,
        slip0=sc.initial.slip, Ts=s.Ts, substeps=s.substeps, t_max=s.t_max, v_stop=s.v_stop,
        seed=run_seed, config=config,
        trace=trace, wall_limit=s.wall_limit, control_period=s.control_period,
    )

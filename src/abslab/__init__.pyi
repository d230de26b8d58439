"""The public API, for type checkers and for the lazy loader of ``__init__.py``.

Each name is imported from its module on first use (lazy_loader reads these imports).
"""


from ._version import __version__
from .core.controllers import (
    PID,
    BangBang,
    Constant,
    Controller,
    JitController,
    Measurement,
    NetworkSpec,
    NeuroFuzzy,
    Relay,
    SlidingMode,
    SlipControlScheme,
)
from .core.controllers.user import allow_python, controller_factory
from .core.friction import Burckhardt, FrictionCurve, MagicFormula, RigCurve, register_curve
from .core.learning import LearningLaw
from .core.loop import simulate
from .core.metrics import (
    braking_metrics,
    learning_metrics,
    standard_test_metrics,
    tracking_errors,
)
from .core.plants import (
    PARAMETER_SETS,
    Hydraulic,
    IdealTorque,
    IntecoParams,
    IntecoRig,
    Plant,
    QuarterCar,
    QuarterCarParams,
    RigDCMotor,
    Valves,
    Vehicle,
    VehicleParams,
)
from .core.result import Result
from .core.roads import (
    PAPER_SURFACES,
    SURFACES,
    RoadProfile,
    Surface,
    get_surface,
    register_surface,
)
from .core.sensors import SensorModel
from .errors import AbslabError, ConfigError, NoInteriorPeakError, SensorError
from .workflows.batch import BatchResult, run_batch, simulate_batch
from .workflows.config import Scenario, load_toml, scenario_from_dict
from .workflows.scenarios import builtin_names, configure, get_scenario, run_scenario

__all__ = [
    "PAPER_SURFACES",
    "PARAMETER_SETS",
    "PID",
    "SURFACES",
    "AbslabError",
    "BangBang",
    "BatchResult",
    "Burckhardt",
    "ConfigError",
    "Constant",
    "Controller",
    "FrictionCurve",
    "Hydraulic",
    "IdealTorque",
    "IntecoParams",
    "IntecoRig",
    "JitController",
    "LearningLaw",
    "MagicFormula",
    "Measurement",
    "NetworkSpec",
    "NeuroFuzzy",
    "NoInteriorPeakError",
    "Plant",
    "QuarterCar",
    "QuarterCarParams",
    "Relay",
    "Result",
    "RigCurve",
    "RigDCMotor",
    "RoadProfile",
    "Scenario",
    "SensorError",
    "SensorModel",
    "SlidingMode",
    "SlipControlScheme",
    "Surface",
    "Valves",
    "Vehicle",
    "VehicleParams",
    "__version__",
    "allow_python",
    "braking_metrics",
    "builtin_names",
    "configure",
    "controller_factory",
    "get_scenario",
    "get_surface",
    "learning_metrics",
    "load_toml",
    "register_curve",
    "register_surface",
    "run_batch",
    "run_scenario",
    "scenario_from_dict",
    "simulate",
    "simulate_batch",
    "standard_test_metrics",
    "tracking_errors",
]

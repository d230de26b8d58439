"""abslab: antilock-braking (wheel-slip) control toolkit.

The public API: plants, friction curves and roads, controllers, the closed-loop simulator, its
result, scenarios and metrics.
"""

from abslab._version import __version__
from abslab.core.controllers import (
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
from abslab.core.friction import Burckhardt, FrictionCurve, MagicFormula, RigCurve, register_curve
from abslab.core.learning import LearningLaw
from abslab.core.loop import simulate
from abslab.core.metrics import (
    braking_metrics,
    learning_metrics,
    standard_test_metrics,
    tracking_errors,
)
from abslab.core.plants import (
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
from abslab.core.result import Result
from abslab.core.roads import (
    PAPER_SURFACES,
    SURFACES,
    RoadProfile,
    Surface,
    get_surface,
    register_surface,
)
from abslab.core.sensors import SensorModel
from abslab.errors import AbslabError, ConfigError, NoInteriorPeakError, SensorError
from abslab.workflows.batch import BatchResult, run_batch, simulate_batch
from abslab.workflows.config import Scenario, load_toml, scenario_from_dict
from abslab.workflows.scenarios import builtin_names, get_scenario, run_scenario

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
    "braking_metrics",
    "builtin_names",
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

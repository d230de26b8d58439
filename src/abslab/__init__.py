"""abslab: antilock-braking (wheel-slip) control toolkit.

The public API: plants, friction curves and roads, controllers, the closed-loop simulator, its
result, scenarios and metrics.
"""

from abslab._version import __version__
from abslab.batch import BatchResult, run_batch, simulate_batch
from abslab.config import Scenario, load_toml, scenario_from_dict
from abslab.controllers import (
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
from abslab.errors import AbslabError, ConfigError, NoInteriorPeakError, SensorError
from abslab.friction import Burckhardt, FrictionCurve, MagicFormula, RigCurve
from abslab.learning import LearningLaw
from abslab.metrics import (
    braking_metrics,
    learning_metrics,
    standard_test_metrics,
    tracking_errors,
)
from abslab.plants import (
    PARAMETER_SETS,
    Hydraulic,
    IdealTorque,
    IntecoParams,
    IntecoRig,
    Plant,
    QuarterCar,
    QuarterCarParams,
    RigDCMotor,
)
from abslab.result import Result
from abslab.roads import PAPER_SURFACES, SURFACES, RoadProfile, Surface, get_surface
from abslab.scenarios import builtin_names, get_scenario, run_scenario
from abslab.sensors import SensorModel
from abslab.simulate import simulate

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
    "__version__",
    "braking_metrics",
    "builtin_names",
    "get_scenario",
    "get_surface",
    "learning_metrics",
    "load_toml",
    "run_batch",
    "run_scenario",
    "scenario_from_dict",
    "simulate",
    "simulate_batch",
    "standard_test_metrics",
    "tracking_errors",
]

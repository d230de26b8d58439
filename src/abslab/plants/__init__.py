"""Plants: the Inteco two-wheel ABS rig of the paper's equations (1)-(5) and a quarter car."""

from abslab.plants.actuators import Actuator, Hydraulic, IdealTorque, RigDCMotor
from abslab.plants.core import IntecoRig, Plant, QuarterCar, StateSlot
from abslab.plants.inteco import PARAMETER_SETS, IntecoParams, slip_and_sign
from abslab.plants.kernel import PlantKernel
from abslab.plants.quarter_car import QUARTER_CAR_SETS, QuarterCarParams
from abslab.plants.registry import (
    PLANTS,
    PlantEntry,
    plant_entry,
    plant_kinds,
    register_plant,
    unregister_plant,
)

__all__ = [
    "PARAMETER_SETS",
    "PLANTS",
    "QUARTER_CAR_SETS",
    "Actuator",
    "Hydraulic",
    "IdealTorque",
    "IntecoParams",
    "IntecoRig",
    "Plant",
    "PlantEntry",
    "PlantKernel",
    "QuarterCar",
    "QuarterCarParams",
    "RigDCMotor",
    "StateSlot",
    "plant_entry",
    "plant_kinds",
    "register_plant",
    "slip_and_sign",
    "unregister_plant",
]

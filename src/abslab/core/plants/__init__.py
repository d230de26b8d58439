"""Plants: the Inteco two-wheel ABS rig of the paper's equations (1)-(5) and a quarter car."""

from abslab.core.plants.actuators import Actuator, Hydraulic, IdealTorque, RigDCMotor
from abslab.core.plants.core import IntecoRig, Plant, QuarterCar, StateSlot
from abslab.core.plants.inteco import PARAMETER_SETS, IntecoParams, slip_and_sign
from abslab.core.plants.kernel import PlantKernel
from abslab.core.plants.quarter_car import QUARTER_CAR_SETS, QuarterCarParams
from abslab.core.plants.registry import (
    PLANTS,
    PlantEntry,
    plant_entry,
    plant_kinds,
    register_plant,
    unregister_plant,
)
from abslab.core.plants.valves import Valves
from abslab.core.plants.vehicle import VEHICLE_SETS, Vehicle, VehicleParams

__all__ = [
    "PARAMETER_SETS",
    "PLANTS",
    "QUARTER_CAR_SETS",
    "VEHICLE_SETS",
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
    "Valves",
    "Vehicle",
    "VehicleParams",
    "plant_entry",
    "plant_kinds",
    "register_plant",
    "slip_and_sign",
    "unregister_plant",
]

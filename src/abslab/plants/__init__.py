"""Plants: the Inteco two-wheel ABS rig of the paper's equations (1)-(5) and a quarter car."""

from abslab.plants.actuators import Actuator, Hydraulic, IdealTorque, RigDCMotor
from abslab.plants.core import IntecoRig, Plant, PlantKernel, QuarterCar, StateSlot
from abslab.plants.inteco import PARAMETER_SETS, IntecoParams, slip_and_sign
from abslab.plants.quarter_car import QUARTER_CAR_SETS, QuarterCarParams

__all__ = [
    "PARAMETER_SETS", "QUARTER_CAR_SETS", "Actuator", "Hydraulic", "IdealTorque", "IntecoParams",
    "IntecoRig", "Plant", "PlantKernel", "QuarterCar", "QuarterCarParams", "RigDCMotor",
    "StateSlot", "slip_and_sign",
]

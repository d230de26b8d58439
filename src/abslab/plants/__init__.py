"""Plants: the Inteco two-wheel ABS rig of the paper's equations (1)-(5)."""

from abslab.plants.inteco import PARAMETER_SETS, IntecoParams, IntecoRig, slip_and_sign

__all__ = ["PARAMETER_SETS", "IntecoParams", "IntecoRig", "slip_and_sign"]

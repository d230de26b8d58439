"""Slip controllers behind one interface: ``reset(...)`` then ``step(measurement) -> command``."""

from abslab.controllers.base import Controller, Measurement
from abslab.controllers.scheme import PID, NetworkSpec, NeuroFuzzy, SlipControlScheme
from abslab.controllers.simple import Constant, Relay

__all__ = [
    "PID", "Constant", "Controller", "Measurement", "NetworkSpec", "NeuroFuzzy", "Relay",
    "SlipControlScheme",
]

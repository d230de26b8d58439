"""Slip controllers behind one interface: ``reset(...)`` then ``step(measurement) -> command``."""

from abslab.controllers.base import Controller, Measurement
from abslab.controllers.scheme import PID, NetworkSpec, NeuroFuzzy, SlipControlScheme
from abslab.controllers.simple import BangBang, Constant, Relay, SlidingMode

__all__ = [
    "PID", "BangBang", "Constant", "Controller", "Measurement", "NetworkSpec", "NeuroFuzzy",
    "Relay", "SlidingMode", "SlipControlScheme",
]

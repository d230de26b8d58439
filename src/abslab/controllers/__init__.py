"""Slip controllers behind one interface: ``reset(...)`` then ``step(measurement) -> command``.

Importing this package registers every built-in controller (see :mod:`.registry`).  Adding a
compiled controller is one new module here and its name in :data:`BUILTIN_MODULES`.
"""

from importlib import import_module

from abslab.controllers.base import (
    CompiledController,
    Controller,
    Measurement,
    StepContext,
    controller_step,
    register_step,
)
from abslab.controllers.registry import CONTROLLERS, ControllerEntry, register

#: The built-in controller modules, in the order of ``abslab compare``'s columns.
BUILTIN_MODULES = ("constant", "relay", "bang_bang", "smc", "scheme")
for _name in BUILTIN_MODULES:
    import_module(f"abslab.controllers.{_name}")

from abslab.controllers.bang_bang import BangBang  # noqa: E402
from abslab.controllers.constant import Constant  # noqa: E402
from abslab.controllers.relay import Relay  # noqa: E402
from abslab.controllers.scheme import (  # noqa: E402
    PID,
    NetworkSpec,
    NeuroFuzzy,
    SlipControlScheme,
)
from abslab.controllers.smc import SlidingMode  # noqa: E402

__all__ = [
    "CONTROLLERS", "PID", "BangBang", "CompiledController", "Constant", "Controller",
    "ControllerEntry", "Measurement", "NetworkSpec", "NeuroFuzzy", "Relay", "SlidingMode",
    "SlipControlScheme", "StepContext", "controller_step", "register", "register_step",
]

"""Slip controllers behind one interface: ``reset(...)`` then ``step(measurement) -> command``.

Importing this package registers every built-in controller (see :mod:`.registry`).  Adding a
compiled controller is one new module here and its name in :data:`BUILTIN_MODULES`.
"""

from importlib import import_module

from abslab.core.controllers.base import (
    CompiledController,
    Controller,
    Measurement,
    StepContext,
    controller_step,
    register_step,
)
from abslab.core.controllers.registry import (
    CONTROLLERS,
    ControllerEntry,
    load_plugins,
    register,
    unregister,
)

#: The built-in controller modules, in the order of ``abslab compare``'s columns; ``user``
#: is ``kind = "python"``, a user's Python controller named in the scenario.
BUILTIN_MODULES = ("constant", "relay", "bang_bang", "smc", "scheme", "rule_based",
                   "five_phase", "user")
for _name in BUILTIN_MODULES:
    import_module(f"abslab.core.controllers.{_name}")
#: Plug-ins installed under the entry-point group ``abslab.core.controllers``.
PLUGINS = load_plugins()

from abslab.core.controllers.bang_bang import BangBang  # noqa: E402
from abslab.core.controllers.constant import Constant  # noqa: E402
from abslab.core.controllers.five_phase import FivePhase  # noqa: E402
from abslab.core.controllers.jitted import JitController  # noqa: E402
from abslab.core.controllers.relay import Relay  # noqa: E402
from abslab.core.controllers.rule_based import RuleBased  # noqa: E402
from abslab.core.controllers.scheme import (  # noqa: E402
    PID,
    NetworkSpec,
    NeuroFuzzy,
    SlipControlScheme,
)
from abslab.core.controllers.smc import SlidingMode  # noqa: E402

__all__ = [
    "CONTROLLERS",
    "PID",
    "PLUGINS",
    "BangBang",
    "CompiledController",
    "Constant",
    "Controller",
    "ControllerEntry",
    "FivePhase",
    "JitController",
    "Measurement",
    "NetworkSpec",
    "NeuroFuzzy",
    "Relay",
    "RuleBased",
    "SlidingMode",
    "SlipControlScheme",
    "StepContext",
    "controller_step",
    "register",
    "register_step",
    "unregister",
]

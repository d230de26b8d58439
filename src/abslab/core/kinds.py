"""Names instead of codes: one :class:`~enum.IntEnum` per concept of the compiled core.

The compiled functions compare these members directly (numba treats an ``IntEnum`` member as
an integer constant), and the plain-Python code uses the same names, so no bare integer code
appears anywhere.  :func:`slots` makes the index constants of a packed state vector from one
tuple of field names.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any


def slots(name: str, fields: tuple[str, ...]) -> Any:
    """An ``IntEnum`` whose members index a packed vector, in the order of ``fields``.

    ``slots("SchemeSlot", ("e_prev", "de"))`` gives ``SchemeSlot.E_PREV == 0`` and
    ``SchemeSlot.DE == 1``; ``len(SchemeSlot)`` is the vector's length.  (Typed ``Any``:
    the members are made at run time, so a type checker cannot list them.)
    """
    return IntEnum(name, [(f.upper(), i) for i, f in enumerate(fields)])


class ActuatorKind(IntEnum):
    """Which actuator owns the brake-torque state."""

    IDEAL = 0
    DC_MOTOR = 1
    HYDRAULIC = 2
    VALVES = 3


class CurveKind(IntEnum):
    """Which friction-curve formula μ(λ) a road segment uses."""

    RIG = 0
    BURCKHARDT = 1
    MAGIC = 2


class LawVariant(IntEnum):
    """Which learning law trains the neuro-fuzzy network."""

    PAPER = 0
    FOLLOW = 1
    GRADIENT = 2


class RunStatus(IntEnum):
    """How a compiled run ended; :attr:`outcome` is the ``Result`` status."""

    TRUNCATED = 0
    TERMINATED = 1
    BAD_STATE = 2
    BAD_COMMAND = 3
    BAD_MEASUREMENT = 4
    CONTROLLER_ERROR = 5
    BAD_COMMAND_TYPE = 6
    # the plausibility checks: a run that fails one keeps the sample that failed it
    ENERGY_GAIN = 7
    CAR_REVERSED = 8
    WHEEL_REVERSED = 9
    # the run's wall-clock limit (``sim.wall_limit``), checked between a Python controller's
    # samples and the compiled loop's blocks, and in a controller call that never returns
    WALL_LIMIT = 10

    @property
    def keeps_sample(self) -> bool:
        """Whether the sample that ended the run is kept (recorded and counted).

        The plausibility checks run after a sample was integrated and recorded, so its
        sample is kept; every other status ends the run before its sample is done.
        """
        return self in _KEEPS_SAMPLE

    @property
    def outcome(self) -> str:
        """``"terminated"``, ``"truncated"`` or ``"failed"``."""
        if self is RunStatus.TERMINATED:
            return "terminated"
        if self is RunStatus.TRUNCATED:
            return "truncated"
        return "failed"

    @property
    def message(self) -> str:
        """What went wrong, for a failed run ("" otherwise)."""
        return {
            RunStatus.BAD_STATE: "non-finite plant state",
            RunStatus.BAD_COMMAND: "controller returned a non-finite command",
            RunStatus.BAD_MEASUREMENT: "non-finite measurement",
            RunStatus.CONTROLLER_ERROR: "the controller raised an exception",
            RunStatus.BAD_COMMAND_TYPE: "the controller returned a value that is not a real "
                                        "number",
            RunStatus.ENERGY_GAIN: "implausible: the kinetic energy rose while braking "
                                   "(the integration step is too large for the brake torque)",
            RunStatus.CAR_REVERSED: "implausible: the car's speed changed sign within one RK4 "
                                    "step (the step is too large for the forces)",
            RunStatus.WHEEL_REVERSED: "implausible: the wheel's speed changed sign within one "
                                      "RK4 step although the brake cannot hold it locked",
            RunStatus.WALL_LIMIT: "the run reached its wall-clock limit (sim.wall_limit)",
        }.get(self, "")


#: The statuses whose ending sample is kept (:attr:`RunStatus.keeps_sample`): one table, not
#: the members' order.
_KEEPS_SAMPLE = frozenset({RunStatus.ENERGY_GAIN, RunStatus.CAR_REVERSED,
                           RunStatus.WHEEL_REVERSED})

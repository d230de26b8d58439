"""Exceptions raised by abslab.

Every error caused by bad input is a :class:`ValueError` subclass whose message names the
offending field, the value it had and the range that would have been accepted.
"""

from __future__ import annotations


class AbslabError(Exception):
    """Base class of all abslab-specific errors."""


class ConfigError(AbslabError, ValueError):
    """A scenario, parameter set or option failed validation."""


class NoInteriorPeakError(AbslabError, ValueError):
    """A friction curve has no maximum inside the search interval (it is monotone there)."""


class WorkerLostError(AbslabError, RuntimeError):
    """A worker process died while it ran tasks (killed, out of memory); what finished is kept.

    Not bad input: the command line exits 1 with it.
    """


class SensorError(AbslabError, ValueError):
    """A measurement handed to a controller is not finite."""

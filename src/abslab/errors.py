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


class SensorError(AbslabError, ValueError):
    """A measurement handed to a controller is not finite."""


def check_range(
    field: str,
    value: float,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> float:
    """Return ``value`` as a float if it is finite and inside the given bounds.

    Parameters
    ----------
    field
        Name of the field, used in the error message.
    value
        The value to check.
    gt, ge, lt, le
        Strict and non-strict lower and upper bounds; ``None`` means unbounded.

    Raises
    ------
    ConfigError
        If the value is not a finite real number or is out of range; the message names the
        field, the value and the allowed range.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{field} = {value!r}: expected a real number") from None
    lo = f"({gt}" if gt is not None else (f"[{ge}" if ge is not None else "(-inf")
    hi = f"{lt})" if lt is not None else (f"{le}]" if le is not None else "inf)")
    bad = (
        v != v
        or v in (float("inf"), float("-inf"))
        or (gt is not None and not v > gt)
        or (ge is not None and not v >= ge)
        or (lt is not None and not v < lt)
        or (le is not None and not v <= le)
    )
    if bad:
        raise ConfigError(f"{field} = {value!r}: must be a finite number in {lo}, {hi}")
    return v

"""Ctrl-C that Python would drop: kept, so that the command line can end on it.

Standard library only: the console script's entry imports it before anything heavy.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any

#: The exit code of an interrupted command (128 + SIGINT, as a shell reports it).
INTERRUPTED = 130


def say_interrupted(message: str = "") -> int:
    """The one line of an interrupted command on stderr; returns :data:`INTERRUPTED`."""
    print(f"abslab: {message or 'interrupted'}", file=sys.stderr)
    return INTERRUPTED


@contextlib.contextmanager
def lost_interrupts() -> Iterator[list[BaseException]]:
    """The Ctrl-Cs that Python would print and drop while the block runs, kept in a list.

    A ``KeyboardInterrupt`` raised in a finalizer (a weakref callback of a GC pass or of the
    import system's module locks) or in a ctypes callback (numba's compiler has them) is
    printed as "Exception ignored in ..." with a traceback, and dropped: a study ran on and
    exited 0, or numba's compile failed a moment later with "no compiled object yet".
    Other unraisable exceptions go to the hook that was there before.
    """
    lost: list[BaseException] = []
    previous = sys.unraisablehook

    def unraisable(u: Any) -> None:
        if isinstance(u.exc_value, KeyboardInterrupt):
            lost.append(u.exc_value)
        else:
            previous(u)

    sys.unraisablehook = unraisable
    try:
        yield lost
    finally:
        sys.unraisablehook = previous


def came_of_an_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is a ``KeyboardInterrupt`` or was raised while handling one.

    A Ctrl-C inside a compiled extension's initialization came out as ``ImportError:
    initialization failed``, caused by the ``KeyboardInterrupt``, with both tracebacks.
    """
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False

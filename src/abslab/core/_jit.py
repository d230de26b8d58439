"""The one place where numerical functions are compiled.

Every physics, friction, fuzzy-inference and learning function of abslab is a plain function
over floats, NumPy arrays and ``NamedTuple`` structs, decorated here.  With numba it is
compiled in nopython mode and cached on disk, in a folder named by the fingerprint of
abslab's sources (:mod:`abslab.core.provenance`); with ``NUMBA_DISABLE_JIT=1`` the very same
source runs as Python, which is how the tests check that compilation changes nothing.

Three decorators, chosen by measurement (docs/architecture.md, "Speed"):

- :func:`jit_inline` for the small functions of the inner loop (friction curve, slip,
  forces, derivatives, network, learning step): inlined into their callers at numba's IR
  level, which removes a call per use;
- :func:`kernel` for the few large per-sample functions (the loop, one sample of the plant,
  each controller's step): compiled separately, so that each is typed once and the first
  compile stays short, and compiled **without numba's reference counting** (``_nrt=False``).
  These functions only read and write arrays their caller owns and never allocate; with
  reference counting on, every access to an array inside a struct costs an atomic
  increment and decrement, which took a third of the closed loop's time;
- :func:`jit` for everything else (vectorized helpers that allocate their result).
"""

from __future__ import annotations

import os
import threading
import time
import types
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, Generic, TypeVar, cast

import numba

from abslab.core.provenance import compile_cache_dir

# The compile cache of this code (a folder named by the source fingerprint), so that an edit
# to any module recompiles every function that may have inlined it; NUMBA_CACHE_DIR, when set,
# wins.  numba reads the folder when a function is decorated, so this comes first.
_CACHE_DIR = compile_cache_dir()
if _CACHE_DIR is not None:
    numba.config.CACHE_DIR = str(_CACHE_DIR)  # type: ignore[attr-defined]

# numba's IR inliner runs a pedantic self-check that flags phi variables of a function inlined
# into a loop ("variable '..._vphi142_0_2.1' is not in scope"): the valves' orifice flow
# inlined into the car's four-wheel loop trips it.  The check is advisory (its text asks for a
# bug report); the compiled car is checked against the same source run uncompiled, bit for
# bit (tests/test_vehicle.py), so the warning is silenced for that message only.
warnings.filterwarnings("ignore", message=r"(?s).*variable '.*' is not in scope",
                        category=numba.core.errors.NumbaIRAssumptionWarning)

F = TypeVar("F", bound=Callable[..., Any])

_OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}
_njit: Any = numba.njit  # the options are passed as a dict, which numba's stubs cannot check


def jit_options(*, cache: bool = True) -> dict[str, Any]:
    """The compile options of :func:`jit`, for compiling by other means (``numba.cfunc``)."""
    return {"cache": cache, "error_model": _OPTIONS["error_model"]}


def jit(f: F) -> F:
    """Compile ``f`` with numba in nopython mode, cached on disk."""
    return cast(F, _njit(**_OPTIONS)(f))


def kernel(f: F, *, cache: bool = True) -> F:
    """Like :func:`jit`, without reference counting: ``f`` must not allocate arrays."""
    return cast(F, _njit(**(_OPTIONS | {"cache": cache}), _nrt=False)(f))


def jit_inline(f: F) -> F:
    """Like :func:`jit`, and inlined into its callers at numba's IR level."""
    return cast(F, _njit(**_OPTIONS, inline="always")(f))


_UNCACHED: dict[tuple[Any, ...], Any] = {}


def uncached(dispatcher: Any, **calls: Any) -> Any:
    """A copy of a compiled function that is never cached on disk, calling ``calls`` instead.

    For types defined outside abslab (a user's plant or controller): a cache index that named
    such a type could not be loaded by a later process without its module.  ``calls``
    replaces the global functions the copy calls (``finish_sample=...``), so that what it
    calls is uncached too.  Made once per process.
    """
    key = (dispatcher, *sorted((k, id(v)) for k, v in calls.items()))
    if key not in _UNCACHED:
        f = getattr(dispatcher, "py_func", dispatcher)  # a plain function without the JIT
        clone = types.FunctionType(f.__code__, {**f.__globals__, **calls}, f.__name__,
                                   f.__defaults__, f.__closure__)
        clone.__qualname__, clone.__module__, clone.__doc__ = (f.__qualname__, f.__module__,
                                                               f.__doc__)
        _UNCACHED[key] = kernel(clone, cache=False)
    return _UNCACHED[key]


V = TypeVar("V")


class TypeRegistry(Generic[V]):
    """What compiled code dispatches on by a struct's type: entries keyed by ``NamedTuple`` type.

    Plants and actuators register their compiled functions for their kernel types here, and
    the overloads that resolve them at compile time (:meth:`typed`) and the uncompiled path
    (:meth:`get`) look them up the same way, so a type nobody registered is refused by name.
    """

    def __init__(self, what: str, functions: str, register_name: str) -> None:
        self.what, self.functions, self.register_name = what, functions, register_name
        self.entries: dict[type, V] = {}

    def register(self, kernel_type: type, value: V) -> None:
        """Add the entry of ``kernel_type`` (once per type)."""
        if kernel_type in self.entries:
            raise ValueError(f"{self.what} {kernel_type.__name__} is registered already")
        self.entries[kernel_type] = value

    def get(self, kernel_type: type) -> V:
        """The entry of ``kernel_type``; a ``TypeError`` naming it and the known ones if none."""
        value = self.entries.get(kernel_type)
        if value is None:
            known = ", ".join(k.__name__ for k in self.entries)
            raise TypeError(f"{self.what} {kernel_type.__name__}: no {self.functions} are "
                            f"registered for it ({self.register_name}); known: {known}")
        return value

    def typed(self, numba_type: Any) -> V:
        """The entry of the type numba compiles for (a ``TypingError`` if none)."""
        from numba.core.errors import TypingError

        cls = getattr(numba_type, "instance_class", None)
        value = self.entries.get(cls) if isinstance(cls, type) else None
        if value is None:
            raise TypingError(f"{numba_type}: not a registered {self.what} "
                              f"({self.register_name})")
        return value


#: Environment variable: ``0`` silences :func:`watch_compilation` (it speaks on any stderr).
COMPILE_NOTICE_ENV = "ABSLAB_COMPILE_NOTICE"

#: Seconds a compilation runs before :func:`watch_compilation` says so: shorter ones (a
#: helper typed for a new argument) pass unsaid.
COMPILE_NOTICE_AFTER = 0.5

COMPILE_NOTICE = ("compiling the simulation core: the first run after installing or editing "
                  "abslab takes 10-60 s more; later runs load it from the cache")
COMPILE_AGAIN = ("compiling more of the simulation core (a plant, controller or sensor not "
                 "cached yet)")


@contextmanager
def watch_compilation(say: Callable[[str], None], *,
                      after: float = COMPILE_NOTICE_AFTER) -> Iterator[None]:
    """Say when numba compiles in the block, and for how long; nothing when all is cached.

    Each compilation (numba's outermost ``numba:compile`` event, which it raises on a cache
    miss only) that runs longer than ``after`` seconds is said when it passes that mark,
    :data:`COMPILE_NOTICE` the first time and :data:`COMPILE_AGAIN` after, and ends with
    ``compiled in N s``.  It speaks whatever stderr is (a terminal, a file, a pipe: issue
    32, a cold ``reproduce`` into a log was silent for 26-42 s); ``ABSLAB_COMPILE_NOTICE=0``
    silences it.  ``say`` may be called from a timer thread.
    """
    from numba.core import event

    if os.environ.get(COMPILE_NOTICE_ENV) == "0":
        yield
        return
    lock = threading.Lock()
    state: dict[str, Any] = {"depth": 0, "since": 0.0, "said": 0, "this": False, "timer": None}

    def announce() -> None:
        with lock:
            if state["depth"] == 0 or state["this"]:
                return
            state["this"] = True
            state["said"] += 1
            first = state["said"] == 1
        say(COMPILE_NOTICE if first else COMPILE_AGAIN)

    class _Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            with lock:
                state["depth"] += 1
                if state["depth"] > 1:
                    return
                state["since"], state["this"] = time.perf_counter(), False
            if after <= 0:
                announce()
            else:
                timer = threading.Timer(after, announce)
                timer.daemon = True
                state["timer"] = timer
                timer.start()

        def on_end(self, ev: Any) -> None:
            with lock:
                state["depth"] -= 1
                if state["depth"] > 0:
                    return
                said, busy = state["this"], time.perf_counter() - state["since"]
                timer, state["timer"] = state["timer"], None
            if timer is not None:
                timer.cancel()
            if said:
                say(f"compiled in {busy:.1f} s; cached for the next runs")

    listener = _Listener()
    event.register("numba:compile", listener)  # type: ignore[no-untyped-call]
    try:
        yield
    finally:
        event.unregister("numba:compile", listener)  # type: ignore[no-untyped-call]
        if state["timer"] is not None:
            state["timer"].cancel()

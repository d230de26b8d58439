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

import types
import warnings
from collections.abc import Callable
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

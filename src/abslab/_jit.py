"""The one place where numerical functions are compiled.

Every physics, friction, fuzzy-inference and learning function of abslab is a plain function
over floats and NumPy arrays, decorated with :func:`jit`.  With numba it is compiled in
nopython mode and cached on disk; with ``NUMBA_DISABLE_JIT=1`` the very same source runs as
Python, which is how the benchmark measures what compilation buys.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])


def jit(f: F) -> F:
    """Compile ``f`` with numba in nopython mode, cached on disk."""
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy")(f))


def jit_inline(f: F) -> F:
    """Like :func:`jit`, and inlined into its callers at numba's IR level.

    For the small functions of the inner loop (friction curve, slip, forces, derivatives):
    inlining them removes a call and its array reference counting per use, which roughly
    doubles the loop's speed, while keeping the large functions out of line keeps the
    first-run compile time down.
    """
    return cast(F, numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(f))

"""The middle route: a user's numba-jitted step function, run inside the compiled loop.

Between a controller stepped from Python (simple, about 20 times the cost per sample of a
compiled one) and a registered compiled controller (a config model, a spec, a registry entry),
:class:`JitController` takes one ``@numba.njit`` function and a state array::

    @numba.njit
    def slip_pi(state, params, m, ctx):       # state: float array, params: float array
        e = m.slip_ref - m.slip
        state[0] = min(max(state[0] + params[1] * e * ctx.Ts, ctx.u_min), ctx.u_max)
        return params[0] * e + state[0]

    ctrl = JitController(slip_pi, params=[3000.0, 60000.0], state_size=1,
                         signal_names=("integral",))

The loop calls the function natively each sample (``m`` is the
:class:`~abslab.core.controllers.base.Measurement`, ``ctx`` the
:class:`~abslab.core.controllers.base.StepContext`); the first ``len(signal_names)`` entries of the
state are recorded as the controller's signals.  The function must not allocate arrays.  Its
loop is compiled once per process (a type from outside abslab cannot enter abslab's disk
cache), so a run costs a compile of about 10 s and then the compiled speed.  Returned by a
factory named in a scenario (``kind = "python"``), it runs from scenario files and the batch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from abslab.core._jit import kernel
from abslab.core.controllers.base import _STEPS, CompiledController

_SPEC_TYPES: dict[Any, type] = {}


def _spec_type(fn: Any) -> type:
    """A spec type of its own for ``fn``, with the compiled step that calls it."""
    if fn in _SPEC_TYPES:
        return _SPEC_TYPES[fn]
    py = getattr(fn, "py_func", fn)
    class JitSpec(NamedTuple):
        state: np.ndarray
        params: np.ndarray
        nsig: int

    spec: type = JitSpec  # one type per user function
    spec.__name__ = spec.__qualname__ = f"JitSpec_{py.__name__}"
    spec.__module__ = py.__module__  # not abslab's: its loop is never cached on disk

    def step(spec: Any, m: Any, ctx: Any, sig: Any, row: int) -> float:  # pragma: no cover
        u = fn(spec.state, spec.params, m, ctx)
        for i in range(spec.nsig):
            sig[row, i] = spec.state[i]
        return float(u)

    _STEPS[spec] = kernel(step, cache=False)
    _SPEC_TYPES[fn] = spec
    return spec


class JitController(CompiledController):
    """A controller from one numba-jitted step function over a state array (see module).

    Parameters
    ----------
    step
        ``step(state, params, m, ctx) -> command``, compiled with ``numba.njit``.
    params
        Its parameters (a float array the step reads).
    state_size
        Length of its state array (zeros at each run's start).
    signal_names
        Names of the first state entries, recorded as ``ctrl.<name>``.
    """

    name = "jit"

    def __init__(self, step: Callable[..., float], params: Sequence[float] = (),
                 state_size: int = 1, signal_names: Sequence[str] = ()) -> None:
        if not hasattr(step, "py_func"):
            raise TypeError(f"step = {step!r}: must be a numba.njit function (a dispatcher)")
        if state_size < len(signal_names):
            raise ValueError(f"state_size = {state_size}: must hold the {len(signal_names)} "
                             "signals, which are the first entries of the state")
        self.step_function = step
        self.params = np.asarray(params, dtype=float).ravel()
        self.state_size = max(int(state_size), 1)
        self.signal_names = tuple(signal_names)
        self._type = _spec_type(step)

    @property
    def step_fn(self) -> Any:  # type: ignore[override]
        """The compiled step the loop calls (one per user function)."""
        return _STEPS[self._type]

    def step(self, m: Any) -> float:  # noqa: D102
        m.check()
        return float(self.step_fn(self._spec, m, self._ctx, self._sig, 0))

    def compiled_spec(self) -> tuple[Any, ...]:
        """The spec the compiled loop runs.

        Defined here, beside ``step``, so that ``step`` is not taken for an override that
        must be stepped from Python.
        """
        return self._spec

    def make_spec(self) -> tuple[Any, ...]:  # noqa: D102
        spec: tuple[Any, ...] = self._type(np.zeros(self.state_size), self.params.copy(),
                                           len(self.signal_names))
        return spec

    def describe(self) -> dict[str, object]:  # noqa: D102
        py = getattr(self.step_function, "py_func", self.step_function)
        return {"kind": "jit", "step": f"{py.__module__}:{py.__qualname__}",
                "params": self.params.tolist(), "state_size": self.state_size}

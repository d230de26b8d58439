"""The controller interface, and how the compiled loop steps a built-in controller.

A controller is any object with ``reset(*, Ts, command_range, rng)`` and
``step(measurement) -> command``.  A *compiled* controller also gives the loop a spec: a
``NamedTuple`` of its parameters, state and scratch arrays, whose type is registered with its
compiled step function by :func:`register_step`.  The closed loop calls
:func:`controller_step`, which numba resolves at compile time to the step registered for the
spec's type, so each controller gets its own specialised loop and none pays for the others.
Every compiled step has the same signature::

    step(spec, m: Measurement, ctx: StepContext, sig: 2-D array, row: int) -> float

writing its internal signals (:attr:`Controller.signal_names`) into ``sig[row]``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple, TypeVar

import numpy as np
from numba.extending import overload
from numpy.typing import NDArray

from abslab.core._jit import jit_inline, kernel
from abslab.errors import SensorError


@jit_inline
def filter_step(x_f: float, dx_f: float, x: float, omega_n: float,
                ts: float) -> tuple[float, float]:
    """One sample of a critically damped 2nd-order state-variable filter of ``x``.

    Shared by the compiled controllers that filter what they measure (the rule-based
    cycles' wheel and reference speeds, the production layers' slip and wheel speed).

    x_f'' = ωn² (x − x_f) − 2 ωn x_f', by explicit Euler sub-steps no longer than 0.5/ωn;
    returns the filtered value and its derivative.
    """
    h = min(ts, 0.5 / omega_n)
    n_sub = math.ceil(ts / h)
    h = ts / n_sub
    for _ in range(n_sub):
        dd = omega_n * omega_n * (x - x_f) - 2.0 * omega_n * dx_f
        x_f += h * dx_f
        dx_f += h * dd
    return x_f, dx_f


class Measurement(NamedTuple):
    """What a real slip controller has at one sampling instant.

    The plant's hidden state (brake torque, friction, normal force) is not in here.

    Attributes
    ----------
    t
        Time [s].
    wheel_speed
        Measured angular speed of the braked wheel [rad/s].
    vehicle_speed
        Measured (or estimated) vehicle speed [m/s]: the road-wheel rim speed on the rig.
    slip
        Slip derived from the measured speeds [-].
    slip_ref
        Reference slip λd [-].
    """

    t: float
    wheel_speed: float
    vehicle_speed: float
    slip: float
    slip_ref: float

    def check(self) -> None:
        """Raise :class:`SensorError` naming the first field that is not finite."""
        for name in self._fields:
            v = getattr(self, name)
            if not math.isfinite(v):
                raise SensorError(f"measurement.{name} = {v!r} at t = {self.t}: must be finite")


class StepContext(NamedTuple):
    """What every compiled step is told besides the measurement.

    Attributes
    ----------
    Ts
        Sampling period [s].
    u_min, u_max
        The plant's admissible command range (``u_max`` may be inf).
    """

    Ts: float
    u_min: float
    u_max: float


Spec = TypeVar("Spec", bound=tuple[Any, ...])
StepFn = Callable[[Any, Measurement, StepContext, NDArray[np.float64], int], float]

#: Compiled step function of each registered spec type.
_STEPS: dict[type, StepFn] = {}


def register_step(spec_type: type[Spec]) -> Callable[[StepFn], StepFn]:
    """Decorator: compile ``fn`` and make it the step of controllers whose spec is ``spec_type``.

    Usage, in the controller's module::

        class MySpec(NamedTuple):
            gain: float
            state: NDArray[np.float64]

        @register_step(MySpec)
        def my_step(spec, m, ctx, sig, row):
            ...

    The step must not allocate arrays (it is compiled without reference counting, see
    :mod:`abslab.core._jit`): everything it needs lives in its spec, allocated in ``make_spec``.
    """

    def deco(fn: StepFn) -> StepFn:
        compiled = kernel(fn)
        _STEPS[spec_type] = compiled
        return compiled
    return deco


def controller_step(spec: Any, m: Measurement, ctx: StepContext, sig: NDArray[np.float64],
                    row: int) -> float:
    """Step the controller of ``spec`` (resolved at compile time by the spec's type)."""
    return float(_STEPS[type(spec)](spec, m, ctx, sig, row))


def is_builtin_spec(spec: Any) -> bool:
    """Whether ``spec`` is of a spec type defined inside abslab.

    The loop specialised for it may be cached in abslab's own cache files; a loop for a spec
    type defined elsewhere is not, since the cache index would then name a type that a later
    process (without that module) could not load.
    """
    return type(spec).__module__.startswith("abslab.")


@overload(controller_step, inline="always")
def _controller_step_typed(spec: Any, m: Any, ctx: Any, sig: Any, row: Any) -> Any:
    impl = _STEPS.get(getattr(spec, "instance_class", None))  # type: ignore[arg-type]
    if impl is None:
        return None

    def call(spec: Any, m: Any, ctx: Any, sig: Any, row: Any) -> float:  # pragma: no cover
        return impl(spec, m, ctx, sig, row)
    return call


class Controller(ABC):
    """A sampled slip controller.

    Subclasses set :attr:`signal_names` to the internal signals they expose and return their
    values of the latest step from :meth:`signals`; the simulator records them all.  A
    vector-valued state among them (the network's θ) is declared in :attr:`signal_vectors`:
    name -> ``{"columns": [its signal names, in vector order], ...its layout}``; the result
    then holds it as one samples × size array (``Result.vectors["ctrl.<name>"]``) with that
    layout (``Result.vector_layouts``, in the manifest too).
    """

    name: str = "controller"
    signal_names: tuple[str, ...] = ()
    signal_vectors: dict[str, dict[str, Any]] = {}  # noqa: RUF012 (read-only default)
    Ts: float
    command_range: tuple[float, float]
    rng: np.random.Generator

    def reset(
        self,
        *,
        Ts: float,
        command_range: tuple[float, float],
        rng: np.random.Generator | None = None,
    ) -> None:
        """Prepare for a new run sampled every ``Ts`` seconds with inputs in ``command_range``."""
        self.Ts = Ts
        self.command_range = command_range
        self.rng = rng if rng is not None else np.random.default_rng()

    @abstractmethod
    def step(self, m: Measurement) -> float:
        """Return the command held over the next sample period."""

    def signals(self) -> tuple[float, ...]:
        """Values of :attr:`signal_names` at the latest step."""
        return ()

    def describe(self) -> dict[str, object]:
        """Plain-data description for manifests."""
        return {"kind": self.name}

    def compiled_spec(self) -> tuple[Any, ...] | None:
        """The spec for the compiled closed loop, or ``None`` to be stepped from Python.

        Only compiled controllers have one (its type registered by :func:`register_step`);
        any other controller is stepped by the simulator's Python loop, which uses the same
        compiled plant functions.
        """
        return None


class CompiledController(Controller):
    """Base of the compiled controllers: the Python ``step`` runs the same compiled step.

    A subclass sets :attr:`step_fn` (its registered step), builds its spec in :meth:`reset`
    as ``self._spec`` and lists its signals in :attr:`signal_names`.
    """

    step_fn: ClassVar[StepFn]
    _spec: tuple[Any, ...]

    def reset(self, *, Ts: float, command_range: tuple[float, float],  # noqa: D102
              rng: np.random.Generator | None = None) -> None:
        super().reset(Ts=Ts, command_range=command_range, rng=rng)
        self._ctx = StepContext(float(Ts), float(command_range[0]), float(command_range[1]))
        self._sig = np.zeros((1, max(len(self.signal_names), 1)))
        self._spec = self.make_spec()

    def make_spec(self) -> tuple[Any, ...]:
        """A fresh spec (parameters, zeroed state, scratch) for a run."""
        raise NotImplementedError

    def step(self, m: Measurement) -> float:  # noqa: D102
        m.check()
        return float(type(self).step_fn(self._spec, m, self._ctx, self._sig, 0))

    def signals(self) -> tuple[float, ...]:  # noqa: D102
        return tuple(self._sig[0, :len(self.signal_names)].tolist())

    def compiled_spec(self) -> tuple[Any, ...]:  # noqa: D102
        return self._spec

    def finite_on(self, on: float | None) -> float:
        """``on``, or the plant's largest command when ``on`` is None (must be finite)."""
        hi = self.command_range[1] if on is None else on
        if not math.isfinite(hi):
            raise ValueError(
                f"controller.on = {on!r}: the plant's command range has no finite upper limit, "
                "so give the 'on' command explicitly (or set plant.torque_limit)"
            )
        return float(hi)

"""The controller interface: ``reset(...)`` once per run, then ``step(measurement)`` per sample."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from abslab.errors import SensorError


@dataclass(frozen=True, slots=True)
class Measurement:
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
        for name in ("t", "wheel_speed", "vehicle_speed", "slip", "slip_ref"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise SensorError(f"measurement.{name} = {v!r} at t = {self.t}: must be finite")


KIND_CONSTANT, KIND_RELAY, KIND_SCHEME, KIND_BANG_BANG, KIND_SMC = 0, 1, 2, 3, 4


class ControllerSpec(NamedTuple):
    """A built-in controller's arrays, as the compiled closed loop takes them.

    The arrays are the controller's own (not copies): a compiled run leaves the controller in
    the state a step-by-step run would.
    """

    kind: int
    params: NDArray[np.float64]
    state: NDArray[np.float64]
    counts: NDArray[np.int64]
    theta: NDArray[np.float64]
    law: NDArray[np.float64]
    I: int
    J: int
    wbar: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    rates: NDArray[np.float64]


def _empty_spec(kind: int, params: NDArray[np.float64]) -> ControllerSpec:
    z = np.zeros(1)
    return ControllerSpec(kind, params, z, np.zeros(1, dtype=np.int64), z, z, 0, 0, z, z, z, z)


class Controller(ABC):
    """A sampled slip controller.

    Subclasses set :attr:`signal_names` to the internal signals they expose and return their
    values of the latest step from :meth:`signals`; the simulator records them all.
    """

    name: str = "controller"
    signal_names: tuple[str, ...] = ()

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

    def compiled_spec(self) -> ControllerSpec | None:
        """The arrays for the compiled closed loop, or ``None`` to be stepped from Python.

        Only built-in controllers have one; a user-defined controller is stepped by the
        simulator's Python loop, which uses the same compiled plant functions.
        """
        return None

    def _finite_on(self, on: float | None) -> float:
        hi = self.command_range[1] if on is None else on
        if not math.isfinite(hi):
            raise ValueError(
                f"controller.on = {on!r}: the plant's command range has no finite upper limit, "
                "so give the 'on' command explicitly (or set plant.torque_limit)"
            )
        return hi

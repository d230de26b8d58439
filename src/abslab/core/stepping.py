"""The closed loop opened at the controller: plant, road and sensors, one sample at a time.

A plant, a road and sensors are stepped with the command given from outside (a scenario's:
:func:`abslab.workflows.scenarios.build_stepper`).  :class:`Stepper` runs exactly the samples
:func:`abslab.core.loop.simulate` runs (the same compiled functions, the same noise stream for
the same seed, the same checks), but hands each measurement out and takes each command in.  It
is what the Gymnasium environments (:mod:`abslab.interop.gym`) and the plant FMU
(:mod:`abslab.interop.export.fmu`) step: a run driven through it by a command sequence equals
``simulate`` driven by the same commands, bit for bit (tested).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abslab.core._jit import kernel, uncached
from abslab.core.kinds import RunStatus
from abslab.core.loop import (
    BLOCK,
    RUNNING,
    SAMPLE_FIELDS,
    PrevSlot,
    Sample,
    SampleSlot,
    Timing,
    Trace,
    World,
    accumulated_metrics,
    begin_sample,
    check_seed,
    estimator_nominal,
    finish_sample,
    is_builtin_world,
    new_sample,
    new_trace,
    run_settings,
    sample_begin,
    sample_finish,
    signal_columns,
    uncached_loop_functions,
)
from abslab.core.plants.core import Plant, check_stiffness
from abslab.core.plants.kernel import plant_functions
from abslab.core.roads import RoadProfile
from abslab.core.sensors import SensorBuffers, SensorModel, sensor_functions

Array = NDArray[np.float64]

#: The first entries of the measurement vector :attr:`Stepper.obs`: the measured wheel speed
#: [rad/s] and vehicle speed [m/s], the slip from them, and the reference slip the controller
#: is given (the first fields of :data:`abslab.core.loop.SampleSlot`).
OBSERVATION = SAMPLE_FIELDS[:4]
_BAD_COMMAND = int(RunStatus.BAD_COMMAND)


@kernel
def finish_and_begin(world: World, buf: SensorBuffers, x: Array, k: int, sample: Sample,
                     trace: Trace) -> int:
    """Apply ``sample.u`` to sample ``k``, then begin sample ``k + 1`` into ``sample``.

    One call instead of two.
    """
    status = sample_finish(world, x, k, sample, trace)
    if status != RUNNING:
        return status
    return sample_begin(world, buf, x, k + 1, sample)


def _kernels_for(world: World) -> tuple[Any, Any, Any]:
    """``(begin_sample, finish_and_begin, finish_sample)`` for this world's plant and sensors.

    A plant or sensor model defined outside abslab gets copies that are never cached on disk
    (see :func:`abslab.core._jit.uncached`).
    """
    plant_functions(type(world.plant))  # a kernel nobody registered fails here, by name
    sensor_functions(type(world.sensors))
    if is_builtin_world(world):
        return begin_sample, finish_and_begin, finish_sample
    _, begin, finish = uncached_loop_functions()
    return begin, uncached(finish_and_begin, sample_finish=finish, sample_begin=begin), finish


def _entry(dispatcher: Any, args: tuple[Any, ...]) -> Any:
    """The compiled entry point of ``dispatcher`` for these argument types.

    Calling a numba dispatcher types every argument on each call, which for the kernels'
    nested structs costs about 12 µs; the entry point of the overload skips that (about
    2 µs for a whole sample).  ``args`` must have the types of every later call.
    """
    import numba
    from numba.core.typing.typeof import Purpose

    dispatcher(*args)  # compiled, or loaded from the cache, for these types
    if not hasattr(dispatcher, "overloads"):  # NUMBA_DISABLE_JIT=1: the plain function
        return dispatcher
    typeof: Any = numba.typeof
    sig = tuple(typeof(a, Purpose.argument) for a in args)
    overload = dispatcher.overloads.get(sig)
    return overload.entry_point if overload is not None else dispatcher


class Stepper:
    """A plant, a road and sensors, stepped one sample at a time.

    The arguments are :func:`~abslab.core.loop.simulate`'s, less the controller, and are
    checked against the same ranges; a scenario's stepper is
    :func:`abslab.workflows.scenarios.build_stepper`.

    ``reset(seed)`` starts a run and returns the first measurement; ``step(u)`` applies the
    command ``u`` over one control period (``control_period``: one sample unless it is set;
    fewer samples where the run ends inside it) and returns the status: ``None`` while the
    run goes on, else the :class:`~abslab.core.kinds.RunStatus` that ended it (``TERMINATED`` below
    ``sim.v_stop``, ``TRUNCATED`` at ``sim.t_max``, or a failure).  The scenario's controller
    is not used.

    After each step, :meth:`sample` reads the recorded signals of the last sample done
    (:data:`abslab.core.loop.PLANT_SIGNALS`, the measurement it was given included),
    :attr:`obs` holds the next sample's measurement (:data:`abslab.core.loop.SampleSlot`: the
    measurement first, then the road segment and the estimator's μ̂ and λ̂*; after the run's
    end, the last sample's) and :attr:`x` the plant state.  A plant with several wheel
    channels takes one command per wheel (a sequence); :attr:`obs` is then the first
    wheel's measurement and :attr:`measurements` every wheel's.
    """

    def __init__(self, plant: Plant, road: RoadProfile, *, sensors: SensorModel | None = None,
                 speed: float, slip0: float = 0.0, Ts: float = 5e-4, substeps: int = 4,
                 t_max: float = 5.0, v_stop: float = 0.5, seed: int = 0,
                 control_period: float | None = None) -> None:
        sim, init = run_settings(speed=speed, slip0=slip0, Ts=Ts, substeps=substeps,
                                 t_max=t_max, v_stop=v_stop, control_period=control_period)
        #: The initial speed [m/s] and slip of every run.
        self.initial = init
        #: The seed of a :meth:`reset` given none.
        self.default_seed = int(seed)
        self.plant = plant
        self.road_profile = road
        self.road_names = road.names
        self.sensor_model = sensors or SensorModel()
        n_max = sim.n_samples
        self.block = min(n_max, BLOCK)
        self._redraw = self.sensor_model.noisy and n_max > self.block
        self.timing = Timing(float(sim.Ts), int(sim.substeps), int(n_max), float(sim.v_stop), 0,
                             sim.control_every)
        road_k = road.kernel()
        check_stiffness(plant, road_k, sim.Ts, sim.v_stop, init.speed, sim.substeps)
        self._world = World(self.plant.kernel, road_k, self.timing,
                            self.sensor_model.kernel(estimator_nominal(self.plant)))
        self.command_range = (float(self.plant.command_range[0]),
                              float(self.plant.command_range[1]))
        self.n_wheels = self.plant.n_wheels
        self._columns = signal_columns(self.plant)
        self._sample = new_sample(self.n_wheels)
        #: Channels × :data:`abslab.core.loop.SampleSlot`: each wheel's next measurement.
        self.measurements = self._sample.meas
        self.obs = self.measurements[0]
        self.trace = new_trace(False, 1, 0, len(road.names), self.n_wheels,
                               len(self.plant.body_signals))
        self.k = 0
        self.status: RunStatus | None = None
        self.x = np.zeros(0)
        self._fast: tuple[Any, Any] | None = None
        self._finish: Any = finish_sample

    @property
    def Ts(self) -> float:
        """Sampling period [s]."""
        return self.timing.Ts

    @property
    def period(self) -> float:
        """The control period [s]: what one :meth:`step` spans (``Ts`` unless it is set)."""
        return self.timing.Ts * self.timing.every

    @property
    def t(self) -> float:
        """Time of the next sample [s]."""
        return self.k * self.timing.Ts

    @property
    def segment(self) -> int:
        """The road segment of the next sample (of the last one after the run's end)."""
        return int(self.measurements[0, SampleSlot.SEGMENT])

    def reset(self, seed: int | None = None) -> Array:
        """Start a run (the scenario's seed unless ``seed``); returns the first measurement."""
        run_seed = self.default_seed if seed is None else check_seed(seed)
        self.rng = np.random.default_rng(check_seed(run_seed))
        self.seed = run_seed
        self.buf = self.sensor_model.buffers(self.block, self.rng, self.n_wheels,
                                             self.plant.channel_loads())
        self.x = self.plant.settle(
            self.plant.initial_state(self.initial.speed, self.initial.slip), self._world.road)
        self.trace.acc[:] = 0.0
        self.trace.prev[:] = 0.0
        self.trace.prev[:, PrevSlot.COMMAND] = math.nan
        self._sample.drive[:] = 0.0  # the actuator's own state starts afresh
        self.trace.plant[:] = 0.0
        self.measurements[:] = 0.0
        self.k = 0
        self.status = None
        world = self._world
        if self._fast is None:  # resolved once, on scratch copies (the types are what count)
            x, sample = self.x.copy(), new_sample(self.n_wheels)
            trace = new_trace(False, 1, 0, len(self.road_names), self.n_wheels)
            buf = self.sensor_model.buffers(1, np.random.default_rng(0), self.n_wheels,
                                            self.plant.channel_loads())
            begin, both, self._finish = _kernels_for(world)
            self._fast = (_entry(begin, (world, buf, x, 0, sample)),
                          _entry(both, (world, buf, x, 0, sample, trace)))
        code = self._fast[0](world, self.buf, self.x, 0, self._sample)
        if code != RUNNING:
            self.status = RunStatus(code)
        obs: Array = self.obs[:len(OBSERVATION)]
        return obs

    def step(self, u: float | Sequence[float]) -> RunStatus | None:
        """Apply ``u`` over the control period; ``None`` while running, else how it ended.

        ``u``: the command, or one per wheel channel; held over the period's samples.
        """
        fast = self._fast
        if fast is None or self.status is not None:
            raise RuntimeError("no run started: call reset() first" if fast is None else
                               f"the run has ended ({self.status.name.lower()}): "  # type: ignore[union-attr]
                               "call reset()")
        sample = self._sample
        if self.n_wheels == 1:
            sample.u[0] = u
        else:
            sample.u[:] = u
        status = self._sample_step()
        for _ in range(self.timing.every - 1):
            if status is not None:
                break
            status = self._sample_step()
        return status

    def _sample_step(self) -> RunStatus | None:
        """One sample with the held command ``sample.u``."""
        fast = self._fast
        assert fast is not None
        k = self.k
        world, sample = self._world, self._sample
        if self._redraw and (k + 1) % self.block == 0:  # the next sample starts a noise block
            code = self._finish(world, self.x, k, sample, self.trace)
            if code == RUNNING:
                self.sensor_model.draw_noise(self.buf, self.rng)
                code = fast[0](world, self.buf, self.x, k + 1, sample)
        else:
            code = fast[1](world, self.buf, self.x, k, sample, self.trace)
        # the sample was done unless its command was refused (the codes that end a run in
        # finish_sample and in begin_sample are disjoint; a failed check keeps its sample)
        if code == RUNNING:
            self.k = k + 1
            return None
        if code != _BAD_COMMAND:
            self.k = k + 1
        self.status = RunStatus(code)
        return self.status

    def sample(self) -> Mapping[str, float]:
        """The signals recorded for the sample just done (``y`` named per plant).

        The same values ``simulate`` records for that sample (its measurement and reference
        included).
        """
        row = self.trace.plant[0]
        return {n: float(row[i]) for n, i in self._columns.items()}

    def metrics(self) -> dict[str, Any]:
        """The accumulated per-segment metrics so far (as ``Result.accumulated``)."""
        return accumulated_metrics(self.trace.acc, self.plant.wheel_names)

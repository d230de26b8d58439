"""The vectorised Gymnasium environment: N braking episodes stepped in one compiled call.

``gymnasium.make_vec("abslab/QuarterCarBraking-v0", num_envs=64,
vectorization_mode="vector_entry_point")`` (or any of :data:`abslab.interop.gym.ENVIRONMENTS`,
with the same ``scenario``, ``reward`` and ``dtype`` options) makes a
:class:`BrakingVectorEnv`: ``num_envs`` episodes of one scenario, whose states lie side by side
in arrays, and one :meth:`~BrakingVectorEnv.step` is one compiled call that applies each
episode's action over its sample (its control period), begins its next sample, and computes
its reward, for all of them at once.  Python is paid once per step of the N, not once per
episode.

**The same episodes as N single environments, bit for bit.**  Sub-environment ``i`` is
:class:`~abslab.interop.gym.BrakingEnv` seeded as ``gymnasium.vector.SyncVectorEnv`` seeds
its ``i``-th environment (``reset(seed=s)``: ``s + i``; a list: one seed each; ``None``:
fresh entropy), made by ``gymnasium.make`` (its ``TimeLimit`` at ``max_episode_steps``
included): its observations, rewards, terminations and truncations equal theirs to the bit
(tests/test_gym_vector.py).  Each sub-environment is reset by the single environment's own
code (:meth:`abslab.core.stepping.Stepper.reset`, its seeding and the plant's settling), and
stepped by the same compiled halves of a sample as :func:`~abslab.core.loop.simulate`.

**Autoreset** (``autoreset_mode``, Gymnasium's :class:`~gymnasium.vector.AutoresetMode`):

- ``NEXT_STEP`` (the default, as ``SyncVectorEnv``'s): the step after an episode ended
  resets that sub-environment and returns its first observation, with reward 0 and neither
  flag; its action is ignored;
- ``SAME_STEP``: the step that ends an episode resets it at once and returns the new first
  observation; the last one is in ``info["final_obs"]`` and its info in
  ``info["final_info"]``;
- ``DISABLED``: an ended sub-environment is reset by ``reset(options={"reset_mask": m})``;
  stepping it before is refused.

**Threads**: ``threads`` (default: one per 128 sub-environments, at most one per core) splits
the sub-environments between threads, each running the compiled step, which holds no GIL, on
its share; the results are the same to the bit.

**Infos** follow the vector API (each key with its ``_key`` mask): ``t`` [s] of every
sub-environment, ``command`` (the plant commands, an array of N, or N × wheels on the car),
``status`` and ``reason`` where an episode ended, ``seed`` where one was reset.

A reward given as a callable of the sample is called from Python for each sub-environment
(its signals are read as :meth:`~abslab.core.stepping.Stepper.sample` does); the built-in
rewards are computed in the compiled step.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from abslab.core._jit import jit_inline, kernel, uncached
from abslab.core.kinds import RunStatus
from abslab.core.loop import (
    RUNNING,
    Sample,
    Trace,
    World,
    begin_sample,
    finish_sample,
    is_builtin_world,
    new_sample,
    new_trace,
)
from abslab.core.plants.core import StateSlot
from abslab.core.result import short_repr
from abslab.core.sensors import SensorBuffers
from abslab.core.stepping import _kernels_for, finish_and_begin
from abslab.errors import ConfigError
from abslab.interop.gym import LOCK_PENALTY, LOCK_SLIP, REWARDS, BrakingEnv, RewardFn
from abslab.workflows.config import Scenario
from abslab.workflows.scenarios import build_stepper

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: The most sub-environments one vector environment holds.
MAX_ENVS = 65_536
#: ``threads=None``: one thread per this many sub-environments, at most one per core (on 2
#: cores, 2 threads took 0.75× one's time per step at 256 and 1.2× at 64: docs/gym.md).
THREAD_ENVS = 128
#: The most threads the step runs in.
MAX_THREADS = 256
#: ``VecStep.kind`` of each built-in reward; a callable is :data:`_CALLABLE`.
_REWARD_KIND = {name: i for i, name in enumerate(REWARDS)}
_STOPPING, _SLIP_ERROR, _DISTANCE = (_REWARD_KIND[n] for n in ("stopping", "slip_error",
                                                                "distance"))
_CALLABLE = len(REWARDS)
#: ``VecState.code`` of a sub-environment paused inside its step for the next noise block.
_PAUSED = -2
_BAD_COMMAND = int(RunStatus.BAD_COMMAND)
_TRUNCATED = int(RunStatus.TRUNCATED)
_DIST = int(StateSlot.DISTANCE)


class VecState(NamedTuple):
    """The sub-environments' states, side by side (the first axis: the sub-environment).

    Attributes
    ----------
    x
        Plant states.
    k
        Samples done.
    left
        Samples left of the step's control period.
    code
        After a step: ``RUNNING``, the :class:`RunStatus` value that ended the episode, or
        :data:`_PAUSED` (waiting inside its step for the next block of sensor noise).
    resume
        Begin the next sample first (the noise block it needs has just been drawn).
    active
        Whether the sub-environment is stepped by this call.
    buf, sample, trace
        Each sub-environment's sensor buffers, sample state and (metrics-only) trace, as
        the single environment's :class:`~abslab.core.stepping.Stepper` holds them.
    """

    x: Array
    k: IntArray
    left: IntArray
    code: IntArray
    resume: BoolArray
    active: BoolArray
    buf: SensorBuffers
    sample: Sample
    trace: Trace


class VecStep(NamedTuple):
    """A step's actions and what its reward needs (see :mod:`abslab.interop.gym`)."""

    every: int  # the control period [samples]: one step
    lo: float  # the command range's lower end
    half: float  # half its width
    kind: int  # the reward (_REWARD_KIND, or _CALLABLE: computed in Python)
    unit: float  # the stopping reward's unit: one sample at v0 [m]
    phi_per_v2: float  # its potential's factor
    slip: IntArray  # the trace columns of each wheel's true slip
    slip_ref: IntArray  # and of its reference
    v_car: int  # the trace column of the car's speed
    block: int  # the noise block [samples]
    redraw: bool  # whether noise blocks are drawn during a run
    dist: Array  # each sub-environment's distance at its last step [m]
    phi: Array  # and its potential
    elapsed: IntArray  # each one's steps in its episode
    max_steps: int  # gymnasium.make's TimeLimit (0: none)
    ts: float  # the sample [s]
    obs: Array  # out: each one's observation (float64; 4 per wheel)
    reward: Array  # out: each one's reward (0 where it was not stepped)
    terminated: BoolArray  # out
    truncated: BoolArray  # out
    t: Array  # out: each one's time [s]


def _vector_step(world: World, vs: VecState, step: VecStep, actions: Array, lo: int,
                 hi: int) -> int:
    """One step of every active sub-environment (:class:`VecState`), with its reward.

    Each one's step is :meth:`Stepper.step <abslab.core.stepping.Stepper.step>`'s: the
    command held over the control period's samples (fewer where the episode ends), each
    sample finished and the next begun; a sub-environment that reaches the end of its noise
    block pauses (``code`` = :data:`_PAUSED`) after finishing the sample, and goes on when
    called again with the block drawn.  Only the sub-environments ``lo`` to ``hi - 1``: the
    ranges of several threads are disjoint (the function holds no GIL, and every write is
    to its sub-environments' rows).  Writes every sub-environment's outputs into
    ``step`` (the ones not stepped: their observation, no reward, neither flag) and returns
    how many need Python: ended, cut by the step limit or paused.

    The halves of a sample are called as their kernels here, not inlined as in the run's
    loop: inlined into this loop over sub-environments, with the sample's struct built in
    it from views, their writes into that struct were lost (numba 0.68; found by the
    equality test with single environments).
    """
    n_ch = vs.sample.u.shape[1]
    attention = 0
    for env in range(lo, hi):
        if not vs.active[env]:
            _outputs(vs, step, env, n_ch)
            step.reward[env] = 0.0
            step.terminated[env] = step.truncated[env] = False
            continue
        xi = vs.x[env]
        smp = Sample(vs.sample.meas[env], vs.sample.u[env], vs.sample.ua[env],
                     vs.sample.drive[env], vs.sample.forces[env])
        trc = Trace(False, vs.trace.plant[env], vs.trace.ctrl[env], vs.trace.acc[env],
                    vs.trace.prev[env])
        bf = SensorBuffers(vs.buf.state[env], vs.buf.ring[env], vs.buf.noise[env],
                           vs.buf.est[env])
        if not vs.resume[env]:  # a new step: its commands, as BrakingEnv.command makes them
            vs.left[env] = step.every
            for ch in range(n_ch):
                act = actions[env, ch]
                if not -1.0 <= act <= 1.0:
                    act = 1.0 if act > 1.0 else (-1.0 if act < -1.0 else act)
                vs.sample.u[env, ch] = step.lo + (act + 1.0) * step.half
        status = RUNNING
        while vs.left[env] > 0:
            kk = vs.k[env]
            if vs.resume[env]:
                vs.resume[env] = False
                status = begin_sample(world, bf, xi, kk + 1, smp)
            elif step.redraw and (kk + 1) % step.block == 0:  # the next sample starts a block
                status = finish_sample(world, xi, kk, smp, trc)
                if status == RUNNING:
                    vs.resume[env] = True  # of noise: drawn from Python, then begun
                    break
            else:
                status = finish_and_begin(world, bf, xi, kk, smp, trc)
            vs.left[env] -= 1
            if status == RUNNING:
                vs.k[env] = kk + 1
                continue
            if status != _BAD_COMMAND:  # a refused command did no sample
                vs.k[env] = kk + 1
            vs.left[env] = 0
            break
        if vs.resume[env]:
            vs.code[env] = _PAUSED
            attention += 1
            continue
        vs.code[env] = status
        _outputs(vs, step, env, n_ch)
        step.elapsed[env] += 1
        step.truncated[env] = status == _TRUNCATED or (
            step.max_steps > 0 and step.elapsed[env] >= step.max_steps)
        step.terminated[env] = status != RUNNING and status != _TRUNCATED
        if status != RUNNING or step.truncated[env]:
            attention += 1
        trow = trc.plant[0]
        if status == _BAD_COMMAND or step.kind == _CALLABLE:
            step.reward[env] = 0.0
        elif step.kind == _STOPPING:
            dist = xi[_DIST]
            if n_ch == 1:
                lock = 1.0 if trow[step.slip[0]] >= LOCK_SLIP else 0.0
            else:
                n_locked = 0
                for ch in range(n_ch):
                    if trow[step.slip[ch]] >= LOCK_SLIP:
                        n_locked += 1
                lock = n_locked / n_ch
            speed = trow[step.v_car]
            pot = -speed * speed * step.phi_per_v2
            step.reward[env] = ((step.dist[env] - dist) / step.unit + (pot - step.phi[env])
                                - LOCK_PENALTY * lock)
            step.dist[env], step.phi[env] = dist, pot
        elif step.kind == _SLIP_ERROR:
            if n_ch == 1:
                step.reward[env] = -abs(trow[step.slip_ref[0]] - trow[step.slip[0]])
            else:
                err = 0.0
                for ch in range(n_ch):
                    err += abs(trow[step.slip_ref[ch]] - trow[step.slip[ch]])
                step.reward[env] = -err / n_ch
        else:  # distance
            dist = xi[_DIST]
            step.reward[env] = -(dist - step.dist[env])
            step.dist[env] = dist
    return attention


@jit_inline
def _outputs(vs: VecState, step: VecStep, env: int, n_ch: int) -> None:
    """Sub-environment ``env``'s observation (its next measurement) and time into ``step``."""
    for ch in range(n_ch):
        for j in range(4):
            step.obs[env, 4 * ch + j] = vs.sample.meas[env, ch, j]
    step.t[env] = vs.k[env] * step.ts


#: The compiled step, cached on disk, for abslab's own plants and sensors.
vector_step = kernel(_vector_step)


def _uncached_vector_step(world: World) -> Any:
    """:func:`vector_step` compiled afresh, for a plant or sensor defined outside abslab."""
    begin, both, finish = _kernels_for(world)
    return uncached(vector_step, begin_sample=begin, finish_and_begin=both,
                    finish_sample=finish)


def _stacked(n: int, like: Any) -> Any:
    """A struct of zeroed arrays of ``n`` times each array of the struct ``like``."""
    return type(like)(*(np.zeros((n, *a.shape), dtype=a.dtype) if isinstance(a, np.ndarray)
                        else a for a in like))


class BrakingVectorEnv(VectorEnv[Array, Array, Array]):
    """``num_envs`` episodes of one scenario, stepped together (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": [],  # noqa: RUF012
                                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1,
                 scenario: str | Path | dict[str, Any] | Scenario = "paper",
                 reward: str | RewardFn = "stopping", dtype: str = "float64",
                 max_episode_steps: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 threads: int | None = None) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or not (
                1 <= num_envs <= MAX_ENVS):
            raise ConfigError(f"num_envs = {num_envs!r}: must be an integer in [1, {MAX_ENVS}]")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ConfigError(f"autoreset_mode = {autoreset_mode!r}: must be one of "
                              f"{', '.join(m.value for m in AutoresetMode)}") from None
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or not
                                              isinstance(max_episode_steps, int | np.integer)
                                              or max_episode_steps < 1):
            raise ConfigError(f"max_episode_steps = {max_episode_steps!r}: must be an integer "
                              ">= 1 (or None: the scenario's own end)")
        self.num_envs = n = int(num_envs)
        if threads is None:  # a thread per THREAD_ENVS sub-environments, at most one a core
            threads = max(1, min(os.cpu_count() or 1, n // THREAD_ENVS))
        elif isinstance(threads, bool) or not isinstance(threads, int | np.integer) or not (
                1 <= threads <= min(n, MAX_THREADS)):
            raise ConfigError(f"threads = {threads!r}: must be an integer in [1, "
                              f"{min(n, MAX_THREADS)}] (at most num_envs), or None")
        #: Threads the compiled step runs in (each on its share of the sub-environments).
        self.threads = int(threads)
        bounds = np.linspace(0, n, self.threads + 1).astype(int)
        self._chunks = [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self._pool: Any = None
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        #: The single environment the sub-environments are copies of: its spaces, its action
        #: scaling and its reward (it is never stepped).
        self.template = BrakingEnv(scenario, reward=reward, dtype=dtype)
        self.scenario = self.template.scenario
        self.dtype = self.template.dtype
        self.n_wheels = self.template.n_wheels
        self.observation_names = self.template.observation_names
        self.single_observation_space = self.template.observation_space
        self.single_action_space = self.template.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.reward_kind = reward
        self.steppers = [build_stepper(self.scenario) for _ in range(n)]
        first = self.steppers[0]
        self._world = first._world
        self._state = VecState(
            np.zeros((n, first.plant.initial_state(self.scenario.initial.speed,
                                                   self.scenario.initial.slip).size)),
            np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.bool_),
            np.zeros(n, dtype=np.bool_),
            _stacked(n, first.sensor_model.buffers(first.block, np.random.default_rng(0),
                                                   first.n_wheels, first.plant.channel_loads())),
            _stacked(n, new_sample(first.n_wheels)),
            _stacked(n, new_trace(False, 1, 0, len(first.road_names), first.n_wheels,
                                  len(first.plant.body_signals))))
        tp = self.template
        self._step = VecStep(
            self.scenario.sim.control_every, float(tp._lo), float(tp._half),
            _REWARD_KIND.get(reward, _CALLABLE) if isinstance(reward, str) else _CALLABLE,
            float(tp._unit), float(tp._phi_per_v2),
            np.asarray(tp._slip, dtype=np.int64), np.asarray(tp._slip_ref, dtype=np.int64),
            int(tp._v_car), int(first.block), bool(first._redraw),
            np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64),
            self.max_episode_steps or 0, float(first.timing.Ts),
            np.zeros((n, 4 * self.n_wheels)), np.zeros(n), np.zeros(n, dtype=np.bool_),
            np.zeros(n, dtype=np.bool_), np.zeros(n))
        self._kernel: Any = None
        self._np_randoms: list[np.random.Generator | None] = [None] * n
        #: Sub-environments whose episode has ended (none started before reset()).
        self._ended = np.ones(n, dtype=np.bool_)
        self._any_ended = True
        self._all_active = False  # whether VecState.active is all True
        self._started = False
        self._all = np.ones(n, dtype=np.bool_)

    # -- resetting ----------------------------------------------------------------------

    def _reset_one(self, i: int, seed: int | None) -> dict[str, Any]:
        """Reset sub-environment ``i`` as ``BrakingEnv.reset(seed=seed)``; its info."""
        if seed is not None or self._np_randoms[i] is None:
            self._np_randoms[i], _ = seeding.np_random(seed)
        rng = self._np_randoms[i]
        assert rng is not None
        run_seed = seed if seed is not None else int(rng.integers(0, 2**31 - 1))
        st = self.steppers[i]
        st.reset(run_seed)
        vs = self._state
        vs.x[i] = st.x
        vs.k[i], vs.left[i], vs.resume[i] = 0, 0, False
        vs.code[i] = RUNNING if st.status is None else int(st.status)
        for stacked, own in ((vs.buf, st.buf), (vs.sample, st._sample), (vs.trace, st.trace)):
            for a, b in zip(stacked, own, strict=True):
                if isinstance(a, np.ndarray):
                    a[i] = b
        step = self._step
        step.dist[i] = float(st.x[StateSlot.DISTANCE])
        step.phi[i] = self.template._potential(float(self.scenario.initial.speed))
        step.elapsed[i] = 0
        self._ended[i] = False
        return {"seed": run_seed, "t": 0.0}

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[Array, dict[str, Any]]:
        """Reset every sub-environment (or those of ``options["reset_mask"]``).

        ``seed``: ``None`` (fresh entropy), an integer ``s`` (sub-environment ``i`` gets
        ``s + i``) or one seed per sub-environment, as ``SyncVectorEnv``.
        """
        n = self.num_envs
        if seed is None:
            seeds: list[Any] = [None] * n
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, Sequence) and not isinstance(seed, str):
            seeds = list(seed)
            if len(seeds) != n:
                raise ConfigError(f"seed: {len(seeds)} seeds for num_envs = {n}")
        else:
            raise ConfigError(f"seed = {seed!r}: must be None, an integer >= 0 or a list of "
                              f"{n}")
        for s in seeds:
            if s is not None and (isinstance(s, bool) or not isinstance(s, int | np.integer)
                                  or s < 0):
                raise ConfigError(f"seed = {s!r}: must be an integer >= 0 (or None)")
        options = dict(options or {})
        mask = self._all
        if "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_
                    and mask.shape == (n,) and mask.any()):
                raise ConfigError(f"options['reset_mask'] = {short_repr(mask)}: must be a "
                                  f"boolean array of shape ({n},) with at least one True")
        if options:
            raise ConfigError(f"options = {options!r}: this environment takes none but "
                              "reset_mask (choose the scenario when making it)")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            s = seeds[i]
            infos = self._add_info(infos, self._reset_one(int(i), None if s is None
                                                          else int(s)), int(i))
        self._any_ended = bool(self._ended.any())
        self._started = True
        obs: Array = self._state.sample.meas[:, :, :4].reshape(n, -1).astype(self.dtype)
        return obs, infos

    # -- stepping -----------------------------------------------------------------------

    def _actions(self, actions: Any) -> Array:
        n, w = self.num_envs, self.n_wheels
        arr = actions
        want = f"must be {n} × {w} real numbers in [-1, 1], shape ({n}, {w})"
        if not (type(arr) is np.ndarray and arr.dtype.kind == "f"):
            if isinstance(arr, bool | np.bool_ | str | bytes) or arr is None:
                raise ConfigError(f"actions = {short_repr(arr)}: {want}")
            try:
                arr = np.asarray(arr)
            except (TypeError, ValueError):
                raise ConfigError(f"actions = {short_repr(actions)}: {want}") from None
            if arr.dtype.kind not in "iuf":
                raise ConfigError(f"actions = {short_repr(actions)}: {want}")
        if arr.shape != (n, w) and not (w == 1 and arr.shape == (n,)):
            raise ConfigError(f"actions: shape {arr.shape}, {want}"
                              + (f" or ({n},)" if w == 1 else ""))
        out: Array = np.ascontiguousarray(arr.reshape(n, w), dtype=np.float64)
        return out

    def _compiled(self) -> Any:
        if self._kernel is None:
            from abslab.core.stepping import _entry

            f = (vector_step if is_builtin_world(self._world)
                 else _uncached_vector_step(self._world))
            vs = self._state
            idle = vs._replace(active=np.zeros_like(vs.active))  # compiled on: does nothing
            st = self._step
            scratch = st._replace(obs=st.obs.copy(), reward=st.reward.copy(),
                                  terminated=st.terminated.copy(),
                                  truncated=st.truncated.copy(), t=st.t.copy())
            self._kernel = _entry(f, (self._world, idle, scratch,
                                      np.zeros((self.num_envs, self.n_wheels)), 0,
                                      self.num_envs))
        return self._kernel

    def step(self, actions: Any) -> tuple[Array, Array, Any, Any, dict[str, Any]]:
        """Step every sub-environment once (see the module docstring for the autoreset)."""
        if not self._started:
            raise RuntimeError("no episodes started: call reset() first")
        acts = self._actions(actions)
        vs, st = self._state, self._step
        mode = self.autoreset_mode
        infos: dict[str, Any] = {}
        reset_now = None
        if self._any_ended:  # episodes that ended at the last step
            if mode is AutoresetMode.DISABLED:
                raise RuntimeError(
                    f"sub-environments {np.flatnonzero(self._ended).tolist()} have ended: "
                    "reset them first (reset(options={'reset_mask': mask}))")
            reset_now = np.flatnonzero(self._ended)  # NEXT_STEP: reset, action ignored
            for i in reset_now:
                infos = self._add_info(infos, self._reset_one(int(i), None), int(i))
            vs.active[:] = True
            vs.active[reset_now] = False
            self._any_ended = False
            self._all_active = False
        elif not self._all_active:
            vs.active[:] = True
            self._all_active = True
        step = self._compiled()
        attention = self._run(step, acts)
        if attention:
            attention = self._paused(step, acts)
        obs: Array = st.obs.astype(self.dtype)
        rewards, terminated, truncated = st.reward.copy(), st.terminated.copy(), \
            st.truncated.copy()
        if not isinstance(self.reward_kind, str):
            for i in np.flatnonzero(vs.active & (vs.code != _BAD_COMMAND)):
                rewards[i] = self._callable_reward(int(i))
        if reset_now is None:
            infos["t"], infos["_t"] = st.t.copy(), self._all.copy()
        else:
            infos["t"] = st.t.copy()
            infos["_t"] |= vs.active
        cmd = vs.sample.u[:, 0].copy() if self.n_wheels == 1 else vs.sample.u.copy()
        infos["command"], infos["_command"] = cmd, vs.active.copy()
        if attention:
            for i in np.flatnonzero(terminated | truncated):
                code = int(vs.code[i])
                if code == RUNNING:  # cut by the step limit (TimeLimit's): no status
                    continue
                status = RunStatus(code)
                info: dict[str, Any] = {"status": status.name.lower()}
                if status.outcome == "failed":
                    info["reason"] = status.message
                infos = self._add_info(infos, info, int(i))
            ended = terminated | truncated
            self._ended |= ended
            self._any_ended = bool(self._ended.any())
            if mode is AutoresetMode.SAME_STEP:
                for i in np.flatnonzero(ended):
                    final = {key: value[i] for key, value in infos.items()
                             if not key.startswith("_") and infos[f"_{key}"][i]}
                    infos = self._add_info(infos, {"final_obs": obs[i].copy(),
                                                   "final_info": final}, int(i))
                    infos = self._add_info(infos, self._reset_one(int(i), None), int(i))
                    obs[i] = vs.sample.meas[i, :, :4].reshape(-1).astype(self.dtype)
                self._any_ended = bool(self._ended.any())
        return obs, rewards, terminated, truncated, infos

    def _run(self, step: Any, acts: Array) -> int:
        """The compiled step over every sub-environment, in :attr:`threads` threads."""
        vs, st, chunks = self._state, self._step, self._chunks
        if len(chunks) == 1:
            return int(step(self._world, vs, st, acts, 0, self.num_envs))
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(len(chunks) - 1,
                                            thread_name_prefix="abslab-vector-env")
        later = [self._pool.submit(step, self._world, vs, st, acts, lo, hi)
                 for lo, hi in chunks[1:]]
        attention = int(step(self._world, vs, st, acts, *chunks[0]))
        return attention + sum(int(f.result()) for f in later)

    def _paused(self, step: Any, acts: Array) -> int:
        """Draw the next noise block of each paused sub-environment and finish its step."""
        vs = self._state
        attention = 1
        while (vs.code == _PAUSED).any():
            paused = vs.code == _PAUSED
            for i in np.flatnonzero(paused):
                s = self.steppers[i]
                s.sensor_model.draw_noise(SensorBuffers(*(a[i] for a in vs.buf)), s.rng)
            # the others keep this step's outputs: step only the paused ones
            keep = [np.copy(a) for a in self._step[-5:]]
            was = vs.active.copy()
            vs.active[:] = paused
            attention = step(self._world, vs, self._step, acts, 0, self.num_envs)
            for a, kept in zip(self._step[-5:], keep, strict=True):
                a[~paused] = kept[~paused]
            vs.active[:] = was
        st = self._step
        return int((st.terminated | st.truncated).any()) or attention

    def _callable_reward(self, i: int) -> float:
        row = self._state.trace.plant[i, 0]
        cols = self.steppers[i]._columns
        sample = {name: float(row[j]) for name, j in cols.items()}
        value = self.reward_kind(sample)  # type: ignore[operator]
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"reward = {short_repr(self.reward_kind)}: returned "
                              f"{short_repr(value)}, not a real number") from None

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the step's threads, if any."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

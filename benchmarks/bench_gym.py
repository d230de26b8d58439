"""The cost of one Gymnasium step of abslab's environments above Gymnasium's own overhead.

    pip install -e ".[gym]" && python benchmarks/bench_gym.py [--steps 20000] [--repeats 5]

Three loops over the same number of steps, interleaved and repeated (the best of each kept,
since this machine is shared and noisy):

- ``abslab``: ``gymnasium.make("abslab/RigBraking-v0")`` (Gymnasium's default wrappers:
  the passive checker and the order enforcer), a constant action, reset when an episode ends;
- ``null``: a trivial environment with the same spaces and the same wrappers, whose step
  returns a stored observation: Gymnasium's own overhead plus the least a Python env costs;
- ``stepper``: ``abslab.core.stepping.Stepper.step`` alone (the compiled sample, no Gymnasium).

Target (issue 12): abslab − null ≤ 5 µs per step.

Then the vectorised environment (issue 37) on ``abslab/QuarterCarBraking-v0``, environment
steps per second, the best of the repeats, interleaved:

- ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` (abslab's
  :class:`~abslab.interop.gym_vector.BrakingVectorEnv`, one compiled call per step of all N)
  against ``vectorization_mode="sync"`` (``SyncVectorEnv`` over N single environments) at
  N = 64 (target ≥ 20×), and at N = 1 against one single environment (target: within 1.2×).

Writes benchmarks/results/gym_<date>.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import abslab.interop.gym  # noqa: F401  (registers the environments)
from abslab.core.stepping import Stepper
from abslab.workflows.scenarios import build_stepper, get_scenario

HERE = Path(__file__).resolve().parent


class NullEnv(gym.Env[Any, Any]):
    """The same spaces as abslab's, nothing behind them."""

    def __init__(self) -> None:
        inf = np.inf
        self.observation_space = spaces.Box(np.array([-inf, -inf, 0.0, 0.0]),
                                            np.array([inf, inf, 1.0, 1.0]), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
        self._obs = np.zeros(4)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Nothing to reset."""
        super().reset(seed=seed)
        return self._obs.copy(), {}

    def step(self, action: Any) -> Any:
        """The stored observation, and the same info keys as abslab's."""
        return self._obs.copy(), 0.0, False, False, {"t": 0.0, "command": 0.0}


gym.register(id="bench/Null-v0", entry_point=NullEnv)


def loop(env: Any, steps: int) -> float:
    action = np.array([-0.8], dtype=np.float64)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    return (time.perf_counter() - t0) / steps


def stepper_loop(st: Stepper, steps: int) -> float:
    st.reset(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        if st.step(5.0) is not None:
            st.reset(0)
    return (time.perf_counter() - t0) / steps


VECTOR_ENV = "abslab/QuarterCarBraking-v0"


def vector_loop(env: Any, steps: int) -> float:
    """Seconds per environment step of a vector environment under a constant action."""
    action = np.full((env.num_envs, 1), 0.2)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return (time.perf_counter() - t0) / (steps * env.num_envs)


def bench_vector(steps: int, repeats: int) -> dict[str, Any]:
    """The vectorised environment against SyncVectorEnv (N = 64) and a single env (N = 1)."""
    envs = {f"{mode}_{n}": gym.make_vec(VECTOR_ENV, num_envs=n, vectorization_mode=mode)
            for n in (1, 64) for mode in ("vector_entry_point", "sync")}
    single = gym.make(VECTOR_ENV)
    for env in envs.values():
        env.reset(seed=0)
        vector_loop(env, 200)  # warm: compiled or loaded, caches settled
    loop(single, 2000)
    best = dict.fromkeys([*envs, "single"], np.inf)
    for _ in range(repeats):
        for name, env in envs.items():
            n = env.num_envs
            best[name] = min(best[name], vector_loop(env, max(steps // n, 200)))
        best["single"] = min(best["single"], loop(single, steps))
    rate = {k: 1.0 / v for k, v in best.items()}
    return {
        "env": VECTOR_ENV, "env_steps_per_s": {k: round(v) for k, v in rate.items()},
        "vector_over_sync_64": rate["vector_entry_point_64"] / rate["sync_64"],
        "target_over_sync_64": 20.0,
        "vector_1_over_single_time": best["vector_entry_point_1"] / best["single"],
        "target_1_over_single_time": 1.2,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    envs = {"abslab": gym.make("abslab/RigBraking-v0"), "null": gym.make("bench/Null-v0")}
    st = build_stepper(get_scenario("paper"))
    for env in envs.values():
        loop(env, 2000)  # warm: compile or load the core, settle the caches
    stepper_loop(st, 2000)
    best: dict[str, float] = {"abslab": np.inf, "null": np.inf, "stepper": np.inf}
    for _ in range(args.repeats):
        for name, env in envs.items():
            best[name] = min(best[name], loop(env, args.steps))
        best["stepper"] = min(best["stepper"], stepper_loop(st, args.steps))
    us = {k: v * 1e6 for k, v in best.items()}
    above = us["abslab"] - us["null"]
    result = {
        "date": datetime.now(UTC).date().isoformat(),
        "time_utc": datetime.now(UTC).strftime("%H:%M"),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "python": platform.python_version(), "gymnasium": gym.__version__,
        "steps": args.steps, "repeats": args.repeats,
        "us_per_step": {k: round(v, 3) for k, v in us.items()},
        "abslab_above_gymnasium_us": round(above, 3), "target_us": 5.0,
        "met": above <= 5.0,
        "vector": bench_vector(args.steps, args.repeats),
    }
    print(json.dumps(result, indent=2))
    out = HERE / "results" / f"gym_{result['date']}.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

"""The cost of one Gymnasium step of abslab's environments above Gymnasium's own overhead.

    pip install -e ".[gym]" && python benchmarks/bench_gym.py [--steps 20000] [--repeats 5]

Three loops over the same number of steps, interleaved and repeated (the best of each kept,
since this machine is shared and noisy):

- ``abslab``: ``gymnasium.make("abslab/RigBraking-v0")`` (Gymnasium's default wrappers:
  the passive checker and the order enforcer), a constant action, reset when an episode ends;
- ``null``: a trivial environment with the same spaces and the same wrappers, whose step
  returns a stored observation: Gymnasium's own overhead plus the least a Python env costs;
- ``stepper``: ``abslab.core.stepping.Stepper.step`` alone (the compiled sample, no Gymnasium).

Target (issue 12): abslab − null ≤ 5 µs per step.  Writes benchmarks/results/gym_<date>.json.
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
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "python": platform.python_version(), "gymnasium": gym.__version__,
        "steps": args.steps, "repeats": args.repeats,
        "us_per_step": {k: round(v, 3) for k, v in us.items()},
        "abslab_above_gymnasium_us": round(above, 3), "target_us": 5.0,
        "met": above <= 5.0,
    }
    print(json.dumps(result, indent=2))
    out = HERE / "results" / f"gym_{result['date']}.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

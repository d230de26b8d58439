"""Stable-Baselines3 PPO on abslab's rig environment: does it learn to stop (not run in CI).

    pip install -e ".[gym]" stable-baselines3 && python examples/sb3_ppo_smoke.py [--steps N]

Trains PPO (normalised observations, the default ``stopping`` reward, float32 spaces) on
``abslab/RigBraking-v0`` and prints, for the trained policy, a random policy, not braking
and full braking, the return, the stopping distance and the time a wheel was locked, over
the same seeds.  docs/gym.md reports a run.  Before issue 21's reward, PPO with normalised
observations learnt not to brake at all.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import abslab.interop.gym


def episode(env: Any, act: Callable[[Any], Any], seed: int) -> tuple[float, float, float]:
    """One episode under ``act``: its return, distance [m] and time with the wheel locked [s]."""
    obs, _ = env.reset(seed=seed)
    base = env.unwrapped
    total, locked = 0.0, 0
    while True:
        obs, r, term, trunc, _ = env.step(act(obs))
        total += float(r)
        row = base.stepper.trace.plant[0]
        locked += float(row[base._slip[0]]) >= abslab.interop.gym.LOCK_SLIP
        if term or trunc:
            return total, float(base.stepper.x[3]), locked * base.stepper.timing.Ts


def main() -> None:
    """Train, then set the policy beside three reference policies."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--seeds", type=int, default=5, help="evaluation episodes per policy")
    ap.add_argument("--env", default="abslab/RigBraking-v0", help="the environment's id")
    ap.add_argument("--json", help="also write the figures, the seeds and the versions here")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)  # one thread: the same run gives the same policy

    def make() -> Any:
        return gym.make(args.env, dtype="float32")

    venv = VecNormalize(DummyVecEnv([make]), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", venv, n_steps=2048, batch_size=256, gamma=0.999, seed=0,
                verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    wall = time.perf_counter() - t0
    venv.training = False
    env = make()
    rng = np.random.default_rng(0)

    def ppo(obs: Any) -> Any:
        return model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)[0][0]

    policies: dict[str, Callable[[Any], Any]] = {
        "PPO": ppo,
        "random": lambda o: rng.uniform(-1, 1, 1).astype(np.float32),
        "no brake": lambda o: np.array([-1.0], np.float32),
        "full brake": lambda o: np.array([1.0], np.float32),
    }
    print(f"PPO trained for {args.steps:,} steps in {wall:.0f} s; {args.seeds} episodes each:")
    table: dict[str, dict[str, float]] = {}
    for name, act in policies.items():
        res = np.array([episode(env, act, s) for s in range(args.seeds)])
        table[name] = {"return": float(res[:, 0].mean()), "distance_m": float(res[:, 1].mean()),
                       "locked_s": float(res[:, 2].mean())}
        print(f"{name:>10}: return {res[:, 0].mean():10.1f}   distance {res[:, 1].mean():6.2f} m"
              f"   locked {res[:, 2].mean():5.2f} s")
    if args.json:
        import json
        from importlib.metadata import version

        record = {"env": args.env, "steps": args.steps, "train_seed": 0,
                  "eval_seeds": list(range(args.seeds)), "wall_s": wall,
                  "versions": {p: version(p) for p in ("abslab", "gymnasium",
                                                       "stable-baselines3", "torch", "numpy")},
                  "policies": table}
        with open(args.json, "w") as f:
            json.dump(record, f, indent=2)


if __name__ == "__main__":
    main()

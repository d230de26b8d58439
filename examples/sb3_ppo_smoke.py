"""A Stable-Baselines3 PPO smoke run on abslab's rig environment (not run in CI: torch).

    pip install -e ".[gym]" stable-baselines3 && python examples/sb3_ppo_smoke.py [--steps N]

Trains PPO for a few thousand steps on ``abslab/RigBraking-v0`` and prints the trained
policy's return next to a random policy's, to show the environment works with SB3.  A few
thousand steps teach it little; it is a smoke test, not a result.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import abslab.interop.gym  # noqa: F401


def episode_return(env: gym.Env, act, seed: int) -> float:  # type: ignore[type-arg]
    """The return of one episode under ``act``."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        obs, r, term, trunc, _ = env.step(act(obs))
        total += float(r)
        if term or trunc:
            return total


def main() -> None:
    """Train briefly, then compare with a random policy."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=4096)
    args = ap.parse_args()
    env = gym.make("abslab/RigBraking-v0")
    check_env(env.unwrapped)
    model = PPO("MlpPolicy", env, n_steps=1024, seed=0, verbose=0)
    model.learn(total_timesteps=args.steps)
    rng = np.random.default_rng(0)
    trained = episode_return(env, lambda o: model.predict(o, deterministic=True)[0], 0)
    random = episode_return(env, lambda o: rng.uniform(-1, 1, 1).astype(np.float64), 0)
    print(f"PPO after {args.steps} steps: return {trained:.2f}; random policy: {random:.2f}")


if __name__ == "__main__":
    main()

"""Stable-Baselines3 PPO on abslab's vectorised environment: N episodes per compiled call.

    pip install -e ".[gym]" stable-baselines3 && python examples/sb3_ppo_vector.py \
        [--env ID] [--envs N] [--steps S] [--json OUT]

Stable-Baselines3 has its own vector API (``VecEnv``: auto-reset in the same step, the last
observation in ``info["terminal_observation"]``), not Gymnasium's.  :class:`SB3VectorEnv`
below adapts abslab's :class:`~abslab.interop.gym_vector.BrakingVectorEnv`, made with
``gymnasium.make_vec(..., vectorization_mode="vector_entry_point",
autoreset_mode=SAME_STEP)``, to it, so that PPO collects its rollouts ``N`` episodes at a
time in one compiled call per step.  The script trains PPO (normalised observations and
rewards, float32 spaces, one torch thread) on the quarter car, then prints the trained
policy's stop beside full braking over the same seeds, and the rollout throughput against
``DummyVecEnv`` over ``N`` single environments (what ``examples/sb3_ppo_smoke.py`` uses).
Not run in CI: it needs torch.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

import abslab.interop.gym  # noqa: F401  (registers the environments)


class SB3VectorEnv(VecEnv):
    """A Gymnasium vector environment (autoreset ``SAME_STEP``) as an SB3 ``VecEnv``."""

    def __init__(self, venv: Any) -> None:
        if venv.metadata.get("autoreset_mode") is not AutoresetMode.SAME_STEP:
            raise ValueError("make the vector environment with autoreset_mode=SAME_STEP: "
                             "SB3 resets in the step that ends an episode")
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space,
                         venv.single_action_space)

    def reset(self) -> np.ndarray:  # noqa: D102
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        return np.asarray(obs)

    def step_async(self, actions: np.ndarray) -> None:  # noqa: D102
        self._actions = actions

    def step_wait(self) -> Any:  # noqa: D102
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:  # noqa: D102
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:  # noqa: D102
        return [getattr(self.venv.unwrapped, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:  # noqa: D102
        raise NotImplementedError("the sub-environments share one vector environment")

    def env_method(self, method_name: str, *args: Any, indices: Any = None,  # noqa: D102
                   **kwargs: Any) -> list[Any]:
        raise NotImplementedError("the sub-environments share one vector environment")

    def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:  # noqa: D102
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


def rollout_rate(venv: Any, steps: int) -> float:
    """Environment steps per second of ``venv`` under random actions (SB3's API)."""
    venv.reset()
    acts = np.stack([venv.action_space.sample() for _ in range(venv.num_envs)])
    t0 = time.perf_counter()
    for _ in range(steps):
        venv.step(acts)
    return steps * venv.num_envs / (time.perf_counter() - t0)


def stop_distance(env: Any, act: Any, seed: int) -> float:
    """The distance [m] of one episode of the single environment under ``act``."""
    obs, _ = env.reset(seed=seed)
    while True:
        obs, _, term, trunc, _ = env.step(act(obs))
        if term or trunc:
            return float(env.unwrapped.stepper.x[3])


def main() -> None:
    """Train PPO on the vector environment; compare its rollouts with DummyVecEnv's."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="abslab/QuarterCarBraking-v0")
    ap.add_argument("--envs", type=int, default=16, help="sub-environments")
    ap.add_argument("--steps", type=int, default=100_000, help="training steps in all")
    ap.add_argument("--json", help="also write the figures and the versions here")
    args = ap.parse_args()
    torch.set_num_threads(1)

    def vector() -> SB3VectorEnv:
        return SB3VectorEnv(gym.make_vec(args.env, num_envs=args.envs, dtype="float32",
                                         vectorization_mode="vector_entry_point",
                                         autoreset_mode=AutoresetMode.SAME_STEP))

    def dummy() -> DummyVecEnv:
        return DummyVecEnv([lambda: gym.make(args.env, dtype="float32")] * args.envs)

    rates = {"vector": rollout_rate(vector(), 500), "DummyVecEnv": rollout_rate(dummy(), 500)}
    venv = VecNormalize(vector(), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", venv, n_steps=max(2048 // args.envs, 64), batch_size=256,
                gamma=0.999, seed=0, verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    wall = time.perf_counter() - t0
    venv.training = False
    env = gym.make(args.env, dtype="float32")

    def ppo(obs: Any) -> Any:
        return model.predict(venv.normalize_obs(obs[None, :]), deterministic=True)[0][0]

    ppo_m = [stop_distance(env, ppo, s) for s in range(3)]
    full_m = [stop_distance(env, lambda o: np.ones(1, np.float32), s) for s in range(3)]
    print(f"rollouts, {args.envs} sub-environments, random actions: abslab's vector env "
          f"{rates['vector']:,.0f} steps/s, DummyVecEnv {rates['DummyVecEnv']:,.0f} steps/s "
          f"({rates['vector'] / rates['DummyVecEnv']:.1f}x)")
    print(f"PPO trained for {args.steps:,} steps in {wall:.0f} s; stops over seeds 0-2: "
          f"PPO {np.mean(ppo_m):.2f} m, full brake {np.mean(full_m):.2f} m")
    if args.json:
        import json
        from importlib.metadata import version

        record = {"env": args.env, "envs": args.envs, "steps": args.steps, "wall_s": wall,
                  "rollout_steps_per_s": rates, "ppo_m": ppo_m, "full_brake_m": full_m,
                  "versions": {p: version(p) for p in ("abslab", "gymnasium",
                                                       "stable-baselines3", "torch")}}
        with open(args.json, "w") as f:
            json.dump(record, f, indent=2)


if __name__ == "__main__":
    main()

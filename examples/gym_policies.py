"""A PID policy and a random policy on abslab's Gymnasium environment.

    pip install -e ".[gym]" && python examples/gym_policies.py

The PID policy is abslab's own "PID alone" (the paper's PD law and integrating block, with
the rig's preset gains) stepped on the environment's observation; the random policy draws
actions uniformly.  Prints each policy's return (the default ``stopping`` reward: minus the
stopping distance in samples at the initial speed and the samples with a wheel locked),
stopping time and distance.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import abslab.interop.gym  # noqa: F401  (registers abslab/RigBraking-v0 and abslab/QuarterCarBraking-v0)
from abslab.core.controllers.base import Measurement
from abslab.core.controllers.scheme import PID


class PIDPolicy:
    """abslab's PID controller as a policy: observation in, action in [−1, 1] out."""

    def __init__(self, env: Any) -> None:
        self.base = env.unwrapped
        lo, hi = self.base.stepper.command_range
        self.lo, self.half = lo, 0.5 * (hi - lo)
        self.pid = PID()
        self.pid.reset(Ts=self.base.stepper.Ts, command_range=(lo, hi))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The PID's command for this measurement, as an action."""
        wheel, vehicle, slip, slip_ref = (float(v) for v in obs)
        u = self.pid.step(Measurement(self.base.stepper.t, wheel, vehicle, slip, slip_ref))
        return np.array([(u - self.lo) / self.half - 1.0], dtype=np.float64)


def run(env: Any, policy: Any, seed: int) -> tuple[float, float, float]:
    """One episode: its return, stopping time [s] and distance [m]."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += float(reward)
        if terminated or truncated:
            return total, info["t"], float(env.unwrapped.stepper.x[3])


def main() -> None:
    """Both policies on the rig's paper scenario."""
    env = gym.make("abslab/RigBraking-v0")
    rng = np.random.default_rng(0)
    policies = {"PID": PIDPolicy(env),
                "random": lambda obs: rng.uniform(-1, 1, size=1).astype(np.float64)}
    for name, policy in policies.items():
        ret, t, d = run(env, policy, seed=0)
        print(f"{name:>6}: return {ret:9.2f}   stopped after {t:.3f} s in {d:.2f} m")
    env.close()


if __name__ == "__main__":
    main()

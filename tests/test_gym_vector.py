"""The vectorised environment: N single environments' episodes, bit for bit, in one call."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="needs gymnasium (the gym extra)")

import abslab.interop.gym  # noqa: E402, F401  (registers the environments)
from abslab.errors import ConfigError  # noqa: E402
from abslab.interop.gym_vector import BrakingVectorEnv  # noqa: E402

AutoresetMode = gym.vector.AutoresetMode


def _pair(env_id: str, n: int, **kw: Any) -> tuple[Any, Any]:
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    mode = kw.pop("autoreset_mode", None)
    vkw = {"autoreset_mode": mode} if mode is not None else {}
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs=vkw,
                        **kw)
    return vec, sync


def _same_info(a: dict[str, Any], b: dict[str, Any], keys: tuple[str, ...]) -> None:
    for key in keys:
        assert (key in a) == (key in b), key
        if key in a:
            np.testing.assert_array_equal(a[f"_{key}"], b[f"_{key}"], err_msg=key)
            mask = a[f"_{key}"]
            np.testing.assert_array_equal(np.asarray(a[key])[mask], np.asarray(b[key])[mask],
                                          err_msg=key)


def _run_both(vec: Any, sync: Any, steps: int, rng: np.random.Generator, seed: int = 7,
              nan_at: int | None = None) -> dict[str, int]:
    """Step both with the same actions; every output equal to the bit. Counts what it saw."""
    o1, i1 = vec.reset(seed=seed)
    o2, i2 = sync.reset(seed=seed)
    np.testing.assert_array_equal(o1, o2)
    _same_info(i1, i2, ("seed", "t"))
    seen = {"terminated": 0, "truncated": 0, "resets": 0}
    shape = (vec.num_envs, *vec.single_action_space.shape)
    for t in range(steps):
        a = rng.uniform(-1.0, 1.0, size=shape)
        a[:, ...] = np.where(rng.uniform(size=(vec.num_envs, 1)) < 0.7, 1.0, a)  # hard braking
        if nan_at is not None and t == nan_at:
            a[0] = np.nan  # a refused command: that episode fails
        out1, out2 = vec.step(a), sync.step(a)
        for j in range(4):
            np.testing.assert_array_equal(out1[j], out2[j], err_msg=f"step {t}, output {j}")
        _same_info(out1[4], out2[4], ("t", "status", "reason", "seed"))
        seen["terminated"] += int(out1[2].sum())
        seen["truncated"] += int(out1[3].sum())
        seen["resets"] += int(out1[4].get("_seed", np.zeros(1, bool)).sum())
    return seen


def test_quarter_car_equals_sync_vector_env_across_autoresets_bit_for_bit() -> None:
    # the 20 m/s stop ends in ~2,800 samples: several episodes per sub-environment, with
    # resets seeded from each sub-environment's own generator, and a NaN action's failure
    vec, sync = _pair("abslab/QuarterCarBraking-v0", 3, scenario="stop-20-dry-asphalt")
    seen = _run_both(vec, sync, 7_000, np.random.default_rng(0), nan_at=5)
    assert seen["terminated"] >= 4 and seen["resets"] >= 4


def test_same_step_autoreset_equals_sync_with_final_observations() -> None:
    vec, sync = _pair("abslab/QuarterCarBraking-v0", 2, scenario="stop-20-dry-asphalt",
                      autoreset_mode=AutoresetMode.SAME_STEP)
    vec.reset(seed=1)
    sync.reset(seed=1)
    finals = 0
    a = np.ones((2, 1))
    for _ in range(6_000):
        out1, out2 = vec.step(a), sync.step(a)
        for j in range(4):
            np.testing.assert_array_equal(out1[j], out2[j])
        if "final_obs" in out1[4]:
            mask = out1[4]["_final_obs"]
            np.testing.assert_array_equal(mask, out2[4]["_final_obs"])
            for i in np.flatnonzero(mask):
                np.testing.assert_array_equal(out1[4]["final_obs"][i], out2[4]["final_obs"][i])
                finals += 1
    assert finals >= 2


def test_car_equals_sync_with_the_slip_error_reward_and_a_time_limit() -> None:
    # four wheel channels, the driver and the axle logic; max_episode_steps cuts episodes
    # as gymnasium.make's TimeLimit does
    vec, sync = _pair("abslab/CarBraking-v0", 2, reward="slip_error", max_episode_steps=150)
    seen = _run_both(vec, sync, 400, np.random.default_rng(1))
    assert seen["truncated"] >= 4


def test_ecu_period_and_production_sensing_equal_sync() -> None:
    # a 5 ms control period (10 samples a step) and noisy production sensing
    from abslab.workflows.scenarios import builtin_dict

    d = builtin_dict("stop-20-dry-asphalt")
    d["sim"]["control_period"] = 0.005
    d["sensors"] = {"preset": "production"}
    vec, sync = _pair("abslab/QuarterCarBraking-v0", 2, scenario=d, reward="distance")
    _run_both(vec, sync, 600, np.random.default_rng(2))


def test_noise_blocks_redrawn_inside_a_step_equal_sync() -> None:
    # a run longer than one noise block (65,536 samples): the vector step pauses there, the
    # next block is drawn from the sub-environment's own generator, and the step goes on
    from abslab.workflows.scenarios import builtin_dict

    d = builtin_dict("stop-20-dry-asphalt")
    d["sensors"] = {"preset": "realistic"}
    d["sim"]["t_max"] = 40.0
    vec, sync = _pair("abslab/QuarterCarBraking-v0", 2, scenario=d)
    assert vec.unwrapped._step.redraw
    vec.reset(seed=3)
    sync.reset(seed=3)
    a = np.full((2, 1), -1.0)  # no brake: the car rolls for the whole 40 s
    for _ in range(66_000):
        out1, out2 = vec.step(a), sync.step(a)
    for j in range(4):
        np.testing.assert_array_equal(out1[j], out2[j])
    assert float(out1[4]["t"][0]) > 32.8  # past the first block


def test_threads_give_the_same_steps_bit_for_bit() -> None:
    # each thread steps its share of the sub-environments; the autoresets in between
    one = BrakingVectorEnv(5, scenario="stop-20-dry-asphalt", threads=1)
    three = BrakingVectorEnv(5, scenario="stop-20-dry-asphalt", threads=3)
    assert three._chunks == [(0, 1), (1, 3), (3, 5)]
    np.testing.assert_array_equal(one.reset(seed=4)[0], three.reset(seed=4)[0])
    rng = np.random.default_rng(5)
    ended = 0
    for _ in range(6_000):
        a = np.where(rng.uniform(size=(5, 1)) < 0.9, 1.0, rng.uniform(-1, 1, size=(5, 1)))
        out1, out3 = one.step(a), three.step(a)
        for j in range(4):
            np.testing.assert_array_equal(out1[j], out3[j])
        ended += int(out1[2].sum())
    assert ended >= 3
    three.close()
    assert three._pool is None


def test_a_callable_reward_equals_sync() -> None:
    def wheel_speed_reward(sample: Any) -> float:
        return -float(sample["omega_wheel"]) * 1e-3

    vec, sync = _pair("abslab/RigBraking-v0", 2, reward=wheel_speed_reward)
    _run_both(vec, sync, 300, np.random.default_rng(3))


def test_vector_api() -> None:
    env = gym.make_vec("abslab/RigBraking-v0", num_envs=4,
                       vectorization_mode="vector_entry_point")
    assert isinstance(env.unwrapped, BrakingVectorEnv)
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert env.single_observation_space.shape == (4,)
    assert env.observation_space.shape == (4, 4) and env.action_space.shape == (4, 1)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float64 and env.observation_space.contains(obs)
    assert info["seed"].tolist() == [0, 1, 2, 3] and info["_seed"].all()
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert rew.shape == (4,) and rew.dtype == np.float64
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert info["t"].tolist() == [5e-4] * 4 and info["command"].shape == (4,)
    # the same seed, the same episode; a 1-D action is taken for one wheel
    again = gym.make_vec("abslab/RigBraking-v0", num_envs=4,
                         vectorization_mode="vector_entry_point")
    again.reset(seed=0)
    env.reset(seed=0)
    np.testing.assert_array_equal(again.step(np.full(4, 0.5))[0],
                                  env.step(np.full((4, 1), 0.5))[0])
    f32 = gym.make_vec("abslab/RigBraking-v0", num_envs=2,
                       vectorization_mode="vector_entry_point", dtype="float32")
    assert f32.reset(seed=0)[0].dtype == np.float32
    env.close()


def test_seeds_differ_between_sub_environments_with_noise() -> None:
    from abslab.workflows.scenarios import builtin_dict

    d = builtin_dict("paper")
    d["sensors"] = {"preset": "realistic"}
    env = BrakingVectorEnv(3, scenario=d)
    obs, info = env.reset(seed=10)
    assert info["seed"].tolist() == [10, 11, 12]
    for _ in range(5):
        obs = env.step(np.zeros((3, 1)))[0]
    assert len({tuple(row) for row in obs}) == 3  # each its own noise
    obs2, _ = env.reset(seed=[10, 10, 10])
    for _ in range(5):
        obs2 = env.step(np.zeros((3, 1)))[0]
    np.testing.assert_array_equal(obs2[1], obs[0])
    np.testing.assert_array_equal(obs2[2], obs[0])


def test_disabled_autoreset_needs_a_reset_mask() -> None:
    env = BrakingVectorEnv(2, scenario="stop-20-dry-asphalt",
                           autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=0)
    a = np.array([[1.0], [np.nan]])  # the second fails at once
    _, _, term, _, info = env.step(a)
    assert term.tolist() == [False, True] and info["status"][1] == "bad_command"
    with pytest.raises(RuntimeError, match=r"sub-environments \[1\] have ended"):
        env.step(np.ones((2, 1)))
    _, info = env.reset(options={"reset_mask": np.array([False, True])})
    assert info["_seed"].tolist() == [False, True]
    env.step(np.ones((2, 1)))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"num_envs": 0}, "num_envs = 0: must be an integer in"),
    ({"num_envs": 2.5}, "num_envs = 2.5"),
    ({"num_envs": 2, "autoreset_mode": "sometimes"}, "autoreset_mode = 'sometimes'"),
    ({"num_envs": 2, "reward": "fast"}, "reward = 'fast'"),
    ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps = 0"),
    ({"num_envs": 2, "threads": 3}, r"threads = 3: must be an integer in \[1, 2\]"),
])
def test_bad_settings_are_refused_in_one_line(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        BrakingVectorEnv(scenario="paper", **kwargs)


def test_bad_actions_and_seeds_are_refused_in_one_line() -> None:
    env = BrakingVectorEnv(2, scenario="paper")
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros((2, 1)))
    env.reset(seed=0)
    for bad, message in ((np.zeros((3, 1)), r"shape \(3, 1\)"), ("go", "actions = 'go'"),
                         (None, "actions = None"), ([["a"], ["b"]], "actions = ")):
        with pytest.raises(ConfigError, match=message):
            env.step(bad)
    for seed, message in ((-1, "seed = -1"), ([1], "1 seeds for num_envs = 2"),
                          ("x", "seed = 'x'")):
        with pytest.raises(ConfigError, match=message):
            env.reset(seed=seed)
    with pytest.raises(ConfigError, match="reset_mask"):
        env.reset(options={"reset_mask": [True, False]})

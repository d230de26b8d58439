"""The Gymnasium environments: the checker, seeding, bit-equality with simulate, vectors."""

import copy

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import abslab.interop.gym
from abslab.core.controllers.base import Controller
from abslab.core.loop import BLOCK, simulate
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import build_plant, build_road, build_sensors, builtin_dict

NOISY = {"wheel_noise": 0.3, "vehicle_noise": 0.05, "delay": 1, "teeth": 48}


class Replay(Controller):
    """Hands the loop a recorded command sequence."""

    name = "replay"
    signal_names = ()

    def __init__(self, commands):
        self.commands, self.i = commands, 0

    def step(self, m):
        u = self.commands[self.i]
        self.i += 1
        return u


def episode(env, seed, policy):
    obs, _ = env.reset(seed=seed)
    observations, commands, rewards = [obs], [], []
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        observations.append(obs)
        commands.append(info["command"])
        rewards.append(r)
        if term or trunc:
            return np.array(observations), np.array(commands), np.array(rewards), info


def random_policy(seed):
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1, 1, size=1).astype(np.float64)


# the measured speeds carry Gaussian noise, so their bounds are infinite (the checker warns)
@pytest.mark.filterwarnings("ignore:.*Box observation space m:UserWarning")
@pytest.mark.parametrize("env_id", sorted(abslab.interop.gym.ENVIRONMENTS))
def test_the_environments_pass_gymnasiums_checker(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    n = env.unwrapped.n_wheels
    assert n == (4 if env_id == "abslab/CarBraking-v0" else 1)
    assert env.observation_space.shape == (4 * n,) and env.action_space.shape == (n,)


def test_the_car_takes_one_action_per_wheel_and_equals_simulate():
    # a short stretch of the split-μ test, the driver and the axle logic on: each wheel's
    # replayed commands give simulate's run, bit for bit
    d = copy.deepcopy(builtin_dict("split-mu-100-driver"))
    d["sim"]["t_max"] = 0.4
    d["sensors"] = {"preset": "production"}
    sc = scenario_from_dict(d)
    env = abslab.interop.gym.BrakingEnv(sc, reward="slip_error")
    assert env.observation_names[:5] == ("wheel_speed.fl", "vehicle_speed.fl", "slip.fl",
                                         "slip_ref.fl", "wheel_speed.fr")
    rng = np.random.default_rng(3)
    obs, commands, rewards, info = episode(env, 5, lambda o: rng.uniform(-1, 1, size=4))
    assert commands.shape == (len(rewards), 4) and info["status"] == "truncated"
    replay = [Replay(list(commands[:, c])) for c in range(4)]
    r = simulate(build_plant(sc), build_road(sc), replay, sensors=build_sensors(sc),
                 speed=sc.initial.speed, Ts=sc.sim.Ts, substeps=sc.sim.substeps,
                 t_max=sc.sim.t_max, v_stop=sc.sim.v_stop, seed=5)
    assert np.array_equal(r.final_state, env.stepper.x)
    for c, w in enumerate(("fl", "fr", "rl", "rr")):
        assert np.array_equal(r[f"command.{w}"], commands[:, c])
        assert np.array_equal(r[f"slip_meas.{w}"], obs[:-1, 4 * c + 2])
    err = np.mean([np.abs(r[f"slip_ref.{w}"] - r[f"slip.{w}"]) for w in ("fl", "fr", "rl", "rr")],
                  axis=0)
    np.testing.assert_allclose(rewards, -err, rtol=1e-12)
    with pytest.raises(ConfigError, match=r"action = array\(\[0., 0., 0.\]\): must be 4 real "
                       r"numbers in \[-1, 1\] \(fl, fr, rl, rr\), not 3 values"):
        env.reset(seed=0)
        env.step(np.zeros(3))


def test_the_same_seed_gives_the_same_episode_and_another_seed_another():
    d = copy.deepcopy(builtin_dict("stop-20-dry-asphalt"))
    d["sensors"] = NOISY
    env = gym.make("abslab/QuarterCarBraking-v0", scenario=d)
    a = episode(env, 7, random_policy(1))
    b = episode(env, 7, random_policy(1))
    c = episode(env, 8, random_policy(1))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[2], b[2])
    assert not np.array_equal(a[0][:50], c[0][:50])  # the noise differs


@pytest.mark.parametrize(("name", "overrides"), [
    ("paper", {}),
    ("stop-20-dry-asphalt", {"sensors": NOISY}),
    # longer than one noise block: the environment draws the next block where simulate does
    ("stop-20-rough-ice", {"sensors": NOISY, "sim": {"Ts": 2e-4, "t_max": 40.0}}),
])
def test_an_episode_equals_simulate_with_the_same_commands_bit_for_bit(name, overrides):
    d = copy.deepcopy(builtin_dict(name))
    for key, value in overrides.items():
        d[key] = d.get(key, {}) | value if isinstance(value, dict) else value
    sc = scenario_from_dict(d)
    env = abslab.interop.gym.BrakingEnv(sc)
    obs, commands, _, info = episode(env, 11, random_policy(2))
    if name == "stop-20-rough-ice":
        assert len(commands) > BLOCK
    r = simulate(build_plant(sc), build_road(sc), Replay(list(commands)),
                 sensors=build_sensors(sc), speed=sc.initial.speed, slip0=sc.initial.slip,
                 Ts=sc.sim.Ts, substeps=sc.sim.substeps, t_max=sc.sim.t_max,
                 v_stop=sc.sim.v_stop, seed=11)
    assert r.n_samples == len(commands) and r.status == info["status"]
    assert np.array_equal(r.final_state, env.stepper.x)
    measured = np.c_[r["omega_meas"], r["v_meas"], r["slip_meas"], r["slip_ref"]]
    assert np.array_equal(measured, obs[:-1])
    assert np.array_equal(r["command"], commands)


def test_rewards_and_termination():
    env = abslab.interop.gym.BrakingEnv("paper", reward="slip_error")
    _, _, rewards, info = episode(env, 0, lambda obs: np.array([-0.95], np.float64))
    assert info["status"] == "terminated" and np.all(rewards <= 0)
    env = abslab.interop.gym.BrakingEnv("paper", reward="distance")
    _, _, rewards, _ = episode(env, 0, lambda obs: np.array([-0.95], np.float64))
    assert -rewards.sum() == pytest.approx(env.stepper.x[3], rel=1e-12)
    d = copy.deepcopy(builtin_dict("paper"))
    d["sim"]["t_max"] = 0.05
    env = abslab.interop.gym.BrakingEnv(d, reward=lambda s: s["v_car"])
    _, _, rewards, info = episode(env, 0, lambda obs: np.array([0.0], np.float64))
    assert info["status"] == "truncated" and len(rewards) == 100 and rewards[0] > 19
    with pytest.raises(ConfigError, match=r"reward = 'iae': must be one of"):
        abslab.interop.gym.BrakingEnv("paper", reward="iae")
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(1, np.float64))
    env.reset(seed=0)
    _, r, term, trunc, info = env.step(np.array([np.nan]))  # a NaN action ends the episode
    assert term and not trunc and r == 0.0 and info["status"] == "bad_command"
    assert "non-finite command" in info["reason"]


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_environments(mode):
    envs = gym.make_vec("abslab/RigBraking-v0", num_envs=2, vectorization_mode=mode)
    try:
        obs, _ = envs.reset(seed=[3, 4])
        single = abslab.interop.gym.BrakingEnv("paper")
        first, _ = single.reset(seed=3)
        assert obs.shape == (2, 4) and np.array_equal(obs[0], first)
        for _ in range(200):
            obs, rew, term, trunc, _ = envs.step(np.full((2, 1), 0.2, np.float64))
            o1, r1, *_ = single.step(np.array([0.2], np.float64))
        assert np.array_equal(obs[0], o1) and rew[0] == r1
        assert not term.any() and not trunc.any()
    finally:
        envs.close()


def controller_policy(env):
    """The scenario's own slip controller run as a policy (measurement in, scaled action out)."""
    from abslab.core.controllers.base import Measurement
    from abslab.workflows.scenarios import build_controller

    sc = env.scenario
    ctrl = build_controller(sc, env.stepper.plant)
    ctrl.reset(Ts=sc.sim.Ts, command_range=env.stepper.command_range)
    lo, hi = env.stepper.command_range
    k = [0]

    def policy(obs):
        u = ctrl.step(Measurement(k[0] * sc.sim.Ts, *map(float, obs[:4])))
        k[0] += 1
        return np.array([(u - lo) / (0.5 * (hi - lo)) - 1.0])
    return policy


@pytest.mark.parametrize("name", ["paper", "stop-20-dry-asphalt"])
def test_the_default_reward_cannot_be_gamed_by_not_braking(name):
    # issue 21: under −|λd − λ| not braking (−1,419) scored above a locked wheel (−1,617);
    # the stopping reward ranks no brake < locked wheel < the scenario's slip controller
    returns = {}
    for label, policy in (("none", lambda o: np.array([-1.0])),
                          ("locked", lambda o: np.array([1.0]))):
        env = abslab.interop.gym.BrakingEnv(name)
        returns[label] = episode(env, 0, policy)[2].sum()
    env = abslab.interop.gym.BrakingEnv(name)
    returns["abs"] = episode(env, 0, controller_policy(env))[2].sum()
    assert returns["none"] < returns["locked"] < returns["abs"], returns
    if name != "paper":
        return
    # on the rig the old default ranks not braking above locking: the check can fail
    old = {}
    for label, a in (("none", -1.0), ("locked", 1.0)):
        env = abslab.interop.gym.BrakingEnv(name, reward="slip_error")
        old[label] = episode(env, 0, lambda o, a=a: np.array([a]))[2].sum()
    assert old["none"] > old["locked"], old


def test_the_stopping_return_is_the_distance_in_samples_at_v0_plus_the_time_locked():
    # the potential term telescopes: return = Φ(v_end) − Φ(v0) − distance/(v0 Ts) − locked
    name = "stop-20-dry-asphalt"
    env = abslab.interop.gym.BrakingEnv(name)
    _, commands, rewards, info = episode(env, 0, lambda o: np.array([1.0]))
    assert info["status"] == "terminated"
    sc = env.scenario
    r = simulate(build_plant(sc), build_road(sc), Replay(list(commands)),
                 sensors=build_sensors(sc), speed=sc.initial.speed, Ts=sc.sim.Ts,
                 substeps=sc.sim.substeps, t_max=sc.sim.t_max, v_stop=sc.sim.v_stop, seed=0)
    locked = int(np.sum(r["slip"] >= abslab.interop.gym.LOCK_SLIP))
    assert locked > 100
    unit = sc.initial.speed * sc.sim.Ts
    g = abslab.interop.gym.POTENTIAL_DECEL
    v0 = sc.initial.speed
    v_end = float(env.stepper.trace.plant[0][env._v_car])  # the last sample's speed
    want = (-r.stop_distance / unit - abslab.interop.gym.LOCK_PENALTY * locked
            + (v0 ** 2 - v_end ** 2) / (2 * g) / unit)
    assert rewards.sum() == pytest.approx(want, rel=1e-9)


def test_braking_is_rewarded_at_once_not_only_at_the_end():
    # per sample: (v/v0)(1 − a/g) of cost; a first version charged braking more than not
    # braking until the stop, and PPO learnt not to brake
    env = abslab.interop.gym.BrakingEnv("stop-100-dry-asphalt")
    env.reset(seed=0)
    free = [env.step(np.array([-1.0]))[1] for _ in range(400)]
    env.reset(seed=0)
    braked = [env.step(np.array([-0.2]))[1] for _ in range(400)]
    assert np.mean(braked[200:]) > np.mean(free[200:])


@pytest.mark.filterwarnings("ignore:.*Box observation space m:UserWarning")
def test_float32_spaces_pass_the_checker_and_the_spec_has_the_episode_length():
    env = abslab.interop.gym.BrakingEnv("paper", dtype="float32")
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.action_space.dtype == np.float32
    obs, *_ = env.step(np.array([0.0], np.float32))
    assert obs.dtype == np.float32
    spec = gym.spec("abslab/RigBraking-v0")
    assert spec.max_episode_steps == 6000  # 3 s at 0.5 ms
    car = scenario_from_dict(builtin_dict("split-mu-100-driver")).sim
    assert gym.spec("abslab/CarBraking-v0").max_episode_steps == car.n_samples
    with pytest.raises(ConfigError, match=r"dtype = 'float16': must be one of float64, float32"):
        abslab.interop.gym.BrakingEnv("paper", dtype="float16")


def test_the_ppo_table_says_what_the_script_wrote():
    # issue 32: the table gave 41.96 m, which no rerun gave; it is now the --json output of
    # examples/sb3_ppo_smoke.py, kept in benchmarks/results (torch is not in CI)
    import json
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "gym.md").read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith("| `abslab/")
            and "Braking-v0` (" in ln and "locked" in ln]
    assert len(rows) == 2
    for env, line in zip(("QuarterCarBraking-v0", "RigBraking-v0"), rows, strict=True):
        d = json.loads((root / "benchmarks" / "results" / f"ppo_{env}.json").read_text())
        assert line.startswith(f"| `{d['env']}`") and f"{d['steps']:,}" in line
        cells = line.strip("|").split(" | ")[1:]
        for name, cell in zip(("PPO", "random", "no brake", "full brake"), cells, strict=True):
            dist, locked, ret = re.fullmatch(
                r"\s*([\d.]+) m, locked ([\d.]+) s, return (-?[\d,]+)\s*", cell).groups()
            p = d["policies"][name]
            assert float(dist) == round(p["distance_m"], 2), (env, name)
            assert float(locked) == round(p["locked_s"], 2), (env, name)
            assert int(ret.replace(",", "")) == round(p["return"]), (env, name)

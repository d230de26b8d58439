"""The examples run, and say what they should."""

import copy
import importlib.util
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import builtin_dict, run_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_pid_policy_on_the_environment_is_the_paper_runs_pid():
    ex = load("gym_policies")
    env = gym.make("abslab/RigBraking-v0", reward="slip_error")
    ret, t, d = ex.run(env, ex.PIDPolicy(env), seed=0)
    d_pid = copy.deepcopy(builtin_dict("paper"))
    d_pid["controller"] = {"kind": "pid"}
    r = run_scenario(scenario_from_dict(d_pid))
    # the action's scaling, u → a → u, can move a command by an ulp; nothing more
    assert t == r.t_end and abs(d / r.stop_distance - 1) < 1e-12
    # the return: minus the slip error summed over the samples (the summation order differs)
    assert abs(ret + float(abs(r["slip_ref"] - r["slip"]).sum())) < 1e-9 * abs(ret)


@pytest.mark.slow  # an example script in a subprocess
def test_the_policies_example_runs():
    out = subprocess.run([sys.executable, str(EXAMPLES / "gym_policies.py")],
                         capture_output=True, text=True, check=True, timeout=300).stdout
    assert "PID: return" in out and "random: return" in out

"""The standing fuzz suite of the newer surfaces (issue 22, item 7), with hypothesis.

- **Study files**: random edits of a valid study either are refused with a
  :class:`~abslab.errors.ConfigError` whose every line names a field, or expand to runs that
  are all valid scenarios.
- **Exports of damaged run folders**: a saved run with a file truncated, overwritten,
  deleted or a manifest value replaced either exports (and the file reads back) or is refused
  with one line naming the file or the field; nothing else is raised and nothing half-written
  is left in the output folder.
- **Gymnasium actions**: any object as an action either steps (finite observation and reward)
  or is refused with one line ``action = ...: must be ...``.
"""

from __future__ import annotations

import copy
import json
import math
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from abslab.errors import AbslabError, ConfigError
from test_fuzz import FIELD_LINE, _paths, values

# ---------------------------------------------------------------------------------------
# study files

STUDY = {"name": "fz", "seed": 1, "draws": 2, "sampling": "lhs",
         "bases": ["stop-20-dry-asphalt", "mujump-high-low"], "controllers": ["pid"],
         "factors": [{"field": "plant.overrides.m", "dist": "uniform", "low": 400.0,
                      "high": 500.0},
                     {"field": "sensors.wheel_noise", "values": [0.0, 0.2]}],
         "fixed": {"sim.t_max": 1.0}}
#: A line of a study's error: a field (``study.draws = 0: ...``), or a run's factor values.
STUDY_LINE = re.compile(r"^(invalid study:|factor values |study[.: \[]|study file )")
study_scalars = st.one_of(
    values, st.sampled_from(["seed", "initial.speed", "plant.overrides.m", "sim.t_max",
                             "pid", "smc", "paper", "uniform", "normal", "truncnormal",
                             "lhs", "random", "stop-20-dry-asphalt", "nope", "quarter_car",
                             "production"]),
    st.floats(min_value=-5.0, max_value=50.0), st.integers(-3, 30))


@st.composite
def study_dicts(draw: st.DrawFn) -> dict[str, Any]:
    d = copy.deepcopy(STUDY)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(d)
        path = draw(st.sampled_from(paths))
        parent: Any = d
        for p in path[:-1]:
            parent = parent[p]
        action = draw(st.sampled_from(["set", "set", "delete", "new_key", "append"]))
        if action == "delete":
            del parent[path[-1]]
        elif action == "new_key" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["low", "high", "mean", "std", "values", "dist",
                                         "plant", "sensing", "presets", "max_runs", "x"]))] = (
                draw(study_scalars))
        elif action == "append" and isinstance(parent[path[-1]], list):
            parent[path[-1]].append(draw(study_scalars))
        else:
            parent[path[-1]] = draw(study_scalars)
    return d


def _names_a_field(msg: str) -> bool:
    lines = [ln.strip() for ln in msg.splitlines() if ln.strip()]
    return bool(lines) and all(STUDY_LINE.match(ln) or FIELD_LINE.match(ln) for ln in lines)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(study_dicts())
def test_random_study_files_are_refused_by_field_or_expand_to_valid_runs(d):
    from abslab.workflows.study import expand, study_from_dict

    try:
        study = study_from_dict(d)
        # a fuzzed study may ask for many runs: expanding 50 says as much as 5,000
        study = study.model_copy(update={"max_runs": min(study.max_runs, 50)})
        runs = expand(study)
    except ConfigError as exc:
        event("refused")
        assert _names_a_field(str(exc)), str(exc)
        return
    event("expanded")
    assert 1 <= len(runs) <= 50
    assert len({r.key for r in runs}) == len(runs) or len(runs) == 1
    for r in runs:
        assert r.scenario.name and r.key


# ---------------------------------------------------------------------------------------
# exports of damaged run folders

RUN_FILES = ("signals.parquet", "signals.csv", "signals_manifest.json")


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    from abslab.workflows.scenarios import get_scenario, run_scenario

    folder = tmp_path_factory.mktemp("run")
    run_scenario(get_scenario("paper")).save(folder)
    return folder


@st.composite
def damages(draw: st.DrawFn) -> list[tuple[Any, ...]]:
    out = []
    for _ in range(draw(st.integers(1, 2))):
        name = draw(st.sampled_from(RUN_FILES))
        kind = draw(st.sampled_from(["truncate", "flip", "delete", "garbage", "json",
                                     "json", "json"]))
        out.append((kind, name, draw(st.floats(0.0, 1.0)), draw(st.binary(max_size=64)),
                    draw(values), draw(st.integers(0, 10**6))))
    return out


def _json_edit(m: Any, value: Any, pick: int) -> Any:
    paths = _paths(m)
    if not paths:
        return value
    path = paths[pick % len(paths)]
    parent = m
    for p in path[:-1]:
        parent = parent[p]
    parent[path[-1]] = value
    return m


def _damage(folder: Path, damage: list[tuple[Any, ...]]) -> None:
    for kind, name, frac, blob, value, pick in damage:
        f = folder / name
        if not f.exists():
            continue
        data = f.read_bytes()
        if kind == "truncate":
            f.write_bytes(data[:int(len(data) * frac)])
        elif kind == "flip" and data:
            i = int((len(data) - 1) * frac)
            f.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:])
        elif kind == "delete":
            f.unlink()
        elif kind == "garbage":
            f.write_bytes(blob)
        elif kind == "json" and name.endswith(".json"):
            try:
                m = json.loads(data)
            except ValueError:  # damaged already
                continue
            f.write_text(json.dumps(_json_edit(m, value, pick)))


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(damages(), st.sampled_from(["fll", "fis", "c"]))
def test_an_export_of_a_damaged_run_folder_exports_or_names_the_file(saved_run, damage, fmt):
    from abslab.interop.export import export
    from abslab.interop.fuzzy_files import import_network

    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        shutil.copytree(saved_run, run)
        _damage(run, damage)
        out = Path(tmp) / "out"
        try:
            files = export(run, fmt, out)
        except AbslabError as exc:
            event("refused")
            msg = str(exc)
            assert "\n" not in msg.strip() or _names_a_field(msg), msg
            assert any(s in msg for s in ("signals", "source =", "run", "controller",
                                          "θ", "scenario", "plant", "road", "sim", "initial",
                                          "sensors", "invalid")), msg
            assert not out.exists() or not [p for p in out.iterdir()
                                            if not p.name.startswith(".")], msg
            return
        event("exported")
        # exported: every file is whole and reads back
        assert files and all(f.stat().st_size > 0 for f in files)
        if fmt in ("fll", "fis"):
            net = import_network(files[0])
            assert np.all(np.isfinite(net.theta))


def test_the_damage_fuzz_finds_refusals_and_exports(saved_run, tmp_path):
    # the property above is not vacuous: both of its branches happen
    from abslab.interop.export import export

    run = tmp_path / "run"
    shutil.copytree(saved_run, run)
    assert export(run, "fll", tmp_path / "ok")
    (run / "signals_manifest.json").write_text("{")
    with pytest.raises(AbslabError, match=r"signals_manifest\.json"):
        export(run, "fll", tmp_path / "bad")


# ---------------------------------------------------------------------------------------
# Gymnasium actions

actions = st.one_of(
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint8,
                                np.bool_, np.complex128, np.float16]),
               hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=3)),
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
    st.lists(st.floats(allow_nan=True), max_size=3), st.none(), st.text(max_size=4),
    st.booleans(), st.complex_numbers(), st.dictionaries(st.text(max_size=2), st.floats(),
                                                         max_size=2),
    st.lists(st.lists(st.floats(-2, 2), max_size=2), max_size=2))


@pytest.fixture(scope="module")
def env():
    import gymnasium as gym

    import abslab.interop.gym  # noqa: F401 - registers the envs

    e = gym.make("abslab/RigBraking-v0").unwrapped
    e.reset(seed=0)
    return e


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(actions)
def test_any_action_steps_or_gets_one_line(env, action):
    env.reset(seed=0)
    try:
        obs, reward, terminated, truncated, _ = env.step(action)
    except ConfigError as exc:
        event("refused")
        msg = str(exc)
        assert msg.startswith("action = ") and ": must be 1 real number in [-1, 1]" in msg
        assert "\n" not in msg
        return
    event("stepped")
    assert obs.shape == env.observation_space.shape and obs.dtype == env.observation_space.dtype
    assert np.all(np.isfinite(obs)) and math.isfinite(float(reward))
    assert isinstance(terminated, bool) and isinstance(truncated, bool)

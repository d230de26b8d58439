"""Issue 33, the third round of hardening: each case reproduced from its description.

Each test is the case's reproduction from the issue, written to fail before its fix.
"""

from __future__ import annotations

import copy
import sys
import textwrap
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from abslab import cli
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import builtin_dict, run_scenario

# --- 1. code runs only when asked -------------------------------------------------------

HOSTILE = [
    ("os:system", "command = 'touch {flag}'"),
    ("subprocess:run", "args = ['touch', '{flag}']"),
    ("builtins:__import__", "name = 'antigravity'"),
]


def _hostile_scenario(tmp_path: Path, obj: str, options: str) -> tuple[Path, Path]:
    flag = tmp_path / "PWNED"
    path = tmp_path / "evil.toml"
    path.write_text(builtin_dict_toml("paper-quarter-car-pid") + textwrap.dedent(f'''
        [controller]
        kind = "python"
        object = "{obj}"
        options = {{ {options.format(flag=flag)} }}
    '''))
    return path, flag


def builtin_dict_toml(name: str) -> str:
    """A built-in scenario's TOML without its controller table."""
    from abslab.workflows.scenarios import builtin_toml

    return builtin_toml(name).split("[controller]")[0]


@pytest.mark.parametrize(("obj", "options"), HOSTILE, ids=[h[0] for h in HOSTILE])
def test_a_scenario_file_runs_no_code_unless_allowed_and_then_only_a_controller(
        tmp_path, capsys, obj, options):
    # S: object = "os:system" with options = { command = "touch PWNED" } created PWNED
    path, flag = _hostile_scenario(tmp_path, obj, options)
    assert cli.main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--allow-python" in err and "nothing was imported" in err, err
    assert len(err.strip().splitlines()) == 1
    assert not flag.exists()
    # allowed, it is still no controller class nor a marked factory: refused before the call
    assert cli.main(["simulate", str(path), "--allow-python", "--out",
                     str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "neither a controller class nor a function marked @abslab.controller_factory" in err
    assert not flag.exists()


def test_a_study_and_a_presets_file_run_no_code_unless_allowed(tmp_path, capsys):
    # S: a study listing such a file as a base ran it and exited 0; so did a presets file of
    # the kind `abslab tune` writes, when a study named its preset
    path, flag = _hostile_scenario(tmp_path, *HOSTILE[0])
    study = tmp_path / "st.toml"
    study.write_text(f'name = "evil"\nbases = ["{path}"]\n')
    assert cli.main(["study", str(study), "--executor", "local", "--out",
                     str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "--allow-python" in err and not flag.exists()
    presets = tmp_path / "tuned.toml"
    presets.write_text(f'[evil]\nkind = "python"\nobject = "os:system"\n'
                       f'options = {{ command = "touch {flag}" }}\n')
    study.write_text('name = "evil2"\nbases = ["stop-20-dry-asphalt"]\n'
                     'controllers = ["evil"]\npresets = "tuned.toml"\n')
    assert cli.main(["study", str(study), "--executor", "local", "--out",
                     str(tmp_path / "s2")]) == 2
    err = capsys.readouterr().err
    assert "--allow-python" in err and not flag.exists()
    assert cli.main(["study", str(study), "--executor", "local", "--allow-python", "--out",
                     str(tmp_path / "s3")]) == 2
    assert "neither a controller class" in capsys.readouterr().err and not flag.exists()


def test_an_untrusted_module_is_not_even_imported(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "side_effect_mod", raising=False)
    monkeypatch.delenv("ABSLAB_ALLOW_PYTHON", raising=False)
    flag = tmp_path / "imported"
    (tmp_path / "side_effect_mod.py").write_text(
        f"import pathlib\npathlib.Path({str(flag)!r}).write_text('x')\n"
        "class C:\n    def reset(self, **kw): pass\n    def step(self, m): return 0.0\n")
    d = builtin_dict("stop-20-dry-asphalt")
    d["controller"] = {"kind": "python", "object": "side_effect_mod:C"}
    with pytest.raises(ConfigError, match=r"controller.object = 'side_effect_mod:C': a data "
                                          r"file may run Python code only when you allow it"):
        scenario_from_dict(d)
    assert not flag.exists() and "side_effect_mod" not in sys.modules
    # the API argument, the context manager and the environment's trusted list each allow it
    assert scenario_from_dict(d, allow_python=True).controller.object == "side_effect_mod:C"
    assert flag.exists()
    import abslab

    with abslab.allow_python():
        scenario_from_dict(d)
    monkeypatch.setenv("ABSLAB_ALLOW_PYTHON", "other_mod, side_effect_mod")
    scenario_from_dict(d)
    monkeypatch.setenv("ABSLAB_ALLOW_PYTHON", "other_mod")
    with pytest.raises(ConfigError, match="ABSLAB_ALLOW_PYTHON=side_effect_mod"):
        scenario_from_dict(d)


def test_only_controller_classes_and_marked_factories_are_named(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "factories_mod", raising=False)
    (tmp_path / "factories_mod.py").write_text(textwrap.dedent('''
        import abslab

        calls = []

        class Brake:
            def __init__(self, u=100.0):
                self.u = u
            def reset(self, **kw):
                pass
            def step(self, m):
                return self.u

        class NotAController:
            def __init__(self, **kw):
                calls.append("NotAController")

        def plain(**kw):
            calls.append("plain")
            return Brake()

        @abslab.controller_factory
        def marked(u=200.0):
            return Brake(u)
    '''))
    d = builtin_dict("stop-20-dry-asphalt")
    d["sim"]["t_max"] = 0.01
    for obj, ok in (("Brake", True), ("marked", True), ("plain", False),
                    ("NotAController", False)):
        d["controller"] = {"kind": "python", "object": f"factories_mod:{obj}"}
        if ok:
            res = run_scenario(copy.deepcopy(d), allow_python=True)
            assert res.status == "truncated", obj
        else:
            with pytest.raises(ConfigError, match=f"factories_mod:{obj}"):
                scenario_from_dict(d, allow_python=True)
    import factories_mod

    assert factories_mod.calls == []  # nothing refused was called
    assert np.isfinite(res["command"]).all()


# --- 4. run keys cover the code a controller runs ---------------------------------------


def test_editing_a_module_the_controller_imports_changes_the_run_key(tmp_path, monkeypatch):
    # S: only the named module's file was hashed, so a resumed study reused rows after an
    # imported helper changed
    from abslab.workflows.batch import scenario_key

    monkeypatch.syspath_prepend(str(tmp_path))
    for m in ("keyed_ctrl", "keyed_helper", "keyed_other", "keyed_pkg", "keyed_pkg.gains"):
        monkeypatch.delitem(sys.modules, m, raising=False)
    (tmp_path / "keyed_helper.py").write_text("GAIN = 100.0\n")
    (tmp_path / "keyed_other.py").write_text("def level():\n    return 1.0\n")
    (tmp_path / "keyed_pkg").mkdir()
    (tmp_path / "keyed_pkg" / "__init__.py").write_text("")
    (tmp_path / "keyed_pkg" / "gains.py").write_text("K = 2.0\n")
    (tmp_path / "keyed_ctrl.py").write_text(textwrap.dedent('''
        import json                       # the standard library: not the user's
        import numpy                      # an installed package: not the user's
        import keyed_helper
        from keyed_other import level
        from keyed_pkg import gains

        class C:
            def reset(self, **kw):
                pass
            def step(self, m):
                return keyed_helper.GAIN * level() * gains.K
    '''))
    d = builtin_dict("stop-20-dry-asphalt")
    d["controller"] = {"kind": "python", "object": "keyed_ctrl:C"}
    sc = scenario_from_dict(d, allow_python=True)
    from abslab.core.controllers.user import user_modules

    assert set(user_modules("keyed_ctrl")) == {"keyed_ctrl", "keyed_helper", "keyed_other",
                                               "keyed_pkg", "keyed_pkg.gains"}
    keys = {scenario_key(sc)}
    for f, text in (("keyed_helper.py", "GAIN = 101.0\n"),
                    ("keyed_other.py", "def level():\n    return 2.0\n"),
                    ("keyed_pkg/gains.py", "K = 3.0\n")):
        (tmp_path / f).write_text(text)
        key = scenario_key(sc)
        assert key not in keys, f
        keys.add(key)


def test_two_bases_with_the_same_scenario_name_are_refused(tmp_path):
    # S: two base files whose scenarios share a name were pooled into one summary row
    # (18.3 m and 10.4 m averaged to 14.37 m, exit 0)
    from abslab.workflows.study import expand, study_from_dict

    text = builtin_dict_toml("paper-quarter-car-pid").replace(
        'name = "paper-quarter-car-pid"', 'name = "same"')
    (tmp_path / "a.toml").write_text(text)
    (tmp_path / "b.toml").write_text(text.replace("speed = 20.0", "speed = 15.0"))
    st = study_from_dict({"name": "pooled", "bases": ["a.toml", "b.toml"],
                          "controllers": ["pid"]}, base_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"study.bases\[1\] = '.*b.toml': its scenario is "
                                          r"named 'same', as that of study.bases\[0\]"):
        expand(st)
    # a built-in name and a file of that name are the same clash
    st = study_from_dict({"name": "pooled", "bases": ["paper-quarter-car-pid", "a.toml"]},
                         base_dir=tmp_path)
    (tmp_path / "a.toml").write_text(text.replace('name = "same"',
                                                  'name = "paper-quarter-car-pid"'))
    with pytest.raises(ConfigError, match=r"study.bases\[1\]"):
        expand(st)


# --- 2. the car starts where the scenario says ------------------------------------------


def _car(name: str = "brake-in-turn-80") -> dict:
    from abslab.workflows.standard import vehicle_tests

    return copy.deepcopy(vehicle_tests()[name])


@pytest.mark.parametrize("speed", [32.0, 40.0])
def test_a_bend_too_fast_for_the_car_is_refused_with_its_limit_speed(speed):
    # S: `--set initial.speed=40` on brake-in-turn-80 started at v_car = 116.5 m/s (vx 40,
    # vy -109) and exited 0; 32 m/s started at 52.3
    d = _car()
    d["initial"]["speed"] = speed
    with pytest.raises(ConfigError, match=r"initial.speed = .*does not reach steady cornering"
                                          r".*limit speed is about √\(μ g R\) = 33.9 m/s"):
        run_scenario(scenario_from_dict(d))


def test_the_car_never_starts_above_its_initial_speed_and_corners_steadily():
    d = _car()
    res = run_scenario(scenario_from_dict(d))
    v0 = d["initial"]["speed"]
    assert res["v_car"][0] <= v0 * (1 + 1e-9)
    assert res["v_car"][0] > 0.999 * v0
    assert abs(res["yaw_rate"][0] * 100.0 / v0 - 1.0) < 0.05  # r = v / R at the start
    assert abs(res["vy"][0]) < 0.05 * v0


def test_a_bend_tighter_than_the_car_can_steer_is_refused(capsys, tmp_path):
    # S: path_radius = -0.5 started at 1,082 m/s with wheel loads 30 times the car's weight
    for radius in (-0.5, 0.001, 4.0):
        d = _car()
        d["plant"].setdefault("overrides", {})["path_radius"] = radius
        with pytest.raises(ConfigError, match=rf"path_radius = {radius:g}: a bend must have "
                                              r"\|path_radius\| >= 4.30 m"):
            scenario_from_dict(d)
    assert cli.main(["simulate", "brake-in-turn-80", "--set", "plant.overrides.path_radius=-0.5",
                     "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "path_radius = -0.5" in err and len(err.strip().splitlines()) == 1


def test_a_study_over_speed_on_a_bend_says_which_runs_cannot_corner(tmp_path):
    # S: a study over initial.speed put a 673 m "stop" into its summary as a normal row
    from abslab.workflows.study import run_study, study_from_dict

    st = study_from_dict({"name": "bend", "bases": ["brake-in-turn-80"],
                          "fixed": {"sim.t_max": 0.05},
                          "factors": [{"field": "initial.speed", "values": [20.0, 40.0]}]})
    df = run_study(st, tmp_path / "s", workers=1, executor="local", progress=False)
    fast = df[df["f:initial.speed"] == 40.0].iloc[0]
    assert fast["status"] == "error" and "steady cornering" in fast["reason"]
    assert df[df["f:initial.speed"] == 20.0].iloc[0]["status"] == "truncated"


def test_the_car_has_a_stiffness_check(capsys, tmp_path):
    # S: plant.overrides.J = 1e-3 on the car ran RK4 unstable (slip 0.865 at zero torque),
    # "truncated" with no reason; smaller values failed with a raw 25-number state vector
    for j in (1e-3, 1e-6):
        d = _car("car-stop-100-burckhardt-dry-asphalt")
        d["plant"].setdefault("overrides", {})["J"] = j
        with pytest.raises(ConfigError, match=r"plant: the slip dynamics are too stiff .* "
                                              r"fixed sub-steps: use sim.substeps ≥"):
            run_scenario(scenario_from_dict(d))
    # the fix it names works: enough sub-steps for J = 0.05 kg m² run the stop
    d = _car("car-stop-100-burckhardt-dry-asphalt")
    d["plant"].setdefault("overrides", {})["J"] = 0.05
    with pytest.raises(ConfigError, match=r"use sim.substeps ≥ (\d+)") as info:
        run_scenario(scenario_from_dict(d))
    import re

    need = int(re.search(r"sim.substeps ≥ ([\d,]+)", str(info.value)).group(1).replace(",", ""))
    d["sim"]["substeps"] = need
    d["sim"]["t_max"] = 0.5
    res = run_scenario(scenario_from_dict(d))
    assert res.status == "truncated" and np.all(np.isfinite(res["slip.fl"]))
    import gymnasium as gym

    import abslab.interop.gym  # noqa: F401

    d = _car("car-stop-100-burckhardt-dry-asphalt")
    d["plant"].setdefault("overrides", {})["J"] = 1e-3
    with pytest.raises(ConfigError, match="too stiff"):
        gym.make("abslab/CarBraking-v0", scenario=d).reset(seed=0)


# --- 3. FMUs that fail loudly -----------------------------------------------------------


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    import external

    external.module("pythonfmu")
    external.module("fmpy")
    external.executable("cc")
    from abslab.interop.export import export

    out = {}
    for case, name in (("rig", "paper"), ("car", "car-stop-100-burckhardt-dry-asphalt")):
        d = copy.deepcopy(builtin_dict("paper") if case == "rig" else _car(name))
        d["sim"]["t_max"] = 2.0
        folder = tmp_path_factory.mktemp(f"fmu-{case}")
        export(d, "fmu", folder)
        if case == "rig":
            export(d, "fmu-c", folder)
        out[case] = folder
    return out


def _probe(tmp_path, fmu: Path, cases: list[dict]) -> list[dict]:
    import json
    import subprocess

    (tmp_path / "cases.json").write_text(json.dumps(cases))
    driver = Path(__file__).with_name("fmu_driver.py")
    res = subprocess.run([sys.executable, str(driver), "probe", str(fmu),
                          str(tmp_path / "cases.json"), str(tmp_path / "probe.json")],
                         capture_output=True, text=True, timeout=600)
    assert (tmp_path / "probe.json").exists(), res.stderr[-2000:]
    return json.loads((tmp_path / "probe.json").read_text())


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_a_non_finite_command_into_a_plant_fmu_is_an_error_not_a_stop(fmus, tmp_path, bad):
    # S: a NaN or inf command into the car's or the rig's plant FMU set stopped = true at
    # 27 m/s and froze the state, every doStep OK and nothing logged
    value = float(bad)
    rig, car = fmus["rig"] / "AbslabPlant.fmu", fmus["car"] / "AbslabPlant.fmu"
    ts = 5e-4
    got = _probe(tmp_path, rig, [{"inputs": {"command": 0.0}, "steps": [ts, ts],
                                  "outputs": ["v_car", "stopped"]},
                                 {"inputs": {"command": value}, "steps": [ts],
                                  "outputs": ["v_car", "stopped"]}])
    assert [s["status"] for s in got[0]["steps"]] == ["ok", "ok"]
    step = got[1]["steps"][0]
    assert step["status"] == "error" and step["outputs"]["stopped"] is False
    assert f"command = {value!r}: must be a finite number" in got[1]["log"]
    wheels = {f"command.{w}": 0.0 for w in ("fl", "fr", "rl", "rr")}
    got = _probe(tmp_path, car, [{"inputs": wheels | {"command.rl": value}, "steps": [ts],
                                  "outputs": ["v_car", "stopped"]}])
    step = got[0]["steps"][0]
    assert step["status"] == "error" and step["outputs"]["stopped"] is False
    assert f"command.rl = {value!r}: must be a finite number" in got[0]["log"]


def test_a_doStep_longer_than_the_scenario_is_refused_by_every_fmu(fmus, tmp_path):
    # H: a native doStep of 1e9 s was accepted (2e12 samples)
    for name, inputs in (("AbslabPlant.fmu", {"command": 0.0}),
                         ("AbslabController.fmu", {"slip_ref": 0.2, "slip": 0.1}),
                         ("AbslabControllerC.fmu", {"slip_ref": 0.2, "slip": 0.1})):
        got = _probe(tmp_path, fmus["rig"] / name, [{"inputs": inputs, "steps": [1e9],
                                                     "outputs": ["command"]}])
        assert got[0]["steps"][0]["status"] == "error", name
        assert "longer than the scenario's t_max = 2 s (4,000 samples)" in got[0]["log"] \
            or "longer than the scenario's t_max = 2 s (4000 samples)" in got[0]["log"], name


def test_an_absurd_slip_never_makes_the_native_controller_output_nan(fmus, tmp_path):
    # S: one finite but absurd slip sample (1e200) made the native fmu-c controller output
    # NaN for ever with faults = 0 and every step OK
    ts = 5e-4
    outs = ["command", "faults"]
    for fmu in ("AbslabControllerC.fmu", "AbslabControllerCFrozen.fmu"):
        cases = [{"inputs": {"slip_ref": 0.2, "slip": bad}, "steps": [ts, ts],
                  "outputs": outs} for bad in (1e200, -1e200, 3.0, float("nan"))]
        for got in _probe(tmp_path, fmus["rig"] / fmu, cases):
            for s in got["steps"]:
                assert s["status"] == "warning", (fmu, got)
                assert np.isfinite(float(s["outputs"]["command"]))
            assert [s["outputs"]["faults"] for s in got["steps"]] == [1, 2]
            assert "outside [-1, 2] or not finite" in got["log"]
        # and a sane input after a failed one steps normally
        got = _probe(tmp_path, fmus["rig"] / fmu, [{"inputs": {"slip_ref": 0.2, "slip": 0.1},
                                                    "steps": [ts] * 3, "outputs": outs}])
        assert [s["status"] for s in got[0]["steps"]] == ["ok"] * 3
    # the Python controller FMU refuses the same inputs with an error naming them
    got = _probe(tmp_path, fmus["rig"] / "AbslabController.fmu",
                 [{"inputs": {"slip_ref": 0.2, "slip": 1e200}, "steps": [ts],
                   "outputs": ["command"]}])
    assert got[0]["steps"][0]["status"] == "error"
    assert "slip = 1e+200: must be a finite number in [-1, 2]" in got[0]["log"]


# --- 5. bounded memory ------------------------------------------------------------------


def test_a_traced_run_that_cannot_fit_in_memory_is_refused_with_its_estimate(monkeypatch):
    # H: a car run inside the 1e8-sample budget grew about 170 MB/s (about 110 signals;
    # 1e8 samples need ~40 GB on a 23 GB machine)
    import abslab.core.loop as loop

    d = _car("car-stop-100-burckhardt-dry-asphalt")
    d["sim"]["t_max"] = 50_000.0  # 1e8 samples
    sc = scenario_from_dict(d)
    import re

    with pytest.raises(ConfigError, match=r"sim.t_max: a traced run of the vehicle records "
                                          r"\d+ values per sample; its 100,000,000 samples "
                                          r"would need about") as info:
        run_scenario(sc)
    text = str(info.value)
    columns = int(re.search(r"records (\d+) values", text).group(1))
    assert columns > 100  # the car's four wheels, its body, the controllers' signals
    need = 2 * 8 * columns * 100_000_000 / 2**30  # twice the recording, 8 bytes a value
    assert f"would need about {need:.3g} GiB" in text
    assert run_scenario(sc, trace=False).status == "terminated"  # metrics only: nothing kept
    # the limit is the machine's: on a machine of 64 GiB a 100 s car run is traced
    d["sim"]["t_max"] = 100.0
    monkeypatch.setattr(loop, "physical_memory", lambda: 1 << 20)
    with pytest.raises(ConfigError, match=r"above 50% of this machine's memory \(512 KiB\)"):
        run_scenario(scenario_from_dict(d))
    monkeypatch.setattr(loop, "physical_memory", lambda: 64 << 30)
    assert run_scenario(scenario_from_dict(d)).status == "terminated"


def test_a_large_study_holds_its_keys_not_its_scenarios():
    # H: a study of draws = 1,000,000 grew 55 MB/s to 3.5 GB before any run started: every
    # run's validated scenario was held (about 3.5 kB each)
    import tracemalloc

    from abslab.workflows.study import expand, study_from_dict

    def study(n):
        return study_from_dict({"name": "big", "bases": ["stop-20-dry-asphalt"],
                                "controllers": ["pid"], "draws": n,
                                "factors": [{"field": "initial.speed", "dist": "uniform",
                                             "low": 15, "high": 25}]})

    expand(study(2))  # what it imports and caches once
    n = 10_000
    st = study(n)
    tracemalloc.start()
    runs = expand(st)
    held = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert len(runs) == n and held / n < 400, held / n  # bytes a run
    # a run built again is the validated one (its key), in order
    for i in (0, 1, n // 2, n - 1):
        assert runs[i].key == runs.keys[i] and runs[i].columns["draw"] == i
    assert [r.key for r in runs[:3]] == runs.keys[:3]
    speeds = [runs[i].scenario.initial.speed for i in range(5)]
    assert len(set(speeds)) == 5 and all(15 <= v <= 25 for v in speeds)


def test_a_map_builds_its_tasks_only_as_workers_free_up():
    from abslab.workflows.engine import Chunks
    from abslab.workflows.executors import IN_FLIGHT, LocalExecutor

    built = []

    class Lazy:
        keys: ClassVar[list[str]] = [f"k{i}" for i in range(400)]

        def __len__(self):
            return 400

        def __getitem__(self, i):
            built.append(i)
            return i

    chunks = Chunks(Lazy(), list(range(400)), 4)  # 100 tasks
    with LocalExecutor(workers=2) as ex:
        results = ex.map_unordered(_square_all, chunks)
        first = next(results)
        assert len(first) == 4
        # the tasks in flight (IN_FLIGHT a worker), and as many again taken as the first
        # finished: not all 100
        assert len(built) <= 2 * IN_FLIGHT * 2 * 4 < 400
        rest = list(results)
    assert sorted(x for r in [first, *rest] for x in r) == [i * i for i in range(400)]


def _square_all(xs):
    return [x * x for x in xs]


# --- 6. the traceback and the tune defect -----------------------------------------------


def test_the_car_stepper_records_what_simulate_records_and_callable_rewards_work():
    # T: any callable reward= on abslab/CarBraking-v0 failed on the first step with
    # IndexError: index 72 is out of bounds (the stepper's trace had no body columns)
    import gymnasium as gym

    import abslab.interop.gym  # noqa: F401
    from abslab.workflows.scenarios import build_stepper

    d = _car("brake-in-turn-80")
    d["sim"]["t_max"] = 0.2
    sc = scenario_from_dict(d)
    run = run_scenario(sc)
    st = build_stepper(sc)
    st.reset()
    wheels = ("fl", "fr", "rl", "rr")
    rows = []
    for k in range(run.n_samples):
        st.step([float(run[f"command.{w}"][k]) for w in wheels])
        rows.append(st.sample())
    assert {"vy", "yaw_rate", "heading", "steer"} <= set(rows[0])
    for name in rows[0]:
        assert np.array_equal([r[name] for r in rows], run[name]), name
    for env_id, key in (("abslab/CarBraking-v0", "vy"), ("abslab/QuarterCarBraking-v0", "slip")):
        seen: list[dict] = []
        env = gym.make(env_id, reward=lambda s, seen=seen, key=key:
                       seen.append(s) or -abs(s[key]))
        env.reset(seed=0)
        _, r, *_ = env.step(env.action_space.sample())
        assert np.isfinite(r) and r == -abs(seen[-1][key]), env_id


@pytest.mark.parametrize("actuator", ["hydraulic", "valves"])
def test_tune_runs_the_rule_based_kinds_on_the_valves(tmp_path, actuator):
    # T: `abslab tune --controllers rule_based` (or five_phase) errored in every trial
    # (tune's valves are torque mode), wrote tuned.toml anyway and ended with
    # `internal error: KeyError: 'stop_distance'`
    from abslab.workflows.tune import TuneConfig, tune

    cfg = TuneConfig(controllers=["rule_based"], trials=2, batch=2, actuator=actuator,
                     train=["stop-20-dry-asphalt"], holdout=["stop-20-compact-snow"],
                     holdout_draws=1)
    out = tune(cfg, tmp_path / "t", workers=1, executor="local", progress=False, say=None)
    log = pd_read(tmp_path / "t" / "trials.csv")
    assert (log["objective"] < 10.0).all()  # every trial stopped the car
    assert "rule_based_tuned" in out["tuned"]
    rows = pd_read(tmp_path / "t" / "holdout" / "runs.parquet")
    assert set(rows["status"]) == {"terminated"}


def test_a_tuning_whose_every_trial_errors_writes_nothing(tmp_path, monkeypatch):
    import abslab.workflows.engine as engine
    from abslab.workflows.tune import TuneConfig, tune

    def broken(index, item, *args, **kwargs):  # every run errors where it runs (here)
        return {"index": index, "name": item.name, "key": item.key, "status": "error",
                "reason": "RuntimeError: the rig is on fire"}, None

    monkeypatch.setattr(engine, "run_one", broken)
    cfg = TuneConfig(controllers=["pid"], trials=2, batch=2, train=["stop-20-dry-asphalt"],
                     holdout=["stop-20-compact-snow"], holdout_draws=1)
    with pytest.raises(ConfigError, match=r"tune.controllers: 'pid': every run of its 2 "
                                          r"trials errored, so nothing was tuned "
                                          r".*the rig is on fire"):
        tune(cfg, tmp_path / "t", workers=1, executor="local", progress=False, say=None)
    assert not (tmp_path / "t" / "tuned.toml").exists()


def pd_read(path: Path):
    import pandas as pd

    return pd.read_csv(path) if path.suffix == ".csv" else pd.read_parquet(path)


# --- 7. the weak cases ------------------------------------------------------------------


@pytest.fixture(scope="module")
def car_nf_run(tmp_path_factory):
    d = _car("car-stop-100-burckhardt-dry-asphalt")
    from abslab.workflows.standard import PRESETS

    d["controller"] = copy.deepcopy(PRESETS["quarter_car"]["neurofuzzy"])
    d["sim"]["t_max"] = 0.3
    folder = tmp_path_factory.mktemp("car-nf")
    res = run_scenario(scenario_from_dict(d))
    res.save(folder)
    return res, folder


def test_a_car_run_with_the_network_reports_and_exports_each_wheels_network(car_nf_run,
                                                                           tmp_path):
    # W: car runs with the neuro-fuzzy controller failed --html and every export with a
    # message that blamed the signals file abslab had just written
    from abslab.interop.export import export, load_source
    from abslab.reporting.html_report import run_report

    res, folder = car_nf_run
    page = run_report(res, tmp_path / "run.html").read_text()
    for w in ("fl", "fr", "rl", "rr"):
        assert f"What the {w} wheel&#x27;s network learned" in page or \
            f"What the {w} wheel's network learned" in page
    with pytest.raises(ConfigError, match=r"a car's run trains a network per wheel \(fl, fr, "
                                          r"rl, rr\); say which to export: --wheel fl"):
        export(folder, "fis", tmp_path / "x")
    with pytest.raises(ConfigError, match=r"wheel = 'front': this run has the wheels"):
        export(folder, "fis", tmp_path / "x", wheel="front")
    import json

    manifest = json.loads((folder / "signals_manifest.json").read_text())
    theta = np.array(manifest["vectors"]["ctrl.theta.rr"]["final"])  # after its last step
    assert np.allclose(theta, res.vectors["ctrl.theta.rr"][-1], rtol=0.05, atol=0.01)
    src = load_source(folder, wheel="rr")
    assert np.array_equal(src.theta, theta)  # the rear right wheel's network as trained
    assert not np.array_equal(load_source(folder, wheel="fl").theta, theta)
    files = export(folder, "fis", tmp_path / "x", wheel="rr")
    assert files[0].suffix == ".fis"
    with pytest.raises(ConfigError, match=r"wheel = 'fl': only a saved car run"):
        load_source("paper", wheel="fl")


def test_a_part_file_without_its_checksum_is_not_trusted(tmp_path):
    # W: a row-store part whose checksum metadata was removed was trusted
    import pyarrow.parquet as pq

    from abslab.workflows.store import RowStore

    rs = RowStore(tmp_path / "rows")
    rs.write([{"key": "a", "status": "terminated", "stop_distance": 10.0}])
    part = rs.parts()[0]
    table = pq.read_table(part)
    pq.write_table(table.replace_schema_metadata({}), part)
    with pytest.warns(RuntimeWarning, match=r"it has no checksum of its rows"):
        assert rs.keys() == set()
    assert not part.exists() and part.with_name(part.name + ".damaged").exists()


def test_a_link_planted_at_a_stores_folder_is_refused(tmp_path):
    # W (D): a link planted at a study's rows/ or compare's cells/ sent part files outside
    # --out
    from abslab.workflows.compare import compare
    from abslab.workflows.study import run_study, study_from_dict

    outside = tmp_path / "outside"
    outside.mkdir()
    for sub in ("study", "compare"):
        (tmp_path / sub).mkdir()
    (tmp_path / "study" / "rows").symlink_to(outside)
    (tmp_path / "compare" / "cells").symlink_to(outside)
    st = study_from_dict({"name": "l", "bases": ["stop-20-dry-asphalt"],
                          "fixed": {"sim.t_max": 0.01}})
    with pytest.raises(FileExistsError, match=r"a link \(to .*outside\), not a folder"):
        run_study(st, tmp_path / "study", workers=1, executor="local", progress=False)
    with pytest.raises(FileExistsError, match=r"a link \(to .*outside\), not a folder"):
        compare(tmp_path / "compare", tests=["stop-20-dry-asphalt"], controllers=["pid"],
                workers=1, progress=False)
    assert list(outside.iterdir()) == []


def test_parameters_that_would_be_ignored_are_refused():
    # W: accepted and ignored without a word
    d = builtin_dict("stop-20-dry-asphalt")
    d["road"]["segments"][0]["right"] = "rough-ice"
    with pytest.raises(ConfigError, match=r"road.segments\[0\].right = 'rough-ice': split μ "
                                          r"needs a plant with left and right wheels"):
        scenario_from_dict(d)
    for field, value, method in (("explore", 2.0, "rls"), ("tau_ref", 0.1, "rls"),
                                 ("climb", 2.0, "slope"), ("probe_depth", 0.2, "probe")):
        d = builtin_dict("stop-20-dry-asphalt")
        other = "probe" if method != "probe" else "rls"
        d["sensors"] = {"reference": "estimated",
                        "estimator": {"method": other, field: value}}
        with pytest.raises(ConfigError, match=rf"sensors.estimator.{field} = {value}: used by "
                                              rf"the {method}"):
            scenario_from_dict(d)
        d["sensors"]["estimator"]["method"] = method
        scenario_from_dict(d)  # its own method uses it
    d["sensors"] = {"estimator": {"slip_min": 0.3, "slip_max": 0.2}}
    with pytest.raises(ConfigError, match=r"slip_min = 0.3: must be below slip_max = 0.2"):
        scenario_from_dict(d)
    # a saved scenario lists every field at its default: it reads back
    sc = scenario_from_dict(builtin_dict("stop-20-dry-asphalt"))
    assert scenario_from_dict(sc.model_dump(mode="json")) == sc
    from abslab.workflows.compare import compare

    with pytest.raises(ValueError, match=r"surfaces = 'paper': the car runs its own tests"):
        compare(plant="vehicle", surfaces="paper")


def test_sensing_ideal_over_a_noisy_scenario_runs_ideal(tmp_path, capsys):
    # W: --sensing ideal over a scenario with noise and delay ran noisy while the manifest
    # said ideal
    import json

    path = tmp_path / "noisy.toml"
    path.write_text(builtin_dict_toml("paper-quarter-car-pid").replace(
        "[sim]", "[sensors]\nwheel_noise = 0.5\ndelay = 2\n\n[sim]").replace(
        "t_max = 10.0", "t_max = 0.2"))
    assert cli.main(["simulate", str(path), "--controller", "pid", "--sensing", "ideal",
                     "--out", str(tmp_path / "o")]) == 0
    m = json.loads((tmp_path / "o" / "signals_manifest.json").read_text())
    assert m["config"]["sensors"]["wheel_noise"] == 0.0
    assert m["config"]["sensors"]["delay"] == 0
    import pandas as pd

    df = pd.read_parquet(tmp_path / "o" / "signals.parquet")
    assert np.array_equal(df["omega_meas"], df["omega_wheel"])


def test_noise_has_an_upper_bound():
    d = builtin_dict("stop-20-dry-asphalt")
    d["sensors"] = {"wheel_noise": 1e9}
    with pytest.raises(ConfigError, match=r"sensors.wheel_noise = 1000000000.0: Input should "
                                          r"be less than or equal to 100"):
        scenario_from_dict(d)


def test_cc_may_carry_arguments(tmp_path, monkeypatch):
    # W: CC="gcc -O0" was refused as "not on PATH"
    import external
    from abslab.interop.export.fmu_native import compiler

    gcc = external.executable("gcc")
    monkeypatch.setenv("CC", "gcc -m64")
    assert compiler() == [gcc, "-m64"]
    monkeypatch.setenv("CC", "no-such-cc -O0")
    from abslab.errors import AbslabError

    with pytest.raises(AbslabError, match=r"'no-such-cc' \(from CC = 'no-such-cc -O0'\) is "
                                          r"not on PATH"):
        compiler()
    external.module("fmpy")
    monkeypatch.setenv("CC", "gcc -O0")  # the export's own -O2 comes after it
    from abslab.interop.export import export

    files = export("paper", "fmu-c", tmp_path / "fmu")
    assert files[0].name == "AbslabControllerC.fmu"


def test_a_controller_whose_init_raises_is_named(tmp_path, monkeypatch):
    # W: a Python controller class whose __init__ raised was reported as "no calibration
    # file", naming no controller
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "calib_mod", raising=False)
    (tmp_path / "calib_mod.py").write_text(textwrap.dedent('''
        class Calibrated:
            def __init__(self):
                open("/nonexistent/calibration.json")
            def reset(self, **kw):
                pass
            def step(self, m):
                return 0.0
    '''))
    d = builtin_dict("stop-20-dry-asphalt")
    d["controller"] = {"kind": "python", "object": "calib_mod:Calibrated"}
    with pytest.raises(ConfigError, match=r"controller.object = 'calib_mod:Calibrated': "
                                          r"building it with options \{\} raised "
                                          r"FileNotFoundError: .*calibration.json"):
        run_scenario(d, allow_python=True)


def test_a_killed_local_worker_is_said_in_one_line_and_nothing_is_lost(tmp_path, monkeypatch,
                                                                        capsys):
    # W: the local executor's killed worker ended in `internal error: BrokenProcessPool`
    from abslab.errors import WorkerLostError
    from abslab.workflows.batch import run_batch
    from abslab.workflows.store import RowStore

    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    (tmp_path / "killer_mod.py").write_text(textwrap.dedent('''
        import os, signal

        class Killer:
            def __init__(self, die=False):
                self.die = die
            def reset(self, **kw):
                pass
            def step(self, m):
                if self.die:
                    os.kill(os.getpid(), signal.SIGKILL)
                return 0.0
    '''))
    d = builtin_dict("stop-20-dry-asphalt")
    d["sim"]["t_max"] = 0.01
    items = [copy.deepcopy(d) | {"name": f"ok{i}", "seed": i} for i in range(3)]
    killer = copy.deepcopy(d) | {"name": "killer"}
    killer["controller"] = {"kind": "python", "object": "killer_mod:Killer",
                            "options": {"die": True}}
    with pytest.raises(WorkerLostError, match="a worker process died"):
        run_batch([*items, killer], workers=2, chunksize=1, store=tmp_path / "rows",
                  allow_python=True)
    assert len(RowStore(tmp_path / "rows").keys()) <= 3  # what finished is kept
    # the command line says it in one line and exits 1 (not bad input: 2)
    import argparse

    from abslab.cli import _run

    def lost(args):
        raise WorkerLostError("a worker process died (killed, or out of memory)")

    assert _run(argparse.Namespace(func=lost, debug=False), []) == 1
    assert capsys.readouterr().err == ("abslab: error: a worker process died (killed, or out "
                                       "of memory)\n")


def test_out_may_not_be_empty(capsys):
    for argv in (["simulate", "paper", "--out", ""], ["compare", "--out", " "],
                 ["study", "x.toml", "--out", ""]):
        with pytest.raises(SystemExit) as info:
            cli.main(argv)
        assert info.value.code == 2
        assert "argument --out: '" in capsys.readouterr().err


def test_a_controller_that_changes_its_modules_state_is_warned_about(tmp_path, monkeypatch):
    # W: a study that depended on --workers through a controller's module-level state ran
    # unwarned
    from abslab.workflows.batch import run_batch

    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "stateful_mod", raising=False)
    (tmp_path / "stateful_mod.py").write_text(textwrap.dedent('''
        RUNS = []

        class Counting:
            def reset(self, **kw):
                RUNS.append(1)  # the module's state: the next run starts elsewhere
            def step(self, m):
                return 100.0 * len(RUNS)
    '''))
    d = builtin_dict("stop-20-dry-asphalt")
    d["sim"]["t_max"] = 0.01
    d["controller"] = {"kind": "python", "object": "stateful_mod:Counting"}
    with pytest.warns(RuntimeWarning, match=r"changed their Python controller module's "
                                            r"global state"):
        run_batch([d, d | {"seed": 1}], workers=1, allow_python=True)


def test_a_python_controller_has_a_wall_limit_by_default(tmp_path, monkeypatch):
    # W: no default sim.wall_limit, so a Python controller that never returned hung a study
    import abslab.core.loop as loop

    monkeypatch.setattr(loop, "PYTHON_WALL_LIMIT", 0.5)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "forever_mod", raising=False)
    (tmp_path / "forever_mod.py").write_text(textwrap.dedent('''
        class Forever:
            def reset(self, **kw):
                pass
            def step(self, m):
                while True:
                    pass
    '''))
    d = builtin_dict("stop-20-dry-asphalt")
    d["controller"] = {"kind": "python", "object": "forever_mod:Forever"}
    res = run_scenario(d, allow_python=True)
    assert res.status == "failed"
    assert "0.5 s (the default for a controller stepped from Python; set sim.wall_limit)" \
        in res.reason

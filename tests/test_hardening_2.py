"""Issue 22, the second round of hardening: the cases fixed so far, each reproduced here.

Each test is the case's reproduction from the issue, failing before its fix.
"""

import json

import gymnasium as gym
import numpy as np
import pytest

import abslab.interop.gym
from abslab.core.controllers import Constant
from abslab.core.loop import simulate
from abslab.core.plants import IntecoRig
from abslab.core.roads import RoadProfile
from abslab.errors import ConfigError
from abslab.interop.export import export
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import builtin_dict, builtin_toml, get_scenario, run_scenario


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    run_scenario(get_scenario("paper")).save(folder)
    return folder


@pytest.mark.parametrize("fmt", ["c", "fll", "fis"])
def test_an_export_of_a_run_whose_theta_holds_nan_is_refused(saved_run, tmp_path, fmt):
    # S: exporting a run whose last θ holds NaN wrote `nan` into the C, FLL and FIS (exit 0)
    bad = tmp_path / "bad"
    bad.mkdir()
    for f in saved_run.iterdir():
        (bad / f.name).write_bytes(f.read_bytes())
    m = json.loads((bad / "signals_manifest.json").read_text())
    m["vectors"]["ctrl.theta"]["final"][3] = None  # NaN in JSON, as strict_json writes it
    (bad / "signals_manifest.json").write_text(json.dumps(m))
    with pytest.raises(ConfigError, match=r"θ holds a non-finite value .*sA0"):
        export(bad, fmt, tmp_path / "out")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_scenario_name_cannot_break_out_of_a_c_comment(tmp_path):
    # S: the name `x */ int abslab_injected(void) { return 42; } /*` closed the comment of
    # the generated header and injected code
    d = builtin_dict("paper")
    d["name"] = "x */ int abslab_injected(void) { return 42; } /*"
    files = export(d, "c", tmp_path)
    for f in files:
        assert "*/ int abslab_injected" not in f.read_text(), f.name
    import subprocess

    from external import executable

    obj = tmp_path / "x.o"
    src = next(f for f in files if f.name.endswith(".c") and f.name != "main.c"
               and "frozen" not in f.name)
    subprocess.run([executable("cc"), "-std=c99", "-c", "-o", str(obj), str(src)], check=True,
                   capture_output=True, timeout=120)
    symbols = subprocess.run(["nm", str(obj)], capture_output=True, text=True).stdout
    names = [line.split()[-1] for line in symbols.splitlines() if line.strip()]
    assert "abslab_injected" not in names and any(n.endswith("_step") for n in names)


@pytest.mark.parametrize("action", [
    None, "0.5", 1 + 2j, np.array([1 + 2j]), True, np.array([True]), np.zeros(2),
    np.zeros((1, 1, 2)), [], object()])
def test_gymnasium_actions_of_the_wrong_shape_or_type_get_one_line_errors(action):
    # W: actions of the wrong shape, None, complex, bool or a string were accepted silently
    env = gym.make("abslab/RigBraking-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"^action = .*: must be") as err:
        env.step(action)
    assert "\n" not in str(err.value)


def test_gymnasium_accepts_the_actions_it_should():
    env = abslab.interop.gym.BrakingEnv("paper")
    env.reset(seed=0)
    for a in (np.array([0.5]), np.array([0.5], np.float32), [0.5], (0.5,), 0.5,
              np.float64(0.5), np.array(0.5), np.array([[0.5]])):
        env.step(a)


@pytest.mark.parametrize(("kw", "msg"), [
    ({"t_max": 1e-4, "Ts": 5e-4}, r"t_max = 0.0001: must be at least Ts = 0.0005"),
    ({"speed": 1e155}, r"speed = 1e\+155: Input should be less than or equal to 150"),
])
def test_the_api_bounds_what_the_scenario_files_bound(kw, msg):
    # W: t_max < Ts accepted by simulate() (refused in a scenario file);
    # S: speed = 1e155 ran "truncated" with ½mv² overflowed
    args = {"speed": 20.0, "t_max": 1.0} | kw
    with pytest.raises(ConfigError, match=msg):
        simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), Constant(10.0), **args)


def test_a_scenario_file_gets_the_same_bounds():
    from abslab.workflows.config import scenario_from_dict

    d = builtin_dict("paper")
    d["sim"]["t_max"] = 1e-4
    with pytest.raises(ConfigError, match=r"sim.t_max = 0.0001: must be at least"):
        scenario_from_dict(d)
    d = builtin_dict("paper")
    d["initial"]["speed"] = 1e155
    with pytest.raises(ConfigError, match=r"initial.speed = 1e\+155: Input should be less "
                                          r"than or equal to 150"):
        scenario_from_dict(d)


@pytest.mark.parametrize(("study", "msg"), [
    # S: a factor field twice kept only the first (both runs identical)
    ({"bases": ["paper"], "factors": [{"field": "seed", "values": [1, 2]},
                                       {"field": "seed", "values": [3]}]},
     r"factors\[1\].field = 'seed': appears twice \(first as item 0\)"),
    # S: two bases of one name were pooled into one summary row
    ({"bases": ["paper", "paper"]}, r"bases\[1\] = 'paper': appears twice"),
    ({"bases": ["paper"], "controllers": ["pid", "pid"]},
     r"controllers\[1\] = 'pid': appears twice"),
])
def test_a_study_with_duplicates_is_refused(study, msg):
    from abslab.workflows.study import study_from_dict

    with pytest.raises(ConfigError, match=msg):
        study_from_dict(study)


def test_a_seed_factor_that_is_no_integer_is_refused_not_truncated():
    # S: a seed factor of 1.2 / 1.9 was truncated by int() (a scenario file refuses 1.2)
    from abslab.workflows.study import expand, study_from_dict

    st = study_from_dict({"bases": ["paper"], "factors": [{"field": "seed",
                                                             "values": [1.2, 1.9]}]})
    with pytest.raises(ConfigError, match=r"seed = 1.2: must be an integer"):
        expand(st)
    ok = expand(study_from_dict({"bases": ["paper"],
                                 "factors": [{"field": "seed", "values": [1.0, 2]}]}))
    assert [r.scenario.seed for r in ok] == [1, 2]


def test_workers_beyond_the_machine_are_refused():
    # H: --workers 100000 was accepted (no worker started in 90 s, the client grew 8 MB/s)
    import os

    from abslab.workflows.executors import _check_workers, max_workers

    assert max_workers() == 4 * (os.cpu_count() or 1)
    assert _check_workers(max_workers()) == max_workers()
    with pytest.raises(ConfigError, match=r"workers = 100000: must be at most \d+ \(4 per core"):
        _check_workers(100_000)


def test_the_local_clusters_dashboard_listens_on_loopback_only():
    # W: the LocalCluster's HTTP dashboard listened on all interfaces, unauthenticated
    import external

    external.module("distributed")
    from abslab.workflows.executors import DaskExecutor

    with DaskExecutor(workers=1) as ex:
        info = ex.client.scheduler_info()
        assert info["address"].startswith("tcp://127.0.0.1:")
        link = ex.client.dashboard_link
        assert link is None or "127.0.0.1" in link


class _Short(Constant):
    """A Python controller whose signals() gives fewer values than its signal_names."""

    name = "short"
    signal_names = ("a", "b", "c")

    def step(self, m):
        return 10.0

    def signals(self):
        return [1.0]


class _Huge(Constant):
    name = "huge"
    signal_names = ()

    def step(self, m):
        return 10 ** 400


def test_a_python_controller_with_too_few_signals_fails_the_run():
    # S: signals() returning fewer values than signal_names was broadcast into every column
    r = simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), _Short(10.0), speed=20.0,
                 t_max=0.1, compiled=False)
    assert r.status == "failed" and "signals() returned 1 values for its 3" in r.reason


def test_a_command_beyond_any_double_fails_the_run_with_its_samples():
    # T: a Python controller returning 10**400 raised OverflowError out of simulate
    r = simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), _Huge(10.0), speed=20.0,
                 t_max=0.1, compiled=False)
    assert r.status == "failed" and "non-finite" in r.reason


def test_a_negative_seed_gets_a_message_that_names_it():
    # W: NumPy's "expected non-negative integer" for a negative seed
    with pytest.raises(ConfigError, match=r"seed = -1: must be an integer >= 0"):
        simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), Constant(10.0),
                 speed=20.0, seed=-1)
    with pytest.raises(ConfigError, match=r"seed = 1.5: must be an integer >= 0"):
        simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), Constant(10.0),
                 speed=20.0, seed=1.5)


def test_an_interrupt_without_a_message_says_interrupted(monkeypatch, capsys):
    # W: the empty line "abslab: " after SIGINT
    from abslab import cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "cmd_scenarios", interrupted)  # the parser takes it when built
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err.strip() == "abslab: interrupted"




@pytest.mark.parametrize("kind", ["fifo", "dev_zero", "link_to_urandom", "too_big"])
def test_scenario_and_network_files_must_be_regular_and_small(tmp_path, kind):
    # H: a scenario that is a FIFO blocked for ever; /dev/zero, a link to /dev/urandom or a
    # network file linked to /dev/zero were read without a size limit
    import os

    from abslab.interop.fuzzy_files import import_network
    from abslab.workflows.config import load_toml

    scen, net = tmp_path / "s.toml", tmp_path / "n.fis"
    if kind == "fifo":
        os.mkfifo(scen)
        os.mkfifo(net)
    elif kind == "dev_zero":
        scen.symlink_to("/dev/zero")
        net.symlink_to("/dev/zero")
    elif kind == "link_to_urandom":
        scen.symlink_to("/dev/urandom")
        net.symlink_to("/dev/urandom")
    else:
        scen.write_bytes(b"#" * (2 << 20))
        net.write_bytes(b"%" * (2 << 20))
    why = "above the limit" if kind == "too_big" else "not a regular file"
    with pytest.raises(ConfigError, match=why):
        load_toml(scen)
    with pytest.raises(ConfigError, match=why):
        import_network(net)


def test_a_deeply_nested_toml_gets_one_line():
    # W: a RecursionError reported as an "internal error" for a deeply nested TOML
    import tempfile
    from pathlib import Path

    from abslab.workflows.config import read_toml

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "deep.toml"
        p.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
        with pytest.raises(ConfigError, match=r"nested too deeply"):
            read_toml(p)


@pytest.mark.parametrize("address", ["nonsense", "tcp://", "udp://x:1"])
def test_a_bad_scheduler_address_names_the_option(address):
    # W: Dask's own messages for a bad --scheduler address, not naming the option
    import external

    external.module("distributed")
    from abslab.workflows.executors import DaskExecutor

    with pytest.raises(ConfigError, match=rf"^scheduler = '{address}': not an address "
                                          r"\(expected tcp://HOST:PORT\)"), \
            DaskExecutor(scheduler=address):
        pass


def test_a_saturated_command_is_said(tmp_path, capsys):
    # W: 1e12 N m clamped to the rig's 100 N m on every sample was reported as a normal run
    from abslab import cli
    from abslab.core.metrics import command_saturation

    assert cli.main(["simulate", "paper", "--controller", "constant", "--set",
                     "controller.value=1e12", "--out", str(tmp_path / "a")]) == 0
    assert "saturated  100.0 % of samples clamped to [0, 100]: 100.0 % above 100, the " \
           "brake's limit" in capsys.readouterr().out
    # the paper's headline run: the scheme's releases (issue 32: said without what or why)
    assert cli.main(["simulate", "paper", "--out", str(tmp_path / "p")]) == 0
    assert "saturated  2.4 % of samples clamped to [0, 100]: 2.4 % below 0, a release, " \
           "which a brake gives as no torque" in capsys.readouterr().out
    r = run_scenario(get_scenario("relay-demo"))
    assert command_saturation(r) == 0.0


def test_an_export_of_a_damaged_run_folder_names_the_file(saved_run, tmp_path):
    # W: pyarrow FieldRef messages of 1,500 characters naming no file
    import pyarrow as pa
    import pyarrow.parquet as pq

    bad = tmp_path / "bad"
    bad.mkdir()
    m = json.loads((saved_run / "signals_manifest.json").read_text())
    del m["vectors"]["ctrl.theta"]["final"]  # an old run: θ from the signals' last row
    (bad / "signals_manifest.json").write_text(json.dumps(m))
    pq.write_table(pa.table({"t": [0.0, 1.0]}), bad / "signals.parquet")
    with pytest.raises(ConfigError) as err:
        export(bad, "fll", tmp_path / "out")
    msg = str(err.value)
    assert "signals.parquet cannot be read as this run's signals" in msg and len(msg) < 400
    (bad / "signals_manifest.json").write_text("{not json")
    with pytest.raises(ConfigError, match=r"signals_manifest.json': not a readable manifest"):
        export(bad, "fll", tmp_path / "out")
    (bad / "signals_manifest.json").write_text("{}")
    with pytest.raises(ConfigError, match=r"the manifest has no scenario \('config'\)"):
        export(bad, "fll", tmp_path / "out")


def test_a_link_planted_at_the_old_temporary_name_is_not_followed(tmp_path):
    # D: atomic_write used the predictable .NAME.PID.tmp: a symlink planted there made a run
    # overwrite a file outside --out
    import os

    from abslab.core.result import atomic_write

    outside = tmp_path / "outside.txt"
    outside.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    target = out / "signals_manifest.json"
    (out / f".{target.name}.{os.getpid()}.tmp").symlink_to(outside)
    atomic_write(target, lambda tmp: tmp.write_text("{}"))
    assert outside.read_text() == "precious" and target.read_text() == "{}"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [target.name, f".{target.name}.{os.getpid()}.tmp"])  # ours gone, the link left


def test_outputs_get_the_mode_of_any_new_file_not_owner_only(tmp_path):
    # (found after issue 22) mkstemp's files are 0600: every run's signals, manifest, plot,
    # export and FMU became unreadable to other users (and to a web server serving them)
    import stat

    from abslab.core.result import atomic_write, commit_files

    reference = tmp_path / "reference.txt"
    reference.write_text("x")  # made as this process makes any file: 0666 less the umask
    want = stat.S_IMODE(reference.stat().st_mode)
    atomic_write(tmp_path / "a.txt", lambda tmp: tmp.write_text("a"))
    commit_files(tmp_path, {"b.txt": lambda tmp: tmp.write_text("b"),
                            "c.txt": lambda tmp: tmp.write_text("c")}, tag="bc")
    res = simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), Constant(10.0),
                   speed=20.0, t_max=0.01)
    saved = res.save(tmp_path / "run")
    exported = export(builtin_dict("paper"), "c", tmp_path / "c")
    for p in [tmp_path / "a.txt", tmp_path / "b.txt", tmp_path / "c.txt", *saved, *exported]:
        assert stat.S_IMODE(p.stat().st_mode) == want, p.name


def test_a_killed_writers_temporary_file_is_removed_by_the_next_write(tmp_path):
    # D: a killed save left its temp file behind for good
    import subprocess
    import sys

    from abslab.core.result import TMP_SUFFIX, atomic_write

    target = tmp_path / "signals.csv"
    target.write_text("old")
    code = ("import os, sys, pathlib\n"
            "from abslab.core.result import atomic_write\n"
            "def write(tmp):\n"
            "    tmp.write_text('half')\n"
            "    os.kill(os.getpid(), 9)\n"
            f"atomic_write(pathlib.Path({str(target)!r}), write)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert res.returncode == -9
    left = list(tmp_path.glob(f"*{TMP_SUFFIX}"))
    assert len(left) == 1 and target.read_text() == "old"  # the old file, whole
    atomic_write(target, lambda tmp: tmp.write_text("new"))
    assert target.read_text() == "new" and not list(tmp_path.glob(f"*{TMP_SUFFIX}"))


def test_an_fmu_export_is_put_in_place_whole(tmp_path, monkeypatch):
    # D: the FMU export was not atomic across file systems: a good AbslabPlant.fmu was
    # replaced by a half-written, non-zip file
    import shutil
    import zipfile

    import abslab.interop.export.fmu_xml as fmu

    built = tmp_path / "built.fmu"
    with zipfile.ZipFile(built, "w") as z:
        z.writestr("modelDescription.xml", "<x/>")
    target = tmp_path / "out" / "AbslabPlant.fmu"
    target.parent.mkdir()
    shutil.copyfile(built, target)
    good = target.read_bytes()

    def dies(src, dst):
        with open(dst, "wb") as f:
            f.write(b"PK\x03")  # a few bytes, then the process "dies"
        raise KeyboardInterrupt

    monkeypatch.setattr(fmu.shutil, "copyfile", dies)
    with pytest.raises(KeyboardInterrupt):
        fmu.move_into_place({"AbslabPlant.fmu": built}, target.parent, "fmu")
    assert target.read_bytes() == good and zipfile.is_zipfile(target)
    assert sorted(p.name for p in target.parent.iterdir()) == ["AbslabPlant.fmu"]


def test_a_held_out_study_too_large_is_refused_before_the_tuning(tmp_path, monkeypatch):
    # W: a held-out study over max_runs was refused only after the whole tuning ran
    import abslab.workflows.tune as tune_mod
    from abslab.workflows.tune import TuneConfig, tune

    def no_tuning(*a, **k):  # the tuning must not start
        raise AssertionError("the tuning ran")

    monkeypatch.setattr(tune_mod, "prepare_output_dir", no_tuning)
    cfg = TuneConfig(holdout_draws=100_000)
    with pytest.raises(ConfigError, match=r"tune.holdout_draws = 100,000: the held-out study "
                                          r"would be [\d,]+ runs .* above the limit of "
                                          r"1,000,000"):
        tune(cfg, tmp_path / "t", progress=False)


def test_a_warning_is_one_line_without_an_internal_path(monkeypatch, capsys):
    # W: compare's torn-line warning was two lines of Python warnings with an internal path
    import warnings

    from abslab import cli

    def warns(args):
        warnings.warn("cells/part-1.jsonl: not a readable part file (JSONDecodeError: "
                      "torn line)\n  recomputed", stacklevel=1)
        return 0

    monkeypatch.setattr(cli, "cmd_scenarios", warns)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert cli.main(["scenarios"]) == 0
    err = capsys.readouterr().err
    assert err == ("abslab: warning: cells/part-1.jsonl: not a readable part file "
                   "(JSONDecodeError: torn line) recomputed\n")


def test_a_second_writer_of_an_output_folder_is_refused_naming_the_holder(tmp_path):
    # S: two studies started at once on the same --out both exited 0 with no lock: rows/
    # held 630 rows for 360 keys
    import subprocess
    import sys
    import time

    from abslab.core.result import output_lock
    from abslab.errors import AbslabError
    from abslab.workflows.compare import compare

    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c",
                               "import sys, time, pathlib\n"
                               "from abslab.core.result import output_lock\n"
                               f"with output_lock(pathlib.Path({str(out)!r}), 'study'):\n"
                               "    print('held', flush=True)\n"
                               "    time.sleep(60)\n"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(AbslabError, match=rf"another abslab is writing this folder \(pid "
                                              rf"{holder.pid}, study: .*give this compare "
                                              r"another --out"):
            compare(out, tests=["stop-20-dry-asphalt"], controllers=["pid"], workers=1,
                    progress=False)
        # (found after issue 22) tune wrote its holdout/rows store unlocked too
        from abslab.workflows.tune import TuneConfig, tune

        with pytest.raises(AbslabError, match=r"another abslab is writing this folder .*give "
                                              r"this tune another --out"):
            tune(TuneConfig(controllers=["pid"], trials=2), out, executor="local",
                 progress=False, say=None)
        assert not (out / "holdout").exists()
    finally:
        holder.kill()
        holder.wait()
    time.sleep(0.1)
    with output_lock(out, "compare"):  # the killed holder's lock went with it
        pass


def test_a_failing_study_leaves_the_previous_study_json(tmp_path):
    # D: a failing second study overwrote the first study's study.json before it failed
    from abslab.workflows.study import run_study, study_from_dict

    out = tmp_path / "out"
    out.mkdir()
    (out / "study.json").write_text('{"name": "the first"}')
    bad = study_from_dict({"bases": ["paper"], "factors": [{"field": "sim.Ts",
                                                             "values": [-1.0]}]})
    with pytest.raises(ConfigError, match=r"give an invalid scenario"):
        run_study(bad, out, executor="local", workers=1, progress=False)
    assert (out / "study.json").read_text() == '{"name": "the first"}'


def test_a_part_file_whose_value_changed_is_recomputed_with_a_warning(tmp_path):
    # S: a bit flipped in a part file's value resumed with no warning (212.80 m, not 187.09)
    import pyarrow.parquet as pq

    from abslab.workflows.store import RowStore

    store = RowStore(tmp_path / "rows")
    store.write([{"key": "a", "stop_distance": 187.09}, {"key": "b", "stop_distance": 20.0}])
    assert store.keys() == {"a", "b"}
    part = store.parts()[0]
    table = pq.read_table(part)
    meta = table.schema.metadata
    flipped = table.set_column(1, "stop_distance", [[212.80, 20.0]])
    pq.write_table(flipped.replace_schema_metadata(meta), part)  # same checksum, new value
    with pytest.warns(RuntimeWarning, match=rf"{part.name}: not a readable part file .*do not "
                                            r"match the checksum.*its runs are run again"):
        assert store.keys() == set()
    assert (part.parent / (part.name + ".damaged")).exists()


def test_a_changed_network_file_changes_the_run_key(tmp_path):
    # S: a scenario whose network file changed resumed with the old rows
    from abslab.interop.export import to_fis
    from abslab.workflows.config import scenario_from_dict
    from abslab.workflows.engine import run_key
    from test_export_fuzzy import trained_like

    fis = tmp_path / "net.fis"
    fis.write_text(to_fis(trained_like(3)))
    d = builtin_dict("paper")
    d["controller"]["network"] = {"initial": str(fis)}
    first = run_key(scenario_from_dict(d))
    assert run_key(scenario_from_dict(d)) == first  # the same file: the same key
    fis.write_text(to_fis(trained_like(4)))
    second = run_key(scenario_from_dict(d))
    assert second != first
    # the digest is cached by path, inode, size and mtime: an edit of the same size, one
    # second later, is still seen
    import os

    text = fis.read_text()
    i = next(i for i, c in enumerate(text) if c.isdigit() and c != "9")
    fis.write_text(text[:i] + str(int(text[i]) + 1) + text[i + 1:])
    st = fis.stat()
    os.utime(fis, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    assert run_key(scenario_from_dict(d)) not in (first, second)


def test_a_huge_grid_is_refused_from_its_size_before_it_is_built():
    # H: a 1e9-point grid was materialised (5.3 GB in 65 s) before the max_runs check
    import tracemalloc

    from abslab.workflows.study import expand, study_from_dict

    st = study_from_dict({"bases": ["paper"], "factors": [
        {"field": f"plant.overrides.{k}", "values": list(range(1000))}
        for k in ("d1", "d2", "b1")]})
    tracemalloc.start()
    with pytest.raises(ConfigError, match=r"study: 1,000,000,000 runs, above study.max_runs"):
        expand(st)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 50e6  # nothing of the grid was built (it took 5.3 GB)


def test_a_plant_too_stiff_for_the_sub_step_cap_is_refused_not_run_unstable():
    # S: `--set plant.overrides.J=1e-6` on the quarter car ran "truncated" with no reason: RK4
    # needed 100,756 sub-steps per sample, was capped at 10,000 (h·k = 20) and no guard noticed
    from abslab.core.plants.core import MAX_SUBSTEPS, check_stiffness
    from abslab.core.stepping import Stepper
    from abslab.workflows.scenarios import build_plant, build_road

    d = builtin_dict("paper-quarter-car")
    d["plant"]["overrides"] = {"J": 1e-6}
    sc = get_scenario("paper-quarter-car").model_validate(d)
    plant, road = build_plant(sc), build_road(sc)
    with pytest.raises(ConfigError, match=r"too stiff for Ts = 0.0005 s: .* 16,120,872 sub-steps "
                                          r".* above the cap of 10,000; use a heavier wheel"):
        simulate(plant, road, Constant(100.0), speed=20.0)
    with pytest.raises(ConfigError, match="too stiff"):  # the Gymnasium envs' stepper too
        Stepper(plant, road, speed=20.0)
    with pytest.raises(ConfigError, match="too stiff"):
        run_scenario(sc)
    # the boundary: the check passes exactly where the sub-steps at v_stop fit under the cap
    # (need ∝ 1/v_stop), and suggests the v_stop that would fit when it is below the speed
    d["plant"]["overrides"] = {"J": 0.05}
    sc = get_scenario("paper-quarter-car").model_validate(d)
    plant, road = build_plant(sc), build_road(sc)
    check_stiffness(plant, road.kernel(), 5e-4, 0.5, 20.0)
    with pytest.raises(ConfigError, match=r"or sim.v_stop ≥ 0.0\d+ m/s") as exc:
        check_stiffness(plant, road.kernel(), 5e-4, 0.01, 20.0)
    need = int(str(exc.value).split("needs ")[1].split(" sub-steps")[0].replace(",", ""))
    v_ok = 0.01 * need / MAX_SUBSTEPS
    check_stiffness(plant, road.kernel(), 5e-4, v_ok * 1.001, 20.0)
    # the built-in scenarios all pass
    from abslab.workflows.scenarios import builtin_names

    for name in builtin_names():
        s = get_scenario(name)
        check_stiffness(build_plant(s), build_road(s).kernel(), s.sim.Ts, s.sim.v_stop,
                        s.initial.speed)


class _Hangs:
    """A Python controller whose 50th call never returns, even through ``except Exception``."""

    def __init__(self, swallow: bool = False) -> None:
        self.n = 0
        self.swallow = swallow

    def reset(self, **kw):
        self.n = 0

    def step(self, m):
        self.n += 1
        while self.n >= 50:
            try:
                sum(range(1000))
            except Exception:  # a broad handler of the controller's own
                if not self.swallow:
                    raise
        return 10.0


@pytest.mark.parametrize("swallow", [False, True])
def test_a_python_controller_that_never_returns_fails_at_the_wall_limit(swallow):
    # H: a Python controller that never returns hung simulate (no per-run time limit)
    import time

    # compiled first: the limit counts compiling too, and it would end this run at sample 1
    simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), Constant(1.0), speed=20.0,
             t_max=0.01, compiled=False)
    t0 = time.monotonic()
    res = simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), _Hangs(swallow),
                   speed=20.0, wall_limit=1.0)
    took = time.monotonic() - t0
    assert res.status == "failed" and "wall-clock limit (sim.wall_limit) at t = " in res.reason
    assert res.reason.endswith(": 1 s")
    assert res.n_samples == 49  # the samples before the hung call are kept
    assert 1.0 <= took < 5.0
    # nothing is left pending in this thread: later code runs undisturbed
    s = 0
    for i in range(2_000_000):
        s += i
    assert s == 1999999000000


def test_a_slow_python_controller_stops_before_the_sample_past_its_limit():
    import time

    class Slow(_Hangs):
        def step(self, m):
            time.sleep(0.01)
            return 10.0

    res = simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), Slow(), speed=20.0,
                   wall_limit=0.3)
    assert res.status == "failed" and "wall_limit" in res.reason
    assert 10 <= res.n_samples <= 31
    # the limit is checked like the scenario file's: one line naming it
    with pytest.raises(ConfigError, match=r"sim.wall_limit = -1: .*greater than 0"):
        simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), Slow(), speed=20.0,
                 wall_limit=-1)


def test_a_scenario_and_a_study_run_fail_at_the_wall_limit(tmp_path, monkeypatch):
    # H: ... and hung batch workers and study tasks; the scenario's sim.wall_limit bounds them
    import sys
    import textwrap

    (tmp_path / "hangs_mod.py").write_text(textwrap.dedent('''
        class Hangs:
            def reset(self, **kw):
                pass
            def step(self, m):
                while True:
                    pass
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "hangs_mod", raising=False)
    d = builtin_dict("paper")
    d["controller"] = {"kind": "python", "object": "hangs_mod:Hangs"}
    d["sim"]["wall_limit"] = 0.5
    from abslab.workflows.batch import simulate_batch

    res = run_scenario(d, allow_python=True)
    assert res.status == "failed" and "wall_limit" in res.reason and res.n_samples == 0
    batch = simulate_batch([d, d | {"name": "again"}], workers=2, allow_python=True)
    assert [r["status"] for r in batch.rows] == ["failed", "failed"]
    assert all("wall_limit" in r["reason"] for r in batch.rows)


def test_a_study_whose_runs_all_errored_summarises_and_completes_once_fixed(tmp_path,
                                                                           monkeypatch):
    # W: a study whose runs all errored crashed its summary (KeyError: 'command_tv_per_s')
    # and stayed un-completable after the cause was fixed (error rows counted as done)
    import sys
    import textwrap

    from abslab.workflows.store import RowStore
    from abslab.workflows.study import run_study, study_from_dict

    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "later_mod", raising=False)
    # a controller that fails where it runs, not where the study is read: it needs a file
    (tmp_path / "later_mod.py").write_text(textwrap.dedent('''
        import pathlib
        class Brake:
            def __init__(self):
                self.u = float(pathlib.Path(__file__).with_name("later.flag").read_text())
            def reset(self, **kw):
                pass
            def step(self, m):
                return self.u
    '''))
    base = tmp_path / "later.toml"
    base.write_text('name = "later"\n[road]\nsegments = [{ surface = "rig", start = 0.0 }]\n'
                    '[initial]\nspeed = 20.0\n[sim]\nt_max = 0.05\n'
                    '[controller]\nkind = "python"\nobject = "later_mod:Brake"\n')
    st = study_from_dict({"name": "errs", "bases": [str(base)], "draws": 1,
                          "factors": [{"field": "seed", "values": [1, 2, 3]}]})
    out = tmp_path / "study"
    df = run_study(st, out, workers=1, executor="local", progress=False, allow_python=True)
    assert list(df["status"]) == ["error"] * 3
    assert "later.flag" in df["reason"].iloc[0]
    assert "3 did not complete" in (out / "summary.md").read_text()
    # the cause fixed (the file is there; the code and so the keys unchanged): the resumed
    # study runs the three again
    (tmp_path / "later.flag").write_text("5.0")
    df = run_study(st, out, workers=1, executor="local", progress=False, allow_python=True)
    assert list(df["status"]) == ["truncated"] * 3
    assert np.isfinite(df["command_tv_per_s"]).all()
    assert "0 did not complete" in (out / "summary.md").read_text()
    store = RowStore(out / "rows")
    assert len(store.read()) == 3 and set(store.read()["status"]) == {"truncated"}
    # and once done, a third run resumes everything
    again = run_study(st, out, workers=1, executor="local", progress=False,
                     allow_python=True)
    assert len(RowStore(out / "rows").parts()) == len(store.parts())
    assert list(again["status"]) == ["truncated"] * 3


def test_a_study_value_error_is_said_once_not_per_union_branch(tmp_path):
    # W: a study-file value error was repeated for four union branches behind an "invalid
    # scenario:" prefix
    from abslab.workflows.study import study_from_dict

    with pytest.raises(ConfigError) as exc:
        study_from_dict({"bases": ["paper"], "factors": [{"field": "seed",
                                                          "values": [{"a": 1}]}]})
    assert str(exc.value) == ("study.factors[0].values[0] = {'a': 1}: must be a number, an "
                              "integer, a string or a boolean")
    with pytest.raises(ConfigError) as exc:
        study_from_dict({"bases": ["paper"], "draws": 0,
                         "fixed": {"sim.t_max": None}})
    msg = str(exc.value)
    assert msg.startswith("invalid study:\n") and "invalid scenario" not in msg
    assert msg.count("sim.t_max") == 1 and "study.draws = 0" in msg
    # two fields that are wrong are two lines, not merged as if they were union branches
    # (the fuzz suite found `name = 0.0` and `description = 0.0` said as " = 0.0: must be
    # or a string")
    d = builtin_dict("paper")
    d["name"], d["description"] = 0.0, 0.0
    from abslab.workflows.config import scenario_from_dict

    with pytest.raises(ConfigError) as exc:
        scenario_from_dict(d)
    assert str(exc.value) == ("invalid scenario:\n  name = 0.0: Input should be a valid string"
                              "\n  description = 0.0: Input should be a valid string")
    # a base that is no valid scenario: its lines once, without a second header
    base = tmp_path / "b.toml"
    base.write_text('name = "b"\n[sim]\nt_max = 1.0\n')
    with pytest.raises(ConfigError) as exc:
        from abslab.workflows.study import expand

        expand(study_from_dict({"bases": [str(base)]}))
    msg = str(exc.value)
    assert msg.count("invalid scenario") == 1 and msg.startswith(f"base {base} (controller "
                                                                 "its own, draw 0) is an "
                                                                 "invalid scenario: road:")
    assert "\n" not in msg


@pytest.mark.slow  # starts a Dask cluster
def test_ctrl_c_on_a_study_prints_one_line(tmp_path):
    # T: Ctrl-C on a study printed 67 lines of Dask worker tracebacks (the resume was exact)
    import os
    import shutil
    import signal
    import subprocess
    import time

    study = tmp_path / "st.toml"
    study.write_text('name = "cc"\nseed = 5\ndraws = 40\nbases = ["stop-20-dry-asphalt"]\n'
                     'controllers = ["pid", "neurofuzzy"]\n[[factors]]\nfield = '
                     '"initial.speed"\ndist = "uniform"\nlow = 15.0\nhigh = 30.0\n')
    out = tmp_path / "out"
    exe = shutil.which("abslab")
    assert exe is not None
    proc = subprocess.Popen([exe, "study", str(study), "--out", str(out), "--workers", "2",
                             "--chunk", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not list((out / "rows").glob("part-*.parquet")):
        time.sleep(0.2)
    assert list((out / "rows").glob("part-*.parquet")), "no chunk finished"
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole foreground group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    # the progress bar's line, then one line; no worker's traceback
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.rstrip().splitlines()[-1] == "abslab: interrupted"
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip()]
    assert all("run/s" in ln or "run]" in ln for ln in lines[:-1]), lines


def _slow_task(x):
    import time

    time.sleep(0.5)
    return x


@pytest.mark.slow  # starts a Dask scheduler
def test_a_cluster_without_workers_is_noticed_and_said(monkeypatch):
    # H: a study on an external cluster whose workers all died waited for ever, no message
    import time

    import distributed

    import abslab.workflows.executors as ex
    from abslab.errors import AbslabError

    monkeypatch.setattr(ex, "NO_WORKERS_TIMEOUT", 3.0)
    monkeypatch.setattr(ex, "WORKER_CHECK", 0.5)
    with distributed.LocalCluster(n_workers=1, processes=False, threads_per_worker=1,
                                  host="127.0.0.1", protocol="tcp",
                                  dashboard_address="127.0.0.1:0") as cluster:
        addr = cluster.scheduler_address
        got = []
        t0 = time.monotonic()
        with pytest.raises(AbslabError, match=rf"scheduler = '{addr}': the cluster has had no "
                                              r"workers for 3 s with \d+ of 8 tasks left; what "
                                              r"finished is kept"):
            with ex.DaskExecutor(addr) as dask_ex:
                for r in dask_ex.map_unordered(_slow_task, list(range(8))):
                    got.append(r)
                    if len(got) == 1:  # every worker dies after the first result
                        cluster.scale(0)
        assert 1 <= len(got) < 8
        assert time.monotonic() - t0 < 30


@pytest.mark.slow  # starts a Dask cluster
def test_a_ctrl_c_inside_a_dask_call_is_raised_after_the_call(monkeypatch):
    # T: a Ctrl-C that landed inside one of distributed's blocking calls (its sync() before
    # the call's future existed) made Tornado log a NameError traceback under the one line
    # (the clean-clone CI on 133a490 caught it in test_ctrl_c_on_a_study_prints_one_line)
    import os
    import signal
    import time

    import external

    external.module("distributed")
    import abslab.workflows.executors as ex

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    monkeypatch.setattr(ex, "WORKER_CHECK", 0.0)  # ask for the workers on every poll
    with ex.DaskExecutor(workers=1) as dask_ex:
        real = dask_ex.client.nthreads
        finished = []

        def nthreads(*args, **kwargs):
            os.kill(os.getpid(), signal.SIGINT)  # the Ctrl-C lands inside the call
            time.sleep(0.1)
            out = real(*args, **kwargs)
            finished.append(out)
            return out

        monkeypatch.setattr(dask_ex.client, "nthreads", nthreads)
        with pytest.raises(KeyboardInterrupt):
            list(dask_ex.map_unordered(_slow_task, [1, 2, 3]))
        assert len(finished) == 1  # the call ran to its end; the interrupt came after it
        monkeypatch.setattr(dask_ex.client, "nthreads", real)
        # the executor still works, and a Ctrl-C outside its calls is Python's again
        assert sorted(dask_ex.map_unordered(_slow_task, [4, 5])) == [4, 5]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.slow  # starts Dask clusters
def test_a_ctrl_c_while_the_local_cluster_starts_is_taken_after_the_start(monkeypatch):
    # SIGINT was ignored while the local cluster started (so that its workers inherited
    # that): a Ctrl-C in those seconds was lost and the study ran on to exit 0
    import os
    import signal
    import sys
    import time

    import external

    distributed = external.module("distributed")
    import abslab.workflows.executors as ex

    real = distributed.LocalCluster
    started = []

    def cluster(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # the Ctrl-C lands as the cluster starts
        time.sleep(0.1)
        c = real(*args, **kwargs)
        started.append(c)
        return c

    monkeypatch.setattr(distributed, "LocalCluster", cluster)
    dask_ex = ex.DaskExecutor(workers=1)
    with pytest.raises(KeyboardInterrupt):
        dask_ex.__enter__()
    assert len(started) == 1 and started[0].status.name == "closed"  # started, then closed
    assert dask_ex.client is None
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    monkeypatch.setattr(distributed, "LocalCluster", real)
    # the workers of a cluster started so ignore SIGINT: a terminal's Ctrl-C reaches the
    # whole process group, and each worker printed its own traceback
    if sys.platform.startswith("linux"):
        with ex.DaskExecutor(workers=1) as dask_ex:
            pids = list(dask_ex.client.run(os.getpid).values())
            for pid in pids:
                status = open(f"/proc/{pid}/status").read()
                ignored = int(next(line.split()[1] for line in status.splitlines()
                                   if line.startswith("SigIgn:")), 16)
                assert ignored & (1 << (signal.SIGINT - 1)), pid
        assert pids


def test_tune_with_an_unknown_held_out_test_is_refused_before_the_tuning(monkeypatch):
    # W: `tune --holdout` with an unknown test was refused only after the whole tuning ran
    import abslab.workflows.tune as tune_mod
    from abslab.workflows.tune import TuneConfig, tune

    def no_tuning(*a, **k):
        raise AssertionError("the tuning ran")

    monkeypatch.setattr(tune_mod, "prepare_output_dir", no_tuning)
    with pytest.raises(ConfigError, match=r"^tune.holdout = 'nope': not a standard test; "
                                          r"known: stop-20-dry-asphalt, "):
        tune(TuneConfig(holdout=["nope"]), "unused")


def test_a_study_file_is_called_a_study_file(tmp_path):
    # W: a study file that was not TOML was called a "scenario file"
    from abslab.workflows.study import load_study

    p = tmp_path / "st.toml"
    p.write_text('bases = ["paper"\n')
    with pytest.raises(ConfigError, match=r"^study file .*st.toml: not valid TOML"):
        load_study(p)
    p.write_text('bases = ["paper"]\npresets = "missing.toml"\n')
    from abslab.workflows.study import preset_tables

    with pytest.raises(ConfigError, match=r"^study.presets file .*missing.toml: does not exist"):
        preset_tables(load_study(p), "inteco")


def test_a_study_whose_network_file_is_missing_or_damaged_is_refused_before_it_runs(tmp_path):
    # item 2: every file a scenario refers to is validated with the study, before anything
    # is written (a missing network file gave an error row per run)
    from abslab.interop.export import to_fis
    from abslab.workflows.study import expand, study_from_dict
    from test_export_fuzzy import trained_like

    base = tmp_path / "b.toml"
    base.write_text('name = "b"\n[road]\nsegments = [{ surface = "rig", start = 0.0 }]\n'
                    '[initial]\nspeed = 20.0\n[controller]\nkind = "neurofuzzy"\n'
                    '[controller.network]\ninitial = "net.fis"\n')
    st = study_from_dict({"bases": [str(base)], "draws": 2, "sensing": "realistic",
                          "factors": [{"field": "seed", "values": [1, 2]}]})
    with pytest.raises(ConfigError, match=r"^base .*b.toml: controller.network.initial"
                                          r".*net.fis.*(does not exist|cannot be read)"):
        expand(st)
    (tmp_path / "net.fis").write_text("[System]\nName='x'\n")  # damaged
    with pytest.raises(ConfigError, match=r"^base .*b.toml: .*net.fis"):
        expand(st)
    (tmp_path / "net.fis").write_text(to_fis(trained_like(3)))
    assert len(expand(st)) == 4


def test_summaries_say_the_share_of_saturated_samples():
    # item 6: summaries say when commands saturated and on what share of samples; the
    # compiled loop counts it, so metrics-only rows (studies, compare) have it too
    from abslab.core.metrics import braking_metrics
    from abslab.workflows.batch import run_batch

    road = RoadProfile.constant("dry-asphalt")
    for trace in (True, False):
        res = simulate(IntecoRig(), road, Constant(1e12), speed=20.0, t_max=0.2, trace=trace)
        assert braking_metrics(res)["saturation"] == 1.0
        res = simulate(IntecoRig(), road, Constant(10.0), speed=20.0, t_max=0.2, trace=trace)
        assert braking_metrics(res)["saturation"] == 0.0
    # the traced and the accumulated share agree, per phase too, on a run that saturates
    # part of the time (the paper's neuro-fuzzy scheme on the rig with a 12 N m brake)
    d = builtin_dict("paper")
    d["plant"]["torque_limit"] = 12.0
    sc = get_scenario("paper").model_validate(d)
    traced = braking_metrics(run_scenario(sc))
    summed = braking_metrics(run_scenario(sc, trace=False))
    assert 0.0 < traced["saturation"] < 1.0
    assert traced["saturation"] == summed["saturation"]
    for ph in traced["phases"]:
        assert traced["phases"][ph]["saturation"] == summed["phases"][ph]["saturation"]
    row = run_batch([d], workers=1).rows[0]
    assert row["saturation"] == summed["saturation"]


def test_a_store_with_parts_without_a_status_is_read_whole(tmp_path):
    # the retry rule reads each row's status: a part whose rows have none (written by a
    # caller that keeps no status) must be read as it is, not taken for a damaged one
    import warnings

    from abslab.workflows.store import RowStore

    store = RowStore(tmp_path / "rows")
    store.write([{"key": "a", "x": 1.0}])
    store.write([{"key": "b", "status": "error", "reason": "r"}])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a part moved aside warns
        assert store.keys() == {"a"}
        again = RowStore(store.folder)
        assert again.write([{"key": "b", "status": "error", "reason": "r"}]) == [
            {"key": "b", "status": "error", "reason": "r"}]
        assert len(again.parts()) == 2  # the same error is not stored twice
        again.write([{"key": "b", "status": "terminated", "reason": ""}])
        assert again.keys() == {"a", "b"}
        assert list(again.read().sort_values("key")["status"].fillna("-")) == ["-", "terminated"]


# -- found after issue 22, by a sweep of every command's bad inputs ----------------------


def _cli_error(capsys, argv: list[str]) -> str:
    from abslab import cli

    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("abslab: error: "), err
    return err.removeprefix("abslab: error: ").strip()


@pytest.mark.parametrize("command", [["simulate", "paper"], ["export", "paper", "--format", "c"],
                                     ["reproduce"]])
def test_an_unusable_out_names_the_option(tmp_path, capsys, command):
    # W: `--out afile` said `afile: exists and is not a directory`, naming no option
    afile = tmp_path / "afile"
    afile.write_text("")
    assert _cli_error(capsys, [*command, "--out", str(afile)]) == (
        f"--out = '{afile}': exists and is not a directory")
    # below a file: the system's reason, after the option
    assert _cli_error(capsys, [*command, "--out", str(afile / "run")]) == (
        f"--out = '{afile / 'run'}': Not a directory")


def test_a_scenario_file_is_named_in_its_errors_on_one_line(tmp_path, capsys):
    # W: a scenario file's errors named no file, and several were joined as
    # "invalid scenario:; road: ...; initial: ..."
    from abslab.workflows.config import load_toml

    bad = tmp_path / "bad.toml"
    bad.write_text(builtin_toml("paper").replace("Ts = 0.0005", "Ts = -1"))
    assert "Ts = -1" in bad.read_text()
    with pytest.raises(ConfigError, match=r"^scenario file .*bad.toml: sim.Ts = -1: "):
        load_toml(bad)
    empty = tmp_path / "e.toml"
    empty.write_text('name = "e"\n')
    assert _cli_error(capsys, ["simulate", str(empty)]) == (
        f"scenario file {empty}: road: required field is missing; initial: required field "
        "is missing; controller: required field is missing")
    assert _cli_error(capsys, ["simulate", str(bad), "--set", "sim.t_max=1"]).startswith(
        f"scenario file {bad} with its --set values: sim.Ts = -1: ")
    assert _cli_error(capsys, ["export", str(empty), "--format", "c"]).startswith(
        f"scenario file {empty}: road: required field is missing; ")
    # a built-in with several bad --set values: the header runs on into the first problem
    assert _cli_error(capsys, ["simulate", "paper", "--set", "sim.Ts=-1", "--set",
                               "sim.t_max=-2"]) == (
        "invalid scenario: sim.Ts = -1: Input should be greater than 0; sim.t_max = -2: "
        "Input should be greater than 0")


def test_a_study_file_is_named_in_its_errors(tmp_path):
    # W: `study.bases: required field is missing` named no file
    from abslab.workflows.study import load_study

    p = tmp_path / "st.toml"
    p.write_text('name = "s"\n')
    with pytest.raises(ConfigError, match=r"^study file .*st.toml: study.bases: required"):
        load_study(p)


def test_a_missing_network_file_names_its_scenario_field(tmp_path, capsys):
    # W: `network file = 'nosuch.fis': cannot be read`, naming no field
    from abslab import cli

    assert cli.main(["simulate", "paper", "--set", "controller.network.initial='nosuch.fis'",
                     "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == ("abslab: error: controller.network.initial = 'nosuch.fis': cannot be "
                       "read (No such file or directory)")
    garbage = tmp_path / "g.fis"
    garbage.write_text("garbage\n")
    with pytest.raises(ConfigError, match=r"^controller.network.initial = '.*g.fis': "):
        run_scenario(scenario_from_dict(_with_network(str(garbage))))


def _with_network(path: str) -> dict:
    d = builtin_dict("paper")
    d["controller"].setdefault("network", {})["initial"] = path
    return d


def test_objects_of_the_wrong_type_get_one_line_naming_the_argument():
    # W: simulate("inteco", ...) raised AttributeError: 'str' object has no attribute
    # 'n_wheels' from inside the loop; run_scenario(dict), get_scenario(None), export(5) too
    road, rig = RoadProfile.constant("dry-asphalt"), IntecoRig()
    cases = [
        (lambda: simulate("inteco", road, Constant(10.0), speed=20.0),
         "plant = 'inteco': must be a Plant object"),
        (lambda: simulate(rig, "dry-asphalt", Constant(10.0), speed=20.0),
         "road = 'dry-asphalt': must be a RoadProfile object"),
        (lambda: simulate(rig, road, Constant(10.0), sensors="ideal", speed=20.0),
         "sensors = 'ideal': must be a SensorModel object"),
        (lambda: simulate(rig, road, 5, speed=20.0),
         r"controller = 5: must be a controller \(an object with reset\(\) and step\(\)"),
        (lambda: get_scenario(None), "scenario = None: must be a built-in scenario's name"),
        (lambda: run_scenario(5), "scenario = 5: must be a Scenario, its plain data"),
        (lambda: export(5, "c", "unused"), "source = 5: must be a scenario's name"),
    ]
    for call, message in cases:
        with pytest.raises(TypeError, match=f"^{message}") as exc:
            call()
        assert "\n" not in str(exc.value)


def test_a_scenario_as_plain_data_or_name_runs_and_one_string_is_one_name(tmp_path):
    # W: run_scenario(dict) raised AttributeError; compare(tests="stop-20-...") was
    # refused as `test = 's'`, Result.save(formats="csv") as `format = 'c'`
    from abslab.workflows.compare import compare

    d = builtin_dict("paper")
    d["sim"]["t_max"] = 0.01
    a, b = run_scenario(d), run_scenario(scenario_from_dict(d))
    assert np.array_equal(a["slip"], b["slip"]) and a.n_samples == 20
    assert run_scenario("relay-demo", trace=False).n_samples > 0
    saved = a.save(tmp_path / "run", formats="csv")
    assert sorted(p.name for p in saved) == ["signals.csv", "signals_manifest.json"]
    df = compare(tmp_path / "cmp", tests="stop-20-dry-asphalt", controllers="pid",
                 workers=1, progress=False)
    assert list(df["test"]) == ["stop-20-dry-asphalt"] and list(df["controller"]) == ["pid"]


def test_tune_refuses_a_held_out_test_it_trains_on_and_names_given_twice():
    # S: `--train stop-20-dry-asphalt --holdout stop-20-dry-asphalt` was accepted, and the
    # held-out table then reported a test the tuning had seen; a controller named twice was
    # tuned twice
    from abslab.workflows.tune import TuneConfig

    with pytest.raises(ConfigError, match=r"^tune.holdout = 'stop-20-dry-asphalt': also in "
                                          r"tune.train; a held-out test must be one"):
        TuneConfig(train=["stop-20-dry-asphalt"], holdout=["stop-20-dry-asphalt"])
    with pytest.raises(ConfigError, match=r"^tune.controllers\[1\] = 'pid': appears twice"):
        TuneConfig(controllers=["pid", "pid"])
    with pytest.raises(ConfigError, match=r"^tune.holdout\[2\] = 'stop-20-rough-ice': appears"):
        TuneConfig(holdout=["stop-20-rough-ice", "mujump-low-high", "stop-20-rough-ice"])
    TuneConfig()  # the defaults are disjoint


def test_input_ranges_for_a_format_without_them_are_refused(tmp_path):
    # S: `export paper --format c --range e=-1,1` wrote the C files and ignored the range
    with pytest.raises(ConfigError, match=r"^range e: only the network formats \(fll, fis\) "
                                          r"take input ranges; format = 'c' has none"):
        export("paper", "c", tmp_path / "c", ranges={"e": (-1.0, 1.0)})
    assert not (tmp_path / "c").exists()
    (fll,) = export("paper", "fll", tmp_path / "f", ranges={"e": (-1.0, 1.0)})
    assert "range: -1.0 1.0" in fll.read_text()


def test_draws_that_can_only_repeat_one_run_are_said():
    # S: a study with draws = 200, no distribution factor and ideal sensors ran every grid
    # point 200 times, the same run each time (only the unused seed differed)
    import warnings

    from abslab.workflows.study import expand, study_from_dict

    grid = {"bases": ["stop-20-dry-asphalt"], "controllers": ["pid"], "draws": 3,
            "factors": [{"field": "initial.speed", "values": [15.0, 20.0]}]}
    with pytest.warns(UserWarning, match=r"study.draws = 3 with no distribution factor and "
                                         r"no sensor noise: .* the same run 3 times"):
        runs = expand(study_from_dict(grid))
    assert len(runs) == 6 and len({r.key for r in runs}) == 6  # the seeds differ, nothing else
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        expand(study_from_dict({**grid, "sensing": "realistic"}))  # noise: the draws differ
        expand(study_from_dict({**grid, "draws": 1}))
        expand(study_from_dict({**grid, "factors": [
            {"field": "initial.speed", "dist": "uniform", "low": 15.0, "high": 20.0}]}))


def test_an_unknown_surface_and_a_bad_list_index_name_their_field():
    # W: `road.segments[0].surface = "lava"` was said as `surface = 'lava'` (no field);
    # `road.segments[-1].surface` as `road.'segments[-1]': unknown key`
    from abslab.workflows.config import set_dotted

    for side in ("surface", "right"):
        d = builtin_dict("paper")
        d["road"]["segments"][1][side] = "lava"
        with pytest.raises(ConfigError, match=rf"^road.segments\[1\].{side} = 'lava': unknown "
                                              r"surface; known: .*dry-asphalt"):
            scenario_from_dict(d)
    for key in ("road.segments[-1].surface", "road.segments[x].surface"):
        with pytest.raises(ConfigError, match=r"a list index must be a whole number >= 0"):
            set_dotted(builtin_dict("paper"), key, "dry-asphalt")
    d = builtin_dict("paper")
    set_dotted(d, "road.segments[1].surface", "rough-ice")
    assert scenario_from_dict(d).road.segments[1].surface == "rough-ice"


def test_a_controller_whose_reset_fails_is_named_in_one_line():
    # W: `def reset(self)` (no keywords) was "internal error: TypeError: BadReset.reset()
    # got an unexpected keyword argument 'Ts'", naming no controller
    class BadReset:
        def reset(self):
            pass

        def step(self, m):
            return 1.0

    with pytest.raises(ConfigError, match=r"^controller BadReset: reset\(\*, Ts, "
                                          r"command_range, rng\) raised TypeError: .*'Ts'$"):
        simulate(IntecoRig(), RoadProfile.constant("dry-asphalt"), BadReset(), speed=20.0,
                 t_max=0.01)


def test_a_reward_callable_that_returns_no_number_is_named():
    # W: float()'s "could not convert string to float: 'a'", naming no reward
    env = abslab.interop.gym.BrakingEnv("paper", reward=lambda sample: "a")
    env.reset(seed=0)
    with pytest.raises(ConfigError, match=r"^reward = <function .*: returned 'a', not a real "
                                          r"number$"):
        env.step(np.array([0.0]))
    env = abslab.interop.gym.BrakingEnv("paper", reward=lambda sample: 2)
    env.reset(seed=0)
    assert env.step(np.array([0.0]))[1] == 2.0


def test_a_study_names_its_own_fields_not_the_scenarios():
    # W: `plant = "bike"` was said as the scenario's `plant.kind = 'bike'`; a bad fixed value
    # as "factor values (none) ... give an invalid scenario"; a missing base file named no
    # study field
    from abslab.workflows.study import expand, study_from_dict

    with pytest.raises(ConfigError, match=r"^study.plant = 'bike': unknown plant kind; one of "
                                          r"inteco, quarter_car, vehicle$"):
        study_from_dict({"bases": ["paper"], "plant": "bike"})
    with pytest.raises(ConfigError, match=r"^study.fixed \(base paper, controller its own, "
                                          r"draw 0\) gives an invalid scenario: sim.nope: "):
        expand(study_from_dict({"bases": ["paper"], "fixed": {"sim.nope": 1}}))
    with pytest.raises(ConfigError, match=r"^factor values initial.speed = 10.0 with "
                                          r"study.fixed \(base paper, .* give an invalid "
                                          r"scenario: sim.t_max = -1"):
        expand(study_from_dict({"bases": ["paper"], "fixed": {"sim.t_max": -1},
                                "factors": [{"field": "initial.speed", "values": [10.0]}]}))
    with pytest.raises(ConfigError, match=r"^study.bases: scenario file nosuch.toml: does not "
                                          r"exist$"):
        expand(study_from_dict({"bases": ["nosuch.toml"]}))


def test_a_batch_metrics_fn_that_is_no_function_is_refused():
    # W: run_batch(["paper"], metrics_fn=5) raised AttributeError: 'int' object has no
    # attribute '__module__'
    from abslab import run_batch

    with pytest.raises(ConfigError, match=r"^metrics_fn = 5: must be a function"):
        run_batch(["paper"], metrics_fn=5)  # type: ignore[arg-type]


def test_a_command_line_integer_is_bounded_where_its_config_field_is(capsys, tmp_path):
    # W: `tune --trials 1` passed argparse's `>= 1` and was refused as `tune.trials >= 2`
    # (two ranges for one field); `study --draws 0` raised pydantic's multi-line report
    assert _cli_error(capsys, ["tune", "--trials", "0"]) == (
        "tune.trials = 0: Input should be greater than or equal to 2")
    study = tmp_path / "st.toml"
    study.write_text('name = "s"\nbases = ["paper"]\n')
    assert _cli_error(capsys, ["study", str(study), "--draws", "2000000"]) == (
        "study.draws = 2000000: Input should be less than or equal to 1000000")


def test_a_sensing_preset_that_is_no_string_names_its_field():
    # T (found by the fuzz suite, 2026-12-23): a damaged manifest whose sensors.preset was a
    # list raised "TypeError: unhashable type: 'list'" out of an export
    d = builtin_dict("paper")
    for bad in ([], {}, ["ideal"]):
        d["sensors"] = {"preset": bad}
        with pytest.raises(ConfigError, match=r"^sensors\.preset = .*: Input should be 'ideal', "
                                              r"'realistic' or 'production'"):
            scenario_from_dict(d)
    d["sensors"] = {"kind": []}  # a sensor kind that is a list (the fuzz suite, again)
    with pytest.raises(ConfigError, match=r"sensors\.kind = \[\]: unknown; one of "):
        scenario_from_dict(d)
    d["sensors"] = {}
    d["controller"] = {"kind": ["pid"]}  # and a controller kind that is a list
    from abslab.workflows.standard import on_actuator

    assert on_actuator(d, d["controller"], "valves")["plant"]["actuator"] == "valves"

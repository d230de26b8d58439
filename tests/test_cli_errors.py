"""Every CLI error is one line with a non-zero exit code (issue 9, items 4-6, 9-11, 14).

Outputs are atomic, and a folder holds one run.
"""

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from abslab import cli


def run(capsys, *argv):
    try:
        code = cli.main(list(argv))
    except SystemExit as exc:  # argparse's usage errors
        code = int(exc.code)
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(("argv", "expect"), [
    (["simulate", "paper", "--set", "plant.overrides.b1=nan"], "plant.overrides.b1 = nan"),
    (["simulate", "paper", "--set", "=2"], "--set '': the key must be a dotted field name"),
    (["simulate", "paper", "--seed", "-1"], "--seed: -1: must be an integer >= 0"),
    (["simulate", "paper", "--set", "sim.t_max=1e9"], "above the limit of 100,000,000"),
    (["simulate", "paper", "--set", "controller.network.I=0"],
     "controller.network.I = 0"),
    (["compare", "--workers", "0"], "--workers: 0: must be an integer >= 1"),
    (["simulate", "no-such-scenario"], "scenario = 'no-such-scenario'"),
    (["friction", "no-such-surface"], "surface = 'no-such-surface'"),
    (["friction", "--out", "x.txt"], "must be a folder or a .png file"),
])
def test_bad_input_is_one_line_and_exit_code_2(capsys, tmp_path, monkeypatch, argv, expect):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert expect in one_line_error(err)


def test_files_that_are_not_scenarios(capsys, tmp_path):
    (tmp_path / "bin.toml").write_bytes(b"\x00\xd0\xff")
    (tmp_path / "dir.toml").mkdir()
    for arg, expect in ((tmp_path / "bin.toml", "bin.toml: not a text (UTF-8) file"),
                        (tmp_path / "dir.toml", "dir.toml: is a directory"),
                        (tmp_path / "gone.toml", "gone.toml: does not exist")):
        code, _, err = run(capsys, "simulate", str(arg))
        assert code == 2 and expect in one_line_error(err)


def test_an_unusable_out_is_refused_before_the_run(capsys, tmp_path):
    (tmp_path / "afile").write_text("x")
    code, out, err = run(capsys, "simulate", "paper", "--out", str(tmp_path / "afile"))
    assert code == 2 and one_line_error(err).endswith(
        f"--out = '{tmp_path / 'afile'}': exists and is not a directory")
    assert out == ""  # nothing ran


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_a_read_only_out_is_refused(capsys, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        code, _, err = run(capsys, "simulate", "paper", "--out", str(ro))
    finally:
        ro.chmod(0o700)
    assert code == 2 and "not writable" in one_line_error(err)


def test_a_failed_run_says_so_and_exits_1(capsys, tmp_path):
    code, out, err = run(capsys, "simulate", "paper-pid", "--set", "sim.Ts=0.1",
                         "--set", "sim.substeps=1", "--out", str(tmp_path))
    assert code == 1
    assert "outcome    FAILED" in out and "stop time" not in out
    assert "the run failed: implausible" in one_line_error(err)
    m = json.loads((tmp_path / "signals_manifest.json").read_text())
    assert m["status"] == "failed" and m["n_samples"] > 0  # what it had is kept


@pytest.mark.slow  # CLI subprocesses
def test_debug_shows_the_traceback():
    p = subprocess.run([sys.executable, "-m", "abslab.cli", "--debug", "simulate", "paper",
                        "--set", "sim.Ts=-1"], capture_output=True, text=True, check=False)
    assert p.returncode != 0 and "Traceback" in p.stderr and "sim.Ts = -1" in p.stderr
    p = subprocess.run([sys.executable, "-m", "abslab.cli", "simulate", "paper",
                        "--set", "sim.Ts=-1"], capture_output=True, text=True, check=False)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


def test_a_reused_folder_holds_one_run_and_says_what_it_removed(capsys, tmp_path):
    d = tmp_path / "d"
    assert run(capsys, "simulate", "paper", "--set", "sim.t_max=0.05", "--plot",
               "--out", str(d))[0] == 0
    assert {p.name for p in d.iterdir()} == {"signals.parquet", "signals.csv",
                                             "signals_manifest.json", "run.png"}
    (d / "notes.txt").write_text("mine")  # not abslab's: left alone
    code, out, _ = run(capsys, "simulate", "paper-pid", "--set", "sim.t_max=0.05", "--out",
                       str(d), "--format", "parquet")
    assert code == 0
    assert {p.name for p in d.iterdir()} == {"signals.parquet", "signals_manifest.json",
                                             "notes.txt"}
    assert f"removed    {d / 'signals.csv'}" in out and f"removed    {d / 'run.png'}" in out
    m = json.loads((d / "signals_manifest.json").read_text())
    assert m["config"]["name"] == "paper-pid"
    assert len(pd.read_parquet(d / "signals.parquet")) == m["n_samples"]
    assert not [p for p in d.iterdir() if p.name.endswith(".tmp")]  # no temporary left


def test_names_from_configs_are_sanitised(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, _ = run(capsys, "simulate", "paper", "--set", 'name="../../x"', "--set",
                       "sim.t_max=0.05")
    assert code == 0
    written = list(tmp_path.rglob("signals_manifest.json"))
    assert len(written) == 1 and written[0].parent == tmp_path / "abslab-out" / "simulate" / "x"
    from abslab.core.result import safe_filename

    assert [safe_filename(n) for n in ("a/b", ".hidden", "..", "", "ok-1.2")] == [
        "a_b", "hidden", "custom", "custom", "ok-1.2"]


def test_the_manifest_keeps_the_seed_used(capsys, tmp_path):
    assert run(capsys, "simulate", "paper", "--seed", "3", "--set", "sim.t_max=0.05", "--out",
               str(tmp_path))[0] == 0
    m = json.loads((tmp_path / "signals_manifest.json").read_text())
    assert m["seed"] == 3 and m["config"]["seed"] == 3


def test_friction_out_a_folder_writes_inside_it(capsys, tmp_path):
    code, out, _ = run(capsys, "friction", "rig", "--out", str(tmp_path / "figs"))
    assert code == 0 and (tmp_path / "figs" / "friction.png").is_file()
    assert f"wrote {tmp_path / 'figs' / 'friction.png'}" in out
    assert not (tmp_path / "figs.png").exists()


def test_filesystem_errors_while_writing_are_one_line(capsys, tmp_path, monkeypatch):
    # what a read-only filesystem or a full disk does, also where the tests run as root
    import errno

    from abslab.core import result

    monkeypatch.setattr(result.os, "access", lambda *_a: False)
    code, _, err = run(capsys, "simulate", "paper", "--out", str(tmp_path / "ro"))
    assert code == 2 and one_line_error(err).endswith("ro': not writable")  # --out = .../ro'
    monkeypatch.undo()

    def full_disk(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "d" / "x.csv"))

    monkeypatch.setattr(result.Result, "save", full_disk)
    code, _, err = run(capsys, "simulate", "paper", "--set", "sim.t_max=0.05", "--out",
                       str(tmp_path / "d"))
    assert code == 2 and "x.csv: No space left on device" in one_line_error(err)


def test_a_folder_is_never_taken_for_a_scenario_file(capsys, tmp_path, monkeypatch):
    # `simulate split-mu-100 --out split-mu-100`, then `simulate split-mu-100`: the second
    # failed with "scenario file split-mu-100: is a directory" (issue 32)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()
    code, out, err = run(capsys, "simulate", "paper", "--set", "sim.t_max=0.05", "--out", "o")
    assert code == 0 and out.startswith("scenario   paper "), err
    (tmp_path / "mine").mkdir()
    code, _, err = run(capsys, "simulate", "mine")
    assert code == 2
    assert "scenario = 'mine': not a built-in scenario nor a file (mine is a folder, not a " \
           "scenario file)" in one_line_error(err)


def test_every_command_writes_under_one_default_folder(capsys, tmp_path, monkeypatch):
    from abslab.core.result import default_out

    monkeypatch.chdir(tmp_path)
    assert run(capsys, "simulate", "paper", "--set", "sim.t_max=0.05")[0] == 0
    assert (tmp_path / "abslab-out" / "simulate" / "paper" / "signals_manifest.json").exists()
    assert run(capsys, "export", "--format", "fll", "paper")[0] == 0
    assert (tmp_path / "abslab-out" / "export" / "paper" / "paper.fll").exists()
    parser = cli.build_parser()
    for command in ("reproduce", "compare", "tune"):
        sub = parser._subparsers._group_actions[0].choices[command]
        assert sub.get_default("out") == str(default_out(command)) == f"abslab-out/{command}"


def test_a_reader_that_leaves_the_pipe_ends_the_command_quietly(tmp_path):
    # the scenario line is flushed before the run, so head has left when the summary comes:
    # that was "abslab: error: internal error: BrokenPipeError"
    proc = subprocess.run(f"{sys.executable} -m abslab simulate paper --set sim.t_max=0.05 "
                          f"--out {tmp_path / 'o'} | head -n 1; echo \"${{PIPESTATUS[0]}}\" >&2",
                          shell=True, capture_output=True, text=True, timeout=300,
                          executable="/bin/bash")
    assert proc.stdout.startswith("scenario   paper"), proc.stdout
    assert proc.stderr.splitlines() == ["141"], proc.stderr

"""Ctrl-C at any moment of a command is one line and exit code 130.

A study interrupted at random moments showed five ways to print a traceback or lose the
Ctrl-C (docs/robustness.md, "Ctrl-C at any moment"); each has a test here or in
tests/test_hardening_2.py.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
import weakref

import pytest

from abslab import cli


@pytest.mark.parametrize("raising", ["raise KeyboardInterrupt",
                                     "raise ImportError('initialization failed') "
                                     "from KeyboardInterrupt()"])
def test_a_ctrl_c_while_the_command_line_loads_is_one_line(raising):
    # a Ctrl-C in the two seconds the libraries load printed an import's traceback (the
    # console script imported abslab.cli, and with it NumPy, pandas and numba, before main);
    # inside an extension's initialization it became an ImportError
    code = ("import sys\n"
            "class Interrupting:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'abslab.cli':\n"
            f"            {raising}\n"
            "sys.meta_path.insert(0, Interrupting())\n"
            "from abslab.__main__ import main\n"
            "sys.exit(main(['--version']))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert (proc.returncode, proc.stderr) == (130, "abslab: interrupted\n")


def test_the_entry_and_import_abslab_load_no_numerical_library():
    code = ("import sys, abslab, abslab.__main__\n"
            "heavy = [m for m in ('numpy', 'numba', 'pandas', 'scipy', 'abslab.cli') "
            "if m in sys.modules]\n"
            "print(heavy)\n"
            "print(abslab.simulate.__module__, abslab.__version__)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0] == "[]"
    assert proc.stdout.splitlines()[1].startswith("abslab.core.loop ")


def test_every_name_of_the_api_resolves():
    import abslab

    assert len(abslab.__all__) > 50 and "simulate" in dir(abslab)
    for name in abslab.__all__:
        assert getattr(abslab, name) is not None, name
    with pytest.raises(AttributeError, match="nope"):
        abslab.nope  # noqa: B018


def test_python_m_abslab_runs_the_command_line():
    proc = subprocess.run([sys.executable, "-m", "abslab", "--version"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.startswith("abslab "), proc.stderr


def test_a_ctrl_c_while_the_parser_is_built_is_one_line(monkeypatch, capsys):
    # build_parser imports the exporters' modules: it ran outside main's try
    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err == "abslab: interrupted\n"


class _Thing:
    pass


def _drop_a_ctrl_c() -> None:
    """A KeyboardInterrupt raised in a weakref callback: Python prints it and drops it."""

    def callback(_ref: object) -> None:
        raise KeyboardInterrupt

    thing = _Thing()
    ref = weakref.ref(thing, callback)
    del thing
    assert ref() is None


def test_a_ctrl_c_that_a_finalizer_dropped_still_ends_the_command(monkeypatch, capsys):
    # a Ctrl-C in a GC pass's weakref callback was "Exception ignored in ..." with a
    # traceback, then dropped: the study ran on and exited 0
    done = []

    def command(args):
        _drop_a_ctrl_c()
        done.append(True)  # the work goes on to its end, as Python ran it
        return 0

    monkeypatch.setattr(cli, "cmd_scenarios", command)
    assert cli.main(["scenarios"]) == 130
    assert done == [True]
    assert capsys.readouterr().err == "abslab: interrupted\n"


def test_an_error_after_a_dropped_ctrl_c_is_said_as_the_interrupt(monkeypatch, capsys):
    # a Ctrl-C dropped in numba's ctypes callback failed the compile a moment later with
    # "internal error: RuntimeError: no compiled object yet for <Library 'scheme_step'>"
    def command(args):
        _drop_a_ctrl_c()
        raise RuntimeError("no compiled object yet")

    monkeypatch.setattr(cli, "cmd_scenarios", command)
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err == "abslab: interrupted\n"


def test_other_unraisable_exceptions_still_reach_the_hook_before(monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(type(u.exc_value)))

    def command(args):
        thing = _Thing()

        def callback(_ref: object) -> None:
            raise ValueError("a finalizer's own error")

        ref = weakref.ref(thing, callback)
        del thing, ref
        return 0

    monkeypatch.setattr(cli, "cmd_scenarios", command)
    assert cli.main(["scenarios"]) == 0
    assert seen == [ValueError]


_STUDY = ('name = "cc"\nseed = 5\ndraws = 40\nbases = ["stop-20-dry-asphalt"]\n'
          'controllers = ["pid", "neurofuzzy"]\n[[factors]]\nfield = "initial.speed"\n'
          'dist = "uniform"\nlow = 15.0\nhigh = 30.0\n')


def _study(tmp_path, out: str, delay: float | None) -> tuple[int, str, float]:
    exe = shutil.which("abslab")
    assert exe is not None
    study = tmp_path / "st.toml"
    study.write_text(_STUDY)
    t0 = time.monotonic()
    proc = subprocess.Popen([exe, "study", str(study), "--out", str(tmp_path / out),
                             "--workers", "2", "--chunk", "2", "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    if delay is not None:
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole foreground group
    _, err = proc.communicate(timeout=240)
    return proc.returncode, err, time.monotonic() - t0


@pytest.mark.slow  # seven studies on a Dask cluster
def test_ctrl_c_at_any_moment_of_a_study_is_one_line(tmp_path):
    # at random moments, a study's Ctrl-C printed an import's traceback (the first 2 s), was
    # lost while the local cluster started (SIGINT ignored: the study ran on, exit 0), made
    # Tornado log distributed's NameError, was dropped in a finalizer, or became numba's
    # "no compiled object yet"; the moments here spread over the whole run
    code, err, whole = _study(tmp_path, "whole", None)
    assert code == 0, err
    seen = []
    for k, share in enumerate((0.02, 0.1, 0.25, 0.4, 0.55, 0.7, 0.85)):
        code, err, _ = _study(tmp_path, f"out{k}", share * whole)
        seen.append(code)
        assert "Traceback" not in err and "Exception ignored" not in err, (share, err)
        assert code in (130, 0, -signal.SIGINT), (share, code, err)
        if code == 130:
            assert err.strip().splitlines()[-1] == "abslab: interrupted", (share, err)
    # most moments fall inside the run; every one of those must have been taken
    assert seen.count(130) >= 5, seen


def test_an_import_error_caused_by_a_ctrl_c_is_said_as_the_interrupt(monkeypatch, capsys):
    # a Ctrl-C inside a compiled extension's initialization came out as "ImportError:
    # initialization failed", caused by the KeyboardInterrupt, with both tracebacks
    from abslab._interrupts import came_of_an_interrupt

    def extension_init():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    def command(args):
        extension_init()

    monkeypatch.setattr(cli, "cmd_scenarios", command)
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err == "abslab: interrupted\n"
    monkeypatch.setattr(cli, "build_parser", extension_init)
    assert cli.main(["scenarios"]) == 130
    assert capsys.readouterr().err == "abslab: interrupted\n"
    # an error of its own is still one
    assert not came_of_an_interrupt(ImportError("no module named x"))
    e = ValueError("a")
    e.__context__ = e  # a cycle ends the walk
    assert not came_of_an_interrupt(e)

"""The standing fault suite (issue 22, item 7): writers SIGKILLed at random points.

Each test starts a child process that writes in a loop, kills it with SIGKILL at random
moments, and checks that what is left is whole: the old output or the new one, never some
of each, never a half-written file.  A reader completes an interrupted commit first
(:func:`abslab.core.result.finish_commits`), as abslab's own readers do.
"""

from __future__ import annotations

import os
import pickle
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from abslab.core.result import JOURNAL_SUFFIX, STAGED_SUFFIX, TMP_SUFFIX, finish_commits
from abslab.workflows.scenarios import get_scenario, run_scenario

KILLS = 12


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir()
                  if p.name.endswith((STAGED_SUFFIX, JOURNAL_SUFFIX, TMP_SUFFIX)))


def _kill_loop(tmp_path: Path, script: str, check, seed: int) -> int:
    """Run ``script`` KILLS times, SIGKILL it at random moments, ``check`` after each.

    Returns how many kills found a write in flight (staged files or a journal left).
    """
    rnd = random.Random(seed)
    in_flight = 0
    for _ in range(KILLS):
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        line = proc.stdout.readline()  # "ready": the first write is done
        assert line.strip() == "ready", proc.stderr.read() if proc.stderr else line
        time.sleep(rnd.uniform(0.0, 0.4))
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        in_flight += bool(_leftovers(tmp_path / "out"))
        finish_commits(tmp_path / "out")  # what every reader does first
        check()
    return in_flight


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    a = run_scenario(get_scenario("paper"))
    b = run_scenario(get_scenario("paper-pid"))
    assert a.n_samples != b.n_samples
    (d / "runs.pickle").write_bytes(pickle.dumps((a, b)))
    return d / "runs.pickle", a, b


def test_a_save_killed_at_any_point_leaves_one_whole_run(tmp_path, two_runs):
    # D: SIGKILL during Result.save left a folder that mixed two runs (new Parquet, old CSV
    # and manifest)
    import json

    blob, a, b = two_runs
    out = tmp_path / "out"
    script = textwrap.dedent(f"""
        import pickle, sys
        a, b = pickle.loads(open({str(blob)!r}, "rb").read())
        a.save({str(out)!r})
        print("ready", flush=True)
        while True:
            b.save({str(out)!r})
            a.save({str(out)!r})
    """)
    frames = {r.n_samples: r.to_dataframe() for r in (a, b)}

    def check() -> None:
        manifest = json.loads((out / "signals_manifest.json").read_text())
        n = manifest["n_samples"]
        assert n in frames
        parquet = pd.read_parquet(out / "signals.parquet")
        csv = pd.read_csv(out / "signals.csv")
        pd.testing.assert_frame_equal(parquet, frames[n])  # the manifest's own run
        assert len(csv) == n and np.allclose(csv["command"], frames[n]["command"], rtol=1e-12)
        assert manifest["config"]["name"] == (a if n == a.n_samples else b).config["name"]
        assert _leftovers(out) == []

    in_flight = _kill_loop(tmp_path, script, check, seed=22)
    # the kills did land inside saves (the check could fail): most find one in flight
    assert in_flight >= KILLS // 3, in_flight


def test_a_c_export_killed_at_any_point_leaves_one_whole_set(tmp_path):
    # the C export writes four files; a kill between two left a header of one export beside
    # the source of another
    from abslab.interop.export import export
    from abslab.workflows.scenarios import builtin_dict

    out = tmp_path / "out"
    one, two = builtin_dict("paper"), builtin_dict("paper")
    two["controller"]["kp"] = 0.123456789  # a second export, different in every file
    blob = tmp_path / "sources.pickle"
    blob.write_bytes(pickle.dumps((one, two)))
    script = textwrap.dedent(f"""
        import pickle
        from abslab.interop.export import export
        one, two = pickle.loads(open({str(blob)!r}, "rb").read())
        export(one, "c", {str(out)!r})
        print("ready", flush=True)
        while True:
            export(two, "c", {str(out)!r})
            export(one, "c", {str(out)!r})
    """)
    sets = []
    for d in (one, two):
        ref = tmp_path / f"ref{len(sets)}"
        export(d, "c", ref)
        sets.append({p.name: p.read_text() for p in ref.iterdir()})
    assert sets[0] != sets[1] and sets[0].keys() == sets[1].keys()

    def check() -> None:
        files = {p.name: p.read_text() for p in out.iterdir() if not p.name.startswith(".")}
        assert files in sets  # every file of one export, none of the other
        assert _leftovers(out) == []

    in_flight = _kill_loop(tmp_path, script, check, seed=7)
    assert in_flight >= 1, in_flight


def test_a_journal_that_names_a_file_outside_the_folder_is_refused(tmp_path):
    # a planted journal cannot make a reader rename or delete anything outside the folder
    import json

    from abslab.errors import AbslabError

    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    plan = {"rename": {}, "remove": ["../victim.txt"]}
    (out / f".x{JOURNAL_SUFFIX}").write_text(json.dumps(plan))
    with pytest.raises(AbslabError, match="not a readable abslab save journal"):
        finish_commits(out)
    assert victim.read_text() == "keep"
    assert os.listdir(out) == [f".x{JOURNAL_SUFFIX}"]

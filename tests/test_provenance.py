"""Everything keyed by the code: the compile cache, the resume keys and the manifests.

The slow tests copy the package into a temporary folder, run it, edit one constant of the
magic formula and run it again with the same cache location: the compiled loop, which
inlines the friction curve from another module, must see the edit, and a resumed batch must
recompute its rows.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import abslab
from abslab.core import provenance
from abslab.workflows.batch import scenario_key
from abslab.workflows.scenarios import get_scenario
from abslab.workflows.store import RowStore

PKG = Path(abslab.__file__).resolve().parent
MAGIC_RETURN = "return float(d * math.sin(c * math.atan(z - e * (z - math.atan(z)))))"


def test_fingerprint_covers_every_source_file(tmp_path: Path) -> None:
    copy = tmp_path / "abslab"
    shutil.copytree(PKG, copy, ignore=shutil.ignore_patterns("__pycache__"))
    fp = provenance._source_fingerprint(copy)
    assert fp == provenance.SOURCE_FINGERPRINT
    f = copy / "core" / "controllers" / "constant.py"
    f.write_text(f.read_text() + "\n# an edit\n")
    assert provenance._source_fingerprint(copy) != fp
    (copy / "new_module.py").write_text("X = 1\n")
    assert len({fp, provenance._source_fingerprint(copy)}) == 2


def test_manifest_and_keys_carry_the_code() -> None:
    man = abslab.run_scenario(get_scenario("relay-demo"), trace=False).manifest()
    assert man["source_fingerprint"] == provenance.SOURCE_FINGERPRINT
    assert man["abslab_version"] == abslab.__version__
    commit, dirty = provenance.git_state()
    assert man["git_commit"] == commit and man["git_dirty"] == dirty
    if commit is not None:  # a checkout: a 40-hex commit and a definite dirty flag
        assert len(commit) == 40 and isinstance(dirty, bool)
    sc = get_scenario("relay-demo")
    key = scenario_key(sc)
    original = provenance.SOURCE_FINGERPRINT
    try:
        import abslab.workflows.batch as batch

        batch.SOURCE_FINGERPRINT = "0" * 16
        assert scenario_key(sc) != key
    finally:
        batch.SOURCE_FINGERPRINT = original
    assert scenario_key(sc) == key


def test_cache_folder_is_named_by_the_fingerprint(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("ABSLAB_CACHE_DIR", str(tmp_path))
    stale = tmp_path / "numba" / "0123456789abcdef"
    stale.mkdir(parents=True)
    os.utime(stale, (1.0, 1.0))  # unused since 1970
    fresh = tmp_path / "numba" / "fedcba9876543210"
    fresh.mkdir()
    d = provenance.compile_cache_dir()
    assert d == tmp_path / "numba" / provenance.SOURCE_FINGERPRINT and d.is_dir()
    assert not stale.exists() and fresh.exists()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert provenance.compile_cache_dir() is None  # the user's folder wins


_PROBE = """
import json, sys
import numpy as np
from abslab import QuarterCar, get_surface, run_scenario, simulate_batch
from abslab.core import provenance
from abslab.workflows.scenarios import get_scenario
curve = get_surface("dry-asphalt").curve
qc = QuarterCar()
lam, mu, fn, ft = qc.forces(qc.initial_state(20.0, 0.1), curve)
res = simulate_batch(["paper-quarter-car-pid"], workers=1, store=sys.argv[1])
print(json.dumps({"fp": provenance.SOURCE_FINGERPRINT, "mu_loop": mu,
                  "mu_python": float(curve.mu(0.1)), "key": res.rows[0]["key"],
                  "stop": res.rows[0]["stop_distance"]}))
"""


def _probe(pkg_parent: Path, cache: Path, rows: Path) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env |= {"PYTHONPATH": str(pkg_parent), "ABSLAB_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", _PROBE, str(rows)], env=env,
                         capture_output=True, text=True, timeout=900, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.slow
def test_an_edit_anywhere_recompiles_and_recomputes(tmp_path: Path) -> None:
    parent = tmp_path / "src"
    shutil.copytree(PKG, parent / "abslab", ignore=shutil.ignore_patterns("__pycache__"))
    cache, rows = tmp_path / "cache", tmp_path / "rows"
    before = _probe(parent, cache, rows)
    assert before["fp"] == provenance.SOURCE_FINGERPRINT
    assert before["mu_loop"] == pytest.approx(before["mu_python"], rel=1e-12)
    # the same code again: the cache and the batch rows are reused (one row in the file)
    again = _probe(parent, cache, rows)
    assert again == before
    assert len(RowStore(rows).keys()) == 1

    friction = parent / "abslab" / "core" / "friction.py"
    text = friction.read_text()
    assert text.count(MAGIC_RETURN) == 1
    friction.write_text(text.replace(MAGIC_RETURN, MAGIC_RETURN.replace("d * ", "2.0 * d * ")))
    after = _probe(parent, cache, rows)
    assert after["fp"] != before["fp"]
    # the plant's compiled forces inline the friction curve of another module: they see it
    assert after["mu_loop"] == pytest.approx(2 * float(before["mu_loop"]), rel=1e-12)
    assert after["mu_python"] == pytest.approx(after["mu_loop"], rel=1e-12)
    # the resumed batch did not reuse the old row: a new key, a new (shorter) stop
    assert after["key"] != before["key"]
    assert float(after["stop"]) < float(before["stop"])
    assert len(RowStore(rows).keys()) == 2
    assert sorted(p.name for p in (cache / "numba").iterdir()) == sorted(
        [str(before["fp"]), str(after["fp"])])


def test_compiling_is_said_when_numba_compiles_and_only_then(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # the compiler's own events, not a guess from the cache's index (issue 21: a cold
    # reproduce printed nothing for 30-50 s), whatever stderr is (issue 32: silent into a
    # file or a pipe)
    import numba

    from abslab.core._jit import COMPILE_AGAIN, COMPILE_NOTICE, watch_compilation

    said: list[str] = []
    monkeypatch.delenv("ABSLAB_COMPILE_NOTICE", raising=False)

    def fresh() -> Any:
        @numba.njit(cache=False)  # type: ignore[misc]
        def f(x: float) -> float:
            return x * 2.0 + 1.0
        return f

    one, two = fresh(), fresh()
    with watch_compilation(said.append, after=0.0):
        assert one(1.5) == 4.0
        assert two(1.5) == 4.0
    assert said[0] == COMPILE_NOTICE and said[1].startswith("compiled in ")
    assert said[2] == COMPILE_AGAIN and said[3].startswith("compiled in "), said
    said.clear()
    with watch_compilation(said.append, after=0.0):  # compiled already: nothing to say
        assert one(2.5) == 6.0
    assert said == []
    with watch_compilation(said.append, after=60.0):  # shorter than the mark: unsaid
        assert fresh()(2.5) == 6.0
    assert said == []
    monkeypatch.setenv("ABSLAB_COMPILE_NOTICE", "0")
    with watch_compilation(said.append, after=0.0):  # silenced
        assert fresh()(2) == 5
    assert said == []


@pytest.mark.slow  # a cold compile of the quarter car's loop
def test_a_cold_command_says_it_compiles_into_a_file(tmp_path: Path) -> None:
    # a cold compile cache, stderr a file: the notice and its time are there, on stderr only
    import re

    from abslab.core._jit import COMPILE_NOTICE

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("ABSLAB_COMPILE_NOTICE", None)
    with open(tmp_path / "err.txt", "w") as err:
        proc = subprocess.run([sys.executable, "-m", "abslab", "simulate", "stop-20-dry-asphalt",
                               "--out", str(tmp_path / "run")], stdout=subprocess.PIPE,
                              stderr=err, text=True, timeout=600, env=env)
    assert proc.returncode == 0
    lines = (tmp_path / "err.txt").read_text().splitlines()
    assert lines[0] == COMPILE_NOTICE, lines
    assert any(re.fullmatch(r"compiled in \d+\.\d s; cached for the next runs", ln)
               for ln in lines), lines
    assert "compil" not in proc.stdout


@pytest.mark.slow  # cold compiles of two controllers' loops
def test_a_cold_compare_compiles_before_its_first_cell(tmp_path: Path) -> None:
    # issue 32: a cold car compare sat at 0/120 for 1 min 48 s while its workers compiled
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("ABSLAB_COMPILE_NOTICE", None)
    proc = subprocess.run([sys.executable, "-m", "abslab", "compare", "--tests",
                           "stop-20-dry-asphalt", "--controllers", "pid", "rule_based",
                           "--workers", "2", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=900, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    err = proc.stderr
    assert "compiled in" in err and "run/s" in err, err
    # every compile (the client's, and none left for the workers) is said before the bar
    assert err.rindex("compiled in") < err.index("run/s"), err

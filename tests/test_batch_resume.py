"""Batch and compare keep every row once (issue 9, items 3 and 13).

Any input gives a row, rows are strict JSON, a rerun resumes by key, torn lines are dropped,
workers die with their parent.
"""

import json
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from abslab.errors import ConfigError
from abslab.workflows.batch import read_rows, scenario_key, simulate_batch
from abslab.workflows.config import scenario_from_dict, set_dotted
from abslab.workflows.scenarios import builtin_dict
from proc_tools import alive as proc_alive
from proc_tools import children_of


def short(name="paper", t_max=0.05, **sets):
    d = builtin_dict(name)
    set_dotted(d, "sim.t_max", t_max)
    for k, v in sets.items():
        set_dotted(d, k.replace("__", "."), v)
    return d


def test_every_item_of_any_type_gives_a_row():
    items = [short(), 42, None, "no-such-scenario", [1, 2], short(**{"sim__Ts": -1.0}), "paper"]
    br = simulate_batch(items, workers=1)
    assert [r["index"] for r in br.rows] == list(range(len(items)))
    st = [r["status"] for r in br.rows]
    assert st[0] == "truncated" and st[6] in ("terminated", "truncated")
    assert st[1:6] == ["error"] * 5
    assert "42 (int) is not a scenario" in br.rows[1]["reason"]
    assert "None (NoneType) is not a scenario" in br.rows[2]["reason"]
    assert "no-such-scenario" in br.rows[3]["reason"]
    assert "sim.Ts = -1.0" in br.rows[5]["reason"]
    assert br.rows[1]["name"] == "<int>" and br.rows[0]["name"] == "paper"
    for bad in ({"workers": 0}, {"chunksize": -1}, {"decimate": 1.5}, {"mode": "all"}):
        with pytest.raises(ConfigError, match=f"{next(iter(bad))} = "):
            simulate_batch(items, **bad)
    with pytest.raises(ConfigError, match="a list of scenarios"):
        simulate_batch("paper")


def test_the_key_is_the_content_of_the_validated_scenario():
    a = scenario_from_dict(short())
    d = short()
    set_dotted(d, "sim.substeps", 4)  # the default, written out: the same run
    b = scenario_from_dict(d)
    c = scenario_from_dict(short(t_max=0.06))
    assert scenario_key(a) == scenario_key(b) != scenario_key(c)
    assert scenario_key(a, "metrics") != scenario_key(a, "full")


def test_rows_are_strict_json_and_a_rerun_resumes_without_duplicates(tmp_path):
    sink = tmp_path / "rows.jsonl"
    # a NaN metric: the failed run's stop time and a bad row
    items = [short(), short(t_max=0.06), 42]
    first = simulate_batch(items, workers=1, jsonl=sink)
    text = sink.read_text()
    assert "NaN" not in text and "Infinity" not in text
    for line in text.splitlines():
        json.loads(line, parse_constant=lambda c: pytest.fail(f"non-strict token {c}"))
    assert first.resumed == 0 and len(text.splitlines()) == 3
    # same items plus one new one, and a duplicate: only the new one runs
    again = simulate_batch([*items, short(t_max=0.07), short(t_max=0.07)], workers=1,
                           jsonl=sink)
    assert again.resumed == 3
    keys = [json.loads(x)["key"] for x in sink.read_text().splitlines()]
    assert len(keys) == 4 == len(set(keys))
    assert [r["index"] for r in again.rows] == [0, 1, 2, 3, 4]
    assert again.rows[3]["key"] == again.rows[4]["key"]
    for a, b in zip(first.rows, again.rows[:3], strict=True):
        assert {k: v for k, v in a.items() if k != "iae"} == {
            k: v for k, v in b.items() if k != "iae"} or a["status"] == "error"


def test_a_torn_last_line_is_dropped_with_a_warning_and_its_row_run_again(tmp_path):
    sink = tmp_path / "rows.jsonl"
    items = [short(), short(t_max=0.06)]
    simulate_batch(items, workers=1, jsonl=sink)
    lines = sink.read_text().splitlines()
    sink.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])  # killed mid-write
    with pytest.warns(RuntimeWarning, match=r"rows\.jsonl:2: torn last line"):
        br = simulate_batch(items, workers=1, jsonl=sink)
    assert br.resumed == 1
    rows = [json.loads(x) for x in sink.read_text().splitlines()]
    assert len(rows) == 2 and len({r["key"] for r in rows}) == 2


def test_lines_that_are_not_rows_are_skipped_with_a_warning(tmp_path):
    sink = tmp_path / "rows.jsonl"
    sink.write_text('[1, 2, 3]\n{"name": "old row without key"}\nnot json\n')
    with pytest.warns(RuntimeWarning) as rec:
        rows = read_rows(sink)
    msgs = [str(w.message) for w in rec]
    assert rows == {}
    assert any("rows.jsonl:1: a JSON list" in m for m in msgs)
    assert any("rows.jsonl:2: a JSON object without a 'key'" in m for m in msgs)
    assert any("rows.jsonl:3: torn last line" in m for m in msgs)


def test_compare_resumes_after_a_torn_cells_file(tmp_path):
    from abslab.workflows.compare import compare

    kw = {"tests": ["stop-20-dry-asphalt"], "controllers": ["none", "pid"], "workers": 1,
          "progress": False}
    compare(tmp_path, **kw)
    cells = tmp_path / "cells.jsonl"
    lines = cells.read_text().splitlines()
    cells.write_text(lines[0] + "\n" + lines[1][:40])
    with pytest.warns(RuntimeWarning, match="cells.jsonl:2: torn last line"):
        df = compare(tmp_path, **kw)
    assert len(df) == 2
    assert len(cells.read_text().splitlines()) == 2


@pytest.mark.slow  # a subprocess that compiles and is killed
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_exit_when_the_parent_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent("""
        from abslab.workflows.batch import simulate_batch
        from abslab.workflows.config import set_dotted
        from abslab.workflows.scenarios import builtin_dict
        items = []
        for i in range(40):   # distinct runs (equal ones would run once)
            d = builtin_dict("paper")
            set_dotted(d, "seed", i)
            set_dotted(d, "sim.t_max", 3.0)
            set_dotted(d, "sim.substeps", 400)   # slow runs: the workers are busy when killed
            items.append(d)
        simulate_batch(items, workers=2, chunksize=1)
    """))
    parent = subprocess.Popen([sys.executable, str(script)])
    children: set[int] = set()
    deadline = time.time() + 60
    while time.time() < deadline and len(children) < 2:
        time.sleep(0.2)
        children = children_of(parent.pid)
    assert len(children) >= 2, "the batch did not start its workers"
    time.sleep(1.0)
    try:
        parent.send_signal(signal.SIGKILL)
    finally:
        parent.wait()
    t0 = time.time()
    alive = children
    while alive and time.time() - t0 < 10:
        time.sleep(0.2)
        alive = {c for c in children if proc_alive(c)}
    assert not alive, f"workers {alive} still running {time.time() - t0:.1f} s after the kill"

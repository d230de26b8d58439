"""Batch and compare keep every row once (issue 9, items 3 and 13).

Any input gives a row, rows are kept in the Parquet row store, a rerun resumes by key, a damaged
part file is moved aside and its runs run again, workers die with their parent.
"""

import math
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import pytest

from abslab.core.provenance import SOURCE_FINGERPRINT
from abslab.errors import ConfigError
from abslab.workflows.batch import run_batch, scenario_key, simulate_batch
from abslab.workflows.config import scenario_from_dict, set_dotted
from abslab.workflows.scenarios import builtin_dict
from abslab.workflows.store import RowStore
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


def test_rows_are_plain_and_a_rerun_resumes_from_the_store_without_duplicates(tmp_path):
    store = RowStore(tmp_path / "rows")
    # a NaN metric: the failed run's stop time and a bad row
    items = [short(), short(t_max=0.06), 42]
    first = run_batch(items, workers=1, store=store.folder)
    assert len(store.parts()) == 3  # one part file per finished chunk (here one run each)
    stored = store.rows()
    assert len(stored) == 3 and first.resumed == 0
    for row in stored.values():  # NaN and inf are stored as nulls
        assert not any(isinstance(v, float) and not math.isfinite(v) for v in row.values())
        assert row["source_fingerprint"] == SOURCE_FINGERPRINT
    # same items plus one new one, and a duplicate: only the new one runs
    again = run_batch([*items, short(t_max=0.07), short(t_max=0.07)], workers=1,
                      store=store.folder)
    # the bad item's error row is not done: it is tried again, errs the same way, and is
    # not stored twice
    assert again.resumed == 2
    assert len(store.keys()) == 3 and len(store.read()) == 4 == len(store.parts())
    assert [r["index"] for r in again.rows] == [0, 1, 2, 3, 4]
    assert again.rows[3]["key"] == again.rows[4]["key"]
    # a resumed row is the row the first batch returned (as the store holds it), value for value
    for a, b in zip(first.rows, again.rows[:3], strict=True):
        assert a == b
    # the row table: the batch's DataFrame and the store's have the same rows and columns
    df = again.to_dataframe()
    assert set(store.read()["key"]) == set(df["key"])
    assert set(store.read().columns) == set(df.columns)


def test_a_damaged_part_file_is_moved_aside_with_a_warning_and_its_runs_run_again(tmp_path):
    store = RowStore(tmp_path / "rows")
    items = [short(), short(t_max=0.06)]
    run_batch(items, workers=1, store=store.folder)
    part = store.parts()[1]
    part.write_bytes(part.read_bytes()[:40])  # a bit of rot, or a copy cut short
    with pytest.warns(RuntimeWarning, match=r"part-\w+\.parquet: not a readable part file"):
        br = run_batch(items, workers=1, store=store.folder)
    assert br.resumed == 1
    assert (part.parent / (part.name + ".damaged")).exists()
    assert len(store.keys()) == 2  # and no warning any more: the damaged file is aside
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert run_batch(items, workers=1, store=store.folder).resumed == 2


def test_the_metrics_only_switch_is_trace_and_the_old_names_are_handled(tmp_path):
    items = [short()]
    with pytest.warns(DeprecationWarning, match="trace=False"):
        old = run_batch(items, workers=1, mode="metrics")
    assert old.rows == run_batch(items, workers=1, trace=False).rows
    with pytest.raises(ConfigError, match="disagree"):
        run_batch(items, workers=1, mode="full", trace=False)
    with pytest.raises(ConfigError, match=r"^jsonl = .*store=FOLDER"):
        run_batch(items, workers=1, jsonl=tmp_path / "rows.jsonl")
    with pytest.raises(ConfigError, match="executor = 'spark'"):
        run_batch(items, executor="spark")


class CountingExecutor:
    """An executor of one's own: runs the tasks here, in reverse, and counts them."""

    def __init__(self):
        self.workers, self.tasks, self.entered = 3, 0, False

    def __enter__(self):
        self.entered = True
        return self

    def __exit__(self, *exc):
        self.entered = False

    def map_unordered(self, fn, tasks):
        assert self.entered
        for t in reversed(tasks):
            self.tasks += 1
            yield fn(t)


def test_any_executor_with_the_interface_runs_a_batch(tmp_path):
    items = [short(t_max=0.02 + 0.01 * i) for i in range(6)]
    ex = CountingExecutor()
    mine = run_batch(items, executor=ex, chunksize=2, store=tmp_path / "rows")
    assert ex.tasks == 3 and not ex.entered
    assert mine.rows == run_batch(items, workers=1).rows  # in input order, the same rows
    assert ex.tasks == 3  # the second batch ran on its own executor


def test_compare_resumes_from_its_store(tmp_path):
    from abslab.workflows.compare import compare

    kw = {"tests": ["stop-20-dry-asphalt"], "controllers": ["none", "pid"], "workers": 1,
          "progress": False}
    compare(tmp_path, **kw)
    store = RowStore(tmp_path / "cells")
    assert len(store.keys()) == 2
    store.parts()[0].unlink()  # a lost part: its cell runs again, the other is resumed
    df = compare(tmp_path, **kw)
    assert len(df) == 2 and len(store.keys()) == 2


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

"""Many closed-loop runs in parallel: ``run_batch(scenarios, ...)``.

Each scenario runs in a worker (:mod:`abslab.workflows.executors`: a local process pool by
default, or a Dask cluster) through exactly the compiled loop a single run uses, so a batch
row equals the single run bit for bit.

Nothing is lost and nothing is counted twice:

- Every input item, of any type, gives a row.  One that is not a valid scenario, or whose
  run raises, gives ``status = "error"`` and its reason; a run that fails gives ``"failed"``;
  the others still finish.
- Each row carries ``key``, a content hash of the validated scenario, of the code that runs
  it and of what the row holds (traces or not, the metrics function), so two inputs that
  describe the same run have the same key.
- With ``store=FOLDER`` each finished chunk of rows is written at once as one part file of
  the Parquet store every workflow uses (:mod:`abslab.workflows.store`).  Running the batch
  again on the same store resumes it: rows whose key is already there are taken from it, not
  re-run, so each key is in the store once; an ``"error"`` row is run again, and its new
  row supersedes it (:mod:`abslab.workflows.store`).
- An interrupted batch (Ctrl-C) returns the rows finished so far; worker processes exit when
  the parent process dies, even by SIGKILL.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from abslab._version import __version__
from abslab.core.controllers import CONTROLLERS
from abslab.core.controllers.user import STATE_CHANGED, module_state, warn_state_changed
from abslab.core.controllers.user import allow_python as allow_python_code
from abslab.core.metrics import braking_metrics
from abslab.core.provenance import SOURCE_FINGERPRINT
from abslab.core.result import Result, short_repr, strict_json
from abslab.core.roads import surface_fingerprint
from abslab.errors import ConfigError
from abslab.workflows.config import Scenario, scenario_from_dict
from abslab.workflows.executors import Executor, ExecutorName, make_executor, warm_up
from abslab.workflows.progress import progress as progress_bar
from abslab.workflows.store import RETRY_STATUSES, RowStore

Mode = Literal["metrics", "full"]
ScenarioLike = Scenario | dict[str, Any] | str


@dataclass
class BatchResult:
    """Rows of a batch, one per scenario, in input order.

    Attributes
    ----------
    rows
        One dict per scenario: ``index``, ``name``, ``key``, ``status`` (``terminated``,
        ``truncated``, ``failed`` or ``error``), ``reason``, the flattened metrics,
        ``abslab_version`` and ``source_fingerprint``, as the store holds them: a metric that
        is undefined (NaN) is ``None``.
    results
        With ``trace=True`` the (decimated) :class:`Result` of each run, ``None`` for errors
        and for rows resumed from the store.
    interrupted
        Whether the batch was interrupted; ``rows`` then holds the finished ones only.
    resumed
        How many rows were taken from the store instead of being run.
    """

    rows: list[dict[str, Any]]
    results: list[Result | None] = field(default_factory=list)
    interrupted: bool = False
    resumed: int = 0

    def to_dataframe(self) -> pd.DataFrame:
        """The row table: the rows as a DataFrame indexed by scenario index."""
        return pd.DataFrame(self.rows).set_index("index").sort_index()

    @property
    def n_failed(self) -> int:
        """Number of rows whose run did not complete."""
        return sum(r["status"] in ("failed", "error") for r in self.rows)


def _flat_metrics(res: Result, sc: Scenario) -> dict[str, Any]:
    m = braking_metrics(res)
    out: dict[str, Any] = {k: v for k, v in m.items() if k not in ("phases", "status")}
    for ph, d in m["phases"].items():
        out[f"iae[{ph}]"] = d["iae"]
    entry = CONTROLLERS.get(sc.controller.kind)  # type: ignore[attr-defined]
    if entry is not None and entry.metrics is not None and res.has_traces and res.n_samples > 1:
        out.update(entry.metrics(res))
    return out


def _decimate(res: Result, every: int) -> Result:
    if every <= 1:
        return res
    res.signals = {k: v[::every].copy() for k, v in res.signals.items()}
    res.vectors = {k: np.asfortranarray(v[::every]) for k, v in res.vectors.items()}
    for name, meta in res.vector_layouts.items():  # the columns again views of the vector
        for j, col in enumerate(meta["columns"]):
            res.signals[col] = res.vectors[name][:, j]
    return res


MetricsFn = Callable[[Result, Scenario], dict[str, Any]]


@dataclass(frozen=True)
class _Item:
    """One input item, validated in the parent: its scenario or why it is none, and its key."""

    name: str
    key: str
    scenario: Scenario | None
    error: str = ""


def _item_name(raw: object) -> str:
    if isinstance(raw, str):
        return raw
    if isinstance(raw, dict):
        return str(raw.get("name", "custom"))
    if isinstance(raw, Scenario):
        return raw.name
    return f"<{type(raw).__name__}>"


def _hash(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _prepare(raw: object, salt: str) -> _Item:
    """Validate one input item; never raises (an invalid item becomes an error row)."""
    from abslab.workflows.scenarios import get_scenario

    name = _item_name(raw)
    try:
        if isinstance(raw, Scenario):
            sc = raw
        elif isinstance(raw, str):
            sc = get_scenario(raw)
        elif isinstance(raw, dict):
            sc = scenario_from_dict(raw)
        else:
            raise ConfigError(f"{short_repr(raw)} ({type(raw).__name__}) is not a scenario: give a "
                              "Scenario, a dict or a built-in scenario name")
    except Exception as exc:  # a batch row records any problem of its scenario
        try:
            ident = json.dumps(raw, sort_keys=True, default=repr)
        except (TypeError, ValueError):
            ident = repr(raw)
        return _Item(name, _hash(f"invalid|{type(raw).__name__}|{ident}|{salt}"), None,
                     f"{type(exc).__name__}: {exc}")
    return _Item(sc.name, scenario_key(sc, salt), sc)


def scenario_key(sc: Scenario, salt: str = "") -> str:
    """A content hash of the validated scenario (canonical JSON) and of its code, with ``salt``.

    Equal for two scenarios that describe the same run, whatever their source (a name, a
    dict with defaults left out, a :class:`Scenario`); different once abslab's sources
    change (:data:`~abslab.core.provenance.SOURCE_FINGERPRINT`), or the code of a user's
    controller does (its entry's ``code_fingerprint``), or a registered surface's curve or
    its code (:func:`~abslab.core.roads.surface_fingerprint`), or a file the scenario refers
    to (:func:`referenced_files_fingerprint`: a changed network file resumed with the old
    rows before), so a resumed job recomputes rows that older code or data produced.
    """
    entry = CONTROLLERS.get(sc.controller.kind)  # type: ignore[attr-defined]
    user_code = entry.code_fingerprint(sc.controller) if entry and entry.code_fingerprint else ""
    user_code += "".join(surface_fingerprint(s.surface) for s in sc.road.segments)
    user_code += referenced_files_fingerprint(sc)
    return _hash(json.dumps(sc.model_dump(mode="json"), sort_keys=True) + "|" + salt
                 + "|code " + SOURCE_FINGERPRINT + user_code)


def referenced_files_fingerprint(sc: Scenario) -> str:
    """The content hash of every file the scenario refers to (its network's ``initial``)."""
    net = getattr(sc.controller, "network", None)
    path = getattr(net, "initial", None)
    if not path:
        return ""
    try:
        st = os.stat(path)
        stamp = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
        digest = _FILE_DIGESTS.get(stamp)
        if digest is None:  # read once per version of the file, not once per run key
            digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
            if len(_FILE_DIGESTS) >= _MAX_FILE_DIGESTS:
                _FILE_DIGESTS.clear()
            _FILE_DIGESTS[stamp] = digest
    except OSError:
        return f"|file {path} unreadable"
    return f"|file {digest}"


#: The SHA-256 of the files runs refer to, by path, inode, size and modification time (a
#: study of 100,000 runs on one network file read and hashed it 100,000 times).
_FILE_DIGESTS: dict[tuple[str, int, int, int], str] = {}
_MAX_FILE_DIGESTS = 1024


#: What every row says about the code that produced it.
CODE_COLUMNS = {"abslab_version": __version__, "source_fingerprint": SOURCE_FINGERPRINT}


def run_one(index: int, item: _Item, trace: bool = False, decimate: int = 1,
            metrics_fn: MetricsFn | None = None) -> tuple[dict[str, Any], Result | None]:
    """Run one item of a batch; never raises for a bad scenario or a failing run.

    Returns its row and, with ``trace``, its (decimated) result.
    """
    from abslab.workflows.scenarios import run_scenario

    base = {"index": index, "name": item.name, "key": item.key}
    if item.scenario is None:
        return {**base, "status": "error", "reason": item.error, **CODE_COLUMNS}, None
    sc = item.scenario
    user = getattr(sc.controller, "object", None) if getattr(
        sc.controller, "kind", None) == "python" else None
    before = module_state(user) if user else ""
    try:
        res = run_scenario(sc, trace=trace or metrics_fn is not None)
    except Exception as exc:  # a batch row records any failure of its scenario
        return {**base, "status": "error", "reason": f"{type(exc).__name__}: {exc}",
                **CODE_COLUMNS}, None
    if user and before and module_state(user) != before:
        base[STATE_CHANGED] = True
    try:
        metrics = (metrics_fn or _flat_metrics)(res, sc)
    except Exception as exc:  # a metric that cannot be computed must not lose the run
        metrics = {"metrics_error": f"{type(exc).__name__}: {exc}"}
    row = {**base, "status": res.status, "reason": res.reason, **metrics, **CODE_COLUMNS}
    return row, (_decimate(res, decimate) if trace else None)


Done = list[tuple[dict[str, Any], Result | None]]
_Task = tuple[list[tuple[int, _Item]], bool, int, "MetricsFn | None"]


def compile_first(scenarios: Iterable[Scenario | None], *, trace: bool) -> None:
    """Run a few samples of each kind of loop the batch needs, here, before its first cell.

    A kind is the plant, its actuator, the sensors and the controller: each compiles a loop
    of its own.  So a cold compile happens in this process, said by the command's notice
    before any progress bar (issue 32: a car compare sat at 0/120 for 1 min 48 s while its
    workers compiled), and the workers load the cache instead of compiling it each.  A kind
    that fails here fails again in its own cell, which reports it; nothing is raised.
    The paper's loop, which each worker loads when it starts (:func:`warm_up`), comes first,
    so that a cold cache is not compiled again in every worker.
    """
    from abslab.workflows.scenarios import run_scenario

    warm_up()
    seen: set[tuple[str, ...]] = set()
    for sc in scenarios:
        if sc is None or getattr(sc.controller, "kind", None) == "python":
            continue  # a user's controller is not compiled here, and runs only in its cell
        kind = (sc.plant.kind, sc.plant.actuator_name, type(sc.sensors).__name__,
                str(getattr(sc.controller, "kind", type(sc.controller).__name__)))
        if kind in seen:
            continue
        seen.add(kind)
        short = sc.model_copy(update={"sim": sc.sim.model_copy(
            update={"t_max": min(sc.sim.t_max, 20 * sc.sim.Ts)})})
        try:
            run_scenario(short, trace=trace)
        except Exception:  # the cell itself says what is wrong
            pass


def _run_task(task: _Task) -> Done:
    """One executor task of a batch: a chunk of items, run in order."""
    chunk, trace, decimate, metrics_fn = task
    return [run_one(i, s, trace, decimate, metrics_fn) for i, s in chunk]


def _trace_switch(trace: bool | None, mode: str | None) -> bool:
    """``trace``, or the former ``mode`` switch (``"metrics"``/``"full"``) with a warning."""
    if mode is None:
        return bool(trace)
    if mode not in ("metrics", "full"):
        raise ConfigError(f"mode = {mode!r}: must be 'metrics' or 'full' (or give trace=)")
    if trace is not None and trace != (mode == "full"):
        raise ConfigError(f"mode = {mode!r} and trace = {trace!r} disagree: give trace only")
    warnings.warn("run_batch(mode=...) is now run_batch(trace=...): mode='metrics' is "
                  "trace=False, mode='full' is trace=True", DeprecationWarning, stacklevel=3)
    return mode == "full"


def run_batch(
    scenarios: Sequence[object],
    *,
    trace: bool | None = None,
    decimate: int = 1,
    workers: int | None = None,
    executor: ExecutorName | Executor = "local",
    chunksize: int | None = None,
    progress: bool = False,
    store: str | Path | RowStore | None = None,
    metrics_fn: MetricsFn | None = None,
    mode: Mode | None = None,
    jsonl: object = None,
    allow_python: bool = False,
) -> BatchResult:
    """Run many scenarios in parallel over all cores.

    Parameters
    ----------
    scenarios
        :class:`Scenario` objects, plain dicts (validated per row) or built-in names; they may
        differ in plant parameters, roads, initial speeds, gains and controllers.  Any other
        item gives an ``error`` row.
    trace
        The metrics-only switch, named as in :func:`~abslab.core.loop.simulate` and
        :func:`~abslab.workflows.scenarios.run_scenario`.  ``False`` (default): only the
        metrics of each run come back (memory O(N)), accumulated by the compiled loop while it
        runs, without per-sample traces (so the learning metrics of the neuro-fuzzy scheme,
        which need traces, are left out); ``True``: also every signal, decimated by
        ``decimate``, and the learning metrics.
    decimate
        Keep every ``decimate``-th sample of the traces with ``trace=True`` (≥ 1).
    workers
        Worker processes (≥ 1); default all cores.  1 runs everything in this process.
    executor
        Where the runs execute: ``"local"`` (a process pool), ``"dask"`` (a local Dask
        cluster; ``abslab[study]``), or an :class:`~abslab.workflows.executors.Executor`.
    chunksize
        Scenarios per task (≥ 1); default about N / (8 × workers).
    progress
        Show a progress bar on stderr.
    store
        A folder (or :class:`~abslab.workflows.store.RowStore`): each finished chunk of rows
        is written to it at once, and rows already in it (same key) are resumed from it
        instead of being run again.
    metrics_fn
        ``f(result, scenario) -> dict`` for each row (a module-level function, so that worker
        processes can receive it; runs with traces); default: slip errors, stop time and
        distance, lock-up, command total variation, and with ``trace=True`` learning.
    allow_python
        Plain data and files may name Python controllers (``kind = "python"``); without it
        such an item is an ``error`` row and nothing of it is imported.
    mode
        The former name of the switch: ``"metrics"`` is ``trace=False``, ``"full"`` is
        ``trace=True`` (deprecated).
    jsonl
        Removed: the rows are kept in the Parquet ``store``.

    Returns
    -------
    BatchResult
        Rows in input order; after Ctrl-C, the rows finished so far, ``interrupted = True``.
    """
    if jsonl is not None:
        raise ConfigError(f"jsonl = {short_repr(jsonl)}: the batch keeps its rows in a Parquet "
                          "store now: give store=FOLDER (abslab.workflows.store)")
    with_trace = _trace_switch(trace, mode)
    if isinstance(decimate, bool) or not isinstance(decimate, int) or decimate < 1:
        raise ConfigError(f"decimate = {decimate!r}: must be an integer >= 1")
    if chunksize is not None and (isinstance(chunksize, bool) or not isinstance(chunksize, int)
                                  or chunksize < 1):
        raise ConfigError(f"chunksize = {chunksize!r}: must be an integer >= 1 (or None: "
                          "automatic)")
    if isinstance(scenarios, str | dict | Scenario):
        raise ConfigError("scenarios: give a list of scenarios (a single one in a list)")
    if metrics_fn is not None and not callable(metrics_fn):  # was an AttributeError
        raise ConfigError(f"metrics_fn = {short_repr(metrics_fn)}: must be a function "
                          "(result, scenario) -> dict of metrics, or None")
    ex = make_executor(executor, workers=workers)
    salt = f"{'full' if with_trace else 'metrics'}|{decimate}|" + (
        "" if metrics_fn is None else f"{metrics_fn.__module__}.{metrics_fn.__qualname__}")
    with allow_python_code(allow_python):
        items = [_prepare(raw, salt) for raw in scenarios]
    rs = store if isinstance(store, RowStore) or store is None else RowStore(store)
    if rs is not None:
        rs.prepare()
    done_rows = rs.rows() if rs is not None else {}
    rows: dict[int, dict[str, Any]] = {}
    results: dict[int, Result | None] = {}
    first_of: dict[str, int] = {}  # key -> index of its first item (the one that runs)
    todo: list[tuple[int, _Item]] = []
    resumed = 0
    for i, it in enumerate(items):
        if it.key in done_rows and done_rows[it.key].get("status") not in RETRY_STATUSES:
            rows[i] = done_rows[it.key] | {"index": i}
            results[i] = None
            resumed += 1
        elif it.key not in first_of:
            first_of[it.key] = i
            todo.append((i, it))

    def take(done: Iterable[tuple[dict[str, Any], Result | None]]) -> None:
        done = list(done)
        plain = [{k: v for k, v in row.items() if k != "index"} for row, _ in done]
        # the rows as the store holds them (NaN as None), so resumed and new rows are alike
        stored = rs.write(plain) if rs is not None else [json.loads(strict_json(r))
                                                          for r in plain]
        for (row, res), kept in zip(done, stored, strict=True):
            rows[row["index"]] = kept | {"index": row["index"]}
            results[row["index"]] = res

    interrupted = False
    try:
        if len(todo) > 1:
            compile_first((it.scenario for _, it in todo), trace=with_trace or
                          metrics_fn is not None)
        with ex, progress_bar(len(todo), progress) as tick:
            chunk = chunksize or max(1, len(todo) // (8 * ex.workers))
            tasks: list[_Task] = [(todo[i:i + chunk], with_trace, decimate, metrics_fn)
                                  for i in range(0, len(todo), chunk)]
            for done in ex.map_unordered(_run_task, tasks):
                take(done)
                tick(len(done))
    except KeyboardInterrupt:
        interrupted = True
    warn_state_changed(r for r in rows.values())
    # an item whose key an earlier item of this batch ran gets that row
    for i, it in enumerate(items):
        j = first_of.get(it.key)
        if i not in rows and j is not None and j in rows:
            rows[i] = rows[j] | {"index": i}
            results[i] = results[j]
    order = sorted(rows)
    return BatchResult(
        rows=[rows[i] for i in order],
        results=[results[i] for i in order] if with_trace else [],
        interrupted=interrupted, resumed=resumed,
    )


#: The batch runner's former name, kept working.
simulate_batch = run_batch

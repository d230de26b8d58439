"""Many closed-loop runs in parallel: ``simulate_batch(scenarios, ...)``.

Each scenario runs in a worker process through exactly the compiled loop a single run uses,
so a batch row equals the single run bit for bit.

Nothing is lost and nothing is counted twice:

- Every input item, of any type, gives a row.  One that is not a valid scenario, or whose
  run raises, gives ``status = "error"`` and its reason; a run that fails gives ``"failed"``;
  the others still finish.
- Each row carries ``key``, a content hash of the validated scenario (with the mode and
  metrics function), so two inputs that describe the same run have the same key.
- With ``jsonl=PATH`` each finished row is appended at once, as strict JSON (NaN and inf
  become ``null``).  Running the batch again on the same file resumes it: rows whose key is
  already there are taken from the file, not re-run, so each key is in the file once.  A torn
  last line (a run killed while writing) is dropped with a warning naming the file and line,
  and that row is run again.
- An interrupted batch (Ctrl-C) returns the rows finished so far; worker processes exit when
  the parent process dies, even by SIGKILL.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from abslab.core.controllers import CONTROLLERS
from abslab.core.metrics import braking_metrics
from abslab.core.provenance import SOURCE_FINGERPRINT
from abslab.core.result import Result, short_repr, strict_json
from abslab.errors import ConfigError
from abslab.workflows.config import Scenario, scenario_from_dict
from abslab.workflows.progress import progress as progress_bar

Mode = Literal["metrics", "full"]
ScenarioLike = Scenario | dict[str, Any] | str


@dataclass
class BatchResult:
    """Rows of a batch, one per scenario, in input order.

    Attributes
    ----------
    rows
        One dict per scenario: ``index``, ``name``, ``key``, ``status`` (``terminated``,
        ``truncated``, ``failed`` or ``error``), ``reason`` and the flattened metrics, as
        the JSON-lines file holds them: a metric that is undefined (NaN) is ``None``.
    results
        In ``"full"`` mode the (decimated) :class:`Result` of each run, ``None`` for errors
        and for rows resumed from the JSON-lines file.
    interrupted
        Whether the batch was interrupted; ``rows`` then holds the finished ones only.
    resumed
        How many rows were taken from the JSON-lines file instead of being run.
    """

    rows: list[dict[str, Any]]
    results: list[Result | None] = field(default_factory=list)
    interrupted: bool = False
    resumed: int = 0

    def to_dataframe(self) -> pd.DataFrame:
        """The rows as a DataFrame indexed by scenario index."""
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
    controller does (its entry's ``code_fingerprint``), so a resumed job recomputes rows
    that older code produced.
    """
    entry = CONTROLLERS.get(sc.controller.kind)  # type: ignore[attr-defined]
    user_code = entry.code_fingerprint(sc.controller) if entry and entry.code_fingerprint else ""
    return _hash(json.dumps(sc.model_dump(mode="json"), sort_keys=True) + "|" + salt
                 + "|code " + SOURCE_FINGERPRINT + user_code)


def run_one(index: int, item: _Item, mode: Mode = "metrics", decimate: int = 1,
            metrics_fn: MetricsFn | None = None) -> tuple[dict[str, Any], Result | None]:
    """Run one item of a batch; never raises for a bad scenario or a failing run."""
    from abslab.workflows.scenarios import run_scenario

    base = {"index": index, "name": item.name, "key": item.key}
    if item.scenario is None:
        return {**base, "status": "error", "reason": item.error}, None
    sc = item.scenario
    try:
        res = run_scenario(sc, trace=mode == "full" or metrics_fn is not None)
    except Exception as exc:  # a batch row records any failure of its scenario
        return {**base, "status": "error", "reason": f"{type(exc).__name__}: {exc}"}, None
    try:
        metrics = (metrics_fn or _flat_metrics)(res, sc)
    except Exception as exc:  # a metric that cannot be computed must not lose the run
        metrics = {"metrics_error": f"{type(exc).__name__}: {exc}"}
    row = {**base, "status": res.status, "reason": res.reason, **metrics}
    return row, (_decimate(res, decimate) if mode == "full" else None)


def _run_chunk(chunk: list[tuple[int, _Item]], mode: Mode, decimate: int,
               metrics_fn: MetricsFn | None) -> list[tuple[dict[str, Any], Result | None]]:
    return [run_one(i, s, mode, decimate, metrics_fn) for i, s in chunk]


def exit_when_gone(pid: int, *, parent: bool = False) -> None:
    """Make this process exit as soon as process ``pid`` is gone (even after a SIGKILL).

    A daemon thread checks twice a second.  With ``parent=True`` (``pid`` is this process's
    parent) the check is that the parent is unchanged, and on Linux the kernel also sends
    SIGKILL at the parent's death (``PR_SET_PDEATHSIG``).
    """
    if parent and sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG = 1

    def alive() -> bool:
        if parent:
            return os.getppid() == pid
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # pragma: no cover - alive, another user's
            pass
        return True

    if not alive():  # gone before the watch started
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if not alive():
                os._exit(1)

    threading.Thread(target=watch, name="abslab-watch", daemon=True).start()


def _worker_init(parent: int) -> None:
    exit_when_gone(parent, parent=True)
    _warm_up()


def _warm_up() -> None:
    # load the compiled loop from the on-disk cache once per worker, not inside the first task
    from abslab.workflows.scenarios import get_scenario, run_scenario

    sc = get_scenario("paper")
    run_scenario(sc.model_copy(update={"sim": sc.sim.model_copy(update={"t_max": 0.01})}))


Done = list[tuple[dict[str, Any], Result | None]]


def _run_chunks(chunks: list[list[tuple[int, _Item]]], workers: int, mode: Mode,
                decimate: int, metrics_fn: MetricsFn | None,
                take: Callable[[Done], None], tick: Callable[[int], None]) -> None:
    """Run the chunks here (one worker or chunk) or on a process pool; ``take`` each as done."""
    if workers == 1 or len(chunks) <= 1:
        for c in chunks:
            done = _run_chunk(c, mode, decimate, metrics_fn)
            take(done)
            tick(len(done))
        return
    with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init,
                             initargs=(os.getpid(),)) as pool:
        pending: set[Future[Done]] = {
            pool.submit(_run_chunk, c, mode, decimate, metrics_fn) for c in chunks}
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    done = fut.result()
                    take(done)
                    tick(len(done))
        except KeyboardInterrupt:
            for fut in pending:
                fut.cancel()
            raise


def read_rows(path: str | Path) -> dict[str, dict[str, Any]]:
    """The rows of a batch's JSON-lines file by key, for resuming.

    A torn last line (no newline at its end, or not valid JSON: a run killed while writing)
    is cut off the file, with a warning naming the file and line, so that the row is run
    again and appended cleanly.  Any other line that is not a JSON object with a ``key`` is
    skipped with a warning.  A key seen twice keeps its first row.
    """
    p = Path(path)
    if not p.exists():
        return {}
    if p.is_dir():
        raise IsADirectoryError(21, "is a directory, not a JSON-lines file", str(p))
    data = p.read_bytes()
    lines = data.split(b"\n")
    if lines and not lines[-1]:
        lines.pop()  # the file ends with a newline, as it should
    last = max((no for no, raw in enumerate(lines) if raw.strip()), default=-1)
    rows: dict[str, dict[str, Any]] = {}
    offset = 0
    for no, raw in enumerate(lines):
        start, offset = offset, offset + len(raw) + 1
        if not raw.strip():
            continue
        try:
            row = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            reason = exc.msg if isinstance(exc, json.JSONDecodeError) else "not UTF-8"
            if no == last:  # the writer was killed in the middle of this line
                warnings.warn(f"{p}:{no + 1}: torn last line ({reason}) dropped; its row is "
                              "run again", RuntimeWarning, stacklevel=2)
                with open(p, "r+b") as f:
                    f.truncate(start)
                break
            warnings.warn(f"{p}:{no + 1}: not valid JSON ({reason}); line skipped",
                          RuntimeWarning, stacklevel=2)
            continue
        if no == len(lines) - 1 and not data.endswith(b"\n"):  # complete but unterminated
            with open(p, "ab") as f:
                f.write(b"\n")
        if not isinstance(row, dict) or not isinstance(row.get("key"), str):
            what = "a JSON object" if isinstance(row, dict) else f"a JSON {type(row).__name__}"
            warnings.warn(f"{p}:{no + 1}: {what} without a 'key' (not a batch row, or written "
                          "by an older abslab); line skipped", RuntimeWarning, stacklevel=2)
            continue
        rows.setdefault(row["key"], row)
    return rows


def run_batch(
    scenarios: Sequence[object],
    *,
    mode: Mode = "metrics",
    decimate: int = 1,
    workers: int | None = None,
    chunksize: int | None = None,
    progress: bool = False,
    jsonl: str | Path | None = None,
    metrics_fn: MetricsFn | None = None,
) -> BatchResult:
    """Run many scenarios in parallel over all cores.

    Parameters
    ----------
    scenarios
        :class:`Scenario` objects, plain dicts (validated per row) or built-in names; they may
        differ in plant parameters, roads, initial speeds, gains and controllers.  Any other
        item gives an ``error`` row.
    mode
        ``"metrics"``: only the metrics of each run come back (memory O(N)), accumulated by
        the compiled loop while it runs, without per-sample traces (so the learning metrics
        of the neuro-fuzzy scheme, which need traces, are left out);
        ``"full"``: also every signal, decimated by ``decimate``, and the learning metrics.
    decimate
        Keep every ``decimate``-th sample of the traces in ``"full"`` mode (≥ 1).
    workers
        Worker processes (≥ 1); default all cores.  1 runs everything in this process.
    chunksize
        Scenarios per task (≥ 1); default about N / (8 × workers).
    progress
        Show a progress bar on stderr.
    jsonl
        Append each finished row, as it arrives, to this JSON-lines file; rows already in
        it (same key) are resumed from it instead of being run again.
    metrics_fn
        ``f(result, scenario) -> dict`` for each row (a module-level function, so that worker
        processes can receive it; runs with traces); default: slip errors, stop time and
        distance, lock-up, command total variation, and in ``"full"`` mode learning.

    Returns
    -------
    BatchResult
        Rows in input order; after Ctrl-C, the rows finished so far, ``interrupted = True``.
    """
    if isinstance(decimate, bool) or not isinstance(decimate, int) or decimate < 1:
        raise ConfigError(f"decimate = {decimate!r}: must be an integer >= 1")
    if mode not in ("metrics", "full"):
        raise ConfigError(f"mode = {mode!r}: must be 'metrics' or 'full'")
    for what, v in (("workers", workers), ("chunksize", chunksize)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ConfigError(f"{what} = {v!r}: must be an integer >= 1 (or None: automatic)")
    if isinstance(scenarios, str | dict | Scenario):
        raise ConfigError("scenarios: give a list of scenarios (a single one in a list)")
    salt = f"{mode}|{decimate}|" + (
        "" if metrics_fn is None else f"{metrics_fn.__module__}.{metrics_fn.__qualname__}")
    items = [_prepare(raw, salt) for raw in scenarios]
    workers = workers or os.cpu_count() or 1
    done_rows = read_rows(jsonl) if jsonl is not None else {}
    rows: dict[int, dict[str, Any]] = {}
    results: dict[int, Result | None] = {}
    first_of: dict[str, int] = {}  # key -> index of its first item (the one that runs)
    todo: list[tuple[int, _Item]] = []
    resumed = 0
    for i, it in enumerate(items):
        if it.key in done_rows:
            rows[i] = done_rows[it.key] | {"index": i}
            results[i] = None
            resumed += 1
        elif it.key not in first_of:
            first_of[it.key] = i
            todo.append((i, it))
    chunk = chunksize or max(1, len(todo) // (8 * workers))
    chunks = [todo[i:i + chunk] for i in range(0, len(todo), chunk)]
    sink = open(jsonl, "a") if jsonl is not None else None  # closed in the finally below

    def take(done: Iterable[tuple[dict[str, Any], Result | None]]) -> None:
        for row, res in done:
            line = strict_json(row)
            # the row as the file holds it (NaN as None), so resumed and new rows are alike
            rows[row["index"]] = json.loads(line)
            results[row["index"]] = res
            if sink is not None:
                sink.write(line + "\n")
                sink.flush()

    interrupted = False
    try:
        with progress_bar(len(todo), progress) as tick:
            _run_chunks(chunks, workers, mode, decimate, metrics_fn, take, tick)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if sink is not None:
            sink.close()
    # an item whose key an earlier item of this batch ran gets that row
    for i, it in enumerate(items):
        j = first_of.get(it.key)
        if i not in rows and j is not None and j in rows:
            rows[i] = rows[j] | {"index": i}
            results[i] = results[j]
    order = sorted(rows)
    return BatchResult(
        rows=[rows[i] for i in order],
        results=[results[i] for i in order] if mode == "full" else [],
        interrupted=interrupted, resumed=resumed,
    )


#: The batch runner's former name, kept working.
simulate_batch = run_batch

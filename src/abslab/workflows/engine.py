"""The engine of studies and tuning: runs on an executor, kept in the row store.

- **Executor.**  A Dask cluster by default (:class:`~abslab.workflows.executors.DaskExecutor`:
  a ``LocalCluster`` sized to the machine, or ``scheduler="tcp://host:port"``), or the local
  process pool (``executor="local"``, no Dask needed): the interface of
  :mod:`abslab.workflows.executors`, the one the batch runner uses too.
- **Tasks** are chunks of runs in the metrics-only mode (:func:`abslab.workflows.batch.run_one`,
  the batch runner's own function, so a row equals the batch's bit for bit).  The chunk size
  keeps each task at a few tenths of a second, so the scheduler's few milliseconds per task
  stay a small share.
- **Results.**  Every finished chunk is one part file of the store
  (:class:`~abslab.workflows.store.RowStore`, the one batches and comparisons write).  Every
  row carries ``key``, a content hash of its validated scenario and of the code; a run skips
  the keys already in the store, so resuming after Ctrl-C, a killed client or a killed worker
  leaves every key exactly once.  A failed run is a row with its status and reason.
- **Progress** with rate and ETA on stderr (tqdm).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from abslab._version import __version__
from abslab.workflows.batch import BatchResult, _Item, compile_first, run_one, scenario_key
from abslab.workflows.config import Scenario
from abslab.workflows.executors import Executor, ExecutorName, make_executor
from abslab.workflows.progress import progress as progress_bar
from abslab.workflows.store import RowStore

#: Aim for tasks of about this many runs' worth of work; see :func:`chunk_size`.
TARGET_TASKS_PER_WORKER = 8
MAX_CHUNK = 200


@dataclass(frozen=True)
class Run:
    """One run of a study: its validated scenario, its key and the columns it adds to its row."""

    scenario: Scenario
    key: str
    columns: dict[str, Any]


def run_key(sc: Scenario) -> str:
    """The store key of a run: scenario content hash, abslab's version, source fingerprint."""
    return scenario_key(sc, f"metrics||engine|abslab {__version__}")


def chunk_size(n_runs: int, n_workers: int) -> int:
    """Runs per task.

    About :data:`TARGET_TASKS_PER_WORKER` tasks per worker, at most :data:`MAX_CHUNK` runs
    (so a lost task costs little), at least 1.
    """
    return max(1, min(MAX_CHUNK, n_runs // max(1, TARGET_TASKS_PER_WORKER * n_workers)))


def run_chunk(runs: list[Run]) -> list[dict[str, Any]]:
    """Run a chunk on a worker: one row per run (never raises for a bad or failing run)."""
    rows = []
    for r in runs:
        row, _ = run_one(0, _Item(r.scenario.name, r.key, r.scenario))
        row.pop("index")
        rows.append({**r.columns, **row})
    return rows


def read_dataset(dataset: str | Path) -> pd.DataFrame:
    """The row table of a store folder: every row, one per key."""
    return RowStore(dataset).read()


class Engine:
    """Runs of studies and tuning: ``with Engine() as eng: eng.run(runs, store)``.

    Parameters
    ----------
    scheduler
        Address of a running Dask scheduler (``tcp://host:8786``); ``None`` starts a local
        cluster of ``workers`` single-threaded processes and closes it at the end.
    workers
        Worker processes; default all cores.
    executor
        ``"dask"`` (default), ``"local"`` (a process pool, no Dask), or an
        :class:`~abslab.workflows.executors.Executor`.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None, *,
                 executor: ExecutorName | Executor = "dask") -> None:
        self.executor = make_executor(executor, workers=workers, scheduler=scheduler)
        self.workers = self.executor.workers

    def __enter__(self) -> Engine:
        self.executor.__enter__()
        self.workers = self.executor.workers
        return self

    def __exit__(self, *exc: object) -> None:
        self.executor.__exit__(*exc)

    def run(self, runs: Sequence[Run], store: str | Path | RowStore | None = None, *,
            chunk: int | None = None, progress: bool = True,
            on_rows: Callable[[list[dict[str, Any]]], None] | None = None) -> BatchResult:
        """Run what is not yet in ``store``; returns the new rows (``resumed``: runs skipped).

        With ``store`` (a folder) each finished chunk becomes a part file at once.  Runs
        whose key is already there are skipped, as are repeated keys within ``runs``.
        Ctrl-C cancels what is pending and raises :class:`KeyboardInterrupt` once the
        finished chunks are written.
        """
        rs = store if isinstance(store, RowStore) or store is None else RowStore(store)
        if rs is not None:
            rs.prepare()
        seen = rs.keys() if rs is not None else set()
        todo: list[Run] = []
        for r in runs:
            if r.key not in seen:
                seen.add(r.key)
                todo.append(r)
        size = chunk or chunk_size(len(todo), self.workers)
        chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
        new: list[dict[str, Any]] = []
        if len(todo) > 1:  # compile here, said before the bar, not silently in each worker
            compile_first((r.scenario for r in todo), trace=False)
        with progress_bar(len(todo), progress) as tick:
            for rows in self.executor.map_unordered(run_chunk, chunks):
                if rs is not None:
                    rows = rs.write(rows)
                new.extend(rows)
                if on_rows is not None:
                    on_rows(rows)
                tick(len(rows))
        return BatchResult(rows=new, resumed=len(runs) - len(todo))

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

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, overload

import pandas as pd

from abslab._version import __version__
from abslab.core.controllers.user import warn_state_changed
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


class Chunks(Sequence[list[Run]]):
    """The tasks of a map, each chunk built only when the executor takes it.

    The runs ``todo`` (indices into ``runs``) in chunks of ``size``.

    With a lazy ``runs`` (a study's) the client holds only the chunks in flight: the
    executors take tasks as workers free up (issue 33: a study of 1,000,000 draws held every
    run's scenario before the first ran).
    """

    def __init__(self, runs: Sequence[Run], todo: list[int], size: int) -> None:
        self.runs, self.todo, self.size = runs, todo, size

    def __len__(self) -> int:
        return -(-len(self.todo) // self.size)

    @overload
    def __getitem__(self, k: int) -> list[Run]: ...

    @overload
    def __getitem__(self, k: slice) -> Sequence[list[Run]]: ...

    def __getitem__(self, k: int | slice) -> list[Run] | Sequence[list[Run]]:
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        if not -len(self) <= k < len(self):
            raise IndexError(k)
        k %= len(self)
        return [self.runs[j] for j in self.todo[k * self.size:(k + 1) * self.size]]

    def __iter__(self) -> Iterator[list[Run]]:
        return (self[k] for k in range(len(self)))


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
        # a lazy sequence (a study's runs) gives its keys without building its runs
        keys: Sequence[str] = getattr(runs, "keys", None) or [r.key for r in runs]
        todo: list[int] = []
        for i, key in enumerate(keys):
            if key not in seen:
                seen.add(key)
                todo.append(i)
        size = chunk or chunk_size(len(todo), self.workers)
        chunks = Chunks(runs, todo, size)
        new: list[dict[str, Any]] = []
        if len(todo) > 1:  # compile here, said before the bar, not silently in each worker
            firsts = getattr(runs, "firsts", None)
            compile_first(firsts() if firsts is not None else (runs[i].scenario for i in todo),
                          trace=False)
        with progress_bar(len(todo), progress) as tick:
            for rows in self.executor.map_unordered(run_chunk, chunks):
                if rs is not None:
                    rows = rs.write(rows)
                new.extend(rows)
                if on_rows is not None:
                    on_rows(rows)
                tick(len(rows))
        warn_state_changed(new)
        return BatchResult(rows=new, resumed=len(runs) - len(todo))

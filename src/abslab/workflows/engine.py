"""The distributed engine: runs on ``dask.distributed``, kept in a Parquet dataset.

- **Cluster.**  By default a ``LocalCluster`` sized to the machine (one single-threaded
  worker process per core), started and closed here; ``scheduler="tcp://host:port"`` uses an
  existing cluster.  A worker plugin compiles (or loads from the on-disk cache) the core
  once per worker before it takes work; the client warms the cache first, so local workers
  only load it and never race to write it.
- **Tasks** are chunks of runs in the metrics-only mode (:func:`abslab.workflows.batch.run_one`, the
  batch runner's own function, so a row equals the batch's bit for bit).  The chunk size
  keeps each task at a few tenths of a second, so the scheduler's few milliseconds per task
  stay a small share.
- **Results.**  Every finished chunk is one part file ``part-<hash>.parquet`` of the dataset
  folder, written to a temporary name and renamed.  Every row carries ``key``, a content hash
  of its validated scenario and abslab's version; a run skips the keys already in the
  dataset, so resuming after Ctrl-C, a killed client or a killed worker leaves every key
  exactly once.  A failed run is a row with its status and reason.
- **Progress** with rate and ETA on stderr (tqdm).

``dask[distributed]`` is an optional dependency (``pip install "abslab[study]"``).
"""

from __future__ import annotations

import hashlib
import importlib
import os
from collections.abc import Callable, Sequence
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from distributed.diagnostics.plugin import WorkerPlugin

from abslab._version import __version__
from abslab.core.provenance import SOURCE_FINGERPRINT
from abslab.core.result import atomic_write, prepare_output_dir
from abslab.errors import ConfigError
from abslab.workflows.batch import _Item, _warm_up, exit_when_gone, run_one, scenario_key
from abslab.workflows.config import Scenario
from abslab.workflows.progress import progress as progress_bar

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
    """The dataset key of a run: scenario content hash, abslab's version, source fingerprint."""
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
        rows.append({**r.columns, **row, "abslab_version": __version__,
                     "source_fingerprint": SOURCE_FINGERPRINT})
    return rows


def read_keys(dataset: Path) -> set[str]:
    """The keys already in a dataset folder (its finished part files)."""
    import pyarrow.parquet as pq

    keys: set[str] = set()
    for part in sorted(dataset.glob("part-*.parquet")):
        keys.update(pq.read_table(part, columns=["key"]).column("key").to_pylist())
    return keys


def read_dataset(dataset: Path) -> pd.DataFrame:
    """Every row of a dataset folder, one per key."""
    parts = sorted(dataset.glob("part-*.parquet"))
    if not parts:
        return pd.DataFrame()
    df = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    return df.drop_duplicates("key", keep="first").reset_index(drop=True)


def _write_part(dataset: Path, rows: list[dict[str, Any]]) -> Path:
    keys = sorted(r["key"] for r in rows)
    name = hashlib.sha256("|".join(keys).encode()).hexdigest()[:16]
    p = dataset / f"part-{name}.parquet"
    df = pd.DataFrame(rows)
    atomic_write(p, lambda tmp: df.to_parquet(tmp, index=False))
    return p


class _WarmUp(WorkerPlugin):
    """Worker plugin: compile or load the core before the worker takes tasks.

    With ``watch_pid`` (the client that started a local cluster) the worker also exits once
    that process is gone, so a killed client leaves no workers behind.
    """

    name = "abslab-warm-up"

    def __init__(self, watch_pid: int | None) -> None:
        self.watch_pid = watch_pid

    def setup(self, worker: Any) -> None:
        _warm_up()
        if self.watch_pid is not None:
            exit_when_gone(self.watch_pid)


class Engine:
    """A Dask client for abslab's runs: ``with Engine() as eng: eng.run(runs, dataset)``.

    Parameters
    ----------
    scheduler
        Address of a running scheduler (``tcp://host:8786``); ``None`` starts a
        ``LocalCluster`` of ``workers`` single-threaded processes and closes it at the end.
    workers
        Worker processes of the local cluster; default all cores.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None) -> None:
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                    or workers < 1):
            raise ConfigError(f"workers = {workers!r}: must be an integer >= 1")
        self.scheduler = scheduler
        self.workers = workers or os.cpu_count() or 1
        self.client: Any = None
        self._cluster: Any = None

    def __enter__(self) -> Engine:
        dist: Any = importlib.import_module("distributed")
        _warm_up()  # write the compile cache once, here, before any worker loads it
        if self.scheduler is None:
            # ":0": the scheduler's HTTP endpoints on a free port, so that a second cluster
            # (or a scheduler already on 8787) does not collide
            self._cluster = dist.LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                         processes=True, dashboard_address=":0",
                                         silence_logs=40)
            self.client = dist.Client(self._cluster)
            watch: int | None = os.getpid()
        else:
            try:
                self.client = dist.Client(self.scheduler, timeout=20)
            except OSError as exc:
                raise ConfigError(f"scheduler = {self.scheduler!r}: cannot connect: "
                                  f"{exc}") from None
            watch = None
        self.client.register_plugin(_WarmUp(watch), name=_WarmUp.name)
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        return self

    def __exit__(self, *exc: object) -> None:
        with suppress(Exception):
            self.client.close()
        if self._cluster is not None:
            with suppress(Exception):
                self._cluster.close()

    def run(self, runs: Sequence[Run], dataset: str | Path | None = None, *,
            chunk: int | None = None, progress: bool = True,
            on_rows: Callable[[list[dict[str, Any]]], None] | None = None
            ) -> tuple[list[dict[str, Any]], int]:
        """Run what is not yet in ``dataset``; returns (the new rows, runs skipped).

        With ``dataset`` (a folder) each finished chunk becomes a part file at once.  Runs
        whose key is already there are skipped, as are repeated keys within ``runs``.
        Ctrl-C cancels what is pending and raises :class:`KeyboardInterrupt` once the
        finished chunks are written.
        """
        as_completed: Any = importlib.import_module("distributed").as_completed
        d = prepare_output_dir(dataset) if dataset is not None else None
        done = read_keys(d) if d is not None else set()
        todo: list[Run] = []
        seen = set(done)
        for r in runs:
            if r.key not in seen:
                seen.add(r.key)
                todo.append(r)
        skipped = len(runs) - len(todo)
        size = chunk or chunk_size(len(todo), self.workers)
        chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
        new: list[dict[str, Any]] = []
        futures = self.client.map(run_chunk, chunks, pure=False)
        with progress_bar(len(todo), progress) as tick:
            try:
                for fut in as_completed(futures):
                    rows = fut.result()
                    if d is not None:
                        _write_part(d, rows)
                    new.extend(rows)
                    if on_rows is not None:
                        on_rows(rows)
                    tick(len(rows))
            except KeyboardInterrupt:
                self.client.cancel(futures)
                raise
        return new, skipped



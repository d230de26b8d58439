"""Where runs are executed: one interface over a local process pool and a Dask cluster.

An :class:`Executor` maps a module-level function over a list of tasks (chunks of runs) and
yields each result as it finishes, in any order; it is a context manager that starts and
stops its workers.  Batches, comparisons, studies and tuning all take one:

- :class:`LocalExecutor` (``"local"``): this process for one worker, else a
  ``concurrent.futures`` process pool whose workers load the compiled core before their first
  task and exit when this process dies, even by SIGKILL;
- :class:`DaskExecutor` (``"dask"``, needs ``abslab[study]``): a ``dask.distributed``
  ``LocalCluster`` of single-threaded worker processes sized to the machine, started and
  closed here, or an existing cluster (``scheduler="tcp://host:8786"``).  A worker plugin
  loads the compiled core once per worker; the client writes the compile cache first, so
  local workers only load it.

Ctrl-C while results are awaited cancels the pending tasks and raises
:class:`KeyboardInterrupt`; the results already yielded are the caller's to keep.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Literal, Protocol, TypeVar

from abslab.errors import AbslabError, ConfigError

T = TypeVar("T")
R = TypeVar("R")

ExecutorName = Literal["local", "dask"]
EXECUTORS: tuple[ExecutorName, ...] = ("local", "dask")


class Executor(Protocol):
    """Runs tasks on workers; ``workers`` is how many run at once."""

    workers: int

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        """``fn(task)`` for every task, each result as it finishes."""
        ...


#: Local worker processes per core at most: more only adds processes (each with its own
#: compiled core in memory) competing for the same cores.
WORKERS_PER_CORE = 4


def max_workers() -> int:
    """The most local worker processes this machine takes (:data:`WORKERS_PER_CORE` a core)."""
    return WORKERS_PER_CORE * (os.cpu_count() or 1)


def _check_workers(workers: object) -> int | None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ConfigError(f"workers = {workers!r}: must be an integer >= 1 (or None: all cores)")
    if isinstance(workers, int) and workers > max_workers():
        # 100,000 were accepted: no worker started in 90 s while the client grew 8 MB/s
        raise ConfigError(f"workers = {workers}: must be at most {max_workers()} "
                          f"({WORKERS_PER_CORE} per core on this {os.cpu_count()}-core "
                          "machine)")
    return workers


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


def warm_up() -> None:
    """Load the compiled loop (from the on-disk cache) once, not inside the first task."""
    from abslab.workflows.scenarios import get_scenario, run_scenario

    sc = get_scenario("paper")
    run_scenario(sc.model_copy(update={"sim": sc.sim.model_copy(update={"t_max": 0.01})}))


def _worker_init(parent: int) -> None:
    exit_when_gone(parent, parent=True)
    warm_up()


class LocalExecutor:
    """A local process pool, or this process for one worker.

    Parameters
    ----------
    workers
        Worker processes (≥ 1); default all cores.  1 runs every task in this process.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = _check_workers(workers) or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None

    def __repr__(self) -> str:
        return f"LocalExecutor(workers={self.workers})"

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        """Each task's result as it finishes (in order, in this process, for one worker)."""
        if self.workers == 1 or len(tasks) <= 1:
            for t in tasks:
                yield fn(t)
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init,
                                             initargs=(os.getpid(),))
        pending: set[Future[R]] = {self._pool.submit(fn, t) for t in tasks}
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    yield fut.result()
        finally:  # Ctrl-C, an error, or the caller stopped early: nothing is left running
            for fut in pending:
                fut.cancel()


#: Seconds a Dask cluster may have no workers while tasks are left (:class:`DaskExecutor`).
NO_WORKERS_TIMEOUT = 60.0
#: How often [s] :class:`DaskExecutor` asks the scheduler for its workers while it waits.
WORKER_CHECK = 2.0
_POLL = 0.02  # [s] between looks for finished tasks


class DaskExecutor:
    """A ``dask.distributed`` cluster: a local one started here, or ``scheduler``'s.

    Parameters
    ----------
    scheduler
        Address of a running scheduler (``tcp://host:8786``); ``None`` starts a
        ``LocalCluster`` of ``workers`` single-threaded processes and closes it at the end.
    workers
        Worker processes of the local cluster; default all cores.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None) -> None:
        self.scheduler = scheduler
        self.workers = _check_workers(workers) or os.cpu_count() or 1
        self.client: Any = None
        self._cluster: Any = None

    def __repr__(self) -> str:
        where = self.scheduler or f"a local cluster of {self.workers}"
        return f"DaskExecutor({where})"

    def __enter__(self) -> DaskExecutor:
        try:
            dist: Any = importlib.import_module("distributed")
        except ImportError:
            raise ConfigError("executor = 'dask': needs dask.distributed; install it with "
                              "pip install 'abslab[study]', or use executor = 'local'") from None
        warm_up()  # write the compile cache once, here, before any worker loads it
        if self.scheduler is None:
            # "127.0.0.1:0": the scheduler's HTTP endpoints on a free port of this machine
            # only (":0" listened on every interface, unauthenticated), so that a second
            # cluster (or a scheduler already on 8787) does not collide either
            # the workers ignore SIGINT: a terminal's Ctrl-C reaches the whole process group,
            # and each worker printed its own KeyboardInterrupt traceback (67 lines for a
            # study); this process takes the Ctrl-C and closes the cluster
            with _sigint_ignored():
                self._cluster = dist.LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                                  processes=True, host="127.0.0.1",
                                                  dashboard_address="127.0.0.1:0",
                                                  silence_logs=40)
            self.client = dist.Client(self._cluster)
            watch: int | None = os.getpid()
        else:
            try:
                self.client = dist.Client(self.scheduler, timeout=20)
            except (OSError, ValueError, TypeError) as exc:
                # Dask's own words ("missing port number in address ''") named no option
                what = "cannot connect" if isinstance(exc, OSError) else "not an address"
                raise ConfigError(f"scheduler = {self.scheduler!r}: {what} (expected "
                                  f"tcp://HOST:PORT): {exc}") from None
            watch = None
        plugin = _warm_up_plugin(watch)
        self.client.register_plugin(plugin, name=plugin.name)
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        return self

    def __exit__(self, *exc: object) -> None:
        with contextlib.suppress(Exception):
            self.client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        """Each task's result as it finishes; Ctrl-C cancels the pending tasks.

        A cluster that has had no workers for :data:`NO_WORKERS_TIMEOUT` seconds while tasks
        are left (an external one whose workers all died waited for ever, silently) ends
        the map with a one-line error naming the scheduler; what finished is kept.
        """
        if self.client is None:
            raise RuntimeError("DaskExecutor: use it as a context manager (with ... as ex:)")
        as_completed: Any = importlib.import_module("distributed").as_completed
        futures = self.client.map(fn, list(tasks), pure=False)
        ac = as_completed(futures)
        left = len(futures)
        idle_since: float | None = None
        checked = 0.0
        try:
            while not ac.is_empty():
                if ac.has_ready():
                    for fut in ac.next_batch(block=False):
                        left -= 1
                        yield fut.result()
                    continue
                time.sleep(_POLL)
                now = time.monotonic()
                if now - checked < WORKER_CHECK:
                    continue
                checked = now
                if self.client.nthreads():
                    idle_since = None
                    continue
                idle_since = now if idle_since is None else idle_since
                if now - idle_since >= NO_WORKERS_TIMEOUT:
                    addr = self.scheduler or self.client.scheduler.address
                    raise AbslabError(
                        f"scheduler = {addr!r}: the cluster has had no workers for "
                        f"{NO_WORKERS_TIMEOUT:g} s with {left} of {len(futures)} tasks left; "
                        f"what finished is kept: start workers (dask worker {addr}) and "
                        "run it again to resume")
        finally:
            self.client.cancel(futures)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while the block runs (its child processes inherit that), then restored.

    Only in the main thread, where Python handles signals; elsewhere nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _warm_up_plugin(watch_pid: int | None) -> Any:
    """A Dask worker plugin: load the core before the worker takes tasks.

    With ``watch_pid`` (the client that started a local cluster) the worker also exits once
    that process is gone, so a killed client leaves no workers behind.
    """
    from distributed.diagnostics.plugin import WorkerPlugin

    class WarmUp(WorkerPlugin):
        name = "abslab-warm-up"

        def __init__(self, pid: int | None) -> None:
            self.watch_pid = pid

        def setup(self, worker: Any) -> None:
            warm_up()
            if self.watch_pid is not None:
                exit_when_gone(self.watch_pid)

    return WarmUp(watch_pid)


def make_executor(executor: ExecutorName | Executor = "local", *, workers: int | None = None,
                  scheduler: str | None = None) -> Executor:
    """An executor by name (``"local"`` or ``"dask"``), or the one given."""
    if not isinstance(executor, str):
        return executor
    if executor == "local":
        if scheduler is not None:
            raise ConfigError(f"scheduler = {scheduler!r}: only the 'dask' executor takes a "
                              "scheduler")
        return LocalExecutor(workers)
    if executor == "dask":
        return DaskExecutor(scheduler, workers)
    raise ConfigError(f"executor = {executor!r}: must be one of {', '.join(EXECUTORS)}")

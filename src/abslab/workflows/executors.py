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
import itertools
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Literal, Protocol, TypeVar

from abslab.errors import AbslabError, ConfigError, WorkerLostError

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


#: Tasks submitted ahead per worker: enough to keep every worker busy, few enough that a map
#: of many lazily built tasks holds only these in the client (and the scheduler).
IN_FLIGHT = 4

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
        # at most IN_FLIGHT tasks a worker are submitted: a task is taken from ``tasks`` (and
        # a lazy one built) only as a worker frees up, so the client's memory is bounded
        left = iter(tasks)
        pending: set[Future[R]] = {self._pool.submit(fn, t)
                                   for t in itertools.islice(left, IN_FLIGHT * self.workers)}
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for t in itertools.islice(left, len(finished)):
                    pending.add(self._pool.submit(fn, t))
                for fut in finished:
                    try:
                        result = fut.result()
                    except BrokenProcessPool:  # it was "internal error: BrokenProcessPool"
                        broken, self._pool = self._pool, None  # it takes no more tasks
                        if broken is not None:
                            broken.shutdown(wait=False, cancel_futures=True)
                        raise WorkerLostError(
                            "a worker process died (killed, or out of memory) while it ran; "
                            "what finished is kept: run the command again to resume") from None
                    yield result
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
        self._config: Any = None  # the Dask setting held while the local cluster lives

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
        with _sigint_deferred() as pressed:  # Dask's calls are not interrupted (see below)
            try:
                if self.scheduler is None:
                    # "127.0.0.1:0": the scheduler's HTTP endpoints on a free port of this
                    # machine only (":0" listened on every interface, unauthenticated), so
                    # that a second cluster (or a scheduler already on 8787) does not collide
                    with self._quiet_workers():
                        self._cluster = dist.LocalCluster(
                            n_workers=self.workers, threads_per_worker=1, processes=True,
                            host="127.0.0.1", dashboard_address="127.0.0.1:0",
                            silence_logs=50)
                self._connect(dist)
            except BaseException:
                self.__exit__()
                raise
        if pressed.is_set():
            self.__exit__()
            raise KeyboardInterrupt
        return self

    def _quiet_workers(self) -> contextlib.AbstractContextManager[Any]:
        """Have the local cluster's workers ignore SIGINT; the context to start it in.

        A terminal's Ctrl-C reaches the whole process group, and each worker printed its own
        KeyboardInterrupt traceback (67 lines for a study); this process takes the Ctrl-C and
        closes the cluster.  Where it can, the workers are forked from a fork server started
        ignoring SIGINT, which its children inherit, so this process keeps its own Ctrl-C
        while the cluster starts.  Elsewhere SIGINT is ignored while the cluster starts (the
        workers inherit that), and a Ctrl-C in those seconds is lost (the study ran on).
        """
        import multiprocessing
        import multiprocessing.forkserver

        if ("forkserver" not in multiprocessing.get_all_start_methods()
                or threading.current_thread() is not threading.main_thread()):
            return _sigint_ignored()
        dask: Any = importlib.import_module("dask")
        utils: Any = importlib.import_module("distributed.utils")
        self._config = dask.config.set({"distributed.worker.multiprocessing-method":
                                        "forkserver"})
        utils.get_mp_context()  # the fork server's preload, set before it starts
        with _sigint_ignored():  # milliseconds: the server's own start
            multiprocessing.forkserver.ensure_running()
        return contextlib.nullcontext()

    def _connect(self, dist: Any) -> None:
        """The client, its worker plugin and the number of workers."""
        if self._cluster is not None:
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

    def __exit__(self, *exc: object) -> None:
        with _sigint_deferred() as pressed:  # a Ctrl-C while the cluster closes: after it
            if self.client is not None:
                with contextlib.suppress(Exception):
                    self.client.close()
            if self._cluster is not None:
                with contextlib.suppress(Exception):
                    self._cluster.close()
        self.client = self._cluster = None
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None
        if pressed.is_set() and (not exc or exc[0] is None):
            raise KeyboardInterrupt

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[R]:
        """Each task's result as it finishes; Ctrl-C cancels the pending tasks.

        A cluster that has had no workers for :data:`NO_WORKERS_TIMEOUT` seconds while tasks
        are left (an external one whose workers all died waited for ever, silently) ends
        the map with a one-line error naming the scheduler; what finished is kept.
        """
        if self.client is None:
            raise RuntimeError("DaskExecutor: use it as a context manager (with ... as ex:)")
        as_completed: Any = importlib.import_module("distributed").as_completed
        left = iter(tasks)
        ahead = IN_FLIGHT * max(self.workers, 1)
        with _sigint_deferred():  # tasks go out as workers free up (see LocalExecutor)
            live = {f: None for f in self.client.map(fn, list(itertools.islice(left, ahead)),
                                                     pure=False)}
        ac = as_completed(list(live))
        watch = _WorkerWatch(self.scheduler or self.client.scheduler.address, len(tasks))
        try:
            while not ac.is_empty():
                # Dask's blocking calls are made with Ctrl-C deferred: a KeyboardInterrupt
                # raised inside one (distributed's sync() before its future exists) made
                # Tornado log a NameError traceback on the way out; it is raised here instead
                with _sigint_deferred() as pressed:
                    results = self._next_results(ac, watch, pressed)
                    if not pressed.is_set():
                        for fut, _ in results:
                            live.pop(fut, None)
                        more = list(itertools.islice(left, len(results)))
                        if more:
                            for fut in self.client.map(fn, more, pure=False):
                                live[fut] = None
                                ac.add(fut)
                if pressed.is_set():
                    raise KeyboardInterrupt
                yield from (value for _, value in results)
        finally:
            with _sigint_deferred():
                self.client.cancel(list(live))

    def _next_results(self, ac: Any, watch: _WorkerWatch,
                      pressed: threading.Event) -> list[tuple[Any, Any]]:
        """The next finished tasks' futures and results; none once Ctrl-C was pressed."""
        while not pressed.is_set():
            if ac.has_ready():
                done = [(fut, fut.result()) for fut in ac.next_batch(block=False)]
                watch.left -= len(done)
                return done
            time.sleep(_POLL)
            watch.check(self.client)
        return []


class _WorkerWatch:
    """Ends a map whose cluster has had no workers for :data:`NO_WORKERS_TIMEOUT` seconds."""

    def __init__(self, address: str, tasks: int) -> None:
        self.address = address
        self.tasks = tasks
        self.left = tasks
        self.idle_since: float | None = None
        self.checked = 0.0

    def check(self, client: Any) -> None:
        """Ask for the workers every :data:`WORKER_CHECK` seconds; raise after the timeout."""
        now = time.monotonic()
        if now - self.checked < WORKER_CHECK:
            return
        self.checked = now
        if client.nthreads():
            self.idle_since = None
            return
        self.idle_since = now if self.idle_since is None else self.idle_since
        if now - self.idle_since >= NO_WORKERS_TIMEOUT:
            raise AbslabError(
                f"scheduler = {self.address!r}: the cluster has had no workers for "
                f"{NO_WORKERS_TIMEOUT:g} s with {self.left} of {self.tasks} tasks left; what "
                f"finished is kept: start workers (dask worker {self.address}) and run it "
                "again to resume")


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[threading.Event]:
    """A Ctrl-C while the block runs is noted in the event it yields, not raised in it.

    The caller raises :class:`KeyboardInterrupt` after the block, at a point of its choosing.
    A second Ctrl-C raises at once (the way out of a block that hangs).  Only in the main
    thread and only over Python's default handler; anything else is left as it is.
    """
    pressed = threading.Event()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield pressed
        return

    def note(signum: int, frame: object) -> None:
        if pressed.is_set():
            raise KeyboardInterrupt
        pressed.set()

    signal.signal(signal.SIGINT, note)
    try:
        yield pressed
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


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

"""The result of a closed-loop run: every signal as an array, the scenario and how it ended."""

from __future__ import annotations

import contextlib
import errno
import functools
import json
import math
import os
import platform
import re
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from abslab.core.params import names_of
from abslab.core.provenance import provenance
from abslab.errors import AbslabError

Status = Literal["terminated", "truncated", "failed"]


@dataclass
class Result:
    """Signals of one run, sampled at the controller's instants t_k = k Ts.

    Attributes
    ----------
    signals
        Column name -> array, all of the same length; ``t`` is the time.  Controller internals
        are prefixed ``ctrl.``.
    status
        ``"terminated"`` (car rim speed fell below v_stop), ``"truncated"`` (reached t_max) or
        ``"failed"`` (the state became non-finite; ``reason`` says more).
    t_end
        Time at which the run ended [s].
    final_state
        Plant state at ``t_end``.
    config
        The scenario as plain data.
    seed
        Seed of the run's random generator.
    reason
        Why a failed run failed.
    surface_names
        The road's surfaces, by segment index (the ``surface`` signal).
    accumulated
        The metrics accumulated while the run ran, per road segment (see
        :data:`abslab.core.loop.AccSlot`); present with and without traces.
    n_samples
        Number of samples taken.
    Ts
        Sampling period [s].
    command_range
        The plant's admissible command range (for the chattering metrics).
    vectors
        Vector-valued controller state as samples × size arrays (``ctrl.theta``: the
        network's parameters in θ order); its columns are also in ``signals``, as views.
    vector_layouts
        Each vector's layout (``{"layout": "ts_network", "I": 3, "J": 3, "columns": [...]}``),
        written into the manifest, so a reader never parses it back from column names.
    """

    signals: dict[str, NDArray[np.float64]]
    status: Status
    t_end: float
    final_state: NDArray[np.float64]
    config: dict[str, object] = field(default_factory=dict)
    seed: int | None = None
    reason: str = ""
    surface_names: tuple[str, ...] = ()
    accumulated: dict[str, Any] = field(default_factory=dict)
    n_samples: int = -1
    Ts: float = math.nan
    command_range: tuple[float, float] = (math.nan, math.nan)
    vectors: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    vector_layouts: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.n_samples < 0:
            self.n_samples = len(self.signals.get("t", ()))

    def __getitem__(self, key: str) -> NDArray[np.float64]:
        if not self.signals:
            raise KeyError(f"{key!r}: this run was simulated without traces (trace=False); "
                           "only its accumulated metrics are kept")
        return self.signals[key]

    @property
    def has_traces(self) -> bool:
        """Whether the per-sample signals were recorded."""
        return bool(self.signals)

    @property
    def t(self) -> NDArray[np.float64]:
        """Sample times [s]."""
        return self["t"]

    @property
    def terminated(self) -> bool:
        """Whether the run ended because the car (road wheel) stopped."""
        return self.status == "terminated"

    @property
    def truncated(self) -> bool:
        """Whether the run ended at t_max."""
        return self.status == "truncated"

    @property
    def stop_distance(self) -> float:
        """Distance travelled by the road-wheel rim until the end of the run [m]."""
        return float(self.final_state[3])

    def to_dataframe(self) -> pd.DataFrame:
        """All signals as a DataFrame, one row per sample."""
        return pd.DataFrame(self.signals)

    def manifest(self) -> dict[str, object]:
        """Everything needed to reproduce the run: config, code, seed, outcome.

        The code is the version, the source fingerprint, the git commit and its dirty flag
        (:func:`abslab.core.provenance.provenance`).
        """
        return {
            **provenance(),
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "seed": self.seed,
            "status": self.status,
            "reason": self.reason,
            "t_end": self.t_end,
            "stop_distance": self.stop_distance,
            "n_samples": self.n_samples,
            "command_range": list(self.command_range),
            "surfaces": list(self.surface_names),
            "vectors": self.vector_layouts,
            "config": self.config,
        }

    def save(self, directory: str | Path, *, stem: str = "signals",
             formats: tuple[str, ...] = ("parquet", "csv")) -> SavedFiles:
        """Write the signals (Parquet and/or CSV) and ``{stem}_manifest.json`` to ``directory``.

        The files are written as one commit (:func:`commit_files`): a kill at any point leaves
        the folder with the old run or the new one, whole, never a mixture of the two (new
        Parquet beside the old CSV and manifest, as a SIGKILL left it before).  The folder
        then holds this run only: files that an earlier abslab run wrote there under the same
        stem (its :func:`output_names`) and that this save does not rewrite are removed, and
        listed in the returned object's ``removed``.
        """
        formats = tuple(names_of(formats))  # "csv" is one format, not three letters
        for fmt in formats:
            if fmt not in ("parquet", "csv"):
                raise ValueError(f"format = {fmt!r}: must be 'parquet' or 'csv'")
        d = prepare_output_dir(directory)
        df = self.to_dataframe()
        writes: dict[str, Callable[[Path], object]] = {}
        for fmt in formats:
            if fmt == "parquet":
                writes[f"{stem}.parquet"] = lambda tmp: df.to_parquet(tmp, index=False)
            else:
                # pyarrow's writer: the same numbers as pandas' to_csv (they read back
                # equal), about 8 times faster on a paper run's 2,000 × 50 signals
                import pyarrow as pa
                import pyarrow.csv as pa_csv

                writes[f"{stem}.csv"] = functools.partial(
                    _write_csv, pa.Table.from_pandas(df, preserve_index=False), pa_csv)
        manifest = f"{stem}_manifest.json"
        text = strict_json(self.manifest(), indent=2)
        writes[manifest] = lambda tmp: tmp.write_text(text)
        stale = ([n for n in output_names(stem) if (d / n).exists() and n not in writes]
                 if (d / manifest).exists() else [])
        commit_files(d, writes, remove=stale, tag=stem)
        paths = SavedFiles()
        paths.extend(d / n for n in writes)
        paths.removed.extend(d / n for n in stale)
        return paths


def _write_csv(table: Any, pa_csv: Any, path: Path) -> None:
    pa_csv.write_csv(table, path, pa_csv.WriteOptions(quoting_style="none"))


class SavedFiles(list[Path]):
    """The files a save wrote, and in ``removed`` the stale ones of an earlier run it removed."""

    def __init__(self) -> None:
        super().__init__()
        self.removed: list[Path] = []


def output_names(stem: str = "signals") -> tuple[str, ...]:
    """The names of the files one run writes into its folder (plot and report when asked)."""
    return (f"{stem}.parquet", f"{stem}.csv", f"{stem}_manifest.json", "run.png", "run.html")


#: The folder every command writes under when no ``--out`` (or ``out=``) is given.
DEFAULT_OUT_ROOT = "abslab-out"


def default_out(command: str, name: str | None = None) -> Path:
    """Where ``command`` writes by default: ``abslab-out/COMMAND`` or ``abslab-out/COMMAND/NAME``.

    The one rule for every command (issue 32: five commands had five folders); ``name`` (a
    scenario's, a study's, an export's source) is made safe as one path component.
    """
    root = Path(DEFAULT_OUT_ROOT) / command
    return root if name is None else root / safe_filename(name)


def prepare_output_dir(directory: str | Path) -> Path:
    """``directory``, created if needed; an :class:`OSError` naming it if it cannot be used."""
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise FileExistsError(errno.EEXIST, "exists and is not a directory", str(d))
    d.mkdir(parents=True, exist_ok=True)
    if not os.access(d, os.W_OK | os.X_OK):
        raise PermissionError(errno.EACCES, "not writable", str(d))
    return d


def own_subfolder(parent: Path, name: str) -> Path:
    """``parent/name``, a folder abslab names inside an output folder, made if needed.

    It must not be a link: a link planted at a study's ``rows/`` or compare's ``cells/``
    sent their part files outside ``--out`` (issue 33).  An :class:`OSError` naming it and
    where it points otherwise.
    """
    d = Path(parent) / name
    if d.is_symlink():
        raise FileExistsError(errno.EEXIST, f"a link (to {os.readlink(d)}), not a folder: "
                              f"abslab writes only inside its output folder; remove the link",
                              str(d))
    return prepare_output_dir(d)


#: The suffix of :func:`atomic_write`'s temporary files (``.NAME.PID.RANDOM.abslab-tmp``).
TMP_SUFFIX = ".abslab-tmp"

#: The process's file-creation mask, read once (``os.umask`` can only be read by setting it).
_UMASK = os.umask(0)
os.umask(_UMASK)


def _new_temporary(folder: Path, name: str, suffix: str) -> Path:
    """An empty file ``.NAME.PID.RANDOM{suffix}`` in ``folder``, made with ``O_EXCL``.

    :func:`tempfile.mkstemp` makes it readable by its owner only (0600); it is given the
    mode any new file of this process gets (0666 less the umask, 0644 by default), since it
    becomes the output itself: a run's signals, an export or an FMU that others read.
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.{os.getpid()}.", suffix=suffix, dir=folder)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
    finally:
        os.close(fd)
    return Path(tmp)


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """Write ``path`` through ``write(tmp)`` to a temporary file in its folder, then rename.

    A crash or a full disk leaves the old file (or none), never a partial one.  The
    temporary file is created here with ``O_EXCL`` under a random name
    (:func:`tempfile.mkstemp`), so a link planted in the folder is never followed (a fixed
    ``.NAME.PID.tmp`` was: a symlink at that name made a run overwrite a file outside
    ``--out``); the temporary files of this pattern that a killed process left are removed.
    """
    path = Path(path)
    remove_stale_temporaries(path)
    tmp = _new_temporary(path.parent, path.name, TMP_SUFFIX)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists() or tmp.is_symlink():
            tmp.unlink()


#: The suffix of the files a :func:`commit_files` stages (``.NAME.PID.RANDOM.abslab-new``).
STAGED_SUFFIX = ".abslab-new"
#: The suffix of a commit's journal (``.TAG.abslab-commit``): the staged files it renames.
JOURNAL_SUFFIX = ".abslab-commit"


def commit_files(folder: Path, writes: dict[str, Callable[[Path], object]], *,
                 remove: list[str] | tuple[str, ...] = (), tag: str = "files") -> None:
    """Write the files ``writes`` (name → ``write(tmp)``) of ``folder`` as one commit.

    A kill at any point leaves the old files or the new ones, never some of each:

    1. each file is staged under a random ``O_EXCL`` name and flushed to disk (a kill here
       leaves the old files; the staged ones are removed by the next commit in the folder);
    2. the journal ``.TAG.abslab-commit``, listing the staged files and the ``remove``
       names, is written atomically: this is the commit point;
    3. the staged files are renamed over their targets, the ``remove`` files deleted, the
       journal deleted.  A kill here is completed by :func:`finish_commits`, which every
       save and every reader of a run folder runs first.

    Names are plain file names in ``folder``; the journal never names anything else.  An
    earlier commit in the folder that a kill interrupted is completed first.
    """
    folder = Path(folder)
    for name in [*writes, *remove]:
        _plain_name(name)
    finish_commits(folder)
    staged: dict[str, str] = {}
    try:
        for name, write in writes.items():
            tmp = _new_temporary(folder, name, STAGED_SUFFIX)
            staged[tmp.name] = name
            write(tmp)
            _fsync(tmp)
        journal = folder / f".{_plain_name(tag)}{JOURNAL_SUFFIX}"
        text = json.dumps({"rename": staged, "remove": list(remove)})

        def write_journal(p: Path) -> None:
            p.write_text(text)
            _fsync(p)
        atomic_write(journal, write_journal)
    except BaseException:
        for staged_name in staged:
            with contextlib.suppress(OSError):
                (folder / staged_name).unlink()
        raise
    _fsync(folder)
    _apply_commit(folder, journal)


def finish_commits(folder: Path) -> list[Path]:
    """Complete the commits of ``folder`` that a kill interrupted; remove orphaned staging.

    Returns the journals completed.  A journal that is not abslab's (a name outside the
    folder, a staged file without the suffix) is refused with a one-line error naming it.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    done = []
    for journal in sorted(folder.glob(f".*{JOURNAL_SUFFIX}")):
        if journal.is_symlink() or not journal.is_file():
            continue
        _apply_commit(folder, journal)
        done.append(journal)
    for p in folder.glob(f"..*{JOURNAL_SUFFIX}.*{TMP_SUFFIX}"):  # a journal's, unwritten
        name = p.name[1:].split(f"{JOURNAL_SUFFIX}.")[0] + JOURNAL_SUFFIX
        remove_stale_temporaries(folder / name)
    for p in folder.glob(f".*{STAGED_SUFFIX}"):
        # ".NAME.PID.RANDOM.abslab-new": staged by a save killed before its journal
        parts = p.name[1:].rsplit(".", 3)
        if len(parts) == 4:
            _remove_orphan(p, parts[1])
    return done


def _apply_commit(folder: Path, journal: Path) -> None:
    try:
        plan = json.loads(journal.read_text())
        rename = dict(plan["rename"])
        remove = list(plan["remove"])
        for tmp, name in rename.items():
            _plain_name(name)
            if not _plain_name(tmp).endswith(STAGED_SUFFIX):
                raise ValueError(f"{tmp!r} is not a staged file")
        for name in remove:
            _plain_name(name)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise AbslabError(f"{journal}: not a readable abslab save journal ({exc}); remove it "
                          "if no abslab is saving in this folder") from None
    for tmp, name in rename.items():
        src = folder / tmp
        if src.is_file() and not src.is_symlink():
            os.replace(src, folder / name)
    for name in remove:
        with contextlib.suppress(FileNotFoundError):
            (folder / name).unlink()
    _fsync(folder)
    with contextlib.suppress(FileNotFoundError):
        journal.unlink()


def _plain_name(name: object) -> str:
    """``name`` if it is a plain file name (no separator, not ``.``/``..``), else ValueError."""
    if (not isinstance(name, str) or not name or "/" in name or "\\" in name
            or name in (".", "..") or "\0" in name):
        raise ValueError(f"{name!r}: not a plain file name")
    return name


def _fsync(path: Path) -> None:
    """Flush ``path`` (a file or a folder) to disk; a system without folder fsync skips it."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporary files of :func:`atomic_write` for ``path`` whose process is gone."""
    import glob

    head = f".{path.name}."
    return [p for p in path.parent.glob(f"{glob.escape(head)}*{TMP_SUFFIX}")
            if _remove_orphan(p, p.name[len(head):].split(".", 1)[0])]


def _remove_orphan(p: Path, pid: str) -> bool:
    """Remove the temporary file ``p`` if the process ``pid`` that made it is gone."""
    if not (pid.isdigit() and not _alive(int(pid)) and p.is_file() and not p.is_symlink()):
        return False
    try:
        p.unlink()
    except OSError:
        return False
    return True


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


#: The lock file of a folder a study or compare writes (:func:`output_lock`).
LOCK_NAME = ".abslab.lock"


@contextlib.contextmanager
def output_lock(folder: Path, what: str) -> Iterator[None]:
    """Hold ``folder`` for one writer: a second one gets a one-line refusal naming the holder.

    Two studies started at once on one ``--out`` both ran, and ``rows/`` held 630 rows for
    360 keys.  An advisory ``flock`` on ``folder/.abslab.lock``: the system releases it when
    the holder ends, even by SIGKILL, so a stale lock never blocks.  The file keeps the
    holder's pid and command for the message.  Where ``fcntl`` is missing (Windows) no lock
    is taken.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path = Path(folder) / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "unknown"
            raise AbslabError(f"{folder}: another abslab is writing this folder ({holder}); "
                              f"wait for it to end, or give this {what} another --out") from None
        import sys

        note = f"pid {os.getpid()}, {what}: {' '.join(sys.argv)[:200]}"
        os.ftruncate(fd, 0)
        os.pwrite(fd, note.encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def short_repr(o: object, width: int = 60) -> str:
    """``repr(o)`` on one line (runs of white space as one space), cut to ``width`` characters.

    For error messages: a NumPy array's repr spans lines.
    """
    r = " ".join(repr(o).split())
    return r if len(r) <= width else r[:width - 3] + "..."


_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_filename(name: str, default: str = "custom") -> str:
    """``name`` as one path component.

    Characters other than letters, digits and ``._-``, and runs of dots, become ``_`` (so no
    separator and no ``..``); runs of ``_`` are merged and leading or trailing dots and
    underscores dropped (no hidden files); at most 100 characters.  ``"../../x"`` → ``"x"``.
    """
    out = re.sub(r"_+", "_", re.sub(r"\.\.+", "_", _UNSAFE.sub("_", name))).strip("._")
    return out[:100] or default


def _finite_or_none(o: Any, as_string: bool = False) -> Any:
    """``o`` with every non-finite float (NaN, ±inf) replaced by ``None`` (or its name)."""
    if isinstance(o, np.ndarray):
        o = o.tolist()
    elif isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float):
        if math.isfinite(o):
            return o
        return ("nan" if math.isnan(o) else "inf" if o > 0 else "-inf") if as_string else None
    if isinstance(o, dict):
        return {str(k): _finite_or_none(v, as_string) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_finite_or_none(v, as_string) for v in o]
    if o is None or isinstance(o, str | int | bool):
        return o
    return str(o)


def strict_json(obj: Any, *, indent: int | None = None, nonfinite: str = "null") -> str:
    """``obj`` as strict JSON (RFC 8259), never bare NaN or Infinity tokens.

    ``nonfinite="null"`` writes a non-finite number as ``null`` (manifests, where it means
    "none"); ``"string"`` as ``"inf"``, ``"-inf"`` or ``"nan"`` (metrics, where an infinite
    bound is a result, not a missing value; ``float("inf")`` reads it back).
    """
    if nonfinite not in ("null", "string"):
        raise ValueError(f"nonfinite = {nonfinite!r}: must be 'null' or 'string'")
    return json.dumps(_finite_or_none(obj, nonfinite == "string"), indent=indent,
                      allow_nan=False)


def md_cell(text: object) -> str:
    """``text`` for a Markdown table cell: ``|`` escaped, line breaks as spaces."""
    return str(text).replace("|", "\\|").replace("\n", " ")

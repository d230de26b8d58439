"""The one store of finished runs: a Parquet dataset of part files, one row per key.

Batches, comparisons, studies and tuning all keep their rows here (``RowStore(folder)``):

- **Part files.**  Every finished chunk of runs is one file ``part-<hash>.parquet`` (the hash
  of its keys), written to a temporary name and renamed, so a part file is complete or
  absent; a killed job leaves no half-written rows.
- **Keys.**  Every row carries ``key``, the content hash of its validated scenario and of
  the code that ran it (:func:`abslab.workflows.batch.scenario_key`).  A job skips the keys
  already in its store, so resuming after Ctrl-C or a kill leaves every key exactly once.
- **Errors are retried.**  A row of status ``"error"`` (the run raised: a controller module
  that would not import, a worker that ran out of memory) says nothing about the scenario,
  so it does not count as done: a resumed job runs it again, and the new row supersedes it
  when the store is read (both stay in their part files).  Before, a study whose runs all
  errored stayed un-completable after the cause was fixed.  A ``"failed"`` run (a
  plausibility check, the wall limit) is a result and is kept.
- **Rows as the store holds them.**  :meth:`RowStore.write` returns the rows as they read
  back (a NaN metric is ``None``, a column that another row of the part has is ``None`` in
  the rows that lack it), so a resumed row and a fresh one are alike.
- **A damaged part file** (not Parquet, without a ``key`` column, without the SHA-256
  checksum abslab writes into its metadata, or whose rows no longer match it) is moved aside
  to ``<name>.damaged`` with a warning naming it, and its runs are run again.  (A part
  written before abslab wrote checksums is such a part: its runs are run once more.)

The row table is a ``pandas.DataFrame`` with one row per key (:meth:`RowStore.read`); every
workflow returns its rows in that shape.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from abslab.core.result import atomic_write, prepare_output_dir

#: The name pattern of a store's part files.
PART_GLOB = "part-*.parquet"


#: The statuses of rows that do not count as done: their runs are run again on resume.
RETRY_STATUSES = frozenset({"error"})


def _retry(row: dict[str, Any]) -> bool:
    return row.get("status") in RETRY_STATUSES


#: The Parquet metadata key of a part's checksum: SHA-256 of its rows (:func:`_digest`).
CHECKSUM_KEY = b"abslab.rows.sha256"


def _digest(table: Any) -> str:
    """SHA-256 of a table's rows as canonical JSON (columns in order, values as read back)."""
    text = json.dumps([table.column_names, table.to_pylist()], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _plain(v: Any) -> Any:
    """A value as a row holds it: NaN and inf floats as ``None``, containers element-wise."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, str | bytes):  # a numpy scalar
        return _plain(v.item())
    return v


def _column(pa: Any, values: list[Any]) -> Any:
    """One column; values of mixed kinds (a number here, a text there) are kept as JSON text."""
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return pa.array([None if v is None else json.dumps(v) for v in values])


class RowStore:
    """A folder of Parquet part files holding finished runs, one row per key.

    Parameters
    ----------
    folder
        The dataset folder; made when the first part is written.
    """

    def __init__(self, folder: str | Path) -> None:
        self._errors: dict[str, dict[str, Any]] | None = None
        self.folder = Path(folder)

    def __repr__(self) -> str:
        return f"RowStore({str(self.folder)!r})"

    def prepare(self) -> RowStore:
        """Make the folder now (an :class:`OSError` naming it if it cannot be used)."""
        prepare_output_dir(self.folder)
        return self

    def parts(self) -> list[Path]:
        """The part files, in name order."""
        if not self.folder.is_dir():
            return []
        return sorted(self.folder.glob(PART_GLOB))

    def _tables(self, columns: Sequence[str] | None = None) -> Iterable[Any]:
        import pyarrow.parquet as pq

        for part in self.parts():
            try:
                table = pq.read_table(part)
                if "key" not in table.column_names:
                    raise ValueError("no 'key' column")
                meta = table.schema.metadata or {}
                if CHECKSUM_KEY not in meta:  # trusted before (issue 33): removing the
                    # checksum with the metadata made any edit of a part pass
                    raise ValueError("it has no checksum of its rows (its metadata was "
                                     "removed, or another program wrote it)")
                if meta[CHECKSUM_KEY].decode() != _digest(table):
                    # a flipped bit resumed silently before (212.80 m instead of 187.09 m)
                    raise ValueError("its rows do not match the checksum written with them")
                if columns:  # those it has (a part of rows without a status has none)
                    table = table.select([c for c in columns if c in table.column_names])
            except Exception as exc:  # a damaged part: kept aside, its runs are run again
                aside = part.with_name(part.name + ".damaged")
                with contextlib.suppress(OSError):
                    os.replace(part, aside)
                warnings.warn(f"{part}: not a readable part file ({type(exc).__name__}: "
                              f"{exc}); moved aside to {aside.name}, its runs are run again",
                              RuntimeWarning, stacklevel=3)
                continue
            yield table

    def keys(self) -> set[str]:
        """The keys of the runs done (an ``"error"`` row's key is not: it is run again)."""
        done: set[str] = set()
        errored = False
        for t in self._tables(["key", "status"]):
            for row in t.to_pylist():
                if not _retry(row):
                    done.add(row["key"])
                else:
                    errored = True
        if not errored:  # what a write needs to know, without reading the parts again
            self._errors = {}
        return done

    def rows(self) -> dict[str, dict[str, Any]]:
        """Every row by key: the first of a key in part-file order, a done row before an error."""
        out: dict[str, dict[str, Any]] = {}
        for t in self._tables():
            for row in t.to_pylist():
                k = row["key"]
                if k not in out or (_retry(out[k]) and not _retry(row)):
                    out[k] = _plain(row)
        self._errors = {k: r for k, r in out.items() if _retry(r)}
        return out

    def read(self) -> pd.DataFrame:
        """The row table: one row per key (as :meth:`rows` picks it), in part-file order."""
        frames = [t.to_pandas() for t in self._tables()]
        frames = [f for f in frames if len(f)]
        if not frames:
            return pd.DataFrame()
        df = pd.concat(frames, ignore_index=True)
        if "status" in df:  # a done row supersedes an error row of its key
            retry = df["status"].isin(RETRY_STATUSES)
            df = df.iloc[retry.argsort(kind="stable")]
        out: pd.DataFrame = df.drop_duplicates("key", keep="first").sort_index()
        return out.reset_index(drop=True)

    def _stored_errors(self) -> dict[str, dict[str, Any]]:
        """The error rows by key whose key has no done row.

        Known from the last :meth:`keys` (none) or :meth:`rows`, kept up to date by
        :meth:`write`; read from the parts only when neither told it.
        """
        if self._errors is None:
            self.rows()
        assert self._errors is not None
        return self._errors

    def write(self, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
        """Write one part file of ``rows`` (each with a ``key``); returns them as stored.

        A retried run that errs again with the same reason is not stored twice: the stored
        row is returned in its place.
        """
        import pyarrow as pa

        plain = [_plain(r) for r in rows]
        errors = self._stored_errors()
        same = [_retry(r) and r["key"] in errors
                and errors[r["key"]].get("reason") == r.get("reason") for r in plain]
        if any(same):
            fresh = iter(self.write([r for r, s in zip(plain, same, strict=True) if not s]))
            return [errors[r["key"]] if s else next(fresh)
                    for r, s in zip(plain, same, strict=True)]
        if not plain:
            return []
        prepare_output_dir(self.folder)
        keys = sorted(str(r["key"]) for r in plain)
        name = hashlib.sha256("|".join(keys).encode()).hexdigest()[:16]
        import pyarrow.parquet as pq

        names = list(dict.fromkeys(k for r in plain for k in r))  # every row's columns
        table = pa.table({n: _column(pa, [r.get(n) for r in plain]) for n in names})
        table = table.replace_schema_metadata({CHECKSUM_KEY: _digest(table)})

        atomic_write(self.folder / f"part-{name}.parquet",
                     lambda tmp: pq.write_table(table, tmp))
        stored = [_plain(r) for r in table.to_pylist()]
        for r in stored:  # a key written here is done now, or has this error
            errors.pop(r["key"], None)
            if _retry(r):
                errors[r["key"]] = r
        return stored

"""The result of a closed-loop run: every signal as an array, the scenario and how it ended."""

from __future__ import annotations

import json
import math
import platform
import subprocess
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

Status = Literal["terminated", "truncated", "failed"]


def git_commit() -> str | None:
    """Commit hash of the source tree abslab runs from, when it is a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
            timeout=5, check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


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
        :data:`abslab.simulate.AccSlot`); present with and without traces.
    n_samples
        Number of samples taken.
    Ts
        Sampling period [s].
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
        """Everything needed to reproduce the run: config, versions, commit, seed, outcome."""
        from abslab._version import __version__

        return {
            "abslab_version": __version__,
            "git_commit": git_commit(),
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "seed": self.seed,
            "status": self.status,
            "reason": self.reason,
            "t_end": self.t_end,
            "stop_distance": self.stop_distance,
            "n_samples": self.n_samples,
            "surfaces": list(self.surface_names),
            "config": self.config,
        }

    def save(self, directory: str | Path, *, stem: str = "signals",
             formats: tuple[str, ...] = ("parquet", "csv")) -> list[Path]:
        """Write the signals (Parquet and/or CSV) and ``{stem}_manifest.json`` to ``directory``."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        df = self.to_dataframe()
        paths: list[Path] = []
        for fmt in formats:
            if fmt == "parquet":
                p = d / f"{stem}.parquet"
                df.to_parquet(p, index=False)
            elif fmt == "csv":
                # pyarrow's writer: the same numbers as pandas' to_csv (they read back
                # equal), about 8 times faster on a paper run's 2,000 × 50 signals
                import pyarrow as pa
                import pyarrow.csv as pa_csv

                p = d / f"{stem}.csv"
                pa_csv.write_csv(pa.Table.from_pandas(df, preserve_index=False), p,
                                 pa_csv.WriteOptions(quoting_style="none"))
            else:
                raise ValueError(f"format = {fmt!r}: must be 'parquet' or 'csv'")
            paths.append(p)
        p = d / f"{stem}_manifest.json"
        p.write_text(json.dumps(self.manifest(), indent=2, default=_jsonable))
        paths.append(p)
        return paths


def _jsonable(o: object) -> object:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    return str(o)

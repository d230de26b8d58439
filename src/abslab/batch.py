"""Many closed-loop runs in parallel: ``simulate_batch(scenarios, ...)``.

Each scenario runs in a worker process through exactly the compiled loop a single run uses,
so a batch row equals the single run bit for bit.  One scenario that fails (invalid
parameters, a diverging state, an exception) gives a row with ``status = "error"`` or
``"failed"`` and its reason; the others still finish.  Rows are kept as they arrive: with
``jsonl=PATH`` each finished row is appended to that file at once, and an interrupted batch
returns what it has.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from abslab.config import Scenario, scenario_from_dict
from abslab.controllers.scheme import NeuroFuzzyConfig
from abslab.metrics import braking_metrics, learning_metrics
from abslab.result import Result

Mode = Literal["metrics", "full"]
ScenarioLike = Scenario | dict[str, Any] | str


@dataclass
class BatchResult:
    """Rows of a batch, one per scenario, in input order.

    Attributes
    ----------
    rows
        One dict per scenario: ``index``, ``name``, ``status`` (``terminated``, ``truncated``,
        ``failed`` or ``error``), ``reason`` and the flattened metrics.
    results
        In ``"full"`` mode the (decimated) :class:`Result` of each run, ``None`` for errors.
    interrupted
        Whether the batch was interrupted; ``rows`` then holds the finished ones only.
    """

    rows: list[dict[str, Any]]
    results: list[Result | None] = field(default_factory=list)
    interrupted: bool = False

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
    if isinstance(sc.controller, NeuroFuzzyConfig) and res.has_traces and res.n_samples > 1:
        lm = learning_metrics(res)
        for k in ("t_h", "pd_share", "reaching_fraction", "guard_x_c", "proj_sigma", "proj_c",
                  "proj_f"):
            out[k] = lm.get(k, math.nan)
    return out


def _decimate(res: Result, every: int) -> Result:
    if every <= 1:
        return res
    res.signals = {k: v[::every].copy() for k, v in res.signals.items()}
    return res


MetricsFn = Callable[[Result, Scenario], dict[str, Any]]


def run_one(index: int, scenario: ScenarioLike, mode: Mode = "metrics", decimate: int = 1,
            metrics_fn: MetricsFn | None = None) -> tuple[dict[str, Any], Result | None]:
    """Run one scenario of a batch; never raises for a bad scenario or a failing run."""
    from abslab.scenarios import get_scenario, run_scenario

    name = scenario if isinstance(scenario, str) else (
        str(scenario.get("name", "custom")) if isinstance(scenario, dict) else scenario.name)
    try:
        if isinstance(scenario, str):
            sc = get_scenario(scenario)
        elif isinstance(scenario, dict):
            sc = scenario_from_dict(scenario)
        else:
            sc = scenario
        name = sc.name
        res = run_scenario(sc, trace=mode == "full" or metrics_fn is not None)
    except Exception as exc:  # a batch row records any failure of its scenario
        return {"index": index, "name": name, "status": "error",
                "reason": f"{type(exc).__name__}: {exc}"}, None
    try:
        metrics = (metrics_fn or _flat_metrics)(res, sc)
    except Exception as exc:  # a metric that cannot be computed must not lose the run
        metrics = {"metrics_error": f"{type(exc).__name__}: {exc}"}
    row = {"index": index, "name": name, "status": res.status, "reason": res.reason,
           **metrics}
    return row, (_decimate(res, decimate) if mode == "full" else None)


def _run_chunk(chunk: list[tuple[int, ScenarioLike]], mode: Mode, decimate: int,
               metrics_fn: MetricsFn | None) -> list[tuple[dict[str, Any], Result | None]]:
    return [run_one(i, s, mode, decimate, metrics_fn) for i, s in chunk]


def _warm_up() -> None:
    # load the compiled loop from the on-disk cache once per worker, not inside the first task
    from abslab.scenarios import get_scenario, run_scenario

    sc = get_scenario("paper")
    run_scenario(sc.model_copy(update={"sim": sc.sim.model_copy(update={"t_max": 0.01})}))


def _progress_bar(total: int, enabled: bool) -> Callable[[int], None]:
    if not enabled:
        return lambda _n: None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return lambda _n: None
    bar = tqdm(total=total, unit="run", file=sys.stderr, dynamic_ncols=True)
    return lambda k: bar.update(k) and None


def simulate_batch(
    scenarios: Sequence[ScenarioLike],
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
        differ in plant parameters, roads, initial speeds, gains and controllers.
    mode
        ``"metrics"``: only the metrics of each run come back (memory O(N)), accumulated by
        the compiled loop while it runs, without per-sample traces (so the learning metrics
        of the neuro-fuzzy scheme, which need traces, are left out);
        ``"full"``: also every signal, decimated by ``decimate``, and the learning metrics.
    decimate
        Keep every ``decimate``-th sample of the traces in ``"full"`` mode (≥ 1).
    workers
        Worker processes; default all cores.  1 runs everything in this process.
    chunksize
        Scenarios per task; default about N / (8 × workers), at least 1.
    progress
        Show a progress bar on stderr.
    jsonl
        Append each finished row, as it arrives, to this JSON-lines file.
    metrics_fn
        ``f(result, scenario) -> dict`` for each row (a module-level function, so that worker
        processes can receive it; runs with traces); default: slip errors, stop time and
        distance, lock-up, command total variation, and in ``"full"`` mode learning.

    Returns
    -------
    BatchResult
        Rows in input order; after Ctrl-C, the rows finished so far, ``interrupted = True``.
    """
    if int(decimate) != decimate or decimate < 1:
        raise ValueError(f"decimate = {decimate!r}: must be an integer >= 1")
    if mode not in ("metrics", "full"):
        raise ValueError(f"mode = {mode!r}: must be 'metrics' or 'full'")
    n = len(scenarios)
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ValueError(f"workers = {workers}: must be >= 1")
    chunk = chunksize or max(1, n // (8 * workers))
    items = list(enumerate(scenarios))
    chunks = [items[i:i + chunk] for i in range(0, n, chunk)]
    rows: dict[int, dict[str, Any]] = {}
    results: dict[int, Result | None] = {}
    sink = open(jsonl, "a") if jsonl is not None else None  # closed in the finally below
    tick = _progress_bar(n, progress)

    def take(done: Iterable[tuple[dict[str, Any], Result | None]]) -> None:
        for row, res in done:
            rows[row["index"]] = row
            results[row["index"]] = res
            if sink is not None:
                sink.write(json.dumps(row, default=_json_default) + "\n")
                sink.flush()
            tick(1)

    interrupted = False
    try:
        if workers == 1 or n <= 1:
            for c in chunks:
                take(_run_chunk(c, mode, int(decimate), metrics_fn))
        else:
            with ProcessPoolExecutor(max_workers=workers, initializer=_warm_up) as pool:
                pending: set[Future[list[tuple[dict[str, Any], Result | None]]]] = {
                    pool.submit(_run_chunk, c, mode, int(decimate), metrics_fn) for c in chunks
                }
                try:
                    while pending:
                        done, pending = wait(pending, return_when=FIRST_COMPLETED)
                        for fut in done:
                            take(fut.result())
                except KeyboardInterrupt:
                    for fut in pending:
                        fut.cancel()
                    raise
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if sink is not None:
            sink.close()
    order = sorted(rows)
    return BatchResult(
        rows=[rows[i] for i in order],
        results=[results[i] for i in order] if mode == "full" else [],
        interrupted=interrupted,
    )


def _json_default(o: object) -> object:
    if isinstance(o, np.generic):
        return o.item()
    return str(o)

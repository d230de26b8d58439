"""Throughput of ``run_study`` against ``simulate_batch`` (not part of the test run).

``run_study`` on a 2-worker LocalCluster, ``simulate_batch`` on 2 processes, in one run.

    pip install -e ".[study,bench]" && python benchmarks/bench_study.py [--runs 2000]

The same N paper-scenario runs (initial speed drawn uniformly from 15-25 m/s, so every run
is distinct) go through

- ``simulate_batch(scenarios, workers=2)``: a process pool, started and warmed in the call;
- ``run_study``: a LocalCluster of 2 single-threaded workers started, the core loaded by the
  worker plugin, the runs as chunked tasks, every chunk written as a Parquet part file;
  timed end to end, and with the engine already up (the runs alone);
- the scheduler's cost per task: M tiny runs (two samples each) as M one-run tasks, against
  the same runs in this process.

Prints the figures and writes them to benchmarks/results/study_<date>_runs<N>.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

from abslab.workflows.batch import simulate_batch
from abslab.workflows.engine import Engine, Run, run_key
from abslab.workflows.study import expand, run_study, study_from_dict

HERE = Path(__file__).resolve().parent


def paper_study(n: int) -> dict[str, object]:
    return {"name": "bench", "seed": 1, "draws": n, "bases": ["paper"],
            "factors": [{"field": "initial.speed", "dist": "uniform", "low": 15.0,
                         "high": 25.0}]}


def worker_rss_mb(eng: Engine) -> float:
    out = eng.executor.client.run(lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    return sum(out.values()) / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--tiny", type=int, default=400, help="tasks for the per-task overhead")
    args = ap.parse_args()
    n, workers = args.runs, 2
    st = study_from_dict(paper_study(n))
    runs = expand(st)
    scs = [r.scenario for r in runs]
    simulate_batch(scs[:2], workers=1)  # the compile cache is warm for both

    t0 = time.perf_counter()
    br = simulate_batch(scs, workers=workers)
    t_batch = time.perf_counter() - t0
    assert len(br.rows) == n and br.n_failed == 0

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        df = run_study(st, Path(tmp) / "a", workers=workers, progress=False)
        t_study = time.perf_counter() - t0
        assert len(df) == n
        same = df["stop_distance"].tolist() == br.to_dataframe()["stop_distance"].tolist()

        with Engine(workers=workers) as eng:
            t0 = time.perf_counter()
            new = eng.run(runs, Path(tmp) / "b", progress=False).rows
            t_runs = time.perf_counter() - t0
            assert len(new) == n
            rss_workers = worker_rss_mb(eng)
            # per-task cost: tiny runs, one per task, against the same runs in this process
            tiny_st = study_from_dict(paper_study(args.tiny) | {"fixed": {"sim.t_max": 0.001}})
            tiny = expand(tiny_st)
            tiny = [Run(r.scenario, run_key(r.scenario), {}) for r in tiny]
            t0 = time.perf_counter()
            eng.run(tiny, None, chunk=1, progress=False)
            t_tasks = time.perf_counter() - t0
        from abslab.workflows.engine import run_chunk

        t0 = time.perf_counter()
        run_chunk(tiny)
        t_local = time.perf_counter() - t0
    per_task_ms = (t_tasks - t_local / workers) / args.tiny * 1e3 * workers
    rss_client = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    report = {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": {"cpu": platform.machine(), "cores": os.cpu_count(),
                    "python": platform.python_version(), "platform": platform.platform()},
        "runs": n, "workers": workers,
        "batch_s": t_batch, "batch_runs_per_s": n / t_batch,
        "study_end_to_end_s": t_study, "study_end_to_end_runs_per_s": n / t_study,
        "study_runs_only_s": t_runs, "study_runs_only_runs_per_s": n / t_runs,
        "ratio_end_to_end": t_batch / t_study, "ratio_runs_only": t_batch / t_runs,
        "scheduler_ms_per_task": per_task_ms,
        "tiny_tasks": args.tiny, "tiny_tasks_s": t_tasks, "tiny_local_s": t_local,
        "peak_rss_client_mb": rss_client, "peak_rss_workers_mb_sum": rss_workers,
        "rows_equal_batch": same,
    }
    print(json.dumps(report, indent=2))
    dest = HERE / "results" / f"study_{datetime.now(UTC).date()}_runs{n}.json"
    dest.parent.mkdir(exist_ok=True)
    dest.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {dest}")


if __name__ == "__main__":
    main()

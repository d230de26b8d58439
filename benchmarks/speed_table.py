"""The README's and docs/benchmarks.md's speed tables, written from the benchmark files.

    python benchmarks/speed_table.py [--date YYYY-MM-DD] [--write]

Reads ``benchmarks/results/bench_<date>.json`` (``bench_closed_loop.py``), ``gym_<date>.json``
(``bench_gym.py``) and ``stages_<date>.json`` (``bench_stages.py``) of one day (the latest
day that has all three, unless ``--date``) and prints the tables; ``--write`` puts them
between their markers in README.md and docs/benchmarks.md.  tests/test_readme_numbers.py
checks that the README's tables are what this writes from the files they name, so that a
figure in the README is always one a benchmark measured.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
BEGIN = "<!-- speed-table: written by benchmarks/speed_table.py from {files}; do not edit -->"
END = "<!-- /speed-table -->"
BEGIN_RE = re.compile(r"<!-- speed-table: written by benchmarks/speed_table.py from "
                      r"(?P<files>[^;]+); do not edit -->")
STAGE_NAMES = {
    "rig_neurofuzzy_1rk4": "rig, neuro-fuzzy with learning, 1 RK4 step, metrics only",
    "rig_neurofuzzy_1rk4_traced": "the same, full traces",
    "rig_pid_1rk4": "rig, PID, 1 RK4 step, metrics only",
    "quarter_car_pid": "quarter car, PID, 4 RK4 steps, metrics only",
    "car_pid": "the car (production sedan), PID on every wheel, 4 RK4 steps",
}


def latest_date() -> str:
    """The latest day with all three result files."""
    days = sorted({p.stem.split("_", 1)[1] for p in RESULTS.glob("stages_*.json")})
    for day in reversed(days):
        if all((RESULTS / f"{k}_{day}.json").exists() for k in ("bench", "gym")):
            return day
    raise SystemExit("no day in benchmarks/results has bench_, gym_ and stages_ files")


def load(day: str) -> dict[str, Any]:
    """The three files of ``day``."""
    return {k: json.loads((RESULTS / f"{k}_{day}.json").read_text())
            for k in ("bench", "gym", "stages")}


def _x(v: float, digits: int = 2) -> str:
    return f"{v:.{digits}f}×"


#: The rows the README leaves to docs/benchmarks.md (by the start of their measure).
DOCS_ONLY = ("neuro-fuzzy / PID, the default", "compiled over uncompiled",
             "a controller per sample", "the production car per sample")


def speed_rows(r: dict[str, Any], readme: bool = False) -> list[str]:
    """The speed table's rows (measure | figure | target); the README's are fewer."""
    b, g = r["bench"], r["gym"]
    c = b["c"]
    mo, ft = c["metrics_only"], c["full_traces"]
    loop = b["loop"]
    py = b["python"]
    car = b["vehicle"]
    hw = b["hardware"]
    vec = g["vector"]
    rows = [
        "| measure | figure | target |",
        "|---|---|---|",
        f"| plain C loop, neuro-fuzzy with learning, 1 RK4 step per sample | "
        f"{c['c']['steps_per_s'] / 1e6:.2f} M steps/s | (yardstick) |",
        f"| abslab, same run, compiled loop, metrics only / full traces | "
        f"{mo['loop_steps_per_s'] / 1e6:.2f} / {ft['loop_steps_per_s'] / 1e6:.2f} M steps/s, "
        f"**{_x(mo['ratio_to_c'])} / {_x(ft['ratio_to_c'])} C** | ≥ 0.9× / ≥ 0.75× |",
        f"| one `run_scenario` end to end (build, loop, result, its metrics) | "
        f"{c['run_scenario']['steps_per_s'] / 1e6:.2f} M steps/s, "
        f"**{_x(c['run_scenario']['ratio_to_c'])} C** | ≥ 0.6× |",
        f"| neuro-fuzzy / PID, the default 4 RK4 steps per sample, metrics only | "
        f"{loop['neurofuzzy_substeps4_metrics']['loop_steps_per_s'] / 1e6:.2f} / "
        f"{loop['pid_substeps4_metrics']['loop_steps_per_s'] / 1e6:.2f} M steps/s | |",
        f"| `abslab reproduce` (6 runs, both plants), cold (empty compile cache) / warm | "
        f"**{b['reproduce']['cold_s']:.1f} s / {b['reproduce']['warm_s']:.1f} s** | "
        "≤ 15 s / ≤ 3 s |",
        f"| batch, 400 distinct runs, 2 cores over 1 | "
        f"{b['batch']['runs_per_s_all_cores']:.0f} runs/s, **{_x(b['batch']['speedup'])}** | "
        "≥ 1.7× |",
        f"| 10,000-run metrics-only batch, peak RSS, parent + workers | "
        f"≤ **{b['memory']['bound_total_mb']:.0f} MB** | < 1 GB |",
        f"| compiled over uncompiled (`NUMBA_DISABLE_JIT=1`) | "
        f"{b['nojit']['compiled_over_uncompiled']:.0f}× | |",
        "| a controller per sample: compiled PID / the same PID from Python / a plain-Python "
        f"PI / a jitted PI | {py['pid_compiled']['us_per_sample']:.2f} / "
        f"{py['pid_stepped_from_python']['us_per_sample']:.1f} / "
        f"{py['user_python_pi']['us_per_sample']:.1f} / "
        f"{py['user_jitted_pi']['us_per_sample']:.2f} µs | |",
        f"| Python-level `controller.step()` (neuro-fuzzy with learning) | median "
        f"**{b['step']['median_us']:.1f} µs**, p99 {b['step']['p99_us']:.1f} µs | < 10 µs |",
        f"| the car per sample over the quarter car's (production sedan: Magic Formula tyres, "
        f"steering, suspension; PID on every wheel, metrics only, 30 m/s on dry asphalt) | "
        f"{car['vehicle']['us_per_sample']:.1f} / {car['quarter_car']['us_per_sample']:.1f} µs, "
        f"**{_x(car['vehicle_over_quarter_car'], 1)}** | ≤ 2.5× |",
        f"| the production car per sample over the CommonRoad set's (the same run) | "
        f"{car['vehicle']['us_per_sample']:.1f} / {car['vehicle_bmw']['us_per_sample']:.1f} µs, "
        f"{_x(car['sedan_over_bmw'])} | |",
        f"| the same open-loop 2 s stop: CommonRoad's multi-body model (SciPy RK45 at "
        f"abslab's step / LSODA) over abslab's car | "
        f"**{car['open_loop_stop']['same_step_over_abslab']:.0f}×** / "
        f"{_x(car['open_loop_stop']['lsoda_over_abslab'], 1)} | ≥ 100× |",
        f"| a production quarter-car sample, production hardware over ideal (PID / the "
        f"rule-based ABS; valves, production sensing, 100 km/h on peaked ice) | "
        f"{hw['pid_production']['us_per_sample']:.2f} / "
        f"{hw['rule_based_production']['us_per_sample']:.2f} µs, "
        f"**{_x(hw['pid_production_over_ideal'])} / "
        f"{_x(hw['rule_based_production_over_ideal'])}** | ≤ 1.3× |",
        f"| Gymnasium step above Gymnasium's own overhead | "
        f"{g['abslab_above_gymnasium_us']:.1f} µs | 5 µs |",
        f"| vector env (`vector_entry_point`), 64 episodes, over `SyncVectorEnv` | "
        f"{vec['env_steps_per_s']['vector_entry_point_64'] / 1e3:.0f} / "
        f"{vec['env_steps_per_s']['sync_64'] / 1e3:.0f} k env steps/s, "
        f"**{_x(vec['vector_over_sync_64'], 1)}** | ≥ 20× |",
        f"| vector env, 1 episode, time per step over one single env | "
        f"**{_x(vec['vector_1_over_single_time'])}** | ≤ 1.2× |",
    ]
    if readme:
        rows = [row for row in rows if not row.startswith(tuple(f"| {d}" for d in DOCS_ONLY))]
    return rows


def stage_rows(r: dict[str, Any]) -> list[str]:
    """The stage profile: ns per sample, stage by stage, beside the C loop's total."""
    runs = r["stages"]["runs"]
    stages = list(next(iter(v for v in runs.values() if "stages_ns" in v))["stages_ns"])
    rows = ["| ns per sample | " + " | ".join(stages) + " | total |",
            "|---|" + "---|" * (len(stages) + 1)]
    for key, label in STAGE_NAMES.items():
        if key not in runs:
            continue
        s = runs[key]["stages_ns"]
        rows.append(f"| {label} | " + " | ".join(f"{s[k]:.0f}" for k in stages)
                    + f" | **{runs[key]['total_ns']:.0f}** |")
    rows.append("| plain C loop (the neuro-fuzzy run) | " + " | ".join("" for _ in stages)
                + f" | **{runs['c_loop']['total_ns']:.0f}** |")
    return rows


def block(day: str, readme: bool = False) -> str:
    """The marked block: where it was measured, the speed table, the stage profile.

    ``readme``: the README's, without the rows of :data:`DOCS_ONLY`.
    """
    r = load(day)
    b = r["bench"]
    m = b["machine"]
    when = b["date"][11:16]
    gym_when = f" (at {r['gym']['time_utc']})" if "time_utc" in r["gym"] else ""
    stages_when = f" (at {r['stages']['date'][11:16]})"
    files = f"bench_{day}.json, gym_{day}.json, stages_{day}.json"
    lines = [
        BEGIN.format(files=files),
        f"Measured on {day} from {when} UTC, one run of `benchmarks/bench_closed_loop.py`, "
        f"`bench_gym.py`{gym_when} and `bench_stages.py`{stages_when}, on this project's "
        f"{m['cores']}-core "
        f"{m['cpu']} machine (Python {m['python']}, numba {r['stages']['machine']['numba']}), "
        f"shared, so ratios are measured side by side; raw figures in "
        f"`benchmarks/results/bench_{day}.json`, `gym_{day}.json` and `stages_{day}.json`.",
        "",
        *speed_rows(r, readme),
        "",
        "Where a sample's time goes (`bench_stages.py`: the cycle counter read between the "
        "stages of a copy of the loop that ends bit for bit where the loop does; `loop` is "
        "the loop's total less the stages):",
        "",
        *stage_rows(r),
        END,
    ]
    return "\n".join(lines)


def replace(text: str, new: str) -> str:
    """``text`` with its marked block replaced by ``new``."""
    m = BEGIN_RE.search(text)
    end = text.find(END)
    if m is None or end < 0:
        raise SystemExit("no speed-table markers found")
    return text[:m.start()] + new + text[end + len(END):]


def marked_day(text: str) -> str:
    """The day whose files the marked block of ``text`` names."""
    m = BEGIN_RE.search(text)
    if m is None:
        raise ValueError("no speed-table marker")
    found = re.search(r"bench_([\d-]+)\.json", m.group("files"))
    assert found is not None
    return found.group(1)


def marked_block(text: str) -> str:
    """The marked block of ``text``, markers included."""
    m = BEGIN_RE.search(text)
    end = text.find(END)
    assert m is not None and end >= 0
    return text[m.start():end + len(END)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--date", help="the day of the result files (default: the latest)")
    ap.add_argument("--write", action="store_true", help="write README.md and the docs page")
    args = ap.parse_args()
    day = args.date or latest_date()
    if not args.write:
        print(block(day))
        return
    for path, readme in ((ROOT / "README.md", True), (ROOT / "docs" / "benchmarks.md", False)):
        path.write_text(replace(path.read_text(), block(day, readme)))
        print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()

"""Numbers the README states that the code can check (issue 21: stale counts)."""

import re
from pathlib import Path

from abslab.workflows.compare import DEFAULT_CONTROLLERS
from abslab.workflows.standard import standard_tests, vehicle_tests

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_the_compare_matrix_the_readme_states():
    m = re.search(r"standard tests × (\d+) controllers", README)
    assert m is not None and int(m.group(1)) == len(DEFAULT_CONTROLLERS)
    header = next(line for line in README.splitlines()
                  if line.startswith("| test | none | relay"))
    assert header.strip("| ").split(" | ")[1:] == list(DEFAULT_CONTROLLERS)
    tests = standard_tests("paper")
    m = re.search(r"on 2026-\d\d-\d\d \((\d+) runs", README)
    assert m is not None and int(m.group(1)) == len(tests) * len(DEFAULT_CONTROLLERS)


def test_the_cars_test_count_and_the_export_formats():
    m = re.search(r"the car's (\d+) tests", README)
    assert m is not None and int(m.group(1)) == len(vehicle_tests())
    from abslab.interop.export import EXPORTERS

    m = re.search(r"abslab export --format ([a-z|-]+) SOURCE", README)
    assert m is not None and m.group(1).split("|") == list(EXPORTERS)


def test_the_speed_table_is_the_benchmark_file_it_names():
    # issue 32: documented figures that no longer held (the car's 4.4x, the end-to-end 0.52x)
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    name = re.search(r"raw\s+figures in `benchmarks/results/(bench_[\d-]+\.json)`", README)
    assert name is not None
    b = json.loads((root / "benchmarks" / "results" / name.group(1)).read_text())

    def row(label):
        return next(line for line in README.splitlines() if line.startswith(f"| {label}"))
    c = b["c"]
    assert f"{c['c']['steps_per_s'] / 1e6:.2f} M steps/s" in row("plain C loop")
    loop = row("abslab, same run, compiled loop")
    assert (f"{c['metrics_only']['loop_steps_per_s'] / 1e6:.2f} / "
            f"{c['full_traces']['loop_steps_per_s'] / 1e6:.2f} M steps/s") in loop
    assert (f"{c['metrics_only']['ratio_to_c']:.2f}× / {c['full_traces']['ratio_to_c']:.2f}× C"
            in loop)
    assert f"{c['run_scenario']['ratio_to_c']:.2f}× C" in row("one `run_scenario` end to end")
    rep = b["reproduce"]
    assert f"{rep['cold_s']:.1f} s / {rep['warm_s']:.1f} s" in row("`abslab reproduce`")
    assert f"{b['batch']['speedup']:.2f}×" in row("batch, 400 distinct runs")
    car = b["vehicle"]
    assert f"{car['vehicle_over_quarter_car']:.1f}×" in row("the two-track car per sample")
    assert f"{car['sedan_over_bmw']:.2f}×" in row("the production car per sample")
    assert f"{car['open_loop_stop']['same_step_over_abslab']:.0f}×" in row("the same open-loop")
    hw = b["hardware"]
    ratios = (f"{hw['pid_production_over_ideal']:.2f}× / "
              f"{hw['rule_based_production_over_ideal']:.2f}×")
    assert ratios in row("a production quarter-car sample")
    gym = json.loads((root / "benchmarks" / "results" / name.group(1).replace("bench", "gym"))
                     .read_text())
    assert f"{gym['abslab_above_gymnasium_us']:.1f} µs" in row("Gymnasium step")


def test_the_production_hardware_table_is_the_generated_one():
    # issue 34: the README's verdict on production hardware is rows of the generated page
    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "production-results.md").read_text()
    generated = text[text.index("## On production hardware"):
                     text.index("### Stopping distance [m] on production hardware")].splitlines()
    rows = [line for line in README.splitlines()
            if line.startswith(("| standard | ", "| held-out | "))]
    assert len(rows) >= 6
    for row in rows:
        assert row in generated, row
    header = next(line for line in README.splitlines() if line.startswith("| set | controller"))
    assert header in generated


def test_the_car_table_is_the_generated_one():
    # issues 35-36: the README's car verdict is rows of the production-hardware summary of
    # docs/vehicle-results.md, each row as generated
    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "vehicle-results.md").read_text().splitlines()
    start = next(i for i, line in enumerate(text)
                 if line.startswith("## Summary on production hardware"))
    table = next(i for i in range(start, len(text)) if text[i].startswith("| controller"))
    generated = []
    for line in text[table:]:
        if not line.startswith("|"):
            break
        generated.append(line)
    header = generated[0]
    assert header in README
    lines = README.splitlines()
    at = lines.index(header)
    rows = []
    for line in lines[at + 2:]:
        if not line.startswith("|"):
            break
        rows.append(line)
    assert len(rows) >= 4
    for row in rows:
        assert row in generated, row
    # the headline's figures are the table's
    rule = next(r for r in rows if r.startswith("| rule_based "))
    median = rule.split(" | ")[1].split(" ")[0]
    assert f"{median} × the ideal" in README

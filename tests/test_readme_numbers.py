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


def test_the_speed_tables_are_the_ones_written_from_the_files_they_name():
    # issue 32: documented figures that no longer held (the car's 4.4x, the end-to-end
    # 0.52x); issue 37: the tables are written by benchmarks/speed_table.py, in the README
    # and in docs/benchmarks.md, from the result files the marker names
    import importlib.util

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("speed_table",
                                                  root / "benchmarks" / "speed_table.py")
    assert spec is not None and spec.loader is not None
    table = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(table)
    for text, readme in ((README, True), ((root / "docs" / "benchmarks.md").read_text(), False)):
        day = table.marked_day(text)
        assert table.marked_block(text) == table.block(day, readme)
    # the stage profile is there, beside the C loop's total
    assert "| ns per sample | start | sensors | controller |" in README
    assert "| plain C loop (the neuro-fuzzy run) |" in README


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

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

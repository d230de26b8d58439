"""Export formats are plug-ins: a toy exporter, registered late, works from the API and the CLI."""

import json
from pathlib import Path

import numpy as np
import pytest

from abslab.cli import main
from abslab.errors import ConfigError
from abslab.interop.export import EXPORTERS, Exporter, export, register_exporter


def _write_json(src, out: Path) -> list[Path]:
    net = src.require_network("export to json")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "theta.json"
    path.write_text(json.dumps({"I": net.layout.I, "J": net.layout.J,
                                "theta": net.theta0.tolist()}))
    return [path]


@pytest.fixture
def json_format():
    register_exporter(Exporter("json", "the network's parameters as JSON", True, _write_json))
    yield
    EXPORTERS.pop("json")


def test_builtin_formats_come_from_the_registry():
    assert list(EXPORTERS)[:4] == ["fll", "fis", "c", "fmu"]
    assert EXPORTERS["fmu"].extra == "fmi" and EXPORTERS["fll"].needs_network
    with pytest.raises(ConfigError, match=r"format = 'json': must be one of fll, fis, c, fmu"):
        export("paper", "json", "unused")


def test_a_registered_exporter_works_from_the_api_and_the_cli(json_format, tmp_path):
    files = export("paper", "json", tmp_path / "api")
    data = json.loads(files[0].read_text())
    assert data["I"] == data["J"] == 3 and len(data["theta"]) == 21
    assert main(["export", "--format", "json", "paper", "--out", str(tmp_path / "cli")]) == 0
    assert np.array_equal(json.loads((tmp_path / "cli" / "theta.json").read_text())["theta"],
                          data["theta"])
    with pytest.raises(ValueError, match="registered already"):
        register_exporter(EXPORTERS["json"])

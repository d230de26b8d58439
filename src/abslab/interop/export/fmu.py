"""FMI 2.0 co-simulation FMUs of the plant and of the controller, built with PythonFMU.

:func:`write_fmus` writes ``AbslabPlant.fmu`` (brake command in; speeds, slip, μ, torque,
distance and the sensors' measurements out) and, for a slip-control scheme,
``AbslabController.fmu`` (reference and measured slip in, command out), each carrying the
scenario as ``resources/scenario.json`` (and the network's θ as ``theta.json``: the
scenario's initial one, or a saved run's after its last learning step).  Their
``modelDescription.xml`` is completed after PythonFMU builds it (units, descriptions,
``DefaultExperiment``, ``InitialUnknowns``: :mod:`abslab.interop.export.fmu_xml`), so
``fmpy validate`` accepts them.
The slaves are :mod:`abslab.interop.export.fmu_plant` and
:mod:`abslab.interop.export.fmu_controller`.

PythonFMU FMUs run Python inside the importing tool: they need a Python 3.11+ in which
``abslab[fmi]`` is installed, found by the tool (on ``PYTHONPATH`` if it is a virtual
environment).  Needs the optional extra ``abslab[fmi]`` (PythonFMU; FMPy to simulate them).
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

from abslab.core.result import prepare_output_dir, strict_json
from abslab.errors import AbslabError
from abslab.interop.export.fmu_xml import complete_for, move_into_place
from abslab.interop.export.source import ControllerSource

SLAVES = {"AbslabPlant": "fmu_plant.py", "AbslabController": "fmu_controller.py"}


def _builder() -> Any:
    try:
        from pythonfmu.builder import FmuBuilder
    except ImportError as exc:
        raise AbslabError("export to fmu needs PythonFMU: pip install 'abslab[fmi]'") from exc
    return FmuBuilder


def write_fmus(src: ControllerSource, out: Path) -> list[Path]:
    """Build the plant FMU and the controller FMU of ``src`` into the folder ``out``."""
    builder = _builder()
    d = prepare_output_dir(out)
    here = Path(__file__).parent
    with tempfile.TemporaryDirectory(prefix="abslab-fmu-") as tmp:
        t = Path(tmp)
        (t / "scenario.json").write_text(strict_json(portable_scenario(src), indent=2))
        files = [t / "scenario.json"]
        if src.theta is not None:
            (t / "theta.json").write_text(json.dumps([float(v) for v in src.theta]))
            files.append(t / "theta.json")
        built = {}
        for model, script in SLAVES.items():
            shutil.copy(here / script, t / script)
            fmu = Path(builder.build_FMU(t / script, dest=t, project_files=files))
            complete_for(fmu, src, fixed_step=model == "AbslabController")
            built[f"{model}.fmu"] = fmu
        return move_into_place(built, d, "fmu")


def portable_scenario(src: ControllerSource) -> dict[str, Any]:
    """The scenario an FMU carries: θ stands for the network, so no file it was read from."""
    data: dict[str, Any] = json.loads(strict_json(src.scenario))
    net = data.get("controller", {}).get("network")
    if isinstance(net, dict) and net.get("initial") is not None and src.theta is not None:
        net["initial"] = None
    return data

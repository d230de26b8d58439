"""What every abslab FMU's ``modelDescription.xml`` declares beyond the bare variables.

PythonFMU writes the variables and their causality only; FMI 2.0 validators (``fmpy
validate``) and importing tools also want, and abslab's FMUs therefore carry:

- ``ModelStructure/InitialUnknowns``: every output (each is computed in initialisation
  mode); without it ``fmpy validate`` rejects the file;
- units (``UnitDefinitions``, with their SI base units) and a description on every variable
  (:data:`VARIABLES`);
- ``DefaultExperiment``: start 0, the scenario's ``t_max`` and its sampling period as the
  step, so that ``fmpy simulate`` with no options runs one sample per step;
- for the controller, ``canHandleVariableCommunicationStepSize = false``: it is a sampled
  controller, stepped by whole samples of the period of ``DefaultExperiment/@stepSize``.

:func:`complete` edits a built FMU's ``modelDescription.xml`` in place (the same rewrite for
the PythonFMU units and the native one), element order as the FMI 2.0 schema has it.
"""

from __future__ import annotations

import functools
import shutil
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from abslab.core.plants.actuators import plant_command_unit
from abslab.interop.export.source import ControllerSource

#: unit name -> exponents of the SI base units it is made of (FMI 2.0 ``BaseUnit``).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1},
}


#: The plausible range of the controllers' inputs: beyond it (or not a finite number) an input
#: is a failed sensor.  A slip is a ratio in [0, 1] in every abslab plant (a measured one too);
#: the margin leaves room for another tool's definition.  Speeds: 1,000 m/s; the wheel's
#: rad/s beyond any rim.  Issue 33: one slip sample of 1e200 turned the native controller's
#: command into NaN for good, every step OK.
INPUT_RANGES: dict[str, tuple[float, float]] = {
    "slip_ref": (-1.0, 2.0), "slip": (-1.0, 2.0),
    "wheel_speed": (-1.0e4, 1.0e4), "vehicle_speed": (-1.0e3, 1.0e3),
}


@dataclass(frozen=True)
class Var:
    """A variable's unit (``None``: not a Real, or no unit) and description."""

    unit: str | None
    description: str


#: The variables of abslab's FMUs, by name (a car's per-wheel ``<name>.<wheel>`` takes
#: ``<name>``'s entry and names the wheel).  ``command``'s unit depends on the actuator.
VARIABLES: dict[str, Var] = {
    # plant
    "command": Var(None, "brake command, held over the step"),
    "omega_wheel": Var("rad/s", "wheel angular speed"),
    "v_car": Var("m/s", "vehicle speed (over the ground for a car)"),
    "v_wheel": Var("m/s", "wheel rim speed r·ω"),
    "slip": Var("1", "longitudinal slip λ"),
    "mu": Var("1", "tyre-road friction coefficient μ(λ)"),
    "torque": Var("N.m", "brake torque at the wheel"),
    "distance": Var("m", "distance travelled since the start"),
    "omega_meas": Var("rad/s", "measured wheel speed (tone wheel, noise, delay)"),
    "v_meas": Var("m/s", "measured or estimated vehicle (reference) speed"),
    "slip_meas": Var("1", "slip computed from the measured speeds"),
    "stopped": Var(None, "true once the run has ended (the car stopped or t_max)"),
    "vy": Var("m/s", "body lateral speed"),
    "yaw_rate": Var("rad/s", "body yaw rate"),
    "x": Var("m", "body position x"),
    "y": Var("m", "body position y"),
    "heading": Var("rad", "body heading"),
    "steer": Var("rad", "front wheels' steering angle"),
    "initial_speed": Var("m/s", "vehicle speed at the start (fixed parameter)"),
    # controller
    "slip_ref": Var("1", "reference slip λd"),
    "wheel_speed": Var("rad/s", "measured wheel speed (controllers that use it)"),
    "vehicle_speed": Var("m/s", "measured vehicle speed (controllers that use it)"),
    "kp": Var("1", "proportional gain kP of the PD law (fixed parameter)"),
    "kd": Var("s", "derivative gain kD of the PD law (fixed parameter)"),
    "k_out": Var("1", "gain of τ in the command (fixed parameter)"),
    "k_int": Var(None, "gain of the integral of τ (fixed parameter)"),
    "tau_c": Var(None, "PD output τc (the learning law's sliding variable)"),
    "tau_n": Var(None, "TS network output τn"),
    "faults": Var(None, "samples with a non-finite input (the command was held)"),
}


#: The controller's own reading of names it shares with the plant.
CONTROLLER_VARIABLES: dict[str, Var] = {
    "slip": Var("1", "measured slip λ (the plant FMU's slip_meas)"),
    "command": Var(None, "brake command for the coming step"),
}


def _describe(name: str, command: str, table: dict[str, Var]) -> Var | None:
    base, _, wheel = name.partition(".")
    v = table.get(base, VARIABLES.get(base))
    if v is None:
        return None
    unit = command if base == "command" else v.unit
    return Var(unit, v.description + (f", wheel {wheel}" if wheel else ""))


def complete(fmu: Path, *, stop_time: float, step: float, command: str,
             fixed_step: bool) -> None:
    """Rewrite ``fmu``'s ``modelDescription.xml`` with the declarations of the module docs."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    cs = root.find("CoSimulation")
    assert cs is not None
    if fixed_step:
        cs.set("canHandleVariableCommunicationStepSize", "false")
    variables = root.find("ModelVariables")
    assert variables is not None
    used: set[str] = set()
    outputs: list[int] = []
    for index, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        var = _describe(sv.get("name", ""), command, CONTROLLER_VARIABLES if fixed_step else {})
        real = sv.find("Real")
        if var is not None:
            sv.set("description", var.description)
            if var.unit is not None and real is not None:
                real.set("unit", var.unit)
                used.add(var.unit)
        if sv.get("causality") == "output":
            outputs.append(index)
    for old in root.findall("UnitDefinitions") + root.findall("DefaultExperiment"):
        root.remove(old)
    pos = list(root).index(cs) + 1
    if used:
        units = ET.Element("UnitDefinitions")
        for name in sorted(used):
            u = ET.SubElement(units, "Unit", name=name)
            if UNITS[name]:
                ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        root.insert(pos, units)
    experiment = ET.Element("DefaultExperiment", startTime="0.0", stopTime=repr(stop_time),
                            stepSize=repr(step))
    root.insert(list(root).index(variables), experiment)
    structure = root.find("ModelStructure")
    assert structure is not None
    for old in structure.findall("InitialUnknowns"):
        structure.remove(old)
    if outputs:
        init = ET.SubElement(structure, "InitialUnknowns")
        for index in outputs:
            ET.SubElement(init, "Unknown", index=str(index))
    ET.indent(root, space="  ")
    entries["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    rezip(fmu, entries)


def rezip(fmu: Path, entries: dict[str, bytes]) -> None:
    """Write ``entries`` as the zip ``fmu``, replacing it at once (``atomic_write``)."""
    from abslab.core.result import atomic_write

    def write(tmp: Path) -> None:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in entries.items():
                z.writestr(name, data)

    atomic_write(fmu, write)


def complete_for(fmu: Path, src: ControllerSource, *, fixed_step: bool) -> None:
    """:func:`complete` with a source's scenario: its ``t_max``, ``Ts`` and command unit."""
    sc = src.scenario
    complete(fmu, stop_time=float(sc["sim"]["t_max"]), step=src.Ts,
             command=plant_command_unit(sc["plant"]), fixed_step=fixed_step)


def move_into_place(built: dict[str, Path], folder: Path, tag: str) -> list[Path]:
    """Put finished FMUs (name → built file) into ``folder`` as one commit; returns them.

    Copied beside their targets and renamed over them together
    (:func:`abslab.core.result.commit_files`): across file systems (the build folder in
    /tmp, ``--out`` elsewhere) a plain move copied into the target itself and a kill left a
    half-written, non-zip ``.fmu``; and a kill between two FMUs no longer leaves one of this
    export beside one of the last.
    """
    from abslab.core.result import commit_files

    commit_files(folder, {name: functools.partial(shutil.copyfile, p)
                          for name, p in built.items()}, tag=tag)
    return [folder / name for name in built]

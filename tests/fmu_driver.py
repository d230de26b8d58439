"""Drive abslab's FMUs with FMPy, one process per call (run by test_export_fmu.py).

usage: python fmu_driver.py plant FMU COMMANDS.json TS OUT.json
       python fmu_driver.py controller FMU MEASUREMENTS.json TS OUT.json
       python fmu_driver.py loop PLANT.fmu CONTROLLER.fmu N TS OUT.json
       python fmu_driver.py car FMU COMMANDS.json TS NAMES.json OUT.json
         (the car's plant: one command per wheel per step; the outputs NAMES lists)
       python fmu_driver.py probe FMU CASES.json OUT.json
         (each case {"inputs": {name: value}, "steps": [h, ...], "outputs": [names]} on a
         fresh instance: per step the status, "ok", "warning" or "error", the outputs after
         it, and the messages the unit logged)
"""

import json
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

PLANT_OUT = ("omega_wheel", "v_car", "v_wheel", "slip", "mu", "torque", "distance",
             "omega_meas", "v_meas", "slip_meas", "slip_ref")


def open_fmu(path, name):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def probe(path, cases):
    """Each case on a fresh instance: the status of each step, its outputs and the log."""
    import contextlib
    import io

    from fmpy.fmi1 import FMICallException

    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    kinds = {v.name: v.type for v in md.modelVariables}
    where = extract(path)
    results = []
    for case in cases:
        log = io.StringIO()  # FMPy's default logger prints each message: "[ERROR] ..."
        with contextlib.redirect_stdout(log):
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=where,
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName="probe")
            fmu.instantiate(loggingOn=True)
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            names = list(case["inputs"])
            fmu.setReal([vr[n] for n in names], [float(case["inputs"][n]) for n in names])
            steps, t = [], 0.0
            for h in case["steps"]:
                try:
                    status = fmu.fmi2DoStep(fmu.component, t, h, 1)
                    word = {0: "ok", 1: "warning"}.get(status, "error")
                except FMICallException:
                    word = "error"
                outs = {}
                for n in case["outputs"]:
                    if kinds[n] == "Boolean":
                        outs[n] = bool(fmu.getBoolean([vr[n]])[0])
                    elif kinds[n] == "Integer":
                        outs[n] = int(fmu.getInteger([vr[n]])[0])
                    else:
                        outs[n] = repr(float(fmu.getReal([vr[n]])[0]))
                steps.append({"status": word, "outputs": outs})
                if word == "error":
                    break
                t += h
        results.append({"steps": steps, "log": log.getvalue()})
    return results


def main():
    mode = sys.argv[1]
    out = []
    if mode == "probe":
        out = probe(sys.argv[2], json.load(open(sys.argv[3])))
        with open(sys.argv[-1], "w") as f:
            json.dump(out, f)
        return
    if mode == "plant":
        fmu, vr = open_fmu(sys.argv[2], "plant")
        ts = float(sys.argv[4])
        refs = [vr[n] for n in PLANT_OUT]
        out.append(fmu.getReal(refs))
        for k, u in enumerate(json.load(open(sys.argv[3]))):
            fmu.setReal([vr["command"]], [u])
            fmu.doStep(currentCommunicationPoint=k * ts, communicationStepSize=ts)
            out.append(fmu.getReal(refs))
    elif mode == "car":
        fmu, vr = open_fmu(sys.argv[2], "car")
        ts = float(sys.argv[4])
        refs = [vr[n] for n in json.load(open(sys.argv[5]))]
        inputs = [vr[f"command.{w}"] for w in ("fl", "fr", "rl", "rr")]
        out.append(fmu.getReal(refs))
        for k, u in enumerate(json.load(open(sys.argv[3]))):
            fmu.setReal(inputs, u)
            fmu.doStep(currentCommunicationPoint=k * ts, communicationStepSize=ts)
            out.append(fmu.getReal(refs))
    elif mode == "controller":
        fmu, vr = open_fmu(sys.argv[2], "controller")
        ts = float(sys.argv[4])
        for k, (ref, slip) in enumerate(json.load(open(sys.argv[3]))):
            fmu.setReal([vr["slip_ref"], vr["slip"]], [ref, slip])
            fmu.doStep(currentCommunicationPoint=k * ts, communicationStepSize=ts)
            out.append(fmu.getReal([vr["command"]])[0])
    else:  # the closed loop: controller first, then the plant with its new command
        plant, pv = open_fmu(sys.argv[2], "plant")
        ctrl, cv = open_fmu(sys.argv[3], "controller")
        n, ts = int(sys.argv[4]), float(sys.argv[5])
        refs = [pv[x] for x in PLANT_OUT]
        for k in range(n):
            meas = plant.getReal([pv["slip_ref"], pv["slip_meas"], pv["omega_meas"],
                                  pv["v_meas"]])
            ctrl.setReal([cv["slip_ref"], cv["slip"], cv["wheel_speed"], cv["vehicle_speed"]],
                         meas)
            ctrl.doStep(currentCommunicationPoint=k * ts, communicationStepSize=ts)
            u = ctrl.getReal([cv["command"]])[0]
            plant.setReal([pv["command"]], [u])
            plant.doStep(currentCommunicationPoint=k * ts, communicationStepSize=ts)
            out.append([u, *plant.getReal(refs)])
        fmu = plant
    # the results first: PythonFMU sometimes crashes while an instance is freed (issue 12
    # notes it), and that must not lose them; the test says whether teardown crashed
    with open(sys.argv[-1], "w") as f:
        json.dump(out, f)
    if mode == "loop":
        ctrl.terminate()
        ctrl.freeInstance()
    fmu.terminate()
    fmu.freeInstance()


if __name__ == "__main__":
    main()

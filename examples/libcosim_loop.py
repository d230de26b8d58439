r"""abslab's plant and controller FMUs in libcosim, a Jacobi master (not run in CI's docs).

    pip install -e ".[fmi]" libcosimpy
    abslab export --format fmu paper --out exports/fmu        # AbslabPlant.fmu (PythonFMU)
    abslab export --format fmu-c paper --out exports/fmu-c    # AbslabControllerC.fmu (C)
    python examples/libcosim_loop.py exports/fmu/AbslabPlant.fmu \\
        exports/fmu-c/AbslabControllerC.fmu --ts 5e-4 --steps 2400 --out libcosim.json

libcosim's fixed-step algorithm steps every FMU over the same macro step and only then
passes outputs to inputs (a Jacobi master): the plant integrates each sample with the command
the controller computed from the *previous* sample's measurements, one sample later than in
abslab's loop (controller first, then the plant: a Gauss-Seidel order).  Writes, for every
macro step, the command the plant integrated, the measurements the controller read, the
command it computed and the plant's outputs at the step's end, so the run can be checked
against abslab (tests/test_export_fmu.py does; docs/export-fmu.md says what it found).
"""

from __future__ import annotations

import argparse
import json

#: Plant outputs wired to controller inputs (abslab's names on each side).
WIRES = (("slip_ref", "slip_ref"), ("slip_meas", "slip"), ("omega_meas", "wheel_speed"),
         ("v_meas", "vehicle_speed"))
#: Plant outputs recorded at every macro step.
RECORDED = ("v_car", "v_wheel", "slip", "distance", "slip_ref", "slip_meas")


def main() -> None:
    """Run the two FMUs for --steps macro steps of --ts and write the rows to --out."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("plant")
    ap.add_argument("controller")
    ap.add_argument("--ts", type=float, default=5e-4, help="the macro step [s] (the sample)")
    ap.add_argument("--steps", type=int, default=2400)
    ap.add_argument("--out", default="libcosim.json")
    args = ap.parse_args()
    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=round(args.ts * 1e9))  # nanoseconds
    p = ex.add_local_slave(CosimLocalSlave(fmu_path=args.plant, instance_name="plant"))
    c = ex.add_local_slave(CosimLocalSlave(fmu_path=args.controller, instance_name="ctrl"))
    pv = {v.name.decode(): v.reference for v in ex.slave_variables(p)}
    cv = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
    for out, inp in WIRES:
        if inp in cv:  # the native controller reads the slips only
            ex.connect_real_variables(p, pv[out], c, cv[inp])
    ex.connect_real_variables(c, cv["command"], p, pv["command"])
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)

    rows = []
    for _ in range(args.steps):
        ex.step()
        # libcosim observes after the step, before it passes outputs on: an input is the
        # value the step used
        applied = obs.last_real_values(p, [pv["command"]])[0]
        read = obs.last_real_values(c, [cv["slip_ref"], cv["slip"]])
        rows.append({"applied": applied, "read": read,
                     "command": obs.last_real_values(c, [cv["command"]])[0],
                     **dict(zip(RECORDED, obs.last_real_values(p, [pv[n] for n in RECORDED]),
                                strict=True))})

    with open(args.out, "w") as f:
        json.dump({"ts": args.ts, "rows": rows}, f)
    last = rows[-1]
    print(f"libcosim: {len(rows)} steps, distance {last['distance']:.4f} m, "
          f"v_car {last['v_car']:.3f} m/s")


if __name__ == "__main__":
    main()

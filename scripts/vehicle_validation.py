"""The two-track vehicle against the CommonRoad multi-body model, open loop.

Three manoeuvres with the CommonRoad BMW 320i ("vehicle 2", ``commonroad-vehicle-models``):
straight-line braking with CommonRoad's fixed torque split, a steering step without braking,
and braking in a turn.  CommonRoad's ``vehicle_dynamics_mb`` is integrated by SciPy's LSODA
(rtol = atol = 1e-8); abslab's vehicle by its own RK4 at 0.5 ms with four sub-steps, the same
torques on each wheel, the same steering angle held, and a road whose friction curve is
CommonRoad's longitudinal magic formula at its nominal load (B = p_Kx1 / (p_Cx1 p_Dx1),
C = p_Cx1, D = p_Dx1, E = p_Ex1).  Drag and rolling resistance are off: CommonRoad's model
has neither.

Three versions of abslab's car (:data:`VARIANTS`): the similarity tyre with the road wheels
held (the car before issue 35, and still the ``"bmw-320i"`` set); CommonRoad's own tyre (the
Magic Formula at its set, mounted alike on every wheel as CommonRoad mounts it); and that tyre
with abslab's suspension at CommonRoad's suspension parameters (its masses, inertias, springs,
dampers and tyre stiffness are the field defaults), which CommonRoad's model also has.  The
steering system stays rigid: CommonRoad's model has none.

``python scripts/vehicle_validation.py`` writes ``docs/vehicle-validation.md``;
``tests/test_vehicle_commonroad.py`` checks the agreement with :func:`agreement`.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from vehiclemodels.init_mb import init_mb
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

from abslab.core.friction import MagicFormula
from abslab.core.plants import Vehicle, VehicleParams
from abslab.core.plants.actuators import new_drive
from abslab.core.plants.vehicle import VehicleSlot, vehicle_advance, wheel_slots
from abslab.core.roads import SURFACES, RoadProfile, Surface, register_surface

TS = 5e-4
SUBSTEPS = 4
#: The surface made of CommonRoad's tyre (registered once, on first use).
SURFACE = "commonroad-bmw-tyre"
#: CommonRoad's state indices: x, y, steering angle, vx, yaw, yaw rate, vy, wheel speeds.
CR_X, CR_Y, CR_VX, CR_YAW_RATE, CR_VY = 0, 1, 3, 5, 10
#: CommonRoad's roll and pitch: both the other way round to abslab's (left side down, nose up).
CR_ROLL, CR_PITCH = 6, 8
#: abslab's car in each comparison: the overrides of the CommonRoad set.
VARIANTS: dict[str, dict[str, Any]] = {
    "similarity": {},
    "magic-formula": {"tyre": "commonroad", "tyre_mirrored": False},
    "suspension": {"tyre": "commonroad", "tyre_mirrored": False, "suspension": True},
}
#: CommonRoad's wheel speeds by abslab's wheel: its "left" wheels are those at abslab's
#: −y (in a left turn they are the outer, faster ones), so fl ↔ its RF and so on.
CR_WHEEL = {"fl": 24, "fr": 23, "rl": 26, "rr": 25}


@dataclass(frozen=True)
class Case:
    """One open-loop manoeuvre: initial speed, held steering angle, acceleration demand."""

    name: str
    description: str
    speed: float
    steer: float
    accel: float
    duration: float


CASES = (
    Case("straight-braking", "straight-line braking at 6 m/s², 66 % of the torque front",
         20.0, 0.0, -6.0, 2.0),
    Case("steering-step", "a steering step of 0.03 rad at 20 m/s, no brake", 20.0, 0.03,
         0.0, 3.0),
    Case("braking-in-a-turn", "0.03 rad of steering held, braking at 4 m/s²", 20.0, 0.03,
         -4.0, 1.8),
)


def _road() -> RoadProfile:
    tyre = parameters_vehicle2().tire
    if SURFACE not in SURFACES:
        register_surface(Surface(SURFACE, MagicFormula(
            B=tyre.p_kx1 / (tyre.p_cx1 * tyre.p_dx1), C=tyre.p_cx1, D=tyre.p_dx1,
            E=tyre.p_ex1), "commonroad-vehicle-models parameters_tire.yaml (pure "
            "longitudinal slip at nominal load)"))
    return RoadProfile.constant(SURFACE)


def wheel_torques(case: Case) -> list[float]:
    """CommonRoad's brake torques: T_B = m R_w |a|, T_sb of it on the front axle."""
    p = parameters_vehicle2()
    tb = p.m * p.R_w * max(-case.accel, 0.0)
    front, rear = 0.5 * p.T_sb * tb, 0.5 * (1.0 - p.T_sb) * tb
    return [front, front, rear, rear]


def run_case(case: Case, every: float = 0.01,
             variant: str = "similarity") -> dict[str, dict[str, Any]]:
    """Both models' vx, vy, yaw rate, path, wheel speeds, pitch and roll every ``every`` s."""
    p = parameters_vehicle2()
    x0 = init_mb([0.0, 0.0, case.steer, case.speed, 0.0, 0.0, 0.0], p)
    sol = solve_ivp(lambda t, x: vehicle_dynamics_mb(x, [0.0, case.accel], p),
                    (0.0, case.duration), x0, method="LSODA", rtol=1e-8, atol=1e-8,
                    dense_output=True)
    n_out = round(case.duration / every)
    times = np.arange(1, n_out + 1) * every
    cr = sol.sol(times)
    ref = {"vx": cr[CR_VX], "vy": cr[CR_VY], "yaw_rate": cr[CR_YAW_RATE], "x": cr[CR_X],
           "y": cr[CR_Y], "roll": -cr[CR_ROLL], "pitch": -cr[CR_PITCH],
           **{f"omega.{w}": cr[i] for w, i in CR_WHEEL.items()}}

    car = Vehicle(VehicleParams(steer=case.steer, CdA=0.0, C_rr=0.0, **VARIANTS[variant]),
                  actuator="torque")
    k, rk = car.kernel, _road().kernel()
    x = car.initial_state(case.speed)
    drive = new_drive(0.0, 4)
    for c, tq in enumerate(wheel_torques(case)):
        drive[c, 0] = tq
        x[wheel_slots(k.params, c)[1]] = tq
    out = np.zeros((4, 4))
    per = round(every / TS)
    rows = []
    for i in range(n_out * per):
        vehicle_advance(k, rk, 0, x, drive, TS, SUBSTEPS, out)
        if (i + 1) % per == 0:
            rows.append(x.copy())
    xs = np.array(rows)
    v = VehicleSlot
    ours = {"vx": xs[:, v.VX], "vy": xs[:, v.VY], "yaw_rate": xs[:, v.YAW_RATE],
            "x": xs[:, v.X], "y": xs[:, v.Y], "roll": xs[:, v.ROLL], "pitch": xs[:, v.PITCH],
            **{f"omega.{w}": xs[:, wheel_slots(k.params, c)[0]]
               for c, w in enumerate(car.wheel_names)}}
    return {"t": {"t": times}, "abslab": ours, "commonroad": ref}


def agreement(case: Case, variant: str = "similarity") -> dict[str, float]:
    """The largest differences over the manoeuvre, and the path's gap at its end."""
    r = run_case(case, variant=variant)
    a, b = r["abslab"], r["commonroad"]
    wheel = max(float(np.max(np.abs(a[k] - b[k]) / np.abs(b[k])))
                for k in a if k.startswith("omega."))
    gap = math.hypot(a["x"][-1] - b["x"][-1], a["y"][-1] - b["y"][-1])
    peak_r = float(np.max(np.abs(b["yaw_rate"])))
    return {
        "vx": float(np.max(np.abs(a["vx"] - b["vx"]))),
        "vy": float(np.max(np.abs(a["vy"] - b["vy"]))),
        "yaw_rate": float(np.max(np.abs(a["yaw_rate"] - b["yaw_rate"]))),
        "yaw_rate_end": float(abs(a["yaw_rate"][-1] - b["yaw_rate"][-1])),
        "yaw_rate_peak": peak_r,
        "wheel_rel": wheel,
        "path_gap": gap,
        "path_length": float(np.sum(np.hypot(np.diff(b["x"]), np.diff(b["y"])))),
        "pitch_end": float(a["pitch"][-1]), "pitch_end_cr": float(b["pitch"][-1]),
        "roll_end": float(a["roll"][-1]), "roll_end_cr": float(b["roll"][-1]),
    }


#: What each table compares, by variant.
TITLES = {
    "similarity": "abslab's similarity tyre, no suspension (the `bmw-320i` set)",
    "magic-formula": "CommonRoad's own tyre (the Magic Formula at its set), no suspension",
    "suspension": "CommonRoad's tyre and abslab's suspension at CommonRoad's suspension "
                  "parameters (pitch nose down and roll left side up, both models, at the end)",
}


def table(variant: str = "similarity") -> list[str]:
    """The agreement of each case as a markdown table."""
    sprung = variant == "suspension"
    lines = ["| manoeuvre | max \\|Δvx\\| [m/s] | max \\|Δvy\\| [m/s] | max \\|Δr\\| [rad/s] "
             "(CommonRoad's peak r) | \\|Δr\\| at the end | max wheel-speed difference | "
             "path gap at the end (path length) |"
             + (" pitch [mrad]: abslab / CommonRoad | roll [mrad] |" if sprung else ""),
             "|---|---|---|---|---|---|---|" + ("---|---|" if sprung else "")]
    for case in CASES:
        g = agreement(case, variant)
        row = (f"| {case.name}: {case.description} | {g['vx']:.3f} | {g['vy']:.3f} | "
               f"{g['yaw_rate']:.4f} ({g['yaw_rate_peak']:.3f}) | {g['yaw_rate_end']:.4f} | "
               f"{100 * g['wheel_rel']:.1f} % | {g['path_gap']:.2f} m ({g['path_length']:.0f} m) |")
        if sprung:
            row += (f" {1e3 * g['pitch_end']:.1f} / {1e3 * g['pitch_end_cr']:.1f} | "
                    f"{1e3 * g['roll_end']:.1f} / {1e3 * g['roll_end_cr']:.1f} |")
        lines.append(row)
    return lines


def main() -> None:
    """Write the validation table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/vehicle-validation.md")
    a = ap.parse_args()
    text = ["# The vehicle against the CommonRoad multi-body model (generated)", "",
            "Generated by `python scripts/vehicle_validation.py`; the model, the choices and "
            "the reasons for each difference are in [vehicle.md](vehicle.md).", "",
            *[line for v in VARIANTS for line in (f"## {TITLES[v]}", "", *table(v), "")]]
    Path(a.out).write_text("\n".join(text))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

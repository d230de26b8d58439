"""A toy plant with two wheel channels: two braked wheels under one sliding block.

Mass ``m`` on two equal wheels (radius ``r``, inertia ``J``), each loaded with ``m g / 2``,
no drag, no load transfer: the block decelerates at (Fx_front + Fx_rear) / m.  Each wheel
has its own brake torque, actuator state, sensor, estimator and controller.  Added as a
plant with several wheels is: the one-wheel toy's module (``toy_plant.py``) plus the
``WheelChannels`` functions (channel count, state slots, speed, energy, and the plant's own
RK4 over the whole state) and an ``initial_state``.  Used by test_wheel_channels.py.

State: ``[ω_front, v, T_front, s, θ_front, θ_v, ω_rear, T_rear, θ_rear]``: the one-wheel
layout's first six slots, then the second wheel's three.
"""

from typing import Any, ClassVar, NamedTuple

import numpy as np
from pydantic import Field

from abslab.core._jit import jit_inline
from abslab.core.friction import CurveKernel, mu_of
from abslab.core.params import ParamModel, kernel_struct
from abslab.core.plants import PlantEntry, slip_and_sign
from abslab.core.plants.actuators import ActuatorKernel, actuator_deriv
from abslab.core.plants.kernel import PlantFunctions, WheelChannels, register_plant_kernel
from abslab.core.roads import segment_curve
from toy_plant import Block, block_hold, block_radius, block_sensed, block_speed

G = 9.81
#: Where each wheel's speed, torque and angle are in the state.
SLOTS = ((0, 2, 4), (6, 7, 8))
N_STATES = 9


class PairParams(ParamModel):
    error_prefix: ClassVar[str] = "plant.params"
    m: float = Field(600.0, gt=0, description="block mass [kg] (on both wheels)")
    r: float = Field(0.3, gt=0, description="wheel radius [m]")
    J: float = Field(1.0, gt=0, description="inertia of each wheel [kg m^2]")

    def kernel(self) -> "PairKernel":
        return kernel_struct(PairKernel, self)


class PairKernel(NamedTuple):
    m: float
    r: float
    J: float


class PairPlantKernel(NamedTuple):
    params: PairKernel
    actuator: ActuatorKernel
    u_min: float
    u_max: float


@jit_inline
def wheel_forces(p, curve: CurveKernel, w, v, torque):
    """One wheel's slip, μ, load, friction force and locked flag."""
    lam, sig = slip_and_sign(v, p.r * max(w, 0.0))
    mu = sig * mu_of(curve, lam)
    fz = 0.5 * p.m * G
    fx = mu * fz
    return lam, mu, fz, fx, w <= 0.0 and p.r * fx <= torque


@jit_inline
def pair_n_wheels(p):
    return 2


@jit_inline
def pair_slots(p, c):  # (0, 2, 4) and (6, 7, 8), as in SLOTS
    return 6 * c, 2 + 5 * c, 4 + 4 * c


@jit_inline
def pair_speed(p, x):
    return x[1]


@jit_inline
def pair_energy(p, x):
    return 0.5 * (p.J * (x[0] * x[0] + x[6] * x[6]) + p.m * x[1] * x[1])


@jit_inline
def pair_deriv(plant, curve, drive, w0, w1, v, t0, t1):
    """(ω0', ω1', v', T0', T1') and both wheels' (slip, μ, Fz, Fx) at this state."""
    p = plant.params
    lam0, mu0, fz0, fx0, stuck0 = wheel_forces(p, curve, w0, v, t0)
    lam1, mu1, fz1, fx1, stuck1 = wheel_forces(p, curve, w1, v, t1)
    dw0 = 0.0 if stuck0 else (p.r * fx0 - t0) / p.J
    dw1 = 0.0 if stuck1 else (p.r * fx1 - t1) / p.J
    dv = -(fx0 + fx1) / p.m if v > 0.0 else 0.0
    dt0 = actuator_deriv(plant.actuator, drive[0], t0)
    dt1 = actuator_deriv(plant.actuator, drive[1], t1)
    return (dw0, dw1, dv, dt0, dt1), (lam0, mu0, fz0, fx0), (lam1, mu1, fz1, fx1)


@jit_inline
def pair_advance(plant, road, seg, x, drive, ts, substeps, out):
    """Classical RK4 over the whole state, ``substeps`` steps, clipped at zero after each."""
    curve = segment_curve(road, seg)
    h = ts / substeps
    w0, v, t0, s, a0, av, w1, t1, a1 = (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7],
                                        x[8])
    for sub in range(substeps):
        k1, f0, f1 = pair_deriv(plant, curve, drive, w0, w1, v, t0, t1)
        if sub == 0:
            out[0, 0], out[0, 1], out[0, 2], out[0, 3] = f0
            out[1, 0], out[1, 1], out[1, 2], out[1, 3] = f1
        k2, _, _ = pair_deriv(plant, curve, drive, w0 + 0.5 * h * k1[0], w1 + 0.5 * h * k1[1],
                              v + 0.5 * h * k1[2], t0 + 0.5 * h * k1[3], t1 + 0.5 * h * k1[4])
        k3, _, _ = pair_deriv(plant, curve, drive, w0 + 0.5 * h * k2[0], w1 + 0.5 * h * k2[1],
                              v + 0.5 * h * k2[2], t0 + 0.5 * h * k2[3], t1 + 0.5 * h * k2[4])
        k4, _, _ = pair_deriv(plant, curve, drive, w0 + h * k3[0], w1 + h * k3[1], v + h * k3[2],
                              t0 + h * k3[3], t1 + h * k3[4])
        # the angles and the distance integrate the stage speeds with the same weights
        iw0 = w0 + 2 * (w0 + 0.5 * h * k1[0]) + 2 * (w0 + 0.5 * h * k2[0]) + (w0 + h * k3[0])
        iw1 = w1 + 2 * (w1 + 0.5 * h * k1[1]) + 2 * (w1 + 0.5 * h * k2[1]) + (w1 + h * k3[1])
        iv = v + 2 * (v + 0.5 * h * k1[2]) + 2 * (v + 0.5 * h * k2[2]) + (v + h * k3[2])
        a0 += h / 6 * iw0
        a1 += h / 6 * iw1
        av += h / 6 * iv
        s += h / 6 * max(iv, 0.0)
        w0 = max(w0 + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]), 0.0)
        w1 = max(w1 + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]), 0.0)
        v = max(v + h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]), 0.0)
        t0 = max(t0 + h / 6 * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3]), 0.0)
        t1 = max(t1 + h / 6 * (k1[4] + 2 * k2[4] + 2 * k3[4] + k4[4]), 0.0)
    x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8] = w0, v, t0, s, a0, av, w1, t1, a1
    return False, False


# the one-wheel functions: what the sensors and the step-by-step API read (the front wheel)
@jit_inline
def pair_forces(p, curve, w, v, torque):
    return wheel_forces(p, curve, w, v, torque)


@jit_inline
def pair_wheel_deriv(p, w, v, torque, fx, stuck):
    return (0.0 if stuck else (p.r * fx - torque) / p.J), -2.0 * fx / p.m, max(v, 0.0)


@jit_inline
def pair_inv_mass(p):
    return p.r * p.r / p.J + 2.0 / p.m


@jit_inline
def pair_wheel_energy(p, w, v):
    return 0.5 * (p.J * w * w + p.m * v * v)


register_plant_kernel(PairPlantKernel, PlantFunctions(
    forces=pair_forces, deriv=pair_wheel_deriv, car_speed=block_speed,
    wheel_radius=block_radius, inv_mass=pair_inv_mass, kinetic_energy=pair_wheel_energy,
    hold_offset=block_hold, sensed_vehicle_speed=block_sensed,
    channels=WheelChannels(n_wheels=pair_n_wheels, slots=pair_slots, speed=pair_speed,
                           energy=pair_energy, advance=pair_advance)))


class WheelPair(Block):
    """The one-wheel toy's Python object (radius, speed), with two wheels and its own state."""

    kernel_type = PairPlantKernel
    name = "toy_pair"
    wheel_names = ("front", "rear")

    def __init__(self, params: PairParams | None = None, *, actuator: Any = "torque",
                 torque_limit: float | None = None) -> None:
        super().__init__(actuator=actuator, torque_limit=torque_limit)
        self.params = params or PairParams()  # type: ignore[assignment]

    def nominal_model(self) -> dict[str, float]:
        p = self.params
        return {"J": p.J, "r": p.r, "m": 0.5 * p.m, "Fz": 0.5 * p.m * G}

    def initial_state(self, speed: float, slip: float = 0.0) -> Any:
        x = np.zeros(N_STATES)
        x[1] = speed
        for i_w, _, _ in SLOTS:
            x[i_w] = speed * (1.0 - slip) / self.params.r
        return x


ENTRY = PlantEntry(
    "toy_pair", PairParams, {"default": PairParams()}, "default",
    build=lambda prm, act, lim: WheelPair(prm, actuator=act, torque_limit=lim),
    actuators=("torque", "hydraulic"), default_actuator="torque",
    standard_plant={"kind": "toy_pair"}, presets_from="quarter_car", n_wheels=2,
    description="two braked wheels under one sliding block (test plant)")

"""A toy plant, added the way a built-in one is: one module plus one registry line.

A wheel on a sliding block: mass ``m`` on one wheel of radius ``r`` and inertia ``J``, a
constant load ``m g`` and no drag, so that with the wheel locked on a surface of constant
friction the block decelerates at exactly μ(1) g.  Parameter model, kernel structs, the
compiled functions of ``abslab.core.plants.kernel.PlantFunctions``, a ``Plant`` class and the
registry entry.  Used by test_plant_registry.py.
"""

from typing import Any, ClassVar, NamedTuple

from pydantic import Field

from abslab.core._jit import jit_inline
from abslab.core.friction import CurveKernel, mu_of
from abslab.core.params import ParamModel, kernel_struct
from abslab.core.plants import PlantEntry, slip_and_sign
from abslab.core.plants.actuators import ActuatorKernel, Hydraulic
from abslab.core.plants.core import Plant, make_actuator
from abslab.core.plants.kernel import PlantFunctions, register_plant_kernel

G = 9.81


class BlockParams(ParamModel):                      # 1. parameters: defaults and ranges, once
    error_prefix: ClassVar[str] = "plant.params"
    m: float = Field(300.0, gt=0, description="block mass [kg]")
    r: float = Field(0.3, gt=0, description="wheel radius [m]")
    J: float = Field(1.0, gt=0, description="wheel inertia [kg m^2]")

    def kernel(self) -> "BlockKernel":
        return kernel_struct(BlockKernel, self)


class BlockKernel(NamedTuple):                      # 2. what the compiled functions read
    m: float
    r: float
    J: float


class BlockPlantKernel(NamedTuple):                 # 3. the plant's own kernel type
    params: BlockKernel
    actuator: ActuatorKernel
    u_min: float
    u_max: float


@jit_inline                                          # 4. the compiled functions
def block_forces(p, curve: CurveKernel, w, v, torque):
    lam, sig = slip_and_sign(v, p.r * max(w, 0.0))
    mu = sig * mu_of(curve, lam)
    fz = p.m * G
    fx = mu * fz
    return lam, mu, fz, fx, w <= 0.0 and p.r * fx <= torque


@jit_inline
def block_deriv(p, w, v, torque, fx, stuck):
    dv = -fx / p.m if v > 0.0 else 0.0
    dw = 0.0 if stuck else (p.r * fx - torque) / p.J
    return dw, dv, max(v, 0.0)


@jit_inline
def block_speed(p, v):
    return v


@jit_inline
def block_radius(p):
    return p.r


@jit_inline
def block_inv_mass(p):
    return p.r * p.r / p.J + 1.0 / p.m


@jit_inline
def block_energy(p, w, v):
    return 0.5 * (p.J * w * w + p.m * v * v)


@jit_inline
def block_hold(p):
    return 0.0


@jit_inline
def block_sensed(p, v_measured, v_true):
    return v_true


register_plant_kernel(BlockPlantKernel, PlantFunctions(
    forces=block_forces, deriv=block_deriv, car_speed=block_speed, wheel_radius=block_radius,
    inv_mass=block_inv_mass, kinetic_energy=block_energy, hold_offset=block_hold,
    sensed_vehicle_speed=block_sensed))


class Block(Plant):                                  # 5. the Python object
    kernel_type = BlockPlantKernel
    name = "toy_block"
    y_name = "v"

    def __init__(self, params: BlockParams | None = None, *, actuator: Any = "hydraulic",
                 torque_limit: float | None = None) -> None:
        self.params = params or BlockParams()
        self.actuator = make_actuator(actuator, torque_limit, None, Hydraulic(), 3000.0)

    @property
    def r_wheel(self) -> float:
        return self.params.r

    def y_of_speed(self, speed: float) -> float:
        return speed

    def nominal_model(self) -> dict[str, float]:
        p = self.params
        return {"J": p.J, "r": p.r, "m": p.m, "Fz": p.m * G}


#: 6. the registry line (registered by the tests, which also remove it again)
ENTRY = PlantEntry(
    "toy_block", BlockParams, {"default": BlockParams()}, "default",
    build=lambda prm, act, lim: Block(prm, actuator=act, torque_limit=lim),
    actuators=("torque", "hydraulic"), default_actuator="hydraulic",
    standard_plant={"kind": "toy_block"}, presets_from="quarter_car",
    description="a wheel on a sliding block (test plant)")

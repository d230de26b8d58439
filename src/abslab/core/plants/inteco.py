"""The Inteco two-wheel ABS laboratory rig: the plant of the paper's equations (1)-(5).

States (:class:`~abslab.core.plants.core.StateSlot`) ``x = [ω1, ω2, M1, s, θ1, θ2]``: upper
("car") wheel speed [rad/s], lower ("road") wheel speed [rad/s], brake torque [N m] (the
actuator's state), distance travelled by the road-wheel rim ``s = r2 ∫ω2 dt`` [m], and both
wheel angles [rad] (for encoder models).

With the manual's sign factor ``σ = sgn(r2ω2 − r1ω1)`` on μ and wheels turning forwards::

    J1 ω1' =  Fn r1 σμ(λ) − d1 ω1 − (M10 + M1)
    J2 ω2' = −Fn r2 σμ(λ) − d2 ω2 − M20
    Fn     = (Mg + M1 + M10 + d1 ω1) / (L (sin φ − σμ(λ) cos φ))

which are the paper's (1)-(4) while braking (σ = 1, ``T_B = M1``).  The manual's sign factors
sgn(ω1), sgn(ω2) on the Coulomb terms are replaced at ω = 0 by stiction (Karnopp's model, see
:func:`rig_forces`): a wheel at rest stays at rest while its static friction and brake can
hold it, which is what sgn() means physically and keeps the integration from chattering.
Actuators (:mod:`abslab.core.plants.actuators`): ``"torque"`` takes the brake torque as the input
(the paper's eq. (1)), clipped to [0, torque_limit]; ``"pwm"`` takes a duty cycle u ∈ [0, 1]
and models the rig's DC-motor brake ``M1' = c31 (b(u) − M1)``, ``b(u) = b1 u + b2`` for
``u ≥ u0`` and 0 below; ``"hydraulic"`` is the generic hydraulic brake.

Well-definedness: slip follows the manual's piecewise definition and so stays in [0, 1]; it is
0 when both rims are (numerically) at rest; the denominator of Fn is kept at least 5 % of
``L sin φ`` so that a curve with μ near tan φ ≈ 2.2 cannot divide by zero; wheel speeds are
clipped at zero after each integration step (a locked wheel stays locked while the brake holds).
"""

from __future__ import annotations

import math
from typing import ClassVar, NamedTuple

from pydantic import Field

from abslab.core._jit import jit_inline
from abslab.core.friction import CurveKernel, mu_of
from abslab.core.params import ParamModel, kernel_struct, named_set
from abslab.core.plants.actuators import ActuatorKernel
from abslab.core.plants.kernel import PlantFunctions, register_plant_kernel

_V_EPS = 1e-9  # m/s; below this both rims count as stopped and the slip is defined as 0


class RigKernel(NamedTuple):
    """The rig's parameters as the compiled core takes them (SI units, see IntecoParams)."""

    r1: float
    r2: float
    J1: float
    J2: float
    d1: float
    d2: float
    M10: float
    M20: float
    Mg: float
    L: float
    sin_phi: float
    cos_phi: float


class IntecoParams(ParamModel):
    """Physical parameters of the Inteco ABS rig (SI units).

    Defaults are the user manual's tables 2-4 and section 5.2.5.
    """

    error_prefix: ClassVar[str] = "plant.params"
    r1: float = Field(0.0995, gt=0, description="radius of the upper (car) wheel [m]")
    r2: float = Field(0.099, gt=0, description="radius of the lower (road) wheel [m]")
    J1: float = Field(7.53e-3, gt=0, description="inertia of the upper wheel [kg m^2]")
    J2: float = Field(25.60e-3, gt=0, description="inertia of the lower wheel [kg m^2]")
    d1: float = Field(1.1874e-4, ge=0, description="viscous friction, upper wheel [kg m^2/s]")
    d2: float = Field(2.1468e-4, ge=0, description="viscous friction, lower wheel [kg m^2/s]")
    M10: float = Field(0.0032, ge=0, description="static friction, upper wheel [N m]")
    M20: float = Field(0.0925, ge=0, description="static friction, lower wheel [N m]")
    Mg: float = Field(19.62, ge=0, description="gravity and shock-absorber torque on lever [N m]")
    L: float = Field(0.370, gt=0, description="contact point to balance-lever axis [m]")
    phi_deg: float = Field(65.61, gt=0, lt=90, description="angle of L to contact normal [deg]")
    c31: float = Field(20.37, gt=0, description="brake-actuator bandwidth [1/s]")
    b1: float = Field(15.24, gt=0, description="brake-actuator gain [N m]")
    b2: float = Field(-6.21, description="brake-actuator offset [N m]")
    u0: float = Field(0.415, ge=0, lt=1, description="brake-actuator dead zone [-]")

    @property
    def tan_phi(self) -> float:
        """Tan φ: Fn grows without bound as μ approaches it."""
        return math.tan(math.radians(self.phi_deg))

    @property
    def max_brake_torque(self) -> float:
        """The PWM actuator's largest torque b(1) [N m]."""
        return self.b1 + self.b2

    @property
    def lever_load(self) -> float:
        """The road wheel's load Mg / (L sin φ) [N] without friction or brake torque."""
        return self.Mg / (self.L * math.sin(math.radians(self.phi_deg)))

    def kernel(self) -> RigKernel:
        """The parameters for the compiled core."""
        phi = math.radians(self.phi_deg)
        # the actuator's fields go to the rig's DC motor (plants.actuators.RigDCMotor)
        return kernel_struct(RigKernel, self, omit=("phi_deg", "c31", "b1", "b2", "u0"),
                             sin_phi=math.sin(phi), cos_phi=math.cos(phi))

    @classmethod
    def named(cls, name: str, **overrides: float) -> IntecoParams:
        """A named parameter set (see :data:`PARAMETER_SETS`) with optional field overrides."""
        return named_set(PARAMETER_SETS, name, overrides, "rig")


#: Named parameter sets: the manual's tables, and the maker's Simulink identification (the
#: second, equally real set used for "model uncertainty" runs).
PARAMETER_SETS: dict[str, IntecoParams] = {
    "manual": IntecoParams(),
    "simulink": IntecoParams(
        J1=7.5281e-3, J2=25.603e-3, d1=1.2e-4, d2=2.25e-4, M10=3e-3, M20=93e-3,
        Mg=19.6181, u0=0.40748, c31=1.0 / 0.048,
    ),
}


@jit_inline
def slip_and_sign(v_car: float, v_wheel: float) -> tuple[float, float]:
    """Slip λ ∈ [0, 1] and friction direction σ from the two rim speeds (manual's definition).

    Braking (``v_car ≥ v_wheel ≥ 0``): λ = (v_car − v_wheel)/v_car, σ = +1.  Driving
    (``v_wheel > v_car ≥ 0``): λ = (v_wheel − v_car)/v_wheel, σ = −1.  Either rim turning
    backwards: λ = 1.  Both at rest: λ = 0, σ = 0.
    """
    if v_car < 0.0 or v_wheel < 0.0:
        diff = v_car - v_wheel
        return 1.0, (1.0 if diff > 0 else (-1.0 if diff < 0 else 0.0))
    if v_car >= v_wheel:
        if v_car < _V_EPS:
            return 0.0, 0.0
        return (v_car - v_wheel) / v_car, 1.0
    return (v_wheel - v_car) / v_wheel, -1.0


@jit_inline
def rig_forces(rig: RigKernel, curve: CurveKernel, w1: float, w2: float,
               m1: float) -> tuple[float, float, float, float, bool]:
    """Slip, signed μ, Fn [N], Ft = μ Fn [N] and whether the brake holds the wheel locked.

    At ω1 ≤ 0 the brake acts as Coulomb friction at rest (Karnopp's model): the wheel stays
    locked while the road's torque μ Fn r1 is at most M1 + M10, and the lever then carries the
    holding torque, so Fn = Mg / (L (sin φ − μ cos φ) − μ r1).  Otherwise it breaks away
    forwards with the sliding formula.  This keeps a locked wheel locked instead of letting
    sgn(ω1) flip inside the integration stages.
    """
    lam, sig = slip_and_sign(rig.r2 * w2, rig.r1 * max(w1, 0.0))
    mu = sig * mu_of(curve, lam)
    floor = 0.05 * rig.L * rig.sin_phi
    den = max(rig.L * (rig.sin_phi - mu * rig.cos_phi), floor)
    if w1 <= 0.0:
        fn_stuck = rig.Mg / max(den - mu * rig.r1, floor)
        if mu * fn_stuck * rig.r1 <= m1 + rig.M10:
            return lam, mu, fn_stuck, mu * fn_stuck, True
    fn = max((rig.Mg + m1 + rig.M10 + rig.d1 * max(w1, 0.0)) / den, 0.0)
    return lam, mu, fn, mu * fn, False


@jit_inline
def rig_deriv(rig: RigKernel, w1: float, w2: float, m1: float, ft: float,
              stuck: bool) -> tuple[float, float, float]:
    """(ω1', ω2', s') of the rig at wheel speeds ω1, ω2 with brake torque M1.

    ``ft`` and ``stuck`` are the friction force and locked flag of :func:`rig_forces` at this
    state.
    """
    dw1 = 0.0 if stuck else (ft * rig.r1 - rig.d1 * max(w1, 0.0) - (rig.M10 + m1)) / rig.J1
    drive2 = -ft * rig.r2 - rig.d2 * max(w2, 0.0)
    m20 = rig.M20
    if w2 > 0.0:
        dw2 = (drive2 - m20) / rig.J2
    elif abs(drive2) > m20:  # the road wheel at rest: static friction M20 holds it up to M20
        dw2 = (drive2 - math.copysign(m20, drive2)) / rig.J2
    else:
        dw2 = 0.0
    return dw1, dw2, rig.r2 * max(w2, 0.0)


@jit_inline
def rig_car_speed(rig: RigKernel, y: float) -> float:
    """The road-wheel rim speed r2 ω2 [m/s]: the rig's "vehicle" speed."""
    return float(rig.r2 * y)


@jit_inline
def rig_wheel_radius(rig: RigKernel) -> float:
    """The braked (upper) wheel's radius r1 [m]."""
    return rig.r1


@jit_inline
def rig_inv_mass(rig: RigKernel) -> float:
    """r1²/J1 + r2²/J2: both wheels take part in the slip dynamics."""
    return rig.r1 * rig.r1 / rig.J1 + rig.r2 * rig.r2 / rig.J2


@jit_inline
def rig_kinetic_energy(rig: RigKernel, w1: float, w2: float) -> float:
    """Kinetic energy [J] of both wheels."""
    return 0.5 * (rig.J1 * w1 * w1 + rig.J2 * w2 * w2)


@jit_inline
def rig_hold_offset(rig: RigKernel) -> float:
    """The upper wheel's static friction M10 [N m], which holds it besides the brake."""
    return rig.M10


@jit_inline
def rig_sensed_speed(rig: RigKernel, w2_measured: float, w2_true: float) -> float:
    """The rig's "vehicle" speed comes from the road wheel's encoder: r2 times its reading."""
    return float(rig.r2 * w2_measured)


class RigPlantKernel(NamedTuple):
    """The rig as the compiled core takes it (see :class:`~.kernel.PlantKernel`)."""

    params: RigKernel
    actuator: ActuatorKernel
    u_min: float
    u_max: float


register_plant_kernel(RigPlantKernel, PlantFunctions(
    forces=rig_forces, deriv=rig_deriv, car_speed=rig_car_speed,
    wheel_radius=rig_wheel_radius, inv_mass=rig_inv_mass, kinetic_energy=rig_kinetic_energy,
    hold_offset=rig_hold_offset, sensed_vehicle_speed=rig_sensed_speed))

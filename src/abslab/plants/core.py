"""The plants behind one interface, and the compiled functions the closed loop calls.

Every plant has the same state layout ``x = [ω, y, T, s, θ_w, θ_y]``: wheel speed [rad/s];
``y`` = the road wheel's speed [rad/s] on the rig, the vehicle speed [m/s] on the quarter car;
brake torque [N m] (the actuator's state); distance [m]; the angles of the wheel and of y
[rad] (for encoder models).  The closed loop dispatches on the plant kind and the actuator
kind, so any controller, actuator and sensor runs on either plant unchanged.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from abslab._jit import jit, jit_inline
from abslab.errors import ConfigError
from abslab.plants.actuators import (
    Actuator,
    Hydraulic,
    IdealTorque,
    RigDCMotor,
    actuator_deriv,
)
from abslab.plants.inteco import IntecoParams, rig_deriv, rig_forces
from abslab.plants.quarter_car import QuarterCarParams, qc_deriv, qc_forces

PLANT_RIG, PLANT_QUARTER_CAR = 0, 1
IDX_W, IDX_Y, IDX_T, IDX_S, IDX_TW, IDX_TY = range(6)
N_STATES = 6

Array = NDArray[np.float64]


@jit_inline
def plant_forces(pk: int, p: Array, kind: int, cp: Array, w: float, y: float,
                 torque: float) -> tuple[float, float, float, float, bool]:
    """Slip, signed μ, normal force, friction force and wheel-locked flag of either plant."""
    if pk == PLANT_RIG:
        return rig_forces(p, kind, cp, w, y, torque)
    return qc_forces(p, kind, cp, w, y, torque)


@jit_inline
def car_speed(pk: int, p: Array, y: float) -> float:
    """Vehicle speed [m/s]: the road-wheel rim speed r2 ω2 on the rig, v on the quarter car."""
    return float(p[1] * y) if pk == PLANT_RIG else y


@jit_inline
def plant_deriv(pk: int, p: Array, kind: int, cp: Array, ak: int, ap: Array, u: float,
                w: float, y: float, torque: float) -> tuple[float, float, float, float]:
    """(ω', y', T', s') of either plant with its actuator under the held command ``u``."""
    if pk == PLANT_RIG:
        dw, dy, ds = rig_deriv(p, kind, cp, w, y, torque)
    else:
        dw, dy, ds = qc_deriv(p, kind, cp, w, y, torque)
    return dw, dy, actuator_deriv(ak, ap, u, torque), ds


@jit
def plant_advance(pk: int, p: Array, kind: int, cp: Array, ak: int, ap: Array, x: Array,
                  u: float, ts: float, substeps: int) -> tuple[float, float, float, float]:
    """Advance ``x`` in place over one sample ``ts`` with ``u`` held (zero-order hold).

    ``substeps`` classical RK4 steps; wheel speed, y and torque are clipped at zero after
    each.  Returns slip, μ, normal and friction force at the initial state.
    """
    h = ts / substeps
    w, y, tq, s, tw, ty = x[IDX_W], x[IDX_Y], x[IDX_T], x[IDX_S], x[IDX_TW], x[IDX_TY]
    lam0, mu0, fn0, ft0, _ = plant_forces(pk, p, kind, cp, w, y, tq)
    for _ in range(substeps):
        a1, a2, a3, a4 = plant_deriv(pk, p, kind, cp, ak, ap, u, w, y, tq)
        b1, b2, b3, b4 = plant_deriv(pk, p, kind, cp, ak, ap, u, w + 0.5 * h * a1,
                                     y + 0.5 * h * a2, tq + 0.5 * h * a3)
        c1, c2, c3, c4 = plant_deriv(pk, p, kind, cp, ak, ap, u, w + 0.5 * h * b1,
                                     y + 0.5 * h * b2, tq + 0.5 * h * b3)
        e1, e2, e3, e4 = plant_deriv(pk, p, kind, cp, ak, ap, u, w + h * c1, y + h * c2,
                                     tq + h * c3)
        # the angles integrate the speeds with the same RK4 weights
        tw += (h / 6.0) * (w + 2.0 * (w + 0.5 * h * a1) + 2.0 * (w + 0.5 * h * b1)
                           + (w + h * c1))
        ty += (h / 6.0) * (y + 2.0 * (y + 0.5 * h * a2) + 2.0 * (y + 0.5 * h * b2)
                           + (y + h * c2))
        w = max(w + (h / 6.0) * (a1 + 2.0 * b1 + 2.0 * c1 + e1), 0.0)
        y = max(y + (h / 6.0) * (a2 + 2.0 * b2 + 2.0 * c2 + e2), 0.0)
        tq = max(tq + (h / 6.0) * (a3 + 2.0 * b3 + 2.0 * c3 + e3), 0.0)
        s = s + (h / 6.0) * (a4 + 2.0 * b4 + 2.0 * c4 + e4)
    x[IDX_W], x[IDX_Y], x[IDX_T], x[IDX_S], x[IDX_TW], x[IDX_TY] = w, y, tq, s, tw, ty
    return lam0, mu0, fn0, ft0


ActuatorName = Literal["torque", "pwm", "hydraulic"]


class Plant:
    """Base of the plant objects: parameters, actuator and the compiled functions above."""

    kind: int
    name: str
    y_name: str
    p: Array
    actuator: Actuator

    @property
    def r_wheel(self) -> float:
        """Radius of the braked wheel [m]."""
        return float(self.p[0])

    @property
    def command_range(self) -> tuple[float, float]:
        """Admissible command range of the actuator."""
        return self.actuator.command_range

    def y_of_speed(self, speed: float) -> float:
        """The state y for vehicle speed ``speed`` [m/s]."""
        raise NotImplementedError

    def initial_state(self, speed: float, slip: float = 0.0) -> Array:
        """State with vehicle speed ``speed`` [m/s] and braking slip ``slip``."""
        return np.array([speed * (1.0 - slip) / self.r_wheel, self.y_of_speed(speed), 0.0, 0.0,
                         0.0, 0.0])

    def speeds(self, x: Array) -> tuple[float, float]:
        """Vehicle speed and wheel rim speed [m/s]."""
        return float(car_speed(self.kind, self.p, float(x[IDX_Y]))), self.r_wheel * float(x[0])

    def forces(self, x: Array, kind: int, cp: Array) -> tuple[float, float, float, float]:
        """Slip, signed μ, normal force [N] and friction force [N] at state ``x``."""
        lam, mu, fn, ft, _ = plant_forces(self.kind, self.p, kind, cp, float(x[0]),
                                          float(x[1]), float(x[2]))
        return float(lam), float(mu), float(fn), float(ft)

    def rhs(self, x: Array, u: float, kind: int, cp: Array, dx: Array) -> None:
        """Write (ω', y', T', s', θ_w', θ_y') at ``x`` into ``dx``."""
        d = plant_deriv(self.kind, self.p, kind, cp, self.actuator.kind, self.actuator.params,
                        float(u), float(x[0]), float(x[1]), float(x[2]))
        dx[:4] = d
        dx[4], dx[5] = x[0], x[1]

    def advance(self, x: Array, u: float, kind: int, cp: Array, ts: float,
                substeps: int) -> tuple[float, float, float, float]:
        """Advance over one sample with ``u`` held (see :func:`plant_advance`)."""
        return plant_advance(self.kind, self.p, kind, cp, self.actuator.kind,
                             self.actuator.params, x, float(u), float(ts), int(substeps))

    params: BaseModel

    def describe(self) -> dict[str, object]:
        """Plain-data description for manifests."""
        return {"kind": self.name, "actuator": self.actuator.describe(),
                "params": self.params.model_dump()}


def _make_actuator(actuator: ActuatorName | Actuator, torque_limit: float | None,
                   dc: RigDCMotor | None, hyd_default: Hydraulic) -> Actuator:
    if torque_limit is not None and not torque_limit > 0:
        raise ConfigError(f"plant.torque_limit = {torque_limit}: must be > 0 or omitted")
    if isinstance(actuator, Actuator):
        return actuator
    if actuator == "torque":
        return IdealTorque(torque_limit)
    if actuator == "pwm":
        if dc is None:
            raise ConfigError("plant.actuator = 'pwm': only the rig has the PWM DC-motor brake")
        return dc
    if actuator == "hydraulic":
        return hyd_default if torque_limit is None else Hydraulic(
            hyd_default.time_constant, hyd_default.rate_limit, torque_limit)
    raise ConfigError(
        f"plant.actuator = {actuator!r}: must be 'torque', 'pwm' (rig only) or 'hydraulic'"
    )


class IntecoRig(Plant):
    """The Inteco two-wheel ABS rig (the paper's equations (1)-(5)).

    Parameters
    ----------
    params
        A name of :data:`abslab.plants.inteco.PARAMETER_SETS` or an :class:`IntecoParams`.
    actuator
        ``"torque"`` (ideal torque input, eq. (1)), ``"pwm"`` (the rig's DC motor, input a
        duty in [0, 1]), ``"hydraulic"`` or an :class:`~abslab.plants.actuators.Actuator`.
    torque_limit
        Torque limit of the ideal or hydraulic actuator [N m]; ``None``: none (ideal) or the
        hydraulic default.
    """

    kind = PLANT_RIG
    name = "inteco"
    y_name = "omega_road"
    params: IntecoParams

    def __init__(self, params: IntecoParams | str = "manual", *,
                 actuator: ActuatorName | Actuator = "torque",
                 torque_limit: float | None = None) -> None:
        self.params = IntecoParams.named(params) if isinstance(params, str) else params
        prm = self.params
        dc = RigDCMotor(prm.c31, prm.b1, prm.b2, prm.u0)
        self.actuator = _make_actuator(actuator, torque_limit, dc, Hydraulic(0.01, 2000.0, 300.0))
        self.p = prm.as_array()

    def y_of_speed(self, speed: float) -> float:  # noqa: D102
        return speed / self.params.r2


class QuarterCar(Plant):
    """The quarter-car braking model (see :mod:`abslab.plants.quarter_car`).

    Parameters
    ----------
    params
        ``"passenger-car"`` or a :class:`QuarterCarParams`.
    actuator
        ``"hydraulic"`` (default), ``"torque"`` or an actuator object.
    torque_limit
        Torque limit [N m] of the actuator (default: the hydraulic brake's 3,000 N m).
    """

    kind = PLANT_QUARTER_CAR
    name = "quarter_car"
    y_name = "v"
    params: QuarterCarParams

    def __init__(self, params: QuarterCarParams | str = "passenger-car", *,
                 actuator: ActuatorName | Actuator = "hydraulic",
                 torque_limit: float | None = None) -> None:
        self.params = QuarterCarParams.named(params) if isinstance(params, str) else params
        self.actuator = _make_actuator(actuator, torque_limit, None, Hydraulic())
        self.p = self.params.as_array()

    def y_of_speed(self, speed: float) -> float:  # noqa: D102
        return speed


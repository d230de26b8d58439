"""Reference controllers: relay, constant, bang-bang and sliding mode.

The rig maker's relay on slip, a constant command, MathWorks' bang-bang slip controller and a
Kachroo-Tomizuka sliding-mode slip controller.
"""

from __future__ import annotations

import numpy as np

from abslab._jit import jit, jit_inline
from abslab.controllers.base import (
    KIND_BANG_BANG,
    KIND_CONSTANT,
    KIND_RELAY,
    KIND_SMC,
    Controller,
    ControllerSpec,
    Measurement,
    _empty_spec,
)
from abslab.errors import check_range


@jit_inline
def relay_step(switch_slip: float, on: float, off: float, slip: float) -> float:
    """The relay law: ``on`` below the switch point, ``off`` at or above it."""
    return on if slip < switch_slip else off


class Relay(Controller):
    """The rig maker's demo controller: brake fully on below ``switch_slip``, off above it.

    Parameters
    ----------
    switch_slip
        Switch point in (0, 1).
    on
        Command while the slip is below the switch point; ``None`` takes the plant's largest
        command (duty 1 on the PWM actuator).
    off
        Command above the switch point.
    """

    name = "relay"

    def __init__(self, switch_slip: float = 0.1, *, on: float | None = None, off: float = 0.0):
        self.switch_slip = check_range("controller.switch_slip", switch_slip, gt=0.0, lt=1.0)
        self.on = on
        self.off = off

    def reset(self, *, Ts: float, command_range: tuple[float, float],  # noqa: D102
              rng: np.random.Generator | None = None) -> None:
        super().reset(Ts=Ts, command_range=command_range, rng=rng)
        self._params = np.array([self.switch_slip, self._finite_on(self.on), self.off])

    def step(self, m: Measurement) -> float:  # noqa: D102
        m.check()
        p = self._params
        return float(relay_step(p[0], p[1], p[2], m.slip))

    def compiled_spec(self) -> ControllerSpec:  # noqa: D102
        return _empty_spec(KIND_RELAY, self._params)

    def describe(self) -> dict[str, object]:  # noqa: D102
        return {"kind": self.name, "switch_slip": self.switch_slip, "on": self.on, "off": self.off}


class Constant(Controller):
    """A constant command (torque in N m, or PWM duty)."""

    name = "constant"

    def __init__(self, value: float):
        self.value = check_range("controller.value", value, ge=0.0)

    def step(self, m: Measurement) -> float:  # noqa: D102
        return self.value

    def compiled_spec(self) -> ControllerSpec:  # noqa: D102
        return _empty_spec(KIND_CONSTANT, np.array([self.value]))

    def describe(self) -> dict[str, object]:  # noqa: D102
        return {"kind": self.name, "value": self.value}


@jit_inline
def bang_bang_step(rate: float, st: np.ndarray, slip: float, slip_ref: float, ts: float,
                   lo: float, hi: float) -> float:
    """Integrate ±rate by the sign of the slip error into the torque command (clipped)."""
    e = slip_ref - slip
    sgn = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
    st[0] = min(max(st[0] + ts * rate * sgn, lo), hi)
    return float(st[0])


class BangBang(Controller):
    """Bang-bang slip control as in MathWorks' ABS example (Simulink "sldemo_absbrake").

    The controller's ±1 output (the sign of the slip error) drives the brake pressure through
    an integrator; here the integrator is inside the controller and gives the torque command,
    ``T_cmd' = rate · sgn(λd − λ)``, clipped to the command range.  The example's hydraulic
    lag is the plant's ``hydraulic`` actuator.

    Parameters
    ----------
    rate
        Torque ramp [N m/s] (or duty per second on the rig's PWM actuator).
    """

    name = "bang_bang"
    signal_names = ("torque_cmd",)

    def __init__(self, rate: float = 20_000.0):
        self.rate = check_range("controller.rate", rate, gt=0.0)

    def reset(self, *, Ts: float, command_range: tuple[float, float],  # noqa: D102
              rng: np.random.Generator | None = None) -> None:
        super().reset(Ts=Ts, command_range=command_range, rng=rng)
        self._params = np.array([self.rate])
        self._st = np.zeros(1)

    def step(self, m: Measurement) -> float:  # noqa: D102
        m.check()
        lo, hi = self.command_range
        return float(bang_bang_step(self.rate, self._st, m.slip, m.slip_ref, self.Ts, lo, hi))

    def signals(self) -> tuple[float, ...]:  # noqa: D102
        return (float(self._st[0]),)

    def compiled_spec(self) -> ControllerSpec:  # noqa: D102
        z = _empty_spec(KIND_BANG_BANG, self._params)
        return z._replace(state=self._st)

    def describe(self) -> dict[str, object]:  # noqa: D102
        return {"kind": self.name, "rate": self.rate}


@jit
def smc_step(cp: np.ndarray, slip: float, slip_ref: float, w: float, v: float, lo: float,
             hi: float, sig: np.ndarray, row: int) -> float:
    """Kachroo-Tomizuka sliding-mode slip control on a nominal quarter-car model.

    With s = λ − λd and the nominal model J ω' = r F − T, m v' = −F, F = μ̂ F̂z, imposing
    ṡ = −k sat(s/φ) gives T = (J v/r) (−k sat(s/φ)) + r F + J (1 − λ) F/(m r).
    """
    jn, rn, mn, fz, mu_hat, k, phi = cp[0], cp[1], cp[2], cp[3], cp[4], cp[5], cp[6]
    s = slip - slip_ref
    sat = min(1.0, max(-1.0, s / phi))
    f = mu_hat * fz
    u = (jn * max(v, 0.0) / rn) * (-k * sat) + rn * f + jn * (1.0 - slip) * f / (mn * rn)
    sig[row, 0] = s
    sig[row, 1] = u
    return float(u)


class SlidingMode(Controller):
    """Sliding-mode slip controller in the manner of Kachroo and Tomizuka (1996).

    The equivalent control comes from a nominal quarter-car model; the switching term
    k sat(s/φ) (a boundary layer against chattering) covers the model error.  The controller
    is told the nominal model, not the plant: on the rig the "vehicle" is the road wheel, with
    equivalent mass J2/r2² (see :func:`abslab.scenarios.build_controller`).

    Parameters
    ----------
    J, r, m, Fz
        Nominal wheel inertia [kg m²], radius [m], mass [kg] and normal load [N].
    mu_hat
        Nominal adhesion coefficient used in the equivalent control.
    k
        Reaching gain [1/s].
    phi
        Boundary-layer width in slip.
    """

    name = "smc"
    signal_names = ("s", "torque_cmd")

    def __init__(self, *, J: float, r: float, m: float, Fz: float, mu_hat: float = 0.5,
                 k: float = 50.0, phi: float = 0.02):
        self.J = check_range("controller.J", J, gt=0.0)
        self.r = check_range("controller.r", r, gt=0.0)
        self.m = check_range("controller.m", m, gt=0.0)
        self.Fz = check_range("controller.Fz", Fz, gt=0.0)
        self.mu_hat = check_range("controller.mu_hat", mu_hat, ge=0.0, le=2.0)
        self.k = check_range("controller.k", k, gt=0.0)
        self.phi = check_range("controller.phi", phi, gt=0.0, lt=1.0)

    def reset(self, *, Ts: float, command_range: tuple[float, float],  # noqa: D102
              rng: np.random.Generator | None = None) -> None:
        super().reset(Ts=Ts, command_range=command_range, rng=rng)
        self._params = np.array([self.J, self.r, self.m, self.Fz, self.mu_hat, self.k, self.phi])
        self._sig = np.zeros((1, 2))

    def step(self, m: Measurement) -> float:  # noqa: D102
        m.check()
        lo, hi = self.command_range
        return float(smc_step(self._params, m.slip, m.slip_ref, m.wheel_speed,
                              m.vehicle_speed, lo, hi, self._sig, 0))

    def signals(self) -> tuple[float, ...]:  # noqa: D102
        return tuple(self._sig[0].tolist())

    def compiled_spec(self) -> ControllerSpec:  # noqa: D102
        return _empty_spec(KIND_SMC, self._params)

    def describe(self) -> dict[str, object]:  # noqa: D102
        return {"kind": self.name, "J": self.J, "r": self.r, "m": self.m, "Fz": self.Fz,
                "mu_hat": self.mu_hat, "k": self.k, "phi": self.phi}

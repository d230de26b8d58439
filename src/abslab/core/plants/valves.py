"""The valve modulator: a production ABS brake, per wheel an inlet and an outlet solenoid valve.

What a car's hydraulic modulator is (Bosch Automotive Handbook, brake-control chapters;
docs/production.md), as the actuator ``"valves"``::

    master cylinder ──inlet valve (normally open, with a check valve back)── caliper
    caliper ──outlet valve (normally closed)── low-pressure accumulator ──return pump──▶ master

- **Driver.** The master-cylinder pressure follows the pedal: a ramp of ``pedal_rate`` up to
  ``p_max`` (a panic stop), held over each sample at its mean over the sample.
- **Valves.** Three states per sample: build (inlet open), hold (both closed), dump (outlet
  open).  The flow through an open valve is an orifice's, Q = k √Δp (turbulent), linear
  below ``dp_laminar`` (Q = k Δp / √Δp_lam, the usual regularisation: the square root has
  no finite slope at Δp = 0).  A fractional command is a pulse-width-modulated valve within
  the sample: the flow times the duty.  With the inlet closed, fluid returns to the master
  cylinder through the inlet's check valve whenever the caliper pressure exceeds it.
- **Caliper.** Volume V(p) = v_lin p + v_take (1 − e^(−p/p_take)) [cm³]: pad clearance and
  seal take-up at low pressure, then the stiffer caliper and hose; p' = Q / V'(p).  The brake
  torque is T = k_T p (k_T = 2 μ_pad A_piston r_eff).
- **Accumulator and pump.** Dumped fluid goes to a spring accumulator, p_acc = p_0 +
  k_acc V_acc, of ``acc_capacity``; the return pump empties it at ``pump_flow``.  A full
  accumulator cannot take more: dumping stops until the pump has made room.  Its volume is
  updated once per sample from the caliper volume that left during a dump (exact by the
  conservation of fluid; the accumulator pressure is held within the sample).

Defaults, a front wheel of a mid-size car (choices, not one car's data sheet): a 54 mm piston,
pad μ 0.38 and effective radius 0.13 m give k_T = 22.6 N m/bar (the quarter car's lock torque
on dry asphalt, about 1,400 N m, is 60 bar); about 1 cm³ of caliper volume at 100 bar; valve
coefficients that build and dump at 1,000-3,000 bar/s at mid pressures (about 1,800 bar/s at
50 bar, 180-900 bar/s near 5 bar, where the take-up volume is), the gradients the Bosch
handbook gives for production modulators; a pedal ramp to 130 bar in 0.13 s.

Commands (``command``): ``"valves"``, the command is the valve duty in [−1, 1] (+1 build, 0
hold, −1 dump): what a rule-based ABS commands; ``"torque"``, the command is a brake torque
[N m] and the ECU's valve driver makes valve states of it: the pressure target u / k_T
against the caliper pressure (the model's own, a perfect pressure estimate: an upper bound on
what a continuous controller gets through valves), held within ``deadband``, else built or
dumped with the duty that reaches the target in one sample at the present gradient (at most
a whole sample).  Either way the recorded ``valve`` signal is the valve state (+1, 0, −1),
whose changes are counted as switching.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal, NamedTuple

from pydantic import Field

from abslab.core._jit import jit_inline
from abslab.core.kinds import ActuatorKind
from abslab.core.params import kernel_struct
from abslab.core.plants.actuators import (
    ACTUATORS,
    Actuator,
    ActuatorEntry,
    ActuatorFunctions,
    DriveSlot,
    register_actuator_kernel,
)

_D = DriveSlot
#: The valves' own slots of the drive row: the duty held over the sample, the master-cylinder
#: and accumulator pressures [bar], the accumulator's volume [cm³] and the caliper's volume at
#: the sample's start [cm³] (for the accumulator's bookkeeping).
DUTY, P_MASTER, P_ACC, V_ACC, V_START = (int(_D.OWN0), int(_D.OWN1), int(_D.OWN2),
                                         int(_D.OWN3), int(_D.OWN4))


class ValveKernel(NamedTuple):
    """The valve modulator for the compiled core (fields as in :class:`Valves`)."""

    torque_command: bool
    torque_per_bar: float
    p_max: float
    pedal_rate: float
    k_inlet: float
    k_outlet: float
    dp_laminar: float
    v_linear: float
    v_takeup: float
    p_takeup: float
    acc_pressure: float
    acc_stiffness: float
    acc_capacity: float
    pump_flow: float
    deadband: float


@jit_inline
def orifice(k: float, dp: float, dp_lam: float) -> float:
    """Flow [cm³/s] through an orifice of coefficient ``k`` under ``dp`` [bar] (signed)."""
    a = abs(dp)
    q = k * math.sqrt(a) if a >= dp_lam else k * a / math.sqrt(dp_lam)
    return q if dp >= 0.0 else -q


@jit_inline
def caliper_volume(act: ValveKernel, p: float) -> float:
    """V(p) [cm³] of the caliper at pressure ``p`` [bar]."""
    return act.v_linear * p + act.v_takeup * (1.0 - math.exp(-p / act.p_takeup))


@jit_inline
def caliper_compliance(act: ValveKernel, p: float) -> float:
    """V'(p) [cm³/bar]."""
    return act.v_linear + act.v_takeup / act.p_takeup * math.exp(-p / act.p_takeup)


@jit_inline
def caliper_flow(act: ValveKernel, drive: Any, p: float) -> float:
    """Net flow [cm³/s] into the caliper at pressure ``p`` under the drive row's valves."""
    duty = drive[DUTY]
    pm = drive[P_MASTER]
    q = 0.0
    if pm < p:  # back to the master cylinder (the inlet valve's check valve)
        q += orifice(act.k_inlet, pm - p, act.dp_laminar)
    elif duty > 0.0:
        q += duty * orifice(act.k_inlet, pm - p, act.dp_laminar)
    if duty < 0.0 and drive[V_ACC] < act.acc_capacity and p > drive[P_ACC]:
        q += duty * orifice(act.k_outlet, p - drive[P_ACC], act.dp_laminar)
    return q


@jit_inline
def valves_deriv(act: ValveKernel, drive: Any, torque: float) -> float:
    """dT/dt = k_T Q / V'(p) with p = T / k_T."""
    p = max(torque, 0.0) / act.torque_per_bar
    return float(act.torque_per_bar * caliper_flow(act, drive, p) / caliper_compliance(act, p))


@jit_inline
def valves_hold(act: ValveKernel, drive: Any, t: float, torque: float, ts: float) -> None:
    """The sample at ``t``: the accumulator after the last sample, the pedal, the valve duty."""
    p = max(torque, 0.0) / act.torque_per_bar
    v_now = caliper_volume(act, p)
    if drive[DUTY] < 0.0:  # the last sample dumped: what left the caliper is in the accumulator
        drive[V_ACC] += max(drive[V_START] - v_now, 0.0)
    if t > 0.0:
        drive[V_ACC] = max(drive[V_ACC] - act.pump_flow * ts, 0.0)
    drive[P_ACC] = act.acc_pressure + act.acc_stiffness * drive[V_ACC]
    drive[P_MASTER] = min(act.p_max, act.pedal_rate * (t + 0.5 * ts))
    drive[V_START] = v_now
    u = drive[_D.COMMAND]
    if act.torque_command:
        target = min(max(u / act.torque_per_bar, 0.0), act.p_max)
        gap = target - p
        duty = 0.0
        c = caliper_compliance(act, p)
        if gap > act.deadband and drive[P_MASTER] > p:
            rate = orifice(act.k_inlet, drive[P_MASTER] - p, act.dp_laminar) / c
            duty = min(gap / (rate * ts), 1.0)
        elif gap < -act.deadband and p > drive[P_ACC]:
            rate = orifice(act.k_outlet, p - drive[P_ACC], act.dp_laminar) / c
            duty = -min(-gap / (rate * ts), 1.0)
    else:
        duty = min(max(u, -1.0), 1.0)
    drive[DUTY] = duty
    drive[_D.DISCRETE] = 1.0 if duty > 0.0 else (-1.0 if duty < 0.0 else 0.0)


register_actuator_kernel(ValveKernel, ActuatorFunctions(valves_deriv, direct=False,
                                                        hold=valves_hold))


class Valves(Actuator):
    """The valve modulator (see the module docstring); pressures in bar, volumes in cm³."""

    kind: ClassVar[ActuatorKind] = ActuatorKind.VALVES
    command: Literal["valves", "torque"] = Field(
        "torque", description="what the controller commands: the valve duty in [-1, 1] "
                              "(a rule-based ABS) or a brake torque the valve driver follows")
    torque_per_bar: float = Field(22.6, gt=0, le=1000,
                                  description="brake torque per caliper pressure [N m/bar]")
    p_max: float = Field(130.0, gt=0, le=400,
                         description="master-cylinder pressure of the stop [bar]")
    pedal_rate: float = Field(1000.0, gt=0, le=1e9,
                              description="the driver's pedal ramp [bar/s]")
    k_inlet: float = Field(1.5, gt=0, le=1000,
                           description="inlet valve flow coefficient [cm^3/(s sqrt(bar))]")
    k_outlet: float = Field(2.1, gt=0, le=1000,
                            description="outlet valve flow coefficient [cm^3/(s sqrt(bar))]")
    dp_laminar: float = Field(1.0, gt=0, le=50,
                              description="pressure drop below which the flow is laminar "
                                          "[bar]")
    v_linear: float = Field(0.008, gt=0, le=1,
                            description="caliper volume per pressure, stiff part [cm^3/bar]")
    v_takeup: float = Field(0.2, ge=0, le=10,
                            description="caliper take-up volume at low pressure [cm^3]")
    p_takeup: float = Field(10.0, gt=0, le=200,
                            description="pressure scale of the take-up volume [bar]")
    acc_pressure: float = Field(1.0, ge=0, le=50,
                                description="low-pressure accumulator precharge [bar]")
    acc_stiffness: float = Field(4.0, ge=0, le=1000,
                                 description="accumulator pressure per volume [bar/cm^3]")
    acc_capacity: float = Field(2.5, gt=0, le=100,
                                description="accumulator capacity [cm^3]")
    pump_flow: float = Field(3.0, ge=0, le=1000,
                             description="return pump flow [cm^3/s]")
    deadband: float = Field(1.0, ge=0, le=50,
                            description="torque command: pressure error held [bar]")

    def kernel(self) -> ValveKernel:  # noqa: D102
        return kernel_struct(ValveKernel, self, omit=("command",),
                             torque_command=self.command == "torque")

    @property
    def command_range(self) -> tuple[float, float]:  # noqa: D102
        if self.command == "torque":
            return 0.0, self.torque_per_bar * self.p_max
        return -1.0, 1.0

    @property
    def torque_limit(self) -> float:
        """The torque at the master-cylinder pressure [N m]."""
        return self.torque_per_bar * self.p_max

    def caliper_volume(self, p: float) -> float:
        """V(p) [cm³] at pressure ``p`` [bar]."""
        return float(caliper_volume(self.kernel(), float(p)))


ACTUATORS["valves"] = ActuatorEntry(
    "valves", Valves, ("quarter_car", "vehicle"),
    "the production modulator: inlet and outlet valves, accumulator and return pump")

"""A two-track car: four braked wheels, tyres, a steering system, load transfer or suspension.

Body frame x forward, y left, yaw rate r counter-clockwise; wheels fl, fr, rl, rr at
(a, ±t_f/2) and (−b, ±t_r/2) from the centre of gravity; the front wheels steered by δ, the
driver's (held, or following a path), or the steering system's (:func:`steer_rate`).
Planar motion of the body (its bounce, pitch and roll, with the suspension, are
:func:`suspension_deriv`'s)::

    m (vx' − r vy) = Σ Fx_i − (½ ρ Cd A |v| + C_rr m g / |v|) vx     (while |v| > 0)
    m (vy' + r vx) = Σ Fy_i − (½ ρ Cd A |v| + C_rr m g / |v|) vy
    I_z r'         = Σ (x_i Fy_i − y_i Fx_i)
    J ω_i'         = −R Fx_w,i − T_i
    X' = vx cos ψ − vy sin ψ,  Y' = vx sin ψ + vy cos ψ,  ψ' = r

**Tyre forces: combined slip by similarity** (Burckhardt, *Fahrwerktechnik:
Radschlupf-Regelsysteme*, 1993; Kiencke and Nielsen, *Automotive Control Systems*, 2005, the
tyre chapter).  In the wheel frame the hub moves at (u, w); the contact patch slides at
v_s = (u − Rω, w).  With the lateral part weighted by κ' = κ + (1 − κ) λ, where κ is the axle's
ratio of cornering to braking stiffness (``kappa_f``, ``kappa_r``) and λ the longitudinal slip
(κ' = κ rolling, 1 locked), v_κ = (u − Rω, κ' w), the resultant slip is
s = |v_κ| / max(|v|, Rω) (for κ = 1 and braking exactly Burckhardt's √(s_L² + s_S²) with
s_L = (u − Rω)/|v| and s_S = sin α), the road's curve gives μ(s), and the force is
F_w = −μ(s) Fz v_κ / |v_κ|.  Straight ahead (w = 0) it is the quarter car's μ(λ) Fz exactly, so
the road's surfaces scale it as they do every plant; a locked wheel slides with μ(1) against
its velocity and has no cornering force to spare; the force never exceeds μ* Fz. At small slip
angles an axle's cornering stiffness is κ μ'(0) Fz.  The default κ = 0.983 on both axles is the
CommonRoad tyre's own ratio (its p_Ky1 / p_Kx1 = 21.92 / 22.303): with one κ front and rear,
cornering stiffness is proportional to load and the car neutral-steer, as the CommonRoad
multi-body model with that tyre nearly is (its steady yaw rate at δ = 0.03 rad and 20 m/s is
1 % above the kinematic v δ / L).  A softer front (κ_f < κ_r) makes it understeer.

**Normal loads: quasi-static load transfer with a first-order lag** (``tau_load``, for the
pitch and roll of the body, and to break the algebraic loop forces → accelerations → loads):
the lagged accelerations a_x, a_y give::

    Fz_front = m (g b − a_x h)/L,  Fz_rear = m (g a + a_x h)/L,  L = a + b
    each axle's left/right share: ½ Fz_axle ∓ m_axle a_y h / t_axle  (m_axle by the static split)

with a_x = vx' − r vy, a_y = vy' + r vx.  In a steady deceleration the front axle carries
m a h / L more than at rest (a test checks it).

The set ``"bmw-320i"`` is the BMW 320i of the CommonRoad vehicle models ("vehicle 2", Althoff
and Würsching, 2020; ``commonroad-vehicle-models``, BSD licence): mass, CG position and
height, tracks, yaw inertia, wheel radius and inertia, with the tyre above and the road wheels
held (the car as validated against CommonRoad's model).  Drag area and rolling resistance are
not in that set: 0.68 m² and 0.010, as the quarter car's.  The default car, ``"sedan"``
(:data:`SEDAN`), is that body on Magic Formula tyres (:mod:`abslab.core.tyre`,
:func:`mf_wheel`, with relaxation) with a steering system and a suspension.

State layout (:data:`VehicleSlot`): the one-wheel layout's first six slots (ω_fl, vx, T_fl,
s, θ_fl, the angle of vx), then ω, T, θ of fr, rl, rr, then vy, r, X, Y, ψ, the road wheels'
angle, path offset and path heading, the two lagged accelerations, the steering wheel's
angle; the suspension's bounce, pitch, roll, their rates and the four hubs' heights and
rates; each tyre's transient longitudinal and lateral slip and their stored work.

The driver (:func:`vehicle_coordinate`: a held steering wheel or pure pursuit of a straight
or circular path, the pedal ramp) and the ECU's axle logic (rear select-low, the yaw-moment
build-up delay on the front axle) act once per sample on the commands; docs/vehicle.md.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal, NamedTuple, cast

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from abslab.core._jit import jit, jit_inline, kernel
from abslab.core.elevation import elevation_at
from abslab.core.friction import CurveKernel, mu_of
from abslab.core.kinds import slots
from abslab.core.params import ParamModel, kernel_struct, named_set
from abslab.core.plants.actuators import (
    Actuator,
    ActuatorKernel,
    DriveSlot,
    Hydraulic,
    actuator_deriv,
)
from abslab.core.plants.core import (
    CAR_TORQUE_LIMIT,
    ActuatorName,
    ForceSlot,
    Plant,
    make_actuator,
)
from abslab.core.plants.inteco import slip_and_sign
from abslab.core.plants.kernel import PlantFunctions, WheelChannels, register_plant_kernel
from abslab.core.plants.quarter_car import V_LOW_DAMPING
from abslab.core.plants.registry import PlantEntry, register_plant
from abslab.core.roads import LEFT, RIGHT, RoadKernel, segment_side_curve
from abslab.core.tyre import (
    TYRE_SETS,
    TyreKernel,
    TyreParams,
    mf_cornering_stiffness,
    mf_forces,
    mf_trail,
)
from abslab.errors import ConfigError

G = 9.81
#: The wheels, in channel order.
WHEELS = ("fl", "fr", "rl", "rr")
#: Every state of the vehicle, by name.
#: ``steer`` (the front wheels' angle), ``path_offset`` and ``path_heading`` (the car's lateral
#: offset from the driver's path and its heading relative to the path's) are set by the driver
#: once per sample and held over it (zero derivative); ``ax``, ``ay`` are the lagged
#: accelerations of the load transfer.
VehicleSlot = slots("VehicleSlot", (
    "omega_fl", "vx", "torque_fl", "distance", "angle_fl", "angle_vx",
    "omega_fr", "torque_fr", "angle_fr", "omega_rl", "torque_rl", "angle_rl",
    "omega_rr", "torque_rr", "angle_rr", "vy", "yaw_rate", "x", "y", "heading",
    "steer", "path_offset", "path_heading", "ax", "ay", "handwheel",
    "heave", "pitch", "roll", "heave_rate", "pitch_rate", "roll_rate",
    "hub_fl", "hub_fr", "hub_rl", "hub_rr", "hub_rate_fl", "hub_rate_fr", "hub_rate_rl",
    "hub_rate_rr", "slip_fl", "slip_fr", "slip_rl", "slip_rr", "side_fl", "side_fr", "side_rl",
    "side_rr", "tyre_work"))
_V = VehicleSlot
N_STATES = len(VehicleSlot)
#: Scratch rows of the RK4: the stage state, four stage derivatives, the start state; and one
#: row of per-wheel scratch for the suspension (each wheel's Fx, Fz, body force).
_STAGE, _K1, _START, _WHEELS = 0, 1, 5, 6
#: Each wheel's hub height and its rate in the state (the suspension's unsprung masses).
HUB_SLOTS = (_V.HUB_FL, _V.HUB_FR, _V.HUB_RL, _V.HUB_RR)
HUB_RATE_SLOTS = (_V.HUB_RATE_FL, _V.HUB_RATE_FR, _V.HUB_RATE_RL, _V.HUB_RATE_RR)
_FIRST_SUSPENSION_SLOT = int(_V.HEAVE)
#: Each tyre's transient longitudinal slip (braking positive) and lateral slip (tan α) in the
#: state: their contact patch's deflections over the relaxation lengths.
SLIP_SLOTS = (_V.SLIP_FL, _V.SLIP_FR, _V.SLIP_RL, _V.SLIP_RR)
SIDE_SLOTS = (_V.SIDE_FL, _V.SIDE_FR, _V.SIDE_RL, _V.SIDE_RR)
#: Cornering over braking slip stiffness of the CommonRoad tyre (parameters_tire.yaml:
#: p_Ky1 / p_Kx1 = 21.92 / 22.303), the default of both axles.
KAPPA_COMMONROAD = 21.92 / 22.303
#: A rear wheel's brake torque over a front one's at the same pressure: CommonRoad vehicle 2's
#: brake split T_sb = 0.66 to the front axle, (1 − 0.66) / 0.66.
REAR_BRAKE_GAIN = (1.0 - 0.66) / 0.66
#: How far above its allowance [N m] a front wheel's brake torque may be under the yaw-moment
#: build-up delay before its valves dump (below it they hold): the band keeps the valves from
#: switching every sample at the allowance.
YAW_DELAY_BAND = 50.0
#: The largest front-wheel steering angle [rad] (``steer``'s bound; it bounds ``path_radius``).
STEER_MAX = 0.6
#: The production hardware's tyre relaxation on the car (``hardware = "production"``): the
#: quarter car's longitudinal 0.15 m, and the lateral length of the MF 6.1 example tyre at its
#: nominal load, σ_α = p_Ty1 sin(2 atan(1 / p_Ty2)) R0 = 1.8 sin(2 atan(1/1.8)) 0.3135 m.
PRODUCTION_RELAXATION_X, PRODUCTION_RELAXATION_Y = 0.15, 0.48
#: The speed below which no slip is formed (the wheel and the car at rest) [m/s].
_V_EPS = 1e-6
#: ``VehicleParams.tyre``: the combined-slip-by-similarity tyre on the road's own curve.
SIMILARITY_TYRE = "similarity"


class VehicleKernel(NamedTuple):
    """The vehicle's parameters as the compiled core takes them (SI), and its RK4 scratch."""

    m: float
    a: float
    b: float
    t_f: float
    t_r: float
    h: float
    I_z: float
    R: float
    J: float
    k_aero: float
    C_rr: float
    kappa_f: float
    kappa_r: float
    tau_load: float
    load_sensitivity: float
    steer: float
    preview: float
    preview_min: float
    steer_rate: float
    path_radius: float
    pedal_time: float
    rear_brake_gain: float
    rear_select_low: bool
    yaw_delay: float
    yaw_delay_offset: float
    yaw_delay_rate: float
    g: float
    tyre_mf: bool
    tyre: TyreKernel
    steering_ratio: float
    steering_compliance: float
    steering_damping: float
    caster_trail: float
    scrub_radius: float
    ackermann: float
    hold_torque: bool
    steering_torque: float
    roll_share_front: float
    tyre_mirrored: bool
    suspension: bool
    m_uf: float
    m_ur: float
    k_spring_front: float
    k_spring_rear: float
    c_damper_front: float
    c_damper_rear: float
    k_bar_front: float
    k_bar_rear: float
    k_tyre_vertical: float
    I_roll: float
    I_pitch: float
    anti_dive: float
    anti_lift: float
    sigma_x: float
    sigma_y: float
    work: NDArray[np.float64]


class VehicleParams(ParamModel):
    """Two-track vehicle parameters (SI units); defaults: the CommonRoad BMW 320i."""

    error_prefix: ClassVar[str] = "plant.params"
    m: float = Field(1093.3, gt=0, le=50000, description="vehicle mass [kg]")
    a: float = Field(1.156, gt=0, le=10, description="CG to front axle [m]")
    b: float = Field(1.423, gt=0, le=10, description="CG to rear axle [m]")
    t_f: float = Field(1.387, gt=0, le=5, description="front track [m]")
    t_r: float = Field(1.364, gt=0, le=5, description="rear track [m]")
    h: float = Field(0.575, ge=0, le=5, description="CG height [m]")
    I_z: float = Field(1791.6, gt=0, description="yaw inertia [kg m^2]")
    R: float = Field(0.344, gt=0, le=2, description="wheel rolling radius [m]")
    J: float = Field(1.7, gt=0, le=100, description="inertia of each wheel [kg m^2]")
    CdA: float = Field(0.68, ge=0, le=20, description="drag area Cd·A [m^2]")
    rho: float = Field(1.225, gt=0, le=2, description="air density [kg/m^3]")
    C_rr: float = Field(0.010, ge=0, le=0.2, description="rolling-resistance coefficient [-]")
    kappa_f: float = Field(KAPPA_COMMONROAD, gt=0, le=3,
                           description="front tyres: cornering over braking slip stiffness [-]")
    kappa_r: float = Field(KAPPA_COMMONROAD, gt=0, le=3,
                           description="rear tyres: cornering over braking slip stiffness [-]")
    tau_load: float = Field(0.05, gt=0, le=2,
                            description="lag of the load transfer (pitch and roll) [s]")
    load_sensitivity: float = Field(
        0.0, ge=0, le=10, description="the tyres' cornering stiffness degresses with load as "
                                      "Pacejka's sin(2 atan(Fz / (q Fz0))), q this, Fz0 the "
                                      "wheel's static load; 0: proportional to load [-]")
    steer: float = Field(0.0, ge=-STEER_MAX, le=STEER_MAX,
                         description="front-wheel steering angle at the start; held unless "
                                     "the driver follows the path [rad]")
    steering_ratio: float = Field(16.0, gt=0, le=50,
                                  description="steering-wheel over road-wheel angle, for the "
                                              "reported steering corrections [-]")
    driver_preview: float = Field(
        0.0, ge=0, le=5, description="the driver follows the path by pure pursuit with this "
                                     "preview time [s]; 0: the steering wheel is held")
    driver_preview_min: float = Field(5.0, gt=0, le=100,
                                      description="the driver's shortest preview distance [m]")
    driver_steer_rate: float = Field(
        0.6, gt=0, le=10, description="the fastest the driver turns the front wheels [rad/s] "
                                      "(0.6: about 550 deg/s at the steering wheel)")
    path_radius: float = Field(
        0.0, ge=-10000, le=10000,
        description="radius of the driver's path, a constant-radius bend (positive: to the "
                    "left) from the start, straight ahead at first [m]; 0: a straight line")
    pedal_time: float = Field(
        0.0, ge=0, le=5, description="the driver's pedal ramp: a torque command is capped at "
                                     "the limit times t / pedal_time [s]; 0: no ramp (a valve "
                                     "command has the modulator's own pedal)")
    rear_brake_gain: float = Field(
        REAR_BRAKE_GAIN, gt=0, le=2,
        description="a rear caliper's brake torque per unit of a front one's (per bar; the "
                    "hydraulic brake's command and limits scale with it) [-]")
    rear_select_low: bool = Field(
        True, description="axle logic: both rear wheels get the lower (more releasing) of "
                          "their two commands")
    yaw_delay: float = Field(
        1.0, ge=0, le=10, description="axle logic: for this long from the start a front "
                                      "wheel's brake torque may exceed the other front "
                                      "wheel's only by the growing allowance below [s]; 0: "
                                      "off (individual control)")
    yaw_delay_offset: float = Field(
        150.0, ge=0, le=10000, description="yaw-moment build-up delay: the allowance at the "
                                           "start [N m]")
    yaw_delay_rate: float = Field(
        1500.0, gt=0, le=1e6, description="yaw-moment build-up delay: the allowance's growth "
                                          "[N m/s]")
    tyre: str = Field(
        SIMILARITY_TYRE,
        description="the tyres: 'similarity' (combined slip by similarity on the road's own "
                    "curve) or a Magic Formula set of abslab.core.tyre.TYRE_SETS, scaled to "
                    "the road's peak μ")
    steering_compliance: float = Field(
        0.0, ge=0, le=1e-2,
        description="the steering's compliance at the road wheels, steering wheel to rack "
                    "[rad/(N m)]; 0: the road wheels are held rigidly at the driver's angle")
    steering_damping: float = Field(
        300.0, gt=0, le=1e5, description="the steering's damping at the road wheels "
                                         "[N m s/rad] (with a compliance)")
    caster_trail: float = Field(0.02, ge=-0.2, le=0.2,
                                description="the kingpin's caster trail [m] (with a compliance)")
    scrub_radius: float = Field(
        0.0, ge=-0.2, le=0.2, description="the kingpin's scrub radius [m], positive with the "
                                          "contact patch outboard of the kingpin axis's ground "
                                          "point (with a compliance)")
    ackermann: float = Field(
        0.0, ge=0, le=1.5, description="the share of Ackermann geometry in the front wheels' "
                                       "angles (0: both at the rack's angle; 1: full Ackermann)")
    steering_hold: Literal["angle", "torque"] = Field(
        "angle", description="with a compliance and no path to follow: the driver holds the "
                             "steering wheel's angle, or holds it with steering_torque, hands "
                             "loosely on")
    steering_torque: float = Field(
        0.0, ge=-100, le=100, description="the torque-holding driver's torque at the steering "
                                          "wheel [N m] (positive to the left)")
    tyre_mirrored: bool = Field(
        True, description="the right wheels' Magic Formula tyres mounted mirrored, as on a "
                          "car (their conicity and ply-steer cancel the left ones'); false: "
                          "the same tyre on every wheel, as CommonRoad's model has it")
    suspension: bool = Field(
        False, description="suspension states (bounce, pitch, roll, four hubs): the wheel "
                           "loads from the tyres' deflections; false: the quasi-static load "
                           "transfer with its lag")
    unsprung_mass_front: float = Field(63.79, gt=0, le=500,
                                       description="each front corner's unsprung mass [kg]")
    unsprung_mass_rear: float = Field(63.79, gt=0, le=500,
                                      description="each rear corner's unsprung mass [kg]")
    k_spring_front: float = Field(24453.0, gt=0, le=1e7,
                                  description="each front spring's rate at the wheel [N/m]")
    k_spring_rear: float = Field(19636.0, gt=0, le=1e7,
                                 description="each rear spring's rate at the wheel [N/m]")
    c_damper_front: float = Field(1786.0, ge=0, le=1e6,
                                  description="each front damper's rate at the wheel [N s/m]")
    c_damper_rear: float = Field(1649.0, ge=0, le=1e6,
                                 description="each rear damper's rate at the wheel [N s/m]")
    k_bar_front: float = Field(0.0, ge=0, le=1e7,
                               description="the front anti-roll bar's rate per metre of "
                                           "left-right wheel travel difference [N/m]")
    k_bar_rear: float = Field(0.0, ge=0, le=1e7,
                              description="the rear anti-roll bar's rate [N/m]")
    k_tyre_vertical: float = Field(158294.0, gt=0, le=1e8,
                                   description="each tyre's vertical stiffness [N/m]")
    I_roll: float = Field(207.27, gt=0, le=1e6,
                          description="the sprung body's roll inertia [kg m^2]")
    I_pitch: float = Field(1565.8, gt=0, le=1e7,
                           description="the sprung body's pitch inertia [kg m^2]")
    anti_dive: float = Field(0.0, ge=0, le=1.5,
                             description="front anti-dive: the share of the pitch load "
                                         "transfer of the front brakes' force carried by "
                                         "the linkage, not the springs [-]")
    anti_lift: float = Field(0.0, ge=0, le=1.5,
                             description="rear anti-lift under braking, the same of the rear "
                                         "brakes' force [-]")
    relaxation_length_x: float = Field(
        0.0, ge=0, le=2.0, description="the Magic Formula tyres' longitudinal relaxation "
                                       "length [m]; 0: no lag (production hardware: 0.15)")
    relaxation_length_y: float = Field(
        0.0, ge=0, le=2.0, description="their lateral relaxation length [m]; 0: no lag "
                                       "(production hardware: 0.48)")
    roll_share_front: float = Field(
        0.0, ge=0, le=1, description="the front axle's share of the lateral load transfer "
                                     "(its share of the roll stiffness); 0: the static weight "
                                     "split b / (a + b)")

    @model_validator(mode="after")
    def _known_tyre(self) -> VehicleParams:
        """A tyre abslab has: 'similarity' or a Magic Formula set."""
        if self.tyre != SIMILARITY_TYRE and self.tyre not in TYRE_SETS:
            raise ValueError(f"tyre = {self.tyre!r}: unknown tyre; known: "
                             f"{', '.join((SIMILARITY_TYRE, *TYRE_SETS))}")
        if self.m <= 2.0 * (self.unsprung_mass_front + self.unsprung_mass_rear):
            raise ValueError(f"unsprung_mass_front = {self.unsprung_mass_front:g}, "
                             f"unsprung_mass_rear = {self.unsprung_mass_rear:g}: the four "
                             f"must weigh less than the car (m = {self.m:g} kg)")
        relaxing = self.relaxation_length_x > 0.0 or self.relaxation_length_y > 0.0
        if relaxing and self.tyre == SIMILARITY_TYRE:
            raise ValueError("relaxation_length_x, relaxation_length_y: tyre relaxation "
                             "needs a Magic Formula tyre (tyre = 'similarity' has none)")
        if self.steering_hold == "torque" and self.steering_compliance == 0.0:
            raise ValueError("steering_hold = 'torque' needs a steering_compliance > 0 (a rigid "
                             "steering has no torque to hold)")
        return self

    @model_validator(mode="after")
    def _bend_the_car_can_take(self) -> VehicleParams:
        """A bend no tighter than the car can steer round (issue 33: 0.5 m was accepted).

        The kinematic steering angle of a bend of radius R is (a + b) / R; the steering is
        bounded by :data:`STEER_MAX` (``steer``'s own bound), so |R| ≥ (a + b) / STEER_MAX
        (4.3 m for the BMW 320i; a production car's turning circle is about 5 m in radius).
        """
        r_min = (self.a + self.b) / STEER_MAX
        if self.path_radius != 0.0 and abs(self.path_radius) < r_min:
            raise ValueError(
                f"path_radius = {self.path_radius:g}: a bend must have |path_radius| >= "
                f"{r_min:.2f} m (the wheelbase a + b = {self.a + self.b:.3f} m over the "
                f"largest steering angle {STEER_MAX:g} rad), or be 0 for a straight line")
        return self

    def kernel(self) -> VehicleKernel:
        """The parameters for the compiled core (with a fresh RK4 scratch)."""
        return kernel_struct(
            VehicleKernel, self,
            omit=("CdA", "rho", "driver_preview", "driver_preview_min", "driver_steer_rate",
                  "steering_hold", "unsprung_mass_front", "unsprung_mass_rear",
                  "relaxation_length_x", "relaxation_length_y"),
            k_aero=0.5 * self.rho * self.CdA, preview=self.driver_preview,
            preview_min=self.driver_preview_min, steer_rate=self.driver_steer_rate, g=G,
            tyre_mf=self.tyre != SIMILARITY_TYRE,
            tyre=TyreParams.named(self.tyre if self.tyre in TYRE_SETS else "commonroad").kernel(),
            hold_torque=self.steering_hold == "torque", m_uf=self.unsprung_mass_front,
            m_ur=self.unsprung_mass_rear, sigma_x=self.relaxation_length_x,
            sigma_y=self.relaxation_length_y, work=np.zeros((7, N_STATES)))

    @classmethod
    def named(cls, name: str, **overrides: float) -> VehicleParams:
        """A named parameter set (``"bmw-320i"``) with optional overrides."""
        return named_set(VEHICLE_SETS, name, overrides, "vehicle")


#: The production car (``"sedan"``): the CommonRoad BMW 320i's body (mass, inertia, geometry,
#: its multi-body model's suspension) on the 205/60 R15 tyre of the MF 6.1 example set (that
#: car's own tyre size; loaded radius 0.30 m), with what a production chassis adds and the
#: CommonRoad set lacks, each abslab's choice within the usual range (docs/vehicle.md, "The
#: production car"): a steering system of 1e-4 rad/(N m) compliance at the road wheels, 30 mm
#: caster trail, a negative scrub radius of −10 mm (so that a front brake-force difference
#: steers against the yaw it makes), half Ackermann; anti-roll bars for a front roll share of
#: 0.62 (``roll_share_front`` the same, for the car with its suspension off), 30 % anti-dive
#: and 20 % anti-lift; a fixed 70/30 brake split (the ideal distribution's at 0.65 g).
SEDAN = VehicleParams(
    tyre="mf61-205-60r15", R=0.30, steering_compliance=1e-4, steering_damping=300.0,
    caster_trail=0.03, scrub_radius=-0.010, ackermann=0.5, roll_share_front=0.62,
    rear_brake_gain=0.3 / 0.7, suspension=True, k_bar_front=11000.0, k_bar_rear=3500.0,
    anti_dive=0.3, anti_lift=0.2)

VEHICLE_SETS: dict[str, VehicleParams] = {"bmw-320i": VehicleParams(), "sedan": SEDAN}


@jit_inline
def wheel_position(p: VehicleKernel, c: int) -> tuple[float, float]:
    """(x, y) of wheel ``c`` from the CG [m]."""
    xi = p.a if c < 2 else -p.b
    track = p.t_f if c < 2 else p.t_r
    yi = 0.5 * track if c % 2 == 0 else -0.5 * track
    return xi, yi


@jit_inline
def wheel_loads(p: VehicleKernel, ax: float, ay: float,
                c: int) -> float:
    """Normal load [N] of wheel ``c`` under the (lagged) accelerations ``ax``, ``ay``."""
    L = p.a + p.b
    front = p.roll_share_front if p.roll_share_front > 0.0 else p.b / L
    if c < 2:
        axle = p.m * (p.g * p.b - ax * p.h) / L
        share, track = front, p.t_f
    else:
        axle = p.m * (p.g * p.a + ax * p.h) / L
        share, track = 1.0 - front, p.t_r
    lateral = share * p.m * ay * p.h / track
    fz = 0.5 * axle - lateral if c % 2 == 0 else 0.5 * axle + lateral
    return max(fz, 0.0)


@jit_inline
def load_factor(p: VehicleKernel, fz: float, fz0: float) -> float:
    """The cornering stiffness per unit load at ``fz`` over that at the static ``fz0``.

    Pacejka's K_y ∝ sin(2 atan(Fz / (p_Ky2 Fz0))) (``load_sensitivity`` = p_Ky2); 1 when it
    is 0 (K_y ∝ Fz, as the CommonRoad tyre's K_y = p_Ky1 Fz).
    """
    q = p.load_sensitivity
    if q <= 0.0 or fz <= 0.0 or fz0 <= 0.0:
        return 1.0
    return (math.sin(2.0 * math.atan(fz / (q * fz0))) / fz) / (
        math.sin(2.0 * math.atan(1.0 / q)) / fz0)


@jit_inline
def tyre_force(p: VehicleKernel, curve: CurveKernel, u: float, w: float, omega: float,
               fz: float, kappa: float) -> tuple[float, float, float, float]:
    """(Fx_w, Fy_w, longitudinal slip, resultant slip) of one wheel in its own frame."""
    rw = p.R * max(omega, 0.0)
    lam, _ = slip_and_sign(u, rw)
    # the weight goes to 1 as the wheel locks: a sliding tyre's force opposes its velocity
    k = kappa + (1.0 - kappa) * lam
    vsx, vsy = u - rw, k * w
    vs = math.sqrt(vsx * vsx + vsy * vsy)
    if vs < _V_EPS:
        return 0.0, 0.0, lam, 0.0
    s = min(vs / max(math.sqrt(u * u + w * w), rw, _V_EPS), 1.0)
    f = mu_of(curve, s) * fz / vs
    return -f * vsx, -f * vsy, lam, s


class WheelRoad(NamedTuple):
    """The road under the car for one RK4 step: each side's curve and λ_μ, and its height."""

    left: CurveKernel
    right: CurveKernel
    lam_left: float
    lam_right: float
    elevation: NDArray[np.float64]
    elevation_dx: float


@jit_inline
def corner_travel(p: VehicleKernel, x: NDArray[np.float64], c: int) -> tuple[float, float]:
    """(d, d') of corner ``c``: the body's corner height over its hub's, from rest [m, m/s]."""
    xi, yi = wheel_position(p, c)
    zc = x[_V.HEAVE] - xi * x[_V.PITCH] + yi * x[_V.ROLL]
    vc = x[_V.HEAVE_RATE] - xi * x[_V.PITCH_RATE] + yi * x[_V.ROLL_RATE]
    return zc - x[HUB_SLOTS[c]], vc - x[HUB_RATE_SLOTS[c]]


@jit_inline
def road_height(p: VehicleKernel, road: WheelRoad, x: NDArray[np.float64], c: int) -> float:
    """The road's height under wheel ``c`` [m] (the front wheels a ahead, the rear b behind)."""
    xi, _ = wheel_position(p, c)
    return elevation_at(road.elevation, road.elevation_dx, x[_V.DISTANCE] + xi)


@jit_inline
def tyre_load(p: VehicleKernel, road: WheelRoad, x: NDArray[np.float64], c: int) -> float:
    """Wheel ``c``'s load [N] from its tyre's deflection (it only pushes)."""
    return max(wheel_loads(p, 0.0, 0.0, c)
               + p.k_tyre_vertical * (road_height(p, road, x, c) - x[HUB_SLOTS[c]]), 0.0)


@jit_inline
def suspension_deriv(p: VehicleKernel, x: NDArray[np.float64], dx: NDArray[np.float64],
                     ax: float, ay: float) -> None:
    """The suspension's derivatives, the wheels' Fx and Fz in ``p.work[_WHEELS]``.

    Heights up from the static equilibrium on a flat road; pitch θ nose down, roll φ with
    the left side up; the corner's height z − x_i θ + y_i φ.  The force on the body at a
    corner (beyond its static share): −k d − c d' of the spring and damper, −k_bar (d − d_o)
    of the axle's anti-roll bar (d_o the other wheel's travel), and the linkage's −e Fx_i
    (anti-dive e = anti_dive h / L on the front, −anti_lift h / L on the rear)::

        m_s z''  = Σ F_i,   I_pitch θ'' = −Σ x_i F_i − m a_x h,   I_roll φ'' = Σ y_i F_i + m a_y h
        m_u z_u'' = (Fz_i − Fz0_i) − F_i

    The whole car's m h loads the body's pitch and roll (the unsprung masses' share of the
    inertial moments goes through the springs, not straight to the tyres), so that in a
    steady manoeuvre the loads are exactly the quasi-static m a h / L transfer.
    """
    wk = p.work[_WHEELS]
    L = p.a + p.b
    fz_sum, m_pitch, m_roll = 0.0, 0.0, 0.0
    for c in range(4):
        front = c < 2
        d, dv = corner_travel(p, x, c)
        d_other, _ = corner_travel(p, x, c ^ 1)
        f = -(p.k_spring_front if front else p.k_spring_rear) * d
        f -= (p.c_damper_front if front else p.c_damper_rear) * dv
        f -= (p.k_bar_front if front else p.k_bar_rear) * (d - d_other)
        e = p.anti_dive * p.h / L if front else -p.anti_lift * p.h / L
        f -= e * wk[c]
        xi, yi = wheel_position(p, c)
        fz_sum += f
        m_pitch -= xi * f
        m_roll += yi * f
        dx[HUB_SLOTS[c]] = x[HUB_RATE_SLOTS[c]]
        dx[HUB_RATE_SLOTS[c]] = ((wk[4 + c] - wheel_loads(p, 0.0, 0.0, c)) - f) / (
            p.m_uf if front else p.m_ur)
    m_s = p.m - 2.0 * (p.m_uf + p.m_ur)
    dx[_V.HEAVE] = x[_V.HEAVE_RATE]
    dx[_V.PITCH] = x[_V.PITCH_RATE]
    dx[_V.ROLL] = x[_V.ROLL_RATE]
    dx[_V.HEAVE_RATE] = fz_sum / m_s
    dx[_V.PITCH_RATE] = (m_pitch - p.m * ax * p.h) / p.I_pitch
    dx[_V.ROLL_RATE] = (m_roll + p.m * ay * p.h) / p.I_roll


@jit_inline
def mf_wheel(p: VehicleKernel, lam_mu: float, u: float, w: float, omega: float,
             fz: float, mirror: bool, z: tuple[float, float]
             ) -> tuple[float, float, float, float, float, float, float]:
    """One wheel on the Magic Formula tyre, from its hub's velocity (u, w) in its own frame.

    Returns (Fx_w, Fy_w, longitudinal slip, the slip angle the tyre sees (its pneumatic
    trail's, :func:`mf_trail`), z_x', z_y', the power stored in the contact patch [W]).
    κ = (Rω − u) / max(|u|, Rω) (the MF's sign: negative braking; bounded to ±1 where the
    MF's own |V_x| in the denominator would blow up at a spinning wheel), α = atan2(w, |u|).
    A ``mirror`` tyre (mounted the other way round) gives Fy(α) = −Fy_MF(−α).

    **Relaxation** (``sigma_x``, ``sigma_y`` > 0): the tyre's slips are the contact patch's
    deflections ``z`` = (z_x, z_y) over the relaxation lengths, the quarter car's transient
    model in both directions (Pacejka, ch. 7; the deflection form of Bernard and Clover, SAE
    950311, well posed at standstill)::

        σ_x z_x' = (u − Rω) − max(|u|, Rω) z_x,    κ' = −z_x
        σ_y z_y' = w − |u| z_y,                      α' = atan z_y

    in steady state κ' = κ and tan α' = tan α, today's forces.  Below :data:`V_LOW_DAMPING`
    each direction gets MF-Tyre's low-speed damping, critical for its mode (the wheel's spin
    on C_x = K_x / σ_x, the wheel's share of the mass on C_y = |K_y| / σ_y), faded in as
    ½(1 + cos(π V / V_low)).
    """
    rw = p.R * max(omega, 0.0)
    lam, _ = slip_and_sign(u, rw)
    denom = max(abs(u), rw)
    relax_x, relax_y = p.sigma_x > 0.0, p.sigma_y > 0.0
    dzx = ((u - rw) - denom * z[0]) / p.sigma_x if relax_x else 0.0
    dzy = (w - abs(u) * z[1]) / p.sigma_y if relax_y else 0.0
    if fz <= 0.0 or (denom < _V_EPS and abs(w) < _V_EPS and not (relax_x or relax_y)):
        return 0.0, 0.0, lam, 0.0, dzx, dzy, 0.0
    if relax_x:
        kappa = -min(max(z[0], -1.0), 1.0)
    else:
        kappa = min(max((rw - u) / denom, -1.0), 1.0) if denom >= _V_EPS else 0.0
    alpha = math.atan(z[1]) if relax_y else math.atan2(w, abs(u))
    if mirror:
        alpha = -alpha
    fx, fy = mf_forces(p.tyre, kappa, alpha, fz, lam_mu)
    if mirror:
        fy = -fy
    power = -fx * p.sigma_x * dzx - fy * p.sigma_y * dzy  # the springs' forces on the patch
    if (relax_x or relax_y) and denom < V_LOW_DAMPING:
        fade = 0.5 * (1.0 + math.cos(math.pi * denom / V_LOW_DAMPING))
        dfz = (fz - p.tyre.fz0) / p.tyre.fz0
        if relax_x:
            kx = fz * (p.tyre.p_kx1 + p.tyre.p_kx2 * dfz) * math.exp(p.tyre.p_kx3 * dfz)
            fx -= fade * 2.0 * math.sqrt(kx / p.sigma_x * p.J) / p.R * p.sigma_x * dzx
        if relax_y:
            ky = abs(mf_cornering_stiffness(p.tyre, fz))
            fy -= fade * 2.0 * math.sqrt(ky / p.sigma_y * fz / p.g) * p.sigma_y * dzy
    return fx, fy, lam, alpha, dzx, dzy, power


@jit_inline
def front_angles(p: VehicleKernel, delta: float) -> tuple[float, float]:
    """The front-left and front-right wheels' angles at the rack's angle ``delta``.

    Ackermann's geometry (cot δ_outer − cot δ_inner = t_f / L, the rack's angle the mean of
    tan) blended in by ``ackermann``: δ_l = atan(L tan δ / (L − ½ t_f tan δ)), δ_r = atan(L tan
    δ / (L + ½ t_f tan δ)); equal to δ to first order, so the steering ratio holds at small
    angles.
    """
    if p.ackermann == 0.0:
        return delta, delta
    wb = p.a + p.b
    tn = math.tan(delta)
    half = 0.5 * p.t_f * tn
    dl = math.atan(wb * tn / (wb - half))
    dr = math.atan(wb * tn / (wb + half))
    return delta + p.ackermann * (dl - delta), delta + p.ackermann * (dr - delta)


@jit  # called from the RK4's two sites, not inlined: 100 s of cold compile fell to 34 s
def vehicle_deriv(plant: VehiclePlantKernel, road: WheelRoad,
                  drive: NDArray[np.float64], x: NDArray[np.float64],
                  dx: NDArray[np.float64], out: NDArray[np.float64], record: bool) -> None:
    """The state derivative ``dx`` at ``x``; each wheel's forces into ``out`` if ``record``.

    ``road``: the road under the left and the right wheels (their curves), each side's
    Magic Formula scale λ_μ (the road's peak μ over the tyre's p_Dx1), and its height.
    """
    p = plant.params
    curve_l, curve_r, lam_l, lam_r = road.left, road.right, road.lam_left, road.lam_right
    wk = p.work[_WHEELS]
    vx, vy, r = x[_V.VX], x[_V.VY], x[_V.YAW_RATE]
    ax_l, ay_l = x[_V.AX], x[_V.AY]
    d_l, d_r = front_angles(p, x[_V.STEER])
    kingpin = 0.0  # the moment of the front tyres' forces about the kingpins [N m]
    tyre_power = 0.0
    fx_sum = 0.0
    fy_sum = 0.0
    mz = 0.0
    for c in range(4):
        i_w, i_t, i_a = wheel_slots(p, c)
        xi, yi = wheel_position(p, c)
        hx, hy = vx - r * yi, vy + r * xi  # the hub's velocity in the body frame
        if c < 2:
            ang = d_l if c == 0 else d_r
            ca, sa = math.cos(ang), math.sin(ang)
        else:
            ca, sa = 1.0, 0.0
        u, w = hx * ca + hy * sa, -hx * sa + hy * ca
        fz = tyre_load(p, road, x, c) if p.suspension else wheel_loads(p, ax_l, ay_l, c)
        omega, torque = x[i_w], x[i_t]
        if p.tyre_mf:
            right = c % 2 == 1
            lam_mu = lam_r if right else lam_l
            fxw, fyw, lam, alpha, dzx, dzy, power = mf_wheel(
                p, lam_mu, u, w, omega, fz, right and p.tyre_mirrored,
                (x[SLIP_SLOTS[c]], x[SIDE_SLOTS[c]]))
            # the pneumatic trail only where a steering system feels it
            steered = c < 2 and p.steering_compliance > 0.0
            trail = mf_trail(p.tyre, alpha, fz, lam_mu) if steered else 0.0
            dx[SLIP_SLOTS[c]] = dzx
            dx[SIDE_SLOTS[c]] = dzy
            tyre_power += power
        else:
            kappa = (p.kappa_f if c < 2 else p.kappa_r) * load_factor(
                p, fz, wheel_loads(p, 0.0, 0.0, c))
            fxw, fyw, lam, _ = tyre_force(p, curve_l if c % 2 == 0 else curve_r, u, w, omega,
                                          fz, kappa)
            trail = 0.0
            dx[SLIP_SLOTS[c]] = 0.0
            dx[SIDE_SLOTS[c]] = 0.0
        if c < 2:  # the force at the contact patch, behind and outboard of the kingpin
            outboard = p.scrub_radius if c == 0 else -p.scrub_radius
            kingpin += -(p.caster_trail + trail) * fyw - outboard * fxw
        wk[c] = fxw
        wk[4 + c] = fz
        fxb, fyb = fxw * ca - fyw * sa, fxw * sa + fyw * ca
        fx_sum += fxb
        fy_sum += fyb
        mz += xi * fyb - yi * fxb
        stuck = omega <= 0.0 and -p.R * fxw <= torque
        dx[i_w] = 0.0 if stuck else (-p.R * fxw - torque) / p.J
        gain = 1.0 if c < 2 else p.rear_brake_gain
        dx[i_t] = gain * actuator_deriv(plant.actuator, drive[c], torque / gain)
        dx[i_a] = omega
        if record:
            out[c, 0] = lam
            out[c, 1] = -fxw / fz if fz > 0.0 else 0.0
            out[c, 2] = fz
            out[c, 3] = -fxw
    # drag and rolling resistance against the body's velocity (a spinning car may slide
    # sideways, or backwards, with vx at or below zero)
    speed = math.sqrt(vx * vx + vy * vy)
    moving = speed > _V_EPS
    roll = p.C_rr * p.m * p.g / speed if moving else 0.0
    ax = (fx_sum - p.k_aero * speed * vx - roll * vx) / p.m if moving else 0.0
    ay = (fy_sum - p.k_aero * speed * vy - roll * vy) / p.m if moving else 0.0
    dx[_V.VX] = ax + r * vy if moving else 0.0
    dx[_V.VY] = ay - r * vx if moving else 0.0
    dx[_V.YAW_RATE] = mz / p.I_z if moving else 0.0
    psi = x[_V.HEADING]
    dx[_V.X] = vx * math.cos(psi) - vy * math.sin(psi)
    dx[_V.Y] = vx * math.sin(psi) + vy * math.cos(psi)
    dx[_V.HEADING] = r
    dx[_V.DISTANCE] = speed if moving else 0.0
    dx[_V.ANGLE_VX] = vx
    dx[_V.AX] = (ax - ax_l) / p.tau_load
    dx[_V.AY] = (ay - ay_l) / p.tau_load
    dx[_V.STEER] = steer_rate(p, x, kingpin)
    dx[_V.PATH_OFFSET] = 0.0
    dx[_V.PATH_HEADING] = 0.0
    dx[_V.HANDWHEEL] = 0.0  # the driver's, held over the sample
    dx[_V.TYRE_WORK] = tyre_power
    if p.suspension:
        suspension_deriv(p, x, dx, ax, ay)
    else:
        for i in range(_FIRST_SUSPENSION_SLOT, _FIRST_SUSPENSION_SLOT + 14):
            dx[i] = 0.0


@jit_inline
def steer_rate(p: VehicleKernel, x: NDArray[np.float64], kingpin: float) -> float:
    """δ' of the rack [rad/s]: the steering system's one state (0 when it is rigid).

    Massless, damped by ``steering_damping`` c at the road wheels: c δ' = M_kp + M_col, with
    the kingpins' moment M_kp and the column's moment at the road wheels M_col = (δ_sw / i −
    δ) / C (the steering wheel δ_sw held by the driver, ratio i, compliance C), or M_col =
    i τ_d for a driver holding the wheel with the torque τ_d.
    """
    if p.steering_compliance <= 0.0:
        return 0.0  # the driver's, held over the sample
    if p.hold_torque:
        column = p.steering_ratio * p.steering_torque
    else:
        column = (x[_V.HANDWHEEL] / p.steering_ratio - x[_V.STEER]) / p.steering_compliance
    return (kingpin + column) / p.steering_damping


@jit_inline
def path_point(p: VehicleKernel, s: float) -> tuple[float, float, float]:
    """(X, Y, heading) of the driver's path at arc length ``s`` from the start."""
    if p.path_radius == 0.0:
        return s, 0.0, 0.0
    rad = p.path_radius
    return rad * math.sin(s / rad), rad * (1.0 - math.cos(s / rad)), s / rad


@jit_inline
def path_arc(p: VehicleKernel, px: float, py: float) -> float:
    """The arc length of the path's point nearest to (``px``, ``py``)."""
    if p.path_radius == 0.0:
        return px
    rad = p.path_radius
    return rad * math.atan2(px / rad, 1.0 - py / rad)


@jit_inline
def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@jit_inline
def vehicle_coordinate(plant: VehiclePlantKernel, t: float, x: NDArray[np.float64],
                       ua: NDArray[np.float64], ts: float) -> None:
    """The driver and the ECU's axle logic at the sample instant ``t`` (held over the sample).

    1. The driver: the car's offset and heading relative to the path; with a preview time,
       pure-pursuit steering towards the path point one preview distance ahead, at most
       ``steer_rate`` fast; the pedal ramp on torque commands.
    2. Rear select-low: both rear wheels get the lower of their commands (a valve duty's
       lower is the more releasing).
    3. Yaw-moment build-up delay, for ``yaw_delay`` from the start: a front wheel's command
       may ask at most the other front wheel's present brake torque plus an allowance that
       grows from ``yaw_delay_offset`` at ``yaw_delay_rate``; under a valve duty command the
       wheel holds at the allowance and dumps when it is more than :data:`YAW_DELAY_BAND`
       above it (when the other wheel's pressure falls, its falls after it).
    """
    p = plant.params
    px, py, psi = x[_V.X], x[_V.Y], x[_V.HEADING]
    s = path_arc(p, px, py)
    sx, sy, sh = path_point(p, s)
    # offset: positive to the left of the path's direction
    x[_V.PATH_OFFSET] = -(px - sx) * math.sin(sh) + (py - sy) * math.cos(sh)
    x[_V.PATH_HEADING] = _wrap(psi - sh)
    if p.preview > 0.0:
        look = max(p.preview * max(x[_V.VX], 0.0), p.preview_min)
        gx, gy, _ = path_point(p, s + look)
        dxg, dyg = gx - px, gy - py
        fwd = dxg * math.cos(psi) + dyg * math.sin(psi)
        left = -dxg * math.sin(psi) + dyg * math.cos(psi)
        target = math.atan(2.0 * (p.a + p.b) * left / max(fwd * fwd + left * left, 1e-9))
        step = p.steer_rate * ts
        if p.steering_compliance > 0.0:  # the driver turns the steering wheel
            now = x[_V.HANDWHEEL] / p.steering_ratio
            x[_V.HANDWHEEL] = p.steering_ratio * min(max(
                now + min(max(target - now, -step), step), -STEER_MAX), STEER_MAX)
        else:
            x[_V.STEER] = min(max(x[_V.STEER] + min(max(target - x[_V.STEER], -step), step),
                                  -STEER_MAX), STEER_MAX)
    if p.steering_compliance <= 0.0:
        x[_V.HANDWHEEL] = p.steering_ratio * x[_V.STEER]
    elif p.hold_torque:  # where the column's twist puts the steering wheel
        x[_V.HANDWHEEL] = p.steering_ratio * (
            x[_V.STEER] + p.steering_compliance * p.steering_ratio * p.steering_torque)
    duty = plant.u_min < 0.0  # a valve duty in [-1, 1], not a torque
    if p.pedal_time > 0.0 and not duty:
        cap = plant.u_max * min(t / p.pedal_time, 1.0)
        for c in range(4):
            ua[c] = min(ua[c], cap)
    if p.rear_select_low:
        low = min(ua[2], ua[3])
        ua[2], ua[3] = low, low
    if t < p.yaw_delay:
        allow = p.yaw_delay_offset + p.yaw_delay_rate * t
        t_fl, t_fr = x[_V.TORQUE_FL], x[_V.TORQUE_FR]
        for c in range(2):
            limit = (t_fr if c == 0 else t_fl) + allow
            if duty:
                own = t_fl if c == 0 else t_fr
                if own > limit + YAW_DELAY_BAND:  # dump down to the allowance
                    ua[c] = -1.0
                elif own >= limit:
                    ua[c] = min(ua[c], 0.0)
            else:
                ua[c] = min(ua[c], limit)


#: Where each wheel's speed, brake torque and angle are in the state.
WHEEL_SLOTS = ((_V.OMEGA_FL, _V.TORQUE_FL, _V.ANGLE_FL), (_V.OMEGA_FR, _V.TORQUE_FR, _V.ANGLE_FR),
               (_V.OMEGA_RL, _V.TORQUE_RL, _V.ANGLE_RL), (_V.OMEGA_RR, _V.TORQUE_RR, _V.ANGLE_RR))


@jit_inline
def wheel_slots(p: VehicleKernel, c: int) -> tuple[int, int, int]:
    """Where wheel ``c``'s speed, brake torque and angle are in the state."""
    return WHEEL_SLOTS[c]


@jit_inline
def vehicle_side(p: VehicleKernel, c: int) -> int:
    """The road side of wheel ``c``: fl and rl on the left, fr and rr on the right."""
    return LEFT if c % 2 == 0 else RIGHT


#: The body's state recorded in a run's signals, besides vx (``v_car``): consecutive slots.
BODY_SIGNALS = ("vy", "yaw_rate", "x", "y", "heading", "steer", "path_offset", "path_heading",
                "handwheel", "pitch", "roll")
_BODY_SLOTS = tuple(int(VehicleSlot[n.upper()]) for n in BODY_SIGNALS)


@jit_inline
def vehicle_body_slot(p: VehicleKernel, j: int) -> int:
    """The state slot of body signal ``j`` of :data:`BODY_SIGNALS`."""
    return _BODY_SLOTS[j]


@jit_inline
def vehicle_brake_gain(p: VehicleKernel, c: int) -> float:
    """The front calipers' 1, the rear ones' ``rear_brake_gain``."""
    return 1.0 if c < 2 else p.rear_brake_gain


@jit_inline
def vehicle_n_wheels(p: VehicleKernel) -> int:
    """Four braked wheels."""
    return 4


@jit_inline
def vehicle_speed(p: VehicleKernel, x: NDArray[np.float64]) -> float:
    """The body's speed over the ground, √(vx² + vy²) [m/s]: the stop check and ``v_car``.

    Straight ahead it is vx; a car that spins stops when it stops sliding, not when it
    has turned sideways to its path.
    """
    return math.sqrt(float(x[_V.VX]) ** 2 + float(x[_V.VY]) ** 2)


@jit_inline
def vehicle_energy(p: VehicleKernel, x: NDArray[np.float64]) -> float:
    """Kinetic energy [J]: translation, yaw and the four wheels; and the tyres' stored work."""
    spin = (x[_V.OMEGA_FL] ** 2 + x[_V.OMEGA_FR] ** 2 + x[_V.OMEGA_RL] ** 2
            + x[_V.OMEGA_RR] ** 2)
    return float(0.5 * p.m * (x[_V.VX] ** 2 + x[_V.VY] ** 2)
                 + 0.5 * p.I_z * x[_V.YAW_RATE] ** 2 + 0.5 * p.J * spin + x[_V.TYRE_WORK])


@jit_inline
def _clip(p: VehicleKernel, x: NDArray[np.float64]) -> None:
    for c in range(4):
        i_w, i_t, _ = wheel_slots(p, c)
        x[i_w] = max(x[i_w], 0.0)
        x[i_t] = max(x[i_t], 0.0)


@jit_inline
def vehicle_advance(plant: VehiclePlantKernel, road: object, seg: int,
                    x: NDArray[np.float64], drive: NDArray[np.float64], ts: float,
                    substeps: int, out: NDArray[np.float64]) -> tuple[bool, bool]:
    """Classical RK4 over the whole state, ``substeps`` steps, clipped after each."""
    p = plant.params
    rk = road
    sides = WheelRoad(segment_side_curve(rk, seg, LEFT),  # type: ignore[arg-type]
                      segment_side_curve(rk, seg, RIGHT),  # type: ignore[arg-type]
                      rk.mu_peak[seg] / p.tyre.p_dx1,  # type: ignore[attr-defined]
                      rk.right_mu_peak[seg] / p.tyre.p_dx1,  # type: ignore[attr-defined]
                      rk.elevation, rk.elevation_dx)  # type: ignore[attr-defined]
    wk = p.work
    h = ts / substeps
    n = x.size
    for sub in range(substeps):
        for i in range(n):
            wk[_START, i] = x[i]
        vehicle_deriv(plant, sides, drive, x, wk[_K1], out, sub == 0)
        for stage in range(1, 4):
            frac = 0.5 if stage < 3 else 1.0
            for i in range(n):
                wk[_STAGE, i] = wk[_START, i] + frac * h * wk[_K1 + stage - 1, i]
            vehicle_deriv(plant, sides, drive, wk[_STAGE], wk[_K1 + stage], out, False)
        for i in range(n):
            x[i] = wk[_START, i] + h / 6.0 * (wk[_K1, i] + 2.0 * wk[_K1 + 1, i]
                                              + 2.0 * wk[_K1 + 2, i] + wk[_K1 + 3, i])
        _clip(p, x)
    return False, False


# The one-wheel functions: what the sensors and model-based controllers read, for the front
# left wheel as a quarter car at its static load.

@jit_inline
def vehicle_forces(p: VehicleKernel, curve: CurveKernel, w: float, v: float,
                   torque: float) -> tuple[float, float, float, float, bool]:
    """The front-left wheel straight ahead at its static load."""
    lam, sig = slip_and_sign(v, p.R * max(w, 0.0))
    mu = sig * mu_of(curve, lam)
    fz = wheel_loads(p, 0.0, 0.0, 0)
    fx = mu * fz
    return lam, mu, fz, fx, w <= 0.0 and p.R * fx <= torque


@jit_inline
def vehicle_wheel_deriv(p: VehicleKernel, w: float, v: float, torque: float, fx: float,
                        stuck: bool) -> tuple[float, float, float]:
    """(ω', v', s') of the front-left wheel on its share of the mass."""
    share = wheel_loads(p, 0.0, 0.0, 0) / p.g
    dv = -fx / share if v > 0.0 else 0.0
    return (0.0 if stuck else (p.R * fx - torque) / p.J), dv, max(v, 0.0)


@jit_inline
def vehicle_car_speed(p: VehicleKernel, v: float) -> float:
    """Vx is the state."""
    return v


@jit_inline
def vehicle_wheel_radius(p: VehicleKernel) -> float:
    """The rolling radius R [m]."""
    return p.R


@jit_inline
def vehicle_inv_mass(p: VehicleKernel) -> float:
    """R²/J + 1/m_wheel, the lightest wheel's share of the mass (the stiffest slip dynamics)."""
    lightest = min(wheel_loads(p, 0.0, 0.0, 0), wheel_loads(p, 0.0, 0.0, 2)) / p.g
    return p.R * p.R / p.J + 1.0 / lightest


@jit_inline
def vehicle_wheel_energy(p: VehicleKernel, w: float, v: float) -> float:
    """Kinetic energy [J] of one wheel and the whole mass at speed v."""
    return 0.5 * (p.J * w * w + p.m * v * v)


@jit_inline
def vehicle_hold(p: VehicleKernel) -> float:
    """Nothing but the brake holds a wheel."""
    return 0.0


@jit_inline
def vehicle_sensed(p: VehicleKernel, v_measured: float, v_true: float) -> float:
    """A ground-speed sensor reads the true vx (noise is added after)."""
    return v_true


class VehiclePlantKernel(NamedTuple):
    """The vehicle as the compiled core takes it (see ``plants.kernel.PlantKernel``)."""

    params: VehicleKernel
    actuator: ActuatorKernel
    u_min: float
    u_max: float


register_plant_kernel(VehiclePlantKernel, PlantFunctions(
    forces=vehicle_forces, deriv=vehicle_wheel_deriv, car_speed=vehicle_car_speed,
    wheel_radius=vehicle_wheel_radius, inv_mass=vehicle_inv_mass,
    kinetic_energy=vehicle_wheel_energy, hold_offset=vehicle_hold,
    sensed_vehicle_speed=vehicle_sensed,
    channels=WheelChannels(n_wheels=vehicle_n_wheels, slots=wheel_slots, speed=vehicle_speed,
                           energy=vehicle_energy, advance=vehicle_advance,
                           side=vehicle_side, body_slot=vehicle_body_slot,
                           coordinate=vehicle_coordinate, brake_gain=vehicle_brake_gain)))


#: How long the car is driven round the bend, at constant speed and unbraked, to reach
#: steady cornering before a run starts on one [s], and the step it is driven with [s].
SETTLE_TIME, SETTLE_TS = 4.0, 5e-4
#: Steady cornering, as the pre-run must reach it (issue 33: on a bend too tight for the
#: speed ``vy`` grew without bound and the run started at 116.5 m/s from 40): over the pre-run's
#: last :data:`SETTLE_CHECK` seconds the lateral speed changes by at most
#: :data:`STEADY_VY_CHANGE` of the speed, the side-slip angle stays within
#: :data:`STEADY_SIDESLIP` and the yaw rate within :data:`STEADY_YAW_ERROR` of v / R.
SETTLE_CHECK = 0.5
STEADY_VY_CHANGE = 0.005
STEADY_SIDESLIP = 0.15
STEADY_YAW_ERROR = 0.05


@kernel
def _settle(plant: VehiclePlantKernel, road: object, x: NDArray[np.float64],
            drive: NDArray[np.float64], out: NDArray[np.float64], ua: NDArray[np.float64],
            ts: float, n: int) -> None:
    """Drive the car ``n`` samples round its path, unbraked, at the start's speed.

    Its speed over the ground is held at the start's ``x[vx]`` (never above it: the run
    starts at the scenario's speed).
    """
    speed = x[_V.VX]
    for _ in range(n):
        for c in range(4):
            ua[c] = 0.0
        vehicle_coordinate(plant, 1e9, x, ua, ts)
        vehicle_advance(plant, road, 0, x, drive, ts, 1, out)
        v = math.sqrt(x[_V.VX] * x[_V.VX] + x[_V.VY] * x[_V.VY])
        if not v > 0.0 or not math.isfinite(v):
            return  # said by the caller's steadiness check
        x[_V.VX] *= speed / v
        x[_V.VY] *= speed / v


class Vehicle(Plant):
    """The two-track car (see :mod:`abslab.core.plants.vehicle`): four wheel channels.

    Parameters
    ----------
    params
        ``"sedan"`` (the production car, the default), ``"bmw-320i"`` (the CommonRoad set,
        for the validation) or a :class:`VehicleParams`.
    actuator
        ``"hydraulic"`` (default), ``"torque"``, ``"valves"`` or an actuator object: one per
        wheel, each with its own state.
    torque_limit
        Torque limit [N m] of each wheel's actuator (default: 3,000 N m).
    """

    adaptive_substeps = False  # fixed RK4 sub-steps over the whole state
    kernel_type = VehiclePlantKernel
    name = "vehicle"
    y_name = "vx"
    wheel_names = WHEELS
    body_signals = BODY_SIGNALS
    params: VehicleParams

    def __init__(self, params: VehicleParams | str = "sedan", *,
                 actuator: ActuatorName | Actuator = "hydraulic",
                 torque_limit: float | None = None) -> None:
        self.params = VehicleParams.named(params) if isinstance(params, str) else params
        self.actuator = make_actuator(actuator, torque_limit, None, Hydraulic(),
                                      CAR_TORQUE_LIMIT)

    @property
    def r_wheel(self) -> float:  # noqa: D102
        return self.params.R

    def y_of_speed(self, speed: float) -> float:  # noqa: D102
        return speed

    def static_load(self, wheel: int) -> float:
        """Normal load [N] of wheel ``wheel`` (0-3: fl, fr, rl, rr) at rest."""
        return float(wheel_loads(self.params.kernel(), 0.0, 0.0, int(wheel)))

    def nominal_model(self, wheel: int = 0) -> dict[str, float]:
        """Wheel ``wheel`` (0-3: fl, fr, rl, rr) as a quarter car: its share of the mass at rest.

        The default, the front left, is what one controller for every wheel is told; the
        scenario's controllers are built wheel by wheel (:meth:`channel_loads` for the
        estimator).
        """
        fz = self.static_load(wheel)
        return {"J": self.params.J, "r": self.params.R, "m": fz / G, "Fz": fz}

    def channel_loads(self) -> list[float]:
        """Each wheel's static load over the front left's (the estimator's ``Fz``)."""
        return [self.static_load(c) / self.static_load(0) for c in range(4)]

    def initial_state(self, speed: float, slip: float = 0.0) -> NDArray[np.float64]:
        """Straight ahead at ``speed`` [m/s], every wheel at braking slip ``slip``."""
        x = np.zeros(N_STATES)
        x[_V.VX] = speed
        x[_V.STEER] = self.params.steer
        x[_V.HANDWHEEL] = self.params.steer * self.params.steering_ratio
        k = self.params.kernel()
        for c in range(4):
            x[wheel_slots(k, c)[0]] = speed * (1.0 - slip) / self.params.R
            x[SLIP_SLOTS[c]] = slip  # a relaxed tyre's transient slip, at its steady value
        return x

    def speed_over_ground(self, x: NDArray[np.float64]) -> float:
        """√(vx² + vy²) [m/s] of state ``x`` (the run's ``v_car``)."""
        return math.sqrt(float(x[_V.VX]) ** 2 + float(x[_V.VY]) ** 2)

    def wheel_state_slots(self, c: int) -> tuple[int, int]:
        """Where wheel ``c``'s speed and brake torque are in the state."""
        i_w, i_t, _ = WHEEL_SLOTS[c]
        return int(i_w), int(i_t)

    def body_state_slots(self) -> dict[str, int]:
        """The recorded body signals' state slots, by name."""
        return {n: int(VehicleSlot[n.upper()]) for n in BODY_SIGNALS}

    def wheel_slips(self, x: NDArray[np.float64]) -> list[float]:
        """Each wheel's longitudinal slip at state ``x`` (the front wheels at ``x``'s steer).

        As the plant forms it: the hub's speed along the wheel against its rim speed.
        """
        p = self.params
        vx, vy, r, steer = (float(x[i]) for i in (_V.VX, _V.VY, _V.YAW_RATE, _V.STEER))
        angles = front_angles(p.kernel(), steer)
        out = []
        for c in range(4):
            xi = p.a if c < 2 else -p.b
            yi = (0.5 if c % 2 == 0 else -0.5) * (p.t_f if c < 2 else p.t_r)
            hx, hy = vx - r * yi, vy + r * xi
            ang = angles[c] if c < 2 else 0.0
            ca, sa = (math.cos(ang), math.sin(ang)) if c < 2 else (1.0, 0.0)
            lam, _ = slip_and_sign(hx * ca + hy * sa, p.R * max(float(x[WHEEL_SLOTS[c][0]]), 0.0))
            out.append(float(lam))
        return out

    def derived_signals(self, signals: dict[str, NDArray[np.float64]]
                        ) -> dict[str, NDArray[np.float64]]:
        """The body's accelerations and the steering-wheel angle, from the recorded signals.

        ``ax`` = v̇x − r vy and ``ay`` = v̇y + r vx [m/s²] (the velocities' derivatives by
        second-order central differences, one-sided at the ends); ``steering_wheel`` [deg]
        is the driver's steering-wheel angle (the road wheels' angle times ``steering_ratio``
        when the steering is rigid).
        """
        t, vx, vy, r = (signals[n] for n in ("t", "vx", "vy", "yaw_rate"))
        if len(t) > 2:
            dvx, dvy = np.gradient(vx, t, edge_order=2), np.gradient(vy, t, edge_order=2)
        else:
            dvx, dvy = np.zeros_like(vx), np.zeros_like(vy)
        return {"ax": dvx - r * vy, "ay": dvy + r * vx,
                "steering_wheel": np.degrees(signals["handwheel"])}

    def settle(self, x: NDArray[np.float64], road: RoadKernel) -> NDArray[np.float64]:
        """On a bend (``path_radius``), steady cornering on the road's first segment.

        The car is driven round the bend unbraked, its speed held, for
        :data:`SETTLE_TIME` by the path-following driver (whatever the run's driver does
        next), then put back at the path's start with that motion; each wheel keeps the slip
        of ``x``.  On a straight path ``x`` is the start.
        """
        prm = self.params
        if prm.suspension and road.elevation.size:  # at rest on the road's heights
            x = x.copy()
            pk = prm.kernel()
            heights = [float(elevation_at(road.elevation, road.elevation_dx,
                                          float(x[_V.DISTANCE]) + wheel_position(pk, c)[0]))
                       for c in range(4)]
            for c in range(4):
                x[HUB_SLOTS[c]] = heights[c]
            x[_V.PITCH] = (heights[2] - heights[0]) / (prm.a + prm.b)
            x[_V.HEAVE] = heights[0] + prm.a * x[_V.PITCH]
        if prm.path_radius == 0.0:
            return x
        x = x.copy()
        speed = float(x[_V.VX])
        k = cast(VehiclePlantKernel, self.kernel)
        driver = k.params._replace(preview=max(prm.driver_preview, 1.0), yaw_delay=0.0,
                                   rear_select_low=False)
        wheels = [wheel_slots(driver, c)[0] for c in range(4)]
        ratio = [x[i] * prm.R / speed if speed > 0 else 1.0 for i in wheels]
        x[_V.YAW_RATE] = speed / prm.path_radius
        x[_V.STEER] = (prm.a + prm.b) / prm.path_radius
        x[_V.HANDWHEEL] = x[_V.STEER] * prm.steering_ratio
        x[_V.AY] = speed * speed / prm.path_radius
        x[wheels] = speed / prm.R
        scratch = (np.zeros((4, len(DriveSlot))), np.zeros((4, len(ForceSlot))), np.zeros(4))
        _settle(k._replace(params=driver), road, x, *scratch, SETTLE_TS,
                round((SETTLE_TIME - SETTLE_CHECK) / SETTLE_TS))
        vy_before = float(x[_V.VY])
        _settle(k._replace(params=driver), road, x, *scratch, SETTLE_TS,
                round(SETTLE_CHECK / SETTLE_TS))
        self._check_steady(x, speed, vy_before, road)
        for slot in (_V.X, _V.Y, _V.HEADING, _V.DISTANCE, _V.ANGLE_VX, _V.PATH_OFFSET,
                     _V.PATH_HEADING, *(wheel_slots(driver, c)[2] for c in range(4))):
            x[slot] = 0.0
        x[wheels] *= np.asarray(ratio)
        return x

    def _check_steady(self, x: NDArray[np.float64], speed: float, vy_before: float,
                      road: RoadKernel) -> None:
        """ConfigError unless the pre-run ended in steady cornering (see :data:`SETTLE_CHECK`)."""
        radius = self.params.path_radius
        vx, vy, r = float(x[_V.VX]), float(x[_V.VY]), float(x[_V.YAW_RATE])
        finite = all(math.isfinite(v) for v in (vx, vy, r))
        sideslip = math.atan2(abs(vy), vx) if finite else math.inf
        yaw_error = abs(r * radius / speed - 1.0) if finite else math.inf
        change = abs(vy - vy_before) / speed if finite else math.inf
        if (sideslip <= STEADY_SIDESLIP and yaw_error <= STEADY_YAW_ERROR
                and change <= STEADY_VY_CHANGE):
            return
        mu = _peak_mu(road)
        limit = (f"; the bend's limit speed is about √(μ g R) = "
                 f"{math.sqrt(mu * G * abs(radius)):.1f} m/s (μ = {mu:.2f}, the road's peak)"
                 if math.isfinite(mu) else "")
        raise ConfigError(
            f"initial.speed = {speed:g}: the car does not reach steady cornering on its bend "
            f"(path_radius = {radius:g} m) in the {SETTLE_TIME:g} s pre-run: side slip "
            f"{sideslip:.3g} rad (at most {STEADY_SIDESLIP:g}), yaw rate {yaw_error:.1%} off "
            f"v/R (at most {STEADY_YAW_ERROR:.0%}), vy changing by {change:.2%} of the speed "
            f"over its last {SETTLE_CHECK:g} s (at most {STEADY_VY_CHANGE:.1%}){limit}; start "
            "slower or on a wider bend")


def _peak_mu(road: RoadKernel) -> float:
    """The lower of the first segment's two sides' peak μ (nan if it cannot be evaluated)."""
    from abslab.core.friction import curve_mu

    lam = np.linspace(0.0, 1.0, 1001)
    try:
        return float(min(np.max(curve_mu(int(kind[0]), params[0], lam))
                         for kind, params in ((road.curve_kind, road.curve_params),
                                              (road.right_kind, road.right_params))))
    except Exception:  # a registered curve the vectorised evaluation does not know
        return math.nan


register_plant(PlantEntry(
    "vehicle", VehicleParams, dict(VEHICLE_SETS), "sedan",
    build=lambda prm, act, lim: Vehicle(prm, actuator=act, torque_limit=lim),
    actuators=("torque", "hydraulic"), default_actuator="hydraulic",
    standard_plant={"kind": "vehicle", "actuator": "hydraulic"}, presets_from="quarter_car",
    n_wheels=4,
    description="a two-track car: four braked wheels, Magic Formula tyres, a steering "
                "system, load transfer"))

"""The closed loop: a sampled controller with zero-order hold, the plant integrated by RK4.

At each sampling instant t_k = k Ts the simulator (1) looks up the road segment in force at
t_k (by time or by travelled distance), (2) stops if the car's rim speed is below ``v_stop``
or t_k has reached ``t_max``, (3) hands the controller a :class:`Measurement`, (4) holds its
command over [t_k, t_k + Ts) and integrates the plant there by ``substeps`` fixed RK4 steps
with the surface of step (1).  Wheel speeds are clipped at 0 after each RK4 step.

Built-in controllers run inside one compiled loop (:func:`run_loop`); any other controller
is stepped from Python by :func:`_python_loop`.  Both call the same compiled functions for
the road, the measurement, the plant and, through the controllers, the control laws, and a
test runs one scenario through both and compares every signal.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from abslab._jit import jit, jit_inline
from abslab.controllers.base import (
    KIND_BANG_BANG,
    KIND_CONSTANT,
    KIND_RELAY,
    KIND_SCHEME,
    Controller,
    ControllerSpec,
    Measurement,
)
from abslab.controllers.scheme import scheme_step
from abslab.controllers.simple import bang_bang_step, relay_step, smc_step
from abslab.errors import ConfigError, check_range
from abslab.friction import N_CURVE_PARAMS
from abslab.plants.core import IDX_T, Plant, car_speed, plant_advance
from abslab.plants.inteco import slip_and_sign
from abslab.result import Result, Status
from abslab.roads import RoadProfile, segment_index
from abslab.sensors import N_SENSOR_STATE, SensorModel, sense

Array = NDArray[np.float64]

#: Recorded plant signals; ``y`` is renamed per plant (``omega_road`` on the rig, ``v`` on the
#: quarter car).  ``*_meas`` are what the controller saw (after sensors).
PLANT_SIGNALS = (
    "t", "omega_wheel", "y", "torque", "distance", "v_car", "v_wheel", "slip", "slip_ref",
    "mu", "Fn", "Ft", "command", "command_applied", "surface", "omega_meas", "v_meas",
    "slip_meas",
)
N_PLANT_SIGNALS = len(PLANT_SIGNALS)

ST_TRUNCATED, ST_TERMINATED, ST_BAD_STATE, ST_BAD_COMMAND, ST_BAD_MEASUREMENT = range(5)


@jit_inline
def sample(pk: int, p: Array, ak: int, ap: Array, rows: Array, k: int, x: Array, ua: float,
           kind: int, cp: Array, ts: float, substeps: int, t: float, ref: float, u: float,
           seg: int) -> None:
    """Write row ``k`` of the plant signals at time ``t``, then advance ``x`` over ``ts``."""
    rows[k, 0], rows[k, 1], rows[k, 2], rows[k, 3], rows[k, 4] = t, x[0], x[1], x[2], x[3]
    rows[k, 5], rows[k, 6] = car_speed(pk, p, x[1]), p[0] * x[0]
    lam, mu, fn, ft = plant_advance(pk, p, kind, cp, ak, ap, x, ua, ts, substeps)
    rows[k, 7], rows[k, 8], rows[k, 9] = lam, ref, mu
    rows[k, 10], rows[k, 11], rows[k, 12], rows[k, 13] = fn, ft, u, ua
    rows[k, 14] = float(seg)


@jit_inline
def measure(pk: int, p: Array, sp: Array, sst: Array, ring: Array, noise: Array, k: int,
            x: Array, ts: float, rows: Array) -> tuple[float, float, float]:
    """The controller's view at sample ``k``: wheel speed, vehicle speed and their slip."""
    w_m, v_m = sense(pk, p, sp, sst, ring, k, x, ts, noise[k, 0], noise[k, 1])
    lam_m, _ = slip_and_sign(v_m, p[0] * w_m)
    rows[k, 15], rows[k, 16], rows[k, 17] = w_m, v_m, lam_m
    return w_m, v_m, lam_m


@jit
def run_loop(
    pk: int, p: Array, ak: int, ap: Array, lo: float, hi: float, x: Array,
    starts: Array, by_distance: bool, kinds: NDArray[np.int64], cps: Array, refs: Array,
    ts: float, substeps: int, n_max: int, v_stop: float,
    sp: Array, sst: Array, ring: Array, noise: Array,
    ckind: int, cpar: Array, cst: Array, counts: NDArray[np.int64], theta: Array,
    lawp: Array, I: int, J: int, wbar: Array, wa: Array, wb: Array, rbuf: Array,
    rows: Array, crow: Array,
) -> tuple[int, int]:
    """The whole run, compiled.  Returns (samples done, status code ``ST_…``).

    ``x`` is advanced in place; ``rows`` (n_max × 18) and ``crow`` (n_max × n_signals) get
    the plant and controller signals of each sample.
    """
    ideal = ak == 0
    status = ST_TRUNCATED
    k = 0
    seg_now = 0
    cp = cps[0]
    while True:
        t = k * ts
        finite = True
        for i in range(x.size):
            if not math.isfinite(x[i]):
                finite = False
        if not finite:
            status = ST_BAD_STATE
            break
        seg = segment_index(starts, by_distance, t, x[3])
        if seg != seg_now:
            seg_now = seg
            cp = cps[seg]
        kind, ref = kinds[seg], refs[seg]
        if car_speed(pk, p, x[1]) < v_stop:
            status = ST_TERMINATED
            break
        if k == n_max:
            break
        w_m, v_m, lam_m = measure(pk, p, sp, sst, ring, noise, k, x, ts, rows)
        if not (math.isfinite(lam_m) and math.isfinite(ref) and math.isfinite(w_m)
                and math.isfinite(v_m)):
            status = ST_BAD_MEASUREMENT
            break
        if ckind == KIND_CONSTANT:
            u = cpar[0]
        elif ckind == KIND_RELAY:
            u = relay_step(cpar[0], cpar[1], cpar[2], lam_m)
        elif ckind == KIND_SCHEME:
            u = scheme_step(cpar, cst, counts, theta, lawp, I, J, lam_m, ref, ts, lo, hi,
                            crow, k, wbar, wa, wb, rbuf)
        elif ckind == KIND_BANG_BANG:
            u = bang_bang_step(cpar[0], cst, lam_m, ref, ts, lo, hi)
            crow[k, 0] = u
        else:
            u = smc_step(cpar, lam_m, ref, w_m, v_m, lo, hi, crow, k)
        if not math.isfinite(u):
            status = ST_BAD_COMMAND
            break
        ua = min(max(u, lo), hi)
        if ideal:
            x[2] = ua
        sample(pk, p, ak, ap, rows, k, x, ua, kind, cp, ts, substeps, t, ref, u, seg)
        k += 1
    return k, status


def _python_loop(plant: Plant, road: RoadProfile, controller: Controller, x: Array,
                 ts: float, substeps: int, n_max: int, v_stop: float, sensor: tuple[Array, ...],
                 rows: Array, crow: Array) -> tuple[int, int, str]:
    starts, by_d, kinds, cps, refs = road_arrays(road)
    sp, sst, ring, noise = sensor
    pk, p, ak, ap = plant.kind, plant.p, plant.actuator.kind, plant.actuator.params
    lo, hi = plant.command_range
    k = 0
    while True:
        t = k * ts
        if not np.all(np.isfinite(x)):
            return k, ST_BAD_STATE, ""
        seg = int(segment_index(starts, by_d, t, float(x[3])))
        if car_speed(pk, p, float(x[1])) < v_stop:
            return k, ST_TERMINATED, ""
        if k == n_max:
            return k, ST_TRUNCATED, ""
        w_m, v_m, lam_m = measure(pk, p, sp, sst, ring, noise, k, x, ts, rows)
        u = float(controller.step(Measurement(t, w_m, v_m, lam_m, float(refs[seg]))))
        if not math.isfinite(u):
            return k, ST_BAD_COMMAND, ""
        ua = min(max(u, lo), hi)
        if plant.actuator.ideal:
            x[IDX_T] = ua
        crow[k] = controller.signals()
        sample(pk, p, ak, ap, rows, k, x, ua, int(kinds[seg]), cps[seg], ts, substeps, t,
               float(refs[seg]), u, seg)
        k += 1


def _sensor_arrays(sensors: SensorModel, n_max: int,
                   rng: np.random.Generator) -> tuple[Array, ...]:
    noise = (rng.standard_normal((n_max + 1, 2)) if sensors.noisy
             else np.zeros((n_max + 1, 2)))
    return (sensors.packed(), np.zeros(N_SENSOR_STATE), np.zeros((sensors.delay + 1, 2)),
            noise)


def simulate(
    plant: Plant,
    road: RoadProfile,
    controller: Controller,
    *,
    sensors: SensorModel | None = None,
    speed: float,
    slip0: float = 0.0,
    Ts: float = 5e-4,
    substeps: int = 4,
    t_max: float = 5.0,
    v_stop: float = 0.5,
    seed: int | None = 0,
    config: dict[str, object] | None = None,
    compiled: bool = True,
) -> Result:
    """Run one closed-loop braking manoeuvre.

    Parameters
    ----------
    plant, road, controller
        The plant, the road profile and the controller (reset here).
    sensors
        What the measurements go through; default ideal (the paper's assumption).
    speed
        Initial car (road-wheel rim) speed [m/s].
    slip0
        Initial slip in [0, 1).
    Ts
        Sampling period of the controller [s].
    substeps
        RK4 steps per sample (≥ 1).
    t_max
        Longest simulated time [s]; the run is *truncated* there.
    v_stop
        The run *terminates* when the car's rim speed falls below this [m/s]; must be below
        ``speed``.
    seed
        Seed of the run's random generator (sensor noise; handed to the controller).
    config
        Plain-data description stored in the result's manifest.
    compiled
        Use the compiled loop when the controller supports it (built-in controllers do);
        ``False`` steps the controller from Python (same results, slower).

    Returns
    -------
    Result
        Every plant signal of :data:`PLANT_SIGNALS` and the controller's internal signals
        (prefixed ``ctrl.``) at each sampling instant.
    """
    check_range("sim.Ts", Ts, gt=0.0)
    check_range("sim.t_max", t_max, gt=0.0)
    check_range("initial.speed", speed, gt=0.0)
    check_range("initial.slip", slip0, ge=0.0, lt=1.0)
    check_range("sim.v_stop", v_stop, gt=0.0)
    if v_stop >= speed:
        raise ConfigError(f"sim.v_stop = {v_stop}: must be below initial.speed = {speed}")
    if int(substeps) != substeps or substeps < 1:
        raise ConfigError(f"sim.substeps = {substeps!r}: must be an integer >= 1")
    substeps = int(substeps)
    rng = np.random.default_rng(seed)
    n_max = math.floor(t_max / Ts + 1e-9)
    sensor = _sensor_arrays(sensors or SensorModel(), n_max, rng)
    controller.reset(Ts=Ts, command_range=plant.command_range, rng=rng)
    x = plant.initial_state(speed, slip0)
    rows = np.empty((n_max, N_PLANT_SIGNALS))
    names = tuple(f"ctrl.{n}" for n in controller.signal_names)
    crow = np.zeros((n_max, len(names)))
    spec = (controller.compiled_spec()
            if compiled and not _step_overridden(controller) else None)
    reason = ""
    if spec is not None:
        k, code = _run_compiled(plant, road, spec, x, Ts, substeps, n_max, v_stop, sensor,
                                rows, crow)
    else:
        k, code, reason = _python_loop(plant, road, controller, x, Ts, substeps, n_max,
                                       v_stop, sensor, rows, crow)
    status, reason = _status(code, reason, k * Ts, x)
    signals = {(plant.y_name if n == "y" else n): rows[:k, i].copy()
               for i, n in enumerate(PLANT_SIGNALS)}
    signals.update({n: crow[:k, i].copy() for i, n in enumerate(names)})
    return Result(
        signals=signals, status=status, t_end=k * Ts, final_state=x.copy(),
        config=config or {}, seed=seed, reason=reason, surface_names=road.names,
    )


def _step_overridden(controller: Controller) -> bool:
    """Whether a subclass redefines ``step`` below the class that gives ``compiled_spec``.

    The compiled loop runs the built-in law, so a subclass that changes ``step`` must be
    stepped from Python, or its change would be silently ignored.
    """
    mro = type(controller).__mro__
    step_owner = next(k for k in mro if "step" in k.__dict__)
    spec_owner = next(k for k in mro if "compiled_spec" in k.__dict__)
    return step_owner is not spec_owner and issubclass(step_owner, spec_owner)


def road_arrays(road: RoadProfile) -> tuple[Array, bool, NDArray[np.int64], Array, Array]:
    """The road as the compiled loop takes it: starts, by-distance flag, kinds, curves, refs."""
    surf = road.surfaces
    return (
        np.asarray(road.starts, dtype=float), road.by == "distance",
        np.array([s.curve.kind for s in surf], dtype=np.int64),
        np.array([s.curve.params for s in surf]).reshape(len(surf), N_CURVE_PARAMS),
        np.asarray(road.references, dtype=float),
    )


def _run_compiled(plant: Plant, road: RoadProfile, spec: ControllerSpec, x: Array,
                  ts: float, substeps: int, n_max: int, v_stop: float,
                  sensor: tuple[Array, ...], rows: Array, crow: Array) -> tuple[int, int]:
    starts, by_d, kinds, cps, refs = road_arrays(road)
    lo, hi = plant.command_range
    sp, sst, ring, noise = sensor
    k, code = run_loop(
        plant.kind, plant.p, plant.actuator.kind, plant.actuator.params, lo, hi, x,
        starts, by_d, kinds, cps, refs, ts, substeps, n_max, v_stop, sp, sst, ring, noise,
        spec.kind, spec.params, spec.state, spec.counts, spec.theta, spec.law,
        spec.I, spec.J, spec.wbar, spec.a, spec.b, spec.rates, rows,
        crow if crow.shape[1] else np.zeros((n_max, 1)),
    )
    return int(k), int(code)


def _status(code: int, reason: str, t: float, x: Array) -> tuple[Status, str]:
    if code == ST_TERMINATED:
        return "terminated", reason
    if code == ST_TRUNCATED:
        return "truncated", reason
    what = {ST_BAD_STATE: f"non-finite plant state {x.tolist()}",
            ST_BAD_COMMAND: "controller returned a non-finite command",
            ST_BAD_MEASUREMENT: "non-finite measurement"}[code]
    return "failed", reason or f"{what} at t = {t:.6g} s"

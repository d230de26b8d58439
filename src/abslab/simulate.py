"""The closed loop: a sampled controller with zero-order hold, the plant integrated by RK4.

At each sampling instant t_k = k Ts the simulator (1) looks up the road segment in force at
t_k (by time or by travelled distance), (2) stops if the car's rim speed is below ``v_stop``
or t_k has reached ``t_max``, (3) hands the controller a :class:`Measurement`, (4) holds its
command over [t_k, t_k + Ts) and integrates the plant there by ``substeps`` fixed RK4 steps
with the surface of step (1).  Wheel speeds are clipped at 0 after each RK4 step.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from abslab.controllers.base import Controller, Measurement
from abslab.errors import ConfigError, check_range
from abslab.plants.inteco import IntecoRig, slip_and_sign
from abslab.result import Result, Status
from abslab.roads import RoadProfile

Array = NDArray[np.float64]


def rk4_step(f: Callable[[Array, Array], None], x: Array, h: float, work: Array) -> None:
    """Advance ``x`` in place by one classical RK4 step of size ``h`` for x' = f(x).

    ``f(x, dx)`` writes the derivative into ``dx``; ``work`` is scratch of shape (5, n).
    """
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    f(x, k1)
    np.multiply(k1, 0.5 * h, out=xt)
    xt += x
    f(xt, k2)
    np.multiply(k2, 0.5 * h, out=xt)
    xt += x
    f(xt, k3)
    np.multiply(k3, h, out=xt)
    xt += x
    f(xt, k4)
    x += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


PLANT_SIGNALS = (
    "t", "omega1", "omega2", "M1", "distance", "v_car", "v_wheel", "slip", "slip_ref", "mu",
    "Fn", "Ft", "command", "command_applied", "surface",
)


def simulate(
    plant: IntecoRig,
    road: RoadProfile,
    controller: Controller,
    *,
    speed: float,
    slip0: float = 0.0,
    Ts: float = 5e-4,
    substeps: int = 4,
    t_max: float = 5.0,
    v_stop: float = 0.5,
    seed: int | None = 0,
    config: dict[str, object] | None = None,
) -> Result:
    """Run one closed-loop braking manoeuvre.

    Parameters
    ----------
    plant, road, controller
        The plant, the road profile and the controller (reset here).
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
        Seed of the run's random generator (handed to the controller).
    config
        Plain-data description stored in the result's manifest.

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
    rng = np.random.default_rng(seed)
    controller.reset(Ts=Ts, command_range=plant.command_range, rng=rng)
    n_max = math.floor(t_max / Ts + 1e-9)
    refs = road.references
    curves = [(s.curve.kind, s.curve.params) for s in road.surfaces]
    x = plant.initial_state(speed, slip0)
    r1, r2 = plant.params.r1, plant.params.r2
    n_sig = len(PLANT_SIGNALS)
    rows = np.empty((n_max, n_sig))
    names = tuple(f"ctrl.{n}" for n in controller.signal_names)
    crow = np.empty((n_max, len(names)))
    work = np.empty((5, x.size))
    h = Ts / substeps
    status: Status = "truncated"
    reason = ""
    k = 0
    for k in range(n_max + 1):
        t = k * Ts
        if not np.all(np.isfinite(x)):
            status, reason = "failed", f"non-finite plant state {x.tolist()} at t = {t:.6g} s"
            break
        seg = road.segment_at(t, float(x[3]))
        kind, cp = curves[seg]
        v_car = r2 * x[1]
        if v_car < v_stop:
            status = "terminated"
            break
        if k == n_max:
            break
        lam_meas, _ = slip_and_sign(v_car, r1 * x[0])
        meas = Measurement(t, float(x[0]), float(x[1]), lam_meas, refs[seg])
        u = float(controller.step(meas))
        if not math.isfinite(u):
            status, reason = "failed", f"controller returned command {u!r} at t = {t:.6g} s"
            break
        ua = plant.apply_command(x, u)
        lam, mu, fn, ft = plant.forces(x, kind, cp)
        rows[k] = (t, x[0], x[1], x[2], x[3], v_car, r1 * x[0], lam, refs[seg], mu, fn, ft,
                   u, ua, seg)
        crow[k] = controller.signals()

        def f(xs: Array, dx: Array, _u: float = ua, _k: int = kind, _cp: Array = cp) -> None:
            plant.rhs(xs, _u, _k, _cp, dx)

        for _ in range(substeps):
            rk4_step(f, x, h, work)
            plant.project(x)
    signals = {n: rows[:k, i].copy() for i, n in enumerate(PLANT_SIGNALS)}
    signals.update({n: crow[:k, i].copy() for i, n in enumerate(names)})
    return Result(
        signals=signals, status=status, t_end=k * Ts, final_state=x.copy(),
        config=config or {}, seed=seed, reason=reason, surface_names=road.names,
    )

"""Metrics: pure functions of a :class:`~abslab.result.Result`.

Slip-tracking errors use e = λd − λ at the sampling instants and rectangle sums over Ts.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abslab.result import Result

Array = NDArray[np.float64]


def _dt(res: Result) -> float:
    t = res.t
    return float(t[1] - t[0]) if len(t) > 1 else float(res.t_end)


def tracking_errors(res: Result, mask: NDArray[np.bool_] | None = None) -> dict[str, float]:
    """IAE [s], ISE [s] and RMSE [-] of the slip error over the (masked) samples."""
    e = res["slip_ref"] - res["slip"]
    if mask is not None:
        e = e[mask]
    if e.size == 0:
        return {"iae": math.nan, "ise": math.nan, "rmse": math.nan, "duration": 0.0}
    dt = _dt(res)
    return {
        "iae": float(np.abs(e).sum() * dt),
        "ise": float((e * e).sum() * dt),
        "rmse": float(np.sqrt(np.mean(e * e))),
        "duration": float(e.size * dt),
    }


def segment_starts(res: Result) -> list[float]:
    """Times at which the road segment changed during the run (first sample of each)."""
    seg = res["surface"]
    idx = np.flatnonzero(np.diff(seg) != 0) + 1
    return [float(res.t[i]) for i in idx]


def braking_metrics(res: Result) -> dict[str, Any]:
    """Run outcome, stopping time and distance, and slip errors overall and per road segment."""
    out: dict[str, Any] = {
        "status": res.status,
        "stop_time": float(res.t_end) if res.terminated else math.nan,
        "stop_distance": res.stop_distance if res.terminated else math.nan,
        "distance": res.stop_distance,
        "t_end": float(res.t_end),
        **tracking_errors(res),
    }
    seg = res["surface"].astype(int)
    phases = {}
    for k in np.unique(seg):
        name = res.surface_names[k] if k < len(res.surface_names) else str(k)
        phases[f"{k}:{name}"] = tracking_errors(res, seg == k)
    out["phases"] = phases
    return out


def reaching_time(res: Result) -> float:
    """t_h: first instant at which the learning error τc reaches zero (changes sign).

    In discrete time τc seldom equals 0 exactly; the first sign change is where the
    continuous-time trajectory of Theorem 1 would cross the manifold τc = 0.  NaN if τc never
    changes sign.
    """
    tc = res["ctrl.tau_c"]
    s = np.sign(tc)
    idx = np.flatnonzero(s[1:] * s[:-1] <= 0)
    return float(res.t[idx[0] + 1]) if idx.size else math.nan


def outside_change_windows(res: Result, window: float) -> NDArray[np.bool_]:
    """Mask of samples not within ``window`` seconds after a road change."""
    mask = np.ones(len(res.t), dtype=bool)
    for tc in segment_starts(res):
        mask &= ~((res.t >= tc) & (res.t < tc + window))
    return mask


def learning_metrics(res: Result, *, window: float = 0.05, settle: float = 0.1) -> dict[str, Any]:
    """Metrics of the neuro-fuzzy scheme's learning.

    - ``t_h``: :func:`reaching_time`;
    - ``pd_share``: mean |τc| / mean |τ| after t_h, outside ``window`` seconds after each road
      change (the paper: the PD output is zero except when the road changes);
    - ``pd_share_near_changes``: the same inside those windows;
    - ``reaching_fraction``: share of samples before t_h with τc·τ̇c < 0 (τ̇c by backward
      difference), the reaching condition of the paper's definition;
    - ``band_after_t_h``: largest |τc| after t_h outside the windows, and the same relative to
      |τc(0)| (this includes the overshoot right after the first crossing);
    - ``band_by_phase``: per road segment, the largest |τc| / |τc(0)| from ``settle`` seconds
      after t_h (and after the segment's change window) on, with the segment's settled
      duration: a segment that ends before it settles (the rig's dry-asphalt phase, where the
      car stops within about 0.15 s) has no sliding phase to judge;
    - guard and projection counts of the learning law.
    """
    tc = res["ctrl.tau_c"]
    tau = res["ctrl.tau"]
    t = res.t
    t_h = reaching_time(res)
    out: dict[str, Any] = {"t_h": t_h, "tau_c0": float(tc[0])}
    quiet = outside_change_windows(res, window)
    after = (t >= t_h) & quiet if math.isfinite(t_h) else np.zeros_like(quiet)
    near = ~quiet

    def share(m: NDArray[np.bool_]) -> float:
        den = float(np.mean(np.abs(tau[m]))) if m.any() else math.nan
        return float(np.mean(np.abs(tc[m]))) / den if m.any() and den > 0 else math.nan

    out["pd_share"] = share(after)
    out["pd_share_near_changes"] = share(near)
    out["pd_share_whole_run"] = share(np.ones_like(quiet))
    if math.isfinite(t_h) and (t < t_h).sum() > 1:
        before = t < t_h
        dtc = np.diff(tc, prepend=tc[0])
        prod = (tc * dtc)[before][1:]
        out["reaching_fraction"] = float(np.mean(prod < 0))
    else:
        out["reaching_fraction"] = math.nan
    out["band_after_t_h"] = float(np.max(np.abs(tc[after]))) if after.any() else math.nan
    tc0 = abs(out["tau_c0"])
    out["band_after_t_h_rel"] = out["band_after_t_h"] / tc0 if tc0 != 0 else math.nan
    seg = res["surface"].astype(int)
    dt = _dt(res)
    by_phase = {}
    settled = after & (t >= t_h + settle) if math.isfinite(t_h) else after
    for k in np.unique(seg):
        m = settled & (seg == k)
        name = res.surface_names[k] if k < len(res.surface_names) else str(k)
        by_phase[f"{k}:{name}"] = {
            "settled_duration": float(m.sum() * dt),
            "band_rel": float(np.max(np.abs(tc[m])) / tc0) if m.any() and tc0 else math.nan,
        }
    out["band_by_phase"] = by_phase
    for name in ("guard_x_c", "proj_sigma", "proj_c", "proj_f"):
        col = f"ctrl.{name}"
        if col in res.signals and len(t):
            out[name] = int(res[col][-1])
    return out


def sliding_line_distance(res: Result, chi: float, t_until: float | None = None) -> Array:
    """|S_p| / sqrt(1 + χ²): Euclidean distance of (e, ė) from the line S_p = ė + χe = 0."""
    d = np.abs(res["ctrl.S_p"]) / math.sqrt(1.0 + chi * chi)
    if t_until is not None:
        d = d[res.t <= t_until]
    return np.asarray(d)

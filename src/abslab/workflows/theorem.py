"""Theorem 1 checked on a run: the bounds it assumes, estimated from the signals.

From the logged network parameters θ(t), inputs x(t), their derivatives, τ and τ̇, this module
estimates B_x, B_ẋ, B_σ, B_c, B_f, B_τ, B_τ̇, then B_r, B_q twice: by the paper's (25) from the
other bounds, and as the largest |r_ij|, |q_ij| of (24) met along the run.  It reports whether
α satisfies (19) and sets the predicted bound on t_h beside the measured one.

Two things in the paper are read as follows and said so in the output: (25) divides by B_σ, an
*upper* bound on σ, so it is not itself an upper bound on r, q (a lower bound on σ would be);
and (19) uses B_τ where the proof's (29)-(30) use B_τ̇; both versions are reported.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from abslab.core.fuzzy import Layout
from abslab.core.metrics import reaching_time
from abslab.core.result import Result


def theorem_check(
    res: Result, layout: Layout, alpha: float, *, first_phase_only: bool = False
) -> dict[str, Any]:
    """Estimate Theorem 1's bounds from a neuro-fuzzy run; evaluate (19) and the t_h bound.

    With ``first_phase_only`` the bounds are taken over the samples before the first road
    change: the theorem is about one plant and one reference, and a reference step makes ė,
    hence x2 and its derivative, jump by orders of magnitude.
    """
    names = layout.names()
    n = len(res.t)
    if first_phase_only:
        seg = res["surface"]
        changes = np.flatnonzero(np.diff(seg) != 0)
        n = int(changes[0]) + 1 if changes.size else n
    theta = (res.vectors["ctrl.theta"][:n] if "ctrl.theta" in res.vectors
             else np.stack([res[f"ctrl.{k}"][:n] for k in names], axis=1))
    ca, sa, cb, sb, f3 = layout.split(theta)
    f = f3.reshape(len(theta), -1)
    x1, x2 = res["ctrl.x1"][:n], res["ctrl.x2"][:n]
    ts = float(res.t[1] - res.t[0])
    dx1 = np.diff(x1, prepend=x1[0]) / ts
    dx2 = np.diff(x2, prepend=x2[0]) / ts
    tau = res["ctrl.tau"][:n]
    dtau = np.diff(tau, prepend=tau[0]) / ts
    a = (x1[:, None] - ca) / sa
    b = (x2[:, None] - cb) / sb
    r = (a / sa * dx1[:, None])[:, :, None] + (b / sb * dx2[:, None])[:, None, :]
    q = (a / sa**2)[:, :, None] + (b / sb**2)[:, None, :]
    bounds = {
        "B_x": float(max(np.abs(x1).max(), np.abs(x2).max())),
        "B_xdot": float(max(np.abs(dx1).max(), np.abs(dx2).max())),
        "B_sigma": float(max(np.linalg.norm(sa, axis=1).max(), np.linalg.norm(sb, axis=1).max())),
        "sigma_min_seen": float(min(sa.min(), sb.min())),
        "B_c": float(max(np.linalg.norm(ca, axis=1).max(), np.linalg.norm(cb, axis=1).max())),
        "B_f": float(np.abs(f).max()),
        "B_tau": float(np.abs(tau).max()),
        "B_taudot": float(np.abs(dtau).max()),
        "B_r_measured": float(np.abs(r).max()),
        "B_q_measured": float(np.abs(q).max()),
    }
    bx, bc, bs = bounds["B_x"], bounds["B_c"], bounds["B_sigma"]
    bounds["B_r_eq25"] = 2 * bx * (bx + bc) / bs**2
    bounds["B_q_eq25"] = 2 * (bx + bc) / bs**3
    tc0 = abs(float(res["ctrl.tau_c"][0]))
    out: dict[str, Any] = {"alpha": alpha, "bounds": bounds, "tau_c0_abs": tc0,
                           "t_h_measured": reaching_time(res),
                           "window": "first road phase" if first_phase_only else "whole run",
                           "window_end": float(res.t[n - 1])}
    for label in ("eq25", "measured"):
        br, bq = bounds[f"B_r_{label}"], bounds[f"B_q_{label}"]
        bf = bounds["B_f"]
        den = 1.0 - 8.0 * bq * bf
        need = (4 * br * bf + bounds["B_tau"]) / den if den > 0 else math.inf
        rate = alpha - (8 * bq + 4 * br) * bf - bounds["B_taudot"]
        out[label] = {
            "1-8BqBf": den,
            "alpha_required_eq19": need,
            "eq19_satisfied": bool(den > 0 and alpha > need),
            "t_h_bound": tc0 / rate if rate > 0 else math.inf,
        }
    return out

"""Figure functions: each takes ``ax=None`` (or axes) and returns the figure; none calls show()."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # a library must not require a display; callers can switch back
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from abslab.metrics import segment_starts
from abslab.result import Result
from abslab.roads import get_surface


def _fig_ax(ax: Axes | None, figsize: tuple[float, float] = (8, 4)) -> tuple[Figure, Axes]:
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize, layout="constrained")
        return fig, ax
    return _figure_of(ax), ax


def _figure_of(ax: Axes) -> Figure:
    fig = ax.get_figure(root=True)
    if not isinstance(fig, Figure):  # pragma: no cover - an Axes always has a root figure
        raise TypeError("axes are not attached to a figure")
    return fig


def _mark_changes(ax: Axes, res: Result) -> None:
    for t in segment_starts(res):
        ax.axvline(t, color="0.7", lw=0.8, ls=":")


def plot_friction(names: Sequence[str], ax: Axes | None = None) -> Figure:
    """μ(λ) of the named surfaces with their peaks marked."""
    fig, ax = _fig_ax(ax)
    lam = np.linspace(0, 1, 501)
    for n in names:
        s = get_surface(n)
        (line,) = ax.plot(lam, s.curve.mu(lam), label=n)
        try:
            ls, ms = s.curve.peak
            ax.plot([ls], [ms], "o", color=line.get_color())
            line.set_label(f"{n} (λ*={ls:.3f}, μ*={ms:.3f})")
        except ValueError:
            line.set_label(f"{n} (no interior peak)")
    ax.set_xlabel("slip λ")
    ax.set_ylabel("μ(λ)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def plot_slip(results: Mapping[str, Result], ax: Axes | None = None) -> Figure:
    """Slip of each run with the reference (the paper's Fig. 3)."""
    fig, ax = _fig_ax(ax)
    ref = None
    for label, r in results.items():
        ax.plot(r.t, r["slip"], label=label, lw=1.2)
        ref = r
    if ref is not None:
        ax.plot(ref.t, ref["slip_ref"], "k--", lw=1, label="reference λd")
        _mark_changes(ax, ref)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wheel slip λ")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def plot_control(results: Mapping[str, Result], axes: Sequence[Axes] | None = None) -> Figure:
    """Brake torque of each run, and τc, τn, τ of each run that has them (the paper's Fig. 4)."""
    if axes is None:
        fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True, layout="constrained")
        axes = list(axs)
    fig = _figure_of(axes[0])
    a0, a1 = axes[0], axes[1]
    for label, r in results.items():
        a0.plot(r.t, r["command_applied"], label=f"{label}: command u", lw=1.1)
        if "ctrl.tau_n" in r.signals and np.any(r["ctrl.tau_n"] != 0):
            a1.plot(r.t, r["ctrl.tau_c"], label=f"{label}: τc (PD)", lw=1.1)
            a1.plot(r.t, r["ctrl.tau_n"], label=f"{label}: τn (network)", lw=1.1)
            a1.plot(r.t, r["ctrl.tau"], label=f"{label}: τ = τc − τn", lw=1.1, ls="--")
        elif "ctrl.tau_c" in r.signals:
            a1.plot(r.t, r["ctrl.tau_c"], label=f"{label}: τc (PD)", lw=1.1)
        _mark_changes(a0, r)
        _mark_changes(a1, r)
    a0.set_ylabel("brake command")
    a0.set_yscale("symlog", linthresh=1.0)
    a1.set_ylabel("controller signals")
    a1.set_xlabel("time [s]")
    for a in (a0, a1):
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    return fig


def plot_phase(results: Mapping[str, Result], chi: float, *, t_until: float = 0.22,
               ax: Axes | None = None) -> Figure:
    """Phase plane (e, ė) up to ``t_until`` with the sliding line S_p = ė + χe = 0 (Fig. 5)."""
    fig, ax = _fig_ax(ax, (6, 5))
    emax = 0.0
    for label, r in results.items():
        m = r.t <= t_until
        e, de = r["ctrl.e"][m], r["ctrl.de"][m]
        ax.plot(e, de, label=label, lw=1.1)
        ax.plot(e[:1], de[:1], "o", color=ax.lines[-1].get_color())
        emax = max(emax, float(np.abs(e).max()))
    ee = np.linspace(-1.1 * emax, 1.1 * emax, 3)
    ax.plot(ee, -chi * ee, "k--", lw=1, label=f"S_p = 0 (ė = −{chi:g} e)")
    ax.set_xlabel("e = λd − λ")
    ax.set_ylabel("ė [1/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"first {t_until} s")
    return fig


def plot_run(res: Result, axes: Sequence[Axes] | None = None) -> Figure:
    """Overview of one run: speeds, slip with reference, brake torque."""
    if axes is None:
        fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True, layout="constrained")
        axes = list(axs)
    fig = _figure_of(axes[0])
    axes[0].plot(res.t, res["v_car"], label="car (road wheel) r2ω2")
    axes[0].plot(res.t, res["v_wheel"], label="wheel r1ω1")
    axes[0].set_ylabel("rim speed [m/s]")
    axes[1].plot(res.t, res["slip"], label="slip λ")
    axes[1].plot(res.t, res["slip_ref"], "k--", label="reference")
    axes[1].set_ylabel("slip")
    axes[2].plot(res.t, res["torque"], label="brake torque")
    axes[2].set_ylabel("torque [N m]")
    axes[2].set_xlabel("time [s]")
    for a in axes:
        _mark_changes(a, res)
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    return fig

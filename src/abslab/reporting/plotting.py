"""Figure functions: each takes ``ax=None`` (or axes) and returns the figure; none calls show()."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

# No matplotlib.use() here: a library must not switch its caller's backend (a notebook's
# inline one, say); without a display matplotlib falls back to Agg by itself.
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from abslab.core.metrics import segment_starts
from abslab.core.result import Result
from abslab.core.roads import get_surface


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


def _mark_changes(ax: Axes, res: Result, *, names: bool = False) -> None:
    """Dotted lines at the road's changes; with ``names``, each segment's surface on top."""
    for t in segment_starts(res):
        ax.axvline(t, color="0.7", lw=0.8, ls=":")
    if names:
        for t, name in surface_spans(res):
            ax.text(t, 0.98, f" {name}", transform=ax.get_xaxis_transform(), fontsize=7,
                    va="top", ha="left", color="0.35")


def surface_spans(res: Result) -> list[tuple[float, str]]:
    """(start time, surface name) of each road segment the run drove on, in order."""
    if "surface" not in res.signals or not res.surface_names:
        return []
    seg = np.asarray(res["surface"], dtype=int)
    if seg.size == 0:
        return []
    starts = [0, *(int(i) for i in np.flatnonzero(np.diff(seg) != 0) + 1)]
    return [(float(res.t[i]), res.surface_names[seg[i]]) for i in starts
            if 0 <= seg[i] < len(res.surface_names)]


def command_label(res: Result) -> str:
    """The brake command's axis label with its unit (a torque, a duty or a valve state)."""
    from abslab.core.plants.actuators import plant_command_unit

    plant = res.config.get("plant", {}) if isinstance(res.config, dict) else {}
    unit = plant_command_unit(plant if isinstance(plant, dict) else {})
    return "brake command u [N m]" if unit == "N.m" else "brake command u [–]"


#: τc, τn and τ are in the command's units divided by k_out (u = k_out τ + k_int ∫τ dt).
TAU_LABEL = "τc, τn, τ [–]  (u = k_out τ + k_int ∫τ dt)"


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
        _mark_changes(ax, ref, names=True)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wheel slip λ [–]")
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
        _mark_changes(a0, r, names=r is next(iter(results.values())))
        _mark_changes(a1, r)
    # a linear axis: a symlog one (before) made the ~1 N m chatter on ice look as large as
    # the command itself and left an empty negative decade
    first = next(iter(results.values()), None)
    a0.set_ylabel(command_label(first) if first is not None else "brake command u")
    a1.set_ylabel(TAU_LABEL)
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


def is_car_run(res: Result) -> bool:
    """Whether a run is the car's (wheel channels and the body's path)."""
    return "yaw_rate" in res.signals and "slip.fl" in res.signals


def car_geometry(res: Result) -> tuple[tuple[str, ...], NDArray[np.float64]]:
    """The car's wheels and their (x, y) from the centre of gravity [m], from its run's plant.

    The scenario the run was made from when it records one, else the default BMW 320i.
    """
    from abslab.core.plants.vehicle import WHEELS, VehicleParams

    prm = VehicleParams()
    plant = res.config.get("plant") if res.config else None
    if isinstance(plant, dict) and plant.get("kind") == "vehicle":
        from abslab.workflows.config import PlantConfig

        got = PlantConfig.model_validate(plant).parameter_set()
        prm = got if isinstance(got, VehicleParams) else prm
    pos = np.array([[prm.a, 0.5 * prm.t_f], [prm.a, -0.5 * prm.t_f],
                    [-prm.b, 0.5 * prm.t_r], [-prm.b, -0.5 * prm.t_r]])
    return WHEELS, pos


def wheel_tracks(res: Result) -> dict[str, NDArray[np.float64]]:
    """Each wheel's path on the ground, ``n × 2`` [m], from the body's path and heading."""
    wheels, pos = car_geometry(res)
    c, s = np.cos(res["heading"]), np.sin(res["heading"])
    x, y = res["x"], res["y"]
    return {w: np.c_[x + pos[i, 0] * c - pos[i, 1] * s, y + pos[i, 0] * s + pos[i, 1] * c]
            for i, w in enumerate(wheels)}


#: A wheel counts as locked in the plots above this slip, above this speed [m/s] (as the
#: metrics count it).
LOCK_SLIP, LOCK_ABOVE = 0.9, 5.0


def plot_car_top_view(res: Result, ax: Axes | None = None, *, every: float = 0.25) -> Figure:
    """The car's path seen from above: the wheels' tracks coloured by slip, lock-ups marked.

    The car's outline every ``every`` seconds; a red cross where a wheel is locked (slip
    > 0.9) above 5 m/s; the driver's path, dashed, where it bends.
    """
    fig, ax = _fig_ax(ax, (8, 5))
    tracks = wheel_tracks(res)
    sc = None
    for w, xy in tracks.items():
        slip = np.clip(res[f"slip.{w}"], 0.0, 1.0)
        sc = ax.scatter(xy[::20, 0], xy[::20, 1], c=slip[::20], cmap="viridis", vmin=0.0,
                        vmax=1.0, s=4, linewidths=0)
        locked = (res[f"slip.{w}"] > LOCK_SLIP) & (res["v_car"] > LOCK_ABOVE)
        if locked.any():
            ax.plot(xy[locked, 0][::20], xy[locked, 1][::20], "x", color="red", ms=4)
    ax.plot(res["x"], res["y"], color="0.3", lw=0.8, label="centre of gravity")
    ts = res.Ts if res.Ts else float(res.t[1] - res.t[0]) if len(res.t) > 1 else 1.0
    step = max(round(every / ts), 1)
    order = [0, 1, 3, 2, 0]  # fl, fr, rr, rl: the outline
    for k in range(0, len(res.t), step):
        corners = np.array([tracks[w][k] for w in tracks])
        ax.plot(corners[order, 0], corners[order, 1], color="0.5", lw=0.6)
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="wheel slip")
    if np.any(res["path_offset"] != res["y"]):  # a bend: draw the driver's path
        off, hd = res["path_offset"], res["heading"] - res["path_heading"]
        ax.plot(res["x"] + off * np.sin(hd), res["y"] - off * np.cos(hd), "k--", lw=0.7,
                label="the driver's path")
    ax.plot([], [], "x", color="red", label="wheel locked (> 5 m/s)")
    xs = np.concatenate([xy[:, 0] for xy in tracks.values()])
    ys = np.concatenate([xy[:, 1] for xy in tracks.values()])
    span_x, span_y = float(np.ptp(xs)) if xs.size else 0.0, float(np.ptp(ys)) if ys.size else 0.0
    if span_y * 8.0 >= span_x:  # to scale, unless the path is a long thin strip
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_ylabel("y [m] (left)")
    else:
        ax.set_ylabel("y [m] (left; not to the scale of x)")
    ax.set_xlabel("x [m]")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    return fig


def plot_car_run(res: Result) -> Figure:
    """One car run: the top view beside the yaw rate and steering, each wheel's slip and brake."""
    fig = plt.figure(figsize=(13, 8), layout="constrained")
    grid = fig.add_gridspec(3, 2, width_ratios=(1.1, 1))
    plot_car_top_view(res, fig.add_subplot(grid[:, 0]))
    ax_yaw = fig.add_subplot(grid[0, 1])
    ax_slip = fig.add_subplot(grid[1, 1], sharex=ax_yaw)
    ax_brake = fig.add_subplot(grid[2, 1], sharex=ax_yaw)
    ax_yaw.plot(res.t, res["yaw_rate"], label="yaw rate [rad/s]")
    ax_sw = ax_yaw.twinx()
    ax_sw.plot(res.t, res["steering_wheel"], color="C3", lw=0.9, label="steering wheel [deg]")
    ax_sw.set_ylabel("steering wheel [deg]", color="C3")
    ax_yaw.set_ylabel("yaw rate [rad/s]")
    wheels = [n.split(".", 1)[1] for n in res.signals if n.startswith("slip.")]
    for w in wheels:
        ax_slip.plot(res.t, res[f"slip.{w}"], lw=0.8, label=w)
        ax_brake.plot(res.t, res[f"torque.{w}"], lw=0.8, label=w)
    ax_slip.set_ylabel("slip")
    ax_brake.set_ylabel("brake torque [N m]")
    ax_brake.set_xlabel("time [s]")
    for a in (ax_yaw, ax_slip, ax_brake):
        _mark_changes(a, res)
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    return fig


def plot_run(res: Result, axes: Sequence[Axes] | None = None) -> Figure:
    """Overview of one run: speeds, slip with reference, brake torque (a car: its own view)."""
    if is_car_run(res) and axes is None:
        return plot_car_run(res)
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


def network_wheels(res: Result) -> list[str]:
    """The suffixes of a run's networks.

    ``[""]`` for one wheel, the wheels' names (``fl``, ...) for a car whose every wheel has
    its own network, ``[]`` without a network.
    """
    if "ctrl.theta" in res.vectors or "ctrl.cA0" in res.signals:
        return [""]
    return [k.removeprefix("ctrl.cA0.") for k in res.signals if k.startswith("ctrl.cA0.")]


def network_parameters(res: Result, wheel: str = "") -> tuple[int, int, NDArray[np.float64]]:
    """(I, J, theta over time) of a neuro-fuzzy run: its ``ctrl.theta`` vector and layout.

    ``theta[k]`` is the flat parameter vector of :mod:`abslab.core.fuzzy` after sample ``k``.  A
    result made without them (by hand) is read from its ``ctrl.`` column names.  ``wheel``:
    the wheel whose network it is, for a car (its signals are ``ctrl.cA0.fl``, ...).
    """
    from abslab.core.fuzzy import Layout

    tail = f".{wheel}" if wheel else ""
    meta = res.vector_layouts.get(f"ctrl.theta{tail}")
    if meta is not None and meta.get("layout") == "ts_network":
        return int(meta["I"]), int(meta["J"]), res.vectors[f"ctrl.theta{tail}"]
    names = [k.removesuffix(tail) for k in res.signals if k.endswith(tail)] if tail else \
        list(res.signals)
    try:
        lay = Layout.from_names(names, prefix="ctrl.")
    except ValueError as exc:
        raise ValueError(f"the run has {exc}") from None
    return lay.I, lay.J, np.column_stack([res[f"ctrl.{c}{tail}"] for c in lay.names()])


def plot_network(res: Result, wheel: str = "") -> Figure:
    """What the network learned, from a neuro-fuzzy run's recorded signals.

    Membership functions and the rule surface τn(x1, x2) before (dashed, first sample) and
    after (solid, last sample) the run, with the run's (x1, x2) trajectory, and the
    parameters' trajectories.  x1, x2 are the network's scaled inputs (e and ė).
    """
    from abslab.core.fuzzy import Layout, output_grid

    i_n, j_n, theta = network_parameters(res, wheel)
    lay = Layout(i_n, j_n)
    first, last = theta[0], theta[-1]
    tail = f".{wheel}" if wheel else ""
    x1, x2 = res[f"ctrl.x1{tail}"], res[f"ctrl.x2{tail}"]
    fig = plt.figure(figsize=(13, 8), layout="constrained")
    grid = fig.add_gridspec(2, 4)
    for col, (name, xs, group) in enumerate((("x1 (e)", x1, 0), ("x2 (ė)", x2, 2))):
        ax = fig.add_subplot(grid[0, col])
        lo, hi = float(np.percentile(xs, 1)), float(np.percentile(xs, 99))
        span = max(hi - lo, 1e-6)
        xx = np.linspace(lo - 0.5 * span, hi + 0.5 * span, 400)
        for th, ls in ((first, "--"), (last, "-")):
            c, s = lay.split(th)[group], lay.split(th)[group + 1]
            for k in range(c.size):
                ax.plot(xx, np.exp(-(((xx - c[k]) / s[k]) ** 2)), ls, color=f"C{k}", lw=1.2)
        ax.set_title(f"memberships of {name}: before - -, after —", fontsize=9)
        ax.set_xlabel(name)
        ax.grid(alpha=0.3)
    lo1, hi1 = float(x1.min()), float(x1.max())
    lo2, hi2 = float(x2.min()), float(x2.max())
    g1 = np.linspace(lo1 - 0.2 * abs(hi1 - lo1), hi1 + 0.2 * abs(hi1 - lo1), 60)
    g2 = np.linspace(lo2 - 0.2 * abs(hi2 - lo2), hi2 + 0.2 * abs(hi2 - lo2), 60)
    gx, gy = np.meshgrid(g1, g2)
    for col, (th, label) in enumerate(((first, "before"), (last, "after")), start=2):
        ax = fig.add_subplot(grid[0, col])
        z = output_grid(lay, th, gx, gy)
        pc = ax.pcolormesh(gx, gy, z, shading="auto", cmap="coolwarm")
        fig.colorbar(pc, ax=ax, shrink=0.8, label="τn")
        ax.plot(x1, x2, color="k", lw=0.4, alpha=0.5)
        ax.set_title(f"rule surface τn(x1, x2), {label}", fontsize=9)
        ax.set_xlabel("x1 (e)")
        ax.set_ylabel("x2 (ė)")
    t = res.t
    ax = fig.add_subplot(grid[1, :2])
    every = max(1, len(t) // 2000)
    ca, sa, cb, sb, f = lay.split(theta[::every])
    tt = t[::every]
    for k in range(i_n):
        ax.plot(tt, ca[:, k], color=f"C{k}", label=f"c_A{k}")
        ax.plot(tt, sa[:, k], color=f"C{k}", ls="--", label=f"σ_A{k}")
    for k in range(j_n):
        ax.plot(tt, cb[:, k], color=f"C{k + i_n}", label=f"c_B{k}")
        ax.plot(tt, sb[:, k], color=f"C{k + i_n}", ls="--", label=f"σ_B{k}")
    ax.set_title("centres (—) and widths (- -)", fontsize=9)
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7, ncol=4)
    _mark_changes(ax, res)
    ax.grid(alpha=0.3)
    ax = fig.add_subplot(grid[1, 2:])
    f = lay.split(theta)[4]
    for i in range(i_n):
        for j in range(j_n):
            ax.plot(t, f[:, i, j], lw=0.9, label=f"f{i}_{j}")
    ax.set_title("consequents f_ij", fontsize=9)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("f_ij [–] (τn's units)")
    ax.legend(fontsize=7, ncol=3)
    _mark_changes(ax, res)
    ax.grid(alpha=0.3)
    return fig

"""The boundary layer's trade-off: slip IAE against the brake command's chattering.

The paper's learning law uses sgn(τc); the boundary layer replaces it by sat(τc/φ) (Slotine
& Li, Applied Nonlinear Control, 1991, sec. 7.3).  This script sweeps φ on the paper run (rig)
and on its quarter-car version, and plots slip IAE against direction reversals per second,
each point labelled with φ.  It is how the ``nf_smooth`` presets' φ were chosen.

Usage:  python scripts/smooth_tradeoff.py [--out docs/img/smooth_tradeoff.png]   (~10 s)
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from abslab.core.metrics import braking_metrics
from abslab.workflows.config import scenario_from_dict, set_dotted
from abslab.workflows.scenarios import builtin_dict, run_scenario

SWEEPS = {
    "paper (rig, τ in N m)": ("paper", [0.0, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05],
                              0.005),
    "paper-quarter-car (τ in N m)": ("paper-quarter-car",
                                     [0.0, 0.01, 0.05, 0.1, 0.5, 1.0, 5.0, 20.0], 1.0),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs/img/smooth_tradeoff.png")
    args = ap.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    for ax, (title, (name, phis, chosen)) in zip(axes, SWEEPS.items(), strict=True):
        pts = []
        for phi in phis:
            d = builtin_dict(name)
            set_dotted(d, "controller.network.learning.boundary_layer", phi)
            m = braking_metrics(run_scenario(scenario_from_dict(d)))
            pts.append((m["reversals_per_s"], m["iae"], phi))
            print(f"{name:<18} φ = {phi:<7g} IAE {m['iae']:.5f}  reversals/s "
                  f"{m['reversals_per_s']:7.1f}  TV/s {m['command_tv_per_s']:9.1f}")
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o:", color="tab:blue", alpha=0.8)
        for x, y, phi in pts:
            label = "sgn (paper)" if phi == 0 else f"φ={phi:g}"
            ax.annotate(label, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8,
                        color="tab:red" if phi == chosen else "black")
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlabel("brake-command direction reversals per second")
        ax.set_ylabel("slip IAE [s]")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    fig.suptitle("Boundary layer sat(τc/φ) in the learning law: accuracy against chattering "
                 "(red: the nf_smooth preset)", fontsize=10)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

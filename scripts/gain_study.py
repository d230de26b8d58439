"""How the paper scenario's gains were chosen, and how far the paper's main claim carries.

The paper says only that the gains of the common integrating block were found "by trial and
error".  This script makes that trial and error reproducible and shows its consequence:

1. PID alone on the paper road, on the *design* model (manual parameters), over a grid of
   (kd, k_out, k_int) with kp = 1: slip IAE and the command's total variation per second.
2. For a few gain sets, the neuro-fuzzy scheme with the *same* gains, on the design model and
   on the Simulink set (model uncertainty): IAE ratio neuro-fuzzy / PID and the PD share.

The defaults (kd 0.02, k_out 30, k_int 1000, α 10) are moderate gains with a calm command.
Raising k_int far beyond them makes PID alone much better on this noise-free, lag-free torque
input, and then the network no longer improves on it.  docs/paper.md discusses this.

Usage:  python scripts/gain_study.py        (about a minute on one core)
"""

from __future__ import annotations

import itertools

import numpy as np

from abslab.core.metrics import braking_metrics, learning_metrics
from abslab.core.result import Result
from abslab.workflows.config import scenario_from_dict, set_dotted
from abslab.workflows.scenarios import builtin_dict, run_scenario


def run(name: str, params: str, sets: dict[str, object]) -> Result:
    d = builtin_dict(name)
    set_dotted(d, "plant.params", params)
    for k, v in sets.items():
        set_dotted(d, k, v)
    return run_scenario(scenario_from_dict(d))


def gains(kd: float, ko: float, ki: float) -> dict[str, object]:
    return {"controller.kp": 1.0, "controller.kd": kd, "controller.k_out": ko,
            "controller.k_int": ki}


def main() -> None:
    print("1. PID alone, manual parameters (design model)")
    print(f"{'kd':>6} {'k_out':>7} {'k_int':>8} {'IAE':>9} {'TV(u)/s':>9}")
    for kd, ko, ki in itertools.product([0.01, 0.02], [10.0, 30.0, 100.0],
                                        [300.0, 1000.0, 3000.0, 10000.0, 30000.0]):
        r = run("paper-pid", "manual", gains(kd, ko, ki))
        tv = float(np.abs(np.diff(r["command_applied"])).sum() / r.t_end)
        print(f"{kd:6g} {ko:7g} {ki:8g} {braking_metrics(r)['iae']:9.5f} {tv:9.1f}")
    print("\n2. neuro-fuzzy / PID with the same gains (IAE ratio, PD share after t_h)")
    for kd, ko, ki in [(0.02, 30.0, 1000.0), (0.01, 30.0, 10000.0), (0.01, 30.0, 30000.0)]:
        for params in ("manual", "simulink"):
            pid = braking_metrics(run("paper-pid", params, gains(kd, ko, ki)))["iae"]
            cells = []
            for alpha in (3.0, 10.0, 30.0):
                r = run("paper", params, {**gains(kd, ko, ki),
                                          "controller.network.learning.alpha": alpha})
                ratio = braking_metrics(r)["iae"] / pid
                cells.append(f"α={alpha:g}: {ratio:.2f} (PD {learning_metrics(r)['pd_share']:.2f})")
            print(f"kd {kd:g} k_out {ko:g} k_int {ki:g} {params:>8}: PID IAE {pid:.4f}  "
                  + "  ".join(cells))


if __name__ == "__main__":
    main()

"""The controller FMU's slave (PythonFMU): a scenario's slip controller.

Packed by :func:`abslab.interop.export.fmu.write_fmus` with the scenario as ``scenario.json`` (and,
for a saved run, the trained θ as the initial network).  Inputs ``slip_ref`` and ``slip``
(measured), plus ``wheel_speed`` and ``vehicle_speed`` for controllers that use them; output
``command``.  Each step is one sample: ``do_step(t, Ts)`` takes the inputs at t and sets the
command for [t, t + Ts), so a master that steps this FMU before the plant FMU (Gauss-Seidel)
closes abslab's loop with no extra delay.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

INPUTS = ("slip_ref", "slip", "wheel_speed", "vehicle_speed")


class AbslabController(Fmi2Slave):  # type: ignore[misc]
    """An abslab slip controller, one co-simulation step = one sample."""

    author = "abslab"
    description = "abslab slip controller (reference and measured slip in, brake command out)"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        import numpy as np

        from abslab.workflows.config import scenario_from_dict
        from abslab.workflows.scenarios import build_controller, build_plant

        res = Path(self.resources)
        sc = scenario_from_dict(json.loads((res / "scenario.json").read_text()))
        plant = build_plant(sc)
        self._ctrl = build_controller(sc, plant)
        theta = res / "theta.json"
        if theta.exists():
            net = getattr(self._ctrl, "network", None)
            if net is not None:
                net.theta0 = np.array(json.loads(theta.read_text()), dtype=float)
        self._Ts = sc.sim.Ts
        self._ctrl.reset(Ts=self._Ts, command_range=plant.command_range,
                         rng=np.random.default_rng(sc.seed))
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.command = 0.0
        self.register_variable(Real("command", causality=Fmi2Causality.output))

    def do_step(self, current_time: float, step_size: float) -> bool:
        """One sample: the command for [t, t + Ts) from the inputs at t."""
        from abslab.core.controllers.base import Measurement

        if not math.isclose(step_size, self._Ts, rel_tol=1e-9):
            return False  # a sampled controller: one sample per step
        m = Measurement(float(current_time), float(self.wheel_speed), float(self.vehicle_speed),
                        float(self.slip), float(self.slip_ref))
        self.command = float(self._ctrl.step(m))
        return True

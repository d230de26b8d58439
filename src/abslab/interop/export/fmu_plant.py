"""The plant FMU's slave (PythonFMU): a scenario's plant, road and sensors.

Packed by :func:`abslab.interop.export.fmu.write_fmus` with the scenario as ``scenario.json`` in the
FMU's resources.  Input ``command`` (the brake command, held over each step); outputs the
state at the communication point: wheel speed, vehicle speed, wheel rim speed, slip, μ, brake
torque, distance, and what the sensors measure there (``*_meas``, ``slip_ref``), which the
controller FMU takes.  A step must be a whole number of the scenario's samples; once the car
has stopped (``stopped`` = true) further steps change nothing.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

OUTPUTS = ("omega_wheel", "v_car", "v_wheel", "slip", "mu", "torque", "distance",
           "omega_meas", "v_meas", "slip_meas", "slip_ref")


class AbslabPlant(Fmi2Slave):  # type: ignore[misc]
    """An abslab plant with its road and sensors, one co-simulation step = whole samples."""

    author = "abslab"
    description = "abslab plant, road and sensors (brake command in, speeds and slip out)"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        from abslab.workflows.config import scenario_from_dict
        from abslab.workflows.scenarios import build_stepper

        data = json.loads((Path(self.resources) / "scenario.json").read_text())
        self._stepper = build_stepper(scenario_from_dict(data))
        self.command = 0.0
        self.stopped = False
        for name in OUTPUTS:
            setattr(self, name, 0.0)
        self.register_variable(Real("command", causality=Fmi2Causality.input))
        for name in OUTPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        self.register_variable(Boolean("stopped", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete))
        self._stepper.reset()
        self._publish()

    def _publish(self) -> None:
        st = self._stepper
        plant, x = st.plant, st.x
        curve = st.road_profile.surfaces[st.segment].curve
        lam, mu, _, _ = plant.forces(x, curve)
        v_car, v_wheel = plant.speeds(x)
        self.omega_wheel, self.v_car, self.v_wheel = float(x[0]), v_car, v_wheel
        self.slip, self.mu, self.torque, self.distance = lam, mu, float(x[2]), float(x[3])
        self.omega_meas, self.v_meas, self.slip_meas, self.slip_ref = (float(v) for v in
                                                                       st.obs[:4])
        self.stopped = st.status is not None

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance ``step_size`` (whole samples) with the command held."""
        st = self._stepper
        n = round(step_size / st.Ts)
        if n < 1 or not math.isclose(n * st.Ts, step_size, rel_tol=1e-9):
            return False  # not a whole number of samples: refuse the step
        for _ in range(n):
            if st.status is not None:
                break
            st.step(float(self.command))
        self._publish()
        return True

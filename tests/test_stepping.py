"""The loop opened at the controller records what simulate records, sample for sample."""

import copy

import numpy as np
import pytest

from abslab.core.kinds import RunStatus
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import build_stepper, builtin_dict, get_scenario, run_scenario


@pytest.mark.parametrize("reference", ["oracle", "estimated"])
def test_every_recorded_signal_of_every_sample_equals_simulates(reference):
    d = copy.deepcopy(builtin_dict("mujump-high-low"))
    d["sensors"] = {"wheel_noise": 0.3, "vehicle_noise": 0.05, "delay": 1, "teeth": 48,
                    "reference": reference}
    d["sim"]["t_max"] = 1.5
    sc = scenario_from_dict(d)
    run = run_scenario(sc)  # its own controller; the stepper is then given its commands
    st = build_stepper(sc)
    st.reset()
    rows = []
    for u in run["command"]:
        status = st.step(float(u))
        rows.append(st.sample())
        if status is not None:
            break
    assert len(rows) == run.n_samples and st.status is RunStatus.TRUNCATED
    for name in rows[0]:
        assert np.array_equal([r[name] for r in rows], run[name]), name
    assert st.metrics() == run.accumulated  # the metrics accumulated while it ran, too


def test_misuse_is_refused():
    st = build_stepper(get_scenario("paper"))
    with pytest.raises(RuntimeError, match="call reset"):
        st.step(1.0)
    st.reset()
    assert st.step(float("nan")) is RunStatus.BAD_COMMAND and st.k == 0
    with pytest.raises(RuntimeError, match=r"ended \(bad_command\)"):
        st.step(1.0)
    st.reset()
    assert st.step(1.0) is None and st.k == 1

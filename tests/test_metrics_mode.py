"""The metrics-only mode: what the compiled loop accumulates equals what the traces give."""

import math

import numpy as np
import pytest

from abslab.core.metrics import braking_metrics
from abslab.workflows.batch import simulate_batch
from abslab.workflows.config import scenario_from_dict, set_dotted
from abslab.workflows.scenarios import builtin_dict, run_scenario


def scenarios():
    out = {}
    for name, sets in [
        ("paper", {}),
        ("paper-pid", {}),
        ("relay-demo", {}),
        ("paper-quarter-car", {}),
        ("stop-100-dry-asphalt", {}),  # a quarter-car standard test: locks, long run
        ("mujump-high-low", {"controller": {"kind": "bang_bang", "rate": 2000.0}}),
        ("paper", {"sensors.counts": 4096, "sensors.wheel_noise": 0.3, "sensors.delay": 2}),
        ("constant-torque", {}),
    ]:
        d = builtin_dict(name)
        for k, v in sets.items():
            set_dotted(d, k, v)
        out[f"{name}{'+' if sets else ''}"] = d
    return out


@pytest.mark.parametrize("name", list(scenarios()))
def test_accumulated_metrics_equal_the_traces(name):
    sc = scenario_from_dict(scenarios()[name])
    full = run_scenario(sc)
    lean = run_scenario(sc, trace=False)
    assert not lean.has_traces and lean.signals == {}
    assert (lean.status, lean.t_end, lean.n_samples) == (full.status, full.t_end, full.n_samples)
    assert np.array_equal(lean.final_state, full.final_state)
    assert lean.accumulated == full.accumulated  # the loop accumulates the same either way
    a, b = braking_metrics(full), braking_metrics(lean)  # traces vs accumulators
    assert a.keys() == b.keys() and a["phases"].keys() == b["phases"].keys()

    def same(x, y):
        if isinstance(x, float) and math.isnan(x):
            return isinstance(y, float) and math.isnan(y)
        return x == pytest.approx(y, rel=1e-12, abs=1e-15)

    assert math.isnan(b["dominant_hz"])  # a spectrum needs the traces
    for k, v in a.items():
        if k == "dominant_hz":
            continue
        if k == "phases":
            for ph, d in v.items():
                for kk, vv in d.items():
                    if kk != "dominant_hz":
                        assert same(vv, b["phases"][ph][kk]), (ph, kk, vv,
                                                               b["phases"][ph][kk])
        else:
            assert v == b[k] if isinstance(v, str) else same(v, b[k]), (k, v, b[k])
    # and the numbers are those of the traces, computed independently here
    e = full["slip_ref"] - full["slip"]
    assert b["iae"] == pytest.approx(np.abs(e).sum() * sc.sim.Ts, rel=1e-12)
    assert b["rmse"] == pytest.approx(math.sqrt(np.mean(e * e)), rel=1e-12)
    assert b["lockup_time"] == pytest.approx(np.count_nonzero(full["slip"] > 0.9) * sc.sim.Ts)
    assert b["command_tv"] == pytest.approx(np.abs(np.diff(full["command_applied"])).sum(),
                                            rel=1e-12, abs=1e-12)


def test_lockup_and_total_variation_are_nonzero_where_expected():
    locked = braking_metrics(run_scenario(scenario_from_dict(builtin_dict("constant-torque")),
                                          trace=False))
    assert locked["lockup_time"] > 0.1
    relay = braking_metrics(run_scenario(scenario_from_dict(builtin_dict("relay-demo")),
                                         trace=False))
    assert relay["command_tv"] > 10.0


def test_batch_uses_the_metrics_mode_by_default():
    scs = list(scenarios().values())[:4]
    br = simulate_batch(scs, workers=1)
    for row, d in zip(br.rows, scs, strict=True):
        m = braking_metrics(run_scenario(scenario_from_dict(d)))
        assert row["status"] == m["status"]
        assert row["iae"] == pytest.approx(m["iae"], rel=1e-12)
        assert row["command_tv"] == pytest.approx(m["command_tv"], rel=1e-12, abs=1e-12)
        assert "t_h" not in row  # learning metrics need traces: trace=True
    full = simulate_batch(scs[:1], workers=1, trace=True)
    assert math.isfinite(full.rows[0]["t_h"])

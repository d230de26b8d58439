"""One scenario through every path: compiled loop, Python loop, batch, uncompiled source."""

import os
import subprocess
import sys

import numpy as np
import pytest

from abslab.core.controllers import Controller
from abslab.core.loop import simulate
from abslab.workflows.batch import simulate_batch
from abslab.workflows.config import set_dotted
from abslab.workflows.scenarios import (
    build_controller,
    build_plant,
    build_road,
    builtin_dict,
    get_scenario,
    run_scenario,
)
from abslab.workflows.store import RowStore


class Wrapped(Controller):
    """A user-defined controller in disguise: forces the Python loop."""

    def __init__(self, inner):
        self.inner = inner
        self.signal_names = inner.signal_names

    def reset(self, **kw):
        super().reset(**kw)
        self.inner.reset(**kw)

    def step(self, m):
        return self.inner.step(m)

    def signals(self):
        return self.inner.signals()


@pytest.mark.parametrize("name", ["paper", "paper-pid", "relay-demo", "constant-torque"])
def test_compiled_and_python_loops_agree_bit_for_bit(name):
    sc = get_scenario(name)
    kw = {"speed": sc.initial.speed, "slip0": sc.initial.slip, "Ts": sc.sim.Ts,
          "substeps": sc.sim.substeps, "t_max": sc.sim.t_max, "v_stop": sc.sim.v_stop}
    a = simulate(build_plant(sc), build_road(sc), build_controller(sc), **kw)
    b = simulate(build_plant(sc), build_road(sc), Wrapped(build_controller(sc)), **kw)
    assert a.status == b.status and a.t_end == b.t_end
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a[k], b[k]), k
    assert np.array_equal(a.final_state, b.final_state)
    assert a.accumulated == b.accumulated
    # the metrics-only mode, through both loops
    c = simulate(build_plant(sc), build_road(sc), build_controller(sc), trace=False, **kw)
    d = simulate(build_plant(sc), build_road(sc), Wrapped(build_controller(sc)), trace=False,
                 **kw)
    assert c.accumulated == d.accumulated == a.accumulated
    assert np.array_equal(c.final_state, a.final_state)
    assert np.array_equal(d.final_state, a.final_state)


def mixed_batch():
    scs = []
    for i, (base, sets) in enumerate([
        ("paper", {}),
        ("paper-pid", {"plant.params": "manual", "initial.speed": 17.0}),
        ("relay-demo", {"controller.switch_slip": 0.15}),
        ("paper", {"road.segments": [{"surface": "mf-snow", "start": 0.0}],
                   "controller.network.learning.variant": "follow"}),
        ("constant-torque", {"controller.value": 2.0, "sim.t_max": 0.5}),
        ("paper", {"road.by": "distance", "controller.kp": 2.0}),
    ]):
        d = builtin_dict(base)
        d["name"] = f"{base}-{i}"
        for k, v in sets.items():
            set_dotted(d, k, v)
        scs.append(d)
    return scs


def test_batch_equals_single_runs_bit_for_bit():
    scs = mixed_batch()
    bad = builtin_dict("paper")
    set_dotted(bad, "plant.overrides", {"J2": -1.0})
    scs.insert(2, bad)
    br = simulate_batch(scs, trace=True, workers=2, chunksize=1)
    assert len(br.rows) == len(scs) and [r["index"] for r in br.rows] == list(range(len(scs)))
    assert br.rows[2]["status"] == "error" and "plant.overrides.J2 = -1.0" in br.rows[2]["reason"]
    assert br.results[2] is None and br.n_failed == 1
    from abslab.workflows.config import scenario_from_dict

    for i, d in enumerate(scs):
        if i == 2:
            continue
        single = run_scenario(scenario_from_dict(d))
        got = br.results[i]
        assert got is not None and got.status == single.status == br.rows[i]["status"]
        for k in single.signals:
            assert np.array_equal(single[k], got[k]), (i, k)
        assert br.rows[i]["iae"] == pytest.approx(
            float(np.abs(single["slip_ref"] - single["slip"]).sum() * 5e-4), rel=1e-12)


def test_batch_metrics_mode_decimation_and_store(tmp_path):
    scs = mixed_batch()[:3]
    br = simulate_batch(scs, workers=1, store=tmp_path / "rows")
    assert br.results == [] and len(br.rows) == 3
    stored = RowStore(tmp_path / "rows").rows()
    assert [stored[r["key"]]["name"] for r in br.rows] == [r["name"] for r in br.rows]
    full = simulate_batch(scs[:1], trace=True, decimate=10, workers=1)
    single = run_scenario(get_scenario("paper"))
    assert np.array_equal(full.results[0]["slip"], single["slip"][::10])
    with pytest.raises(ValueError, match="decimate"):
        simulate_batch(scs, decimate=0)


@pytest.mark.slow  # a no-JIT subprocess
def test_uncompiled_source_gives_the_same_run(tmp_path):
    # NUMBA_DISABLE_JIT=1 runs the very same functions as plain Python.  On this platform
    # numba's compiled maths and CPython's libm agree to the bit, so the runs are identical.
    out = tmp_path / "signals.npz"
    code = (
        "import sys, numpy as np;"
        "from abslab.workflows.scenarios import get_scenario, run_scenario;"
        "r = run_scenario(get_scenario('paper'));"
        "m = run_scenario(get_scenario('paper'), trace=False);"
        "acc = np.array([[s[f] for f in sorted(s)] for s in m.accumulated['segments']]);"
        "np.savez(sys.argv[1], acc=acc, final=m.final_state,"
        " **{k.replace('.', '_'): v for k, v in r.signals.items()})"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, "-c", code, str(out)], env=env, check=True, timeout=600)
    py = np.load(out)
    r = run_scenario(get_scenario("paper"))
    assert len(py["t"]) == len(r.t)
    for k, v in r.signals.items():
        assert np.array_equal(py[k.replace(".", "_")], v), k
    m = run_scenario(get_scenario("paper"), trace=False)
    acc = np.array([[s[f] for f in sorted(s)] for s in m.accumulated["segments"]])
    assert np.array_equal(py["acc"], acc)
    assert np.array_equal(py["final"], m.final_state)

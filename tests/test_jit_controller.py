"""The middle route: a user's numba-jitted step function inside the compiled loop."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from abslab import JitController, QuarterCar, RoadProfile, simulate


@numba.njit
def slip_pi(state, params, m, ctx):
    e = m.slip_ref - m.slip
    state[0] = min(max(state[0] + params[1] * e * ctx.Ts, ctx.u_min), ctx.u_max)
    return params[0] * e + state[0]


class SlipPI:
    """The same law in plain Python, stepped from Python."""

    signal_names = ("integral",)

    def __init__(self, kp, ki):
        self.kp, self.ki = kp, ki

    def reset(self, *, Ts, command_range, rng=None):
        self.Ts, (self.lo, self.hi), self.i = Ts, command_range, 0.0

    def step(self, m):
        e = m.slip_ref - m.slip
        self.i = min(max(self.i + self.ki * e * self.Ts, self.lo), self.hi)
        return self.kp * e + self.i

    def signals(self):
        return (self.i,)


@pytest.mark.slow  # compiles the loop afresh for the user's function
def test_a_jitted_step_runs_in_the_loop_as_its_python_twin_does():
    plant, road = QuarterCar(), RoadProfile.constant("compact-snow")
    kw = dict(speed=20.0, t_max=1.0)
    jit = JitController(slip_pi, params=[3000.0, 60000.0], state_size=1,
                        signal_names=("integral",))
    a = simulate(plant, road, jit, **kw)
    b = simulate(plant, road, SlipPI(3000.0, 60000.0), **kw)
    c = simulate(plant, road, JitController(slip_pi, params=[3000.0, 60000.0],
                                            signal_names=("integral",)), compiled=False, **kw)
    assert a.n_samples == b.n_samples == c.n_samples == 2000
    for k in b.signals:  # the same law, the same arithmetic: bit for bit
        assert np.array_equal(a[k], b[k]), k
        assert np.array_equal(a[k], c[k]), k
    assert a["ctrl.integral"][-1] > 0
    # it ran inside the compiled loop (specialised for its own spec type), not from Python
    import importlib

    loop = importlib.import_module("abslab.core.loop").run_loop_uncached
    assert any("JitSpec_slip_pi" in str(sig) for sig in loop.signatures)


def test_a_jit_controller_refuses_a_plain_function_and_a_short_state():
    with pytest.raises(TypeError, match=r"must be a numba\.njit function"):
        JitController(slip_pi.py_func)
    with pytest.raises(ValueError, match="state_size = 1: must hold the 2 signals"):
        JitController(slip_pi, state_size=1, signal_names=("a", "b"))

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import external
from abslab.core.fuzzy import Layout, firing, initial_theta, output, output_grid, to_simpful


def hand_network(x1, x2, ca, sa, cb, sb, f):
    """Eqs. (7)-(8) written out with loops."""
    num = den = 0.0
    for i in range(len(ca)):
        for j in range(len(cb)):
            w = math.exp(-(((x1 - ca[i]) / sa[i]) ** 2)) * math.exp(-(((x2 - cb[j]) / sb[j]) ** 2))
            num += w * f[i][j]
            den += w
    return num / den


def test_two_by_two_against_hand_computed_numbers():
    lay = Layout(2, 2)
    theta = np.array([-1.0, 1.0, 0.5, 2.0, 0.0, 3.0, 1.0, 1.0, 1.0, 2.0, 3.0, 4.0])
    x1, x2 = 0.0, 1.0
    # by hand: μA = [e^-4, e^-0.25], μB = [e^-1, e^-4]
    w = np.array([[math.exp(-5), math.exp(-8)], [math.exp(-1.25), math.exp(-4.25)]])
    expect = float((w * np.array([[1, 2], [3, 4]])).sum() / w.sum())
    tau, wbar = output(lay, theta, x1, x2)
    assert tau == pytest.approx(expect, rel=1e-13)
    assert tau == pytest.approx(0.923980 / 0.307842, abs=1e-5)  # sums worked by hand
    assert wbar.sum() == pytest.approx(1.0)
    assert np.allclose(wbar, w / w.sum(), rtol=1e-13)


@given(
    x1=st.floats(-3, 3), x2=st.floats(-3, 3),
    seed=st.integers(0, 2**31 - 1), i=st.integers(1, 5), j=st.integers(1, 5),
)
def test_output_equals_loop_formula(x1, x2, seed, i, j):
    rng = np.random.default_rng(seed)
    lay = Layout(i, j)
    theta = initial_theta(lay)
    ca, sa, cb, sb, f = lay.split(theta)
    ca += rng.normal(0, 0.2, i)
    sa[:] = rng.uniform(0.2, 2, i)
    sb[:] = rng.uniform(0.2, 2, j)
    f[:] = rng.normal(0, 3, (i, j))
    tau, _ = output(lay, theta, x1, x2)
    assert tau == pytest.approx(hand_network(x1, x2, ca, sa, cb, sb, f), rel=1e-9, abs=1e-12)
    assert float(output_grid(lay, theta, np.array([x1]), np.array([x2]))[0]) == pytest.approx(tau)


def test_far_inputs_do_not_divide_zero_by_zero():
    lay = Layout(3, 3)
    theta = initial_theta(lay, sigma=0.1)
    tau, wbar = output(lay, theta, 1e3, -1e3)
    assert math.isfinite(tau) and wbar.sum() == pytest.approx(1.0)
    # the nearest rule (largest c_A, smallest c_B) takes all the weight
    assert wbar[2, 0] == pytest.approx(1.0)


def test_layout_and_initial_parameters():
    lay = Layout(3, 3)
    th = initial_theta(lay)
    assert lay.size == 21 == th.size
    ca, sa, cb, sb, f = lay.split(th)
    assert np.allclose(ca, [-1, 0, 1]) and np.allclose(sa, 1.0) and np.all(f == 0)
    assert np.array_equal(cb, ca) and np.array_equal(sb, sa)
    assert lay.names()[:3] == ["cA0", "cA1", "cA2"] and lay.names()[-1] == "f2_2"
    _, a, b = firing(lay, th, 0.5, -0.5)
    assert np.allclose(a, [1.5, 0.5, -0.5]) and np.allclose(b, [0.5, -0.5, -1.5])
    with pytest.raises(ValueError, match="I = 0"):
        Layout(0, 3)


@pytest.mark.parametrize(("I", "J"), [(1, 1), (3, 3), (2, 5), (12, 12), (11, 1)])
def test_one_layout_for_python_compiled_names_and_history(I, J):
    from abslab.core.fuzzy import theta_offsets

    lay = Layout(I, J)
    o = lay.offsets
    assert tuple(theta_offsets(I, J)) == tuple(o)  # the compiled code's offsets
    assert (o.cA, o.sA, o.cB, o.sB, o.f, o.size) == (0, I, 2 * I, 2 * I + J, 2 * I + 2 * J,
                                                      2 * I + 2 * J + I * J)
    names = lay.names()
    assert len(names) == len(set(names)) == lay.size  # f1_10 and f11_0 no longer collide
    th = np.arange(float(lay.size))
    groups = lay.split(th)
    flat = np.concatenate([g.ravel() for g in groups])
    assert np.array_equal(flat, th)
    for name, value in zip(names, flat, strict=True):  # each name reads its own parameter
        if name.startswith("f"):
            i, j = map(int, name[1:].split("_"))
            assert groups[4][i, j] == value == th[o.f + i * J + j]
    # a history (samples x size) splits the same way, row by row
    hist = np.stack([th, th + 0.5])
    hs = lay.split(hist)
    assert hs[4].shape == (2, I, J) and np.array_equal(hs[4][1], groups[4] + 0.5)
    assert Layout.from_names([f"ctrl.{n}" for n in names] + ["ctrl.x1", "t"],
                             prefix="ctrl.") == lay
    with pytest.raises(ValueError, match="missing"):
        Layout.from_names(names[:-1])


def test_agrees_with_simpful_an_independent_ts_implementation():
    external.module("simpful")
    lay = Layout(3, 3)
    rng = np.random.default_rng(5)
    theta = initial_theta(lay)
    ca, sa, _, sb, f = lay.split(theta)
    ca += rng.normal(0, 0.1, 3)
    sa[:] = rng.uniform(0.5, 1.5, 3)
    sb[:] = rng.uniform(0.5, 1.5, 3)
    f[:] = rng.normal(0, 1, (3, 3))
    fs = to_simpful(lay, theta)  # simpful does the inference; our code only fills it in
    for x1, x2 in rng.uniform(-2, 2, (50, 2)):
        fs.set_variable("e", x1, verbose=False)
        fs.set_variable("de", x2, verbose=False)
        theirs = fs.Sugeno_inference(["u"], ignore_warnings=True)["u"]
        assert output(lay, theta, x1, x2)[0] == pytest.approx(theirs, rel=1e-10, abs=1e-12)


def test_a_run_keeps_theta_as_one_array_with_its_layout_in_the_manifest():
    from abslab.workflows.batch import _decimate
    from abslab.workflows.scenarios import get_scenario, run_scenario

    sc = get_scenario("paper")
    res = run_scenario(sc.model_copy(update={"sim": sc.sim.model_copy(update={"t_max": 0.05})}))
    theta = res.vectors["ctrl.theta"]
    meta = res.vector_layouts["ctrl.theta"]
    lay = Layout(meta["I"], meta["J"])
    assert meta["layout"] == "ts_network" and theta.shape == (res.n_samples, lay.size)
    # its columns are the signals of the same names, in θ order, and share their memory
    assert meta["columns"] == [f"ctrl.{n}" for n in lay.names()]
    for j, col in enumerate(meta["columns"]):
        assert np.shares_memory(res[col], theta) and np.array_equal(res[col], theta[:, j])
    # the layout travels in the manifest; the last row is the controller's θ after the run
    assert res.manifest()["vectors"]["ctrl.theta"] == meta
    # decimated by the batch runner, vector and columns stay one
    d = _decimate(res, 10)
    assert d.vectors["ctrl.theta"].shape[0] == len(d.t)
    assert np.shares_memory(d["ctrl.f1_1"], d.vectors["ctrl.theta"])

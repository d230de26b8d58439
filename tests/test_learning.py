import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from abslab.core.fuzzy import Layout, firing, initial_theta, output
from abslab.core.learning import COUNTER_NAMES, LearningLaw, learn_step, rates

LAY = Layout(3, 3)


def theta_example():
    th = initial_theta(LAY)
    _, sa, cb, sb, f = LAY.split(th)
    sa[:] = [0.8, 1.0, 1.3]
    sb[:] = [0.9, 1.1, 0.7]
    cb += [0.1, -0.2, 0.05]
    f[:] = np.arange(9).reshape(3, 3) * 0.1
    return th


def counts():
    return np.zeros(len(COUNTER_NAMES), dtype=np.int64)


@pytest.mark.parametrize("tau_c", [0.3, -0.02])
def test_paper_law_eqs_16_to_18(tau_c):
    law = LearningLaw(alpha=2.0)
    th = theta_example()
    x1, x2 = 0.37, -0.61
    d = rates(law, LAY, th, 2.0, x1, x2, 0.0, 0.0, tau_c, counts())
    ca, sa, cb, sb, _ = LAY.split(th)
    dca, dsa, dcb, dsb, df = LAY.split(d)
    sg = math.copysign(1.0, tau_c)
    for i in range(3):
        assert dca[i] == pytest.approx(-sa[i] / (sa[i] * sa[i]) * 2.0 * sg)       # (16)
        assert dsa[i] == pytest.approx(-(x1 - ca[i]) / (x1 - ca[i]) ** 2 * 2.0 * sg)  # (17)
        assert dcb[i] == pytest.approx(-1.0 / sb[i] * 2.0 * sg)
        assert dsb[i] == pytest.approx(-1.0 / (x2 - cb[i]) * 2.0 * sg)
    wbar, _, _ = firing(LAY, th, x1, x2)
    assert np.allclose(df, -wbar / np.sum(wbar**2) * 2.0 * sg)                    # (18)
    # the property the proof of Theorem 1 relies on: Σ ḟ_ij W̄_ij = −α sgn(τc)
    assert float((df * wbar).sum()) == pytest.approx(-2.0 * sg)


def test_follow_variant():
    law = LearningLaw(alpha=1.5, variant="follow", eps=1e-3)
    th = theta_example()
    x1, x2, dx1, dx2 = 0.2, 0.4, -3.0, 7.0
    d = rates(law, LAY, th, 1.5, x1, x2, dx1, dx2, -0.1, counts())
    ca, sa, cb, sb, _ = LAY.split(th)
    dca, dsa, dcb, dsb, df = LAY.split(d)
    assert np.all(dca == dx1) and np.all(dcb == dx2)
    assert np.allclose(dsa, -(sa**3) / ((x1 - ca) ** 2 + 1e-3) * 1.5 * -1.0)
    assert np.allclose(dsb, -(sb**3) / ((x2 - cb) ** 2 + 1e-3) * 1.5 * -1.0)
    wbar, _, _ = firing(LAY, th, x1, x2)
    assert np.allclose(df, wbar / np.sum(wbar**2) * 1.5)


def test_boundary_layer_and_sign():
    law = LearningLaw(alpha=1.0, boundary_layer=0.1)
    assert law.switching(0.05) == pytest.approx(0.5)
    assert law.switching(-3.0) == -1.0
    assert LearningLaw().switching(1e-9) == 1.0
    assert LearningLaw().switching(0.0) == 0.0


def test_input_exactly_on_a_centre_gives_finite_counted_updates():
    law = LearningLaw(alpha=1.0, eps=1e-3)
    th = initial_theta(LAY)  # centres at -1, 0, 1
    c = counts()
    d = rates(law, LAY, th, 1.0, 0.0, 1.0, 0.0, 0.0, 0.5, c)
    assert np.all(np.isfinite(d))
    assert c[COUNTER_NAMES.index("guard_x_c")] == 2  # x1 on c_A1 and x2 on c_B2
    dsa = LAY.split(d)[1]
    assert dsa[1] == pytest.approx(-1.0 / 1e-3)


def test_projection_keeps_bounds_and_counts():
    law = LearningLaw(alpha=50.0, sigma_min=0.2, B_sigma=2.0, B_c=1.5, B_f=0.01)
    th = initial_theta(LAY)
    c = counts()
    for _ in range(200):
        th, _ = learn_step(law, LAY, th, 50.0, 0.3, -0.2, 0.0, 0.0, 1.0, 0.01, c)
    ca, sa, cb, sb, f = LAY.split(th)
    assert np.all((sa >= 0.2) & (sa <= 2.0)) and np.all((sb >= 0.2) & (sb <= 2.0))
    assert np.all(np.abs(ca) <= 1.5) and np.all(np.abs(cb) <= 1.5)
    assert np.all(np.abs(f) <= 0.01)
    assert c[COUNTER_NAMES.index("proj_c")] > 0 and c[COUNTER_NAMES.index("proj_f")] > 0


def test_adaptive_alpha():
    law = LearningLaw(alpha=1.0, gamma=2.0, nu=0.5)
    _, a = learn_step(law, LAY, initial_theta(LAY), 1.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.01, counts())
    assert a == pytest.approx(1.0 + 0.01 * 2.0 * (0.3 - 0.5 * 1.0))


def test_learning_drives_network_output_by_minus_alpha_sign():
    # over one small step, τn changes by ≈ −α sgn(τc) Ts plus the premise terms of (23)
    law = LearningLaw(alpha=1.0)
    th = theta_example()
    x1, x2 = 0.3, 0.2
    t0, _ = output(LAY, th, x1, x2)
    new, _ = learn_step(law, LAY, th, 1.0, x1, x2, 0.0, 0.0, 0.4, 1e-6, counts())
    t1, _ = output(LAY, new, x1, x2)
    # consequent part alone is exactly −α Ts; the premise part is O(α Ts) too (eq. 23)
    f_only = th.copy()
    LAY.split(f_only)[4][:] = LAY.split(new)[4]
    tf, _ = output(LAY, f_only, x1, x2)
    assert (tf - t0) == pytest.approx(-1e-6, rel=1e-6)
    assert t1 != t0


@pytest.mark.parametrize(
    ("kw", "field"),
    [({"alpha": 0.0}, "learning.alpha"), ({"eps": -1.0}, "learning.eps"),
     ({"sigma_min": 1.0, "B_sigma": 0.5}, "learning.B_sigma"),
     ({"variant": "fast"}, "learning.variant")],
)
def test_law_validation(kw, field):
    with pytest.raises(ValueError, match=field):
        LearningLaw(**kw)


@given(x1=st.floats(-5, 5), x2=st.floats(-5, 5), tau_c=st.floats(-2, 2),
       variant=st.sampled_from(["paper", "follow"]), alpha=st.floats(0.01, 100))
def test_updates_always_finite_and_in_bounds(x1, x2, tau_c, variant, alpha):
    law = LearningLaw(alpha=alpha, variant=variant)
    th = initial_theta(LAY)
    c = counts()
    for _ in range(5):
        th, alpha = learn_step(law, LAY, th, alpha, x1, x2, 1.0, -1.0, tau_c, 5e-4, c)
    assert np.all(np.isfinite(th))
    sa = LAY.split(th)[1]
    assert np.all(sa >= law.sigma_min)

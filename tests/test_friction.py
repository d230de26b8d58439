import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from abslab.core.friction import Burckhardt, MagicFormula, RigCurve
from abslab.core.roads import PAPER_SURFACES, SURFACES, RoadProfile, get_surface
from abslab.errors import NoInteriorPeakError

BURCKHARDT_TABLE = {  # surface: (λ*, μ*) as printed in the reference table
    "burckhardt-dry-asphalt": (0.170, 1.170),
    "burckhardt-wet-asphalt": (0.131, 0.801),
    "burckhardt-dry-concrete": (0.160, 1.090),
    "burckhardt-dry-cobblestone": (0.400, 1.000),
    "burckhardt-wet-cobblestone": (0.140, 0.380),
    "burckhardt-snow": (0.060, 0.190),
}


@pytest.mark.parametrize("name", sorted(BURCKHARDT_TABLE))
def test_burckhardt_peak_matches_closed_form(name):
    c = get_surface(name).curve
    assert isinstance(c, Burckhardt)
    closed = math.log(c.c1 * c.c2 / c.c3) / c.c2
    lam, mu = c.peak
    assert lam == pytest.approx(closed, abs=1e-7)
    assert mu == pytest.approx(c.c1 * (1 - math.exp(-c.c2 * closed)) - c.c3 * closed, abs=1e-12)
    # and against the reference table's rounded figures
    assert lam == pytest.approx(BURCKHARDT_TABLE[name][0], abs=6e-4)
    assert mu == pytest.approx(BURCKHARDT_TABLE[name][1], abs=6e-4)


@pytest.mark.parametrize("b", [4.0, 5.0, 12.0])
def test_magic_formula_peak_closed_form_for_c2_e1(b):
    # with C = 2, E = 1 the argument is arctan(Bλ), so the peak is at arctan(Bλ*) = 1
    c = MagicFormula(B=b, C=2.0, D=0.3, E=1.0)
    lam, mu = c.peak
    assert lam == pytest.approx(math.tan(1.0) / b, abs=1e-7)
    assert mu == pytest.approx(0.3, abs=1e-12)


def test_rig_curve_peak_is_the_interior_one():
    lam, mu = RigCurve().peak
    assert lam == pytest.approx(0.1874, abs=5e-4)
    assert mu == pytest.approx(0.3954, abs=5e-4)
    # the curve dips after the peak and rises again towards λ = 1, above the interior peak:
    # a global arg-max over [0, 1] would pick λ = 1, which is why the search stops at 0.6
    assert RigCurve().mu(0.5) < mu < RigCurve().mu(1.0)


def test_monotone_ice_has_no_peak():
    with pytest.raises(NoInteriorPeakError, match="no interior peak"):
        _ = get_surface("burckhardt-ice").curve.peak


def test_paper_surfaces_have_peaks_in_order():
    refs = [get_surface(n).curve.peak[0] for n in PAPER_SURFACES]
    assert refs == pytest.approx([math.tan(1) / 4, math.tan(1) / 5, 0.1802], abs=1e-3)


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_vectorized_equals_scalar(name):
    c = get_surface(name).curve
    lam = np.linspace(0, 1, 37)
    vec = np.asarray(c.mu(lam))
    assert vec.shape == lam.shape
    assert np.array_equal(vec, np.array([c.mu(float(x)) for x in lam]))
    assert c.mu(0.0) == pytest.approx(0.0, abs=1e-12)


@given(st.sampled_from(sorted(SURFACES)), st.floats(0.005, 0.995))
def test_slope_matches_central_difference(name, lam):
    c = get_surface(name).curve
    h = 1e-6
    fd = (c.mu(lam + h) - c.mu(lam - h)) / (2 * h)
    assert c.dmu(lam) == pytest.approx(fd, rel=1e-4, abs=1e-5)


def test_slip_is_clipped_to_unit_interval():
    c = RigCurve()
    assert c.mu(-0.5) == c.mu(0.0)
    assert c.mu(1.7) == c.mu(1.0)


def test_road_profile_by_time_and_distance():
    road = RoadProfile(("rough-ice", "compact-snow", "dry-asphalt"), (0.0, 0.5, 1.0))
    assert [road.segment_at(t, 0.0) for t in (0.0, 0.4999, 0.5, 0.99, 1.0, 7.0)] == [
        0, 0, 1, 1, 2, 2]
    road_d = RoadProfile(("rig", "mf-snow"), (0.0, 10.0), by="distance")
    assert road_d.segment_at(100.0, 9.99) == 0
    assert road_d.segment_at(0.0, 10.0) == 1
    assert road.references[1] == pytest.approx(get_surface("compact-snow").curve.peak[0])
    fixed = RoadProfile.constant("rig", slip_ref=0.12)
    assert fixed.references == (0.12,)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"names": ("rig",), "starts": (0.3,)}, r"segments\[0\].start = 0.3"),
        ({"names": ("rig", "rig"), "starts": (0.0, 0.0)}, r"segments\[1\].start"),
        ({"names": ("nope",), "starts": (0.0,)}, "unknown surface"),
        ({"names": ("rig",), "starts": (0.0,), "slip_ref": 1.2}, r"slip_ref = 1.2.*\(0, 1\)"),
        ({"names": ("burckhardt-ice",), "starts": (0.0,)}, "no interior peak"),
    ],
)
def test_road_profile_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RoadProfile(**kwargs)


def test_an_unknown_curve_kind_gives_nan_not_another_curve():
    # the compiled μ(λ) has no default branch: a kind nobody defined fails the run
    # (non-finite state) instead of being evaluated as the magic formula
    import math

    from abslab.core.friction import dmu_scalar, mu_scalar
    from abslab.core.kinds import CurveKind

    cp = (10.0, 1.9, 1.0, 0.97, 0.0, 0.0)
    unknown = max(CurveKind) + 1
    assert math.isnan(mu_scalar(unknown, cp, 0.1)) and math.isnan(dmu_scalar(unknown, cp, 0.1))
    assert math.isfinite(mu_scalar(int(CurveKind.MAGIC), cp, 0.1))


# independent formulas, written from each curve's documented equation (NumPy, not abslab's)
_FORMULAS = {
    "RigCurve": lambda c, lam: (c.w4 * lam**c.p / (c.a + lam**c.p) + c.w3 * lam**3
                                + c.w2 * lam**2 + c.w1 * lam),
    "Burckhardt": lambda c, lam: c.c1 * (1 - np.exp(-c.c2 * lam)) - c.c3 * lam,
    "MagicFormula": lambda c, lam: c.D * np.sin(c.C * np.arctan(
        c.B * lam - c.E * (c.B * lam - np.arctan(c.B * lam)))),
}


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_every_curve_kind_through_the_compiled_path_matches_its_formula(name):
    from abslab.core.friction import CURVES
    from abslab.core.kinds import CurveKind
    from abslab.core.plants import QuarterCar

    curve = SURFACES[name].curve
    assert {type(s.curve).__name__ for s in SURFACES.values()} == set(_FORMULAS)
    # every built-in curve kind has its independent formula here
    assert {e.model.__name__ for e in CURVES.values() if e.builtin} == set(_FORMULAS)
    assert len({s.curve.kind for s in SURFACES.values()}) == len(CurveKind)
    lam = np.linspace(0.0, 1.0, 201)
    exact = _FORMULAS[type(curve).__name__](curve, lam)
    assert np.allclose(curve.mu(lam), exact, rtol=1e-12, atol=1e-14)
    # and inside the plant's compiled forces, the path the loop takes
    qc = QuarterCar()
    for lam0 in (0.05, 0.2, 0.7):
        x = qc.initial_state(20.0, lam0)
        _, mu, _, _ = qc.forces(x, curve)
        assert mu == pytest.approx(float(_FORMULAS[type(curve).__name__](curve, lam0)),
                                   rel=1e-9)


@pytest.fixture
def toy_curve():
    """The toy curve and its surface, registered as its module does, removed afterwards."""
    import importlib
    import sys

    from abslab.core.friction import unregister_curve
    from abslab.core.roads import unregister_surface

    mod = importlib.import_module("toy_curve")
    try:
        yield mod
    finally:
        unregister_surface(mod.SURFACE.name)
        unregister_curve(mod.RationalCurve)
        sys.modules.pop("toy_curve", None)


def test_a_registered_curve_runs_through_the_compiled_loop_like_a_built_in_one(toy_curve):
    from abslab.core.friction import CURVES, USER_CURVE_KIND_BASE, curve_entry
    from abslab.core.plants import QuarterCar
    from abslab.workflows.batch import scenario_key
    from abslab.workflows.config import scenario_from_dict, set_dotted
    from abslab.workflows.scenarios import builtin_dict, run_scenario

    RationalCurve = toy_curve.RationalCurve

    curve = toy_curve.SURFACE.curve
    assert toy_curve.KIND >= USER_CURVE_KIND_BASE and RationalCurve.kind == toy_curve.KIND
    assert curve_entry(toy_curve.KIND).model is RationalCurve
    assert not CURVES[toy_curve.KIND].builtin
    lam = np.linspace(0.0, 1.0, 201)
    k, lp = curve.k, curve.lp
    exact = k * lam / (1 + (lam / lp) ** 2)
    assert np.allclose(curve.mu(lam), exact, rtol=1e-13, atol=1e-15)
    assert np.allclose(curve.dmu(lam), k * (1 - (lam / lp) ** 2) / (1 + (lam / lp) ** 2) ** 2,
                       rtol=1e-12, atol=1e-14)
    lam_star, mu_star = curve.peak  # the analytic peak
    assert lam_star == pytest.approx(lp, abs=1e-8) and mu_star == pytest.approx(k * lp / 2)
    # inside the plant's compiled forces, and a whole closed-loop run from a scenario file's
    # dict, mixing it with a built-in curve on one road
    _, mu, _, _ = QuarterCar().forces(QuarterCar().initial_state(20.0, 0.2), curve)
    assert mu == pytest.approx(k * 0.2 / (1 + (0.2 / lp) ** 2), rel=1e-9)
    d = builtin_dict("stop-20-dry-asphalt")
    set_dotted(d, "road.segments", [{"surface": "toy-sharp-ice", "start": 0.0},
                                    {"surface": "dry-asphalt", "start": 0.5}])
    set_dotted(d, "sim.t_max", 1.0)
    sc = scenario_from_dict(d)
    res = run_scenario(sc)
    assert res.status in ("terminated", "truncated")
    seg = np.asarray(res["surface"])
    on_toy = seg == 0
    assert on_toy.sum() > 100 and (~on_toy).sum() > 100
    slip, mu_rec = np.asarray(res["slip"])[on_toy], np.asarray(res["mu"])[on_toy]
    assert np.allclose(mu_rec, k * slip / (1 + (slip / lp) ** 2), rtol=1e-9, atol=1e-12)
    # the reference follows the registered curve's own peak
    assert np.allclose(np.asarray(res["slip_ref"])[on_toy], lam_star)
    # a run key covers the registered curve: changing its parameters changes the key
    key = scenario_key(sc)
    from abslab.core.roads import SURFACES, Surface

    old = SURFACES["toy-sharp-ice"]
    SURFACES["toy-sharp-ice"] = Surface(old.name, RationalCurve(k=10.0, lp=0.07), old.source)
    try:
        assert scenario_key(sc) != key
    finally:
        SURFACES["toy-sharp-ice"] = old


def test_curve_registration_refuses_what_it_cannot_run():
    from typing import ClassVar

    from abslab.core.friction import (
        FrictionCurve,
        MagicFormula,
        register_curve,
        unregister_curve,
    )
    from abslab.core.roads import Surface, register_surface, unregister_surface

    class NoFields(FrictionCurve):
        fields: ClassVar[tuple[str, ...]] = ()
        amplitude_fields: ClassVar[tuple[str, ...]] = ()

    with pytest.raises(ValueError, match=r"NoFields.fields = \(\): 1 to 6"):
        register_curve(NoFields, lambda cp, lam: lam, lambda cp, lam: 1.0)
    with pytest.raises(ValueError, match="registered already"):
        register_curve(MagicFormula, lambda cp, lam: lam, lambda cp, lam: 1.0)
    with pytest.raises(TypeError, match="not a FrictionCurve subclass"):
        register_curve(dict, lambda cp, lam: lam, lambda cp, lam: 1.0)
    with pytest.raises(ValueError, match="built in"):
        unregister_curve(MagicFormula)
    with pytest.raises(ValueError, match="exists already"):
        register_surface(Surface("dry-asphalt", MagicFormula(B=1, C=1, D=1, E=0), "x"))
    with pytest.raises(ValueError, match="built in"):
        unregister_surface("dry-asphalt")

    class Linear(FrictionCurve):
        fields: ClassVar[tuple[str, ...]] = ("a",)
        amplitude_fields: ClassVar[tuple[str, ...]] = ("a",)
        a: float = 1.0

    # functions numba cannot compile for (params, lam) -> float: refused, nothing registered
    with pytest.raises(Exception, match=r"(?i)typing|unknown|invalid|cannot"):
        register_curve(Linear, lambda cp, lam: cp.no_such_field * lam, lambda cp, lam: 1.0)
    assert "kind" not in Linear.__dict__
    kind = register_curve(Linear, lambda cp, lam: cp[0] * lam, lambda cp, lam: cp[0])
    try:
        assert Linear(a=2.0).mu(0.25) == 0.5 and Linear(a=2.0).dmu(0.3) == 2.0
    finally:
        unregister_curve(Linear)
    # once removed, its kind is unknown: NaN in the compiled path, not another curve
    assert math.isnan(Linear(a=2.0).mu(0.25)) and kind not in __import__(
        "abslab.core.friction", fromlist=["CURVES"]).CURVES


def test_the_realistic_surface_set_makes_locking_cost_grip():
    from abslab.core.roads import SURFACE_SETS

    paper, realistic = SURFACE_SETS["paper"][0], SURFACE_SETS["realistic"][0]
    ratio = {n: float(get_surface(n).curve.mu(1.0)) / get_surface(n).curve.peak[1]
             for n in (*paper, *realistic)}
    # the paper's curves are flat-topped: a locked wheel keeps 91 % or more of the peak on
    # three of four; every realistic curve loses a third or more when locked
    assert sum(ratio[n] > 0.9 for n in paper) >= 3
    assert all(ratio[n] <= 0.69 for n in realistic), ratio
    # the peaked ice: Burckhardt's closed-form peak, at a few per cent of slip
    ice = get_surface("ice-peaked").curve
    closed = math.log(ice.c1 * ice.c2 / ice.c3) / ice.c2
    assert ice.peak[0] == pytest.approx(closed, abs=1e-7) == pytest.approx(0.0221, abs=1e-4)
    assert ratio["ice-peaked"] == pytest.approx(0.656, abs=1e-3)
    # the sharp magic-formula curves: the peaks and locked-wheel shares their entries state
    for name, lam_star, share in (("mf-dry-sharp", 0.082, 0.65), ("mf-ice-sharp", 0.033, 0.27)):
        assert get_surface(name).curve.peak[0] == pytest.approx(lam_star, abs=1e-3)
        assert ratio[name] == pytest.approx(share, abs=0.01)
    # and the realistic set's peaks are lower than the paper's, surface for surface
    assert max(get_surface(n).curve.peak[0] for n in realistic) < 0.18
    assert SURFACE_SETS["realistic"][1] == ("burckhardt-dry-asphalt", "ice-peaked")


def test_the_standard_tests_of_each_set():
    from abslab.errors import ConfigError
    from abslab.workflows.standard import standard_tests

    paper, realistic, car, every = (standard_tests(), standard_tests("realistic"),
                                    standard_tests("car"), standard_tests(None))
    # the realistic set: 6 surfaces × 2 speeds, 2 μ-jumps and 3 rough roads (issue 34); the
    # car's: its stops, μ-jumps, split μ held, hands loose (issue 35) and corrected, the turn
    assert len(paper) == 10 and len(realistic) == 17 and len(car) == 13
    assert sum(1 for t in realistic.values() if t["road"].get("profile")) == 3
    assert every == paper | realistic | car
    assert "mujump-high-low" in paper and "mujump-high-low-realistic" in realistic
    assert realistic["mujump-low-high-realistic"]["road"]["segments"][0]["surface"] == (
        "ice-peaked")
    with pytest.raises(ConfigError, match="surfaces = 'wet': must be one of paper, realistic, car"):
        standard_tests("wet")

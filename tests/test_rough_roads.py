"""Rough roads (issue 34, item 5): ISO 8608 profiles, a washboard and the vertical model.

Checked: the generated profile's PSD against its ISO 8608 class over the standard's band
(octave by octave, Welch's estimate); the vertical model's free response against the
analytic modal solution of the undamped two-mass system (bounce 1.29 Hz, wheel hop 13.3 Hz);
a smooth road keeps the static load (bit for bit: the vertical model is not even called);
the wheel leaves the ground on a washboard at wheel hop and the run still stops; bad profiles
and plants without a vertical model are refused in one line.
"""

import itertools
import math

import numpy as np
import pytest
from scipy.signal import welch

from abslab.core.elevation import ISO8608_CLASSES, N_MAX, N_MIN, ElevationProfile, iso8608_psd
from abslab.core.plants import QuarterCar
from abslab.core.plants.core import StateSlot
from abslab.core.plants.quarter_car import QuarterCarParams, qc_vertical
from abslab.core.roads import RoadProfile
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import run_scenario
from abslab.workflows.standard import configured, standard_tests

TEST = standard_tests("realistic")["stop-100-burckhardt-dry-asphalt"]


@pytest.mark.parametrize("road_class", ["B", "C"])
def test_the_profile_psd_is_its_iso8608_class_over_the_band(road_class):
    prof = ElevationProfile(kind="iso8608", road_class=road_class, length=4000.0, dx=0.02)
    z = prof.samples(seed=3)
    f, pxx = welch(z, fs=1.0 / prof.dx, nperseg=16384)  # 0.003 cycle/m resolution
    edges = N_MIN * 2.0 ** np.arange(0, 9)  # octaves from 0.011 to 2.8 cycles/m
    for lo, hi in itertools.pairwise(edges):
        band = (f >= lo) & (f < hi)
        got = np.trapezoid(pxx[band], f[band])
        want = np.trapezoid(iso8608_psd(ISO8608_CLASSES[road_class], f[band]), f[band])
        # documented tolerance: ±15 % per octave (one 4 km profile; measured within 8 %, in
        # the lowest octave, where Welch's window leaks; the others within 2 %)
        assert got == pytest.approx(want, rel=0.15), (lo, hi)
    # nothing outside the band, and a seed of its own
    assert np.mean(pxx[f > 1.2 * N_MAX]) < 1e-3 * iso8608_psd(ISO8608_CLASSES[road_class],
                                                              N_MAX)
    assert not np.array_equal(z, prof.samples(seed=4))
    assert np.array_equal(z, prof.samples(seed=3))


def _modes(p: QuarterCarParams) -> tuple[np.ndarray, np.ndarray]:
    """The undamped two-mass system's natural frequencies [rad/s] and mode shapes."""
    ms, mu = p.m - p.unsprung_mass, p.unsprung_mass
    k = np.array([[p.k_suspension, -p.k_suspension],
                  [-p.k_suspension, p.k_suspension + p.k_tyre]])
    w2, vecs = np.linalg.eig(np.diag([1 / ms, 1 / mu]) @ k)
    order = np.argsort(w2)
    return np.sqrt(w2[order]), vecs[:, order]


def test_the_free_response_is_the_analytic_modal_one():
    p = QuarterCarParams(c_suspension=0.0)
    car = QuarterCar(params=p).kernel.params
    omega, shapes = _modes(p)
    bounce, hop = omega / (2 * math.pi)
    assert 1.0 < bounce < 1.5 and 10.0 < hop < 15.0  # the reference's bands
    assert bounce == pytest.approx(1.29, abs=0.01) and hop == pytest.approx(13.3, abs=0.1)
    road = RoadProfile.constant("burckhardt-dry-asphalt").kernel()._replace(
        elevation=np.zeros(100), elevation_dx=0.1)  # flat, but the model runs
    x = np.zeros(len(StateSlot))
    x0 = np.array([0.01, -0.002])  # body 10 mm up, hub 2 mm down, at rest
    x[StateSlot.BODY_Z], x[StateSlot.HUB_Z] = x0
    amp = np.linalg.solve(shapes, x0)  # modal amplitudes (no initial speeds: cosines)
    ts = 5e-4
    worst = 0.0
    for k in range(1, 4001):  # 2 s
        qc_vertical(car, road, x, 0.0, ts, 4)
        expect = shapes @ (amp * np.cos(omega * k * ts))
        worst = max(worst, float(np.max(np.abs(x[[StateSlot.BODY_Z, StateSlot.HUB_Z]]
                                                - expect))))
    assert worst < 1e-7  # m: RK4 at 0.125 ms against the exact solution (10 mm amplitude)
    load = p.k_tyre * (-x[StateSlot.HUB_Z]) / (p.m * 9.81)
    assert x[StateSlot.LOAD] == pytest.approx(load, rel=1e-9)


def test_a_smooth_road_keeps_the_static_load_and_a_rough_one_varies_it():
    smooth = run_scenario(configured(TEST, controller="pid"))
    assert np.all(smooth["Fn"] == smooth["Fn"][0])
    assert np.all(smooth.final_state[StateSlot.BODY_Z:] == 0.0)
    d = configured(standard_tests("realistic")["rough-c-100-burckhardt-wet-asphalt"],
                   controller="pid")
    rough = run_scenario(d)
    assert rough.status == "terminated"
    fn = rough["Fn"]
    assert fn.std() > 0.05 * fn.mean() and fn.min() > 0.0


def test_on_a_washboard_at_wheel_hop_the_wheel_leaves_the_ground_and_the_car_stops():
    d = configured(standard_tests("realistic")["washboard-20-burckhardt-dry-asphalt"],
                   controller="pid")
    r = run_scenario(d)
    assert r.status == "terminated", r.reason
    airborne = r["Fn"] == 0.0
    assert airborne.any() and airborne.mean() < 0.5
    smooth = run_scenario(configured(standard_tests("realistic")[
        "stop-20-burckhardt-dry-asphalt"], controller="pid"))
    assert r.stop_distance > smooth.stop_distance  # grip lost while the wheel is in the air


def test_bad_profiles_and_plants_without_a_vertical_model_are_refused():
    d = configured(TEST, controller="pid")
    d["road"]["profile"] = {"kind": "iso8608"}
    with pytest.raises(ConfigError, match=r"road.profile.*class: a iso8608 profile needs it"):
        scenario_from_dict(d)
    d["road"]["profile"] = {"kind": "washboard", "wavelength": 1.0, "amplitude": 0.01,
                            "class": "B"}
    with pytest.raises(ConfigError, match=r"class = 'B': not a field of a washboard profile"):
        scenario_from_dict(d)
    d["road"]["profile"] = {"kind": "iso8608", "class": "F"}
    with pytest.raises(ConfigError, match=r"road\.profile"):
        scenario_from_dict(d)
    rig = configured(TEST, controller="pid", plant="inteco")
    rig["road"]["profile"] = {"kind": "iso8608", "class": "B"}
    with pytest.raises(ConfigError, match="a rough road needs a vertical model"):
        scenario_from_dict(rig)
    with pytest.raises(ConfigError, match="rough-road test: it runs on the quarter car"):
        configured(standard_tests("realistic")["rough-b-100-burckhardt-dry-asphalt"],
                   controller="pid", plant="inteco")


def test_relaxation_and_a_rough_road_together_down_to_standstill():
    # the production hardware's tyre on the washboard: airborne at low speed, where the
    # carcass damper divides its force by the load (which is then zero)
    d = configured(standard_tests("realistic")["washboard-20-burckhardt-dry-asphalt"],
                   controller="pid", hardware="production")
    d["sim"]["v_stop"] = 0.05
    plant = QuarterCar(params=QuarterCarParams(relaxation_length=0.15))
    curve = RoadProfile.constant("burckhardt-dry-asphalt").surfaces[0].curve
    x = plant.initial_state(2.0, 0.1)
    x[StateSlot.LOAD] = -1.0  # the wheel in the air at 2 m/s
    lam, mu, fz, fx = plant.forces(x, curve)
    assert (fz, fx, mu) == (0.0, 0.0, 0.0) and lam == pytest.approx(0.1)
    r = run_scenario(d)
    assert r.status == "terminated", r.reason
    assert np.all(np.isfinite(r["mu"])) and np.all(np.isfinite(r["Ft"]))
    assert (r["Fn"] == 0.0).any()

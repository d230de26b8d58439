"""The two-track vehicle against textbook results: locked stop, load transfer, steady yaw rate.

Open loop (the plant's own RK4 over one sample, called directly, with fixed torques) and
closed loop (four wheel channels through ``simulate``).
"""

from __future__ import annotations

import numpy as np
import pytest

from abslab.core.controllers import Constant
from abslab.core.loop import simulate
from abslab.core.plants import Vehicle, VehicleParams
from abslab.core.plants.actuators import new_drive
from abslab.core.plants.vehicle import (
    VehicleSlot,
    WheelRoad,
    vehicle_advance,
    vehicle_deriv,
    wheel_slots,
)
from abslab.core.roads import RoadProfile
from abslab.errors import ConfigError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import run_scenario

G = 9.81
TS = 5e-4


def open_loop(car, road, x, torques, t_end, substeps=4):
    """Advance ``x`` in place with fixed brake torques (ideal actuator) for ``t_end`` s."""
    k, rk = car.kernel, road.kernel()
    drive = new_drive(0.0, 4)
    for c in range(4):
        drive[c, 0] = torques[c]
        x[wheel_slots(k.params, c)[1]] = torques[c]
    out = np.zeros((4, 4))
    for _ in range(round(t_end / TS)):
        vehicle_advance(k, rk, 0, x, drive, TS, substeps, out)
    return out


def _road(left, right):
    """The road under the car for :func:`vehicle_deriv`: two curves, no height."""
    return WheelRoad(left.kernel(), right.kernel(), 1.0, 1.0, np.zeros(0), 1.0)


def test_four_locked_wheels_stop_as_the_point_mass_with_drag_and_rolling_resistance():
    # the similarity tyre slides at the road's own μ(1) (the Magic Formula's at its own)
    car = Vehicle("bmw-320i", actuator="torque")
    road = RoadProfile.constant("dry-asphalt")
    res = simulate(car, road, Constant(3000.0), speed=25.0, t_max=10.0, v_stop=0.5)
    mu1 = float(road.surfaces[0].curve.mu(1.0))
    p = car.params
    k = 0.5 * p.rho * p.CdA / p.m  # v' = -(mu1 g + C_rr g + k v²): solved in closed form
    c = (mu1 + p.C_rr) * G
    expect = np.log((c + k * 25.0 ** 2) / (c + k * 0.5 ** 2)) / (2 * k)
    # the wheels lock within a few samples; the distance they roll before is the difference
    assert res.stop_distance == pytest.approx(expect, rel=5e-3)
    assert all((res[f"slip.{w}"][200:] > 0.999).all() for w in car.wheel_names)


@pytest.mark.parametrize(("params", "settle"), [("bmw-320i", 1.0), ("sedan", 3.0)])
def test_the_load_transfer_in_a_steady_deceleration_is_m_a_h_over_l(params, settle):
    # the quasi-static transfer (bmw-320i) and the suspension's (sedan: its loads from the
    # tyres' deflections) once the body has settled in pitch
    car = Vehicle(params, actuator="torque")
    road = RoadProfile.constant("dry-asphalt")
    x = car.initial_state(25.0)
    p = car.params
    out = open_loop(car, road, x, (500.0, 500.0, 300.0, 300.0), settle)
    a = -x[VehicleSlot.AX]  # the lagged deceleration, settled after 20 time constants
    L = p.a + p.b
    front = out[0, 2] + out[1, 2]
    assert a > 2.0
    assert front == pytest.approx(p.m * G * p.b / L + p.m * a * p.h / L, rel=1e-3)
    assert out[2, 2] + out[3, 2] == pytest.approx(p.m * G * p.a / L - p.m * a * p.h / L,
                                                  rel=1e-3)
    # straight ahead: no yaw, no side slip, left and right alike
    assert abs(x[VehicleSlot.YAW_RATE]) < 1e-9 and abs(x[VehicleSlot.VY]) < 1e-9
    assert out[0, 2] == pytest.approx(out[1, 2], rel=1e-12)


def test_the_steady_yaw_rate_is_the_linear_single_track_models():
    # small steer, no brake: r = v δ / (L + K v²), K = m_f/C_f − m_r/C_r, C = κ μ'(0) Fz
    road = RoadProfile.constant("dry-asphalt")
    slope = float(road.surfaces[0].curve.mu(1e-4)) / 1e-4
    for v in (10.0, 20.0):
        # a softer front than the default (one κ for both axles: neutral steer, K = 0)
        car = Vehicle(VehicleParams(steer=0.01, CdA=0.0, C_rr=0.0, h=0.0, kappa_f=0.5,
                                    kappa_r=0.75), actuator="torque")
        p = car.params
        x = car.initial_state(v)
        open_loop(car, road, x, (0.0, 0.0, 0.0, 0.0), 4.0)
        L = p.a + p.b
        m_f, m_r = p.m * p.b / L, p.m * p.a / L
        K = m_f / (p.kappa_f * slope * m_f * G) - m_r / (p.kappa_r * slope * m_r * G)
        v_now = float(np.hypot(x[VehicleSlot.VX], x[VehicleSlot.VY]))
        expect = v_now * p.steer / (L + K * v_now ** 2)
        assert K > 0  # it understeers
        assert x[VehicleSlot.YAW_RATE] == pytest.approx(expect, rel=0.02), v
        assert x[VehicleSlot.HEADING] > 0 and x[VehicleSlot.Y] > 0  # steered left, went left


def test_it_is_a_plant_kind_with_four_channels():
    sc = scenario_from_dict({
        "name": "v", "plant": {"kind": "vehicle", "actuator": "torque"},
        "road": {"segments": [{"surface": "dry-asphalt"}]},
        "controller": {"kind": "constant", "value": 0.0},
        "initial": {"speed": 20.0}, "sim": {"t_max": 0.2}})
    res = run_scenario(sc)
    assert {f"slip.{w}" for w in ("fl", "fr", "rl", "rr")} <= set(res.signals)
    assert res["v_car"][-1] < 20.0
    with pytest.raises(ConfigError, match=r"plant.params.steer = 1.0"):
        VehicleParams(steer=1.0)


def test_locked_wheels_at_a_slip_angle_brake_against_the_velocity_at_mu_1():
    # combined slip: a sliding tyre's force opposes its velocity, at μ(1), whatever κ is
    car = Vehicle(VehicleParams(CdA=0.0, C_rr=0.0, kappa_f=0.5, kappa_r=0.75),
                  actuator="torque")
    road = RoadProfile.constant("dry-asphalt")
    curve = road.surfaces[0].curve
    x = car.initial_state(20.0)
    x[VehicleSlot.VY] = 3.0
    drive = new_drive(3000.0, 4)
    for c in range(4):
        i_w, i_t, _ = wheel_slots(car.kernel.params, c)
        x[i_w], x[i_t] = 0.0, 3000.0
    dx, out = np.zeros_like(x), np.zeros((4, 4))
    vehicle_deriv(car.kernel, _road(curve, curve), drive, x, dx, out,
                  True)
    speed = float(np.hypot(20.0, 3.0))
    mu1 = float(curve.mu(1.0))
    assert dx[VehicleSlot.VX] == pytest.approx(-mu1 * G * 20.0 / speed, rel=1e-9)
    assert dx[VehicleSlot.VY] == pytest.approx(-mu1 * G * 3.0 / speed, rel=1e-9)
    # a rolling wheel at a slip angle corners with κ: with the front axle softer, the rear
    # gives the restoring yaw moment
    x = car.initial_state(20.0)
    x[VehicleSlot.VY] = 0.2
    vehicle_deriv(car.kernel, _road(curve, curve), new_drive(0.0, 4), x,
                  dx, out, True)
    assert dx[VehicleSlot.VY] < 0 and dx[VehicleSlot.YAW_RATE] > 0


def test_split_mu_yaws_the_car_towards_the_high_mu_side():
    # four locked wheels, dry asphalt under the left wheels, ice under the right: the yaw
    # acceleration is the braking forces' moment, Σ −y_i Fx_i / I_z, at the static loads
    car = Vehicle(VehicleParams(CdA=0.0, C_rr=0.0), actuator="torque")
    dry, ice = (RoadProfile.constant(n).surfaces[0].curve for n in ("dry-asphalt", "mf-ice"))
    x = car.initial_state(20.0)
    for c in range(4):
        i_w, i_t, _ = wheel_slots(car.kernel.params, c)
        x[i_w], x[i_t] = 0.0, 3000.0
    dx, out = np.zeros_like(x), np.zeros((4, 4))
    vehicle_deriv(car.kernel, _road(dry, ice), new_drive(3000.0, 4), x,
                  dx, out, True)
    p = car.params
    dmu = float(dry.mu(1.0)) - float(ice.mu(1.0))
    expect = (0.5 * p.t_f * dmu * car.static_load(0)
              + 0.5 * p.t_r * dmu * car.static_load(2)) / p.I_z
    assert dx[VehicleSlot.YAW_RATE] == pytest.approx(expect, rel=1e-9)
    assert expect > 0  # towards the left, the high-μ side
    assert out[0, 1] == pytest.approx(float(dry.mu(1.0))) and out[1, 1] == pytest.approx(
        float(ice.mu(1.0)))


def test_a_split_mu_road_from_a_scenario():
    sc = scenario_from_dict({
        "name": "split", "plant": {"kind": "vehicle", "actuator": "torque"},
        "road": {"segments": [{"surface": "dry-asphalt", "right": "mf-ice"}]},
        "controller": {"kind": "constant", "value": 0.0},
        "initial": {"speed": 20.0}, "sim": {"t_max": 0.05}})
    res = run_scenario(sc)
    dry, ice = (RoadProfile.constant(n).references[0] for n in ("dry-asphalt", "mf-ice"))
    # each wheel's oracle reference is its own side's peak slip
    assert np.all(res["slip_ref.fl"] == dry) and np.all(res["slip_ref.rl"] == dry)
    assert np.all(res["slip_ref.fr"] == ice) and np.all(res["slip_ref.rr"] == ice)
    # a one-wheel plant has no right side: refused, not run on the left side without a word
    # (issue 33)
    with pytest.raises(ConfigError, match=r"road.segments\[0\].right = 'mf-ice': split μ "
                                          r"needs a plant with left and right wheels"):
        scenario_from_dict(sc.model_dump() | {"plant": {"kind": "quarter_car"}})
    with pytest.raises(ConfigError, match=r"road: 2 right sides for 1 segments"):
        RoadProfile(("dry-asphalt",), (0.0,), right=("mf-ice", None))
    with pytest.raises(ConfigError, match=r"surface = 'nowhere': unknown surface"):
        RoadProfile(("dry-asphalt",), (0.0,), right=("nowhere",))


def test_the_body_signals_are_recorded_as_the_state_goes():
    from abslab.core.plants.vehicle import BODY_SIGNALS, vehicle_body_slot

    # each recorded body signal is read from its own state slot
    k = Vehicle().kernel.params
    assert [vehicle_body_slot(k, j) for j in range(len(BODY_SIGNALS))] == [
        VehicleSlot[n.upper()] for n in BODY_SIGNALS]
    car = Vehicle(VehicleParams(steer=0.03), actuator="torque")
    road = RoadProfile.constant("dry-asphalt")
    res = simulate(car, road, Constant(0.0), speed=20.0, t_max=1.0, v_stop=0.5)
    x = car.initial_state(20.0)
    n = res.n_samples
    open_loop(car, road, x, (0.0, 0.0, 0.0, 0.0), (n - 1) * TS)  # to the last row's start
    # the driver's view of a straight path, set at each sample's start: the offset is y,
    # the heading relative to the path the heading
    x[VehicleSlot.PATH_OFFSET], x[VehicleSlot.PATH_HEADING] = x[VehicleSlot.Y], x[
        VehicleSlot.HEADING]
    for name in BODY_SIGNALS:
        assert res[name][-1] == pytest.approx(x[VehicleSlot[name.upper()]], rel=1e-9,
                                              abs=1e-12), name
    assert res["yaw_rate"][-1] > 0.2 and res["y"][-1] > 0 and res["heading"][-1] > 0
    # locked wheels on split μ yaw it towards the high-μ side, in the recorded signals
    split = RoadProfile(("dry-asphalt",), (0.0,), right=("mf-ice",))
    res = simulate(Vehicle(actuator="torque"), split, Constant(3000.0), speed=20.0,
                   t_max=0.5)
    assert res["yaw_rate"][-1] > 0.1 and res["heading"][-1] > 0


def test_the_compiled_loop_and_the_python_loop_agree_bit_for_bit():
    car = Vehicle(VehicleParams(steer=0.02), actuator="hydraulic")
    road = RoadProfile(("dry-asphalt", "mf-snow"), (0.0, 0.4), right=("mf-ice", None))
    kw = dict(speed=20.0, t_max=0.8)
    a = simulate(car, road, Constant(1500.0), **kw)
    b = simulate(car, road, Constant(1500.0), compiled=False, **kw)
    assert a.n_samples == b.n_samples > 1000
    for k in a.signals:
        assert np.array_equal(a[k], b[k]), k


def test_the_car_s_standard_test_row_has_its_worst_wheel_and_its_yaw():
    from abslab.core.metrics import standard_test_metrics

    car = Vehicle(actuator="torque")
    locked = [Constant(3000.0)] * 4
    straight = standard_test_metrics(simulate(car, RoadProfile.constant("dry-asphalt"),
                                              locked, speed=20.0, t_max=5.0))
    split = standard_test_metrics(simulate(
        car, RoadProfile(("dry-asphalt",), (0.0,), right=("mf-ice",)), locked, speed=20.0,
        t_max=30.0))
    # straight ahead nothing yaws; on split μ the locked car spins towards the high-μ (left)
    # side while it slides on along its direction of travel (locked tyres do not steer it)
    assert straight["peak_yaw_rate"] < 1e-9 and abs(straight["heading_change"]) < 1e-9
    assert split["heading_change"] > 0.5 and split["peak_yaw_rate"] > 0.1
    assert abs(split["lateral_deviation"]) < 1.0 and straight["lateral_deviation"] == 0.0
    # every wheel locked: the worst wheel's lock-up, and each wheel's own
    assert straight["longest_lock_s"] == max(straight[f"longest_lock_s.{w}"]
                                             for w in car.wheel_names) > 1.0
    assert np.isnan(straight["epsilon"])


def test_compare_runs_on_the_car(tmp_path):
    from abslab.workflows.compare import compare

    df = compare(tmp_path, plant="vehicle", tests=["stop-20-dry-asphalt"],
                 controllers=["none", "pid"], progress=False)
    rows = df.set_index("controller")
    assert rows.loc["pid", "stop_distance"] < rows.loc["none", "stop_distance"]
    assert rows.loc["pid", "longest_lock_s"] == 0.0 and rows.loc["none", "longest_lock_s"] > 1.0
    assert (tmp_path / "table.md").read_text().startswith("# abslab compare: vehicle")

import math

import numpy as np
import pytest

from abslab.core.controllers import Constant
from abslab.core.loop import simulate
from abslab.core.plants import IntecoRig, QuarterCar
from abslab.core.roads import RoadProfile
from abslab.core.sensors import SensorModel
from abslab.errors import ConfigError

ROAD = RoadProfile.constant("dry-asphalt")


def run(plant, sensors, seed=0, t_max=0.2, u=0.0):
    return simulate(plant, ROAD, Constant(u), sensors=sensors, speed=20.0, t_max=t_max,
                    seed=seed)


def test_ideal_sensors_see_the_truth():
    r = run(QuarterCar(actuator="torque"), None)
    assert np.array_equal(r["omega_meas"], r["omega_wheel"])
    assert np.array_equal(r["v_meas"], r["v"])
    assert np.array_equal(r["slip_meas"], r["slip"])


def test_encoder_quantization():
    rig = IntecoRig("manual")
    r = run(rig, SensorModel(counts=4096), t_max=0.5)
    res = 2 * math.pi / (4096 * 5e-4)  # one count per sample, in rad/s
    q = r["omega_meas"] / res
    assert np.allclose(q, np.round(q), atol=1e-6)
    # on average the Euler difference of counts is the true speed
    assert np.mean(r["omega_meas"]) == pytest.approx(np.mean(r["omega_wheel"]), rel=2e-3)
    assert np.max(np.abs(r["omega_meas"] - r["omega_wheel"])) <= res + 1e-9


def test_noise_is_seeded():
    qc = QuarterCar(actuator="torque")
    s = SensorModel(wheel_noise=0.5, vehicle_noise=0.1)
    a, b, c = run(qc, s, seed=1), run(qc, s, seed=1), run(qc, s, seed=2)
    assert np.array_equal(a["omega_meas"], b["omega_meas"])
    assert not np.array_equal(a["omega_meas"], c["omega_meas"])
    assert np.std(a["omega_meas"] - a["omega_wheel"]) == pytest.approx(0.5, rel=0.15)


def test_delay_shifts_by_samples():
    qc = QuarterCar(actuator="torque")
    base = run(qc, None, u=800.0)
    late = run(qc, SensorModel(delay=7), u=800.0)
    assert np.array_equal(late["omega_meas"][7:], base["omega_wheel"][:-7])
    assert np.all(late["omega_meas"][:7] == base["omega_wheel"][0])


def test_estimated_vehicle_speed():
    qc = QuarterCar(actuator="torque")
    r = run(qc, SensorModel(vehicle_speed="estimated", max_decel=12.0), u=1500.0, t_max=1.0)
    assert np.all(r["v_meas"] <= r["v"] + 1e-9)  # never over-estimates while braking
    assert r["v_meas"][0] == pytest.approx(20.0)
    assert np.all(np.diff(r["v_meas"]) >= -12.0 * 5e-4 - 1e-12)


def test_sensor_validation():
    with pytest.raises(ConfigError, match=r"sensors\.delay"):
        SensorModel(delay=-1)
    with pytest.raises(ConfigError, match=r"sensors\.wheel_noise"):
        SensorModel(wheel_noise=-0.1)


# --- tone wheel (issue 11) ------------------------------------------------------------------

def test_a_tone_wheel_reads_the_speed_from_edge_timing():
    from abslab.core.controllers import Constant
    from abslab.core.loop import simulate
    from abslab.core.plants import QuarterCar
    from abslab.core.roads import RoadProfile
    from abslab.core.sensors import SensorModel

    plant = QuarterCar()
    road = RoadProfile.constant("dry-asphalt")
    r = simulate(plant, road, Constant(0.0), sensors=SensorModel(teeth=48), speed=20.0,
                 t_max=0.2, v_stop=1.0)
    w, wm = r["omega_wheel"], r["omega_meas"]
    # rolling freely: within 0.1 % (the speed changes by less between two edges)
    assert np.max(np.abs(wm - w) / w) < 1e-3
    # a staircase at the edge rate: 48 edges per revolution, about one every 2 ms at 20 m/s,
    # so most 0.5 ms samples see no new edge (two equal gaps give the same value again)
    edges = 48 * r.final_state[4] / (2 * np.pi)
    changes = int(np.count_nonzero(np.diff(wm)))
    assert 0.5 * edges <= changes <= edges + 2 and changes < 0.3 * len(wm)
    # far finer than counting teeth per 0.5 ms sample (262 rad/s per count)
    coarse = simulate(plant, road, Constant(0.0), sensors=SensorModel(counts=48), speed=20.0,
                      t_max=0.2, v_stop=1.0)
    assert np.max(np.abs(coarse["omega_meas"] - w)) > 100


def test_a_tone_wheel_on_a_locking_wheel_bounds_the_speed_by_the_time_since_an_edge():
    from abslab.core.controllers import Constant
    from abslab.core.loop import simulate
    from abslab.core.plants import QuarterCar
    from abslab.core.roads import RoadProfile
    from abslab.core.sensors import SensorModel

    r = simulate(QuarterCar(), RoadProfile.constant("dry-asphalt"), Constant(3000.0),
                 sensors=SensorModel(teeth=48), speed=20.0, t_max=1.0, v_stop=1.0)
    w, wm, t = r["omega_wheel"], r["omega_meas"], r.t
    k = int(np.argmax(w <= 0))
    assert k > 0 and np.all(w[k:] == 0)  # the wheel locks
    pitch = 2 * np.pi / 48
    # after the last edge the reading can only fall, as pitch / (time since the last edge)
    after = wm[k + 10:]
    assert np.all(np.diff(after) <= 0) and after[-1] < 0.5
    assert np.all(after <= pitch / (t[k + 10:] - t[k] + 1e-12) * (1 + 1e-9) + 60)

"""Nothing silently wrong (issue 9).

Plausibility guards, integration down to rest, finite and bounded inputs, clear messages,
user controllers that misbehave.
"""

import importlib
import math
import tracemalloc

import numpy as np
import pytest
from pydantic import BaseModel
from scipy.integrate import solve_ivp

from abslab.core.controllers import Constant, Controller
from abslab.core.controllers.registry import CONTROLLERS
from abslab.core.friction import Burckhardt, MagicFormula, RigCurve
from abslab.core.learning import LearningLaw
from abslab.core.loop import MAX_SAMPLES, V_STOP_MIN, InitialConfig, SimConfig, simulate
from abslab.core.plants import Hydraulic, IntecoRig, QuarterCar, RigDCMotor
from abslab.core.plants.core import RIG_TORQUE_LIMIT
from abslab.core.plants.inteco import IntecoParams
from abslab.core.plants.quarter_car import QuarterCarParams
from abslab.core.roads import RoadProfile, get_surface
from abslab.core.sensors import SensorModel
from abslab.errors import ConfigError
from abslab.workflows.config import load_toml, scenario_from_dict, set_dotted
from abslab.workflows.scenarios import builtin_dict, run_scenario

simulate_module = importlib.import_module("abslab.core.loop")
RIG_ROAD = RoadProfile.constant("rig", slip_ref=0.1)


def scenario(name="paper", **sets):
    d = builtin_dict(name)
    for k, v in sets.items():
        set_dotted(d, k, v)
    return scenario_from_dict(d)


# --- plausibility guards --------------------------------------------------------------------

def test_the_rigs_direct_torque_has_a_default_limit():
    # issue item 1: a command of 1e12 N m used to accelerate the car to 354.8 m/s
    sc = scenario(**{"controller": {"kind": "constant", "value": 1e12}, "sim.t_max": 0.3})
    r = run_scenario(sc)
    assert r.status == "truncated"
    assert np.all(r["command_applied"] == RIG_TORQUE_LIMIT)
    assert np.all(np.diff(r["v_car"]) <= 0)  # the car never speeds up under braking
    # and it can be lifted
    lifted = scenario(**{"controller": {"kind": "constant", "value": 500.0},
                         "plant.torque_limit": 1000.0, "sim.t_max": 0.05})
    assert run_scenario(lifted)["command_applied"].max() == 500.0


@pytest.mark.parametrize(("value", "Ts", "speed", "why"), [
    (1e20, 0.05, 5.0, "kinetic energy rose"),
    (1e15, 0.01, 5.0, "car's speed changed sign within one RK4 step"),
])
def test_implausible_runs_fail_with_their_reason_and_keep_their_samples(value, Ts, speed, why):
    plant = IntecoRig(torque_limit=1e25)  # the limit lifted far beyond anything physical
    r = simulate(plant, RIG_ROAD, Constant(value), speed=speed, Ts=Ts, substeps=1, t_max=3.0)
    assert r.status == "failed" and why in r.reason
    assert r.n_samples >= 1 and len(r["t"]) == r.n_samples  # the failing sample is kept
    assert r.t_end == pytest.approx(r.n_samples * Ts)


def test_a_wheel_that_overshoots_standstill_fails_the_run():
    # a PID at 10 Hz with one RK4 step per sample: the step takes the wheel through zero
    # although the brake cannot hold it there
    sc = scenario("paper-pid", **{"sim.Ts": 0.1, "sim.substeps": 1})
    r = run_scenario(sc)
    assert r.status == "failed" and "wheel's speed changed sign" in r.reason
    assert r.n_samples > 0 and all(np.isfinite(v).all() for v in r.signals.values())


@pytest.mark.parametrize(("m", "mu_scale", "seed"), [(532.0338751425788, 0.9232076542143529, 29),
                                                     (519.2515873406672, 1.0156541353698447, 69)])
def test_a_wheel_hovering_at_the_lock_threshold_is_no_overshoot(m, mu_scale, seed):
    # found by a study: a noisy PID on ice holds the brake within a few per cent of the
    # road's torque at standstill, and the wheel touches zero without the brake quite
    # holding it; a check without LOCK_MARGIN failed these runs at 17-20 s
    d = builtin_dict("mujump-high-low")
    for k, v in {"plant.overrides.m": m, "road.mu_scale": mu_scale, "seed": seed,
                 "sensors.wheel_noise": 0.3}.items():
        set_dotted(d, k, v)
    r = run_scenario(scenario_from_dict(d), trace=False)
    assert r.status == "terminated", r.reason


@pytest.mark.parametrize("name", ["paper", "paper-pid", "paper-quarter-car", "relay-demo"])
def test_the_kinetic_energy_never_rises_in_a_normal_run(name):
    sc = scenario(name)
    r = run_scenario(sc)
    assert r.status != "failed", r.reason
    if sc.plant.kind == "inteco":
        p = sc.plant.parameter_set()
        e = 0.5 * (p.J1 * r["omega_wheel"] ** 2 + p.J2 * r["omega_road"] ** 2)
    else:
        p = sc.plant.parameter_set()
        e = 0.5 * (p.J * r["omega_wheel"] ** 2 + p.m * r["v"] ** 2)
    assert np.all(np.diff(e) < 0)


# --- integration down to rest ---------------------------------------------------------------

@pytest.mark.parametrize(("plant", "surface"), [
    (QuarterCar(actuator="torque"), "dry-asphalt"), (IntecoRig(), "rig")])
def test_slip_decays_near_standstill_as_an_independent_integration_says(plant, surface):
    # issue item 2: at 0.06 m/s the fixed RK4 step held slip 0.2687 for 0.2 s.  The brake is
    # released (T = 0), so the road spins the wheel up within milliseconds.
    road = RoadProfile.constant(surface, slip_ref=0.1)
    r = simulate(plant, road, Constant(0.0), speed=0.3, slip0=0.27, v_stop=0.05, t_max=0.05)
    curve = get_surface(surface).curve
    x0 = plant.initial_state(0.3, 0.27)
    sol = solve_ivp(lambda t, x: plant.rhs(x, 0.0, curve), (0.0, r.t[-1]), x0,
                    method="Radau", rtol=1e-10, atol=1e-12, t_eval=r.t, max_step=1e-4)
    speeds = np.array([plant.speeds(sol.y[:, i]) for i in range(sol.y.shape[1])])
    ref = np.abs(speeds[:, 0] - speeds[:, 1]) / speeds[:, 0]
    assert np.max(np.abs(r["slip"] - ref)) < 5e-3
    assert np.max(np.abs(r["slip"][10:] - ref[10:])) < 1e-4  # after the first 5 ms
    assert r["slip"][10] < 0.01  # released within 5 ms


def test_the_fixed_step_alone_would_hold_a_false_slip():
    # the artefact the adaptive sub-steps remove: 4 fixed RK4 steps per 0.5 ms sample
    plant, curve = QuarterCar(actuator="torque"), get_surface("dry-asphalt").curve
    x = plant.initial_state(0.06, 0.27)
    for _ in range(400):
        lam, *_ = plant.advance(x, 0.0, curve, 5e-4, 4)
    assert lam > 0.2  # far from the true slip (≈ 0)
    r = simulate(plant, RoadProfile.constant("dry-asphalt", slip_ref=0.1), Constant(0.0),
                 speed=0.06, slip0=0.27, v_stop=0.05, t_max=0.2)
    assert r["slip"][-1] < 1e-3


@pytest.mark.parametrize("kind", ["inteco", "quarter_car"])
def test_both_plants_stop_at_v_stop_005_with_sane_signals(kind):
    name = "paper" if kind == "inteco" else "paper-quarter-car"
    r = run_scenario(scenario(name, **{"sim.v_stop": 0.05}))
    assert r.status == "terminated" and r["v_car"][-1] >= 0.05
    assert np.all((r["slip"] >= 0) & (r["slip"] <= 1))


def test_a_stop_speed_below_the_limit_is_refused_with_the_limit():
    with pytest.raises(ConfigError, match=rf"sim.v_stop = 0.001: .*{V_STOP_MIN}"):
        scenario(**{"sim.v_stop": 0.001})


# --- memory ---------------------------------------------------------------------------------

def test_a_sample_budget_above_the_limit_is_refused_before_allocation():
    with pytest.raises(ConfigError, match=r"sim.t_max = 1000000000.0: 2e\+12 samples .* TiB"):
        scenario(**{"sim.t_max": 1e9})
    with pytest.raises(ConfigError, match=f"{MAX_SAMPLES:,}"):
        simulate(IntecoRig(), RIG_ROAD, Constant(0.0), speed=10.0, t_max=1e9)


def test_memory_follows_the_samples_taken_not_the_horizon():
    # issue item 7: with sensor noise, t_max = 2e4 used 883 MB for a 1.13 s stop
    sc = scenario(**{"sim.t_max": 2e4, "sensors.wheel_noise": 0.5})
    tracemalloc.start()
    r = run_scenario(sc, trace=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert r.terminated and peak < 20e6, peak


def test_runs_longer_than_a_block_are_identical_to_one_block(monkeypatch):
    # 80,000 samples with noise and traces: the loop pauses after each block of 65,536
    plant = QuarterCar()
    road = RoadProfile.constant("dry-asphalt")
    kw = {"sensors": SensorModel(wheel_noise=0.1, vehicle_noise=0.05), "speed": 30.0,
          "t_max": 40.0, "v_stop": 1.0}
    a = simulate(plant, road, Constant(0.0), **kw)
    python_loop = simulate(plant, road, Constant(0.0), compiled=False, **kw)
    monkeypatch.setattr(simulate_module, "BLOCK", 10**6)
    b = simulate(plant, road, Constant(0.0), **kw)
    assert a.n_samples == b.n_samples == python_loop.n_samples == 80_000
    assert np.std(a["omega_meas"] - a["omega_wheel"]) == pytest.approx(0.1, rel=0.02)
    for k in a.signals:
        assert np.array_equal(a[k], b[k]), k
        assert np.array_equal(a[k], python_loop[k]), k


# --- finite everywhere ----------------------------------------------------------------------

def _float_fields(model: type[BaseModel]) -> list[str]:
    return [n for n, f in model.model_fields.items()
            if f.annotation in (float, float | None)]


MODELS = [IntecoParams, QuarterCarParams, Hydraulic, RigDCMotor, SensorModel, LearningLaw,
          SimConfig, InitialConfig] + [e.config for e in CONTROLLERS.values()]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.__name__)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_no_float_field_accepts_nan_or_inf(model, bad):
    fields = _float_fields(model)
    assert fields or model.__name__ in ("ConstantConfig", "PythonControllerConfig"), model
    base = {"speed": 10.0} if model is InitialConfig else {}
    for f in fields:
        with pytest.raises(ConfigError, match=rf"{f} = {bad!r}: Input should be a finite"):
            model(**(base | {f: bad}))


@pytest.mark.parametrize("curve", [RigCurve, Burckhardt, MagicFormula])
def test_friction_curves_refuse_nan(curve):
    with pytest.raises(ValueError, match="finite"):
        curve(**{curve.fields[0]: math.nan})


def test_nested_network_fields_and_bounded_nan_name_the_field():
    with pytest.raises(ConfigError, match=r"controller.network.I = 0: .*greater"):
        scenario(**{"controller.network.I": 0})
    with pytest.raises(ConfigError, match=r"controller.network.f0 = nan: .*finite"):
        scenario(**{"controller.network.f0": math.nan})
    with pytest.raises(ConfigError, match=r"sim.Ts = nan: Input should be a finite number"):
        scenario(**{"sim.Ts": math.nan})


def test_messages_name_the_field_the_value_and_what_is_allowed(tmp_path):
    d = builtin_dict("paper")
    d["controller"] = {"kp": 1.0}
    with pytest.raises(ConfigError, match=r"controller.kind: required .*'pid', 'neurofuzzy'"):
        scenario_from_dict(d)
    with pytest.raises(ValueError, match=r"road.segments\[0\].surface = 'burckhardt-ice': "
                                          r"no peak slip .*road.slip_ref"):
        scenario(**{"road.segments": [{"surface": "burckhardt-ice"}]})
    with pytest.raises(ConfigError, match=r"scenario file .*nope\.toml: does not exist"):
        load_toml(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="is a directory"):
        load_toml(tmp_path)
    (tmp_path / "bin.toml").write_bytes(b"\x00\xff\xfe binary")
    with pytest.raises(ConfigError, match=r"bin.toml: not a text \(UTF-8\) file"):
        load_toml(tmp_path / "bin.toml")
    with pytest.raises(ConfigError, match=r"initial.speed = '20': Input should be a valid"):
        simulate(IntecoRig(), RIG_ROAD, Constant(0.0), speed="20")
    with pytest.raises(ConfigError, match=r"seed = -1: must be an integer >= 0"):
        run_scenario(scenario(), seed=-1)


# --- user controllers that misbehave --------------------------------------------------------

class Misbehaving(Controller):
    """Returns 1.0 for ten samples, then ``value`` (or raises when it is an exception)."""

    def __init__(self, value):
        self.value = value

    def reset(self, **kw):
        super().reset(**kw)
        self.n = 0

    def step(self, m):
        self.n += 1
        if self.n <= 10:
            return 1.0
        if isinstance(self.value, Exception):
            raise self.value
        return self.value


@pytest.mark.parametrize("value", ["abc", None, np.array([1.0, 2.0]), np.array(1.0), 1j, "5",
                                   True, np.True_, [1.0]], ids=repr)
def test_a_controller_returning_a_non_number_fails_the_run_and_keeps_the_samples(value):
    r = simulate(IntecoRig(), RIG_ROAD, Misbehaving(value), speed=5.0, t_max=0.1)
    assert r.status == "failed" and r.n_samples == 10 and len(r["t"]) == 10
    assert "not a real number" in r.reason and f"({type(value).__name__})" in r.reason


def test_a_controller_that_raises_fails_the_run_and_keeps_the_samples():
    r = simulate(IntecoRig(), RIG_ROAD, Misbehaving(RuntimeError("sensor bus down")),
                 speed=5.0, t_max=0.1)
    assert r.status == "failed" and r.n_samples == 10
    assert "RuntimeError: sensor bus down" in r.reason


@pytest.mark.parametrize("value", [2, np.float32(2.0), np.int64(2), 2.0])
def test_real_numbers_of_any_numeric_type_are_commands(value):
    r = simulate(IntecoRig(), RIG_ROAD, Misbehaving(value), speed=5.0, t_max=0.05)
    assert r.status == "truncated" and r["command"][-1] == 2.0

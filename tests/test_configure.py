"""One surface for "test + controller preset + plant + sensing + brake" (issue 32, item 6)."""

import pytest

import abslab
from abslab.errors import ConfigError
from abslab.workflows.standard import standard_tests, with_controller


def test_configure_gives_what_compare_runs():
    test = standard_tests("paper")["stop-20-compact-snow"]
    for name, sensing, actuator in (("pid", None, None), ("nf_smooth", "production", "valves"),
                                    ("rule_based", "realistic", None)):
        cell = with_controller(test, name, None, sensing, actuator)
        mine = abslab.configure(test, controller=name, sensing=sensing, actuator=actuator,
                                overrides={"name": cell.name})
        assert mine == cell, name


def test_a_kind_that_needs_the_valves_gets_them():
    sc = abslab.configure("stop-20-dry-asphalt", controller="rule_based")
    assert sc.plant.actuator == "valves" and sc.controller.kind == "rule_based"
    with pytest.raises(ConfigError, match="controller = 'five_phase': runs on the valves "
                                          "actuator, which the inteco plant does not take"):
        abslab.configure("paper", controller="five_phase")


def test_configure_takes_names_files_dicts_and_scenarios(tmp_path):
    base = abslab.get_scenario("paper")
    from abslab.workflows.scenarios import builtin_toml

    (tmp_path / "p.toml").write_text(builtin_toml("paper"))
    assert abslab.configure("paper") == base
    assert abslab.configure(base) == base
    assert abslab.configure(base.model_dump(mode="json"), overrides={"sim.t_max": 1.0}) \
        == base.model_copy(update={"sim": base.sim.model_copy(update={"t_max": 1.0})})
    assert abslab.configure(tmp_path / "p.toml", sensing="production").sensors.preset \
        == "production"
    with pytest.raises(ConfigError, match="controller = 'nope': a preset the inteco plant "
                                          "does not have, and no controller kind"):
        abslab.configure("paper", controller="nope")
    with pytest.raises(TypeError, match="scenario = 3"):
        abslab.configure(3)  # type: ignore[arg-type]


def test_simulate_takes_a_sensing_preset():
    car = abslab.QuarterCar()
    road = abslab.RoadProfile.constant("dry-asphalt")

    def run(**kw):
        return abslab.simulate(car, road, abslab.PID(kp=1, kd=0.01, k_out=100, k_int=1000),
                               speed=20, t_max=0.2, seed=3, **kw)
    by_name = run(sensing="production")
    by_model = run(sensors=abslab.SensorModel(preset="production"))
    assert (by_name["slip_meas"] == by_model["slip_meas"]).all()
    assert not (by_name["slip_meas"] == run()["slip_meas"]).all()  # the preset did something
    with pytest.raises(ConfigError, match="give sensors= or sensing=, not both"):
        run(sensing="ideal", sensors=abslab.SensorModel())
    with pytest.raises(ConfigError, match=r"sensors\.preset = 'bogus'"):
        run(sensing="bogus")


def test_simulate_on_the_command_line_uses_the_same_surface(capsys, tmp_path):
    from abslab import cli

    out = tmp_path / "o"
    code = cli.main(["simulate", "stop-20-dry-asphalt", "--controller", "rule_based",
                     "--sensing", "production", "--set", "sim.t_max=0.05", "--out", str(out)])
    assert code == 0
    assert "rule_based on quarter_car/passenger-car, valves actuator" in capsys.readouterr().out


def test_the_sensing_preset_type_names_every_preset():
    import typing

    from abslab.core.sensors import SENSING_PRESETS, SensingPreset

    assert list(typing.get_args(SensingPreset)) == list(SENSING_PRESETS)

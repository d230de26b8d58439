import re

import pytest

from abslab.errors import ConfigError
from abslab.workflows.config import load_toml, scenario_from_dict, set_dotted
from abslab.workflows.scenarios import builtin_dict, builtin_names, get_scenario


def bad(mod):
    d = builtin_dict("paper")
    mod(d)
    with pytest.raises(ConfigError) as exc:
        scenario_from_dict(d)
    return str(exc.value)


def test_all_builtins_validate():
    names = builtin_names()
    assert {"relay-demo", "constant-torque", "paper", "paper-pid"} <= set(names)
    for n in names:
        assert get_scenario(n).name == n


def test_unknown_key_names_the_field_and_the_allowed_keys():
    msg = bad(lambda d: d["sim"].update(dt=1e-3))
    assert "sim.dt: unknown key" in msg
    assert "Ts" in msg and "substeps" in msg


def test_unknown_key_in_controller_union():
    msg = bad(lambda d: d["controller"].update(gain=3.0))
    assert "controller.gain: unknown key" in msg
    assert "kp" in msg


def test_wrong_type():
    msg = bad(lambda d: d["sim"].update(substeps="four"))
    assert "sim.substeps = 'four'" in msg and "integer" in msg


@pytest.mark.parametrize(
    ("mod", "expect"),
    [
        (lambda d: d["sim"].update(Ts=0.0), "sim.Ts = 0.0: Input should be greater than 0"),
        (lambda d: d["sim"].update(substeps=0), "sim.substeps = 0: Input should be greater "
                                                "than or equal to 1"),
        (lambda d: d["road"].update(slip_ref=1.5), "road.slip_ref = 1.5: Input should be less "
                                                   "than 1"),
        (lambda d: d["road"].update(slip_ref=0.0), "road.slip_ref = 0.0: Input should be "
                                                   "greater than 0"),
        (lambda d: d["sim"].update(v_stop=25.0), "sim.v_stop = 25.0: must be below "
                                                 "initial.speed = 20.0"),
        (lambda d: d["plant"].update(overrides={"J1": -0.1}), "plant.overrides.J1 = -0.1: "
                                                              "Input should be greater than 0"),
        (lambda d: d["plant"].update(overrides={"J9": 1.0}), "plant.overrides.J9: unknown key"),
        (lambda d: d["road"]["segments"].append({"surface": "tarmac", "start": 2.0}),
         "surface = 'tarmac': unknown surface"),
        (lambda d: d["controller"].update(kind="lqr"), "controller"),
        (lambda d: d["initial"].update(speed=-3.0), "initial.speed = -3.0"),
        (lambda d: d.pop("road"), "road: required field is missing"),
    ],
)
def test_out_of_range_values_name_field_value_and_range(mod, expect):
    assert expect in bad(mod)


def test_toml_file_round_trip(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(
        'name = "mine"\n[road]\nsegments = [{surface = "mf-snow"}]\n'
        "[initial]\nspeed = 10.0\n[controller]\nkind = \"pid\"\nkp = 2.0\n"
    )
    sc = load_toml(p)
    assert sc.name == "mine" and sc.controller.kind == "pid" and sc.controller.kp == 2.0
    assert get_scenario(p) == sc
    p.write_text("name = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_toml(p)


def test_unknown_builtin_lists_the_known_ones():
    with pytest.raises(ConfigError, match="relay-demo"):
        get_scenario("no-such-scenario")


def test_set_dotted_addresses_list_items_and_names_the_key():
    d = {"road": {"segments": [{"surface": "rig", "start": 0.0}]}}
    set_dotted(d, "road.segments[0].start", 5.0)
    set_dotted(d, "sim.t_max", 2.0)
    assert d["road"]["segments"][0]["start"] == 5.0 and d["sim"]["t_max"] == 2.0
    for key, msg in (("road.segments[3].start", "index 3 is beyond the 1 items"),
                     ("road.segments.start", "'segments' is a list; give an index"),
                     ("sim.t_max.x", "'t_max' is not a table"),
                     ("a..b", "must be a dotted field name")):
        with pytest.raises(ConfigError, match=re.escape(msg)):
            set_dotted(d, key, 1)

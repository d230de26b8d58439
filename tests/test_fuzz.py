"""Property tests (hypothesis) of the loader, the runner and user controllers (issue 9).

Random scenario dictionaries go to the loader and the runner, and a user controller returns
random values of random types.

Every scenario either is refused with a :class:`ConfigError` (or its sibling
``NoInteriorPeakError``) whose every line names a field, or runs to a result whose recorded
signals are all finite, with slip in [0, 1].  Any other exception is a bug.
"""

import copy
import math
import re
from typing import Any

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from abslab.core.controllers import Controller
from abslab.core.loop import simulate
from abslab.core.plants import IntecoRig, QuarterCar
from abslab.core.roads import RoadProfile
from abslab.errors import AbslabError
from abslab.workflows.config import scenario_from_dict
from abslab.workflows.scenarios import builtin_dict, run_scenario

BASES = {n: builtin_dict(n) for n in ("paper", "paper-pid", "paper-quarter-car", "relay-demo",
                                      "stop-20-dry-asphalt", "mujump-high-low")}
# a line of an error message starts with the field it is about: "plant.overrides.J1 = inf: ..",
# "controller.kind: required ..", "road.segments[0].surface = 'x': ..", "scenario file F: .."
FIELD_LINE = re.compile(r"^(invalid scenario:|scenario file |--set |"
                        r"([A-Za-z_]|'(?:[^'\\]|\\.)*'|\"(?:[^\"\\]|\\.)*\")"
                        r"[\w.\[\]'\"-]*( = |: |\.))")

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.integers(min_value=-10**12, max_value=10**12),
    st.booleans(), st.none(), st.text(max_size=12),
    st.sampled_from(["rig", "dry-asphalt", "pid", "neurofuzzy", "paper", "time", "distance",
                     "hydraulic", "pwm", "torque", "quarter_car", "inteco", "estimated"]),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=8)


def _paths(d: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _paths(v, (*prefix, i))
    return out


@st.composite
def scenario_dicts(draw: st.DrawFn) -> dict[str, Any]:
    d = copy.deepcopy(BASES[draw(st.sampled_from(sorted(BASES)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(d)
        action = draw(st.sampled_from(["set", "set", "scale", "scale", "scale", "scale",
                                       "delete", "new_key"]))
        if action == "new_key" or not paths:
            parent: Any = d
            for p in draw(st.sampled_from(paths)) if paths and draw(st.booleans()) else ():
                if isinstance(parent, dict | list) and not isinstance(parent, str):
                    try:
                        parent = parent[p]
                    except (KeyError, IndexError, TypeError):
                        break
            if isinstance(parent, dict):
                parent[draw(st.text(min_size=1, max_size=10))] = draw(values)
            continue
        path = draw(st.sampled_from(paths))
        parent = d
        for p in path[:-1]:
            parent = parent[p]
        old = parent[path[-1]]
        if action == "delete":
            del parent[path[-1]]
        elif action == "scale" and isinstance(old, int | float) and not isinstance(old, bool):
            # a value of the right type, often in range: many of these scenarios run
            new = old * draw(st.sampled_from([0.5, 0.9, 1.1, 2.0, 0.9, 1.1, 0.0, 0.1, 10.0,
                                              -1.0, 1e3]))
            parent[path[-1]] = int(new) if isinstance(old, int) else float(new)
        else:
            parent[path[-1]] = draw(values)
    return d


def _check_run(res: Any) -> None:
    assert res.status in ("terminated", "truncated", "failed")
    if res.status == "failed":
        assert res.reason
    for name, sig in res.signals.items():
        assert np.all(np.isfinite(sig)), name
    if res.n_samples:
        assert np.all((res["slip"] >= 0) & (res["slip"] <= 1))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenario_dicts())
def test_random_scenarios_are_refused_by_field_or_run_sanely(d):
    try:
        sc = scenario_from_dict(d)
    except AbslabError as exc:  # ConfigError or NoInteriorPeakError
        event("refused")
        assert isinstance(exc, ValueError)
        for line in str(exc).splitlines():
            assert FIELD_LINE.match(line.strip()), str(exc)
        return
    # keep each example short: at most 0.3 s of simulated time, and skip the very few that
    # would take more than 2 million RK4 steps (tiny Ts with many sub-steps)
    sim = sc.sim.model_copy(update={"t_max": max(min(sc.sim.t_max, 0.3), sc.sim.Ts)})
    if sim.t_max / sim.Ts * sim.substeps > 2e6:
        event("valid, too long to run")
        return
    res = run_scenario(sc.model_copy(update={"sim": sim}))
    event(f"ran: {res.status}")
    _check_run(res)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.text(max_size=8), values, max_size=6))
def test_random_dictionaries_are_refused_by_field(d):
    try:
        scenario_from_dict(d)
    except AbslabError as exc:
        for line in str(exc).splitlines():
            assert FIELD_LINE.match(line.strip()), str(exc)
    # a random dictionary may, rarely, be a valid scenario: then validation simply passes


returns = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.floats(min_value=0, max_value=50),
    st.integers(min_value=-10**30, max_value=10**30), st.booleans(), st.none(), st.text(max_size=5),
    st.complex_numbers(), st.lists(st.floats(), max_size=3), st.binary(max_size=3),
    st.floats(min_value=0, max_value=50).map(np.float32),
    st.integers(0, 50).map(np.int64),
    st.floats(min_value=0, max_value=50).map(np.array),
    st.just(np.True_),
)


class Scripted(Controller):
    """Returns the scripted values in turn, then the last one again."""

    def __init__(self, script: list[Any]):
        self.script = script

    def reset(self, **kw: Any) -> None:
        super().reset(**kw)
        self.k = 0

    def step(self, m: Any) -> Any:
        v = self.script[min(self.k, len(self.script) - 1)]
        self.k += 1
        return v


def _is_command(v: Any) -> bool:
    import numbers

    return (isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)
            and math.isfinite(float(v)))


@settings(max_examples=150, deadline=None)
@given(st.lists(returns, min_size=1, max_size=5), st.booleans())
def test_a_user_controller_returning_anything(script, on_car):
    plant = QuarterCar() if on_car else IntecoRig()
    road = RoadProfile.constant("dry-asphalt" if on_car else "rig", slip_ref=0.1)
    res = simulate(plant, road, Scripted(script), speed=10.0, t_max=0.02)
    _check_run(res)
    played = [script[min(k, len(script) - 1)] for k in range(res.n_samples + 1)]
    bad = next((k for k, v in enumerate(played) if not _is_command(v)), None)
    if bad is None or bad >= 40:
        assert res.status == "truncated" and res.n_samples == 40
    else:
        # the first value that is no finite real number ends the run, the samples before kept
        assert res.status == "failed" and res.n_samples == bad
        v = played[bad]
        assert ("non-finite command" in res.reason if _real_but_not_finite(v)
                else "not a real number" in res.reason), (v, res.reason)


def _real_but_not_finite(v: Any) -> bool:
    import numbers

    return (isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)
            and not math.isfinite(float(v)))

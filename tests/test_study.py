"""Studies on the distributed engine, and equal-budget tuning (issue 10)."""

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import external
from proc_tools import alive, descendants_of

external.module("distributed")  # before the study modules, which import them
external.module("optuna")

from abslab.core.sensors import SensorModel  # noqa: E402
from abslab.errors import ConfigError  # noqa: E402
from abslab.workflows.batch import simulate_batch  # noqa: E402
from abslab.workflows.engine import read_dataset  # noqa: E402
from abslab.workflows.study import (  # noqa: E402
    Factor,
    StudyConfig,
    expand,
    load_study,
    run_study,
    samples,
    study_from_dict,
)

METRICS = ["status", "stop_distance", "stop_time", "iae", "rmse", "lockup_time", "command_tv"]


def small_study(**kw):
    base = {"name": "t", "seed": 3, "draws": 3, "sampling": "lhs",
            "bases": ["stop-20-dry-asphalt", "mujump-high-low"],
            "controllers": ["pid", "smc"],
            "factors": [{"field": "plant.overrides.m", "dist": "uniform", "low": 400.0,
                         "high": 500.0},
                        {"field": "sensors.wheel_noise", "values": [0.0, 0.2]}]}
    return study_from_dict(base | kw)


@pytest.mark.slow  # starts a Dask cluster
def test_study_rows_equal_the_batch_bit_for_bit(tmp_path):
    st = small_study()
    df = run_study(st, tmp_path / "s", workers=2, progress=False)
    runs = expand(st)
    assert len(df) == len(runs) == 2 * 2 * 2 * 3
    br = simulate_batch([r.scenario for r in runs], workers=1).to_dataframe()
    for col in METRICS:
        a, b = df[col].tolist(), br[col].tolist()
        assert a == b, col  # exactly equal, NaN included as None/NaN alike
    # the same study on the local process pool (the one executor interface): the same rows
    loc = run_study(st, tmp_path / "local", workers=2, executor="local", progress=False)
    for col in [*METRICS, "key", "f:plant.overrides.m"]:
        assert loc[col].tolist() == df[col].tolist(), col
    for f in ("summary.md", "summary.csv", "sensitivity.csv", "box_stop_distance.png",
              "runs.parquet", "study.json"):
        assert (tmp_path / "s" / f).exists(), f
    # the factor values are columns, and the draws are common to controllers and bases
    m = df.pivot_table(index=["grid", "draw"], columns=["base", "controller"],
                       values="f:plant.overrides.m")
    assert np.allclose(m.to_numpy(), m.to_numpy()[:, :1])


@pytest.mark.slow  # starts a Dask cluster
def test_a_rerun_resumes_and_runs_nothing(tmp_path):
    st = small_study(draws=2)
    run_study(st, tmp_path, workers=1, progress=False)
    parts = sorted((tmp_path / "rows").glob("part-*.parquet"))
    df = run_study(st, tmp_path, workers=1, progress=False)
    assert sorted((tmp_path / "rows").glob("part-*.parquet")) == parts
    assert df["key"].is_unique and len(df) == 16


def test_seeded_sampling_reproduces_and_lhs_stratifies():
    st = small_study(draws=50)
    st2 = st.model_copy(update={"factors": [*st.factors, Factor(field="initial.speed",
                                                                dist="normal", mean=20.0,
                                                                std=1.0)]})
    a, b = samples(st2), samples(st2)
    assert np.array_equal(a, b) and a.shape == (50, 2)
    assert not np.array_equal(a, samples(st2.model_copy(update={"seed": 4})))
    for j in range(a.shape[1]):  # one draw in each of the 50 strata of every factor
        assert sorted(np.floor(a[:, j] * 50).astype(int)) == list(range(50))
    rnd = samples(st2.model_copy(update={"sampling": "random"}))
    assert rnd.shape == (50, 2) and not np.array_equal(rnd, a)


def test_distributions_are_the_stated_ones():
    u = np.linspace(0.01, 0.99, 99)
    norm = Factor(field="x", dist="normal", mean=2.0, std=0.5)
    assert np.allclose(norm.ppf(u), stats.norm.ppf(u, 2.0, 0.5))
    logn = Factor(field="x", dist="lognormal", mean=0.0, std=0.3)
    assert np.allclose(np.log(logn.ppf(u)), stats.norm.ppf(u, 0.0, 0.3))
    tn = Factor(field="x", dist="truncnormal", mean=1.0, std=0.5, low=0.8, high=1.1)
    v = tn.ppf(u)
    assert v.min() >= 0.8 and v.max() <= 1.1 and np.all(np.diff(v) > 0)
    uni = Factor(field="x", dist="uniform", low=-1.0, high=3.0)
    assert np.allclose(uni.ppf(u), -1 + 4 * u)


@pytest.mark.parametrize(("factor", "expect"), [
    ({"field": "plant.overrides.bogus", "values": [1.0]},
     r"plant.overrides.bogus = 1.0 .* invalid scenario: .*bogus"),
    ({"field": "plant.overrides.m", "dist": "uniform", "low": -10.0, "high": 10.0},
     r"factor values plant.overrides.m = -?[0-9.]+ .* plant.overrides.m = -?[0-9.]+: "
     r"Input should be greater than 0"),
    ({"field": "road.mu_scale", "dist": "uniform", "low": 2.0, "high": 1.0},
     r"low = 2.0: must be below high = 1.0 \(field road.mu_scale\)"),
    ({"field": "road.mu_scale", "dist": "normal", "mean": 1.0},
     r"dist = 'normal' \(field road.mu_scale\): needs std"),
    ({"field": "road.mu_scale", "dist": "normal", "mean": 1.0, "std": -1.0},
     r"std = -1.0: Input should be greater than 0"),
    ({"field": "road.mu_scale", "dist": "uniform", "low": 0.9, "high": 1.1, "std": 1.0},
     r"takes no std"),
    ({"field": "road.segments[3].start", "values": [5.0]},
     r"^study.factors\[0\].field = 'road.segments\[3\].start': cannot be set in base "
     r"stop-20-dry-asphalt: index 3 is beyond the 1 items$"),
    ({"field": "sim.Ts", "values": ["fast"]}, r"sim.Ts = 'fast'"),
    ({"field": "x", "values": [1.0], "dist": "uniform", "low": 0, "high": 1},
     r"either values"),
])
def test_bad_study_files_name_the_factor(factor, expect):
    with pytest.raises(ConfigError, match=expect):
        st = small_study(factors=[factor])
        expand(st)


def test_bad_study_files_other_fields(tmp_path):
    with pytest.raises(ConfigError, match=r"study.controllers: 'nope' is no preset"):
        expand(small_study(controllers=["nope"]))
    with pytest.raises(ConfigError, match=r"study.bases: 'nope' is not a built-in"):
        expand(small_study(bases=["nope"]))
    with pytest.raises(ConfigError, match=r"study.draws = 0"):
        small_study(draws=0)
    with pytest.raises(ConfigError, match=r"48 runs, above study.max_runs = 10"):
        expand(small_study(draws=6, max_runs=10))
    p = tmp_path / "s.toml"
    p.write_text('bases = ["stop-20-dry-asphalt"]\n[[factors]]\nfield = "initial.speed"\n'
                 'dist = "lognormal"\nmean = 3.0\nstd = 0.1\n')
    st = load_study(p)
    assert isinstance(st, StudyConfig) and len(expand(st)) == 1


@pytest.mark.slow  # starts a Dask cluster
def test_mu_scale_scales_the_road_grip():
    from abslab.core.roads import RoadProfile

    a = RoadProfile.constant("dry-asphalt")
    b = RoadProfile(("dry-asphalt",), (0.0,), mu_scale=0.5)
    ca, cb = a.surfaces[0].curve, b.surfaces[0].curve
    lam = np.linspace(0, 1, 11)
    assert np.allclose(cb.mu(lam), 0.5 * np.asarray(ca.mu(lam)))
    assert cb.peak[0] == pytest.approx(ca.peak[0]) and a.references == b.references
    for name in ("rig", "burckhardt-snow"):
        c = RoadProfile((name,), (0.0,), mu_scale=1.3).surfaces[0].curve
        assert np.allclose(c.mu(lam), 1.3 * np.asarray(RoadProfile.constant(
            name).surfaces[0].curve.mu(lam)))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Cluster:
    """A real multi-process cluster: `dask scheduler` and two `dask worker` on localhost."""

    def __init__(self, tmp: Path):
        dask = str(Path(sys.executable).parent / "dask")
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        log = open(tmp / "cluster.log", "w")
        self.log = log
        self.scheduler = subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
             "--no-dashboard"], stdout=log, stderr=log)
        self.workers = [subprocess.Popen(
            [dask, "worker", self.address, "--nworkers", "1", "--nthreads", "1",
             "--no-dashboard", "--no-nanny"], stdout=log, stderr=log) for _ in range(2)]
        from distributed import Client

        t0 = time.time()
        with Client(self.address, timeout=30) as c:
            while len(c.scheduler_info()["workers"]) < 2:
                assert time.time() - t0 < 60, "the workers did not connect"
                time.sleep(0.2)

    def stop(self) -> None:
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.terminate()
        for p in [*self.workers, self.scheduler]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        self.log.close()


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        yield c
    finally:
        c.stop()


@pytest.mark.slow  # starts a Dask cluster
def test_a_study_on_a_real_cluster_through_the_cli(cluster, tmp_path, capsys):
    from abslab import cli

    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent("""
        name = "cluster"
        draws = 4
        bases = ["stop-20-dry-asphalt"]
        controllers = ["pid", "bang_bang"]
        [[factors]]
        field = "initial.speed"
        dist = "uniform"
        low = 15.0
        high = 25.0
    """))
    assert cli.main(["study", str(p), "--scheduler", cluster.address, "--out",
                     str(tmp_path / "out"), "--no-progress"]) == 0
    df = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    assert len(df) == 8 and df["key"].is_unique and set(df["status"]) == {"terminated"}
    local = run_study(load_study(p), tmp_path / "local", workers=1, progress=False)
    assert df["stop_distance"].tolist() == local["stop_distance"].tolist()
    assert "stop_distance: mean" in capsys.readouterr().out


KILL_STUDY = {"name": "kill", "seed": 5, "draws": 40, "bases": ["stop-20-dry-asphalt"],
              "controllers": ["pid", "neurofuzzy"],
              "factors": [{"field": "initial.speed", "dist": "uniform", "low": 15.0,
                           "high": 30.0}]}


def _study_script(tmp: Path, out: Path, extra: str = "") -> Path:
    s = tmp / "client.py"
    s.write_text(textwrap.dedent(f"""
        from abslab.workflows.study import run_study, study_from_dict
        if __name__ == "__main__":  # a local cluster's workers start by importing the script
            st = study_from_dict({KILL_STUDY!r})
            run_study(st, {str(out)!r}, chunk=2, progress=False{extra})
    """))
    return s


def _agg(df: pd.DataFrame) -> pd.DataFrame:
    return df.groupby("controller")[["stop_distance", "iae", "lockup_time"]].agg(
        ["mean", "median"]).round(12)


@pytest.mark.slow  # starts a Dask cluster
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_client_resumes_with_every_key_once(tmp_path):
    out = tmp_path / "killed"
    client = subprocess.Popen([sys.executable, str(_study_script(tmp_path, out, ", workers=2"))])
    t0 = time.time()
    while len(list((out / "rows").glob("part-*.parquet"))) < 3:
        assert client.poll() is None, "the study ended before it could be killed"
        assert time.time() - t0 < 120
        time.sleep(0.1)
    family = descendants_of(client.pid)
    assert family, "the local cluster's processes were not found"
    client.send_signal(signal.SIGKILL)
    client.wait()
    t1 = time.time()
    while any(alive(p) for p in family) and time.time() - t1 < 15:
        time.sleep(0.2)
    assert not [p for p in family if alive(p)], "the cluster outlived its killed client"
    partial = len(read_dataset(out / "rows"))
    assert 0 < partial < 80
    resumed = run_study(study_from_dict(KILL_STUDY), out, workers=2, progress=False)
    whole = read_dataset(out / "rows")
    assert whole["key"].is_unique and len(whole) == len(resumed) == 80
    fresh = run_study(study_from_dict(KILL_STUDY), tmp_path / "fresh", workers=2,
                      progress=False)
    pd.testing.assert_frame_equal(_agg(resumed), _agg(fresh))


@pytest.mark.slow  # starts a Dask cluster
def test_a_killed_worker_loses_nothing(cluster, tmp_path):
    out = tmp_path / "wk"
    client = subprocess.Popen([sys.executable, str(_study_script(
        tmp_path, out, f", scheduler={cluster.address!r}"))])
    t0 = time.time()
    while len(list((out / "rows").glob("part-*.parquet"))) < 2:
        assert client.poll() is None and time.time() - t0 < 120
        time.sleep(0.1)
    os.kill(cluster.workers[0].pid, signal.SIGKILL)  # mid-study: its task is re-run elsewhere
    assert client.wait(timeout=180) == 0
    whole = read_dataset(out / "rows")
    assert whole["key"].is_unique and len(whole) == 80
    fresh = run_study(study_from_dict(KILL_STUDY), tmp_path / "fresh", workers=2,
                      progress=False)
    got = run_study(study_from_dict(KILL_STUDY), out, workers=1, progress=False)  # no new runs
    pd.testing.assert_frame_equal(_agg(got), _agg(fresh))


@pytest.mark.slow  # starts a Dask cluster
def test_seeded_tuning_reproduces_and_improves_on_the_presets(tmp_path):
    from abslab.workflows.tune import TuneConfig, tune

    cfg = TuneConfig(controllers=["smc", "bang_bang"], trials=6, batch=3, holdout_draws=2,
                     holdout=["stop-20-dry-asphalt"], seed=7)
    a = tune(cfg, tmp_path / "a", workers=2, progress=False, say=None)
    b = tune(cfg, tmp_path / "b", workers=2, progress=False, say=None)
    ta = pd.read_csv(tmp_path / "a" / "trials.csv")
    tb = pd.read_csv(tmp_path / "b" / "trials.csv")
    pd.testing.assert_frame_equal(ta, tb)
    assert a["tuned"] == b["tuned"]
    assert (tmp_path / "a" / "tuned.toml").read_text() == (tmp_path / "b" / "tuned.toml"
                                                          ).read_text()
    # every controller got the same budget, and the tuner beat the preset on training
    assert ta.groupby("controller").size().to_dict() == {"bang_bang": 6, "smc": 6}
    assert a["best"]["smc"]["tuned"] < a["best"]["smc"]["preset"]
    for c, v in a["best"].items():
        assert v["tuned"] <= v["preset"], c
    # the tuned presets load as a study's presets and run
    assert "smc_tuned" in (tmp_path / "a" / "tuned.toml").read_text()
    held = pd.read_parquet(tmp_path / "a" / "holdout" / "runs.parquet")
    assert set(held["controller"]) == {"smc", "smc_tuned", "bang_bang", "bang_bang_tuned"}


def test_tuning_on_the_valves_runs_every_test_on_them_and_scores_switching():
    from abslab.workflows.tune import TuneConfig, _holdout_study, _test_dict, score

    cfg = TuneConfig(actuator="valves", w_switch=0.5, sensors=SensorModel(preset="production"))
    d = _test_dict("stop-20-dry-asphalt", cfg)
    assert d["plant"]["actuator"] == "valves"
    assert d["plant"]["actuator_params"] == {"command": "torque"}
    assert d["sensors"]["vehicle_speed"] == "fused"
    study = _holdout_study(cfg, Path("presets.toml"))
    assert study.fixed["plant.actuator"] == "valves"
    row = {"status": "terminated", "stop_distance": 20.0, "iae": 0.0, "lockup_time": 0.0,
           "command_tv_per_s": 0.0, "switches_per_s": 200.0}
    # 200 changes per second at 0.5 per hundred: one more than the distance term alone
    assert score(row, 20.0, cfg, 3000.0) == pytest.approx(2.0)

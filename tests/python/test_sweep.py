"""Sweeps on Dask: identical rows whatever the cluster and chunking, runs that really vary,
bad paths refused before any run, a killed worker and an interrupted sweep resumed without a
lost or repeated run, the CLI and its maps, and the planner's verdict against the Rapier plant
on the μ × mass grid of docs/sweeps.md."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pandas as pd
import pytest
from distributed import Client, LocalCluster

import coopgrasp as cg
from coopgrasp.sweeps import TIMING_COLUMNS, parse_param, read
from coopgrasp.sweeps.plan import build, run_seed

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
THREE = os.path.join(ROOT, "scenarios", "paper_three_supports.toml")

# 4 × 3 grid × 2 draws = 24 runs on Rapier, with joint noise so that every run's seed matters.
PARAMS_24 = {
    "robots.*.contact.mu": [0.004, 0.012, 0.02, 0.04],
    "plant.object_mass_scale": [1.0, 1.3, 1.6],
    "sensing.position_noise": cg.Uniform(0.0, 2e-4),
}


def _cluster(n_workers, processes):
    return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes, dashboard_address=None, silence_logs=40)


def _without_timing(df):
    return df.drop(columns=list(TIMING_COLUMNS))


@pytest.fixture(scope="module")
def sweep_24():
    with _cluster(2, True) as cluster, Client(cluster) as client:
        return cg.sweep(THREE, PARAMS_24, n=2, seed=7, plant="rapier", duration=1.0, client=client, progress=False)


def test_same_rows_on_two_processes_and_in_process_with_other_chunks(sweep_24):
    with _cluster(1, False) as cluster, Client(cluster) as client:
        other = cg.sweep(THREE, PARAMS_24, n=2, seed=7, plant="rapier", duration=1.0, client=client, chunk=5, progress=False)
    assert len(sweep_24) == 24
    pd.testing.assert_frame_equal(_without_timing(sweep_24), _without_timing(other), check_exact=True)
    assert (sweep_24["wall_s"] > 0).all() and np.isfinite(sweep_24["solver_p99_us"]).all()


def test_rows_are_the_runs_they_name(sweep_24):
    """A row equals a run built by hand from its parameters (so a sweep that ignored a parameter
    or a seed would fail), and the grid spans outcomes."""
    row = sweep_24.iloc[9]
    d = cg.Scenario.load(THREE).to_dict()
    for robot in d["robots"]:
        robot["contact"]["mu"] = row["robots.*.contact.mu"]
    d["plant"]["object_mass_scale"] = row["plant.object_mass_scale"]
    d["sensing"]["position_noise"] = row["sensing.position_noise"]
    d["sensing"]["seed"] = run_seed(7, int(row["index"]))
    d["simulation"]["duration"] = 1.0
    summary = cg.run(cg.Scenario.from_dict(d), "rapier").summary
    assert row["rms_position_error"] == summary.rms_position_error
    assert row["max_slip"] == summary.max_slip
    assert row["sensing.position_noise"] > 0
    statuses = set(sweep_24["status"])
    assert statuses == {"infeasible_plan", "ok"}, statuses
    assert (sweep_24[sweep_24["robots.*.contact.mu"] == 0.004]["status"] == "infeasible_plan").all()
    assert len(set(sweep_24["seed"])) == 24


def test_plan_grid_order_draws_and_wildcards():
    base = cg.Scenario.default().to_dict()
    plan = build(base, {"object.mass": [1.0, 2.0], "robots.*.contact.mu": [0.1, 0.2, 0.3], "plant.mu_scale": cg.Normal(1.0, 0.1)}, 4, 3)
    assert len(plan) == 24 and plan.names == ("object.mass", "robots.*.contact.mu", "plant.mu_scale")
    first = [dict(r.values) for r in plan.runs[:6]]
    assert [(v["object.mass"], v["robots.*.contact.mu"]) for v in first] == [(1.0, 0.1), (1.0, 0.2), (1.0, 0.3), (2.0, 0.1), (2.0, 0.2), (2.0, 0.3)]
    draws = [dict(r.values)["plant.mu_scale"] for r in plan.runs]
    assert len(set(draws)) == 24 and abs(np.mean(draws) - 1.0) < 0.1
    assert parse_param("a.b=0:1:3") == ("a.b", [0.0, 0.5, 1.0])
    assert parse_param("m=paper,active_set") == ("m", ["paper", "active_set"])
    assert parse_param("x=U(1,2)") == ("x", cg.Uniform(1.0, 2.0))
    assert parse_param("x=N(0,0.5)") == ("x", cg.Normal(0.0, 0.5))


@pytest.mark.parametrize(
    "params, words",
    [
        ({"robots.0.contact.muu": [0.1]}, ["robots.0.contact.muu", "unknown key"]),
        ({"robots.9.contact.mu": [0.1]}, ["robots.9.contact.mu", "out of range"]),
        ({"object.mass.x": [1.0]}, ["object.mass.x", "is a value"]),
        ({"robots.first.contact.mu": [0.1]}, ["robots.first.contact.mu", "integer"]),
        ({"object.mass": []}, ["object.mass", "empty"]),
        ({"object.mass": 2.0}, ["object.mass", "list of values"]),
    ],
)
def test_bad_paths_are_scenario_errors_before_any_run(params, words):
    # An unreachable scheduler: reaching it would mean a run had been started.
    with pytest.raises(cg.ScenarioError) as e:
        cg.sweep(THREE, params, client="tcp://127.0.0.1:9", progress=False)
    for word in words:
        assert word in str(e.value)


def test_bad_values_are_error_rows_not_a_lost_sweep():
    with _cluster(1, False) as cluster, Client(cluster) as client:
        df = cg.sweep(THREE, {"object.mass": [-1.0, 2.0]}, duration=0.05, client=client, progress=False)
    assert list(df["status"]) == ["error", "ok"]
    assert df["reason"][0] == "ScenarioError: <dict>: object.mass: expected a number > 0, got -1"
    assert pd.isna(df["rms_position_error"][0]) and pd.isna(df["carried"][0])


def test_missing_extra_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(ImportError, match=r"missing: pyarrow.*coopgrasp\[sweep\]"):
        cg.sweep(THREE, {"object.mass": [1.0]}, progress=False)


def _parts(out):
    return sorted(n for n in os.listdir(out) if n.startswith("part-"))


def test_killed_worker_and_interrupted_sweep_resume_without_loss_or_repeat(tmp_path):
    # The values the command line below gives (integers stay integers; lo:hi:count is linspace).
    params = {"controller.omega_n": [15, 20, 25], "plant.object_mass_scale": [float(x) for x in np.linspace(1.0, 1.7, 8)]}
    with _cluster(1, False) as cluster, Client(cluster) as client:
        reference = cg.sweep(THREE, params, duration=1.0, client=client, progress=False)
    out = str(tmp_path / "sweep")
    cli = [sys.executable, "-m", "coopgrasp", "sweep", THREE, "--duration", "1.0", "--workers", "2", "--chunk", "1", "--out", out, "--quiet"]
    cli += [f"--param=controller.omega_n=15,20,25", "--param=plant.object_mass_scale=1:1.7:8"]
    proc = subprocess.Popen(cli, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while (not os.path.isdir(out) or len(_parts(out)) < 4) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "resume" in err
    before = {n: os.stat(os.path.join(out, n)).st_mtime_ns for n in _parts(out)}
    assert 4 <= len(before) < 24, before

    killed = []
    with _cluster(2, True) as cluster, Client(cluster) as client:
        pids = list(client.run(os.getpid).values())

        def kill_one_worker_midway():
            while len(_parts(out)) < len(before) + 2:
                time.sleep(0.02)
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

        killer = threading.Thread(target=kill_one_worker_midway, daemon=True)
        killer.start()
        resumed = cg.sweep(THREE, params, duration=1.0, client=client, chunk=1, out=out, progress=False)
        killer.join(timeout=30)
    assert killed, "the worker was not killed during the resumed sweep"
    pd.testing.assert_frame_equal(_without_timing(resumed), _without_timing(reference), check_exact=True)
    # The parts written before the interruption are untouched, and every run is stored once.
    assert {n: os.stat(os.path.join(out, n)).st_mtime_ns for n in before} == before
    stored = pd.concat([pd.read_parquet(os.path.join(out, n)) for n in _parts(out)])
    assert sorted(stored["index"]) == list(range(24))
    pd.testing.assert_frame_equal(_without_timing(read(out)), _without_timing(reference), check_exact=True)
    # The same out with another sweep is refused.
    with pytest.raises(cg.ScenarioError, match="different sweep"):
        cg.sweep(THREE, {"controller.omega_n": [10.0]}, duration=1.0, out=out, progress=False)


def test_cli_sweep_prints_a_summary_and_plot_sweep_writes_maps(tmp_path):
    out = str(tmp_path / "s")
    cli = [sys.executable, "-m", "coopgrasp", "sweep", THREE, "--param", "robots.*.contact.mu=0.004,0.04", "--param", "plant.object_mass_scale=1,1.5"]
    r = subprocess.run(cli + ["--plant", "rapier", "--duration", "1.0", "--workers", "1", "--out", out], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "4 runs in" in r.stdout and "planner verdict matches the plant" in r.stdout
    assert "sweep [" in r.stderr  # progress, even when not on a terminal
    r = subprocess.run([sys.executable, "-m", "coopgrasp", "plot-sweep", out], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    names = sorted(os.path.basename(p) for p in r.stdout.split())
    assert names == ["max_mass_scale.png", "max_slip.png", "outcome.png", "planner_vs_plant.png", "required_mu_scale.png", "rms_position_error.png"]
    from PIL import Image

    data = json.loads(Image.open(os.path.join(out, "maps", "outcome.png")).text["Description"])
    assert data["x"] == "robots.*.contact.mu" and data["y"] == "plant.object_mass_scale"
    assert data["cells"] == [["infeasible_plan", "ok"], ["infeasible_plan", "ok"]]
    r = subprocess.run([sys.executable, "-m", "coopgrasp", "sweep", THREE, "--param", "robots.0.nope=1", "--out", out], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "robots.0.nope" in r.stderr


# docs/sweeps.md: the μ × mass grid on the Rapier plant, 10 s runs.
GRID_MU = "robots.*.contact.mu"
GRID_MASS = "plant.object_mass_scale"


def test_planner_verdict_matches_the_rapier_plant_on_the_mu_mass_grid():
    params = {GRID_MU: [float(x) for x in np.linspace(0.004, 0.04, 10)], GRID_MASS: [float(x) for x in np.linspace(1.0, 1.6, 7)]}
    with _cluster(2, True) as cluster, Client(cluster) as client:
        df = cg.sweep(THREE, params, plant="rapier", client=client, progress=False)
    assert len(df) == 70
    assert (df["plan_carries"] == df["carried"]).all(), df[df["plan_carries"] != df["carried"]][[GRID_MU, GRID_MASS, "status", "plan_verdict"]]
    counts = df["status"].value_counts().to_dict()
    assert counts == {"ok": 49, "dropped": 14, "infeasible_plan": 7}, counts


def test_planner_verdict_matches_the_rapier_plant_at_the_friction_boundary():
    params = {GRID_MU: [float(x) for x in np.linspace(0.008, 0.012, 9)], GRID_MASS: [1, 1.6]}
    with _cluster(2, True) as cluster, Client(cluster) as client:
        df = cg.sweep(THREE, params, plant="rapier", client=client, progress=False)
    assert (df["plan_carries"] == df["carried"]).all(), df[df["plan_carries"] != df["carried"]][[GRID_MU, GRID_MASS, "status", "plan_verdict"]]
    counts = df["status"].value_counts().to_dict()
    assert counts == {"dropped": 11, "infeasible_plan": 5, "slipped": 2}, counts
    # At μ = 0.011 the mass decides, and the planner sees it.
    at = df[np.isclose(df[GRID_MU], 0.011)]
    assert list(at["plan_verdict"]) == ["no_distribution", "feasible"] and list(at["carried"]) == [False, True]

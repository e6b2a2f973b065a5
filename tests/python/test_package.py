"""The Python package end to end: scenarios, runs on both plants, read_mcap == run, the
controller stepped from Python, the figures, every exception type, Ctrl-C, and the stubs."""

import dataclasses
import json
import pathlib
import signal
import subprocess
import sys
import threading
import types

import numpy as np
import pytest

import coopgrasp as cg

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def test_scenario_load_dict_round_trip():
    s = cg.Scenario.load(SCENARIOS / "paper_three_supports.toml")
    d = s.to_dict()
    assert d["name"] == "paper_three_supports" and len(d["robots"]) == 3
    again = cg.Scenario.from_dict(d)
    assert again.to_dict() == d
    d["robots"][0]["contact"]["mu"] = 0.3
    assert cg.Scenario.from_dict(d).to_dict()["robots"][0]["contact"]["mu"] == 0.3


def test_scenario_errors_carry_location(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (SCENARIOS / "paper_three_supports.toml").read_text().replace("dt = 0.001", "dt = -0.001")
    bad.write_text(text)
    with pytest.raises(cg.ScenarioError) as e:
        cg.Scenario.load(bad)
    line = next(i for i, l in enumerate(text.splitlines(), 1) if l.startswith("dt = -0.001"))
    assert e.value.file == str(bad) and e.value.line == line and e.value.column > 0
    assert e.value.message == "expected a number > 0, got -0.001" and isinstance(e.value, ValueError)
    d = cg.Scenario.default().to_dict()
    d["simulation"]["unknown_key"] = 1
    with pytest.raises(cg.ScenarioError, match="unknown field `unknown_key`"):
        cg.Scenario.from_dict(d)
    with pytest.raises(cg.ScenarioError, match='plant: expected "model" or "rapier"'):
        cg.run(cg.Scenario.default(), "bullet", duration=0.01)


@pytest.fixture(scope="module")
def model_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.mcap"
    return cg.run(SCENARIOS / "paper_three_supports.toml", "model", duration=2.0, mcap=path), path


def test_read_mcap_equals_run(model_run):
    run, path = model_run
    back = cg.read_mcap(path)
    assert back.complete and len(back) == len(run) == 200
    assert back.differences(run) == []
    assert back.summary == run.summary and back.scenario == run.scenario
    # The run is the paper scenario tracked on the model plant: Σf = F and tiny errors.
    assert np.allclose(run.planned_forces.sum(axis=1), run.object_force, atol=1e-9)
    assert np.all(np.linalg.norm(run.position_error[run.time >= 1.0], axis=1) < 1e-6)
    assert list(run.status) == ["optimal"] * len(run)
    # Tool positions logged (FK) agree with the object pose and the grasp.
    contact = np.array(run.scenario["robots"][0]["contact"]["position"])
    from coopgrasp._series import rotation_from_quaternion

    expected = run.position + np.einsum("nij,j->ni", rotation_from_quaternion(run.orientation), contact)
    assert np.allclose(run.tool_positions[0][run.time >= 1.0], expected[run.time >= 1.0], atol=1e-6)


def test_rapier_run_through_python():
    run = cg.run(SCENARIOS / "paper_three_supports.toml", "rapier", duration=1.5)
    assert run.plant == "rapier" and run.slip_distance is not None
    assert run.in_contact.all()
    assert np.all(run.measured_tangential_force <= run.mu * run.measured_normal_force * (1 + 1e-6))
    assert run.summary is not None and run.summary.max_slip < 1e-3


def test_dataframe(model_run):
    pd = pytest.importorskip("pandas")
    df = model_run[0].to_dataframe()
    assert isinstance(df, pd.DataFrame) and len(df) == 200 and "robot1.f_z" in df.columns


def test_controller_steps_from_python_like_the_run():
    s = cg.Scenario.load(SCENARIOS / "paper_three_supports.toml")
    c = cg.Controller(s)
    plant = cg.Plant(s, "model")
    state = c.initial_state()
    assert isinstance(state, cg.State) and np.array_equal(plant.state.position, state.position)
    for _ in range(300):
        tau = c.tick(state)
        assert len(tau) == 3 and tau[0].shape == (6,)
        state = plant.step(tau).state
    run = cg.run(s, "model", duration=0.31)
    # The Python loop reproduces the Rust loop (sample at t = 0.30 s).
    i = int(np.argmin(abs(run.time - 0.30)))
    assert abs(state.t - 0.30) < 1e-9
    assert np.allclose(state.position, run.position[i], atol=1e-12)
    assert np.allclose(state.q[0], run.q[0][i], atol=1e-10)
    info = c.last_command()
    assert isinstance(info, cg.Command)
    assert info.status == "optimal" and info.reason == "" and info.planned.shape == (3, 6)
    with pytest.raises(cg.DimensionError, match=r"state\.q\[1\]: expected 6 joints, got 2"):
        c.tick(dataclasses.replace(state, q=[state.q[0], np.array([0.0, 1.0]), state.q[2]]))
    partial = types.SimpleNamespace(**{f.name: getattr(state, f.name) for f in dataclasses.fields(state) if f.name != "omega"})
    with pytest.raises(cg.DimensionError, match='missing field "omega"'):
        c.tick(partial)
    with pytest.raises(cg.ModelError, match="not a rotation matrix"):
        c.tick(dataclasses.replace(state, rotation=np.eye(3) * 2))


def test_unreachable_scenario_raises():
    d = cg.Scenario.default().to_dict()
    d["robots"][0]["base_xyz"] = [10.0, 0.0, 0.0]
    with pytest.raises(cg.UnreachableError, match="robot1"):
        cg.Controller(cg.Scenario.from_dict(d))


def test_infeasible_distribution_raises_for_status():
    positions = np.array([[0.1, 0, -0.1], [-0.1, 0, -0.1]])
    d = cg.distribute(positions, [0, 0, -20.0, 0, 0, 0], mu=0.5)  # pulling down through contacts pushing up
    assert d.status == "infeasible"
    with pytest.raises(cg.InfeasibleError) as e:
        d.raise_for_status()
    assert e.value.status == "infeasible" and e.value.conflict
    ok = cg.distribute(positions, [0, 0, 20.0, 0, 0, 0], mu=0.5)
    assert ok.raise_for_status() is ok


def test_log_errors(tmp_path):
    with pytest.raises(cg.LogFileNotFoundError, match="no such file"):
        cg.read_mcap(tmp_path / "missing.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file")
    with pytest.raises(cg.LogError):
        cg.read_mcap(junk)
    with pytest.raises(cg.LogError):
        cg.run(cg.Scenario.default(), duration=0.01, mcap=tmp_path / "no" / "such" / "dir" / "run.mcap")


def test_simulation_error_on_divergence():
    d = cg.Scenario.default().to_dict()
    # Within the scenario's gain bounds (k_v·dt = 1.9 ≤ 2, k_p·dt² = 0.9 ≤ 1; beyond them the
    # scenario is refused), but the discrete loop is unstable: the arms diverge in 19 ms.
    d["controller"] = {"kp": 9e5, "kv": 1900.0}
    with pytest.raises(cg.SimulationError, match="plant diverged|non-finite"):
        cg.run(cg.Scenario.from_dict(d), duration=1.0)


def test_ctrl_c_interrupts_a_long_run():
    s = cg.Scenario.default()
    timer = threading.Timer(0.3, lambda: signal.raise_signal(signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        cg.run(s, "rapier", duration=10_000.0)
    timer.cancel()


def test_plot_command_writes_labelled_figures(model_run, tmp_path):
    _, path = model_run
    out = tmp_path / "figs"
    r = subprocess.run([sys.executable, "-m", "coopgrasp", "plot", str(path), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from PIL import Image

    expected = {
        "fig08_path": {"x (m)", "y (m)", "z (m)"},
        "fig09_object": {"x (m)", "z (m)", "yaw φ (rad)", "time (s)"},
        "fig10_tool_poses": {"robot1 x (m)", "time (s)"},
        "fig11_tool_errors": {"position error (m)", "orientation error (rad)"},
        "fig12_joints": {"time (s)"},
        "fig13_torques": {"time (s)"},
        "fig14_forces": {"f_x (N)", "f_z (N)", "time (s)"},
        "fig14_friction": {"squared force (N²)", "time (s)"},
    }
    for name, labels in expected.items():
        png = out / f"{name}.png"
        assert png.stat().st_size > 10_000, name
        with Image.open(png) as im:
            assert im.size[0] > 500
            stored = set(json.loads(im.info["Description"]))
        assert labels <= stored, (name, stored)
    bad = subprocess.run([sys.executable, "-m", "coopgrasp", "plot", str(tmp_path / "none.mcap")], capture_output=True, text=True)
    assert bad.returncode == 2 and "no such file" in bad.stderr


def test_stubs_match_runtime():
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "coopgrasp", "--concise", "--ignore-disjoint-bases"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def test_check_flags_too_little_friction():
    d = cg.Scenario.default().to_dict()
    good = cg.Scenario.from_dict(d).check()
    assert isinstance(good, cg.CheckReport) and good.ok and good.samples > 100
    assert good.first_unreachable is None and good.first_infeasible is None
    assert good.min_singular_value is not None and good.min_singular_value.sigma > 0
    assert good.min_singular_value.robot in cg.Scenario.from_dict(d).robots
    for r in d["robots"]:
        r["contact"]["mu"] = 0.002
    report = cg.Scenario.from_dict(d).check()
    assert not report.ok and report.first_unreachable is None
    assert isinstance(report.first_infeasible, cg.Finding)
    t, reason = report.first_infeasible
    assert t < 1.0 and "eq. 29" in reason

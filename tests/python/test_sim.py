"""Both plants stepped from Python (`cg.Plant`), the structured results (dataclasses), the
error kinds of the simulation API, and `run == read_mcap` on the plant that slips."""

import dataclasses
import json
import math
import pathlib

import numpy as np
import pytest

import coopgrasp as cg

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper_three_supports.toml"


def drive(scenario, kind, steps):
    """The run loop in Python: controller -> plant, `steps` times; the states at each step start
    and the measured contacts of each step."""
    c = cg.Controller(scenario)
    p = cg.Plant(scenario, kind)
    assert p.kind == kind and p.dt == scenario.dt
    states, contacts = [p.state], []
    for _ in range(steps):
        step = p.step(c.tick(states[-1]))
        assert isinstance(step, cg.PlantStep) and isinstance(step.contacts, cg.Contacts)
        states.append(step.state)
        contacts.append(step.contacts)
    return states, contacts


@pytest.fixture(scope="module")
def rapier_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("rapier") / "run.mcap"
    s = cg.Scenario.load(SCENARIO)
    return s, cg.run(s, "rapier", duration=0.2, mcap=path), path


@pytest.mark.parametrize("kind", ["model", "rapier"])
def test_python_loop_reproduces_the_run(kind, rapier_run):
    """Controller + Plant driven from Python give the run's own samples (every logged one)."""
    s = rapier_run[0]
    run = rapier_run[1] if kind == "rapier" else cg.run(s, "model", duration=0.2)
    states, contacts = drive(s, kind, 200)
    assert len(run) == 20 and run.plant == kind
    every = 10  # 100 Hz log, 1 kHz loop
    for i in range(len(run)):
        st, m = states[i * every], contacts[i * every]
        assert abs(st.t - run.time[i]) < 1e-12
        np.testing.assert_allclose(st.position, run.position[i], rtol=0, atol=1e-12)
        for j in range(3):
            np.testing.assert_allclose(st.q[j], run.q[j][i], rtol=0, atol=1e-12)
            np.testing.assert_allclose(st.v[j], run.v[j][i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(m.force[:, :3], run.actual_forces[i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(m.normal_force, run.measured_normal_force[i], rtol=0, atol=1e-9)
        np.testing.assert_allclose(m.slip_distance, run.slip_distance[i], rtol=0, atol=1e-12)
        assert np.array_equal(m.in_contact, run.in_contact[i])


@pytest.mark.parametrize("kind", ["model", "rapier"])
def test_plant_holds_the_object_under_the_controller(kind):
    """A static hold (the paper's arms, the object at rest at 1.2 m): 0.3 s under the
    controller's torques keeps the object in place and every contact closed, inside its
    friction cone, pushing."""
    d = cg.Scenario.load(SCENARIO).to_dict()
    d["trajectory"] = {"z": {"a": 1.2}}
    s = cg.Scenario.from_dict(d)
    states, contacts = drive(s, kind, 300)
    start, end = states[0], states[-1]
    assert end.t == pytest.approx(0.3)
    np.testing.assert_allclose(start.position, [0.0, 0.0, 1.2], atol=1e-12)
    assert np.linalg.norm(end.position - start.position) < 1e-3
    assert np.linalg.norm(end.velocity) < 1e-2
    for m in contacts:
        assert m.in_contact.all() and (m.normal_force > 0).all()
        assert (m.friction_utilisation <= 1 + 1e-6).all()
        assert m.force.shape == (3, 6) and m.losses.dtype == np.int64
    # The contact forces carry the object: their vertical sum balances its weight (± inertia).
    weight = 9.81 * s.to_dict()["object"]["mass"]
    assert abs(contacts[-1].force[:, 2].sum() - weight) < 0.05 * weight


def test_plant_reset_replays_a_step():
    s = cg.Scenario.load(SCENARIO)
    c, p = cg.Controller(s), cg.Plant(s, "model")
    s0 = p.state
    tau = c.tick(s0)
    first = p.step(tau).state
    p.step(tau)
    p.reset(s0)
    assert p.state.t == s0.t and np.array_equal(p.state.position, s0.position)
    again = p.step(tau).state
    assert again.t == first.t and np.array_equal(again.position, first.position)
    assert all(np.array_equal(a, b) for a, b in zip(again.q, first.q))


def test_plant_errors():
    s = cg.Scenario.load(SCENARIO)
    with pytest.raises(cg.ScenarioError, match='plant: expected "model" or "rapier"'):
        cg.Plant(s, "bullet")  # type: ignore[arg-type]
    p = cg.Plant(s, "rapier")
    tau = [np.zeros(6)] * 3
    with pytest.raises(cg.DimensionError, match=r"torques\[1\]: expected 6 joints, got 2"):
        p.step([np.zeros(6), np.zeros(2), np.zeros(6)])
    with pytest.raises(cg.DimensionError, match=r"torques: expected 3 arms, got 2"):
        p.step(tau[:2])
    bad = [np.zeros(6), np.zeros(6), np.array([0, 0, np.nan, 0, 0, 0])]
    with pytest.raises(cg.DimensionError, match=r"torques\[2\]\[2\] is not finite"):
        p.step(bad)
    state = p.state
    with pytest.raises(cg.DimensionError, match=r"state\.v: expected 3 robots, got 1"):
        p.reset(dataclasses.replace(state, v=state.v[:1]))
    with pytest.raises(cg.ModelError, match="not a rotation matrix"):
        p.reset(dataclasses.replace(state, rotation=-np.eye(3)))
    # A failed call leaves the plant as it was.
    assert p.state.t == state.t and np.array_equal(p.state.position, state.position)


def test_error_kinds():
    assert issubclass(cg.InternalError, cg.CoopgraspError) and issubclass(cg.InternalError, RuntimeError)
    assert not issubclass(cg.InternalError, cg.SimulationError)
    assert issubclass(cg.SimulationError, RuntimeError) and issubclass(cg.LogError, OSError)
    for cls in (cg.ScenarioError, cg.ModelError, cg.DimensionError, cg.UnreachableError):
        assert issubclass(cls, ValueError)
    d = cg.Scenario.default().to_dict()
    d["robots"][0]["base_xyz"] = [10.0, 0.0, 0.0]
    far = cg.Scenario.from_dict(d)
    for make in (lambda: cg.Plant(far), lambda: cg.run(far, duration=0.01)):
        with pytest.raises(cg.UnreachableError, match="robot 'robot1' cannot reach its grasp"):
            make()
    d = cg.Scenario.default().to_dict()
    d["robots"][1]["weights"] = [1.0, 2.0]
    with pytest.raises(cg.ModelError, match=r"weights: expected 6 entries"):
        cg.Controller(cg.Scenario.from_dict(d))
    with pytest.raises(cg.DimensionError, match="duration must be a positive number"):
        cg.run(cg.Scenario.default(), duration=-1.0)


def test_results_are_dataclasses(rapier_run):
    s, run, path = rapier_run
    c = cg.Controller(s)
    state = c.initial_state()
    assert dataclasses.is_dataclass(state) and [f.name for f in dataclasses.fields(state)] == [
        "t", "q", "v", "position", "rotation", "velocity", "omega"
    ]
    assert state.rotation.shape == (3, 3) and len(state.q) == 3 and state.t == 0.0
    c.tick(state)
    cmd = c.last_command()
    assert dataclasses.is_dataclass(cmd) and cmd.wrench.shape == (6,) and len(cmd.torques) == 3
    # Σ planned forces = the object force F (the force distribution's equality).
    np.testing.assert_allclose(cmd.planned[:, :3].sum(axis=0), cmd.wrench[:3], atol=1e-9)
    assert cmd.saturated == 0 and cmd.solve_time > 0
    # The summary is typed and is the one stored in the log, field for field.
    summary = run.summary
    assert isinstance(summary, cg.RunSummary) and summary.plant == "rapier" and summary.steps == 200
    assert summary.dropped_at is None and math.isfinite(summary.real_time_factor) and summary.real_time_factor > 0
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        stored = {m.name: m.metadata["json"] for m in make_reader(f).iter_metadata()}
    assert [f.name for f in dataclasses.fields(cg.RunSummary)] == list(json.loads(stored["coopgrasp.summary"]))
    assert cg.RunSummary._from_json(json.loads(stored["coopgrasp.summary"])) == summary


def test_rapier_read_mcap_equals_run(rapier_run):
    """`run` builds its arrays from the samples, `read_mcap` from the JSON: the same numbers."""
    _, run, path = rapier_run
    back = cg.read_mcap(path)
    assert back.complete and len(back) == len(run) == 20
    assert back.differences(run) == []
    assert back.summary == run.summary and back.scenario == run.scenario and back.bases and run.bases
    assert all(np.array_equal(a, b) for a, b in zip(back.bases, run.bases))
    # A perturbed copy is told apart (the comparison can fail).
    other = dataclasses.replace(run, rpy=run.rpy + 1e-15)
    assert back.differences(other) == ["rpy"]
    # The model plant measures contacts too (always logged now).
    assert run.measured_forces is not None and np.array_equal(run.measured_forces, run.actual_forces)


def test_rpy_is_native_and_matches_the_core():
    m = cg.Model.paper_arm()
    rng = np.random.default_rng(7)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    from coopgrasp._series import rotation_from_quaternion

    got = cg._native._rpy_from_quaternions(q)
    for qi, r in zip(got, rotation_from_quaternion(q)):
        np.testing.assert_allclose(qi, m.rpy_from_rotation(r), atol=1e-12)
    with pytest.raises(cg.DimensionError, match=r"expected shape \(N, 4\)"):
        cg._native._rpy_from_quaternions(np.zeros((2, 3)))


def test_a_scenario_the_plant_cannot_simulate_is_a_scenario_error():
    d = cg.Scenario.default().to_dict()
    d["rapier"]["substeps"] = 0
    s = cg.Scenario.from_dict(d)
    for make in (lambda: cg.Plant(s, "rapier"), lambda: cg.run(s, "rapier", duration=0.01)):
        with pytest.raises(cg.ScenarioError, match="rapier plant cannot simulate this scenario: rapier.substeps"):
            make()
    assert cg.Plant(s, "model").kind == "model"  # the model plant has no substeps


def test_run_does_not_go_through_json(monkeypatch):
    """`run` hands over the loop's own arrays: no JSON is parsed on the way (read_mcap does)."""

    def no_json(*args, **kwargs):
        raise AssertionError("run parsed JSON")

    monkeypatch.setattr(json, "loads", no_json)
    monkeypatch.setattr(json, "load", no_json)
    run = cg.run(cg.Scenario.load(SCENARIO), "model", duration=0.05)
    assert len(run) == 5 and run.summary is not None and run.summary.steps == 50
    assert run.scenario is not None and run.scenario["name"] == "paper_three_supports"


def test_command_exposes_the_desired_motion_of_the_tick():
    """The default scenario's trajectory, written out here by hand (a + b sin(ω t) per
    coordinate; yaw 0.2 sin t, pitch 0.01 sin 0.3 t), at the middle of the first step."""
    s = cg.Scenario.default()
    c = cg.Controller(s)
    c.tick(c.initial_state())
    d = c.last_command().desired
    t = 0.5 * s.dt
    np.testing.assert_allclose(d.position, [0.05 * np.sin(0.3 * t), 0.05 * np.sin(0.2 * t), 1.2 + 0.05 * np.sin(2 * t)], rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.velocity, [0.015 * np.cos(0.3 * t), 0.01 * np.cos(0.2 * t), 0.1 * np.cos(2 * t)], rtol=0, atol=1e-15)
    np.testing.assert_allclose(d.acceleration, [-0.0045 * np.sin(0.3 * t), -0.002 * np.sin(0.2 * t), -0.2 * np.sin(2 * t)], rtol=0, atol=1e-15)
    yaw, pitch = 0.2 * np.sin(t), 0.01 * np.sin(0.3 * t)
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    np.testing.assert_allclose(d.rotation, rz @ ry, rtol=0, atol=1e-15)
    assert isinstance(d, cg.ObjectMotion)

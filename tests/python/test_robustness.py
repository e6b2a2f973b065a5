"""The scenario's `[plant]` truth and `[sensing]` tables from Python, seeded noise reproducible
through `cg.run`, the check's margins (`CheckReport.required_mu_scale`, `max_mass_scale`), the
new summary figures, and input poses checked by the core (bottom row of a 4×4)."""

import math

import numpy as np
import pytest

import coopgrasp as cg


def noisy(seed):
    d = cg.Scenario.default().to_dict()
    d["sensing"] = {"position_noise": 1e-4, "velocity_noise": 1e-3, "wrench_noise": 0.05, "seed": seed}
    return cg.Scenario.from_dict(d)


def test_plant_and_sensing_tables_round_trip():
    d = cg.Scenario.default().to_dict()
    d["plant"] = {"object_mass_scale": 1.3, "effort_limit": [100.0, 200.0, 300.0]}
    d["sensing"] = {"delay": 0.002, "seed": 4}
    back = cg.Scenario.from_dict(d).to_dict()
    assert back["plant"]["object_mass_scale"] == 1.3 and back["plant"]["effort_limit"] == [100.0, 200.0, 300.0]
    assert back["sensing"]["delay"] == 0.002 and back["sensing"]["seed"] == 4
    # The round trip through TOML keeps them.
    again = cg.Scenario.from_toml(cg.Scenario.from_dict(d).to_toml()).to_dict()
    assert again["plant"] == back["plant"] and again["sensing"] == back["sensing"]


@pytest.mark.parametrize("table,key", [("plant", "object_mass_scal"), ("sensing", "dely")])
def test_unknown_keys_are_named(table, key):
    d = cg.Scenario.default().to_dict()
    d[table] = {key: 1.0}
    with pytest.raises(cg.ScenarioError, match=key):
        cg.Scenario.from_dict(d)


def test_effort_limit_per_robot_needs_one_per_robot():
    d = cg.Scenario.default().to_dict()
    d["plant"] = {"effort_limit": [100.0, 200.0]}
    with pytest.raises(cg.ScenarioError, match="expected one number or 3"):
        cg.Scenario.from_dict(d)


def test_seeded_noise_is_reproducible():
    a = cg.run(noisy(7), duration=0.1, reproducible=True)
    b = cg.run(noisy(7), duration=0.1, reproducible=True)
    assert a.equals(b), a.differences(b)
    assert a.summary == b.summary and a.summary.real_time_factor == 0
    c = cg.run(noisy(8), duration=0.1, reproducible=True)
    assert not a.equals(c)


def test_summary_has_the_new_figures():
    d = cg.Scenario.default().to_dict()
    d["controller"]["estimate_mass"] = True
    d["plant"] = {"effort_limit": 1000.0}
    s = cg.run(cg.Scenario.from_dict(d), duration=0.1).summary
    assert s.held_ticks == s.non_optimal_steps and s.margin_relaxed_ticks >= 0 and s.ill_conditioned_ticks >= 0
    assert 0 < s.max_planned_torque_use < math.inf
    assert s.plant_saturated_torques == 0
    assert s.estimated_mass is not None and s.estimated_mass > 0
    plain = cg.run(cg.Scenario.default(), duration=0.1).summary
    assert plain.plant_saturated_torques is None and plain.estimated_mass is None


def test_command_flags():
    c = cg.Controller(cg.Scenario.default())
    c.tick(c.initial_state())
    cmd = c.last_command()
    assert cmd.status == "optimal" and not cmd.held and not cmd.margin_relaxed and not cmd.ill_conditioned
    assert 0 < cmd.torque_use < math.inf


def test_check_reports_margins():
    report = cg.Scenario.default().check()
    assert isinstance(report.required_mu_scale, cg.Margin) and isinstance(report.max_mass_scale, cg.Margin)
    mu, t = report.required_mu_scale
    # Feasible as given: the plan needs at most the scenario's μ.
    assert 0 < mu <= 1.0 and t >= 0
    assert report.max_mass_scale.scale >= 1.0 and report.max_mass_scale.t >= 0


def test_pose_bottom_row_is_checked():
    m = cg.Model.paper_arm()
    target = m.fk(np.zeros(6))
    m.ik(target, np.zeros(6))
    bad = target.copy()
    bad[3, 0] = 0.5
    with pytest.raises(cg.ModelError, match=r"target: bottom row of the homogeneous pose must be \[0, 0, 0, 1\]"):
        m.ik(bad, np.zeros(6))
    base = np.eye(4)
    base[3, 3] = 2.0
    with pytest.raises(cg.ModelError, match="base: bottom row"):
        cg.Model.paper_arm(base)


def test_state_rotation_checked_by_the_core():
    c = cg.Controller(cg.Scenario.default())
    state = c.initial_state()
    state.rotation = -np.eye(3)
    with pytest.raises(cg.ModelError, match=r"state\.rotation is not a rotation matrix.*reflection"):
        c.tick(state)


def test_centre_of_mass_estimate_and_settled_slip_from_python():
    """`estimate_com` through `Scenario.from_dict`: the summary's estimate finds the plant's
    1 cm offset (the Rust test checks it on both plants); the new filters' keys are accepted, and
    0 turns `robust`'s off."""
    d = cg.Scenario.default().to_dict()
    d["plant"] = {"object_com_offset": [0.01, 0.0, 0.0]}
    d["controller"]["estimate_com"] = True
    s = cg.run(cg.Scenario.from_dict(d), duration=3.0).summary
    assert isinstance(s.estimated_com, tuple) and len(s.estimated_com) == 3
    assert abs(s.estimated_com[0] - 0.01) < 1e-4 and abs(s.estimated_com[1]) < 1e-4
    assert s.max_slip_settled == 0.0  # the model plant's grasp cannot slide
    d["controller"].update({"robust": True, "joint_filter": 0.0, "pose_filter": 0.05})
    back = cg.Scenario.from_dict(d).to_dict()["controller"]
    assert back["joint_filter"] == 0.0 and back["pose_filter"] == 0.05
    d["controller"]["joint_filter"] = -1.0
    with pytest.raises(cg.ScenarioError, match="expected a number >= 0, got -1"):
        cg.Scenario.from_dict(d)
    assert cg.run(cg.Scenario.default(), duration=0.1).summary.estimated_com is None


def test_tick_of_an_overflowing_state_is_a_typed_error():
    """Finite input whose dynamics overflow (joint velocities of 1e300) is a ModelError naming
    the tick, not a panic."""
    c = cg.Controller(cg.Scenario.default())
    state = c.initial_state()
    state.v = [np.full_like(v, 1e300) for v in state.v]
    with pytest.raises(cg.ModelError, match="Controller.tick: .*not finite"):
        c.tick(state)
    # The controller is still usable.
    c.tick(c.initial_state())
    assert c.last_command().status == "optimal"

"""Models that travel: Model.to_urdf() loaded by Pinocchio (FK, RNEA, CRBA against ours at 100
random states, for the paper arm and an MDH table), and URDF → Model → URDF as a fixed point."""

import numpy as np
import pinocchio as pin
import pytest

import coopgrasp as cg
from conftest import robots_dir
from test_pinocchio import ROBOTS, _rows_of_paper_arm, random_state

TOL = 1e-9


def _pin_configuration(model, q):
    """Pinocchio's configuration of angles `q`: a continuous joint is (cos q, sin q) there."""
    out = []
    for joint, x in zip(list(model.joints)[1:], q):
        out += [np.cos(x), np.sin(x)] if joint.nq == 2 else [x]
    return np.array(out)


def _exported_models():
    rows, tool = _rows_of_paper_arm()
    c, s = np.cos(0.4), np.sin(0.4)
    base = np.array([[c, -s, 0, 0.3], [s, c, 0, -0.2], [0, 0, 1, 0.5], [0, 0, 0, 1.0]])
    return {
        "paper_arm": cg.Model.paper_arm(base),
        "mdh": cg.Model.from_mdh(rows, tool=tool, name="table"),
    }


@pytest.mark.parametrize("name", ["paper_arm", "mdh"])
def test_exported_urdf_loads_in_pinocchio_and_agrees(name, rng, tmp_path):
    ours = _exported_models()[name]
    text = ours.to_urdf()
    model = pin.buildModelFromXML(text)
    data = model.createData()
    assert list(model.names)[1:] == ours.joint_names
    tip = model.getFrameId(ours.urdf_tool_link)
    for _ in range(100):
        q, v, a = random_state(rng, ours)
        qp = _pin_configuration(model, q)
        pin.framesForwardKinematics(model, data, qp)
        np.testing.assert_allclose(data.oMf[tip].homogeneous, ours.fk(q), rtol=0, atol=TOL)
        np.testing.assert_allclose(pin.rnea(model, data, qp, v, a), ours.rnea(q, v, a), rtol=0, atol=TOL)
        M = pin.crba(model, data, qp)
        np.testing.assert_allclose(np.triu(M) + np.triu(M, 1).T, ours.crba(q), rtol=0, atol=TOL)
    # And it loads back into coopgrasp with the same model, to 1e-12.
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    back = cg.Model.from_urdf(path, cg.Model.URDF_ROOT_LINK, ours.urdf_tool_link)
    for _ in range(20):
        q, v, a = random_state(rng, ours)
        np.testing.assert_allclose(back.fk(q), ours.fk(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(back.rnea(q, v, a), ours.rnea(q, v, a), rtol=0, atol=1e-12)
        np.testing.assert_allclose(back.crba(q), ours.crba(q), rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_urdf_model_urdf_is_a_fixed_point(robot, rng, tmp_path):
    rel, base, tip = ROBOTS[robot]
    first = cg.Model.from_urdf(f"{robots_dir()}/{rel}", base, tip)
    text = first.to_urdf()
    (tmp_path / "a.urdf").write_text(text)
    second = cg.Model.from_urdf(tmp_path / "a.urdf", cg.Model.URDF_ROOT_LINK, first.urdf_tool_link)
    assert second.to_urdf() == text
    np.testing.assert_array_equal(second.joint_damping, first.joint_damping)
    lo1, hi1 = first.position_limits
    lo2, hi2 = second.position_limits
    np.testing.assert_array_equal(lo1, lo2)
    np.testing.assert_array_equal(hi1, hi2)
    for _ in range(20):
        q, v, a = random_state(rng, first)
        np.testing.assert_allclose(second.fk(q), first.fk(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(second.rnea(q, v, a), first.rnea(q, v, a), rtol=0, atol=1e-12)
        np.testing.assert_allclose(second.crba(q), first.crba(q), rtol=0, atol=1e-12)


def test_cli_exports_a_scenario_robot():
    import pathlib
    import subprocess

    binary = pathlib.Path(__file__).resolve().parents[2] / "target" / "release" / "coopgrasp"
    r = subprocess.run([str(binary), "export", "urdf", "--robot", "robot2"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    model = pin.buildModelFromXML(r.stdout)
    assert model.nq == 6 and model.existFrame("tool")
    # The base placement travels: at the controller's initial configuration the exported
    # robot2's tool is on its contact point, object position + R · (contact position).
    scenario = cg.Scenario.default()
    state = cg.Controller(scenario).initial_state()
    contact = np.array(scenario.to_dict()["robots"][1]["contact"]["position"])
    data = model.createData()
    pin.framesForwardKinematics(model, data, state.q[1])
    tool = data.oMf[model.getFrameId("tool")].translation
    np.testing.assert_allclose(tool, state.position + state.rotation @ contact, rtol=0, atol=1e-9)
    r = subprocess.run([str(binary), "export", "urdf", "--robot", "nope"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no robot 'nope'" in r.stderr and "robot1, robot2, robot3" in r.stderr

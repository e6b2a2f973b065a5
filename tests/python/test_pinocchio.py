"""Cross-checks against Pinocchio on real URDFs (example-robot-data) and on the paper arm."""

import numpy as np
import pinocchio as pin
import pytest

import coopgrasp as cg
from conftest import robots_dir

TOL = 1e-9
N_STATES = 100

ROBOTS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp"),
}


def pinocchio_reduced(path, ours):
    """Pinocchio's model of the file with every joint off our chain locked at zero."""
    full = pin.buildModelFromUrdf(path)
    chain = set(ours.joint_names)
    lock = [full.getJointId(n) for n in list(full.names)[1:] if n not in chain]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    assert list(model.names)[1:] == ours.joint_names
    return model


def paper_arm_in_pinocchio():
    """The paper arm built in Pinocchio directly from the MDH table of docs/paper-arm.md."""
    l1, l2, l3, l4, l5, l6 = 1.0, 0.75, 0.5, 0.25, 0.1, 0.1
    masses = [25.0, 30.0, 15.0, 4.0, 4.0, 2.0]
    inertias = [(0.01, 0.05, 0.06), (0.1, 0.2, 0.3), (0.4, 0.4, 0.2), (0.3, 0.31, 0.01), (0.01, 0.04, 0.03), (0.2, 0.2, 0.4)]
    coms = [(0, 0, -l1 / 2), (0, -l2 / 2, 0), (0, 0, -l3 / 2), (0, 0, -l4 / 2), (0, -l5 / 2, 0), (0, 0, l5 + l6 / 2)]
    h = np.pi / 2
    # (sigma, alpha, d, theta, r): sigma 0 revolute, 1 prismatic
    table = [(0, 0, 0, 0, l1), (0, h, 0, h, 0), (1, h, 0, 0, l2), (0, 0, 0, 0, l4), (0, -h, 0, 0, 0), (0, h, 0, 0, 0)]

    def rx(a):
        return pin.SE3(pin.utils.rotate("x", a), np.zeros(3))

    def rz(a):
        return pin.SE3(pin.utils.rotate("z", a), np.zeros(3))

    def tx(t):
        return pin.SE3(np.eye(3), np.array([t, 0, 0]))

    def tz(t):
        return pin.SE3(np.eye(3), np.array([0, 0, t]))

    model = pin.Model()
    parent = 0
    for i, (sigma, alpha, d, theta, r) in enumerate(table):
        placement = rx(alpha) * tx(d) * rz(theta) * tz(r)
        joint = pin.JointModelRZ() if sigma == 0 else pin.JointModelPZ()
        parent = model.addJoint(parent, joint, placement, f"joint{i + 1}")
        model.appendBodyToJoint(parent, pin.Inertia(masses[i], np.array(coms[i], float), np.diag(inertias[i])), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", parent, 0, tz(l5 + l6), pin.FrameType.OP_FRAME))
    return model, "tool"


def random_state(rng, ours):
    lo, hi = ours.position_limits
    q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
    return q, rng.uniform(-2, 2, ours.nq), rng.uniform(-2, 2, ours.nq)


def compare(ours, model, tip, base_frame, rng):
    data = model.createData()
    fid = model.getFrameId(tip)
    for _ in range(N_STATES):
        q, v, a = random_state(rng, ours)
        pin.framesForwardKinematics(model, data, q)
        base = data.oMf[model.getFrameId(base_frame)] if base_frame else pin.SE3.Identity()
        expected_T = (base.inverse() * data.oMf[fid]).homogeneous
        np.testing.assert_allclose(ours.fk(q), expected_T, rtol=0, atol=TOL)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        R = base.rotation.T
        J = np.vstack([R @ J[:3], R @ J[3:]])
        np.testing.assert_allclose(ours.jacobian(q), J, rtol=0, atol=TOL)
        np.testing.assert_allclose(ours.rnea(q, v, a), pin.rnea(model, data, q, v, a), rtol=0, atol=TOL)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(ours.crba(q), M, rtol=0, atol=TOL)
        np.testing.assert_allclose(ours.gravity_torques(q), pin.computeGeneralizedGravity(model, data, q), rtol=0, atol=TOL)
        np.testing.assert_allclose(ours.nonlinear_effects(q, v), pin.nonLinearEffects(model, data, q, v), rtol=0, atol=TOL)
        tau = rng.uniform(-5, 5, ours.nq)
        np.testing.assert_allclose(ours.forward_dynamics(q, v, tau), pin.aba(model, data, q, v, tau), rtol=0, atol=1e-8)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_urdf_robots_agree_with_pinocchio(robot, rng):
    rel, base, tip = ROBOTS[robot]
    path = f"{robots_dir()}/{rel}"
    ours = cg.Model.from_urdf(path, base, tip)
    model = pinocchio_reduced(path, ours)
    compare(ours, model, tip, base, rng)


def test_paper_arm_agrees_with_pinocchio(rng):
    ours = cg.Model.paper_arm()
    model, tip = paper_arm_in_pinocchio()
    compare(ours, model, tip, None, rng)


def test_jacobian_drift_agrees_with_pinocchio(rng):
    rel, base, tip = ROBOTS["ur5"]
    path = f"{robots_dir()}/{rel}"
    ours = cg.Model.from_urdf(path, base, tip)
    model = pinocchio_reduced(path, ours)
    data = model.createData()
    fid = model.getFrameId(tip)
    for _ in range(N_STATES):
        q, v, _ = random_state(rng, ours)
        pin.forwardKinematics(model, data, q, v, np.zeros(ours.nq))
        pin.updateFramePlacements(model, data)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(ours.jacobian_drift(q, v), acc.vector, rtol=0, atol=TOL)


def test_tool_wrench_is_jacobian_transpose(rng):
    ours = cg.Model.paper_arm()
    for _ in range(20):
        q, v, a = random_state(rng, ours)
        w = rng.uniform(-10, 10, 6)
        np.testing.assert_allclose(ours.rnea(q, v, a, tool_wrench=w), ours.rnea(q, v, a) + ours.jacobian(q).T @ w, atol=1e-10)


def test_batch_rnea_equals_single_calls(rng):
    ours = cg.Model.paper_arm()
    q = np.array([random_state(rng, ours)[0] for _ in range(50)])
    v = rng.uniform(-1, 1, q.shape)
    a = rng.uniform(-1, 1, q.shape)
    batch = ours.rnea_batch(q, v, a)
    single = np.array([ours.rnea(*x) for x in zip(q, v, a)])
    np.testing.assert_array_equal(batch, single)


def test_ik_round_trip(rng):
    for model in [cg.Model.paper_arm(), cg.Model.from_urdf(f"{robots_dir()}/{ROBOTS['ur5'][0]}", "base_link", "tool0")]:
        for _ in range(20):
            q, _, _ = random_state(rng, model)
            T = model.fk(q)
            seed = q + rng.uniform(-0.2, 0.2, model.nq)
            np.testing.assert_allclose(model.fk(model.ik(T, seed)), T, atol=1e-9)

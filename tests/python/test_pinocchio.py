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


def _rows_of_paper_arm():
    """The paper arm's MDH table of docs/paper-arm.md in from_mdh's row form, and its tool."""
    l1, l2, l3, l4, l5, l6 = 1.0, 0.75, 0.5, 0.25, 0.1, 0.1
    masses = [25.0, 30.0, 15.0, 4.0, 4.0, 2.0]
    inertias = [(0.01, 0.05, 0.06), (0.1, 0.2, 0.3), (0.4, 0.4, 0.2), (0.3, 0.31, 0.01), (0.01, 0.04, 0.03), (0.2, 0.2, 0.4)]
    coms = [(0, 0, -l1 / 2), (0, -l2 / 2, 0), (0, 0, -l3 / 2), (0, 0, -l4 / 2), (0, -l5 / 2, 0), (0, 0, l5 + l6 / 2)]
    h = np.pi / 2
    # (sigma, alpha, d, theta, r): sigma 0 revolute, 1 prismatic
    table = [(0, 0, 0, 0, l1), (0, h, 0, h, 0), (1, h, 0, 0, l2), (0, 0, 0, 0, l4), (0, -h, 0, 0, 0), (0, h, 0, 0, 0)]
    rows = np.array([[s, 0.0, 0.0, al, d, th, r, masses[i], *coms[i], *inertias[i]] for i, (s, al, d, th, r) in enumerate(table)])
    tool = np.eye(4)
    tool[2, 3] = l5 + l6
    return rows, tool


def mdh_in_pinocchio(rows, tool):
    """A modified-DH chain built directly in Pinocchio: placement Rz(γ)·Tz(b)·Rx(α)·Tx(d)·Rz(θ)·Tz(r)
    per row (seed eq. 1), joint about/along the new z, body (m, c, diag I about c)."""

    def rot(axis, a):
        return pin.SE3(pin.utils.rotate(axis, a), np.zeros(3))

    def tr(axis, t):
        v = np.zeros(3)
        v["xyz".index(axis)] = t
        return pin.SE3(np.eye(3), v)

    model = pin.Model()
    parent = 0
    for i, (sigma, gamma, b, alpha, d, theta, r, m, cx, cy, cz, ixx, iyy, izz) in enumerate(rows):
        placement = rot("z", gamma) * tr("z", b) * rot("x", alpha) * tr("x", d) * rot("z", theta) * tr("z", r)
        joint = pin.JointModelRZ() if sigma == 0 else pin.JointModelPZ()
        parent = model.addJoint(parent, joint, placement, f"joint{i + 1}")
        model.appendBodyToJoint(parent, pin.Inertia(m, np.array([cx, cy, cz]), np.diag([ixx, iyy, izz])), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", parent, 0, pin.SE3(tool), pin.FrameType.OP_FRAME))
    return model, "tool"


def paper_arm_in_pinocchio():
    """The paper arm built in Pinocchio directly from the MDH table of docs/paper-arm.md."""
    return mdh_in_pinocchio(*_rows_of_paper_arm())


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


def test_from_mdh_agrees_with_pinocchio(rng):
    """Model.from_mdh on the paper arm's table, and on random tables that use every MDH
    parameter (γ and b included) with revolute and prismatic joints."""
    rows, tool = _rows_of_paper_arm()
    ours = cg.Model.from_mdh(rows, tool=tool, name="paper")
    compare(ours, *mdh_in_pinocchio(rows, tool), None, rng)
    # The table reproduces the built-in paper arm.
    q = rng.uniform(-1, 1, 6)
    np.testing.assert_allclose(ours.fk(q), cg.Model.paper_arm().fk(q), atol=1e-12)
    for _ in range(3):
        n = 5
        rows = np.zeros((n, 14))
        rows[:, 0] = rng.integers(0, 2, n)
        rows[:, 1:7] = rng.uniform(-1, 1, (n, 6))
        rows[:, 7] = rng.uniform(0.5, 3, n)
        rows[:, 8:11] = rng.uniform(-0.2, 0.2, (n, 3))
        rows[:, 11:14] = rng.uniform(0.05, 0.1, (n, 3))  # satisfies the triangle inequality
        tool = np.eye(4)
        tool[:3, 3] = rng.uniform(-0.1, 0.1, 3)
        compare(cg.Model.from_mdh(rows, tool=tool), *mdh_in_pinocchio(rows, tool), None, rng)


def test_from_mdh_rejects_bad_tables():
    rows, _ = _rows_of_paper_arm()
    with pytest.raises(cg.DimensionError, match=r"rows: expected shape \(n, 14\)"):
        cg.Model.from_mdh(rows[:, :13])
    bad = rows.copy()
    bad[2, 0] = 3
    with pytest.raises(cg.ModelError, match=r"joint 2 \(joint3\): sigma must be 0 \(revolute\), 1 \(prismatic\) or 2 \(fixed\)"):
        cg.Model.from_mdh(bad)
    bad = rows.copy()
    bad[1, 7] = np.nan
    with pytest.raises(cg.DimensionError, match=r"rows\[1, 7\] is not finite"):
        cg.Model.from_mdh(bad)


@pytest.mark.parametrize("n_states", [7, 3000])
def test_batch_forms_equal_single_calls(n_states, rng):
    """Every batch form (threaded above 512 rows) equals the single calls, row by row."""
    rel, base, tip = ROBOTS["ur5"]
    ours = cg.Model.from_urdf(f"{robots_dir()}/{rel}", base, tip)
    Q, V, A = (rng.uniform(-2, 2, (n_states, 6)) for _ in range(3))
    # A non-contiguous input (every other column of a wider array) is accepted too.
    wide = np.repeat(Q, 2, axis=1)
    fk, jac, mass = ours.fk_batch(wide[:, ::2]), ours.jacobian_batch(Q), ours.crba_batch(Q)
    tau, grav, acc = ours.rnea_batch(Q, V, A), ours.gravity_torques_batch(Q), ours.forward_dynamics_batch(Q, V, A)
    assert fk.shape == (n_states, 4, 4) and jac.shape == (n_states, 6, 6) and mass.shape == (n_states, 6, 6)
    for k in range(0, n_states, max(1, n_states // 50)):
        q, v, a = Q[k], V[k], A[k]
        np.testing.assert_array_equal(fk[k], ours.fk(q))
        np.testing.assert_array_equal(jac[k], ours.jacobian(q))
        np.testing.assert_array_equal(mass[k], ours.crba(q))
        np.testing.assert_array_equal(tau[k], ours.rnea(q, v, a))
        np.testing.assert_array_equal(grav[k], ours.gravity_torques(q))
        np.testing.assert_array_equal(acc[k], ours.forward_dynamics(q, v, a))
    with pytest.raises(cg.DimensionError, match=r"v: expected shape \(%d, 6\)" % n_states):
        ours.rnea_batch(Q, V[:, :5], A)
    bad = Q.copy()
    bad[-1, 2] = np.inf
    with pytest.raises(cg.DimensionError, match=r"q\[%d, 2\] is not finite" % (n_states - 1)):
        ours.crba_batch(bad)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_multi_start_ik_reaches_far_targets_checked_by_pinocchio(robot, rng):
    """From a fixed mid-range seed, far from the answer: one start misses many targets, the
    default restarts reach every one — judged by Pinocchio's FK of the returned configuration —
    on the seed's turn of every ±2π joint."""
    rel, base, tip = ROBOTS[robot]
    path = f"{robots_dir()}/{rel}"
    ours = cg.Model.from_urdf(path, base, tip)
    model = pinocchio_reduced(path, ours)
    data = model.createData()
    lo, hi = ours.position_limits
    seed = np.clip(0.0, lo, hi)
    missed = 0
    for _ in range(50):
        q, _, _ = random_state(rng, ours)
        target = ours.fk(q)
        try:
            ours.ik(target, seed, starts=1)
        except cg.UnreachableError:
            missed += 1
        solved = ours.ik(target, seed)
        pin.framesForwardKinematics(model, data, solved)
        reached = (data.oMf[model.getFrameId(base)].inverse() * data.oMf[model.getFrameId(tip)]).homogeneous
        np.testing.assert_allclose(reached, target, rtol=0, atol=1e-9)
        assert np.all(solved >= lo - 1e-12) and np.all(solved <= hi + 1e-12)
        wide = hi - lo >= 4 * np.pi - 1e-9
        assert np.all(np.abs(solved - seed)[wide] <= np.pi + 1e-9)
    assert missed >= 5, missed
    with pytest.raises(cg.ModelError, match="starts must be 1 to 10000"):
        ours.ik(target, seed, starts=0)


def test_from_urdf_base_pose_and_world_frames(rng):
    rel, base, tip = ROBOTS["ur5"]
    path = f"{robots_dir()}/{rel}"
    c, s = np.cos(0.7), np.sin(0.7)
    world_from_base = np.array([[c, -s, 0, 0.4], [s, c, 0, -0.2], [0, 0, 1, 0.1], [0, 0, 0, 1.0]])
    plain = cg.Model.from_urdf(path, base, tip)
    placed = cg.Model.from_urdf(path, base, tip, base_pose=world_from_base)
    for _ in range(10):
        q, _, _ = random_state(rng, plain)
        np.testing.assert_allclose(placed.fk(q), world_from_base @ plain.fk(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(placed.joint_placements(q), world_from_base @ plain.joint_placements(q), rtol=0, atol=1e-12)
        J, Jp = plain.jacobian(q), placed.jacobian(q)
        R = world_from_base[:3, :3]
        np.testing.assert_allclose(Jp, np.vstack([R @ J[:3], R @ J[3:]]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_urdf_joint_damping_is_pinocchios(robot):
    """Pinocchio reads <dynamics damping> into model.damping (Panda: 0.003 per joint)."""
    rel, base, tip = ROBOTS[robot]
    path = f"{robots_dir()}/{rel}"
    ours = cg.Model.from_urdf(path, base, tip)
    model = pinocchio_reduced(path, ours)
    np.testing.assert_array_equal(ours.joint_damping, model.damping)
    if robot == "panda":
        assert np.all(ours.joint_damping == 0.003)

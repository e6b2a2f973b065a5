"""coopgrasp.distribute against cvxpy (Clarabel backend) on random grasps, with an independent
numpy constraint checker."""

import numpy as np
import pytest

import coopgrasp as cg

import cvxpy as cp  # a hard dependency of the tests: the independent formulation (scripts/test.sh installs it)


def frame(rng, normal):
    helper = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    t1 = np.cross(normal, helper)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    a = rng.uniform(0, 2 * np.pi)
    x = t1 * np.cos(a) + t2 * np.sin(a)
    return np.column_stack([x, np.cross(normal, x), normal])


def random_case(rng, n, with_robots):
    half = np.array([0.2, 0.15, 0.1])
    faces = [(0, 1), (0, -1), (1, 1), (1, -1), (2, -1), (0, 1)]
    positions, rotations = [], []
    for j in range(n):
        axis, sign = faces[j % 6]
        p = rng.uniform(-1, 1, 3) * half
        p[axis] = sign * half[axis]
        normal = np.zeros(3)
        normal[axis] = -sign
        positions.append(p)
        rotations.append(frame(rng, normal))
    mu = rng.uniform(0.15, 1.0, n)
    mass = rng.uniform(0.5, 5.0)
    f = (rng.uniform(-3, 3, 3) + [0, 0, 9.81]) * mass
    m = rng.uniform(-1, 1, 3) * rng.uniform(0, 2)
    case = dict(positions=np.array(positions), rotations=np.array(rotations), mu=mu, wrench=np.concatenate([f, m]))
    if with_robots:
        case["jacobians"] = [rng.uniform(-1, 1, (3, 6)) for _ in range(n)]
        case["tau_max"] = [rng.uniform(5, 60, 6) for _ in range(n)]
    return case


def cvxpy_solve(case, cone, facets=4):
    """The same problem written independently in cvxpy (common-frame forces)."""
    P, R, mu, W = case["positions"], case["rotations"], case["mu"], case["wrench"]
    n = len(P)
    f = cp.Variable((n, 3))
    cons = [sum(f[j] for j in range(n)) == W[:3], sum(cp.hstack([P[j][1] * f[j][2] - P[j][2] * f[j][1], P[j][2] * f[j][0] - P[j][0] * f[j][2], P[j][0] * f[j][1] - P[j][1] * f[j][0]]) for j in range(n)) == W[3:]]
    for j in range(n):
        local = R[j].T @ f[j]
        cons.append(local[2] >= 0)
        if cone:
            cons.append(cp.norm(local[:2]) <= mu[j] * local[2])
        else:
            for i in range(facets):
                a = 2 * np.pi * i / facets
                cons.append(np.cos(a) * local[0] + np.sin(a) * local[1] <= mu[j] * np.cos(np.pi / facets) * local[2])
        if "jacobians" in case:
            tau = case["jacobians"][j].T @ f[j]
            cons += [tau <= case["tau_max"][j], tau >= -case["tau_max"][j]]
    if "jacobians" in case:
        # Seed eq. 18 with unit weights and τ̂ = 0: ½ Σ |J_jᵀ f_j|².
        objective = 0.5 * sum(cp.sum_squares(case["jacobians"][j].T @ f[j]) for j in range(n))
    else:
        objective = 0.5 * cp.sum_squares(f)
    prob = cp.Problem(cp.Minimize(objective), cons)
    prob.solve(solver=cp.CLARABEL)
    return prob.status, prob.value


def check(case, d, cone, facets=4, tol=1e-8):
    """Independent check of every constraint from the returned common-frame forces."""
    P, R, mu, W = case["positions"], case["rotations"], case["mu"], case["wrench"]
    scale = 1 + np.linalg.norm(W)
    F = d.forces
    total = np.concatenate([F.sum(0), sum(np.cross(P[j], F[j]) for j in range(len(P)))])
    assert np.linalg.norm(total - W) < tol * scale
    for j in range(len(P)):
        local = R[j].T @ F[j]
        assert local[2] >= -tol * scale
        if cone:
            assert np.hypot(local[0], local[1]) <= mu[j] * local[2] + tol * scale
        else:
            for i in range(facets):
                a = 2 * np.pi * i / facets
                assert np.cos(a) * local[0] + np.sin(a) * local[1] <= mu[j] * np.cos(np.pi / facets) * local[2] + tol * scale
        if "jacobians" in case:
            assert np.all(np.abs(case["jacobians"][j].T @ F[j]) <= case["tau_max"][j] + tol * scale)


def certificate_status(case, conflict, cone, facets=4):
    """cvxpy's verdict on A·G = W and only the constraints `conflict` names (the solver's
    explanation of an infeasible problem): a real certificate is infeasible on its own. A
    tangent plane the exact-cone solver names stands for its cone (the cone is inside it)."""
    import re

    P, R, mu, W = case["positions"], case["rotations"], case["mu"], case["wrench"]
    n = len(P)
    f = cp.Variable((n, 3))
    cons = [sum(f[j] for j in range(n)) == W[:3], sum(cp.hstack([P[j][1] * f[j][2] - P[j][2] * f[j][1], P[j][2] * f[j][0] - P[j][0] * f[j][2], P[j][0] * f[j][1] - P[j][1] * f[j][0]]) for j in range(n)) == W[3:]]
    for name in conflict:
        if m := re.fullmatch(r"contact (\d+) friction facet (\d+)", name):
            j, i = int(m[1]) - 1, int(m[2]) - 1
            local = R[j].T @ f[j]
            if cone:
                cons.append(cp.norm(local[:2]) <= mu[j] * local[2])
            else:
                a = 2 * np.pi * i / facets
                cons.append(np.cos(a) * local[0] + np.sin(a) * local[1] <= mu[j] * np.cos(np.pi / facets) * local[2])
        elif m := re.fullmatch(r"contact (\d+) friction cone", name):
            j = int(m[1]) - 1
            local = R[j].T @ f[j]
            cons.append(cp.norm(local[:2]) <= mu[j] * local[2])
        elif m := re.fullmatch(r"contact (\d+) normal force >= f_min", name):
            j = int(m[1]) - 1
            cons.append((R[j].T @ f[j])[2] >= 0)
        elif m := re.fullmatch(r"robot (\d+) joint (\d+) (upper|lower) torque", name):
            j, k = int(m[1]) - 1, int(m[2]) - 1
            tau = case["jacobians"][j].T @ f[j]
            cons.append(tau[k] <= case["tau_max"][j][k] if m[3] == "upper" else tau[k] >= -case["tau_max"][j][k])
        else:
            raise AssertionError(f"unknown constraint name {name!r}")
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver=cp.CLARABEL)
    return prob.status


def test_against_cvxpy_on_random_grasps():
    rng = np.random.default_rng(7)
    agree = {"optimal": 0, "infeasible": 0, "certified": 0}
    for k in range(1000):
        n = [2, 3, 4, 6][k % 4]
        cone = (k // 4) % 2 == 1
        with_robots = (k // 8) % 2 == 1
        case = random_case(rng, n, with_robots)
        kwargs = dict(rotations=case["rotations"], mu=case["mu"])
        if with_robots:
            kwargs.update(jacobians=case["jacobians"], tau_max=case["tau_max"])
        d = cg.distribute(case["positions"], case["wrench"], method="exact_cone" if cone else "active_set", **kwargs)
        status, value = cvxpy_solve(case, cone)
        label = f"case {k}: n={n} cone={cone} robots={with_robots}: ours {d.status} ({d.reason}) / cvxpy {status}"
        if status in ("optimal", "optimal_inaccurate"):
            assert d.status == "optimal", label
            check(case, d, cone)
            assert abs(d.objective - value) <= 1e-6 * max(1.0, abs(value)), f"{label}: {d.objective} vs {value}"
            agree["optimal"] += 1
        else:
            assert status in ("infeasible", "infeasible_inaccurate"), label
            assert d.status in ("infeasible", "degenerate"), label
            assert d.reason
            agree["infeasible"] += 1
            if d.status == "infeasible":
                # Its conflict list is a certificate: those constraints alone are infeasible.
                assert d.conflict, label
                verdict = certificate_status(case, d.conflict, cone)
                assert verdict in ("infeasible", "infeasible_inaccurate"), f"{label}: {d.conflict} alone is {verdict}"
                agree["certified"] += 1
    print("cvxpy agreement:", agree)
    assert agree["optimal"] > 300 and agree["infeasible"] > 100 and agree["certified"] > 50, agree


def test_methods_and_reasons():
    # Two point contacts squeezing along x: rank-deficient A, a moment about x is degenerate.
    P = np.array([[0.1, 0, 0], [-0.1, 0, 0]])
    R = np.array([np.column_stack([[0, 0, 1], [0, 1, 0], [-1, 0, 0]]), np.column_stack([[0, 1, 0], [0, 0, 1], [1, 0, 0]])]).astype(float)
    w = np.array([0, 0, 9.81, 0, 0, 0])
    d = cg.distribute(P, w, rotations=R, mu=0.5)
    assert d.status == "optimal" and d.residual < 1e-9
    mn = cg.distribute(P, w, rotations=R, mu=0.5, method="min_norm")
    assert mn.status == "not_applicable" and "violate" in mn.reason and mn.friction_utilisation.max() > 1
    deg = cg.distribute(P, [0, 0, 9.81, 0.3, 0, 0], rotations=R, mu=0.5)
    assert deg.status == "degenerate" and "cannot produce" in deg.reason
    np.testing.assert_allclose(deg.unproducible, [0, 0, 0, 0.3, 0, 0], atol=1e-9)
    # Torque limit conflict names the robot joint.
    d = cg.distribute(P, w, rotations=R, mu=0.8, jacobians=[np.array([[0.0], [0.0], [1.0]]), np.array([[0.0], [0.0], [1.0]])], tau_max=[np.array([1.0]), np.array([100.0])])
    assert d.status == "infeasible" and d.conflict == ["robot 1 joint 1 upper torque"], d.conflict
    # The paper's method on three supports.
    P3 = np.array([[0.3, 0, -0.1], [-0.15, 0.26, -0.1], [-0.15, -0.26, -0.1]])
    d = cg.distribute(P3, [0.1, 0.05, 20, 0.2, -0.1, 0], mu=0.3, method="paper")
    assert d.status == "optimal"
    assert cg.distribute(P3, [0.1, 0.05, 20, 0.2, -0.1, 0], mu=0.3, method="clarabel").objective <= d.objective + 1e-6
    bad = cg.distribute(P3, [0, 0, -1, 0, 0, 0], mu=0.3, method="paper")
    assert bad.status == "not_applicable" and "F_Z" in bad.reason


def test_batch_matches_single_calls():
    P3 = np.array([[0.3, 0, -0.1], [-0.15, 0.26, -0.1], [-0.15, -0.26, -0.1]])
    t = np.linspace(0, 1, 50)
    W = np.column_stack([0.5 * np.sin(t), 0.2 * np.cos(t), 20 + np.sin(2 * t), 0.1 * t, -0.1 * t, 0 * t])
    statuses, forces, objectives = cg.distribute_batch(P3, W, mu=0.5)
    for k in range(len(t)):
        d = cg.distribute(P3, W[k], mu=0.5)
        assert statuses[k] == d.status
        np.testing.assert_allclose(forces[k], d.forces, atol=1e-8)
        np.testing.assert_allclose(objectives[k], d.objective, rtol=1e-9)


def test_bad_input_raises():
    P = np.zeros((2, 3))
    with pytest.raises(cg.DimensionError, match=r"wrench: expected shape \(6,\)"):
        cg.distribute(P, [0, 0, 1], mu=0.5)
    with pytest.raises(cg.DimensionError, match=r"positions: expected shape \(n, 3\)"):
        cg.distribute(np.zeros((2, 2)), np.zeros(6), mu=0.5)
    with pytest.raises(cg.ModelError, match="mu must be positive"):
        cg.distribute(P, np.zeros(6), mu=0.0)
    with pytest.raises(cg.ModelError, match="unknown method"):
        cg.distribute(P, np.zeros(6), mu=0.5, method="magic")
    with pytest.raises(cg.DimensionError, match=r"wrench\[2\] is not finite"):
        cg.distribute(P, [0, 0, np.nan, 0, 0, 0], mu=0.5)
    with pytest.raises(cg.DimensionError, match=r"jacobians\[0\]: expected shape"):
        cg.distribute(P, np.zeros(6), mu=0.5, jacobians=[np.zeros((2, 6)), np.zeros((3, 6))])


def test_force_problem_is_distribute_prepared_once():
    """`ForceProblem` (validated and reduced once) gives what `distribute` gives, wrench by
    wrench and along a batch, against the cvxpy reference on random grasps too; bad wrenches are
    typed errors naming the row."""
    rng = np.random.default_rng(5)
    compared = 0
    for k in range(20):
        case = random_case(rng, (3, 4)[k % 2], with_robots=k % 4 < 2)
        n = len(case["positions"])
        wrench = case.pop("wrench")
        problem = cg.ForceProblem(**case, method="active_set")
        assert problem.n_contacts == n and problem.method == "active_set"
        for scale in (1.0, 0.8, 1.2):
            w = wrench * scale
            got, want = problem.solve(w), cg.distribute(wrench=w, **case, method="active_set")
            assert got.status == want.status
            if want.status == "optimal":
                compared += 1
                np.testing.assert_allclose(got.forces, want.forces, atol=1e-9 * (1 + np.linalg.norm(w)))
                assert abs(got.objective - want.objective) <= 1e-9 * (1 + abs(want.objective))
    assert compared >= 10, compared
    P3 = np.array([[0.3, 0, -0.1], [-0.15, 0.26, -0.1], [-0.15, -0.26, -0.1]])
    t = np.linspace(0, 1, 30)
    W = np.column_stack([0.5 * np.sin(t), 0.2 * np.cos(t), 20 + np.sin(2 * t), 0.1 * t, -0.1 * t, 0 * t])
    problem = cg.ForceProblem(P3, mu=0.5)
    statuses, forces, objectives = problem.solve_batch(W)
    s2, f2, o2 = cg.distribute_batch(P3, W, mu=0.5)
    assert statuses == s2 and all(s == "optimal" for s in statuses)
    np.testing.assert_allclose(forces, f2, atol=1e-12)
    np.testing.assert_allclose(objectives, o2, rtol=1e-12)
    bad = W.copy()
    bad[4, 2] = np.nan
    with pytest.raises(cg.DimensionError, match=r"wrenches\[4\]: wrench\[2\] is not finite"):
        problem.solve_batch(bad)
    with pytest.raises(cg.DimensionError, match=r"wrench: expected shape \(6,\)"):
        problem.solve([0, 0, 1])
    with pytest.raises(cg.ModelError, match="friction coefficient mu must be positive"):
        cg.ForceProblem(P3, mu=-0.5)


def test_negative_facets_is_a_model_error():
    P3 = np.array([[0.3, 0, -0.1], [-0.15, 0.26, -0.1], [-0.15, -0.26, -0.1]])
    for facets in (-1, 2, 65):
        with pytest.raises(cg.ModelError, match="3 to 64 facets"):
            cg.distribute(P3, [0, 0, 20, 0, 0, 0], mu=0.5, facets=facets)


def test_overflowing_solution_is_solver_failed():
    P3 = np.array([[0.3, 0, -0.1], [-0.15, 0.26, -0.1], [-0.15, -0.26, -0.1]])
    d = cg.distribute(P3, [1e300, 0, 1e300, 0, 0, 0], mu=0.5, method="min_norm")
    assert d.status == "solver_failed" and "overflowed" in d.reason and np.isfinite(d.objective)


def _coupled_cvxpy(case, gamma, facets=None):
    """Soft fingers whose tangential and torsional friction share one limit surface, written
    independently: (|f_t|/μ)² + (m_n/γ)² ≤ f_n² (facets=None), or its inscribed linearisation
    t_k·f_t + σ (μ'/γ) m_n ≤ μ' f_n, μ' = μ cos(π/k)."""
    P, R, mu, W = case["positions"], case["rotations"], case["mu"], case["wrench"]
    n = len(P)
    f = cp.Variable((n, 3))
    m = cp.Variable(n)
    moment = sum(cp.hstack([P[j][1] * f[j][2] - P[j][2] * f[j][1], P[j][2] * f[j][0] - P[j][0] * f[j][2], P[j][0] * f[j][1] - P[j][1] * f[j][0]]) + R[j][:, 2] * m[j] for j in range(n))
    cons = [sum(f[j] for j in range(n)) == W[:3], moment == W[3:]]
    for j in range(n):
        local = R[j].T @ f[j]
        cons.append(local[2] >= 0)
        if facets is None:
            cons.append(cp.norm(cp.hstack([local[0] / mu[j], local[1] / mu[j], m[j] / gamma])) <= local[2])
        else:
            mu_p = mu[j] * np.cos(np.pi / facets)
            for i in range(facets):
                a = 2 * np.pi * i / facets
                for sign in (1, -1):
                    cons.append(np.cos(a) * local[0] + np.sin(a) * local[1] + sign * mu_p / gamma * m[j] <= mu_p * local[2])
    prob = cp.Problem(cp.Minimize(0.5 * (cp.sum_squares(f) + cp.sum_squares(m))), cons)
    prob.solve(solver=cp.CLARABEL)
    return prob.status, prob.value


def test_coupled_soft_fingers_against_cvxpy():
    rng = np.random.default_rng(16)
    gamma = 0.02
    solved = 0
    for k in range(150):
        case = random_case(rng, [2, 3, 4][k % 3], with_robots=False)
        common = dict(rotations=case["rotations"], mu=case["mu"], model="soft_coupled", torsion=gamma)
        exact = cg.distribute(case["positions"], case["wrench"], method="clarabel", **common)
        pyramid = cg.distribute(case["positions"], case["wrench"], method="active_set", **common)
        status_e, value_e = _coupled_cvxpy(case, gamma)
        status_p, value_p = _coupled_cvxpy(case, gamma, facets=4)
        label = f"case {k}: ours {exact.status}/{pyramid.status}, cvxpy {status_e}/{status_p}"
        assert (exact.status == "optimal") == (status_e == "optimal"), label
        assert (pyramid.status == "optimal") == (status_p == "optimal"), label
        if status_e != "optimal":
            continue
        assert abs(exact.objective - value_e) <= 1e-6 * max(1.0, value_e), label
        if status_p == "optimal":
            solved += 1
            assert abs(pyramid.objective - value_p) <= 1e-6 * max(1.0, value_p), label
            # Inscribed: the pyramid's answer costs at least the surface's and lies inside it.
            assert pyramid.objective >= value_e - 1e-6 * max(1.0, value_e), label
            for j in range(len(case["positions"])):
                local = case["rotations"][j].T @ pyramid.forces[j]
                m_n = case["rotations"][j][:, 2] @ pyramid.moments[j]
                use = np.hypot(np.hypot(local[0], local[1]) / case["mu"][j], m_n / gamma)
                assert use <= local[2] * (1 + 1e-9) + 1e-9, label
    assert solved >= 60, solved
    # The exact-cone method's cuts are for |f_t| ≤ μ f_n: a coupled soft finger is not that.
    d = cg.distribute(case["positions"], case["wrench"], method="exact_cone", **common)
    assert d.status == "not_applicable" and "coupled soft finger" in d.reason

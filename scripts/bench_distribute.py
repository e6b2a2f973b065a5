"""Per-call time of coopgrasp.distribute and of a prepared coopgrasp.ForceProblem from Python beside DAQP, quadprog, ProxQP, Clarabel and
cvxpy on the same problems (3 point contacts, 4-facet pyramid, Q = I; Clarabel and cvxpy also on
the exact cone). Run: .venv/bin/python scripts/bench_distribute.py (installs the solvers).

Each solver gets the dense problem min ½|G|² s.t. A G = W, C G ≤ 0 (pyramid + unilateral), built
once outside the timed call; the timed call is what a user would run per control tick.
"""

import subprocess
import sys
import time

subprocess.run([sys.executable, "-m", "pip", "install", "-q", "daqp", "quadprog", "proxsuite", "clarabel", "cvxpy"], check=False)

import numpy as np  # noqa: E402

import coopgrasp as cg  # noqa: E402

P = np.array([[0.3, 0, -0.1], [-0.15, 0.26, -0.1], [-0.15, -0.26, -0.1]])
W = np.array([0.5, 0.3, 19.62, 0.2, -0.1, 0.05])
MU = 0.5
n = len(P)


def skew(p):
    return np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])


A = np.hstack([np.vstack([np.eye(3), skew(p)]) for p in P])
rows = []
mu_eff = MU * np.cos(np.pi / 4)
for j in range(n):
    for i in range(4):
        a = 2 * np.pi * i / 4
        r = np.zeros(3 * n)
        r[3 * j : 3 * j + 3] = [np.cos(a), np.sin(a), -mu_eff]
        rows.append(r)
    r = np.zeros(3 * n)
    r[3 * j + 2] = -1
    rows.append(r)
C = np.array(rows)
d = np.zeros(len(C))


def timeit(fn, repeat=2000):
    fn()
    best = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn()
        best.append((time.perf_counter() - t0) / repeat)
    return sorted(best)[len(best) // 2]


results = {}
ref = cg.distribute(P, W, mu=MU)
results["coopgrasp.distribute (active_set)"] = timeit(lambda: cg.distribute(P, W, mu=MU))
results["coopgrasp.distribute (exact_cone)"] = timeit(lambda: cg.distribute(P, W, mu=MU, method="exact_cone"))
results["coopgrasp.distribute (paper)"] = timeit(lambda: cg.distribute(P, W, mu=MU, method="paper"))
problem = cg.ForceProblem(P, mu=MU)
assert abs(problem.solve(W).objective - ref.objective) <= 1e-9 * (1 + abs(ref.objective))
results["coopgrasp.ForceProblem.solve (active_set, prepared)"] = timeit(lambda: problem.solve(W))
paper_problem = cg.ForceProblem(P, mu=MU, method="paper")
results["coopgrasp.ForceProblem.solve (paper, prepared)"] = timeit(lambda: paper_problem.solve(W))
_, _, _ = cg.distribute_batch(P, np.tile(W, (1000, 1)), mu=MU)
t0 = time.perf_counter()
cg.distribute_batch(P, np.tile(W, (10000, 1)), mu=MU)
results["coopgrasp.distribute_batch, per wrench"] = (time.perf_counter() - t0) / 10000

try:
    import daqp
    from ctypes import c_double, c_int

    H = np.eye(3 * n)
    f = np.zeros(3 * n)
    Aall = np.vstack([A, C])
    bu = np.concatenate([W, d])
    bl = np.concatenate([W, np.full(len(d), -1e30)])
    sense = np.concatenate([np.full(6, 5), np.zeros(len(d))]).astype(c_int)
    x, fval, exitflag, info = daqp.solve(H, f, Aall, bu, bl, sense)
    results["DAQP"] = timeit(lambda: daqp.solve(H, f, Aall, bu, bl, sense))
    print("DAQP exitflag", exitflag, "objective", fval, "ours", ref.objective)
except Exception as e:  # noqa: BLE001
    print("DAQP unavailable:", e)

try:
    import quadprog

    Cq = np.vstack([A, -C]).T
    bq = np.concatenate([W, -d])
    try:
        quadprog.solve_qp(np.eye(3 * n), np.zeros(3 * n), Cq, bq, 6)
        results["quadprog"] = timeit(lambda: quadprog.solve_qp(np.eye(3 * n), np.zeros(3 * n), Cq, bq, 6))
    except ValueError as e:
        print("quadprog failed:", e)
except Exception as e:  # noqa: BLE001
    print("quadprog unavailable:", e)

try:
    import proxsuite

    def prox():
        qp = proxsuite.proxqp.dense.QP(3 * n, 6, len(d))
        qp.init(np.eye(3 * n), np.zeros(3 * n), A, W, C, np.full(len(d), -1e20), d)
        qp.solve()
        return qp.results.x

    prox()
    results["ProxQP (dense)"] = timeit(prox, 300)
except Exception as e:  # noqa: BLE001
    print("ProxQP unavailable:", e)

try:
    import clarabel
    from scipy import sparse

    def clar(cone):
        Pm = sparse.csc_matrix(np.eye(3 * n))
        if cone:
            Arows, b, cones = [A], [W], [clarabel.ZeroConeT(6)]
            for j in range(n):
                S = np.zeros((3, 3 * n))
                S[0, 3 * j + 2] = -MU
                S[1, 3 * j] = -1
                S[2, 3 * j + 1] = -1
                Arows.append(S)
                b.append(np.zeros(3))
                cones.append(clarabel.SecondOrderConeT(3))
            Am, bm = sparse.csc_matrix(np.vstack(Arows)), np.concatenate(b)
        else:
            Am, bm, cones = sparse.csc_matrix(np.vstack([A, C])), np.concatenate([W, d]), [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(len(d))]
        s = clarabel.DefaultSettings()
        s.verbose = False
        return clarabel.DefaultSolver(Pm, np.zeros(3 * n), Am, bm, cones, s).solve()

    results["Clarabel (pyramid)"] = timeit(lambda: clar(False), 300)
    results["Clarabel (exact cone)"] = timeit(lambda: clar(True), 300)
except Exception as e:  # noqa: BLE001
    print("Clarabel unavailable:", e)

try:
    import cvxpy as cp

    G = cp.Variable(3 * n)
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(G)), [A @ G == W, C @ G <= d])
    prob.solve(solver=cp.CLARABEL)
    results["cvxpy + Clarabel (pyramid)"] = timeit(lambda: prob.solve(solver=cp.CLARABEL), 30)
except Exception as e:  # noqa: BLE001
    print("cvxpy unavailable:", e)

ours = results["coopgrasp.distribute (active_set)"]
print(f"{'solver':42s} {'per call':>12s} {'vs ours':>8s}")
for name, t in results.items():
    print(f"{name:42s} {t * 1e6:10.2f} µs {t / ours:8.1f}×")

"""Python-level call cost: coopgrasp Model.rnea vs Pinocchio's pin.rnea on the UR5, side by side in
one process; and the batch form against a Python loop of pin.rnea. Run: .venv/bin/python
scripts/bench_python_model.py"""

import glob
import sys
import timeit

import numpy as np
import pinocchio as pin

import coopgrasp as cg

# The UR5 of the PyPI package example-robot-data (installed via cmeel), the file both libraries load.
robots = glob.glob(sys.prefix + "/lib/python3*/site-packages/cmeel.prefix/share/example-robot-data/robots")[0]
path = f"{robots}/ur_description/urdf/ur5_robot.urdf"
ours = cg.Model.from_urdf(path, "base_link", "tool0")
model = pin.buildModelFromUrdf(path)
data = model.createData()
assert model.nq == ours.nq == 6
rng = np.random.default_rng(0)
q, v, a = (rng.uniform(-1, 1, 6) for _ in range(3))
assert np.allclose(ours.rnea(q, v, a), pin.rnea(model, data, q, v, a), atol=1e-8)
n = 20000
best = lambda f: min(timeit.repeat(f, number=n, repeat=5)) / n * 1e6  # noqa: E731
t_pin = best(lambda: pin.rnea(model, data, q, v, a))
t_ours = best(lambda: ours.rnea(q, v, a))
N = 10000
Q, V, A = (rng.uniform(-1, 1, (N, 6)) for _ in range(3))
t_batch = min(timeit.repeat(lambda: ours.rnea_batch(Q, V, A), number=5, repeat=3)) / 5 / N * 1e6
t_loop = min(timeit.repeat(lambda: [pin.rnea(model, data, Q[i], V[i], A[i]) for i in range(N)], number=1, repeat=3)) / N * 1e6
print(f"pin.rnea                {t_pin:.3f} µs/call")
print(f"coopgrasp Model.rnea    {t_ours:.3f} µs/call  ({t_ours / t_pin:.2f}× pin)")
print(f"Python loop of pin.rnea {t_loop:.3f} µs/state")
print(f"coopgrasp rnea_batch    {t_batch:.3f} µs/state  ({t_loop / t_batch:.1f}× faster than the loop)")

"""Property tests over the Python API's surface (hypothesis): arguments of every shape, dtype
and value — NaN, infinities, 1e300, empty, ragged, complex, strings, None, wrong types — and
every call either returns finite arrays or raises a CoopgraspError, ValueError or TypeError
with a message. Anything else (a PanicException, an OverflowError, a crash, NaN in a result)
fails. The examples of every test add up to more than 5,000 inputs; the outcome counts are
printed (pytest -s) and recorded in docs/reliability.md."""

import collections
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import coopgrasp as cg

ALLOWED = (cg.CoopgraspError, ValueError, TypeError)
OUTCOMES = collections.Counter()

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e300, -1e300, 1e-300, 5e-324, 1.0, -1.0, 0.5, 10.0, math.pi]),
    st.floats(-3, 3),
)
dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint8, bool, complex, object, "U3"])


@st.composite
def arrays(draw, shape=None):
    """An argument meant to be an array: usually of the right shape and finite, often not."""
    kind = draw(st.integers(0, 9))
    if kind == 0:
        return draw(st.one_of(st.none(), st.text(max_size=3), floats, st.integers(-10, 10), st.just([]), st.just([[1.0], [2.0, 3.0]])))
    if shape is None or kind == 1:
        shape = tuple(draw(st.lists(st.integers(0, 7), max_size=3)))
    elif kind == 2:
        shape = tuple(s + draw(st.integers(-1, 1)) for s in shape)
        shape = tuple(max(s, 0) for s in shape)
    values = np.array(draw(st.lists(floats, min_size=int(np.prod(shape)), max_size=int(np.prod(shape)))), dtype=float).reshape(shape)
    if kind in (3, 4, 5, 6):
        values = np.nan_to_num(values, nan=0.5, posinf=2.0, neginf=-2.0).clip(-3, 3)
    if kind == 7:
        try:
            values = values.astype(draw(dtypes))
        except (ValueError, OverflowError):
            pass
    if kind == 8:
        return values.tolist()
    return values


def call(name, f, *args, **kwargs):
    """Runs one call; the outcome must be finite output or an allowed, explained exception."""
    try:
        out = f(*args, **kwargs)
    except ALLOWED as e:
        assert str(e), f"{name}: {type(e).__name__} without a message"
        OUTCOMES[(name, type(e).__name__)] += 1
        return None
    for value in out if isinstance(out, (tuple, list)) else [out]:
        if isinstance(value, np.ndarray) and value.dtype.kind == "f":
            assert np.all(np.isfinite(value)), f"{name}: non-finite result without an error"
    OUTCOMES[(name, "returned")] += 1
    return out


SETTINGS = settings(max_examples=700, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
ARM = cg.Model.paper_arm()


@SETTINGS
@given(method=st.sampled_from(["fk", "jacobian", "crba", "gravity_torques", "fk_batch", "jacobian_batch", "crba_batch", "gravity_torques_batch"]), q=arrays((6,)))
def test_model_one_argument_methods(method, q):
    if method.endswith("_batch") and isinstance(q, np.ndarray) and q.ndim == 1:
        q = q.reshape(1, -1) if q.size else q
    call(method, getattr(ARM, method), q)


@SETTINGS
@given(method=st.sampled_from(["rnea", "forward_dynamics", "rnea_batch", "forward_dynamics_batch", "jacobian_drift"]), q=arrays((6,)), v=arrays((6,)), a=arrays((6,)))
def test_model_state_methods(method, q, v, a):
    f = getattr(ARM, method)
    if method == "jacobian_drift":
        call(method, f, q, v)
    else:
        call(method, f, q, v, a)


@SETTINGS
@given(target=arrays((4, 4)), seed=arrays((6,)), starts=st.one_of(st.integers(-3, 40), st.just(10**30)), sequence=st.integers(-2, 5))
def test_ik(target, seed, starts, sequence):
    call("ik", ARM.ik, target, seed, starts=starts, start_sequence=sequence)


@SETTINGS
@given(rows=arrays((6, 14)), tool=st.one_of(st.none(), arrays((4, 4))), base=st.one_of(st.none(), arrays((4, 4))))
def test_from_mdh(rows, tool, base):
    model = call("from_mdh", cg.Model.from_mdh, rows, tool=tool, base=base)
    if model is not None:
        call("from_mdh.fk", model.fk, np.zeros(model.nq))
        call("from_mdh.to_urdf", lambda: np.zeros(1) if model.to_urdf() else None)


@SETTINGS
@given(
    positions=arrays((3, 3)),
    wrench=arrays((6,)),
    rotations=st.one_of(st.none(), arrays((3, 3, 3))),
    mu=st.one_of(floats, arrays((3,))),
    method=st.sampled_from(["active_set", "exact_cone", "paper", "min_norm", "clarabel", "nope"]),
    model=st.sampled_from(["point", "soft", "soft_coupled", "rigid", "?"]),
    facets=st.one_of(st.integers(-5, 70), st.just(2**70)),
    f_min=floats,
    torsion=floats,
)
def test_distribute(positions, wrench, rotations, mu, method, model, facets, f_min, torsion):
    def run():
        d = cg.distribute(positions, wrench, rotations=rotations, mu=mu, method=method, model=model, facets=facets, f_min=f_min, torsion=torsion)
        if d.status == "optimal":
            assert math.isfinite(d.objective), "optimal with a non-finite objective"
            return d.forces
        assert d.reason, f"{d.status} without a reason"
        return None

    call("distribute", run)


@SETTINGS
@given(positions=arrays((3, 3)), wrenches=arrays((4, 6)), mu=st.one_of(floats, arrays((3,))), f_min=floats)
def test_force_problem_and_batch(positions, wrenches, mu, f_min):
    problem = call("ForceProblem", cg.ForceProblem, positions, mu=mu, f_min=f_min)
    if problem is not None:
        call("ForceProblem.solve_batch", lambda: problem.solve_batch(wrenches)[1])
        if isinstance(wrenches, np.ndarray) and wrenches.ndim == 2 and wrenches.shape[0]:
            call("ForceProblem.solve", lambda: problem.solve(wrenches[0]).forces)
    call("distribute_batch", lambda: cg.distribute_batch(positions, wrenches, mu=mu, f_min=f_min)[1])


@SETTINGS
@given(r=arrays((3, 3)), q=arrays((4,)))
def test_rotation_helpers(r, q):
    call("rpy_from_rotation", cg.Model.rpy_from_rotation, r)


SCENARIO = cg.Scenario.default().to_dict()


def mutate(d, path, value):
    node = d
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


PATHS = [
    ("simulation", "dt"), ("simulation", "duration"), ("object", "mass"), ("object", "inertia"), ("object", "size"),
    ("trajectory", "x"), ("controller", "omega_n"), ("force_distribution", "method"), ("force_distribution", "f_min"),
    ("robots", 0, "tau_max"), ("robots", 0, "base_xyz"), ("robots", 1, "contact"), ("robots", 2, "model"), ("robots",),
]


@settings(max_examples=600, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(path=st.sampled_from(PATHS), value=st.one_of(floats, st.text(max_size=4), st.none(), st.lists(floats, max_size=4), st.dictionaries(st.text(max_size=3), floats, max_size=2), st.booleans()))
def test_scenario_from_dict(path, value):
    import copy

    d = copy.deepcopy(SCENARIO)
    mutate(d, path, value)
    s = call("Scenario.from_dict", cg.Scenario.from_dict, d)
    if s is not None:
        call("Scenario.to_dict", lambda: np.zeros(1) if s.to_dict() else None)


CONTROLLER = cg.Controller(cg.Scenario.default())
PLANT = cg.Plant(cg.Scenario.default(), "model")


@settings(max_examples=400, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(q=arrays((6,)), v=arrays((6,)), position=arrays((3,)), rotation=arrays((3, 3)), t=floats)
def test_controller_tick_and_plant_step(q, v, position, rotation, t):
    base = PLANT.state

    def tick():
        state = cg.State(t=t, q=[q, base.q[1], base.q[2]], v=[v, base.v[1], base.v[2]], position=position, rotation=rotation, velocity=base.velocity, omega=base.omega)
        command = CONTROLLER.tick(state)
        return [np.asarray(x) for x in command.torques]

    call("Controller.tick", tick)
    call("Plant.step", lambda: PLANT.step([q, base.q[1], base.q[2]]) and None)


def test_print_outcomes():
    """Runs last in this file: the counts per call and outcome (docs/reliability.md)."""
    total = sum(OUTCOMES.values())
    by_outcome = collections.Counter()
    for (name, outcome), count in sorted(OUTCOMES.items()):
        by_outcome[outcome] += count
        print(f"{name:28s} {outcome:20s} {count}")
    print("total", total, dict(by_outcome))
    assert total >= 5000, total

"""One run of a sweep → one row: its parameters, the run's summary figures, `check`'s margins,
the planner's verdict and a status. Runs on the Dask workers (and in a plain loop); needs only
coopgrasp and numpy.

Columns (:data:`COLUMNS`, after ``index`` and the parameters) and the status of a run, first
match wins:

- ``error``: the run could not be built or simulated for a reason that is not physical (a bad
  scenario value, a simulation that diverged, an internal error); ``reason`` names the
  exception and its message.
- ``dropped``: the plant dropped the object (``dropped_at`` says when).
- ``slipped``: the run's summary says the grasp slipped (``would_slip``: sliding over 1 mm, a
  lost contact, or — on the model plant, whose contacts cannot slide — forces outside a cone).
- ``infeasible_plan``: a robot cannot reach its grasp along the trajectory (no simulation), or
  the force distribution was not optimal on some tick (``non_optimal_ticks``).
- ``ok``: carried along the whole trajectory.

``carried`` is the plant's outcome: the run finished without a drop or a slip (an
``infeasible_plan`` run that held its last feasible forces and did not slip was carried).
``required_mu_scale``, ``max_mass_scale`` and ``check_ok`` are :meth:`Scenario.check`'s
verdict on the scenario as the controller believes it (its margins). ``plan_verdict`` is check's
verdict on the world the plant simulates — the object's mass and inertia and every μ scaled by
the ``[plant]`` factors, without the planning bound τ_max of eq. 11, which no plant applies, and
solved by the exact-cone QP (the question is whether forces exist in the world, whose friction
cones are circular, not whether the scenario's method — a pyramid, or the paper's method with
premises of its own — finds them):
``unreachable``, ``no_distribution`` (at some instant no contact forces can carry the true
object; ``plan_reason`` says why) or ``feasible``. ``plan_carries`` (verdict ``feasible``) is the
prediction that ``carried`` is compared with. The true world's check does not model a centre of
mass offset, link masses, joint friction, the plant's effort limits or noise. The timing columns (:data:`TIMING_COLUMNS`) are measurements;
every other column is a function of the run's inputs.
"""

from __future__ import annotations

import copy
import math
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from .. import _errors
from .._native import Scenario, _run
from .plan import RunSpec, apply

# (column, kind): kind is one of "float", "int", "bool", "str", "id"; int and bool columns hold
# None where a run has no value (an error row), stored as pandas' nullable Int64 / boolean; "id"
# columns (index, seed) always have one (int64).
COLUMNS: Tuple[Tuple[str, str], ...] = (
    ("status", "str"),
    ("reason", "str"),
    ("rms_position_error", "float"),
    ("max_position_error", "float"),
    ("rms_orientation_error", "float"),
    ("max_orientation_error", "float"),
    ("max_slip", "float"),
    ("max_slip_settled", "float"),
    ("dropped", "bool"),
    ("dropped_at", "float"),
    ("non_optimal_ticks", "int"),
    ("held_ticks", "int"),
    ("max_friction_utilisation", "float"),
    ("max_planned_torque_use", "float"),
    ("check_ok", "bool"),
    ("required_mu_scale", "float"),
    ("max_mass_scale", "float"),
    ("min_singular_value", "float"),
    ("plan_verdict", "str"),
    ("plan_reason", "str"),
    ("plan_carries", "bool"),
    ("carried", "bool"),
    ("seed", "id"),
    ("solver_p50_us", "float"),
    ("solver_p99_us", "float"),
    ("wall_s", "float"),
)
TIMING_COLUMNS: Tuple[str, ...] = ("solver_p50_us", "solver_p99_us", "wall_s")
# Columns copied from the run's summary under the same name.
_SUMMARY_FIGURES: Tuple[str, ...] = (
    "rms_position_error", "max_position_error", "rms_orientation_error", "max_orientation_error",
    "max_slip", "max_slip_settled", "held_ticks", "max_friction_utilisation", "max_planned_torque_use",
    "solver_p50_us", "solver_p99_us",
)  # fmt: skip
STATUSES: Tuple[str, ...] = ("ok", "infeasible_plan", "slipped", "dropped", "error")

Row = Dict[str, Any]


def _empty(spec: RunSpec) -> Row:
    row: Row = {"index": spec.index}
    row.update(dict(spec.values))
    row.update({name: (math.nan if kind == "float" else None) for name, kind in COLUMNS})
    row["seed"] = spec.seed
    row["reason"] = ""
    row["plan_verdict"] = ""
    row["plan_reason"] = ""
    return row


# No plant applies eq. 11's τ_max (a planning bound on |Jᵀf|): the true world's check lifts it.
_NO_TORQUE_BOUND = 1e9


def true_world(tree: Mapping[str, Any]) -> Dict[str, Any]:
    """The scenario of the world the plant simulates: mass, inertia and μ scaled by the
    ``[plant]`` factors, τ_max lifted, the ``[plant]`` table back to its defaults, and the
    exact-cone QP in place of the scenario's method."""
    world = copy.deepcopy(dict(tree))
    truth = world["plant"]
    world["object"]["mass"] *= truth["object_mass_scale"]
    world["object"]["inertia"] = [i * truth["object_inertia_scale"] for i in world["object"]["inertia"]]
    for robot in world["robots"]:
        robot["tau_max"] = _NO_TORQUE_BOUND
        if isinstance(robot["contact"].get("mu"), (int, float)):
            robot["contact"]["mu"] *= truth["mu_scale"]
    world["plant"] = None
    # Whether contact forces exist in the world is the question, not whether one method finds
    # them: the paper's method has premises of its own and a pyramid is inside the circular cone
    # both plants measure friction against, so the exact-cone QP answers it.
    world["force_distribution"]["method"] = "exact_cone"
    return world


def _check(scenario: Scenario, tree: Mapping[str, Any], row: Row) -> None:
    report = scenario.check()
    row["check_ok"] = report.ok
    mu = report.required_mu_scale
    mass = report.max_mass_scale
    row["required_mu_scale"] = math.nan if mu is None else mu.scale
    row["max_mass_scale"] = math.nan if mass is None else mass.scale
    sv = report.min_singular_value
    row["min_singular_value"] = math.nan if sv is None else sv.sigma
    world = Scenario.from_dict(true_world(tree)).check()
    if world.first_unreachable is not None:
        row["plan_verdict"] = "unreachable"
        row["plan_reason"] = f"t = {world.first_unreachable.t:.2f} s: {world.first_unreachable.reason}"
    elif world.first_infeasible is not None:
        row["plan_verdict"] = "no_distribution"
        row["plan_reason"] = f"t = {world.first_infeasible.t:.2f} s: {world.first_infeasible.reason}"
    else:
        row["plan_verdict"] = "feasible"
    row["plan_carries"] = row["plan_verdict"] == "feasible"


def run_one(
    scenario: Mapping[str, Any],
    spec: RunSpec,
    plant: Optional[str],
    duration: Optional[float],
    check: bool,
) -> Row:
    """The row of run ``spec`` of a sweep over ``scenario`` (a :meth:`Scenario.to_dict` dict).
    Never raises for a failed run: the failure is the row's status and reason."""
    row = _empty(spec)
    started = time.perf_counter()
    try:
        values: List[Tuple[str, Any]] = []
        if not any(name == "sensing.seed" for name, _ in spec.values):
            values.append(("sensing.seed", spec.seed))
        if duration is not None:
            values.append(("simulation.duration", duration))
        values.extend(spec.values)
        tree = apply(scenario, values)
        built = Scenario.from_dict(tree)
        if check:
            _check(built, tree, row)
        summary = _run(built, plant, None, None, False, False).summary  # type: ignore[arg-type]
        if summary is None:
            raise _errors.InternalError("a finished run has no summary")
    except _errors.UnreachableError as e:
        row["status"], row["reason"] = "infeasible_plan", f"UnreachableError: {e}"
        row["carried"] = False
    except Exception as e:  # a run that fails is a row with its error, never a lost sweep
        row["status"], row["reason"] = "error", f"{type(e).__name__}: {e}"
    else:
        row.update({name: getattr(summary, name) for name in _SUMMARY_FIGURES})
        row.update(
            dropped=summary.dropped_at is not None,
            dropped_at=math.nan if summary.dropped_at is None else summary.dropped_at,
            non_optimal_ticks=summary.non_optimal_steps,
            carried=summary.dropped_at is None and not summary.would_slip,
        )
        if summary.dropped_at is not None:
            row["status"], row["reason"] = "dropped", f"dropped at t = {summary.dropped_at:.3f} s"
        elif summary.would_slip:
            row["status"] = "slipped"
            row["reason"] = f"max slip {summary.max_slip * 1e3:.2f} mm, {summary.pulling_steps} pulling steps, max friction utilisation {summary.max_friction_utilisation:.3g}"
        elif summary.non_optimal_steps > 0:
            row["status"], row["reason"] = "infeasible_plan", f"{summary.non_optimal_steps} ticks without an optimal force distribution"
        else:
            row["status"] = "ok"
    row["wall_s"] = time.perf_counter() - started
    return row


def run_chunk(
    scenario: Mapping[str, Any],
    specs: Sequence[RunSpec],
    plant: Optional[str],
    duration: Optional[float],
    check: bool,
) -> List[Row]:
    """The rows of ``specs``, in order (one Dask task)."""
    return [run_one(scenario, spec, plant, duration, check) for spec in specs]

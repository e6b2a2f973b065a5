"""Structured results of the simulation API: plain dataclasses (and named tuples), built natively.

Arrays are float64 numpy arrays in SI units, world frame, forces on the object, spatial
vectors ordered [linear; angular]. Per-robot joint arrays are lists (robots may differ in nq).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Literal, NamedTuple, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]


@dataclass(eq=False)
class State:
    """The state of the whole system (what a plant has and what the controller measures).

    Attributes:
        t: time (s); q, v: joint positions and velocities, one (nq,) array per robot;
        position (3,) the object's centre of mass (m); rotation (3, 3) ``world_from_object``;
        velocity (3,) m/s; omega (3,) angular velocity, world axes (rad/s).
    """

    t: float
    q: List[_F64]
    v: List[_F64]
    position: _F64
    rotation: _F64
    velocity: _F64
    omega: _F64


@dataclass(eq=False)
class ObjectMotion:
    """A desired motion of the object (world frame, about its centre of mass).

    Attributes:
        position (3,) m; rotation (3, 3) ``world_from_object``; velocity (3,) m/s; omega (3,)
        rad/s; acceleration (3,) m/s²; omega_dot (3,) rad/s².
    """

    position: _F64
    rotation: _F64
    velocity: _F64
    omega: _F64
    acceleration: _F64
    omega_dot: _F64


@dataclass(eq=False)
class Command:
    """What the controller computed in its last tick (:meth:`Controller.last_command`).

    Attributes:
        status: force-distribution status ("optimal", "infeasible", …); reason: "" when
        optimal, else why; planned (R, 6) the planned contact forces [f; m] on the object
        (world); wrench (6,) the object wrench W (world, about the centre of mass);
        torques: one (nq,) array per robot; solve_time (s); saturated: joint torques clipped
        at their effort limits in this tick; held: the distribution was not optimal and the
        last feasible forces were held; margin_relaxed: the friction margin was given up (full
        cones); ill_conditioned: a 6-joint arm's Jacobian was too ill-conditioned to invert
        (damped pseudo-inverse used); torque_use: the largest planned |Jᵀf| / τ_max;
        desired: the :class:`ObjectMotion` the tick tracked — the trajectory at the middle of
        the step (t + dt/2, later by the sensing delay the controller compensates), where the
        torques, held over the step, act on average.
    """

    status: str
    reason: str
    planned: _F64
    wrench: _F64
    torques: List[_F64]
    solve_time: float
    saturated: int
    held: bool
    margin_relaxed: bool
    ill_conditioned: bool
    torque_use: float
    desired: ObjectMotion


@dataclass(eq=False)
class Contacts:
    """What a plant measured at each contact during one step (R contacts, scenario order).

    Attributes:
        force (R, 6) the force [f; m] on the object at the contact point (world);
        normal_force (R,) N (negative: the contact pulls); tangential_force (R,) N;
        friction_utilisation (R,) |f_t| / (μ f_n) (0 on a rigid grasp, 1.8e308 — the largest
        float — when the contact pulls);
        in_contact (R,) bool; slip_speed (R,) m/s; slip_distance (R,) m accumulated since the
        start; losses (R,) steps on which the contact was lost.
    """

    force: _F64
    normal_force: _F64
    tangential_force: _F64
    friction_utilisation: _F64
    in_contact: npt.NDArray[np.bool_]
    slip_speed: _F64
    slip_distance: _F64
    losses: npt.NDArray[np.int64]


@dataclass(eq=False)
class PlantStep:
    """The result of :meth:`Plant.step`: the state at the end of the step, what the plant
    measured at the contacts during it, and how many joint torques it clipped at its own effort
    limits (the scenario's ``[plant] effort_limit``)."""

    state: State
    contacts: Contacts
    saturated: int


class Finding(NamedTuple):
    """A time along the trajectory and what went wrong there."""

    t: float
    reason: str


class SingularValue(NamedTuple):
    """The smallest singular value of a robot's Jacobian, where it occurred."""

    sigma: float
    t: float
    robot: str


class Margin(NamedTuple):
    """A factor on the scenario's physics the plan tolerates or needs, and the time along the
    trajectory that sets it (:attr:`CheckReport.required_mu_scale`,
    :attr:`CheckReport.max_mass_scale`)."""

    scale: float
    t: float


@dataclass(frozen=True)
class CheckReport:
    """What :meth:`Scenario.check` found along the trajectory (100 Hz, no simulation).

    Attributes:
        ok: the whole trajectory is reachable and feasible; samples: times checked;
        first_unreachable, first_infeasible: the first failure (t, reason) or None;
        min_singular_value: (σ, t, robot) of the worst-conditioned Jacobian, or None;
        required_mu_scale: (scale, t) the smallest factor on every contact's μ for which every
        checked instant has a force distribution, and the instant that needs it (None without
        frictional contacts; scale +inf when no μ suffices); max_mass_scale: (scale, t) the
        largest factor on the object's mass and inertia the plan tolerates, and the instant
        that limits it.
    """

    ok: bool
    samples: int
    first_unreachable: Optional[Finding]
    first_infeasible: Optional[Finding]
    min_singular_value: Optional[SingularValue]
    required_mu_scale: Optional[Margin]
    max_mass_scale: Optional[Margin]


@dataclass(frozen=True)
class RunSummary:
    """The figures of a run (``coopgrasp run``'s table, ``summary.json``).

    Errors are judged after the first second (or over the whole run when it is shorter, or
    when the object dropped within the first second). Times of
    the solver in µs. ``real_time_factor`` is 0 for reproducible runs; ``dropped_at`` is the
    time the object was dropped (None when it was not). ``held_ticks``: ticks without an
    optimal distribution that held the last feasible forces; ``margin_relaxed_ticks``: ticks
    that gave up the friction margin; ``ill_conditioned_ticks``: ticks on which a 6-joint arm's
    Jacobian was too ill-conditioned to invert; ``max_planned_torque_use``: the largest planned
    max |Jᵀf| / τ_max (1 = at the bound); ``plant_saturated_torques``: torques the plant clipped
    at its own effort limits (None where it has none); ``estimated_mass``: the controller's
    final estimate of the object's mass in kg (None when it does not estimate it);
    ``max_slip_settled``: the largest sliding distance at one contact after the first second
    (m); ``estimated_com``: the controller's final estimate of the object's centre of mass in
    the object frame (m; None when it does not estimate it); ``pulling_steps``: steps on which a frictional contact pulled (its utilisation is then
    reported as the largest float, 1.8e308); ``non_optimal_by_status``: the non-optimal ticks
    by status ("infeasible", "degenerate", …; each tick's reason is in the log);
    ``max_unproducible_force`` / ``max_unproducible_moment``: the largest part of the wrench
    (N, N·m) the contacts could not produce and the controller dropped on one tick (within its
    tolerance, 1e-4 of the weight and of the weight times the grasp's size).
    ``tick_share`` / ``plant_share`` / ``output_share``: shares of the run's wall time spent in
    the controller's ticks, the plant's steps and handing samples to the output thread (waits
    included); ``writer_busy_share``: that thread's busy time over the wall time (it runs beside
    the loop). All four are 0 in reproducible runs (and in logs written before they existed).
    ``integrator``: the model plant's time integration, ``"rk4"`` or ``"semi_implicit_euler"``
    (``[simulation] integrator``; they differ in accuracy, docs/benchmarks.md); None on the
    Rapier plant and in logs written before it existed.
    """

    scenario: str
    steps: int
    simulated_time: float
    rms_position_error: float
    max_position_error: float
    rms_orientation_error: float
    max_orientation_error: float
    max_friction_utilisation: float
    min_normal_force: float
    max_planned_actual_difference: float
    max_force_balance_error: float
    max_joint_torque: float
    solver_p50_us: float
    solver_p99_us: float
    real_time_factor: float
    non_optimal_steps: int
    would_slip: bool
    saturated_torques: int
    plant: str
    max_slip: float
    max_slip_settled: float
    contact_losses: int
    dropped_at: Optional[float]
    held_ticks: int
    margin_relaxed_ticks: int
    ill_conditioned_ticks: int
    max_planned_torque_use: float
    plant_saturated_torques: Optional[int]
    estimated_mass: Optional[float]
    estimated_com: Optional[Tuple[float, float, float]]
    pulling_steps: int
    non_optimal_by_status: Dict[str, int]
    max_unproducible_force: float
    max_unproducible_moment: float
    tick_share: float = 0.0
    plant_share: float = 0.0
    output_share: float = 0.0
    writer_busy_share: float = 0.0
    integrator: Optional[Literal["rk4", "semi_implicit_euler"]] = None

    @classmethod
    def _from_json(cls, d: "dict[str, Union[str, int, float, bool, None, List[float], Dict[str, int]]]") -> "RunSummary":
        """From the summary's JSON object (``summary.json``, the MCAP metadata). JSON has no
        infinity: serde writes the real-time factor of a run that took no wall time (+inf) as
        null."""
        values = dict(d)
        if values.get("real_time_factor") is None:
            values["real_time_factor"] = math.inf
        com = values.get("estimated_com")
        if isinstance(com, list):
            values["estimated_com"] = tuple(com)  # type: ignore[assignment]
        return cls(**values)  # type: ignore[arg-type]


__all__ = ["State", "ObjectMotion", "Command", "Contacts", "PlantStep", "Finding", "SingularValue", "Margin", "CheckReport", "RunSummary"]

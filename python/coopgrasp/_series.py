"""`Run`: the time series of one simulation as numpy arrays.

`run` builds a `Run` natively from the loop's own samples (those at the log rate, the ones the
MCAP log writes); `read_mcap` builds it here from the logged messages (the MCAP topics, see
docs/scenario.md). Both compute the orientations as the log's quaternions and the RPY angles
natively from them, so a run and its log read back are equal array for array.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from ._native import _rpy_from_quaternions
from ._types import RunSummary

_F64 = npt.NDArray[np.float64]

# Topics the builder reads; /tf and /scene are for viewers.
TOPICS = ("/tf", "/object/desired", "/object/actual", "/object/error", "/contacts", "/contacts/actual", "/solver")


def _vec(v: Dict[str, float]) -> Tuple[float, float, float]:
    return (v["x"], v["y"], v["z"])


def rotation_from_quaternion(q: npt.ArrayLike) -> _F64:
    """Rotation matrices (…, 3, 3) of unit quaternions (…, 4) ordered (x, y, z, w)."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


@dataclass(eq=False, repr=False)
class Run:
    """Time series of one run (SI units, world frame, forces on the object).

    Shapes: N samples, R robots. Per-robot joint arrays are lists (robots may differ in nq).

    Attributes:
        time (N,) s; position_desired, position (N, 3) m; orientation_desired, orientation
        (N, 4) quaternions (x, y, z, w); rpy_desired, rpy (N, 3) [yaw, pitch, roll] rad (of
        those quaternions); position_error, orientation_error (N, 3) (desired − actual;
        rotation vector); object_force (N, 3) the force F the object needs; planned_forces,
        planned_moments, actual_forces (N, R, 3); normal_force, friction_utilisation (N, R);
        q, v, torques: list of (N, nq_j); status, reason: (N,) str; iterations (N,);
        objective (N,); solve_time_us (N,); unproducible (N, 6) the [F; M] the contacts could
        not produce, dropped within the controller's task tolerance (None in logs written
        before it was logged); what the plant measured (both plants; None only
        in logs written before every plant measured contacts): measured_forces,
        measured_moments (N, R, 3), measured_normal_force, measured_tangential_force,
        measured_friction_utilisation, slip_speed, slip_distance (N, R), in_contact (N, R)
        bool. summary: :class:`RunSummary` or None (a run killed before its end);
        scenario: the scenario as a dict (the TOML file's structure) or None; robots: names;
        joint_names; joint_positions (list of (N, nq_j, 3)), tool_positions (list of (N, 3))
        from the frames of ``/tf``; bases: robot base positions; complete: whether the log
        ended properly.
    """

    time: _F64
    position_desired: _F64
    position: _F64
    orientation_desired: _F64
    orientation: _F64
    rpy_desired: _F64
    rpy: _F64
    position_error: _F64
    orientation_error: _F64
    object_force: _F64
    planned_forces: _F64
    planned_moments: _F64
    actual_forces: _F64
    normal_force: _F64
    friction_utilisation: _F64
    q: List[_F64]
    v: List[_F64]
    torques: List[_F64]
    status: npt.NDArray[np.str_]
    reason: npt.NDArray[np.str_]
    iterations: npt.NDArray[np.int64]
    objective: _F64
    solve_time_us: _F64
    unproducible: Optional[_F64]
    measured_forces: Optional[_F64]
    measured_moments: Optional[_F64]
    measured_normal_force: Optional[_F64]
    measured_tangential_force: Optional[_F64]
    measured_friction_utilisation: Optional[_F64]
    slip_speed: Optional[_F64]
    slip_distance: Optional[_F64]
    in_contact: Optional[npt.NDArray[np.bool_]]
    summary: Optional[RunSummary]
    scenario: Optional[Dict[str, Any]]
    robots: List[str]
    joint_names: List[List[str]]
    complete: bool
    joint_positions: List[_F64]
    tool_positions: List[_F64]
    bases: List[_F64]

    _ARRAYS = (
        "time", "position_desired", "position", "orientation_desired", "orientation", "rpy_desired", "rpy",
        "position_error", "orientation_error", "object_force", "planned_forces", "planned_moments",
        "actual_forces", "normal_force", "friction_utilisation", "status", "reason", "iterations",
        "objective", "solve_time_us", "unproducible", "measured_forces", "measured_moments", "measured_normal_force",
        "measured_tangential_force", "measured_friction_utilisation", "slip_speed", "slip_distance", "in_contact",
    )
    _LISTS = ("q", "v", "torques", "joint_positions", "tool_positions")

    @classmethod
    def _from_messages(
        cls,
        messages: Iterable[Tuple[str, int, str]],
        summary: Optional[str],
        scenario: Optional[str],
        complete: bool = True,
    ) -> "Run":
        by_topic: Dict[str, List[Tuple[int, Any]]] = {}
        for topic, t_ns, data in messages:
            if topic in TOPICS or topic.endswith("/joint_states"):
                try:
                    decoded = json.loads(data)
                except ValueError as e:
                    raise ValueError(f"the message on {topic} at log time {t_ns} ns is not JSON: {e}") from None
                by_topic.setdefault(topic, []).append((t_ns, decoded))
        scenario_dict = json.loads(scenario) if scenario else None
        # A truncated log can end between the topics of one sample: keep whole samples only.
        counts = [len(by_topic.get(t, [])) for t in ("/object/desired", "/object/actual", "/object/error", "/contacts", "/solver")]
        robot_topics = sorted(
            (t for t in by_topic if t.startswith("/robot")), key=lambda t: int(t[len("/robot") : t.index("/", 1)])
        )
        counts += [len(by_topic[t]) for t in robot_topics]
        if "/contacts/actual" in by_topic:
            counts.append(len(by_topic["/contacts/actual"]))
        n = min(counts) if counts else 0

        def take(topic: str) -> List[Any]:
            return [m for _, m in by_topic.get(topic, [])[:n]]

        time = np.array([t for t, _ in by_topic.get("/object/actual", [])[:n]], dtype=float) * 1e-9
        desired, actual = take("/object/desired"), take("/object/actual")
        quat = lambda m: (m["pose"]["orientation"]["x"], m["pose"]["orientation"]["y"], m["pose"]["orientation"]["z"], m["pose"]["orientation"]["w"])  # noqa: E731
        orientation_desired = np.array([quat(m) for m in desired], dtype=float).reshape(n, 4)
        orientation = np.array([quat(m) for m in actual], dtype=float).reshape(n, 4)
        err = take("/object/error")
        contacts = take("/contacts")
        r = len(contacts[0]["contacts"]) if contacts else 0

        def per_contact(msgs: Sequence[Any], key: str, vector: bool) -> _F64:
            if vector:
                return np.array([[_vec(c[key]) for c in m["contacts"]] for m in msgs], dtype=float).reshape(n, r, 3)
            return np.array([[c[key] for c in m["contacts"]] for m in msgs], dtype=float).reshape(n, r)

        solver = take("/solver")
        q: List[_F64] = []
        v: List[_F64] = []
        torques: List[_F64] = []
        joint_names: List[List[str]] = []
        for topic in robot_topics:
            msgs = take(topic)
            nq = len(msgs[0]["joints"]) if msgs else 0
            joint_names.append([j["name"] for j in msgs[0]["joints"]] if msgs else [])
            for out, key in ((q, "position"), (v, "velocity"), (torques, "effort")):
                out.append(np.array([[j[key] for j in m["joints"]] for m in msgs], dtype=float).reshape(n, nq))
        # Joint-frame origins (N, nq, 3) and tool positions (N, 3) per robot from /tf.
        frames = take("/tf")
        joint_positions: List[_F64] = []
        tool_positions: List[_F64] = []
        for j, names in enumerate(joint_names):
            pos = np.zeros((n, len(names), 3))
            tool = np.full((n, 3), np.nan)
            prefix = f"robot{j}/"
            for i, m in enumerate(frames):
                for tr in m["transforms"]:
                    child = tr["child_frame_id"]
                    if child.startswith(prefix):
                        rest = child[len(prefix):]
                        if rest == "tool":
                            tool[i] = _vec(tr["translation"])
                        elif rest.startswith("joint"):
                            pos[i, int(rest[5:]) - 1] = _vec(tr["translation"])
            joint_positions.append(pos)
            tool_positions.append(tool)
        measured = take("/contacts/actual")
        has_measured = "/contacts/actual" in by_topic
        return cls(
            time=time,
            position_desired=np.array([_vec(m["pose"]["position"]) for m in desired], dtype=float).reshape(n, 3),
            position=np.array([_vec(m["pose"]["position"]) for m in actual], dtype=float).reshape(n, 3),
            orientation_desired=orientation_desired,
            orientation=orientation,
            rpy_desired=_rpy_from_quaternions(orientation_desired),
            rpy=_rpy_from_quaternions(orientation),
            position_error=np.array([_vec(m["position"]) for m in err], dtype=float).reshape(n, 3),
            orientation_error=np.array([_vec(m["orientation"]) for m in err], dtype=float).reshape(n, 3),
            object_force=np.array([_vec(m["object_force"]) for m in contacts], dtype=float).reshape(n, 3),
            planned_forces=per_contact(contacts, "planned", True),
            planned_moments=per_contact(contacts, "planned_moment", True),
            actual_forces=per_contact(contacts, "actual", True),
            normal_force=per_contact(contacts, "normal_force", False),
            friction_utilisation=per_contact(contacts, "friction_utilisation", False),
            q=q,
            v=v,
            torques=torques,
            status=np.array([m["status"] for m in solver], dtype=str),
            reason=np.array([m["reason"] for m in solver], dtype=str),
            iterations=np.array([m["iterations"] for m in solver], dtype=np.int64),
            objective=np.array([m["objective"] for m in solver], dtype=float),
            solve_time_us=np.array([m["solve_time_us"] for m in solver], dtype=float),
            unproducible=np.array([m["unproducible"] for m in solver], dtype=float).reshape(-1, 6) if all("unproducible" in m for m in solver) else None,
            measured_forces=per_contact(measured, "force", True) if has_measured else None,
            measured_moments=per_contact(measured, "moment", True) if has_measured else None,
            measured_normal_force=per_contact(measured, "normal_force", False) if has_measured else None,
            measured_tangential_force=per_contact(measured, "tangential_force", False) if has_measured else None,
            measured_friction_utilisation=per_contact(measured, "friction_utilisation", False) if has_measured else None,
            slip_speed=per_contact(measured, "slip_speed", False) if has_measured else None,
            slip_distance=per_contact(measured, "slip_distance", False) if has_measured else None,
            in_contact=(
                np.array([[c["in_contact"] for c in m["contacts"]] for m in measured], dtype=bool).reshape(n, r)
                if has_measured
                else None
            ),
            summary=RunSummary._from_json(json.loads(summary)) if summary else None,
            scenario=scenario_dict,
            robots=[c["robot"] for c in contacts[0]["contacts"]] if contacts else [],
            joint_names=joint_names,
            complete=complete,
            joint_positions=joint_positions,
            tool_positions=tool_positions,
            bases=[np.array(rb["base_xyz"], dtype=float) for rb in (scenario_dict or {}).get("robots", [])],
        )

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def __repr__(self) -> str:
        name = (self.scenario or {}).get("name", "?")
        plant = self.plant if self.summary is not None or self.scenario is not None else "?"
        return f"Run(scenario={name!r}, samples={len(self)}, robots={len(self.robots)}, plant={plant!r})"

    @property
    def plant(self) -> str:
        """"model" or "rapier"."""
        if self.summary is not None:
            return self.summary.plant
        if self.scenario is not None:
            return str(self.scenario["simulation"]["plant"])
        raise ValueError("this run has neither a summary nor a scenario: its plant is unknown")

    @property
    def mu(self) -> _F64:
        """Friction coefficient per robot (from the scenario; NaN when unknown)."""
        if not self.scenario:
            return np.full(len(self.robots), np.nan)
        return np.array([r["contact"]["mu"] for r in self.scenario["robots"]], dtype=float)

    def equals(self, other: "Run", rtol: float = 0.0, atol: float = 0.0) -> bool:
        """Array-by-array equality (exact by default)."""
        return not self.differences(other, rtol, atol)

    def differences(self, other: "Run", rtol: float = 0.0, atol: float = 0.0) -> List[str]:
        """Names of the series that differ."""
        out = []
        for name in self._ARRAYS:
            a, b = getattr(self, name), getattr(other, name)
            if a is None or b is None:
                if (a is None) != (b is None):
                    out.append(name)
                continue
            if a.shape != b.shape:
                out.append(name)
            elif a.dtype.kind in "fc":
                if not np.allclose(a, b, rtol=rtol, atol=atol, equal_nan=True):
                    out.append(name)
            elif not np.array_equal(a, b):
                out.append(name)
        for name in self._LISTS:
            a, b = getattr(self, name), getattr(other, name)
            if len(a) != len(b) or any(x.shape != y.shape or not np.allclose(x, y, rtol=rtol, atol=atol, equal_nan=True) for x, y in zip(a, b)):
                out.append(name)
        if self.robots != other.robots or self.joint_names != other.joint_names:
            out.append("robots")
        return out

    def to_dataframe(self) -> Any:
        """One row per sample, one column per scalar series (requires pandas)."""
        try:
            import pandas as pd  # type: ignore[import-untyped,unused-ignore]
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Run.to_dataframe needs pandas: pip install pandas") from e
        cols: Dict[str, Any] = {"time": self.time}
        for i, axis in enumerate("xyz"):
            cols[f"{axis}_desired"] = self.position_desired[:, i]
            cols[axis] = self.position[:, i]
        for i, name in enumerate(("yaw", "pitch", "roll")):
            cols[f"{name}_desired"] = self.rpy_desired[:, i]
            cols[name] = self.rpy[:, i]
        cols["position_error"] = np.linalg.norm(self.position_error, axis=1)
        cols["orientation_error"] = np.linalg.norm(self.orientation_error, axis=1)
        for i, axis in enumerate("xyz"):
            cols[f"F_{axis}"] = self.object_force[:, i]
        for j, robot in enumerate(self.robots):
            for i, axis in enumerate("xyz"):
                cols[f"{robot}.f_{axis}"] = self.planned_forces[:, j, i]
                cols[f"{robot}.f_{axis}_actual"] = self.actual_forces[:, j, i]
            cols[f"{robot}.normal_force"] = self.normal_force[:, j]
            cols[f"{robot}.friction_utilisation"] = self.friction_utilisation[:, j]
            if self.slip_distance is not None:
                cols[f"{robot}.slip_distance"] = self.slip_distance[:, j]
            for k, name in enumerate(self.joint_names[j]):
                cols[f"{robot}.{name}.q"] = self.q[j][:, k]
                cols[f"{robot}.{name}.tau"] = self.torques[j][:, k]
        cols["status"] = self.status
        cols["solve_time_us"] = self.solve_time_us
        return pd.DataFrame(cols)

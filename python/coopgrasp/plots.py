"""The seed paper's Figures 8–14 drawn from a :class:`coopgrasp.Run` (matplotlib).

``figures(run)`` returns ``{name: Figure}``; ``save_figures(run, out_dir)`` writes them as PNG,
with each figure's axis labels stored in the PNG's ``Description`` text chunk so that a reader
(or a test) can see what a file shows without looking at it.

Figures: ``fig08_path`` (object path in 3-D with the arms at a few instants),
``fig09_object`` (object position and orientation, desired and actual), ``fig10_tool_poses``
(each robot's tool position, desired and actual), ``fig11_tool_errors`` (tool position and
orientation errors), ``fig12_joints`` (joint coordinates), ``fig13_torques`` (joint torques),
``fig14_forces`` (contact force components with Σf = F), ``fig14_friction`` (f_x² + f_y² against
μ² f_z² per contact, in the contact frame).
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List

import numpy as np

from ._series import Run, rotation_from_quaternion

_COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray"]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _rotation_from_rpy(ypr: Any) -> Any:
    yaw, pitch, roll = ypr
    cz, sz, cy, sy, cx, sx = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ ry @ rx


def _contacts(run: Run) -> List[Any]:
    """(position, rotation) of each contact frame in the object frame (from the scenario)."""
    if not run.scenario:
        return [(np.zeros(3), np.eye(3)) for _ in run.robots]
    return [(np.array(r["contact"]["position"], dtype=float), _rotation_from_rpy(r["contact"]["rpy"])) for r in run.scenario["robots"]]


def _tool_poses(run: Run, desired: bool) -> List[Any]:
    """Tool positions (N, 3) and rotations (N, 3, 3) per robot, from the object pose and the grasp."""
    rot = rotation_from_quaternion(run.orientation_desired if desired else run.orientation)
    pos = run.position_desired if desired else run.position
    out = []
    for c, rc in _contacts(run):
        out.append((pos + rot @ c, rot @ rc))
    return out


def _legend(ax: Any) -> None:
    ax.legend(loc="best", fontsize="small")


def figures(run: Run) -> Dict[str, Any]:
    """Every figure, keyed by file stem."""
    plt = _plt()
    t = run.time
    figs: Dict[str, Any] = {}
    title = (run.scenario or {}).get("name", "run") + f" ({run.plant} plant)"

    # Figure 8: the path in 3-D with the arms.
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*run.position_desired.T, "k--", lw=1, label="object, desired")
    ax.plot(*run.position.T, color="tab:blue", lw=1.5, label="object, actual")
    for j, robot in enumerate(run.robots):
        joints = run.joint_positions[j] if run.joint_positions else None
        if joints is None or len(t) == 0:
            continue
        for k, i in enumerate(np.linspace(0, len(t) - 1, 3).astype(int)):
            base = run.bases[j] if run.bases else joints[i, 0]
            chain = np.vstack([base, joints[i]])
            ax.plot(*chain.T, "-o", color=_COLOURS[j % 8], ms=2, lw=2, alpha=0.4 + 0.3 * k, label=robot if k == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"Fig. 8 — object path and arms: {title}")
    _legend(ax)
    figs["fig08_path"] = fig

    # Figure 9: object position and orientation.
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    for i, axis in enumerate("xyz"):
        a = axes[0, i]
        a.plot(t, run.position_desired[:, i], "k--", label="desired")
        a.plot(t, run.position[:, i], color="tab:blue", label="actual")
        a.set_ylabel(f"{axis} (m)")
        _legend(a)
    for i, name in enumerate(("yaw φ", "pitch θ", "roll ψ")):
        a = axes[1, i]
        a.plot(t, run.rpy_desired[:, i], "k--", label="desired")
        a.plot(t, run.rpy[:, i], color="tab:orange", label="actual")
        a.set_ylabel(f"{name} (rad)")
        a.set_xlabel("time (s)")
        _legend(a)
    fig.suptitle(f"Fig. 9 — object position and orientation: {title}")
    figs["fig09_object"] = fig

    # Figures 10–11: tool poses, desired and actual, and errors.
    desired, actual = _tool_poses(run, True), run.tool_positions
    fig, axes = plt.subplots(len(run.robots), 3, figsize=(12, 2.6 * max(1, len(run.robots))), sharex=True, squeeze=False)
    for j, robot in enumerate(run.robots):
        for i, axis in enumerate("xyz"):
            a = axes[j, i]
            a.plot(t, desired[j][0][:, i], "k--", label="desired")
            if actual:
                a.plot(t, actual[j][:, i], color=_COLOURS[j % 8], label="actual")
            a.set_ylabel(f"{robot} {axis} (m)")
            _legend(a)
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    fig.suptitle(f"Fig. 10 — tool positions, desired and actual: {title}")
    figs["fig10_tool_poses"] = fig

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for j, robot in enumerate(run.robots):
        if actual:
            axes[0].semilogy(t, np.maximum(np.linalg.norm(desired[j][0] - actual[j], axis=1), 1e-12), color=_COLOURS[j % 8], label=robot)
    axes[0].semilogy(t, np.maximum(np.linalg.norm(run.position_error, axis=1), 1e-12), "k--", label="object")
    axes[0].set_ylabel("position error (m)")
    axes[1].semilogy(t, np.maximum(np.linalg.norm(run.orientation_error, axis=1), 1e-12), "k--", label="object")
    axes[1].set_ylabel("orientation error (rad)")
    for a in axes:
        a.set_xlabel("time (s)")
        _legend(a)
    fig.suptitle(f"Fig. 11 — tracking errors: {title}")
    figs["fig11_tool_errors"] = fig

    # Figures 12–13: joint coordinates and torques.
    for stem, series, label, caption in (
        ("fig12_joints", run.q, "joint coordinate (rad or m)", "Fig. 12 — joint coordinates"),
        ("fig13_torques", run.torques, "joint torque (N·m or N)", "Fig. 13 — joint torques"),
    ):
        fig, axes = plt.subplots(len(run.robots), 1, figsize=(10, 2.6 * max(1, len(run.robots))), sharex=True, squeeze=False)
        for j, robot in enumerate(run.robots):
            a = axes[j, 0]
            for k, name in enumerate(run.joint_names[j]):
                a.plot(t, series[j][:, k], label=name)
            a.set_ylabel(f"{robot}\n{label}")
            a.legend(loc="upper right", fontsize="x-small", ncol=3)
        axes[-1, 0].set_xlabel("time (s)")
        fig.suptitle(f"{caption}: {title}")
        figs[stem] = fig

    # Figure 14: force components and Σf = F.
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharex=True)
    total = run.planned_forces.sum(axis=1)
    for i, axis in enumerate("xyz"):
        a = axes[i]
        for j, robot in enumerate(run.robots):
            a.plot(t, run.planned_forces[:, j, i], color=_COLOURS[j % 8], label=f"{robot} planned")
            a.plot(t, run.actual_forces[:, j, i], ":", color=_COLOURS[j % 8], label=f"{robot} actual")
        a.plot(t, total[:, i], "k-", lw=2, alpha=0.5, label="Σ planned f")
        a.plot(t, run.object_force[:, i], "k--", label="F (object)")
        a.set_ylabel(f"f_{axis} (N)")
        a.set_xlabel("time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize="small")
    fig.subplots_adjust(bottom=0.25)
    fig.suptitle(f"Fig. 14 — contact forces on the object (world frame), Σf = F: {title}")
    figs["fig14_forces"] = fig

    # Figure 14 (second part): friction cone per contact, in the contact frame.
    fig, axes = plt.subplots(1, max(1, len(run.robots)), figsize=(4.2 * max(1, len(run.robots)), 3.8), squeeze=False)
    rot = rotation_from_quaternion(run.orientation)
    mu = run.mu
    for j, (robot, (_, rc)) in enumerate(zip(run.robots, _contacts(run))):
        a = axes[0, j]
        local = np.einsum("nji,nj->ni", rot @ rc, run.planned_forces[:, j])
        a.semilogy(t, np.maximum(local[:, 0] ** 2 + local[:, 1] ** 2, 1e-12), color=_COLOURS[j % 8], label="f_x² + f_y² (planned)")
        a.semilogy(t, np.maximum(mu[j] ** 2 * local[:, 2] ** 2, 1e-12), "k--", label="μ² f_z²")
        if run.measured_tangential_force is not None:
            a.semilogy(t, np.maximum(run.measured_tangential_force[:, j] ** 2, 1e-12), ":", color=_COLOURS[j % 8], label="|f_t|² (measured)")
        a.set_xlabel("time (s)")
        a.set_ylabel("squared force (N²)")
        a.set_title(robot)
        _legend(a)
    fig.suptitle(f"Fig. 14 — friction cones: {title}")
    figs["fig14_friction"] = fig
    for name, f in figs.items():
        if name == "fig14_forces":
            f.tight_layout(rect=(0, 0.12, 1, 1))
        else:
            f.tight_layout()
    return figs


def axis_labels(fig: Any) -> List[str]:
    """Every non-empty x/y/z label of a figure."""
    out = []
    for a in fig.axes:
        for get in ("get_xlabel", "get_ylabel", "get_zlabel"):
            if hasattr(a, get) and getattr(a, get)():
                out.append(getattr(a, get)())
    return out


def save_figures(run: Run, out_dir: "str | os.PathLike[str]", dpi: int = 110) -> List[str]:
    """Writes every figure as ``<out_dir>/<name>.png``; returns the paths."""
    plt = _plt()
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for name, fig in figures(run).items():
        path = os.path.join(out_dir, f"{name}.png")
        fig.savefig(path, dpi=dpi, metadata={"Title": name, "Description": json.dumps(axis_labels(fig))})
        plt.close(fig)
        paths.append(path)
    return paths

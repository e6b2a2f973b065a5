"""coopgrasp: cooperative multi-robot manipulation.

Conventions: SI units; right-handed frames with z up; spatial vectors ordered
[linear; angular]; Jacobians at the tool origin in world axes (Pinocchio's
``LOCAL_WORLD_ALIGNED``).

Models and dynamics (:class:`Model`), force distribution (:class:`ForceProblem`, prepared once
and solved per wrench; :func:`distribute`, :func:`distribute_batch`), scenarios and simulation (:class:`Scenario`, :func:`run`,
:func:`read_mcap`, :class:`Run`, :class:`RunSummary`), the controller and the plants stepped
from Python (:class:`Controller`, :class:`Plant`, :class:`State`, :class:`Command`,
:class:`PlantStep`, :class:`Contacts`), the paper's figures
(:mod:`coopgrasp.plots`, ``python -m coopgrasp plot RUN.mcap``), parameter sweeps on Dask
(:func:`sweep`, :class:`Uniform`, :class:`Normal`; :mod:`coopgrasp.sweeps`, ``python -m
coopgrasp sweep``; the optional extra ``coopgrasp[sweep]``).
"""

from __future__ import annotations

import os
from typing import Literal, Optional, Union

from ._errors import (
    CoopgraspError,
    DimensionError,
    InfeasibleError,
    InternalError,
    LogError,
    LogFileNotFoundError,
    ModelError,
    ScenarioError,
    SimulationError,
    UnreachableError,
    UrdfError,
    UrdfFileNotFoundError,
)
from ._native import Controller, Distribution, ForceProblem, Model, Plant, Scenario, distribute, distribute_batch
from ._native import _read_mcap, _run
from ._series import Run
from ._types import CheckReport, Command, Contacts, Finding, Margin, ObjectMotion, PlantStep, RunSummary, SingularValue, State
from .sweeps import Normal, Uniform, sweep


def run(
    scenario: Union[Scenario, "str | os.PathLike[str]"],
    plant: Optional[Literal["model", "rapier"]] = None,
    *,
    duration: Optional[float] = None,
    mcap: "Optional[str | os.PathLike[str]]" = None,
    progress: bool = False,
    reproducible: bool = False,
) -> Run:
    """Simulates ``scenario`` (a :class:`Scenario` or a path to its TOML file) on ``plant``
    ("model" or "rapier"; default: the scenario's) and returns the :class:`Run`, sampled at the
    scenario's log rate (the samples the MCAP log holds). ``mcap`` also writes the log there.
    Releases the GIL; Ctrl-C stops it with ``KeyboardInterrupt``. ``reproducible`` records
    solve times as 0 (and the real-time factor as 0), so that reruns are identical sample for
    sample: with the scenario's ``[sensing] seed`` the noise is the same too. ``progress``
    writes a line to ``sys.stderr`` at every tenth of the run. Only the logged samples are
    kept: the memory a run takes grows with its duration times the log rate, not the step
    rate.

    Raises :class:`ScenarioError` / :class:`ModelError` / :class:`DimensionError` (bad input),
    :class:`UnreachableError` (a robot cannot reach its grasp), :class:`SimulationError` (the
    simulation diverged), :class:`LogError` (the log cannot be written), :class:`InternalError`."""
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    return _run(scenario, plant, duration, None if mcap is None else os.fspath(mcap), progress, reproducible)


def read_mcap(path: "str | os.PathLike[str]") -> Run:
    """The :class:`Run` stored in an MCAP log written by ``coopgrasp run`` or :func:`run`. A
    truncated log (a killed run) gives the samples before the cut and ``run.complete == False``;
    a corrupt one raises :class:`LogError` naming the record (byte offset) or the message."""
    messages, summary, scenario_json, complete = _read_mcap(os.fspath(path))
    try:
        return Run._from_messages(messages, summary, scenario_json, complete)
    except (ValueError, KeyError, TypeError, IndexError) as e:
        # The container was sound but a message is not what coopgrasp writes (a corrupt byte
        # inside an uncompressed record, or another program's log).
        what = f"missing field {e}" if isinstance(e, KeyError) else str(e)
        raise LogError(f"{os.fspath(path)}: not a coopgrasp log, or a corrupt one: {what}") from None


__all__ = [
    "Model",
    "Distribution",
    "ForceProblem",
    "distribute",
    "distribute_batch",
    "Scenario",
    "Controller",
    "Plant",
    "State",
    "Command",
    "ObjectMotion",
    "Contacts",
    "PlantStep",
    "CheckReport",
    "Finding",
    "SingularValue",
    "Margin",
    "Run",
    "RunSummary",
    "run",
    "read_mcap",
    "sweep",
    "Uniform",
    "Normal",
    "CoopgraspError",
    "DimensionError",
    "ModelError",
    "UnreachableError",
    "UrdfError",
    "UrdfFileNotFoundError",
    "ScenarioError",
    "InfeasibleError",
    "SimulationError",
    "InternalError",
    "LogError",
    "LogFileNotFoundError",
]

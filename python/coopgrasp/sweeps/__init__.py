"""Parameter sweeps on Dask: thousands of short runs over grasp, friction and uncertainty.

:func:`sweep` plans the runs (:mod:`.plan`: grids, distributions, seeds), runs them in tasks
on a ``dask.distributed`` cluster (:mod:`.runner`: one run → one row), and collects the rows
into a pandas DataFrame, written as a resumable Parquet dataset when ``out`` is given
(:mod:`.store`). :mod:`.plots` draws the maps. Dask, pandas and pyarrow are the optional extra
``coopgrasp[sweep]``; importing this package needs none of them.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
import uuid
from typing import Any, List, Mapping, Optional, Sequence, Set, TextIO, Union

from .._errors import ScenarioError
from .._native import Scenario
from . import plan as _plan
from . import store as _store
from .plan import Normal, Uniform, Values, parse_param
from .runner import COLUMNS, STATUSES, TIMING_COLUMNS, run_chunk

# A task should run for at least ~50 ms (Dask's per-task overhead is ~1 ms); a control step
# plus a plant step costs 90–120 µs today (either plant), so 20 µs is a safe lower estimate.
_TASK_SECONDS = 0.05
_STEP_SECONDS_FLOOR = 20e-6


def _require_extra() -> None:
    missing = []
    for module in ("dask", "distributed", "pandas", "pyarrow"):
        try:
            __import__(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise ImportError(
            f"coopgrasp.sweep needs the 'sweep' extra (missing: {', '.join(missing)}): pip install 'coopgrasp[sweep]'"
        )


class _Progress:
    """Runs done / total on stderr: one updating line on a terminal, a line every 10 % or 10 s
    otherwise (a log file or CI)."""

    def __init__(self, total: int, already: int, enabled: bool, stream: TextIO = sys.stderr) -> None:
        self.total, self.done, self.enabled, self.stream = total, already, enabled and total > 0, stream
        self.start, self.already = time.monotonic(), already
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.last_print, self.last_fraction = 0.0, -1.0
        if self.enabled and already:
            self._print(f"sweep: resuming, {already} of {total} runs already done\n")

    def _print(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def update(self, count: int) -> None:
        self.done += count
        if not self.enabled:
            return
        now = time.monotonic()
        elapsed = now - self.start
        rate = (self.done - self.already) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        fraction = self.done / self.total
        width = 30
        bar = "#" * int(width * fraction) + "-" * (width - int(width * fraction))
        eta = f"{left:.0f} s left" if math.isfinite(left) else "…"
        line = f"sweep [{bar}] {self.done}/{self.total} runs, {rate:.1f} runs/s, {eta}"
        if self.tty:
            self._print("\r" + line + ("\n" if self.done == self.total else ""))
        elif self.done == self.total or fraction - self.last_fraction >= 0.1 or now - self.last_print >= 10:
            self.last_print, self.last_fraction = now, fraction
            self._print(line + "\n")


def _client(client: Any, workers: Optional[int]) -> Any:
    """(client, owned): the client to use and whether this call started it."""
    from distributed import Client, LocalCluster

    if client is None:
        count = workers if workers is not None else (os.cpu_count() or 1)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ValueError(f"sweep: workers must be a positive integer, got {workers!r}")
        cluster = LocalCluster(
            n_workers=count, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR
        )
        return Client(cluster), True
    if workers is not None:
        raise ValueError("sweep: pass either client or workers, not both")
    if isinstance(client, str):
        return Client(client), True
    return client, False


def _workers(client: Any) -> int:
    info = client.scheduler_info()
    return max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))


def _chunk(chunk: Optional[int], scenario: Mapping[str, Any], runs: int, workers: int) -> int:
    if chunk is not None:
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"sweep: chunk must be a positive integer, got {chunk!r}")
        return chunk
    sim = scenario["simulation"]
    estimate = max(1.0, sim["duration"] / sim["dt"]) * _STEP_SECONDS_FLOOR
    size = max(1, math.ceil(_TASK_SECONDS / estimate))
    # Keep at least four tasks per worker so that one slow task does not idle the others.
    return max(1, min(size, math.ceil(runs / (4 * workers))))


def sweep(
    scenario: Union[Scenario, "str | os.PathLike[str]"],
    params: Mapping[str, Values],
    *,
    n: Optional[int] = None,
    seed: int = 0,
    plant: Optional[str] = "model",
    duration: Optional[float] = None,
    client: Any = None,
    workers: Optional[int] = None,
    chunk: Optional[int] = None,
    out: "Optional[str | os.PathLike[str]]" = None,
    progress: bool = True,
    check: bool = True,
) -> Any:
    """Runs ``scenario`` (a :class:`Scenario` or a path to its TOML file) once per point of
    ``params`` and returns one row per run as a pandas DataFrame, sorted by ``index``.

    ``params`` maps a dotted path into the scenario (``"robots.0.contact.mu"``,
    ``"object.mass"``, ``"plant.mu_scale"``, ``"trajectory.z.b"``, ``"controller.omega_n"``) to a
    list of values (a grid axis; the runs are the product of the axes) or to a distribution
    (:class:`Uniform`, :class:`Normal`) drawn ``n`` times per grid point. ``seed`` seeds the
    draws and each run's noise (``sensing.seed`` = a function of ``seed`` and the run's index):
    the rows do not depend on the workers or the chunking, the timing columns
    (:data:`TIMING_COLUMNS`) aside. ``plant``: "model", "rapier", or None for the scenario's;
    ``duration`` overrides the scenario's (s). ``check`` also runs :meth:`Scenario.check` per
    run (the margins and ``plan_feasible`` columns; NaN/None without it).

    ``client``: a ``distributed.Client`` or a scheduler address; None starts a
    ``LocalCluster`` of ``workers`` processes (default: one per core) for this call. Runs are
    grouped ``chunk`` to a task (default: tasks of about 50 ms or more). ``out``: a directory
    that receives the rows as a Parquet dataset as they arrive; a sweep started again with the
    same ``out`` runs only the runs missing there. ``progress`` prints a progress line on stderr.

    Columns: ``index``, the parameters, then :data:`COLUMNS` (see :mod:`coopgrasp.sweeps.runner`
    for each status and column). A run that fails is a row with status ``error`` and its reason.
    Raises :class:`ScenarioError` for an unknown path or a bad value shape (before any run
    starts), ``ValueError`` for bad arguments, ``ImportError`` naming the ``sweep`` extra when
    Dask, pandas or pyarrow is missing."""
    _require_extra()
    from distributed import as_completed

    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    if plant not in (None, "model", "rapier"):
        raise ValueError(f"sweep: plant must be 'model', 'rapier' or None, got {plant!r}")
    base = _absolute_urdf_paths(scenario.to_dict())
    if duration is not None:
        base = _plan.apply(base, [("simulation.duration", duration)])
        Scenario.from_dict(base)  # a bad duration is a ScenarioError before any run
    runs = _plan.build(base, params, n, seed)
    kinds = _store.column_kinds(runs)
    frames: List[Any] = []
    finished: Set[int] = set()
    if out is not None:
        _store.open_dir(out, _store.manifest(base, runs, seed, plant, None, check))
        frames, finished = _store.done(out, kinds)
    todo = [r for r in runs.runs if r.index not in finished]
    bar = _Progress(len(runs), len(runs) - len(todo), progress)
    if todo:
        dask_client, owned = _client(client, workers)
        try:
            size = _chunk(chunk, base, len(todo), _workers(dask_client))
            chunks = [todo[i : i + size] for i in range(0, len(todo), size)]
            token = uuid.uuid4().hex[:12]
            futures = {
                dask_client.submit(run_chunk, base, specs, plant, None, check, key=f"coopgrasp-sweep-{token}-{i}", pure=False): specs
                for i, specs in enumerate(chunks)
            }
            try:
                for future in as_completed(futures):
                    specs = futures[future]
                    if future.status == "finished":
                        rows = future.result()
                    else:  # the task itself failed (e.g. its worker was killed too often)
                        rows = _failed(specs, future.exception())
                    part = _store.frame(rows, kinds)
                    if out is not None:
                        _store.write_part(out, part)
                    frames.append(part)
                    bar.update(len(specs))
                    future.release()
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
        finally:
            if owned:
                cluster = getattr(dask_client, "cluster", None)
                dask_client.close()
                if cluster is not None:
                    cluster.close()
    return _store.combine(frames, kinds)


def _absolute_urdf_paths(tree: Any) -> Any:
    """URDF paths made absolute (a loaded scenario has them relative to the working directory),
    so that workers started elsewhere find the same files."""
    for robot in tree["robots"]:
        model = robot.get("model")
        if isinstance(model, dict) and isinstance(model.get("urdf"), dict):
            model["urdf"]["path"] = os.path.abspath(model["urdf"]["path"])
    return tree


def _failed(specs: Sequence[_plan.RunSpec], error: BaseException) -> List[Any]:
    from .runner import _empty

    rows = []
    for spec in specs:
        row = _empty(spec)
        row["status"], row["reason"] = "error", f"task failed: {type(error).__name__}: {error}"
        rows.append(row)
    return rows


def read(out: "str | os.PathLike[str]") -> Any:
    """The rows of the sweep stored in ``out`` (finished runs, sorted by index)."""
    _require_extra()
    return _store.read(out)


__all__ = ["sweep", "read", "Uniform", "Normal", "parse_param", "COLUMNS", "STATUSES", "TIMING_COLUMNS"]

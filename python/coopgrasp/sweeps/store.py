"""Rows → a pandas DataFrame with fixed column types, and the sweep's Parquet dataset on disk.

A sweep's ``out`` directory holds ``_sweep.json`` (what the sweep is: the scenario, the
parameters' names, the seed, plant and duration, and the number of runs) and one
``part-<first>-<last>.parquet`` file per finished task, written to a hidden temporary file and
renamed, so a crash never leaves a partial part. ``pandas.read_parquet(out)`` reads the
dataset (files starting with ``_`` or ``.`` are not data). A sweep started again with the same
``out`` reads the parts, skips the runs they hold, and refuses an ``out`` that holds a
different sweep.
"""

from __future__ import annotations

import hashlib
import json
import os
from typing import Any, Dict, Iterable, List, Mapping, Sequence, Set, Tuple

from .._errors import ScenarioError
from .plan import Plan
from .runner import COLUMNS, Row

MANIFEST = "_sweep.json"
_DTYPES = {"float": "float64", "int": "Int64", "bool": "boolean", "str": "string", "id": "int64"}


def _kind(values: Sequence[Any]) -> str:
    kinds = {type(v) for v in values}
    if kinds <= {bool}:
        return "bool"
    if kinds <= {int}:
        return "int"
    if kinds <= {int, float}:
        return "float"
    return "str"


def column_kinds(plan: Plan) -> List[Tuple[str, str]]:
    """Every column and its kind: ``index``, the parameters (typed by their values), the
    figures of :data:`runner.COLUMNS`."""
    params = [(name, _kind([dict(r.values)[name] for r in plan.runs])) for name in plan.names]
    return [("index", "id")] + params + list(COLUMNS)


def frame(rows: Iterable[Row], kinds: Sequence[Tuple[str, str]]) -> Any:
    """The DataFrame of ``rows`` sorted by index, with the columns of ``kinds`` in order."""
    import pandas as pd  # type: ignore[import-untyped]

    rows = sorted(rows, key=lambda r: r["index"])
    data = {}
    for name, kind in kinds:
        values = [r[name] for r in rows]
        if kind == "str":
            values = [str(v) for v in values]
        data[name] = pd.array(values, dtype=_DTYPES[kind])
    return pd.DataFrame(data)


def manifest(scenario: Mapping[str, Any], plan: Plan, seed: int, plant: Any, duration: Any, check: bool) -> Dict[str, Any]:
    return {
        "format": 1,
        "scenario": scenario,
        "params": list(plan.names),
        "runs": len(plan),
        "seed": int(seed),
        "plant": plant,
        "duration": duration,
        "check": check,
        "plan_sha256": hashlib.sha256(json.dumps([[r.index, list(r.values), r.seed] for r in plan.runs]).encode()).hexdigest(),
    }


def open_dir(out: "str | os.PathLike[str]", expected: Dict[str, Any]) -> None:
    """Creates ``out`` with its manifest, or checks that the manifest there describes the same
    sweep (raises :class:`ScenarioError` saying what differs)."""
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, MANIFEST)
    if os.path.exists(path):
        with open(path, encoding="utf-8") as f:
            found = json.load(f)
        expected_json = json.loads(json.dumps(expected))
        differ = [k for k in expected_json if found.get(k) != expected_json[k]]
        if differ:
            raise ScenarioError(f"sweep: {out} holds a different sweep ({', '.join(differ)} differ); use another out directory")
        return
    tmp = os.path.join(out, "." + MANIFEST + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(expected, f)
    os.replace(tmp, path)


def parts(out: "str | os.PathLike[str]") -> List[str]:
    return sorted(os.path.join(out, n) for n in os.listdir(out) if n.startswith("part-") and n.endswith(".parquet"))


def done(out: "str | os.PathLike[str]", kinds: Sequence[Tuple[str, str]]) -> Tuple[List[Any], Set[int]]:
    """The frames already written in ``out`` and the indices they hold."""
    import pandas as pd  # type: ignore[import-untyped]

    frames = [pd.read_parquet(p) for p in parts(out)]
    names = [name for name, _ in kinds]
    frames = [f[names] for f in frames]
    indices: Set[int] = set()
    for f in frames:
        indices.update(int(i) for i in f["index"])
    return frames, indices


def write_part(out: "str | os.PathLike[str]", part: Any) -> str:
    first, last = int(part["index"].iloc[0]), int(part["index"].iloc[-1])
    path = os.path.join(out, f"part-{first:08d}-{last:08d}.parquet")
    tmp = os.path.join(out, f".part-{first:08d}-{last:08d}.parquet.tmp")
    part.to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path


def combine(frames: Sequence[Any], kinds: Sequence[Tuple[str, str]]) -> Any:
    """One DataFrame of ``frames``, sorted by index, with the column types of ``kinds``."""
    import pandas as pd  # type: ignore[import-untyped]

    if not frames:
        return frame([], kinds)
    whole = pd.concat(frames, ignore_index=True).sort_values("index", kind="stable").reset_index(drop=True)
    return whole.astype({name: _DTYPES[kind] for name, kind in kinds})


def read(out: "str | os.PathLike[str]") -> Any:
    """The sweep stored in ``out`` as one DataFrame (the finished runs, sorted by index)."""
    import pandas as pd  # type: ignore[import-untyped]

    path = os.path.join(out, MANIFEST)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{out}: not a sweep directory (no {MANIFEST})")
    files = parts(out)
    if not files:
        return pd.DataFrame()
    whole = pd.concat([pd.read_parquet(p) for p in files], ignore_index=True)
    return whole.sort_values("index", kind="stable").reset_index(drop=True)


def read_manifest(out: "str | os.PathLike[str]") -> Dict[str, Any]:
    with open(os.path.join(out, MANIFEST), encoding="utf-8") as f:
        return json.load(f)  # type: ignore[no-any-return]

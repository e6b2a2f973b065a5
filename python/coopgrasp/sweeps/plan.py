"""What a sweep runs: parameters (grids and distributions) → the list of runs.

A parameter is a dotted path into the scenario's dict (:meth:`Scenario.to_dict`, the TOML
file's structure; list items by index: ``"robots.0.contact.mu"``) mapped to a list of values
(a grid axis) or to a distribution (:class:`Uniform`, :class:`Normal`); ``*`` stands for every
item of a list (``"robots.*.contact.mu"`` sets every robot's μ to the same value). The runs are the
Cartesian product of the grid axes (first axis slowest), repeated ``n`` times when there are
distributions; every run draws its own value of each distribution. Every value is drawn here,
in the driver, from ``numpy.random.default_rng(seed)``, and each run's noise seed
(``sensing.seed``, unless the sweep sets it) derives from ``seed`` and the run's index alone: a
run's inputs depend on neither the workers nor the chunking.

This module needs only numpy (no Dask, no pandas).
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .._errors import ScenarioError

Value = Union[bool, int, float, str]


@dataclass(frozen=True)
class Uniform:
    """Values drawn uniformly from [lo, hi]."""

    lo: float
    hi: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo <= self.hi):
            raise ValueError(f"Uniform({self.lo}, {self.hi}): needs finite lo <= hi")

    def draw(self, rng: np.random.Generator, size: int) -> List[float]:
        return [float(x) for x in rng.uniform(self.lo, self.hi, size)]


@dataclass(frozen=True)
class Normal:
    """Values drawn from a normal distribution (mean, standard deviation)."""

    mean: float
    std: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mean) and math.isfinite(self.std) and self.std >= 0):
            raise ValueError(f"Normal({self.mean}, {self.std}): needs a finite mean and std >= 0")

    def draw(self, rng: np.random.Generator, size: int) -> List[float]:
        return [float(x) for x in rng.normal(self.mean, self.std, size)]


Distribution = Union[Uniform, Normal]
Values = Union[Sequence[Value], Distribution]


@dataclass(frozen=True)
class RunSpec:
    """One run: its index in the sweep, the parameter values, and its noise seed."""

    index: int
    values: Tuple[Tuple[str, Value], ...]
    seed: int


@dataclass(frozen=True)
class Plan:
    """The runs of a sweep, in index order, and the parameters' names (columns) in order."""

    names: Tuple[str, ...]
    runs: Tuple[RunSpec, ...]

    def __len__(self) -> int:
        return len(self.runs)


def _plain(value: Any, name: str) -> Value:
    """A numpy scalar as the Python value (TOML knows bool, int, float, str)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (bool, int, float, str)):
        return value
    raise ScenarioError(f"parameter '{name}': value {value!r} is not a bool, int, float or str")


def run_seed(seed: int, index: int) -> int:
    """The noise seed of run ``index`` of a sweep seeded with ``seed`` (a TOML integer: < 2⁶³)."""
    state = np.random.SeedSequence([seed, index]).generate_state(2, np.uint64)
    return int(state[0]) & ((1 << 63) - 1)


def _resolve(tree: Any, path: str) -> List[Tuple[Any, Union[str, int]]]:
    """The containers holding the last segment of ``path`` and that segment's key in each (one
    pair, or one per list item where a segment is ``*``)."""
    parts = path.split(".")
    nodes: List[Any] = [tree]
    for depth, part in enumerate(parts):
        where = ".".join(parts[: depth + 1])
        pairs: List[Tuple[Any, Union[str, int]]] = []
        for node in nodes:
            if isinstance(node, list):
                if part == "*":
                    pairs.extend((node, i) for i in range(len(node)))
                    continue
                try:
                    key: Union[str, int] = int(part)
                except ValueError:
                    raise ScenarioError(f"parameter '{path}': '{where}' indexes a list, needs an integer or *") from None
                if not 0 <= key < len(node):  # type: ignore[operator]
                    raise ScenarioError(f"parameter '{path}': '{where}' is out of range (the list has {len(node)} items)")
            elif isinstance(node, dict):
                key = part
                if key not in node:
                    known = ", ".join(sorted(node)) or "none"
                    raise ScenarioError(f"parameter '{path}': unknown key '{where}' (known here: {known})")
            else:
                raise ScenarioError(f"parameter '{path}': '{'.'.join(parts[:depth])}' is a value, not a table or list")
            pairs.append((node, key))
        if not pairs:
            raise ScenarioError(f"parameter '{path}': '{where}' matches nothing (an empty list)")
        if depth == len(parts) - 1:
            return pairs
        nodes = [node[key] for node, key in pairs]
    raise ScenarioError(f"parameter '{path}': empty path")


def check_path(scenario: Mapping[str, Any], path: str) -> None:
    """Raises :class:`ScenarioError` naming ``path`` unless it names a key of ``scenario`` (the
    dict of :meth:`Scenario.to_dict`, which lists every key, optional ones as None)."""
    if not isinstance(path, str) or not path:
        raise ScenarioError(f"parameter {path!r}: needs a dotted path such as 'object.mass'")
    _resolve(scenario, path)


def apply(scenario: Mapping[str, Any], values: Sequence[Tuple[str, Value]]) -> Dict[str, Any]:
    """A copy of ``scenario`` with each (path, value) set."""
    tree = copy.deepcopy(dict(scenario))
    for path, value in values:
        for node, key in _resolve(tree, path):
            node[key] = value
    return tree


def build(scenario: Mapping[str, Any], params: Mapping[str, Values], n: Optional[int], seed: int) -> Plan:
    """The runs of ``params`` over ``scenario`` (a :meth:`Scenario.to_dict` dict). Raises
    :class:`ScenarioError` naming a parameter whose path is unknown or whose values are not a
    non-empty list or a distribution, and ``ValueError`` for an ``n`` that does not fit."""
    if not isinstance(params, Mapping) or not params:
        raise ScenarioError("sweep: params must map at least one dotted path to values")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= int(seed) < 1 << 63:
        raise ValueError(f"sweep: seed must be an integer in [0, 2^63), got {seed!r}")
    grid: List[Tuple[str, List[Value]]] = []
    drawn: List[Tuple[str, Distribution]] = []
    for name, values in params.items():
        check_path(scenario, name)
        if isinstance(values, (Uniform, Normal)):
            drawn.append((name, values))
        elif isinstance(values, (str, bytes)) or not isinstance(values, Sequence) and not isinstance(values, np.ndarray):
            raise ScenarioError(f"parameter '{name}': needs a list of values or a distribution (cg.Uniform, cg.Normal), got {values!r}")
        else:
            listed = [_plain(v, name) for v in values]
            if not listed:
                raise ScenarioError(f"parameter '{name}': the list of values is empty")
            grid.append((name, listed))
    if drawn:
        if n is None or isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"sweep: {len(drawn)} parameter(s) are distributions; n (samples) must be a positive integer, got {n!r}")
        repeats = int(n)
    else:
        if n is not None and n != 1:
            raise ValueError(f"sweep: n = {n!r} samples but no parameter is a distribution (grids are run once per point)")
        repeats = 1
    points = list(itertools.product(*[values for _, values in grid]))
    total = len(points) * repeats
    if total > 10_000_000:
        raise ValueError(f"sweep: {total} runs exceed the limit of 10,000,000")
    rng = np.random.default_rng(int(seed))
    samples = {name: dist.draw(rng, total) for name, dist in drawn}
    grid_names = [name for name, _ in grid]
    names = tuple(params)
    runs = []
    for index in range(total):
        point = dict(zip(grid_names, points[index % len(points)]))
        point.update({name: samples[name][index] for name, _ in drawn})
        runs.append(RunSpec(index, tuple((name, point[name]) for name in names), run_seed(int(seed), index)))
    return Plan(names, tuple(runs))


def parse_values(text: str) -> Values:
    """A command-line parameter's values: ``lo:hi:count`` (evenly spaced, both ends included),
    ``a,b,c`` (a list), ``U(lo,hi)`` / ``N(mean,std)`` (distributions) or a single value."""
    text = text.strip()
    for prefix, kind in (("U(", Uniform), ("N(", Normal)):
        if text.startswith(prefix) and text.endswith(")"):
            args = text[2:-1].split(",")
            if len(args) != 2:
                raise ValueError(f"{text!r}: {prefix}a,b) takes two numbers")
            return kind(float(args[0]), float(args[1]))  # type: ignore[return-value]
    if text.count(":") == 2:
        lo, hi, count = text.split(":")
        steps = int(count)
        if steps < 1:
            raise ValueError(f"{text!r}: lo:hi:count needs count >= 1")
        return [float(x) for x in np.linspace(float(lo), float(hi), steps)]
    return [_scalar(part) for part in text.split(",")]


def _scalar(text: str) -> Value:
    text = text.strip()
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)  # type: ignore[no-any-return]
        except ValueError:
            pass
    return text


def parse_param(text: str) -> Tuple[str, Values]:
    """``PATH=VALUES`` (see :func:`parse_values`)."""
    name, sep, values = text.partition("=")
    if not sep or not name.strip():
        raise ValueError(f"--param {text!r}: needs PATH=VALUES, e.g. robots.0.contact.mu=0.02:0.2:10")
    return name.strip(), parse_values(values)

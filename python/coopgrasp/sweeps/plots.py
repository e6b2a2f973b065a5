"""Maps of a sweep (matplotlib): outcome, tracking error and margins over two parameters, and
the planner's verdict against the plant's outcome.

``maps(df, x, y)`` returns ``{name: Figure}``; ``save_maps(df, out_dir, x, y)`` writes them as
PNG with the plotted data in the PNG's ``Description`` text chunk (JSON: the axes' values and
the cells), so that a reader or a test can see what a file shows without looking at it. A
parameter with at most 25 distinct values is an axis of its own; a sampled one (a distribution)
is cut into 10 equal bins. Several runs in one cell (other parameters, samples) are summarised:
the worst status, the mean of a figure.

Maps: ``outcome`` (the worst status per cell), ``rms_position_error`` (mm),
``max_slip`` (mm), ``required_mu_scale`` and ``max_mass_scale`` (check's margins; where the
sweep ran check), ``planner_vs_plant`` (confusion matrix of ``plan_carries`` against
``carried``, over the whole sweep).
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .runner import STATUSES

_MAX_CATEGORIES = 25
_BINS = 10


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _axis(column: Any) -> Tuple[Any, List[str]]:
    """Cell codes (one per run) and the labels of the axis."""
    import pandas as pd  # type: ignore[import-untyped]

    values = column.to_numpy()
    distinct = pd.unique(values)
    if len(distinct) <= _MAX_CATEGORIES or not np.issubdtype(np.asarray(values).dtype, np.number):
        ordered = sorted(distinct)
        codes = np.array([ordered.index(v) for v in values])
        return codes, [f"{v:.4g}" if isinstance(v, float) else str(v) for v in ordered]
    bins = pd.cut(values.astype(float), _BINS)
    return np.asarray(bins.codes), [f"{iv.mid:.4g}" for iv in bins.categories]


def parameters(df: Any) -> List[str]:
    """The parameter columns of a sweep's frame (between ``index`` and ``status``)."""
    names = list(df.columns)
    return names[names.index("index") + 1 : names.index("status")]


def _cells(df: Any, x: str, y: str, reduce: Any) -> Tuple[Any, List[str], List[str]]:
    xs, x_labels = _axis(df[x])
    ys, y_labels = _axis(df[y])
    grid = np.full((len(y_labels), len(x_labels)), np.nan)
    for j in range(len(y_labels)):
        for i in range(len(x_labels)):
            mask = (xs == i) & (ys == j)
            if mask.any():
                grid[j, i] = reduce(df[mask])
    return grid, x_labels, y_labels


def _heatmap(plt: Any, grid: Any, x: str, y: str, x_labels: List[str], y_labels: List[str], title: str, cmap: str, label: str, fmt: str) -> Any:
    fig, ax = plt.subplots(figsize=(1.0 + 0.6 * len(x_labels) + 2, 1.0 + 0.45 * len(y_labels) + 1.2))
    image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap)
    for (j, i), v in np.ndenumerate(grid):
        if np.isfinite(v):
            ax.text(i, j, format(v, fmt), ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(x_labels)), x_labels, rotation=45, fontsize=8)
    ax.set_yticks(range(len(y_labels)), y_labels, fontsize=8)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(title)
    fig.colorbar(image, ax=ax, label=label)
    fig.tight_layout()
    return fig


def _worst(cell: Any) -> float:
    return float(max(STATUSES.index(s) for s in cell["status"]))


def maps(df: Any, x: Optional[str] = None, y: Optional[str] = None) -> Dict[str, Tuple[Any, Dict[str, Any]]]:
    """``{name: (Figure, data)}`` for a sweep's frame over parameters ``x`` and ``y`` (default:
    the first two parameters; with one parameter, ``y`` is the run index)."""
    plt = _plt()
    params = parameters(df)
    if not params:
        raise ValueError("plot-sweep: the frame has no parameter columns")
    x = x or params[0]
    y = y or (params[1] if len(params) > 1 else "index")
    for name in (x, y):
        if name not in df.columns:
            raise ValueError(f"plot-sweep: no column '{name}' (parameters: {', '.join(params)})")
    out: Dict[str, Tuple[Any, Dict[str, Any]]] = {}

    grid, xl, yl = _cells(df, x, y, _worst)
    fig, ax = plt.subplots(figsize=(1.0 + 0.6 * len(xl) + 2, 1.0 + 0.45 * len(yl) + 1.2))
    cmap = plt.get_cmap("RdYlGn_r", len(STATUSES))
    image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(STATUSES) - 0.5)
    ax.set_xticks(range(len(xl)), xl, rotation=45, fontsize=8)
    ax.set_yticks(range(len(yl)), yl, fontsize=8)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title("outcome (worst status per cell)")
    bar = fig.colorbar(image, ax=ax, ticks=range(len(STATUSES)))
    bar.ax.set_yticklabels(list(STATUSES))
    fig.tight_layout()
    cells = [[None if not np.isfinite(v) else STATUSES[int(v)] for v in row] for row in grid]
    out["outcome"] = (fig, {"x": x, "y": y, "x_values": xl, "y_values": yl, "cells": cells})

    figures = [
        ("rms_position_error", 1e3, "tracking RMS position error (mm, mean per cell)", "mm", "viridis", ".3g"),
        ("max_slip", 1e3, "max slip at one contact (mm, mean per cell)", "mm", "magma", ".3g"),
        ("required_mu_scale", 1.0, "check: factor on μ the plan needs (mean per cell)", "scale", "coolwarm", ".2f"),
        ("max_mass_scale", 1.0, "check: factor on the mass the plan tolerates (mean per cell)", "scale", "coolwarm_r", ".2f"),
    ]
    for column, scale, title, label, cmap_name, fmt in figures:
        if column not in df.columns or not df[column].notna().any():
            continue
        grid, xl, yl = _cells(df, x, y, lambda c, col=column: float(np.nanmean(c[col].to_numpy(dtype=float, na_value=np.nan))) * scale if c[col].notna().any() else np.nan)
        fig = _heatmap(plt, grid, x, y, xl, yl, title, cmap_name, label, fmt)
        out[column] = (fig, {"x": x, "y": y, "x_values": xl, "y_values": yl, "cells": [[None if not np.isfinite(v) else float(v) for v in row] for row in grid]})

    known = df[df["plan_carries"].notna() & df["carried"].notna()]
    if len(known):
        matrix = np.zeros((2, 2), dtype=int)
        for predicted, actual in zip(known["plan_carries"], known["carried"]):
            matrix[int(bool(predicted)), int(bool(actual))] += 1
        fig, ax = plt.subplots(figsize=(4.6, 4.0))
        ax.imshow(matrix, cmap="Blues")
        for (j, i), v in np.ndenumerate(matrix):
            ax.text(i, j, str(v), ha="center", va="center", fontsize=12)
        ax.set_xticks([0, 1], ["not carried", "carried"])
        ax.set_yticks([0, 1], ["predicts not", "predicts carried"])
        ax.set_xlabel("plant outcome")
        ax.set_ylabel("planner verdict (check)")
        agree = int(matrix[0, 0] + matrix[1, 1])
        ax.set_title(f"planner vs plant: {agree}/{matrix.sum()} agree")
        fig.tight_layout()
        out["planner_vs_plant"] = (fig, {"rows": ["predicts not", "predicts carried"], "columns": ["not carried", "carried"], "counts": matrix.tolist()})
    return out


def save_maps(df: Any, out_dir: "str | os.PathLike[str]", x: Optional[str] = None, y: Optional[str] = None, dpi: int = 110) -> List[str]:
    """Writes every map as ``<out_dir>/<name>.png``; returns the paths."""
    plt = _plt()
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for name, (fig, data) in maps(df, x, y).items():
        path = os.path.join(out_dir, f"{name}.png")
        fig.savefig(path, dpi=dpi, metadata={"Title": name, "Description": json.dumps(data)})
        plt.close(fig)
        paths.append(path)
    return paths

"""Figures of a design study: quantities against each parameter, and a map of the
stability threshold over two parameters."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from matplotlib.colors import LogNorm, Normalize  # noqa: E402

from ..fileio import atomic_path  # noqa: E402
from ..studies.summary import LOG_SPAN  # noqa: E402

#: Most quantities (rows) and parameters (columns) drawn in one overview.
MAX_ROWS, MAX_COLUMNS = 8, 4


def _is_log(values: np.ndarray) -> bool:
    """Drawn on a log scale: positive and spanning more than :data:`LOG_SPAN`."""
    return bool(values.size and np.all(values > 0) and values.max() / values.min() > LOG_SPAN)


def _norm(values: np.ndarray):
    return LogNorm(values.min(), values.max()) if _is_log(values) else \
        Normalize(values.min(), values.max())


def _label(name: str, units: dict[str, str]) -> str:
    unit = units.get(name, "")
    return f"{name} [{unit}]" if unit else name


def quantities_overview(columns: dict[str, np.ndarray], parameters, quantities,
                        units: dict[str, str], path: str | Path, title: str = "") -> Path:
    """Each quantity (row) against each numeric parameter (column), one point a
    successful variant, the others coloured by the remaining parameters' first."""
    parameters = [p for p in parameters
                  if np.issubdtype(np.asarray(columns[p]).dtype, np.number)][:MAX_COLUMNS]
    quantities = list(quantities)[:MAX_ROWS]
    rows, cols = max(len(quantities), 1), max(len(parameters), 1)
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols + 1.2, 2.2 * rows + 0.8),
                             squeeze=False, sharex="col", layout="constrained")
    for j, p in enumerate(parameters):
        x = np.asarray(columns[p], float)
        others = [o for o in parameters if o != p]
        colour = np.asarray(columns[others[0]], float) if others else None
        norm = _norm(colour) if colour is not None and colour.size else None
        for i, q in enumerate(quantities):
            ax = axes[i, j]
            y = np.asarray(columns[q], float)
            points = ax.scatter(x, y, c=colour, s=14, cmap="viridis", norm=norm)
            if _is_log(x):
                ax.set_xscale("log")
            if j == 0:
                ax.set_ylabel(_label(q, units), fontsize=8)
            if i == rows - 1:
                ax.set_xlabel(_label(p, units), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        if colour is not None and np.ptp(colour) > 0:
            fig.colorbar(points, ax=axes[:, j], shrink=0.4, aspect=40,
                         location="top").set_label(f"colour: {others[0]}", fontsize=7)
    if title:
        fig.suptitle(title)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)


def threshold_map(columns: dict[str, np.ndarray], x: str, y: str, units: dict[str, str],
                  path: str | Path, failed: dict[str, np.ndarray] | None = None,
                  title: str = "") -> Path:
    """The stability threshold over two parameters, one marker a variant: colour the
    threshold, open circles stable up to ``speed.max``, red crosses failed variants."""
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    xs, ys = np.asarray(columns[x], float), np.asarray(columns[y], float)
    t = np.asarray(columns["stability_threshold"], float)
    finite = np.isfinite(t)
    if finite.any():
        points = ax.scatter(xs[finite], ys[finite], c=t[finite], s=90, cmap="plasma",
                            edgecolors="k", linewidths=0.4)
        fig.colorbar(points, ax=ax).set_label(_label("stability_threshold", units))
    if (~finite).any():
        ax.scatter(xs[~finite], ys[~finite], s=90, facecolors="none", edgecolors="k",
                   label="stable up to speed.max")
    if failed is not None and len(failed[x]):
        ax.scatter(np.asarray(failed[x], float), np.asarray(failed[y], float), marker="x",
                   color="red", s=60, label="failed variant")
    if ax.get_legend_handles_labels()[1]:
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(_label(x, units))
    ax.set_ylabel(_label(y, units))
    if _is_log(xs):
        ax.set_xscale("log")
    if _is_log(ys):
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.set_title(title or "stability threshold")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)

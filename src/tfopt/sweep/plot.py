"""The summary figure of a sweep: cost over its axes."""

from __future__ import annotations

import json
from pathlib import Path

from tfopt.io import save_png
from tfopt.sweep.spec import Sweep, _kind


def _label(value) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def _scale(values):
    """Plot positions of an axis's values: numbers as they are, others 0, 1, ... labelled."""
    if all(_kind(v) == "number" for v in values):
        return float, None
    labels = list(dict.fromkeys(_label(v) for v in values))
    return (lambda v: float(labels.index(_label(v)))), labels


def plot_sweep(sweep: Sweep, table, path: str | Path) -> None:
    """Draw cost against the first axis to a PNG.

    A line per value of the second axis for a grid, with a heatmap of cost over the first
    two axes beside it; one line for a zip; a scatter coloured by the second axis for random
    samples. Further grid axes are held at their first value; failed scenarios are left out
    (grey cells in the heatmap).
    """
    import matplotlib.pyplot as plt
    import numpy as np

    rows = table.to_pylist()
    a = sweep.axes[0]
    b = sweep.axes[1] if len(sweep.axes) > 1 else None
    held = {}
    if sweep.mode == "grid" and len(sweep.axes) > 2:
        held = {k: sweep.points[0][k] for k in sweep.axes[2:]}
        rows = [r for r in rows if all(r[k] == v for k, v in held.items())]
    costs = np.array([np.nan if r["cost"] is None else r["cost"] for r in rows])
    heatmap = sweep.mode == "grid" and b is not None
    fig, axs = plt.subplots(1, 2 if heatmap else 1, figsize=(12 if heatmap else 7, 4.8),
                            squeeze=False)
    ax = axs[0, 0]
    to_x, x_labels = _scale([p[a] for p in sweep.points])
    xs = np.array([to_x(r[a]) for r in rows])
    if sweep.mode == "random" and b is not None:
        to_c, c_labels = _scale([p[b] for p in sweep.points])
        dots = ax.scatter(xs, costs, c=[to_c(r[b]) for r in rows], s=14, cmap="viridis")
        bar = fig.colorbar(dots, ax=ax, label=b)
        if c_labels is not None:
            bar.set_ticks(range(len(c_labels)), labels=c_labels)
    elif sweep.mode == "random":
        ax.scatter(xs, costs, s=14)
    elif sweep.mode == "grid" and b is not None:
        for value in dict.fromkeys(_label(p[b]) for p in sweep.points):
            members = [k for k, r in enumerate(rows) if _label(r[b]) == value]
            order = sorted(members, key=lambda k: xs[k])
            ax.plot(xs[order], costs[order], marker="o", label=f"{b} = {value}")
        ax.legend(fontsize="small")
    else:
        order = np.argsort(xs, kind="stable")
        ax.plot(xs[order], costs[order], marker="o")
    if x_labels is not None:
        ax.set_xticks(range(len(x_labels)), labels=x_labels)
    ax.set_xlabel(a if b is None or sweep.mode != "zip" else f"{a} (with {b})")
    ax.set_ylabel("cost J")
    ax.grid(alpha=0.3)
    if heatmap:
        ax = axs[0, 1]
        a_values = list(dict.fromkeys(_label(p[a]) for p in sweep.points))
        b_values = list(dict.fromkeys(_label(p[b]) for p in sweep.points))
        grid = np.full((len(b_values), len(a_values)), np.nan)
        for r, c in zip(rows, costs, strict=True):
            grid[b_values.index(_label(r[b])), a_values.index(_label(r[a]))] = c
        image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto",
                          cmap=plt.colormaps["viridis"].with_extremes(bad="0.85"))
        fig.colorbar(image, ax=ax, label="cost J")
        if grid.size <= 150:
            for (j, k), c in np.ndenumerate(grid):
                ax.text(k, j, "failed" if np.isnan(c) else f"{c:.5g}", ha="center",
                        va="center", fontsize="small", color="k" if np.isnan(c) else "w")
        ax.set_xticks(range(len(a_values)), labels=a_values)
        ax.set_yticks(range(len(b_values)), labels=b_values)
        ax.set_xlabel(a)
        ax.set_ylabel(b)
    title = f"{sweep.path.name}: cost over {len(rows)} scenarios"
    if held:
        title += " with " + ", ".join(f"{k} = {_label(v)}" for k, v in held.items())
    failed = int(np.isnan(costs).sum())
    if failed:
        title += f" ({failed} failed, not drawn)"
    fig.suptitle(title)
    fig.tight_layout()
    save_png(fig, path, 110)

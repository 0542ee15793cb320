"""Pictures in the paper's style: maps with paths (Figure 4) and learning curves (Figures 5-6).

Figures are made with matplotlib's object API (``Figure`` and the Agg canvas), so drawing them
changes no global matplotlib state (no backend switch, no pyplot figure manager).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from usv_rl.maps import Map

PATH_COLORS = {
    "ddpg": "red",
    "a2c": "blue",
    "td3": "purple",
    "sac": "saddlebrown",
    "ppo": "teal",
    "astar": "darkorange",
    "shortest": "gray",
}


def plot_paths(
    m: Map,
    paths: Mapping[str, np.ndarray],
    *,
    colors: Mapping[str, str] | None = None,
    title: str | None = None,
    ax=None,
) -> Figure:
    """The map (obstacles black, start red triangle, goal green star) with labelled paths [T, 2]."""
    colors = {**PATH_COLORS, **(colors or {})}
    if ax is None:
        fig = Figure(figsize=(6, 6))
        ax = fig.subplots()
    else:
        fig = ax.figure
    width, height = m.size
    for x_min, y_min, x_max, y_max in m.obstacles:
        ax.add_patch(Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, color="black"))
    for i, (label, path) in enumerate(paths.items()):
        path = np.asarray(path, dtype=float)
        color = colors.get(label, f"C{i}")
        ax.plot(path[:, 0], path[:, 1], "-", color=color, lw=1.6, label=label)
    ax.plot(*m.start, marker="^", color="red", ms=11, ls="none", label="start")
    ax.plot(*m.goal, marker="*", color="green", ms=15, ls="none", label="goal")
    ax.set_xlim(0, width)
    ax.set_ylim(0, height)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x (cells of {m.cell_size_m:g} m)")
    ax.set_ylabel("y (cells)")
    ax.set_title(title or (m.name or "map"))
    ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    return fig


def plot_curves(
    curves: Mapping[str, Sequence[np.ndarray]],
    *,
    xlabel: str,
    ylabel: str,
    title: str = "",
    smooth: int = 0,
    x: Mapping[str, np.ndarray] | None = None,
) -> Figure:
    """Mean over seeds with a min-max band per label; optional moving-average smoothing."""
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    for i, (label, runs) in enumerate(curves.items()):
        runs = [np.asarray(r, dtype=float) for r in runs if len(r)]
        if not runs:
            continue
        length = min(len(r) for r in runs)
        stack = np.stack([r[:length] for r in runs])
        xs = np.asarray(x[label])[:length] if x and label in x else np.arange(1, length + 1)
        color = PATH_COLORS.get(label, f"C{i}")
        mean = stack.mean(0)
        if smooth > 1 and length >= smooth:
            ax.plot(xs, mean, color=color, alpha=0.25, lw=0.8)
            kernel = np.ones(smooth) / smooth
            smoothed = np.convolve(mean, kernel, mode="valid")
            ax.plot(xs[smooth - 1 :], smoothed, color=color, lw=1.8, label=f"{label} (smoothed)")
        else:
            ax.plot(xs, mean, color=color, lw=1.6, label=label)
        if len(runs) > 1:
            ax.fill_between(xs, stack.min(0), stack.max(0), color=color, alpha=0.15)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def save_png(fig: Figure, path: str | Path) -> Path:
    """Write the figure as a PNG (creating folders)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def figure_to_rgb(fig: Figure) -> np.ndarray:
    """The rendered figure as an RGB uint8 array [H, W, 3]."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()

"""Pictures in the paper's style: maps with paths (Figure 4) and learning curves (Figures 5-6).

Figures are made with matplotlib's object API (``Figure`` and the Agg canvas), so drawing them
changes no global matplotlib state (no backend switch, no pyplot figure manager).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from usv_rl.dynamics import RANGE_FIELDS, Fossen3DOFParams, fixed_flows
from usv_rl.fields import as_schema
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


FLOW_COLORS = {"current": "steelblue", "wind": "silver"}


def flows_of(env_cfg: Any) -> dict[str, tuple[float, float]]:
    """The env's fixed current and wind (world frame, m/s) by name, for :func:`plot_paths`:
    none for the kinematic or calm model; a flow drawn per episode is left out."""
    if env_cfg is None or env_cfg["dynamics"] != "fossen3dof":
        return {}
    p = as_schema(env_cfg["fossen"], Fossen3DOFParams, "env.fossen")
    if not p.disturbances:
        return {}
    current, wind = (f[0].tolist() for f in fixed_flows(p, torch.zeros(1, 2)))
    flows = {"current": tuple(current), "wind": tuple(wind)}
    drawn = {
        name
        for name in flows
        if any(getattr(p, field) is not None for field in RANGE_FIELDS if field.startswith(name))
    }
    return {n: v for n, v in flows.items() if n not in drawn and np.hypot(*v) > 0}


def _draw_flows(ax, flows: Mapping[str, tuple[float, float]], width: float, height: float):
    """Each uniform flow as a grid of arrows under the paths, its speed in the legend."""
    for k, (name, (vx, vy)) in enumerate(flows.items()):
        speed = float(np.hypot(vx, vy))
        offset = (k + 0.5) / (len(flows) + 0.5) / 6.0  # the grids side by side, not on top
        xs, ys = np.meshgrid(
            (np.arange(6) / 6.0 + offset) * width, (np.arange(6) / 6.0 + offset) * height
        )
        length = 0.06 * min(width, height)  # every arrow one length: the legend gives speeds
        ax.quiver(
            xs, ys, np.full_like(xs, vx / speed * length), np.full_like(ys, vy / speed * length),
            angles="xy", scale_units="xy", scale=1.0, color=FLOW_COLORS.get(name, "gray"),
            width=0.004, zorder=0, label=f"{name} {speed:g} m/s",
        )  # fmt: skip


def plot_paths(
    m: Map,
    paths: Mapping[str, np.ndarray],
    *,
    colors: Mapping[str, str] | None = None,
    title: str | None = None,
    ax=None,
    flows: Mapping[str, tuple[float, float]] | None = None,
) -> Figure:
    """The map (obstacles black, start red triangle, goal green star) with labelled paths [T, 2];
    ``flows`` (:func:`flows_of`): the current and wind drawn as arrows on the map. With ``ax``,
    a panel drawn on it, its figure left for the caller to lay out."""
    colors = {**PATH_COLORS, **(colors or {})}
    own_figure = ax is None  # a panel of someone else's figure: that figure lays itself out
    if own_figure:  # the map square, its legend to the right of it, where it hides nothing
        fig = Figure(figsize=(7.8, 6))
        ax = fig.subplots()
    else:
        fig = ax.figure
    width, height = m.size
    if flows:
        _draw_flows(ax, flows, width, height)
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
    if own_figure:
        _legend_beside(ax)
        fig.tight_layout()
    else:
        ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
    return fig


def _legend_beside(ax) -> None:
    """The axes' legend to the right of the map, outside it, so that it covers no obstacle."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8)


def plot_path_grid(
    maps: Sequence[Map],
    paths: Sequence[np.ndarray | Mapping[str, np.ndarray]],
    titles: Sequence[str],
    *,
    marks: Sequence[np.ndarray | None] | None = None,
    label: str = "path",
    suptitle: str | None = None,
    flows: Mapping[str, tuple[float, float]] | None = None,
    max_panels: int = 20,
    cols: int = 5,
) -> Figure:
    """One small :func:`plot_paths` panel per map (the first ``max_panels``), each with its path
    [T, 2] (or several, as a label -> path mapping, with one legend below the panels) and title;
    ``marks``: a point [2] to cross out in red on a panel (a first touch); ``flows`` as
    :func:`plot_paths` draws them, on every panel."""
    n = min(len(maps), max_panels)
    cols = min(cols, n)
    rows = -(-n // cols)
    fig = Figure(figsize=(3 * cols, 3 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    legend = None  # several paths a panel: one legend for the figure, below the panels
    for i in range(n):
        drawn = paths[i] if isinstance(paths[i], Mapping) else {label: paths[i]}
        plot_paths(maps[i], drawn, ax=axes[i], title=titles[i], flows=flows)
        if marks is not None and marks[i] is not None:
            axes[i].plot(*marks[i], "x", color="red", ms=12, mew=3)
        if i == 0 and len(drawn) > 1:
            legend = axes[0].get_legend_handles_labels()
        axes[i].legend().remove()
        axes[i].set_xlabel("")
        axes[i].set_ylabel("")
    for ax in axes[n:]:
        ax.set_visible(False)
    if suptitle:
        fig.suptitle(suptitle)
    strip = 0.35 / (3 * rows)  # 0.35 in of the figure's height, for the title or the legend
    if legend is not None:
        fig.legend(*legend, loc="lower center", ncol=len(legend[1]), fontsize="small")
    if suptitle or legend is not None:
        fig.tight_layout(rect=(0, strip if legend else 0, 1, 1 - strip if suptitle else 1))
    else:
        fig.tight_layout()
    return fig


def plot_encounter(
    m: Map,
    tracks: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
    *,
    title: str | None = None,
) -> Figure:
    """One traffic episode per method: ``tracks`` maps a label to the own ship's track [T, 2],
    the target ships' tracks [T, S, 2] and their mask [S]. The own tracks are drawn as
    :func:`plot_paths` draws paths, the targets grey with an arrow at their last position, and
    each method's closest point of approach to each target as a dotted line between the two
    positions of that step, labelled with the distance (cells)."""
    fig = plot_paths(m, {label: own for label, (own, _, _) in tracks.items()}, title=title)
    ax = fig.axes[0]
    # the targets as the longest episode saw them (they sail on after a shorter one ended)
    _, ships, mask = max(tracks.values(), key=lambda t: len(t[1]))
    ships = np.asarray(ships, dtype=float)
    for s in np.flatnonzero(mask):
        track = ships[:, s]
        ax.plot(track[:, 0], track[:, 1], "--", color="0.45", lw=1.2)
        if len(track) > 1:
            ax.annotate(
                "", xy=track[-1], xytext=track[-2],
                arrowprops={"arrowstyle": "->", "color": "0.45", "lw": 1.2},
            )  # fmt: skip
        ax.annotate(f"T{s + 1}", track[0], fontsize=8, color="0.3")
    for i, (own, ships, mask) in enumerate(tracks.values()):
        own, ships = np.asarray(own, dtype=float), np.asarray(ships, dtype=float)
        for s in np.flatnonzero(mask):
            track = ships[:, s]
            distance = np.linalg.norm(track - own, axis=-1)
            c = int(np.argmin(distance))
            ax.plot([own[c, 0], track[c, 0]], [own[c, 1], track[c, 1]], ":", color=f"C{i}",
                    marker="x", ms=6)  # fmt: skip
            ax.annotate(f"{distance[c]:.1f}", own[c], fontsize=7, color=f"C{i}",
                        xytext=(4, -10), textcoords="offset points")  # fmt: skip
    ax.plot([], [], "--", color="0.45", label="target ships")
    ax.plot([], [], ":x", color="0.2", label="closest approach (cells)")
    _legend_beside(ax)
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

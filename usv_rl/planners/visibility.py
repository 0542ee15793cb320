"""Exact shortest path for a point boat among inflated rectangles: visibility graph + Dijkstra.

Free space is the map [0, W] x [0, H] minus the *open* interiors of the obstacle rectangles
inflated by the clearance, i.e. every point whose (box) clearance is >= the requested one.
Touching a rectangle's edge or corner, or running along an edge, is allowed; crossing its
interior is not. Shortest paths in such a domain bend only at rectangle corners, so the graph
over start, goal and the free corners gives the exact optimum.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from usv_rl.errors import UsvConfigError
from usv_rl.maps import Map

# Geometric tolerance in cells: overlaps shorter than this count as touching.
GEOM_EPS = 1e-9
# Largest number of (segment, rectangle) pairs tested in one vectorised chunk.
CHUNK_PAIRS = 2_000_000


def path_length(path: np.ndarray) -> float:
    """Total Euclidean length of a polyline [K, 2] in cells."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 2:
        return 0.0
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


def inflated_obstacles(m: Map, clearance: float) -> np.ndarray:
    """Obstacle rectangles grown by `clearance` on every side, float64 [R, 4]."""
    rects = np.asarray(m.obstacles, dtype=np.float64).reshape(-1, 4)
    return rects + np.array([-clearance, -clearance, clearance, clearance])


def segments_clear(p0: np.ndarray, p1: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Bool [P]: True when segment p0[k]-p1[k] misses the open interior of every rectangle."""
    p0 = np.asarray(p0, dtype=np.float64).reshape(-1, 2)
    p1 = np.asarray(p1, dtype=np.float64).reshape(-1, 2)
    if len(rects) == 0:
        return np.ones(len(p0), dtype=bool)
    step = max(1, CHUNK_PAIRS // len(rects))
    parts = [
        _chunk_clear(p0[i : i + step], p1[i : i + step], rects) for i in range(0, len(p0), step)
    ]
    return np.concatenate(parts) if parts else np.ones(0, dtype=bool)


def _chunk_clear(p0: np.ndarray, p1: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Liang-Barsky clipping of P segments against R open rectangles, all pairs at once."""
    delta = p1 - p0
    length = np.hypot(delta[:, 0], delta[:, 1])
    t_in = np.zeros((len(p0), len(rects)))
    t_out = np.ones((len(p0), len(rects)))
    for axis in (0, 1):
        lo, hi = rects[None, :, axis], rects[None, :, axis + 2]
        origin, d = p0[:, axis, None], delta[:, axis, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_lo, t_hi = (lo - origin) / d, (hi - origin) / d
        enter, leave = np.minimum(t_lo, t_hi), np.maximum(t_lo, t_hi)
        # A segment parallel to this axis' slab lies strictly inside it or never enters it.
        inside = (origin > lo + GEOM_EPS) & (origin < hi - GEOM_EPS)
        parallel = d == 0.0
        enter = np.where(parallel, np.where(inside, -np.inf, np.inf), enter)
        leave = np.where(parallel, np.where(inside, np.inf, -np.inf), leave)
        t_in = np.maximum(t_in, enter)
        t_out = np.minimum(t_out, leave)
    hits = (t_out - t_in) * length[:, None] > GEOM_EPS
    return ~hits.any(axis=1)


def points_in_interiors(points: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Bool [P]: True when the point lies strictly inside some rectangle (beyond GEOM_EPS)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    x, y = points[:, 0, None], points[:, 1, None]
    inside = (
        (x > rects[None, :, 0] + GEOM_EPS)
        & (x < rects[None, :, 2] - GEOM_EPS)
        & (y > rects[None, :, 1] + GEOM_EPS)
        & (y < rects[None, :, 3] - GEOM_EPS)
    )
    return inside.any(axis=1)


def _check_endpoint(m: Map, key: str, point: np.ndarray, rects: np.ndarray, clearance: float):
    """Raise when a start/goal point is off the map or inside an inflated rectangle."""
    width, height = m.size
    value = f"[{point[0]:g}, {point[1]:g}]"
    if not (0.0 <= point[0] <= width and 0.0 <= point[1] <= height):
        raise UsvConfigError(f"map.{key}: {value} is outside the {width}x{height} map")
    if points_in_interiors(point, rects)[0]:
        raise UsvConfigError(
            f"map.{key}: {value} is inside an obstacle inflated by clearance {clearance:g}"
        )


def _graph_nodes(m: Map, rects: np.ndarray) -> np.ndarray:
    """Start, goal, then the distinct inflated corners on the map and outside other interiors."""
    width, height = m.size
    x_min, y_min, x_max, y_max = rects.T
    corners = np.stack(
        [
            np.stack([x_min, y_min], axis=1),
            np.stack([x_max, y_min], axis=1),
            np.stack([x_max, y_max], axis=1),
            np.stack([x_min, y_max], axis=1),
        ],
        axis=1,
    ).reshape(-1, 2)
    on_map = (
        (corners[:, 0] >= -GEOM_EPS)
        & (corners[:, 0] <= width + GEOM_EPS)
        & (corners[:, 1] >= -GEOM_EPS)
        & (corners[:, 1] <= height + GEOM_EPS)
    )
    corners = corners[on_map & ~points_in_interiors(corners, rects)]
    nodes = np.concatenate([np.array([m.start, m.goal], dtype=np.float64), corners])
    # Drop repeated points (touching rectangles, start on a corner): no zero-length edges.
    # np.unique keeps each point's first occurrence; start and goal (rows 0, 1) always stay.
    _, first = np.unique(nodes.round(12), axis=0, return_index=True)
    return nodes[np.union1d(first, [0, 1])]


def visibility_graph(m: Map, clearance: float) -> tuple[np.ndarray, scipy.sparse.csr_matrix]:
    """Nodes [V, 2] (start, goal, free corners) and the symmetric graph of clear edges."""
    rects = inflated_obstacles(m, clearance)
    nodes = _graph_nodes(m, rects)
    rows, cols = np.triu_indices(len(nodes), k=1)
    clear = segments_clear(nodes[rows], nodes[cols], rects)
    rows, cols = rows[clear], cols[clear]
    weights = np.hypot(*(nodes[rows] - nodes[cols]).T)
    graph = scipy.sparse.csr_matrix((weights, (rows, cols)), shape=(len(nodes), len(nodes)))
    return nodes, graph


def shortest_path(m: Map, clearance: float) -> np.ndarray:
    """Exact shortest start-goal path [K, 2] (cells) avoiding the inflated rectangle interiors."""
    rects = inflated_obstacles(m, clearance)
    start = np.asarray(m.start, dtype=np.float64)
    goal = np.asarray(m.goal, dtype=np.float64)
    _check_endpoint(m, "start", start, rects, clearance)
    _check_endpoint(m, "goal", goal, rects, clearance)
    if np.array_equal(start, goal):
        return np.stack([start, goal])
    nodes, graph = visibility_graph(m, clearance)
    dist, pred = scipy.sparse.csgraph.dijkstra(
        graph, directed=False, indices=0, return_predecessors=True
    )
    if not math.isfinite(dist[1]):
        raise UsvConfigError(
            f"map.goal: [{goal[0]:g}, {goal[1]:g}] is unreachable from start "
            f"[{start[0]:g}, {start[1]:g}] at clearance {clearance:g}"
        )
    order = [1]
    while order[-1] != 0:
        order.append(int(pred[order[-1]]))
    return nodes[order[::-1]].copy()


def shortest_path_length_m(m: Map, clearance: float) -> float:
    """The exact shortest obstacle-free path length (metres): the lower bound every planner and
    learner is judged against."""
    return path_length(shortest_path(m, clearance)) * m.cell_size_m

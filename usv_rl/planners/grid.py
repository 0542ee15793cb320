"""Grid planners on the occupancy grid: optimal 8-connected search and any-angle Lazy Theta*.

Cells are indexed `[i, j]` with centre `(i + 0.5, j + 0.5)`; flat index `i * H + j`. Moves go to
the 8 neighbours with cost 1 (straight) or sqrt(2) (diagonal); a diagonal move needs both
orthogonally adjacent cells free (no corner cutting). Both planners return waypoints from the
exact start point to the exact goal point.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from usv_rl.errors import UsvConfigError
from usv_rl.maps import Map, occupancy_grid
from usv_rl.planners.visibility import GEOM_EPS, inflated_obstacles, shortest_path

SQRT2 = math.sqrt(2.0)
# The 8 moves (di, dj), ordered by flat-index offset so every CSR row has sorted columns.
MOVES = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
# Smallest first Dijkstra cut-off on the reduced costs (cells).
FIRST_LIMIT_CELLS = 8.0
# Slack per waypoint of the continuous shortest path when guessing the cut-off (cells).
BEND_SLACK_CELLS = 2.0
# Growth of the cut-off after a search that stopped short of the goal.
LIMIT_GROWTH = 2.0


@dataclass(frozen=True)
class GridGraph:
    """The 8-connected, no-corner-cutting move graph of one map's occupancy grid."""

    free: np.ndarray  # bool [W, H]
    moves: scipy.sparse.csr_matrix  # [W*H, W*H] move costs 1 / sqrt(2)
    tails: np.ndarray  # int64 [E]: source cell of each stored move (CSR row)
    heads: np.ndarray  # int64 [E]: target cell of each stored move (CSR column)
    clearance: float


def grid_graph(m: Map, clearance: float) -> GridGraph:
    """Occupancy grid plus its move graph, built with vectorised numpy (CSR, no sorting)."""
    free = ~occupancy_grid(m, clearance)
    width, height = free.shape
    # Pad with a blocked border so every neighbour lookup is a plain slice.
    padded = np.zeros((width + 2, height + 2), dtype=bool)
    padded[1:-1, 1:-1] = free

    def shifted(di: int, dj: int) -> np.ndarray:
        return padded[1 + di : 1 + di + width, 1 + dj : 1 + dj + height]

    valid = np.empty((width, height, len(MOVES)), dtype=bool)
    for k, (di, dj) in enumerate(MOVES):
        ok = free & shifted(di, dj)
        if di and dj:
            ok &= shifted(di, 0) & shifted(0, dj)
        valid[:, :, k] = ok
    offsets = np.array([di * height + dj for di, dj in MOVES])
    costs = np.array([SQRT2 if di and dj else 1.0 for di, dj in MOVES])
    n_cells = width * height
    # Row-major positions of the valid (cell, move) pairs, sorted by cell, then column; there
    # are exactly 8 moves, so the cell is position >> 3 and the move is position & 7.
    position = np.flatnonzero(valid)
    tails, move = position >> 3, position & 7
    heads = tails + offsets[move]
    data = costs[move]
    indptr = np.zeros(n_cells + 1, dtype=np.int64)
    np.cumsum(np.bincount(tails, minlength=n_cells), out=indptr[1:])
    moves = scipy.sparse.csr_matrix((data, heads, indptr), shape=(n_cells, n_cells))
    return GridGraph(free=free, moves=moves, tails=tails, heads=heads, clearance=float(clearance))


def _graph_for(m: Map, clearance: float, graph: GridGraph | None) -> GridGraph:
    """The given prebuilt graph after a consistency check, or a freshly built one."""
    if graph is None:
        return grid_graph(m, clearance)
    if graph.clearance != clearance or graph.free.shape != tuple(m.size):
        raise ValueError(
            f"graph was built for clearance {graph.clearance:g} on a {graph.free.shape} grid, "
            f"not clearance {clearance:g} on {tuple(m.size)}"
        )
    return graph


def _fmt(point: tuple[float, float]) -> str:
    """Point as `[x, y]` for messages."""
    return f"[{point[0]:g}, {point[1]:g}]"


def _endpoint_cells(m: Map, graph: GridGraph) -> tuple[int, int]:
    """Flat indices of the start and goal cells; errors when off the map or blocked."""
    width, height = graph.free.shape
    cells = []
    for key, point in (("start", m.start), ("goal", m.goal)):
        i, j = math.floor(point[0]), math.floor(point[1])
        if not (0 <= i < width and 0 <= j < height):
            raise UsvConfigError(f"map.{key}: {_fmt(point)} is outside the {width}x{height} grid")
        if not graph.free[i, j]:
            raise UsvConfigError(
                f"map.{key}: {_fmt(point)} lies in blocked grid cell ({i}, {j}) "
                f"at clearance {graph.clearance:g}"
            )
        cells.append(i * height + j)
    return cells[0], cells[1]


def _unreachable(m: Map, clearance: float) -> UsvConfigError:
    """The error for a goal the planner cannot reach."""
    return UsvConfigError(
        f"map.goal: {_fmt(m.goal)} is unreachable from start {_fmt(m.start)} "
        f"at clearance {clearance:g}"
    )


def _octile_to(cell: int, height: int, n_cells: int) -> np.ndarray:
    """Octile distance [W*H] from every cell to `cell` (exact 8-connected free-space length)."""
    ij = np.arange(n_cells)
    di = np.abs(ij // height - cell // height)
    dj = np.abs(ij % height - cell % height)
    return np.maximum(di, dj) + (SQRT2 - 1.0) * np.minimum(di, dj)


def _first_limit(m: Map, clearance: float, h_start: float) -> float:
    """Guess of the detour over h(start): octile length of the exact continuous path + slack."""
    try:
        path = shortest_path(m, clearance)
    except UsvConfigError:
        return FIRST_LIMIT_CELLS
    steps = np.abs(np.diff(path, axis=0))
    octile = float(np.sum(steps.max(axis=1) + (SQRT2 - 1.0) * steps.min(axis=1)))
    return max(FIRST_LIMIT_CELLS, octile - h_start + BEND_SLACK_CELLS * len(path))


def astar_cells(m: Map, clearance: float, *, graph: GridGraph | None = None) -> np.ndarray:
    """Optimal 8-connected cell path [K, 2] int (start cell .. goal cell).

    Runs A* with the octile heuristic h as what it is equivalent to: Dijkstra (scipy, compiled)
    on the reduced costs w(u, v) - h(u) + h(v) >= 0, which settles nodes in A*'s order and gives
    the same optimal length. The goal's reduced distance is the detour d - h(start), so the
    search is cut off with Dijkstra's `limit`, first at a guess from the continuous shortest
    path, grown by LIMIT_GROWTH until the goal is settled (the last try searches everything).
    """
    graph = _graph_for(m, clearance, graph)
    start, goal = _endpoint_cells(m, graph)
    width, height = graph.free.shape
    if start == goal:
        return np.array([[start // height, start % height]])
    n_cells = width * height
    h = _octile_to(goal, height, n_cells)
    moves = graph.moves
    # Consistent heuristic: reduced costs are >= 0 up to rounding; clip the rounding away.
    reduced = moves.data - h[graph.tails]
    reduced += h[graph.heads]
    np.maximum(reduced, 0.0, out=reduced)
    search = scipy.sparse.csr_matrix((reduced, moves.indices, moves.indptr), shape=moves.shape)
    limit = _first_limit(m, graph.clearance, float(h[start]))
    settled_before = -1
    while True:
        dist, pred = scipy.sparse.csgraph.dijkstra(
            search, indices=start, return_predecessors=True, limit=limit
        )
        if math.isfinite(dist[goal]):
            break
        # A reduced move costs at most 2 sqrt(2) < the growth of the cut-off (>= 8 cells), so
        # a search that settles nothing new has exhausted the start's component.
        settled = int(np.count_nonzero(np.isfinite(dist)))
        if settled == settled_before:
            raise _unreachable(m, graph.clearance)
        settled_before = settled
        limit *= LIMIT_GROWTH
    order = [goal]
    while order[-1] != start:
        order.append(int(pred[order[-1]]))
    flat = np.array(order[::-1])
    return np.stack([flat // height, flat % height], axis=1)


def _cell_corners(cells: np.ndarray) -> np.ndarray:
    """The cells where the path turns, plus its first and last cell."""
    if len(cells) <= 2:
        return cells
    steps = np.diff(cells, axis=0)
    turns = np.any(steps[1:] != steps[:-1], axis=1)
    keep = np.concatenate([[True], turns, [True]])
    return cells[keep]


def _with_endpoints(m: Map, points: np.ndarray) -> np.ndarray:
    """Prepend the exact start, append the exact goal, drop repeated consecutive points."""
    path = np.concatenate([[m.start], points, [m.goal]]).astype(np.float64)
    repeated = np.all(path[1:] == path[:-1], axis=1)
    return path[np.concatenate([[True], ~repeated])]


def astar(
    m: Map,
    clearance: float,
    *,
    graph: GridGraph | None = None,
    return_cells: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Optimal 8-connected grid path as waypoints [K, 2] (start, turning cell centres, goal).

    With `return_cells=True` also returns the full cell path [L, 2] int.
    """
    cells = astar_cells(m, clearance, graph=graph)
    waypoints = _with_endpoints(m, _cell_corners(cells) + 0.5)
    if return_cells:
        return waypoints, cells
    return waypoints


def grid_path_length(m: Map, clearance: float, *, graph: GridGraph | None = None) -> float:
    """Exact octile length (cells) of the optimal cell path, centre of start to goal cell."""
    cells = astar_cells(m, clearance, graph=graph)
    steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
    return float(np.sum(steps == 1) + SQRT2 * np.sum(steps == 2))


def _segment_clear(ax: float, ay: float, bx: float, by: float, rects: list) -> bool:
    """Scalar twin of `visibility.segments_clear` for one segment (fast in a Python loop)."""
    dx, dy = bx - ax, by - ay
    length = math.hypot(dx, dy)
    lo_x, hi_x = min(ax, bx), max(ax, bx)
    lo_y, hi_y = min(ay, by), max(ay, by)
    for x0, y0, x1, y1 in rects:
        # Bounding boxes that only touch cannot overlap the open interior.
        if hi_x <= x0 or lo_x >= x1 or hi_y <= y0 or lo_y >= y1:
            continue
        span = _slab(ax, dx, x0, x1, 0.0, 1.0)
        span = span and _slab(ay, dy, y0, y1, *span)
        if span and (span[1] - span[0]) * length > GEOM_EPS:
            return False
    return True


def _slab(
    a: float, d: float, lo: float, hi: float, t_in: float, t_out: float
) -> tuple[float, float] | None:
    """The part of [t_in, t_out] where a + t d lies in the open slab (lo, hi); None if none."""
    if d == 0.0:
        return (t_in, t_out) if lo + GEOM_EPS < a < hi - GEOM_EPS else None
    t_a, t_b = (lo - a) / d, (hi - a) / d
    return max(t_in, min(t_a, t_b)), min(t_out, max(t_a, t_b))


def theta_star(m: Map, clearance: float, *, graph: GridGraph | None = None) -> np.ndarray:
    """Any-angle path [K, 2] by Lazy Theta* (Nash, Koenig & Tovey 2010) on the grid's moves.

    Vertices are free cell centres (the start/goal cells sit at the exact start/goal points).
    A node inherits its parent's parent when the line of sight holds; as in Lazy Theta*, that
    check is deferred to expansion, and a failed check falls back to the best expanded
    neighbour with line of sight; a node whose key grew is re-queued, so nodes expand in
    true-f order and, whenever the grid moves themselves have line of sight (inflated
    rectangles at least a cell wide), the path is no longer than the A* one. Line of sight is
    exact: the segment must miss the open interiors of the inflated rectangles (the continuous
    test of `shortest_path`), so every segment returned is clear; the grid only supplies the
    vertices and moves.
    """
    graph = _graph_for(m, clearance, graph)
    start, goal = _endpoint_cells(m, graph)
    if start == goal:
        return np.array([m.start, m.goal], dtype=np.float64)
    width, height = graph.free.shape
    n_cells = width * height
    rects = [tuple(r) for r in inflated_obstacles(m, graph.clearance).tolist()]

    xs = (np.arange(n_cells) // height + 0.5).tolist()
    ys = (np.arange(n_cells) % height + 0.5).tolist()
    xs[start], ys[start] = float(m.start[0]), float(m.start[1])
    xs[goal], ys[goal] = float(m.goal[0]), float(m.goal[1])
    gx, gy = xs[goal], ys[goal]
    h = np.hypot(np.asarray(xs) - gx, np.asarray(ys) - gy).tolist()
    indptr = graph.moves.indptr.tolist()
    indices = graph.moves.indices.tolist()

    inf = math.inf
    g = [inf] * n_cells
    parent = [-1] * n_cells
    closed = bytearray(n_cells)
    g[start] = 0.0
    parent[start] = start
    heap = [(h[start], start)]
    hypot, heappush, heappop = math.hypot, heapq.heappush, heapq.heappop
    while heap:
        key, s = heappop(heap)
        if closed[s] or key != g[s] + h[s]:
            continue  # stale entry: s was re-queued with another key
        p = parent[s]
        sx, sy = xs[s], ys[s]
        if p != s and not _segment_clear(xs[p], ys[p], sx, sy, rects):
            # No line of sight from the inherited parent: best expanded neighbour instead.
            best, best_parent = inf, -1
            for k in range(indptr[s], indptr[s + 1]):
                n = indices[k]
                if closed[n]:
                    cand = g[n] + hypot(xs[n] - sx, ys[n] - sy)
                    if cand < best and _segment_clear(xs[n], ys[n], sx, sy, rects):
                        best, best_parent = cand, n
            g[s], parent[s] = best, best_parent
            if best == inf:
                continue
            if best + h[s] > key:
                heappush(heap, (best + h[s], s))
                continue
        closed[s] = 1
        if s == goal:
            break
        p = parent[s]
        gp, px, py = g[p], xs[p], ys[p]
        for k in range(indptr[s], indptr[s + 1]):
            n = indices[k]
            if closed[n]:
                continue
            cand = gp + hypot(xs[n] - px, ys[n] - py)
            if cand < g[n]:
                g[n] = cand
                parent[n] = p
                heappush(heap, (cand + h[n], n))
    if not closed[goal]:
        raise _unreachable(m, graph.clearance)
    order = [goal]
    while order[-1] != start:
        order.append(parent[order[-1]])
    order.reverse()
    return np.array([[xs[n], ys[n]] for n in order], dtype=np.float64)

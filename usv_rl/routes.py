"""The length of the shortest obstacle-free route from any point to the goal.

Among axis-aligned rectangles the shortest route from a point to the goal is straight to the
goal if the goal is in sight, else straight to a rectangle corner in sight and on along the
shortest corner-to-corner route (the visibility graph). So per map the corners' route lengths to
the goal are found once (Dijkstra over the corners that see each other), and a point's route is

    d(p) = min over the goal and the corners v in sight of p:  |p - v| + cost(v)

with cost(goal) = 0. Rectangles are closed, as in the env's collision test: a route may not touch
one, so rectangles that touch wall off what lies between them (the planners of
:mod:`usv_rl.planners.visibility` let a path touch an edge, so the two agree only where no
rectangles touch). Corners are moved ``CORNER_OFFSET_CELLS`` outward on both axes so that a
route along a side clears it; lengths are exact to about that per corner on the route. Corners
outside the map or in another rectangle, and corners that cannot reach the goal, cost inf. Used by
the reward's ``distance_measure=shortest_route`` and ``yaw_reference=route``
(:mod:`usv_rl.rewards`); lengths are in cells.
"""

from __future__ import annotations

from collections.abc import Sequence

import scipy.sparse
import scipy.sparse.csgraph
import torch

from usv_rl.geometry import points_in_rects, segment_hits_rects, segment_hits_sides
from usv_rl.maps import Map, stack_obstacles

CORNER_OFFSET_CELLS = 1e-3  # how far each corner is moved out of its rectangle
# each corner's (x, y) as indices into a rectangle (x_min, y_min, x_max, y_max), and away from it
_CORNER_INDEX = [[0, 1], [2, 1], [2, 3], [0, 3]]
_CORNER_SIGNS = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]


def _corners(rects: torch.Tensor) -> torch.Tensor:
    """The four corners of each rectangle [K, 4] as [4 K, 2], moved outward."""
    signs = torch.tensor(_CORNER_SIGNS, dtype=rects.dtype)
    corners = rects[:, _CORNER_INDEX] + CORNER_OFFSET_CELLS * signs  # [K, 4, 2]
    return corners.reshape(-1, 2)


def _map_table(m: Map, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """One map's nodes [1 + 4 k, 2] (the goal first, then the corners, padded) and their route
    lengths to the goal [1 + 4 k] (inf where unusable), float64."""
    nodes = torch.zeros(1 + 4 * k, 2, dtype=torch.float64)
    cost = torch.full((1 + 4 * k,), torch.inf, dtype=torch.float64)
    nodes[0] = torch.tensor(m.goal, dtype=torch.float64)
    rects = torch.tensor(m.obstacles, dtype=torch.float64).reshape(-1, 4)
    n = 1 + 4 * len(rects)
    if len(rects):
        nodes[1:n] = _corners(rects)
    points = nodes[:n]
    width, height = m.size
    usable = (points[:, 0] >= 0) & (points[:, 0] <= width)
    usable &= (points[:, 1] >= 0) & (points[:, 1] <= height)
    if len(rects):
        mask = torch.ones(1, len(rects), dtype=torch.bool)
        usable &= ~points_in_rects(points[:, None], rects[None], mask[None])[:, 0]
    usable[0] = True  # a goal inside a rectangle sees nothing: every route is inf
    idx = torch.nonzero(usable).flatten()
    i, j = torch.triu_indices(len(idx), len(idx), offset=1)
    a, b = points[idx[i]], points[idx[j]]
    if len(rects):
        mask = torch.ones(len(a), len(rects), dtype=torch.bool)
        clear = ~segment_hits_rects(a, b, rects[None].expand(len(a), -1, -1), mask)
    else:
        clear = torch.ones(len(a), dtype=torch.bool)
    length = (a - b).norm(dim=-1)
    rows, cols = idx[i][clear].numpy(), idx[j][clear].numpy()
    graph = scipy.sparse.coo_matrix((length[clear].numpy(), (rows, cols)), shape=(n, n))
    found = torch.from_numpy(
        scipy.sparse.csgraph.dijkstra(graph.tocsr(), directed=False, indices=0)
    )
    cost[:n] = torch.where(usable, found, torch.inf)
    return nodes, cost


def route_tables(maps: Sequence[Map]) -> tuple[torch.Tensor, torch.Tensor]:
    """Every map's route nodes [P, V, 2] and their route lengths to the goal [P, V] (cells,
    float32; V = 1 + 4 x the most obstacles of a map, at least 1; unusable and padding nodes cost
    inf)."""
    rects, _ = stack_obstacles(maps)
    tables = [_map_table(m, rects.shape[1]) for m in maps]
    nodes = torch.stack([t[0] for t in tables]).to(torch.float32)
    cost = torch.stack([t[1] for t in tables]).to(torch.float32)
    return nodes, cost


def route_distance(
    points: torch.Tensor,
    nodes: torch.Tensor,
    cost: torch.Tensor,
    sides: torch.Tensor,
    padding: torch.Tensor,
) -> torch.Tensor:
    """Each point's shortest route to its goal [N] (cells): points [N, 2], each point's map's
    ``nodes`` [N, V, 2] and ``cost`` [N, V] (:func:`route_tables`), its rectangles side-major
    ``sides`` [4, K, N] and ``padding`` [K, N] (:func:`usv_rl.geometry.rects_by_side`). inf for
    a point that sees no usable node (inside a rectangle, or walled off from the goal)."""
    return route_and_first_node(points, nodes, cost, sides, padding)[0]


def route_and_first_node(
    points: torch.Tensor,
    nodes: torch.Tensor,
    cost: torch.Tensor,
    sides: torch.Tensor,
    padding: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`route_distance` [N] and the route's first node [N, 2] (the goal, or the corner the
    route goes to first; the goal where the route is inf), from the same arguments."""
    n, v = cost.shape
    x0 = points[:, 0, None].expand(n, v).reshape(-1)
    y0 = points[:, 1, None].expand(n, v).reshape(-1)
    x1, y1 = nodes[..., 0].reshape(-1), nodes[..., 1].reshape(-1)
    sides_each = sides[..., None].expand(*sides.shape, v).reshape(*sides.shape[:2], n * v)
    padding_each = padding[..., None].expand(*padding.shape, v).reshape(padding.shape[0], n * v)
    blocked = segment_hits_sides(x0, y0, x1, y1, sides_each, padding_each).reshape(n, v)
    length = (nodes - points[:, None]).norm(dim=-1)
    total = torch.where(blocked, torch.inf, length + cost)
    distance, first = total.min(dim=-1)
    first = torch.where(distance.isfinite(), first, torch.zeros_like(first))  # node 0: the goal
    return distance, nodes[torch.arange(n, device=nodes.device), first]

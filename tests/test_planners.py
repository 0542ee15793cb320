"""Planners against independent oracles: networkx on hand-built graphs, hand geometry, sampling."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from usv_rl.errors import UsvConfigError
from usv_rl.map_config import RandomMapParams, random_map
from usv_rl.maps import Map
from usv_rl.planners import astar, path_length, shortest_path, theta_star
from usv_rl.planners.grid import grid_graph, grid_path_length

CLEARANCE = 1.0
TOL = 1e-9
SMALL_PARAMS = RandomMapParams(
    n_obstacles=[3, 8],
    obstacle_size_cells=[3.0, 12.0],
    corner_margin_cells=3.0,
    min_start_goal_distance_cells=20.0,
)


def make_map(start, goal, obstacles, size=(100, 100)) -> Map:
    return Map(size=size, cell_size_m=1.0, start=start, goal=goal, obstacles=tuple(obstacles))


def integer_map(rng: np.random.Generator, size: int = 40) -> Map:
    """Integer rectangles: with clearance 1 they often share edges and corners exactly."""
    while True:
        obstacles = []
        for _ in range(int(rng.integers(4, 9))):
            w, h = rng.integers(2, 10, size=2)
            x, y = rng.integers(0, size - w), rng.integers(0, size - h)
            obstacles.append((float(x), float(y), float(x + w), float(y + h)))
        start = (float(rng.integers(0, size)) + 0.5, float(rng.integers(0, size)) + 0.5)
        goal = (float(rng.uniform(0, size)), float(rng.uniform(0, size)))
        m = make_map(start, goal, obstacles, size=(size, size))
        rects = inflated(m)
        ends_clear = not any(
            x0 <= px <= x1 and y0 <= py <= y1
            for px, py in (start, goal)
            for x0, y0, x1, y1 in rects
        )
        if ends_clear:
            return m


def random_maps(n: int = 12) -> list[Map]:
    """A fixed mix of maps.random_map maps (both placements) and integer-rectangle maps."""
    rng = np.random.default_rng(7)
    anywhere = RandomMapParams(**{**SMALL_PARAMS.__dict__, "placement": "anywhere"})
    maps = []
    for k in range(n):
        params = SMALL_PARAMS if k % 2 else anywhere
        maps.append(
            random_map(rng, params, size=(40, 40), cell_size_m=5.0, clearance_cells=CLEARANCE)
        )
    return maps


def inflated(m: Map, clearance: float = CLEARANCE) -> list[tuple[float, float, float, float]]:
    c = clearance
    return [(x0 - c, y0 - c, x1 + c, y1 + c) for x0, y0, x1, y1 in m.obstacles]


def blocked_cells(m: Map, clearance: float = CLEARANCE) -> set[tuple[int, int]]:
    """Cells whose centre lies in a closed inflated rectangle, by a plain loop."""
    rects = inflated(m, clearance)
    width, height = m.size
    return {
        (i, j)
        for i in range(width)
        for j in range(height)
        if any(x0 <= i + 0.5 <= x1 and y0 <= j + 0.5 <= y1 for x0, y0, x1, y1 in rects)
    }


def oracle_grid_graph(m: Map, clearance: float = CLEARANCE) -> nx.Graph:
    """8-connected grid graph, costs 1 / sqrt(2), diagonals only past two free cells."""
    blocked = blocked_cells(m, clearance)
    width, height = m.size
    graph = nx.Graph()
    for i in range(width):
        for j in range(height):
            if (i, j) in blocked:
                continue
            graph.add_node((i, j))
            for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
                a, b = i + di, j + dj
                if not (0 <= a < width and 0 <= b < height) or (a, b) in blocked:
                    continue
                if di and dj and ((i + di, j) in blocked or (i, j + dj) in blocked):
                    continue
                graph.add_edge((i, j), (a, b), weight=math.sqrt(2) if di and dj else 1.0)
    return graph


def cell_of(point) -> tuple[int, int]:
    return math.floor(point[0]), math.floor(point[1])


def segment_cuts_interior(p, q, rect, eps: float = 1e-9) -> bool:
    """Separating-axis test of a segment against an open box (axes x, y, segment normal)."""
    x0, y0, x1, y1 = rect
    if max(p[0], q[0]) <= x0 + eps or min(p[0], q[0]) >= x1 - eps:
        return False
    if max(p[1], q[1]) <= y0 + eps or min(p[1], q[1]) >= y1 - eps:
        return False
    normal = np.array([q[1] - p[1], p[0] - q[0]])
    normal /= np.linalg.norm(normal)
    along = float(normal @ np.asarray(p))
    proj = [float(normal @ np.array(c)) for c in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
    return min(proj) + eps < along < max(proj) - eps


def oracle_visibility_length(m: Map, clearance: float = CLEARANCE) -> float:
    """Shortest path length by networkx over corners + start/goal with separating-axis edges."""
    rects = inflated(m, clearance)
    width, height = m.size
    corners = [c for x0, y0, x1, y1 in rects for c in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]
    corners = [
        c
        for c in corners
        if 0 <= c[0] <= width
        and 0 <= c[1] <= height
        and not any(a < c[0] < b and e < c[1] < f for a, e, b, f in rects)
    ]
    nodes = list(dict.fromkeys([tuple(m.start), tuple(m.goal), *corners]))
    graph = nx.Graph()
    graph.add_nodes_from(nodes)
    for a in range(len(nodes)):
        for b in range(a + 1, len(nodes)):
            p, q = nodes[a], nodes[b]
            if not any(segment_cuts_interior(p, q, r) for r in rects):
                graph.add_edge(p, q, weight=math.dist(p, q))
    return nx.dijkstra_path_length(graph, tuple(m.start), tuple(m.goal))


def assert_avoids_interiors(m: Map, path: np.ndarray, clearance: float = CLEARANCE) -> None:
    """Dense sampling: no sample strictly inside an inflated rectangle or off the map."""
    rects = np.array(inflated(m, clearance)).reshape(-1, 4)
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    for p, q in zip(path[:-1], path[1:], strict=True):
        pts = p + t * (q - p)
        assert np.all(pts >= -TOL) and np.all(pts <= np.array(m.size) + TOL)
        x, y = pts[:, 0, None], pts[:, 1, None]
        inside = (x > rects[:, 0] + 1e-7) & (x < rects[:, 2] - 1e-7)
        inside &= (y > rects[:, 1] + 1e-7) & (y < rects[:, 3] - 1e-7)
        assert not inside.any(), f"segment {p} -> {q} crosses an inflated obstacle"


# --------------------------------------------------------------------------------------------
# A*
# --------------------------------------------------------------------------------------------


def test_astar_length_matches_networkx_dijkstra():
    rng = np.random.default_rng(3)
    maps = random_maps(8) + [integer_map(rng) for _ in range(8)]
    checked = 0
    for m in maps:
        graph = oracle_grid_graph(m)
        s, g = cell_of(m.start), cell_of(m.goal)
        if s not in graph or g not in graph or not nx.has_path(graph, s, g):
            continue
        expected = nx.dijkstra_path_length(graph, s, g)
        assert grid_path_length(m, CLEARANCE) == pytest.approx(expected, abs=1e-9)
        checked += 1
    assert checked >= 12


@pytest.mark.parametrize("clearance", [0.5, 1.0, 2.0])
def test_astar_path_is_a_valid_optimal_cell_path(clearance):
    checked = 0
    for m in random_maps(4):
        blocked = blocked_cells(m, clearance)
        graph = oracle_grid_graph(m, clearance)
        s, g = cell_of(m.start), cell_of(m.goal)
        if s not in graph or g not in graph or not nx.has_path(graph, s, g):
            continue
        waypoints, cells = astar(m, clearance, return_cells=True)
        cells = [tuple(c) for c in cells.tolist()]
        assert cells[0] == s and cells[-1] == g
        assert not set(cells) & blocked
        for (i, j), (a, b) in zip(cells[:-1], cells[1:], strict=True):
            assert max(abs(a - i), abs(b - j)) == 1
            if a != i and b != j:
                assert (a, j) not in blocked and (i, b) not in blocked
        # Waypoints: exact start, turning cell centres, exact goal; same length as the cells.
        np.testing.assert_array_equal(waypoints[0], m.start)
        np.testing.assert_array_equal(waypoints[-1], m.goal)
        centres = np.array(cells) + 0.5
        legs = math.dist(m.start, centres[0]) + math.dist(centres[-1], m.goal)
        expected = nx.dijkstra_path_length(graph, s, g) + legs
        assert path_length(waypoints) == pytest.approx(expected, abs=1e-9)
        inner = waypoints[1:-1]
        turns = np.diff(inner, axis=0)
        cross = turns[:-1, 0] * turns[1:, 1] - turns[:-1, 1] * turns[1:, 0]
        assert np.all(np.abs(cross) > 1e-12), "collinear intermediate waypoint kept"
        checked += 1
    assert checked >= 1


def test_astar_straight_line_on_empty_map():
    m = make_map((10.5, 10.5), (60.5, 10.5), [])
    np.testing.assert_allclose(astar(m, 1.0), [[10.5, 10.5], [60.5, 10.5]])
    assert grid_path_length(m, 1.0) == pytest.approx(50.0)


# --------------------------------------------------------------------------------------------
# Visibility graph: hand computations
# --------------------------------------------------------------------------------------------


def test_shortest_path_empty_map_is_the_straight_line():
    m = make_map((3.2, 4.7), (91.0, 55.5), [])
    path = shortest_path(m, 1.0)
    np.testing.assert_allclose(path, [m.start, m.goal])
    assert path_length(path) == pytest.approx(math.dist(m.start, m.goal))


def test_shortest_path_around_one_rectangle_by_hand():
    # Inflated box [39, 61]^2 between start and goal at y = 50: over the top two corners.
    m = make_map((10.0, 50.0), (90.0, 50.0), [(40.0, 40.0, 60.0, 60.0)])
    path = shortest_path(m, 1.0)
    expected = 2 * math.hypot(39 - 10, 61 - 50) + (61 - 39)
    assert path_length(path) == pytest.approx(expected, abs=1e-12)
    assert {tuple(p) for p in path[1:-1]} in (
        {(39.0, 61.0), (61.0, 61.0)},
        {(39.0, 39.0), (61.0, 39.0)},
    )


def test_shortest_path_not_through_the_diagonal():
    # The straight line would run along the box's diagonal: go via one corner instead.
    m = make_map((10.0, 10.0), (90.0, 90.0), [(40.0, 40.0, 60.0, 60.0)])
    path = shortest_path(m, 1.0)
    assert path_length(path) == pytest.approx(2 * math.hypot(29, 51), abs=1e-12)
    assert len(path) == 3


def test_shortest_path_may_touch_a_corner_and_run_along_an_edge():
    box = [(40.0, 40.0, 60.0, 60.0)]
    corner = make_map((29.0, 51.0), (49.0, 71.0), box)  # the line grazes corner (39, 61)
    assert path_length(shortest_path(corner, 1.0)) == pytest.approx(math.hypot(20, 20), abs=1e-12)
    edge = make_map((10.0, 61.0), (90.0, 61.0), box)  # the line runs along the top edge
    assert path_length(shortest_path(edge, 1.0)) == pytest.approx(80.0, abs=1e-12)


def test_shortest_path_stays_on_the_map():
    # The box reaches the bottom edge; the inflated corners below y = 0 are not usable.
    m = make_map((10.0, 5.0), (90.0, 5.0), [(40.0, 0.0, 60.0, 30.0)])
    path = shortest_path(m, 1.0)
    assert path[:, 1].min() >= 0.0
    expected = 2 * math.hypot(29, 26) + 22
    assert path_length(path) == pytest.approx(expected, abs=1e-12)


def test_shortest_path_matches_separating_axis_oracle():
    rng = np.random.default_rng(11)
    for m in random_maps(6) + [integer_map(rng) for _ in range(6)]:
        try:
            length = path_length(shortest_path(m, 1.0))
        except UsvConfigError:
            with pytest.raises(nx.NetworkXNoPath):
                oracle_visibility_length(m)
            continue
        assert length == pytest.approx(oracle_visibility_length(m), abs=1e-9)


# --------------------------------------------------------------------------------------------
# Ordering and validity on random maps
# --------------------------------------------------------------------------------------------


def test_lengths_are_ordered_and_paths_are_clear():
    rng = np.random.default_rng(5)
    integer_maps = [integer_map(rng) for _ in range(10)]
    checked = 0
    for m in random_maps(12) + integer_maps:
        try:
            grid = astar(m, 1.0)
        except UsvConfigError:
            continue  # grid-unreachable integer map
        exact, anyangle = shortest_path(m, 1.0), theta_star(m, 1.0)
        checked += 1
        for path in (exact, anyangle, grid):
            np.testing.assert_array_equal(path[0], m.start)
            np.testing.assert_array_equal(path[-1], m.goal)
        lengths = [path_length(p) for p in (exact, anyangle, grid)]
        assert math.dist(m.start, m.goal) <= lengths[0] + TOL
        assert lengths[0] <= lengths[1] + TOL <= lengths[2] + 2 * TOL, lengths
        assert_avoids_interiors(m, exact)
        assert_avoids_interiors(m, anyangle)
    assert checked >= 18


def test_theta_star_is_straight_with_line_of_sight():
    m = make_map((10.0, 10.0), (90.0, 37.0), [(40.0, 60.0, 60.0, 80.0)])
    np.testing.assert_allclose(theta_star(m, 1.0), [m.start, m.goal])


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


WALL = [(50.0, 0.0, 52.0, 100.0)]  # splits the map in two


@pytest.mark.parametrize("planner", [astar, theta_star, shortest_path])
def test_unreachable_goal_raises(planner):
    m = make_map((10.5, 50.5), (90.5, 50.5), WALL)
    with pytest.raises(UsvConfigError, match=r"^map\.goal: \[90\.5, 50\.5\] is unreachable"):
        planner(m, 1.0)


@pytest.mark.parametrize("planner", [astar, theta_star, shortest_path])
def test_start_inside_obstacle_raises(planner):
    m = make_map((50.5, 50.5), (90.5, 50.5), WALL)
    with pytest.raises(UsvConfigError, match=r"^map\.start: \[50\.5, 50\.5\]"):
        planner(m, 1.0)


def test_prebuilt_graph_must_match_the_query():
    m = make_map((10.5, 50.5), (90.5, 50.5), [])
    graph = grid_graph(m, 2.0)
    assert path_length(astar(m, 2.0, graph=graph)) == pytest.approx(80.0)
    with pytest.raises(ValueError, match="clearance 2"):
        theta_star(m, 1.0, graph=graph)


def test_path_length_of_a_polyline():
    assert path_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]])) == pytest.approx(11.0)
    assert path_length(np.zeros((1, 2))) == 0.0

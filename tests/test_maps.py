"""Tests for usv_rl.maps and usv_rl.map_config: validation, occupancy grid, reachability,
random maps, map configs and the map presets."""

from __future__ import annotations

import json
import math
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.csgraph
import torch
import yaml
from omegaconf import OmegaConf

from usv_rl.errors import UsvConfigError
from usv_rl.map_config import MapConfig, RandomMapParams, map_from_config, map_pool, random_map
from usv_rl.maps import (
    Map,
    is_reachable,
    load_map,
    map_from_dict,
    occupancy_grid,
    stack_obstacles,
    validate_map,
)
from usv_rl.planners import path_length, shortest_path

ROOT = Path(__file__).resolve().parents[1]
PRESET_DIR = ROOT / "conf" / "map"
DATA_DIR = Path(__file__).resolve().parent / "data"
PRESETS = ("paper", "channel", "harbor", "cluttered", "random", "file")
PAPER_GRID = {"size": (320, 320), "cell_size_m": 5.0, "clearance_cells": 1.0}


def small_map_dict(**overrides):
    """A valid 320x320 map dict; keyword arguments replace keys."""
    data = {
        "size": [320, 320],
        "cell_size_m": 5.0,
        "start": [20, 20],
        "goal": [300, 300],
        "obstacles": [[100, 100, 150, 150], [30, 200, 60, 260]],
    }
    data.update(overrides)
    return data


def preset_cfg(name: str):
    """A preset merged onto the MapConfig schema with plain OmegaConf (no Hydra composition)."""
    data = yaml.safe_load((PRESET_DIR / f"{name}.yaml").read_text())
    return OmegaConf.merge(OmegaConf.structured(MapConfig), data)


# ---------------------------------------------------------------- independent oracles


def grid_oracle(size, obstacles, clearance):
    """Per-cell Python loop: is the cell centre inside any closed inflated rectangle."""
    width, height = size
    grid = np.zeros((width, height), dtype=bool)
    for i in range(width):
        for j in range(height):
            cx, cy = i + 0.5, j + 0.5
            for x0, y0, x1, y1 in obstacles:
                if (
                    x0 - clearance <= cx <= x1 + clearance
                    and y0 - clearance <= cy <= y1 + clearance
                ):
                    grid[i, j] = True
    return grid


def bfs_reachable(free: np.ndarray, start, goal) -> bool:
    """BFS with 8 moves where a diagonal needs both orthogonal neighbours free."""
    width, height = free.shape
    if not (free[start] and free[goal]):
        return False
    seen = {start}
    queue = deque([start])
    while queue:
        i, j = queue.popleft()
        if (i, j) == goal:
            return True
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di, dj) == (0, 0) or not (0 <= a < width and 0 <= b < height):
                    continue
                if not free[a, b] or (a, b) in seen:
                    continue
                if di and dj and not (free[i + di, j] and free[i, j + dj]):
                    continue
                seen.add((a, b))
                queue.append((a, b))
    return False


def grid_path_length(m: Map, clearance: float) -> float:
    """Shortest 8-connected (no corner cutting) grid path between the start and goal cells."""
    free = ~grid_oracle_fast(m, clearance)
    width, height = free.shape
    index = np.arange(width * height).reshape(width, height)
    rows, cols, weights = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a0, a1 = max(0, -di), width - max(0, di)
        b0, b1 = max(0, -dj), height - max(0, dj)
        src = (slice(a0, a1), slice(b0, b1))
        dst = (slice(a0 + di, a1 + di), slice(b0 + dj, b1 + dj))
        ok = free[src] & free[dst]
        if di and dj:
            ok &= free[a0 + di : a1 + di, b0:b1] & free[a0:a1, b0 + dj : b1 + dj]
        rows.append(index[src][ok])
        cols.append(index[dst][ok])
        weights.append(np.full(ok.sum(), math.hypot(di, dj)))
    graph = scipy.sparse.coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
        shape=(width * height, width * height),
    ).tocsr()
    start = index[math.floor(m.start[0]), math.floor(m.start[1])]
    goal = index[math.floor(m.goal[0]), math.floor(m.goal[1])]
    dist = scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=start)
    return float(dist[goal])


def grid_oracle_fast(m: Map, clearance: float) -> np.ndarray:
    """Occupancy via meshgrid (used only for large preset maps; checked equal to the loop above)."""
    cx, cy = np.meshgrid(np.arange(m.size[0]) + 0.5, np.arange(m.size[1]) + 0.5, indexing="ij")
    grid = np.zeros(m.size, dtype=bool)
    for x0, y0, x1, y1 in m.obstacles:
        c = clearance
        grid |= (cx >= x0 - c) & (cx <= x1 + c) & (cy >= y0 - c) & (cy <= y1 + c)
    return grid


def segment_blocked(p, q, obstacles) -> bool:
    """Dense sampling: does the segment pass through any rectangle."""
    t = np.linspace(0.0, 1.0, 4001)
    xs = p[0] + (q[0] - p[0]) * t
    ys = p[1] + (q[1] - p[1]) * t
    return any(
        np.any((xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)) for x0, y0, x1, y1 in obstacles
    )


# ---------------------------------------------------------------- Map record


def test_start_heading_rad_given_and_towards_goal():
    m = map_from_dict(small_map_dict(start_heading_deg=90))
    assert m.start_heading_rad() == pytest.approx(math.pi / 2)
    m = map_from_dict(small_map_dict(start=[10, 10], goal=[10, 5]))
    assert m.start_heading_rad() == pytest.approx(-math.pi / 2)
    m = map_from_dict(small_map_dict())
    assert m.start_heading_rad() == pytest.approx(math.pi / 4)


def test_to_dict_has_exactly_the_file_keys_and_round_trips():
    m = map_from_dict(small_map_dict(name="x", start_heading_deg=-30))
    data = m.to_dict()
    assert set(data) == {
        "size",
        "cell_size_m",
        "start",
        "goal",
        "obstacles",
        "start_heading_deg",
        "name",
    }
    assert data["obstacles"] == [[100.0, 100.0, 150.0, 150.0], [30.0, 200.0, 60.0, 260.0]]
    assert json.loads(json.dumps(data)) == data
    assert map_from_dict(data) == m


def test_map_from_dict_types():
    m = map_from_dict(small_map_dict(obstacles=[]))
    assert m.size == (320, 320) and isinstance(m.size[0], int)
    assert m.start == (20.0, 20.0) and isinstance(m.start[0], float)
    assert m.obstacles == () and m.name == "" and m.start_heading_deg is None
    numpy_values = small_map_dict(start=np.array([20.0, 21.0]), cell_size_m=np.float32(2.5))
    assert map_from_dict(numpy_values).start == (20.0, 21.0)


# ---------------------------------------------------------------- map_from_dict errors


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        ({"colour": "blue"}, "map.colour: unknown key"),
        ({"start": "a"}, "map.start: 'a' is not a list of 2 numbers"),
        ({"start": [1, "b"]}, "map.start[1]: 'b' is not a number"),
        ({"start": [True, 5]}, "map.start[0]: True is not a number"),
        ({"goal": [1.0, float("nan")]}, "map.goal[1]: nan is not a number"),
        ({"goal": [1, None]}, "map.goal[1]: None is not a number"),
        ({"start": [1, 2, 3]}, "map.start: [1, 2, 3] must have 2 values, got 3"),
        ({"size": [320]}, "map.size: [320] must have 2 values, got 1"),
        ({"size": [320, 0]}, "map.size[1]: 0 must be a positive integer"),
        ({"size": [320.5, 320]}, "map.size[0]: 320.5 must be a positive integer"),
        ({"cell_size_m": 0}, "map.cell_size_m: 0.0 must be > 0"),
        ({"cell_size_m": "5"}, "map.cell_size_m: '5' is not a number"),
        ({"cell_size_m": False}, "map.cell_size_m: False is not a number"),
        ({"start_heading_deg": "north"}, "map.start_heading_deg: 'north' is not a number"),
        ({"name": 3}, "map.name: 3 is not a string"),
        ({"obstacles": 5}, "map.obstacles: 5 is not a list of rectangles"),
        ({"obstacles": [[1, 2, 3]]}, "map.obstacles[0]: [1, 2, 3] must have 4 values, got 3"),
        (
            {"obstacles": [[0, 0, 1, 1], [1, 1, 2, 2], [3, 3, 4, 4], [40, 10, 30, 20]]},
            "map.obstacles[3]: x_min 40.0 > x_max 30.0",
        ),
        ({"obstacles": [[10, 25, 20, 15]]}, "map.obstacles[0]: y_min 25.0 > y_max 15.0"),
        ({"obstacles": [[10, 10, 20, "x"]]}, "map.obstacles[0][3]: 'x' is not a number"),
        (
            {"obstacles": [[300, 10, 330, 20]]},
            "map.obstacles[0]: [300, 10, 330, 20] is outside the 320x320 map",
        ),
        (
            {"obstacles": [[-1, 10, 30, 20]]},
            "map.obstacles[0]: [-1, 10, 30, 20] is outside the 320x320 map",
        ),
        ({"start": [400, 10]}, "map.start: [400, 10] is outside the 320x320 map"),
        ({"goal": [10, -0.5]}, "map.goal: [10, -0.5] is outside the 320x320 map"),
        ({"goal": [320, 10]}, "map.goal: [320, 10] is outside the 320x320 map"),
    ],
)
def test_map_from_dict_errors(overrides, expected):
    with pytest.raises(UsvConfigError) as info:
        map_from_dict(small_map_dict(**overrides))
    message = str(info.value)
    assert message.startswith(expected), message
    assert "\n" not in message


@pytest.mark.parametrize("key", ["size", "cell_size_m", "start", "goal", "obstacles"])
def test_map_from_dict_missing_key(key):
    data = small_map_dict()
    del data[key]
    with pytest.raises(UsvConfigError, match=rf"^map\.{key}: missing required key$"):
        map_from_dict(data)


def test_map_from_dict_where_prefix_and_non_mapping():
    with pytest.raises(UsvConfigError, match=r"^pool\[2\]\.start: \[400, 1\] is outside"):
        map_from_dict(small_map_dict(start=[400, 1]), where="pool[2]")
    with pytest.raises(UsvConfigError, match=r"^map: expected a mapping"):
        map_from_dict([1, 2])


def test_zero_area_rectangle_is_allowed():
    m = map_from_dict(small_map_dict(obstacles=[[50, 50, 50, 80]]))
    assert m.obstacles == ((50.0, 50.0, 50.0, 80.0),)


# ---------------------------------------------------------------- validate_map


def test_validate_map_accepts_valid_map():
    m = map_from_dict(small_map_dict())
    assert validate_map(m, clearance_cells=1.0) is None
    free = ~grid_oracle_fast(m, 1.0)  # what it accepted: free start and goal cells, connected
    start, goal = (math.floor(v) for v in m.start), (math.floor(v) for v in m.goal)
    assert bfs_reachable(free, tuple(start), tuple(goal))


def test_start_inside_inflated_obstacle():
    # start 0.5 cells west of obstacle 1: outside the rectangle, inside its 1-cell inflation
    m = map_from_dict(small_map_dict(start=[29.5, 230]))
    validate_map(m, clearance_cells=0.0)
    with pytest.raises(UsvConfigError) as info:
        validate_map(m, clearance_cells=1.0)
    assert str(info.value) == (
        "map.start: [29.5, 230] is inside map.obstacles[1] [30.0, 200.0, 60.0, 260.0] "
        "inflated by clearance 1"
    )


def test_goal_inside_obstacle():
    m = map_from_dict(small_map_dict(goal=[120, 130]))
    with pytest.raises(
        UsvConfigError, match=r"^map\.goal: \[120, 130\] is inside map\.obstacles\[0\]"
    ):
        validate_map(m, clearance_cells=0.0)


def test_start_in_blocked_cell_but_clear_of_inflated_rectangle():
    # point x=28.4 is 1.6 cells from obstacle 1 (x_min 30), but its cell centre 28.5 is 1.5
    m = map_from_dict(small_map_dict(start=[28.4, 230]))
    with pytest.raises(UsvConfigError, match=r"^map\.start: \[28\.4, 230\] lies in blocked grid"):
        validate_map(m, clearance_cells=1.5)


def test_negative_clearance():
    with pytest.raises(UsvConfigError, match=r"^map\.clearance_cells: -1\.0 must be >= 0"):
        validate_map(map_from_dict(small_map_dict()), clearance_cells=-1)


# ---------------------------------------------------------------- occupancy grid


@pytest.mark.parametrize("clearance", [0.0, 0.5, 1.25])
def test_occupancy_grid_matches_per_cell_loop(clearance):
    obstacles = [[2.0, 1.5, 4.0, 3.0], [7.3, 0.0, 7.6, 8.9], [0.0, 6.5, 3.5, 7.5], [10, 4, 13, 9]]
    m = map_from_dict(
        {
            "size": [13, 9],
            "cell_size_m": 1.0,
            "start": [0.2, 0.2],
            "goal": [12.5, 0.5],
            "obstacles": obstacles,
        }
    )
    grid = occupancy_grid(m, clearance)
    assert grid.shape == (13, 9) and grid.dtype == bool
    np.testing.assert_array_equal(grid, grid_oracle(m.size, obstacles, clearance))


def test_occupancy_grid_closed_interval_and_orientation():
    # cell centres 2.5 and 3.5 lie on the closed boundary of [2.5, 3.5]
    m = map_from_dict(
        {
            "size": [6, 4],
            "cell_size_m": 1.0,
            "start": [0, 0],
            "goal": [5, 3],
            "obstacles": [[2.5, 0.5, 3.5, 0.5]],
        }
    )
    grid = occupancy_grid(m, 0.0)
    assert grid.sum() == 2
    assert grid[2, 0] and grid[3, 0]  # indexed [x, y]


def test_grid_oracle_fast_agrees_with_loop():
    m = map_from_dict(
        small_map_dict(
            size=[40, 30],
            start=[1, 1],
            goal=[38, 28],
            obstacles=[[5, 5, 10.2, 20], [20.5, 0, 22, 29.5]],
        )
    )
    np.testing.assert_array_equal(grid_oracle_fast(m, 0.7), grid_oracle(m.size, m.obstacles, 0.7))


# ---------------------------------------------------------------- reachability


def wall_map(obstacles):
    return map_from_dict(
        {
            "size": [10, 10],
            "cell_size_m": 1.0,
            "start": [1.5, 5.5],
            "goal": [8.5, 5.5],
            "obstacles": obstacles,
        }
    )


def test_wall_blocks():
    m = wall_map([[4, 0, 5, 10]])
    assert occupancy_grid(m, 0.0)[4].all()
    assert not is_reachable(m, 0.0)
    with pytest.raises(UsvConfigError) as info:
        validate_map(m, clearance_cells=0.0)
    assert (
        str(info.value)
        == "map.goal: [8.5, 5.5] is unreachable from start [1.5, 5.5] at clearance 0"
    )


def test_wall_with_gap_is_reachable_only_when_gap_survives_clearance():
    m = wall_map([[4, 0, 5, 4], [4, 6, 5, 10]])  # cells (4, 4) and (4, 5) free
    assert is_reachable(m, 0.0)
    validate_map(m, clearance_cells=0.0)
    assert not is_reachable(m, 1.0)


def test_diagonal_only_gap_is_unreachable():
    # blocked: (4, 0..4) and (5, 5..9); free (4, 5) and (5, 4) touch only at a corner
    m = wall_map([[4, 0, 5, 5], [5, 5, 6, 10]])
    free = ~occupancy_grid(m, 0.0)
    assert free[4, 5] and free[5, 4] and not free[4, 4] and not free[5, 5]
    assert not bfs_reachable(free, (1, 5), (8, 5))
    assert not is_reachable(m, 0.0)


def test_reachability_matches_bfs_oracle_on_random_small_maps():
    rng = np.random.default_rng(123)
    outcomes = set()
    for _ in range(60):
        obstacles = []
        for _ in range(int(rng.integers(3, 9))):
            x, y = rng.integers(0, 12, size=2)
            w, h = rng.integers(0, 5, size=2)
            obstacles.append([int(x), int(y), int(min(x + w, 12)), int(min(y + h, 12))])
        m = map_from_dict(
            {
                "size": [12, 12],
                "cell_size_m": 1.0,
                "start": [0.5, 0.5],
                "goal": [11.5, 11.5],
                "obstacles": obstacles,
            }
        )
        free = ~grid_oracle(m.size, obstacles, 0.0)
        expected = bfs_reachable(free, (0, 0), (11, 11))
        assert is_reachable(m, 0.0) == expected
        outcomes.add(expected)
    assert outcomes == {True, False}


# ---------------------------------------------------------------- random maps


def test_random_maps_are_solvable_and_well_formed():
    params = RandomMapParams()
    for seed in range(8):
        m = random_map(np.random.default_rng(seed), params, **PAPER_GRID, name="r")
        assert 10 <= len(m.obstacles) <= 20
        for x0, y0, x1, y1 in m.obstacles:
            assert 0 <= x0 <= x1 <= 320 and 0 <= y0 <= y1 <= 320
            assert 10 - 1e-9 <= x1 - x0 <= 50 + 1e-9 and 10 - 1e-9 <= y1 - y0 <= 50 + 1e-9
        # opposite corners at the margin
        assert {m.start[0], m.goal[0]} == {20.0, 300.0} and {m.start[1], m.goal[1]} == {20.0, 300.0}
        assert m.start[0] != m.goal[0] and m.start[1] != m.goal[1]
        validate_map(m, clearance_cells=1.0)
        assert map_from_dict(m.to_dict()) == m


def test_random_maps_reachable_by_bfs_oracle():
    # dense small maps so that some draws are unsolvable and must be retried
    params = RandomMapParams(
        n_obstacles=[15, 25],
        obstacle_size_cells=[4, 16],
        corner_margin_cells=5,
        min_start_goal_distance_cells=40,
    )
    for seed in range(10):
        m = random_map(
            np.random.default_rng(seed), params, size=(64, 64), cell_size_m=5.0, clearance_cells=1.0
        )
        free = ~grid_oracle_fast(m, 1.0)
        start = (math.floor(m.start[0]), math.floor(m.start[1]))
        goal = (math.floor(m.goal[0]), math.floor(m.goal[1]))
        assert bfs_reachable(free, start, goal)


def test_random_map_seed_reproducible():
    params = RandomMapParams()
    first = random_map(np.random.default_rng(5), params, **PAPER_GRID)
    again = random_map(np.random.default_rng(5), params, **PAPER_GRID)
    other = random_map(np.random.default_rng(6), params, **PAPER_GRID)
    assert first == again
    assert first.obstacles != other.obstacles


def test_random_map_anywhere_placement():
    params = RandomMapParams(
        placement="anywhere", min_start_goal_distance_cells=100, corner_margin_cells=10
    )
    for seed in range(5):
        grid = {**PAPER_GRID, "size": (200, 150)}
        m = random_map(np.random.default_rng(seed), params, **grid)
        assert math.dist(m.start, m.goal) >= 100
        assert 10 <= m.start[0] <= 190 and 10 <= m.start[1] <= 140
        validate_map(m, clearance_cells=1.0)


def test_random_map_gives_up_naming_map_random():
    impossible = RandomMapParams(min_start_goal_distance_cells=1000, max_tries=5)
    with pytest.raises(UsvConfigError, match=r"^map\.random: no solvable map after max_tries=5"):
        random_map(np.random.default_rng(0), impossible, **PAPER_GRID)


@pytest.mark.parametrize(
    ("fields", "expected"),
    [
        ({"n_obstacles": [5, 2]}, "map.random.n_obstacles: [5, 2] must be [min, max]"),
        ({"n_obstacles": [5]}, "map.random.n_obstacles: [5] must have 2 values"),
        ({"obstacle_size_cells": [0, 10]}, "map.random.obstacle_size_cells[0]: 0 must be > 0"),
        ({"placement": "edges"}, "map.random.placement: 'edges' is not one of corners, anywhere"),
        ({"max_tries": 0}, "map.random.max_tries: 0 must be >= 1"),
        ({"corner_margin_cells": float("inf")}, "map.random.corner_margin_cells: inf must be"),
    ],
)
def test_random_map_param_errors(fields, expected):
    with pytest.raises(UsvConfigError) as info:
        RandomMapParams(**fields)
    assert str(info.value).startswith(expected), str(info.value)


@pytest.mark.parametrize(
    ("fields", "expected"),
    [
        ({"corner_margin_cells": 200}, "map.random.corner_margin_cells: 200 must be in [0, 160)"),
        ({"obstacle_size_cells": [10, 400]}, "map.random.obstacle_size_cells: [10, 400] must not"),
    ],
)
def test_random_map_params_checked_against_the_map_size(fields, expected):
    with pytest.raises(UsvConfigError) as info:
        random_map(np.random.default_rng(0), RandomMapParams(**fields), **PAPER_GRID)
    assert str(info.value).startswith(expected), str(info.value)


# ---------------------------------------------------------------- config


def test_map_from_config_inline_dataclass_and_dictconfig():
    cfg = MapConfig(start=[20, 20], goal=[300, 300], obstacles=[[100, 100, 150, 150]], name="t")
    m = map_from_config(cfg)
    assert m.name == "t" and m.obstacles == ((100.0, 100.0, 150.0, 150.0),)
    assert map_from_config(OmegaConf.structured(cfg)) == m


def test_map_from_config_errors():
    with pytest.raises(UsvConfigError, match=r"^map\.path: required when map\.source=file$"):
        map_from_config(MapConfig(source="file"))
    with pytest.raises(UsvConfigError, match=r"^map\.source: 'disk' is not one of inline, file"):
        MapConfig(source="disk")
    with pytest.raises(UsvConfigError, match=r"^map\.resample: 'always' is not one of"):
        MapConfig(start=[1, 1], goal=[5, 5], resample="always")
    with pytest.raises(UsvConfigError, match=r"^map\.start: required when map\.source=inline$"):
        map_from_config(MapConfig(goal=[5, 5]))
    blocked = MapConfig(start=[20, 20], goal=[300, 300], obstacles=[[0, 100, 320, 110]])
    with pytest.raises(UsvConfigError, match=r"^map\.goal: \[300, 300\] is unreachable"):
        map_from_config(blocked)
    with pytest.raises(UsvConfigError, match=r"^map\.clearance_cells: -2 must be >= 0"):
        MapConfig(start=[1, 1], goal=[5, 5], clearance_cells=-2)
    with pytest.raises(UsvConfigError, match=r"^map\.seed: -1 must be in \[0, 4294967295\]"):
        MapConfig(seed=-1)


def test_map_from_config_file_uses_clearance():
    cfg = MapConfig(source="file", path=str(DATA_DIR / "map_example.json"))
    assert map_from_config(cfg).name == "example"
    # obstacle [20, 0, 26, 30] inflated by 5 reaches the start? no; by 16 it covers start (4.5, 4.5)
    cfg.clearance_cells = 16.0
    with pytest.raises(UsvConfigError, match=r"^map\.start: .* \(in '.*map_example\.json'\)$"):
        map_from_config(cfg)


def test_map_pool_random_and_fixed():
    cfg = MapConfig(source="random", seed=3)
    pool = map_pool(cfg, 4, seed=11)
    assert len(pool) == 4 and len(set(pool)) == 4
    assert [m.name for m in pool] == [f"random-11-{i}" for i in range(4)]
    assert map_pool(cfg, 4, seed=11) == pool
    assert map_pool(cfg, 4, seed=12) != pool
    rng = np.random.default_rng(11)
    assert pool[0].obstacles == random_map(rng, RandomMapParams(), **PAPER_GRID).obstacles
    assert map_from_config(cfg).obstacles == map_pool(cfg, 1, seed=3)[0].obstacles
    fixed = MapConfig(start=[20, 20], goal=[300, 300])
    assert map_pool(fixed, 8, seed=0) == [map_from_config(fixed)]
    with pytest.raises(UsvConfigError, match=r"^map\.pool_size: 0 must be an integer >= 1"):
        map_pool(cfg, 0, seed=0)


# ---------------------------------------------------------------- stacking


def test_stack_obstacles_pads_with_zeros_and_mask():
    a = map_from_dict(small_map_dict(obstacles=[[1, 2, 3, 4]]))
    b = map_from_dict(small_map_dict(obstacles=[[5, 6, 7, 8], [9, 10, 11, 12], [0, 0, 1, 1]]))
    c = map_from_dict(small_map_dict(obstacles=[]))
    rects, mask = stack_obstacles([a, b, c])
    assert rects.shape == (3, 3, 4) and rects.dtype == torch.float32
    assert mask.shape == (3, 3) and mask.dtype == torch.bool
    assert mask.tolist() == [[True, False, False], [True, True, True], [False, False, False]]
    assert rects[0].tolist() == [[1, 2, 3, 4], [0, 0, 0, 0], [0, 0, 0, 0]]
    assert rects[1].tolist() == [[5, 6, 7, 8], [9, 10, 11, 12], [0, 0, 1, 1]]
    assert not rects[2].any()
    rects, mask = stack_obstacles([a, b], max_obstacles=5)
    assert rects.shape == (2, 5, 4) and mask.sum().item() == 4
    with pytest.raises(UsvConfigError, match=r"has 3 obstacles > max_obstacles 2"):
        stack_obstacles([a, b], max_obstacles=2)


def test_stack_obstacles_at_least_one_slot():
    c = map_from_dict(small_map_dict(obstacles=[]))
    rects, mask = stack_obstacles([c, c])
    assert rects.shape == (2, 1, 4) and not mask.any()


# ---------------------------------------------------------------- presets


@pytest.mark.parametrize("name", PRESETS)
def test_preset_header_and_schema(name):
    data = yaml.safe_load((PRESET_DIR / f"{name}.yaml").read_text())
    assert "defaults" not in data  # typed by the map node's schema, MapConfig
    cfg = preset_cfg(name)  # raises on unknown keys / wrong types
    assert cfg.source in ("inline", "file", "random")


@pytest.mark.parametrize("name", ["paper", "channel", "harbor", "cluttered"])
def test_inline_presets_are_valid(name):
    cfg = preset_cfg(name)
    m = map_from_config(cfg)
    assert m.name == name and m.size == (320, 320) and m.cell_size_m == 5.0
    validate_map(m, clearance_cells=cfg.clearance_cells)
    assert segment_blocked(m.start, m.goal, m.obstacles)


def test_paper_preset_geometry():
    """Start and goal in opposite corners, the straight line blocked, and the exact shortest path
    between the straight line and a grid path (a grid path plus its two end links is feasible)."""
    m = map_from_config(preset_cfg("paper"))
    assert m.start[0] < m.size[0] / 2 < m.goal[0] and m.start[1] < m.size[1] / 2 < m.goal[1]
    assert segment_blocked(m.start, m.goal, m.obstacles)

    def centre(p):
        return (math.floor(p[0]) + 0.5, math.floor(p[1]) + 0.5)

    ends = math.dist(m.start, centre(m.start)) + math.dist(m.goal, centre(m.goal))
    exact = path_length(shortest_path(m, 1.0))
    assert math.dist(m.start, m.goal) < exact <= grid_path_length(m, 1.0) + ends + 1e-9


def test_cluttered_preset_is_what_its_file_says():
    """Small disjoint rectangles of 8-22 cells, and the straight line blocked."""
    m = map_from_config(preset_cfg("cluttered"))
    rects = m.obstacles
    for x0, y0, x1, y1 in rects:
        assert 8 <= x1 - x0 <= 22 and 8 <= y1 - y0 <= 22
    for i, a in enumerate(rects):
        for b in rects[i + 1 :]:
            assert a[2] < b[0] or b[2] < a[0] or a[3] < b[1] or b[3] < a[1], (a, b)
    assert segment_blocked(m.start, m.goal, m.obstacles)


def test_random_preset():
    cfg = preset_cfg("random")
    assert cfg.source == "random" and cfg.resample == "per_episode" and cfg.seed == 0
    pool = map_pool(cfg, 3, seed=cfg.seed)
    for m in pool:
        validate_map(m, clearance_cells=cfg.clearance_cells)


def test_file_preset_requires_path_then_loads():
    cfg = preset_cfg("file")
    assert cfg.path is None
    with pytest.raises(UsvConfigError, match=r"^map\.path: required when map\.source=file$"):
        map_from_config(cfg)
    cfg.path = str(DATA_DIR / "map_example.yaml")
    assert map_from_config(cfg).name == "map_example"


# ---------------------------------------------------------------- load_map


def test_load_map_json_and_yaml_agree_and_round_trip(tmp_path):
    from_json = load_map(DATA_DIR / "map_example.json", clearance_cells=1.0)
    from_yaml = load_map(DATA_DIR / "map_example.yaml", clearance_cells=1.0)
    assert from_json.name == "example" and from_yaml.name == "map_example"
    assert from_json.start_heading_deg == 30.0 and from_yaml.start_heading_deg is None
    for field in ("size", "cell_size_m", "start", "goal", "obstacles"):
        assert getattr(from_json, field) == getattr(from_yaml, field)
    json_path = tmp_path / "m.json"
    json_path.write_text(json.dumps(from_json.to_dict()))
    assert load_map(json_path, clearance_cells=1.0) == from_json
    yaml_path = tmp_path / "m.yml"
    yaml_path.write_text(yaml.safe_dump(from_json.to_dict()))
    assert load_map(yaml_path, clearance_cells=1.0) == from_json


def test_load_map_errors(tmp_path):
    missing = tmp_path / "nope.json"
    with pytest.raises(UsvConfigError, match=r"^map\.path: file not found: '.*nope\.json'$"):
        load_map(missing, clearance_cells=1.0)
    with pytest.raises(UsvConfigError, match=r"^map\.path: '.*m\.txt' must end in one of"):
        load_map(tmp_path / "m.txt", clearance_cells=1.0)
    broken = tmp_path / "broken.json"
    broken.write_text("{ not json")
    with pytest.raises(UsvConfigError, match=r"^map\.path: cannot parse '.*broken\.json'"):
        load_map(broken, clearance_cells=1.0)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(small_map_dict(start=[400, 10])))
    with pytest.raises(UsvConfigError) as info:
        load_map(bad, clearance_cells=1.0)
    assert str(info.value) == (f"map.start: [400, 10] is outside the 320x320 map (in {str(bad)!r})")
    with pytest.raises(UsvConfigError, match=r"^map\.start: .* is inside map\.obstacles\[0\]"):
        load_map(DATA_DIR / "map_example.json", clearance_cells=16.0)

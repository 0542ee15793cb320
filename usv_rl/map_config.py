"""The `map` config group: where an env's maps come from.

A config describes one inline map (its own start, goal and obstacles), a map file, or a seeded
pool of random solvable maps (random rectangles, start and goal at opposite corners or anywhere).
:func:`map_pool` turns any of them into the list of :class:`usv_rl.maps.Map` an env samples from.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged
from usv_rl.maps import (
    MAX_OBSTACLES,
    MAX_SIDE_CELLS,
    Map,
    cell_of,
    checked_clearance,
    checked_size,
    in_inflated,
    is_reachable,
    load_map,
    map_from_dict,
    plain_value,
    validate_map,
)


class MapSource(StrEnum):
    """Where a map comes from."""

    inline = "inline"  # the config's own size, start, goal and obstacles
    file = "file"  # a JSON or YAML map file (map.path)
    random = "random"  # a seeded pool of random solvable maps


class Resample(StrEnum):
    """Which map of the pool a reset gives a boat."""

    fixed = "fixed"  # boat i keeps map i % pool size
    per_episode = "per_episode"  # every reset draws a map of the pool


class Placement(StrEnum):
    """Where random maps put start and goal."""

    corners = "corners"  # start near a random corner, goal near the opposite one
    anywhere = "anywhere"  # both uniform, at least min_start_goal_distance_cells apart


@dataclass
class RandomMapParams:
    """How random maps are drawn (ranges are inclusive [min, max])."""

    n_obstacles: list[int] = ranged(factory=lambda: [10, 20], ge=0, le=MAX_OBSTACLES)
    obstacle_size_cells: list[float] = ranged(factory=lambda: [10.0, 50.0], gt=0)
    placement: Placement = Placement.corners
    # Distance of start/goal from the map edges (corners: exact offset; anywhere: minimum).
    corner_margin_cells: float = ranged(20.0, ge=0)
    min_start_goal_distance_cells: float = ranged(150.0, ge=0)
    max_tries: int = ranged(100, ge=1)

    def __post_init__(self) -> None:
        where = "map.random"
        check_fields(self, where)
        for name in ("n_obstacles", "obstacle_size_cells"):
            pair = list(getattr(self, name))
            if len(pair) != 2:
                raise UsvConfigError(f"{where}.{name}: {pair} must have 2 values, got {len(pair)}")
            if pair[0] > pair[1]:
                raise UsvConfigError(f"{where}.{name}: {pair} must be [min, max] with min <= max")


@dataclass
class MapConfig:
    """Hydra schema of the `map` config group (`conf/map/*.yaml`): the paper's grid by default."""

    source: MapSource = MapSource.inline
    name: str = ""
    size: list[int] = ranged(factory=lambda: [320, 320], ge=1, le=MAX_SIDE_CELLS)  # [W, H] cells
    cell_size_m: float = ranged(5.0, gt=0)
    start: list[float] | None = ranged(None)  # [x, y] cells
    goal: list[float] | None = ranged(None)
    start_heading_deg: float | None = ranged(None)  # None: pointing at the goal
    # [[x_min, y_min, x_max, y_max], ...]; list[Any] because OmegaConf 2.3 does not convert ints
    # to floats when merging into a nested list[list[float]]; map_from_dict checks every value.
    obstacles: list[Any] = field(default_factory=list)
    path: str | None = None  # map file for source=file (JSON or YAML)
    clearance_cells: float = ranged(1.0, ge=0)
    resample: Resample = Resample.fixed
    # Random maps pre-generated per env; per_episode draws from this pool at each reset.
    pool_size: int = ranged(256, ge=1)
    seed: int = ranged(0, ge=0, le=2**32 - 1)
    random: RandomMapParams = field(default_factory=RandomMapParams)

    def __post_init__(self) -> None:
        check_fields(self, "map")


# ----------------------------------------------------------------------------------------------
# Random maps
# ----------------------------------------------------------------------------------------------


def _check_random_params(
    params: RandomMapParams, size: tuple[int, int], where: str
) -> tuple[int, int, float, float]:
    """(n_min, n_max, side_min, side_max), checked against the map size (the schema checked the
    rest)."""
    sides = plain_value(params.obstacle_size_cells)
    side_min, side_max = (float(v) for v in sides)
    if side_max > min(size):
        raise UsvConfigError(
            f"{where}.obstacle_size_cells: {sides} must not exceed the map's {min(size)} cells"
        )
    margin = float(params.corner_margin_cells)
    if 2 * margin >= min(size):
        raise UsvConfigError(
            f"{where}.corner_margin_cells: {margin:g} must be in [0, {min(size) / 2:g})"
        )
    n_min, n_max = (int(v) for v in params.n_obstacles)
    return n_min, n_max, side_min, side_max


def _draw_start_goal(
    rng: np.random.Generator, params: RandomMapParams, size: tuple[int, int]
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Start and goal: at opposite corners (placement=corners) or uniform (anywhere)."""
    width, height = size
    margin = float(params.corner_margin_cells)
    if params.placement == Placement.corners:
        flip_x, flip_y = rng.integers(0, 2, size=2)
        low, high = (margin, margin), (width - margin, height - margin)
        start = (high[0] if flip_x else low[0], high[1] if flip_y else low[1])
        goal = (low[0] if flip_x else high[0], low[1] if flip_y else high[1])
        return start, goal
    start_x, goal_x = rng.uniform(margin, width - margin, size=2)
    start_y, goal_y = rng.uniform(margin, height - margin, size=2)
    return (float(start_x), float(start_y)), (float(goal_x), float(goal_y))


def _blocks_point(rect: Sequence[float], point: Sequence[float], clearance: float) -> bool:
    """True when the inflated rectangle covers the point or the centre of the point's cell."""
    cell_x, cell_y = cell_of(point)
    centre = (cell_x + 0.5, cell_y + 0.5)
    return in_inflated(point, rect, clearance) or in_inflated(centre, rect, clearance)


def _draw_rect(
    rng: np.random.Generator,
    sides: tuple[float, float],
    size: tuple[int, int],
    keep_clear: Sequence[tuple[float, float]],
    clearance: float,
    max_tries: int,
) -> tuple[float, float, float, float] | None:
    """A rectangle inside the map that leaves `keep_clear` points free, or None if none found."""
    for _ in range(max_tries):
        w, h = rng.uniform(sides[0], sides[1], size=2)
        x_min = float(rng.uniform(0.0, size[0] - w))
        y_min = float(rng.uniform(0.0, size[1] - h))
        rect = (x_min, y_min, x_min + float(w), y_min + float(h))
        if not any(_blocks_point(rect, p, clearance) for p in keep_clear):
            return rect
    return None


def random_map(
    rng: np.random.Generator,
    params: RandomMapParams,
    *,
    size: Sequence[int],
    cell_size_m: float,
    clearance_cells: float,
    name: str = "random",
) -> Map:
    """Draw a solvable random map (heading towards the goal), retrying up to `max_tries` times."""
    where = "map.random"
    size = checked_size(size, "map.size")
    clearance = checked_clearance(clearance_cells, "map.clearance_cells")
    n_min, n_max, side_min, side_max = _check_random_params(params, size, where)
    for _ in range(params.max_tries):
        start, goal = _draw_start_goal(rng, params, size)
        if math.dist(start, goal) < params.min_start_goal_distance_cells:
            continue
        n_obstacles = int(rng.integers(n_min, n_max + 1))
        rects = [
            _draw_rect(rng, (side_min, side_max), size, (start, goal), clearance, params.max_tries)
            for _ in range(n_obstacles)
        ]
        if None in rects:
            continue
        m = Map(size, float(cell_size_m), start, goal, tuple(rects), None, name)
        if is_reachable(m, clearance):
            return m
    raise UsvConfigError(
        f"{where}: no solvable map after max_tries={params.max_tries} tries "
        f"(n_obstacles={plain_value(params.n_obstacles)}, "
        f"obstacle_size_cells={plain_value(params.obstacle_size_cells)}, size={list(size)})"
    )


# ----------------------------------------------------------------------------------------------
# From config
# ----------------------------------------------------------------------------------------------


def map_from_config(cfg_map: Any) -> Map:
    """The validated map of a `MapConfig`/DictConfig; for source=random, the pool's first map."""
    clearance = checked_clearance(cfg_map.clearance_cells, "map.clearance_cells")
    if cfg_map.source == MapSource.random:
        return map_pool(cfg_map, 1, cfg_map.seed)[0]
    if cfg_map.source == MapSource.file:
        if cfg_map.path is None or cfg_map.path == "":
            raise UsvConfigError("map.path: required when map.source=file")
        return load_map(cfg_map.path, clearance_cells=clearance)
    for key in ("start", "goal"):
        if getattr(cfg_map, key) is None:
            raise UsvConfigError(f"map.{key}: required when map.source=inline")
    data = {
        "name": cfg_map.name,
        "size": cfg_map.size,
        "cell_size_m": cfg_map.cell_size_m,
        "start": cfg_map.start,
        "goal": cfg_map.goal,
        "start_heading_deg": cfg_map.start_heading_deg,
        "obstacles": cfg_map.obstacles,
    }
    m = map_from_dict(data, where="map")
    validate_map(m, clearance_cells=clearance, where="map")
    return m


def map_pool(cfg_map: Any, n: int, seed: int) -> list[Map]:
    """`n` random maps from `default_rng(seed)` for source=random; else the single fixed map."""
    if cfg_map.source != MapSource.random:
        return [map_from_config(cfg_map)]
    if not isinstance(n, int) or n < 1:
        raise UsvConfigError(f"map.pool_size: {n!r} must be an integer >= 1")
    rng = np.random.default_rng(seed)
    base = cfg_map.name or "random"
    return [
        random_map(
            rng,
            cfg_map.random,
            size=cfg_map.size,
            cell_size_m=cfg_map.cell_size_m,
            clearance_cells=cfg_map.clearance_cells,
            name=f"{base}-{seed}-{i}",
        )
        for i in range(n)
    ]

"""Plan with A*, Theta* or the exact shortest path, sail the plans in the env, score them.

The plans are sailed by the line-of-sight follower in the same env as the agents and scored by
:func:`usv_rl.evaluation.summarize`, so reward, steps, path length and turns come from the same
metric code; the record adds the planning time and the planned and shortest path lengths.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from usv_rl.env import DISCRETE5_STEER, ActionSpace, at_map_starts, make_env
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import episode_bounds_m, run_episodes, summarize
from usv_rl.fields import as_schema, check_fields, ranged
from usv_rl.map_config import MapSource, map_from_config, map_pool
from usv_rl.maps import Map
from usv_rl.planners.avoidance import AvoidanceConfig, VelocityObstacleAvoider
from usv_rl.planners.follower import (
    FollowerConfig,
    LOSFollower,
    max_turn_deg,
    min_speed_fraction,
)
from usv_rl.planners.grid import astar, theta_star
from usv_rl.planners.visibility import path_length, shortest_path, shortest_path_length_m
from usv_rl.plots import plot_paths, save_png

PLAN_COLOR = "darkorange"
SAILED_COLOR = "navy"


class PlannerName(StrEnum):
    """The reference planners."""

    astar = "astar"  # optimal on the 8-connected grid
    theta_star = "theta_star"  # any-angle
    shortest_path = "shortest_path"  # exact: visibility graph + Dijkstra


PLANNERS: dict[PlannerName, Callable[..., np.ndarray]] = {
    PlannerName.astar: astar,
    PlannerName.theta_star: theta_star,
    PlannerName.shortest_path: shortest_path,
}


@dataclass
class PlannerConfig:
    """A planner and the follower that sails its plans (``conf/planner/*.yaml``)."""

    name: PlannerName = PlannerName.astar
    clearance_cells: float | None = ranged(None, ge=0)  # None: the map's clearance_cells
    # Extra clearance planned for where the map allows it (a map that is unreachable with it,
    # or whose start or goal lies within it, is planned with 1 cell less at a time, down to
    # clearance_cells): room for the follower's corner cutting and drift (3: chosen with the
    # follower's look-ahead, see FollowerConfig).
    margin_cells: float = ranged(3.0, ge=0)
    follower: FollowerConfig = field(default_factory=FollowerConfig)
    # velocity-obstacle collision avoidance against target ships (off: blind to traffic)
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig)

    def __post_init__(self) -> None:
        check_fields(self, "planner")


def planning_maps(cfg: Any, episodes: int = 1) -> list[Map]:
    """The maps to plan on: ``episodes`` seeded random maps for map=random, else the one map."""
    if cfg.map.source == MapSource.random:
        return map_pool(cfg.map, episodes, cfg.map.seed)
    if episodes != 1:
        raise UsvConfigError(
            f"episodes: {episodes} needs map=random (a fixed map is planned and sailed once)"
        )
    return [map_from_config(cfg.map)]


def map_label(cfg: Any, maps: Sequence[Map]) -> str:
    """The record's map name: the single map's name, else the config's name or source."""
    if len(maps) == 1 and maps[0].name:
        return maps[0].name
    return cfg.map.name or str(cfg.map.source)


def plan_with_margin(
    plan: Callable[..., np.ndarray], m: Map, clearance: float, margin: float
) -> tuple[np.ndarray, float]:
    """The plan at the largest of ``clearance + margin``, ``clearance + margin - 1``, ... (cells)
    that the map allows, ``clearance`` last; and the clearance it was planned at."""
    extra = margin
    while extra > 0:
        try:
            return plan(m, clearance + extra), clearance + extra
        except UsvConfigError:  # start or goal within it, or no way through with it
            extra -= 1.0
    return plan(m, clearance), clearance


def plan_and_sail(
    cfg: Any, maps: Sequence[Map] | None = None
) -> tuple[dict[str, Any], dict[str, Any], list[np.ndarray]]:
    """Plan ``cfg.planner`` on every map, sail all plans at once with the LOS follower, score.

    Returns the eval.json-style record (plus planning time and planned / shortest lengths), the
    per-boat results of :func:`usv_rl.evaluation.run_episodes` and the planned paths [K, 2]. The
    record's ``path_ratio`` is over the bound at the map's clearance, as every method's is;
    ``shortest_path_length_m`` is at the planner's clearance (the same unless
    ``planner.clearance_cells`` is set).
    Planning times are wall-clock per map, after one untimed warm-up run on the first map, and
    include the attempts at larger clearances that ``planner.margin_cells`` makes.
    """
    planner = cfg.planner
    plan = PLANNERS[PlannerName(planner.name)]
    clearance = float(
        cfg.map.clearance_cells if planner.clearance_cells is None else planner.clearance_cells
    )
    maps = planning_maps(cfg) if maps is None else list(maps)

    plan(maps[0], clearance)  # untimed warm-up: the first call pays one-off allocation costs
    paths, times_ms, planned_clearances = [], [], []
    for m in maps:
        tick = time.perf_counter()
        path, used = plan_with_margin(plan, m, clearance, float(planner.margin_cells))
        times_ms.append((time.perf_counter() - tick) * 1000.0)
        paths.append(path)
        planned_clearances.append(used)
    planned_m = [path_length(p) * m.cell_size_m for p, m in zip(paths, maps, strict=True)]
    shortest_m = [shortest_path_length_m(m, clearance) for m in maps]

    # the follower is a few tensor ops per step: planners sail on the CPU whatever cfg.device is
    sail_cfg = OmegaConf.merge(at_map_starts(cfg), {"device": "cpu"})  # no exploring starts
    env = make_env(sail_cfg, batch_size=len(maps), maps=maps)
    discrete = DISCRETE5_STEER if sail_cfg.env.action_space == ActionSpace.discrete5 else None
    follower = LOSFollower(
        paths,
        as_schema(planner.follower, FollowerConfig, "planner.follower"),
        max_turn_deg(sail_cfg.env),
        discrete_steer=discrete,
    )
    avoidance = as_schema(planner.avoidance, AvoidanceConfig, "planner.avoidance")
    if avoidance.enabled:
        if discrete is not None:
            raise UsvConfigError(
                "planner.avoidance.enabled: true needs env.action_space=continuous"
                " (velocity obstacles choose a steer between the discrete commands)"
            )
        follower = VelocityObstacleAvoider(
            follower,
            avoidance,
            max_turn_deg(sail_cfg.env),
            env.base_env.own_speed_cells,
            env.base_env.traffic_cfg.radius_cells,
            min_speed_fraction(sail_cfg.env),
        )
    per_boat = run_episodes(env, follower)

    record = summarize(
        per_boat,
        algorithm=str(planner.name),
        map_name=map_label(cfg, maps),
        bounds_m=episode_bounds_m(maps, len(maps), cfg.map.clearance_cells),
        env=env,
    )
    record.update(
        {
            "planning_time_ms": float(statistics.median(times_ms)),
            "planning_time_ms_per_map": times_ms,
            "planned_length_m": float(np.mean(planned_m)),
            "planned_length_m_per_map": planned_m,
            "shortest_path_length_m": float(np.mean(shortest_m)),
            "shortest_path_length_m_per_map": shortest_m,
            "clearance_cells": clearance,
            "planned_clearance_cells_per_map": planned_clearances,
        }
    )
    return record, per_boat, paths


def save_picture(
    m: Map,
    planner: str,
    path: np.ndarray,
    sailed: np.ndarray,
    out: str | Path,
    flows: dict[str, tuple[float, float]] | None = None,
) -> Path:
    """Map with the planned path and the sailed trajectory (and the current and wind), as a
    PNG."""
    fig = plot_paths(
        m,
        {f"{planner} plan": path, "sailed": sailed},
        colors={f"{planner} plan": PLAN_COLOR, "sailed": SAILED_COLOR},
        title=f"{planner} on {m.name or 'map'}",
        flows=flows,
    )
    return save_png(fig, out)

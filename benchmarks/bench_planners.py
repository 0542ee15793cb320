"""Time the reference planners on seeded random maps; print a table, write planners.json.

Run: PYTHONPATH=. .venv/bin/python benchmarks/bench_planners.py [--n-maps 20] [--size 320]
Each map's time is the best of `--repeats` runs (the machine is shared); the table gives the
median and 90th percentile over maps. If the optional `pathfinding` package is importable, its
A* (no corner cutting) on the same occupancy grid is timed too, for comparison.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

import numpy as np

from usv_rl.map_config import RandomMapParams, random_map
from usv_rl.maps import occupancy_grid
from usv_rl.planners import astar, path_length, shortest_path, theta_star
from usv_rl.planners.grid import grid_graph
from usv_rl.tracking import provenance


@dataclass
class BenchConfig:
    """Benchmark settings (command-line flags of the same names override them)."""

    n_maps: int = 20
    size: int = 320
    clearance: float = 1.0
    cell_size_m: float = 5.0
    repeats: int = 3
    seed: int = 0
    out: str = "outputs/benchmarks/planners.json"


def best_ms(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    """Best wall time of `repeats` calls in milliseconds, and the last result."""
    best, result = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, (time.perf_counter() - t0) * 1e3)
    return best, result


def pathfinding_astar(free: np.ndarray, m) -> Callable[[], object] | None:
    """A* of the `pathfinding` package on the same grid, or None when it is not installed."""
    try:
        from pathfinding.core.diagonal_movement import DiagonalMovement
        from pathfinding.core.grid import Grid
        from pathfinding.finder.a_star import AStarFinder
    except ImportError:
        return None
    matrix = free.T.astype(int).tolist()  # pathfinding indexes matrix[y][x]; 1 = walkable
    start, goal = (int(m.start[0]), int(m.start[1])), (int(m.goal[0]), int(m.goal[1]))

    def run() -> object:
        grid = Grid(matrix=matrix)
        finder = AStarFinder(diagonal_movement=DiagonalMovement.only_when_no_obstacle)
        return finder.find_path(grid.node(*start), grid.node(*goal), grid)

    return run


def main() -> None:
    """Parse flags, time every planner on every map, print and save the summary."""
    defaults = BenchConfig()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, value in asdict(defaults).items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    cfg = BenchConfig(**vars(parser.parse_args()))

    rng = np.random.default_rng(cfg.seed)
    size = (cfg.size, cfg.size)
    maps = [
        random_map(
            rng,
            RandomMapParams(),
            size=size,
            cell_size_m=cfg.cell_size_m,
            clearance_cells=cfg.clearance,
            name=f"bench-{i}",
        )
        for i in range(cfg.n_maps)
    ]
    timings: dict[str, list[float]] = {
        "occupancy_grid": [],
        "grid_build": [],
        "astar_query": [],
        "astar_total": [],
        "theta_star_query": [],
        "shortest_path": [],
    }
    lengths: dict[str, list[float]] = {"shortest_path": [], "theta_star": [], "astar": []}
    c, reps = cfg.clearance, cfg.repeats
    for m in maps:
        timings["occupancy_grid"].append(best_ms(partial(occupancy_grid, m, c), reps)[0])
        ms, graph = best_ms(partial(grid_graph, m, c), reps)
        timings["grid_build"].append(ms)
        ms, grid_path = best_ms(partial(astar, m, c, graph=graph), reps)
        timings["astar_query"].append(ms)
        timings["astar_total"].append(best_ms(partial(astar, m, c), reps)[0])
        ms, any_angle = best_ms(partial(theta_star, m, c, graph=graph), reps)
        timings["theta_star_query"].append(ms)
        ms, exact = best_ms(partial(shortest_path, m, c), reps)
        timings["shortest_path"].append(ms)
        other = pathfinding_astar(graph.free, m)
        if other is not None:
            timings.setdefault("pathfinding_astar", []).append(best_ms(other, reps)[0])
        lengths["shortest_path"].append(path_length(exact))
        lengths["theta_star"].append(path_length(any_angle))
        lengths["astar"].append(path_length(grid_path))

    summary = {
        name: {"median_ms": float(np.median(v)), "p90_ms": float(np.percentile(v, 90))}
        for name, v in timings.items()
    }
    exact_len = np.array(lengths["shortest_path"])
    ratios = {
        name: {
            "mean": float(np.mean(np.array(v) / exact_len)),
            "max": float(np.max(np.array(v) / exact_len)),
        }
        for name, v in lengths.items()
    }
    print(
        f"{cfg.n_maps} random {cfg.size}x{cfg.size} maps, clearance {cfg.clearance:g}, "
        f"best of {cfg.repeats} per map"
    )
    print(f"{'planner':<20} {'median ms':>10} {'p90 ms':>10}")
    for name, row in summary.items():
        print(f"{name:<20} {row['median_ms']:>10.2f} {row['p90_ms']:>10.2f}")
    print(f"{'length / exact':<20} {'mean':>10} {'max':>10}")
    for name, row in ratios.items():
        print(f"{name:<20} {row['mean']:>10.4f} {row['max']:>10.4f}")

    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "config": asdict(cfg),
        **provenance(),
        "timings": summary,
        "length_ratio_to_shortest": ratios,
        "per_map": {"timings_ms": timings, "lengths_cells": lengths},
    }
    out.write_text(json.dumps(record, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

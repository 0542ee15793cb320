"""``usv-plan``: plan a path with A*, Theta* or the exact shortest path, sail it, score it.

    usv-plan map=paper                                # A* -> outputs/plan/paper_astar.json (+ .png)
    usv-plan planner=theta_star map=cluttered out=theta.json
    usv-plan map=random episodes=20 env=fossen3dof    # 20 random maps, one boat each

The plan is sailed in the same env as the agents by the line-of-sight follower and scored by
:func:`usv_rl.evaluation.summarize`, so reward, steps, path length and turns come from the same
metric code; the record adds the planning time and the planned and shortest path lengths.
``planner=``, ``clearance=``, ``episodes=``, ``out=`` and ``picture=`` belong to this command;
every other argument is a Hydra override.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from usv_rl.errors import UsvConfigError, run_cli, split_app_args
from usv_rl.maps import Map
from usv_rl.planners import astar, path_length, shortest_path, theta_star

APP_KEYS = ("planner", "clearance", "episodes", "out", "picture")
PLANNERS: dict[str, Callable[..., np.ndarray]] = {
    "astar": astar,
    "theta_star": theta_star,
    "shortest_path": shortest_path,
}
OUT_DIR = Path("outputs/plan")
PLAN_COLOR = "darkorange"
SAILED_COLOR = "navy"


def parse_args(argv: Sequence[str]) -> tuple[dict[str, str], list[str]]:
    """Split ``key=value`` arguments into this app's options and Hydra overrides."""
    return split_app_args(list(argv), APP_KEYS)


def compose_config(overrides: Sequence[str]) -> DictConfig:
    """The composed config; Hydra/OmegaConf errors become one-line UsvConfigErrors."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from usv_rl import compose

    def first_line(err: BaseException) -> str:
        text = str(err).strip()
        return text.splitlines()[0] if text else type(err).__name__

    try:
        return compose(list(overrides))
    except (HydraException, OmegaConfBaseException) as err:
        message = first_line(err)
        if err.__cause__ is not None:
            message += f" ({first_line(err.__cause__)})"
        raise UsvConfigError(f"overrides: {message}") from None


def check_planner(planner: str) -> Callable[..., np.ndarray]:
    """The planner function of a name."""
    if planner not in PLANNERS:
        raise UsvConfigError(f"planner: {planner!r} is not one of {', '.join(PLANNERS)}")
    return PLANNERS[planner]


def planning_maps(cfg: DictConfig, episodes: int = 1) -> list[Map]:
    """The maps to plan on: ``episodes`` seeded random maps for map=random, else the one map."""
    from usv_rl.maps import map_from_config, map_pool

    if cfg.map.source == "random":
        return map_pool(cfg.map, episodes, cfg.map.seed)
    if episodes != 1:
        raise UsvConfigError(
            f"episodes: {episodes} needs map=random (a fixed map is planned and sailed once)"
        )
    return [map_from_config(cfg.map)]


def map_label(cfg: DictConfig, maps: Sequence[Map]) -> str:
    """The record's map name: the single map's name, else the config's name or source."""
    if len(maps) == 1 and maps[0].name:
        return maps[0].name
    return cfg.map.name or cfg.map.source


def plan_and_sail(
    cfg: DictConfig,
    planner: str = "astar",
    clearance: float | None = None,
    maps: Sequence[Map] | None = None,
) -> tuple[dict[str, Any], dict[str, Any], list[np.ndarray]]:
    """Plan on every map, sail all plans at once with the LOS follower, score them.

    Returns the eval.json-style record (plus planning time and planned / shortest lengths), the
    per-boat results of :func:`usv_rl.evaluation.run_episodes` and the planned paths [K, 2].
    Planning times are wall-clock per map, after one untimed warm-up run on the first map.
    """
    from usv_rl import make_env
    from usv_rl.env import DISCRETE5_STEER
    from usv_rl.evaluation import run_episodes, summarize
    from usv_rl.planners.follower import LOSFollower, follower_config

    plan = check_planner(planner)
    clearance = float(cfg.map.clearance_cells if clearance is None else clearance)
    if not clearance >= 0:
        raise UsvConfigError(f"clearance: {clearance:g} must be >= 0")
    maps = planning_maps(cfg) if maps is None else list(maps)

    plan(maps[0], clearance)  # untimed warm-up: the first call pays one-off allocation costs
    paths, times_ms = [], []
    for m in maps:
        tick = time.perf_counter()
        paths.append(plan(m, clearance))
        times_ms.append((time.perf_counter() - tick) * 1000.0)
    cell_m = [float(m.cell_size_m) for m in maps]
    planned_m = [path_length(p) * c for p, c in zip(paths, cell_m, strict=True)]
    shortest_m = [
        path_length(shortest_path(m, clearance)) * c for m, c in zip(maps, cell_m, strict=True)
    ]

    sail_cfg = OmegaConf.merge(cfg, {"map": {"resample": "fixed"}})
    env = make_env(sail_cfg, batch_size=len(maps), maps=maps)
    discrete = DISCRETE5_STEER if sail_cfg.env.action_space == "discrete5" else None
    follower = LOSFollower(paths, follower_config(sail_cfg.env), discrete_steer=discrete)
    per_boat = run_episodes(env, follower)

    record = summarize(per_boat, algorithm=planner, map_name=map_label(cfg, maps))
    record.update(
        {
            "planning_time_ms": float(statistics.median(times_ms)),
            "planning_time_ms_per_map": times_ms,
            "planned_length_m": float(np.mean(planned_m)),
            "planned_length_m_per_map": planned_m,
            "shortest_path_length_m": float(np.mean(shortest_m)),
            "shortest_path_length_m_per_map": shortest_m,
            "clearance_cells": clearance,
        }
    )
    return record, per_boat, paths


def save_picture(
    m: Map, planner: str, path: np.ndarray, sailed: np.ndarray, out: str | Path
) -> Path:
    """Map with the planned path and the sailed trajectory, as a PNG."""
    from usv_rl.plots import plot_paths, save_png

    fig = plot_paths(
        m,
        {f"{planner} plan": path, "sailed (LOS)": sailed},
        colors={f"{planner} plan": PLAN_COLOR, "sailed (LOS)": SAILED_COLOR},
        title=f"{planner} on {m.name or 'map'}",
    )
    return save_png(fig, out)


def _number(options: dict[str, str], key: str, kind: type, default: Any) -> Any:
    """Option ``key`` converted with ``kind`` (int or float); one-line error when it fails."""
    if key not in options:
        return default
    try:
        return kind(options[key])
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise UsvConfigError(f"{key}: {options[key]!r} is not {what}") from None


def main(argv: Sequence[str]) -> dict[str, Any]:
    """Parse the arguments, plan, sail, write the JSON record and the picture."""
    from usv_rl.evaluation import write_json

    options, overrides = parse_args(argv)
    planner = options.get("planner", "astar")
    check_planner(planner)
    episodes = _number(options, "episodes", int, 1)
    if episodes < 1:
        raise UsvConfigError(f"episodes: {episodes} must be at least 1")
    clearance = _number(options, "clearance", float, None)
    cfg = compose_config(overrides)
    maps = planning_maps(cfg, episodes)
    record, per_boat, paths = plan_and_sail(cfg, planner, clearance, maps)

    out = Path(options.get("out") or OUT_DIR / f"{record['map']}_{planner}.json")
    picture = Path(options.get("picture") or out.with_suffix(".png"))
    write_json(record, out)
    save_picture(maps[0], planner, paths[0], per_boat["trajectories"][0], picture)
    print(f"wrote {out} and {picture}")
    print(
        f"{planner} on {record['map']}: planning {record['planning_time_ms']:.1f} ms, "
        f"planned {record['planned_length_m']:.1f} m "
        f"(shortest {record['shortest_path_length_m']:.1f} m), "
        f"sailed {record['path_length_m']} m, success {record['success_rate']:.2f}, "
        f"collisions {record['collisions']:g}, turns {record['turns']}"
    )
    return record


@run_cli
def cli(argv: list[str] | None = None) -> None:
    """Console script ``usv-plan``."""
    main(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    cli()

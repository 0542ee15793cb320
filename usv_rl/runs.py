"""Run records for Table 4: run a method's seed, or read what one left behind.

A learner's seed is trained by :func:`usv_rl.training.train`; A* is planned and sailed by
:func:`usv_rl.planners.sailing.plan_and_sail` in the same env. Either way the result becomes a
run record (``table4_run.json``, see :mod:`usv_rl.report`). Finished runs are also read back
from folders (a table's own ``out_dir``, ``usv-train -m`` job folders) and MLflow experiments.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from usv_rl.algos import make_agent, restore_evaluated_policy
from usv_rl.checkpoint import CHECKPOINT_NAME, load_checkpoint
from usv_rl.env import at_map_starts, make_env
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import HELD_OUT, episode_bounds_m, evaluation_sets, run_episodes
from usv_rl.jsonfile import plain
from usv_rl.maps import Map
from usv_rl.planners.sailing import plan_and_sail
from usv_rl.report import LEARNERS, Method, training_summary
from usv_rl.saved_config import read_saved_config
from usv_rl.tracking import finished_runs
from usv_rl.training import train

RUN_FILE = "table4_run.json"
HISTORY_KEYS = ("episode_reward", "step_count")  # what Figures 5 and 6 plot
GRID_MAPS = 20  # maps of a set of several (held-out, a random pool) that Figure 4's grid draws
# Top-level keys of a usv-table4 config that say which runs to make, not what a run does.
BOOKKEEPING_KEYS = (
    "methods", "traffic_methods", "seeds", "smooth", "algo_options", "out_dir", "from_sweep",
)  # fmt: skip

_SET_INFO: dict[str, tuple[dict[str, Any], dict[str, Any], dict[str, float | None]]] = {}


def container(cfg: Any) -> Any:
    """A config as plain JSON-ready builtins, interpolations resolved."""
    return plain(OmegaConf.to_container(cfg, resolve=True, enum_to_str=True))


def set_info(
    cfg: Any,
) -> tuple[dict[str, Any], dict[str, list[dict[str, Any]]], dict[str, float | None]]:
    """Per evaluation set of ``cfg``: its first map (a dict), the first :data:`GRID_MAPS` maps
    of the sets of several maps, and the shortest-path lower bound (m): the exact shortest
    length averaged over the set's episodes (cached per map config)."""
    key = json.dumps([container(cfg.map), container(cfg.budget)], sort_keys=True)
    if key in _SET_INFO:
        return _SET_INFO[key]
    first_maps, grid_maps, bounds = {}, {}, {}
    for name, (maps, set_cfg) in evaluation_sets(cfg).items():
        first_maps[name] = maps[0].to_dict()
        if grid := grid_of(maps, set_cfg):
            grid_maps[name] = [m.to_dict() for m in grid]
        lengths = episode_bounds_m(maps, len(maps), float(cfg.map.clearance_cells))
        bounds[name] = float(lengths.mean()) if np.isfinite(lengths).all() else None
    _SET_INFO[key] = (first_maps, grid_maps, bounds)
    return first_maps, grid_maps, bounds


def figure_cfg(cfg: Any) -> Any:
    """``cfg`` at the map's start (:func:`at_map_starts`) without jitter, on the CPU (a table
    may be drawn where its runs' GPU is not): the Figure-4 rollouts."""
    still = {"start_jitter_cells": 0.0, "start_heading_jitter_deg": 0.0}
    return OmegaConf.merge(at_map_starts(cfg), {"env": still, "device": "cpu"})


def greedy_paths(
    cfg: Any, checkpoint: Path
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The trained agent's greedy path (cells) on the first map of every evaluation set, the
    target ships' tracks of the sets that have traffic (see :func:`add_episode`), and its path
    on each of the first :data:`GRID_MAPS` maps of the sets of several maps."""
    sets = evaluation_sets(cfg)
    some_map = [next(iter(sets.values()))[0][0]]  # the agent's env needs no whole random pool
    agent = make_agent(
        cfg.algo, make_env(figure_cfg(cfg), cfg.algo.num_envs, seed=cfg.seed, maps=some_map)
    )
    state = load_checkpoint(checkpoint)
    restore_evaluated_policy(agent, state, checkpoint, cfg.budget.keep_best)
    paths: dict[str, Any] = {}
    ship_tracks: dict[str, Any] = {}
    grid_paths: dict[str, Any] = {}
    for name, (maps, set_cfg) in sets.items():
        env = make_env(figure_cfg(set_cfg), batch_size=1, maps=maps[:1], seed=cfg.seed)
        add_episode(paths, ship_tracks, name, run_episodes(env, agent.greedy_policy))
        if grid := grid_of(maps, set_cfg):
            env = make_env(figure_cfg(set_cfg), batch_size=len(grid), maps=grid, seed=cfg.seed)
            grid_paths[name] = tracks(run_episodes(env, agent.greedy_policy))
    return paths, ship_tracks, grid_paths


def grid_of(maps: Sequence[Map], set_cfg: Any) -> list[Map]:
    """The first :data:`GRID_MAPS` distinct maps of a set; none where it has one map (the paper
    map's jittered episodes) or target ships (the grid draws the own boat's track only)."""
    if OmegaConf.select(set_cfg, "traffic.mode", default="none") != "none":
        return []
    grid, seen = [], []
    for m in maps:
        as_dict = m.to_dict()
        if as_dict not in seen:
            seen.append(as_dict)
            grid.append(m)
        if len(grid) == GRID_MAPS:
            break
    return grid if len(grid) > 1 else []


def tracks(per_boat: dict[str, Any]) -> list[Any]:
    """Every episode's own track [T, 2] of ``per_boat``, as lists."""
    return [np.asarray(track).tolist() for track in per_boat["trajectories"]]


def add_episode(
    paths: dict[str, Any], ship_tracks: dict[str, Any], name: str, per_boat: dict[str, Any]
) -> None:
    """The first episode of ``per_boat`` as set ``name`` of a run's ``paths`` (own track
    [T, 2]) and, with traffic, of its ``ship_tracks`` (``position`` [T, S, 2], ``mask`` [S])."""
    paths[name] = np.asarray(per_boat["trajectories"][0]).tolist()
    if "ship_position_tracks" in per_boat:
        ship_tracks[name] = {
            "position": np.asarray(per_boat["ship_position_tracks"][0]).tolist(),
            "mask": np.asarray(per_boat["ship_mask"][0]).tolist(),
        }


def fill_paths(runs: Sequence[dict[str, Any]]) -> None:
    """Roll out the Figure-4 paths, and the grid's, that a run read from a sweep or an older
    table lacks (the paths it has stay): a learner's from its checkpoint, A*'s by planning it
    again. A record whose maps cannot be built any more (a map file gone) gets no grid."""
    for run in runs:
        config = run.get("config")
        if config is None or (complete(run) and "grid_maps" in run):
            continue
        cfg = read_saved_config(config)
        if "grid_maps" not in run:
            try:
                run["grid_maps"] = set_info(cfg)[1]
            except UsvConfigError:
                run["grid_maps"] = {}
        if complete(run):
            continue
        checkpoint = run.get("checkpoint")
        if run["method"] in (Method.astar, Method.astar_vo):
            paths, ship_tracks, grid_paths = astar_paths(cfg, run["method"])
        elif checkpoint and Path(checkpoint).is_file():
            paths, ship_tracks, grid_paths = greedy_paths(cfg, Path(checkpoint))
        else:
            continue
        found_parts = {"paths": paths, "ship_tracks": ship_tracks, "grid_paths": grid_paths}
        for key, found in found_parts.items():
            have = run.setdefault(key, {})
            have.update({name: value for name, value in found.items() if name not in have})


def complete(run: Mapping[str, Any]) -> bool:
    """Whether a run record has the Figure-4 path of every set and the grid of every grid set."""
    has_grids = set(run.get("grid_maps", {})) <= set(run.get("grid_paths", {}))
    return set(run["maps"]) <= set(run["paths"]) and has_grids


def make_run(
    method: str,
    seed: int,
    records: Mapping[str, Mapping[str, Any]],
    *,
    cfg: Any = None,
    history: Mapping[str, Sequence[float]] | None = None,
    paths: Mapping[str, Any] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """The per-run record (``table4_run.json``) the table and the figures are built from.

    ``records`` are eval.json's (set name -> record); ``cfg`` (the run's config, when known)
    gives the maps of Figure 4 and of its grids and the shortest-path lower bounds.
    """
    history = {key: list((history or {}).get(key, [])) for key in HISTORY_KEYS}
    maps, grid_maps, bounds = set_info(cfg) if cfg is not None else ({}, {}, {})
    run = {
        "method": method,
        "seed": int(seed),
        "train_set": next((name for name in records if name != HELD_OUT), next(iter(records))),
        "eval": {name: {**record, "map": name} for name, record in records.items()},
        "training": training_summary(history) if method in LEARNERS else {},
        "history": history,
        "paths": dict(paths or {}),
        "maps": maps,
        "grid_maps": grid_maps,
        "lower_bound_m": bounds,
        "config": container(cfg) if cfg is not None else None,
        **extra,
    }
    return plain(run)


def learner_run(cfg: Any, run_dir: Path, overrides: Sequence[str]) -> dict[str, Any]:
    """Train one learner seed in ``run_dir`` and build its run record."""
    result = train(cfg, run_dir, overrides)
    paths, ship_tracks, grid_paths = greedy_paths(cfg, result.run_dir / CHECKPOINT_NAME)
    return make_run(
        cfg.algo.name,
        cfg.seed,
        result.eval,
        cfg=cfg,
        history=result.history,
        paths=paths,
        ship_tracks=ship_tracks,
        grid_paths=grid_paths,
        run_id=result.run_id,
        counters=result.counters,  # frames, training time, restarts (algo.restart_frames)
    )


def astar_run(cfg: Any, method: str = Method.astar) -> dict[str, Any]:
    """Plan A* on every evaluation set's maps and sail it with the LOS follower; for
    ``astar_vo`` with velocity-obstacle avoidance of the target ships on top."""
    astar = astar_cfg(cfg, method)
    records = {}
    for name, (maps, set_cfg) in evaluation_sets(astar).items():
        record, _, _ = plan_and_sail(set_cfg, maps=maps)
        records[name] = {**record, "algorithm": method}
    paths, ship_tracks, grid_paths = astar_paths(cfg, method)
    return make_run(
        method,
        cfg.seed,
        records,
        cfg=cfg,
        paths=paths,
        ship_tracks=ship_tracks,
        grid_paths=grid_paths,
    )


def astar_cfg(cfg: Any, method: str) -> Any:
    """``cfg`` with the A* planner, and velocity-obstacle avoidance for ``astar_vo``."""
    avoidance = {"enabled": method == Method.astar_vo}
    return OmegaConf.merge(cfg, {"planner": {"name": "astar", "avoidance": avoidance}})


def astar_paths(cfg: Any, method: str) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """A*'s sailed paths as :func:`greedy_paths` gives a learner's."""
    paths: dict[str, Any] = {}
    ship_tracks: dict[str, Any] = {}
    grid_paths: dict[str, Any] = {}
    for name, (maps, set_cfg) in evaluation_sets(astar_cfg(cfg, method)).items():
        _, per_boat, _ = plan_and_sail(figure_cfg(set_cfg), maps=maps[:1])
        add_episode(paths, ship_tracks, name, per_boat)
        if grid := grid_of(maps, set_cfg):
            _, per_boat, _ = plan_and_sail(figure_cfg(set_cfg), maps=grid)
            grid_paths[name] = tracks(per_boat)
    return paths, ship_tracks, grid_paths


def identity(config: Any) -> Any:
    """What decides a run's result: its config less the table's bookkeeping (seeds list...)."""
    if not isinstance(config, Mapping):
        return config
    return {key: value for key, value in config.items() if key not in BOOKKEEPING_KEYS}


def reusable(run_dir: Path, cfg: Any) -> dict[str, Any] | None:
    """A finished run of this very config in ``run_dir``, if there is one."""
    path = run_dir / RUN_FILE
    if not path.is_file():
        return None
    try:
        run = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    try:  # a run saved before a field was added reads back with it, as it ran
        saved = container(read_saved_config(run.get("config")))
    except (UsvConfigError, ValueError, TypeError):  # none, or not a config of today's schemas
        return None
    if identity(saved) != identity(container(cfg)):
        return None
    return with_checkpoint(run, run_dir)


def with_checkpoint(run: dict[str, Any], run_dir: Path) -> dict[str, Any]:
    """``run`` with the checkpoint its folder holds (a table's learner runs, for fill_paths)."""
    if (run_dir / CHECKPOINT_NAME).is_file():
        run.setdefault("checkpoint", str(run_dir / CHECKPOINT_NAME))
    return run


def job_folder_run(job: Path) -> dict[str, Any]:
    """A run record from a ``usv-train`` job folder (config.yaml, eval.json, checkpoint.pt)."""
    cfg = read_saved_config(OmegaConf.to_container(OmegaConf.load(job / "config.yaml")))
    records = json.loads((job / "eval.json").read_text())
    checkpoint = job / CHECKPOINT_NAME
    state = load_checkpoint(checkpoint) if checkpoint.is_file() else {}
    return make_run(
        cfg.algo.name,
        cfg.seed,
        records,
        cfg=cfg,
        history=state.get("history"),
        checkpoint=str(checkpoint) if state else None,
    )


def dir_runs(root: Path) -> list[dict[str, Any]]:
    """Every run under ``root``: ``table4_run.json`` files, and job folders without one."""
    run_files = sorted(root.rglob(RUN_FILE))
    runs = [with_checkpoint(json.loads(path.read_text()), path.parent) for path in run_files]
    covered = {path.parent for path in run_files}
    for eval_path in sorted(root.rglob("eval.json")):
        job = eval_path.parent
        if job not in covered and (job / "config.yaml").is_file():
            runs.append(job_folder_run(job))
    if not runs:
        raise UsvConfigError(
            f"from_sweep: no runs in {str(root)!r} (looked for {RUN_FILE}, and eval.json beside"
            " config.yaml)"
        )
    return runs


def eval_records(metrics: Mapping[str, float], algorithm: str) -> dict[str, dict[str, Any]]:
    """eval.json records from MLflow metrics ``eval/<set>/<key>``."""
    records: dict[str, dict[str, Any]] = {}
    for key, value in metrics.items():
        parts = key.split("/")
        if len(parts) >= 3 and parts[0] == "eval":
            set_name = "/".join(parts[1:-1])
            records.setdefault(set_name, {"algorithm": algorithm, "map": set_name})
            records[set_name][parts[-1]] = value
    return records


def mlflow_runs(name: str, cfg_logger: Any) -> list[dict[str, Any]]:
    """Run records of the finished training runs of MLflow experiment ``name`` that have
    ``eval/<set>/<key>`` metrics; history and config from their checkpoints."""
    runs = []
    for found in finished_runs(name, cfg_logger):
        algorithm = found["tags"]["algorithm"]
        records = eval_records(found["metrics"], algorithm)
        if not records:
            continue
        state = found["checkpoint"]
        config = state.get("config")
        runs.append(
            make_run(
                algorithm,
                int(found["tags"].get("seed", 0)),
                records,
                cfg=read_saved_config(config) if config else None,
                history=state.get("history"),
                checkpoint=state.get("path"),
                run_id=found["run_id"],
            )
        )
    if not runs:
        raise UsvConfigError(
            f"from_sweep: MLflow experiment {name!r} has no finished runs with eval metrics"
        )
    return runs

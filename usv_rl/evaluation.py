"""Greedy evaluation: one episode per boat, all boats at once, scored by the env's own counters.

Every method (the learners, A* sailed by a line-of-sight follower) is scored by this one
function, so that reward, steps, path length and turns come from the same metric code.

An episode is a *success* when the boat reaches the goal without a single collision; a *reach*
when it gets there at all (with ``env.collision=block`` a boat that pushed into an obstacle is
stopped, charged, and may still arrive). Path length, ``path_ratio`` (path over the exact
shortest-path bound of the episode's map) and turns are means over the successes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from usv_rl.env import make_env
from usv_rl.errors import UsvConfigError
from usv_rl.map_config import map_pool
from usv_rl.maps import Map
from usv_rl.planners.visibility import shortest_path_length_m
from usv_rl.plots import flows_of, plot_paths, save_png

COUNTER_KEYS = ("path_length_m", "turns", "collisions", "success", "reached", "invalid_actions")
HELD_OUT = "held_out"  # the evaluation set of random maps no learner trained on

EVAL_KEYS = (
    "algorithm",
    "map",
    "episodes",
    "success_rate",
    "reach_rate",
    "avg_reward",
    "avg_steps",
    "path_length_m",
    "path_ratio",
    "turns",
    "collisions",
    "invalid_actions",
)


def run_episodes(
    env: TransformedEnv, policy: Callable[[TensorDictBase], TensorDictBase]
) -> dict[str, Any]:
    """Run each boat of ``env`` for one episode with ``policy``; per-boat results as arrays."""
    n, on = env.batch_size[0], {"device": env.device}
    max_steps = int(env.base_env.env_cfg.max_steps)
    finished = torch.zeros(n, dtype=torch.bool, **on)
    results = {
        "reward": torch.zeros(n, **on),
        "steps": torch.zeros(n, dtype=torch.int64, **on),
        "success": torch.zeros(n, dtype=torch.bool, **on),
        "reached": torch.zeros(n, dtype=torch.bool, **on),
        "path_length_m": torch.zeros(n, **on),
        "turns": torch.zeros(n, dtype=torch.int64, **on),
        "collisions": torch.zeros(n, dtype=torch.int64, **on),
        "invalid_actions": torch.zeros(n, dtype=torch.int64, **on),
    }
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        positions = [td["position"].clone()]
        for _ in range(max_steps):
            td = policy(td)
            full = env.step(td)
            nxt = full["next"]
            active = ~finished
            positions.append(nxt["position"].clone())
            done = nxt["done"].reshape(n) & active
            results["reward"] += torch.where(active, nxt["reward"].reshape(n), 0.0)
            for key in COUNTER_KEYS:
                results[key] = torch.where(active, nxt[key].reshape(n), results[key])
            results["steps"] = torch.where(active, nxt["step_count"].reshape(n), results["steps"])
            finished |= done
            if bool(finished.all()):
                break
            td = step_mdp(full)
    out = {key: value.cpu().numpy() for key, value in results.items()}
    track = torch.stack(positions).cpu().numpy()  # [T + 1, N, 2]
    out["trajectories"] = [track[: out["steps"][i] + 1, i] for i in range(n)]
    return out


def _mean(values: np.ndarray) -> float | None:
    return float(np.mean(values)) if len(values) else None


def episode_bounds_m(maps: Sequence[Map], episodes: int, clearance_cells: float) -> np.ndarray:
    """The exact shortest-path length (m) of each episode's map (boat ``i`` sails
    ``maps[i % len(maps)]``); NaN where a map has no path at that clearance."""
    lengths: dict[int, float] = {}  # a set may repeat one map many times
    for m in maps:
        if id(m) not in lengths:
            try:
                lengths[id(m)] = shortest_path_length_m(m, clearance_cells)
            except UsvConfigError:
                lengths[id(m)] = math.nan
    return np.array([lengths[id(maps[i % len(maps)])] for i in range(episodes)])


def summarize(
    per_boat: dict[str, Any],
    *,
    algorithm: str,
    map_name: str,
    bounds_m: np.ndarray | None = None,
) -> dict[str, Any]:
    """The eval.json record. Path length, path ratio (over ``bounds_m``, each episode's exact
    bound) and turns are means over successful (collision-free) episodes only."""
    success = per_boat["success"].astype(bool)
    ratio = None
    if bounds_m is not None:
        ratios = per_boat["path_length_m"][success] / np.asarray(bounds_m)[success]
        ratio = _mean(ratios[np.isfinite(ratios)])
    return {
        "algorithm": algorithm,
        "map": map_name,
        "episodes": int(len(success)),
        "success_rate": float(success.mean()) if len(success) else 0.0,
        "reach_rate": float(per_boat["reached"].mean()) if len(success) else 0.0,
        "avg_reward": float(per_boat["reward"].mean()),
        "avg_steps": float(per_boat["steps"].mean()),
        "path_length_m": _mean(per_boat["path_length_m"][success]),
        "path_ratio": ratio,
        "turns": _mean(per_boat["turns"][success]),
        "collisions": float(per_boat["collisions"].mean()),
        "invalid_actions": float(per_boat["invalid_actions"].mean()),  # non-finite actions
    }


def held_out_maps(cfg_map: Any, n: int, seed: int) -> list:
    """``n`` seeded random maps of the config's size and random parameters (never trained on
    when ``seed`` differs from the training pool's ``map.seed``)."""
    random_cfg = OmegaConf.merge(cfg_map, {"source": "random", "name": "held-out"})
    return map_pool(random_cfg, n, seed)


def train_set_name(cfg: Any) -> str:
    """The name of the training map's evaluation set: the map's name, else its source."""
    return cfg.map.name or str(cfg.map.source)


def evaluation_sets(cfg: Any) -> dict[str, tuple[list, Any]]:
    """The maps and env config of each evaluation set: the training map(s), and held-out maps."""
    budget = cfg.budget
    jittered = OmegaConf.merge(
        cfg,
        {
            "env": {
                "start_jitter_cells": budget.eval_start_jitter_cells,
                "start_heading_jitter_deg": budget.eval_start_heading_jitter_deg,
            },
            "map": {"resample": "fixed"},
        },
    )
    pool = map_pool(cfg.map, cfg.map.pool_size, cfg.map.seed)
    train_maps = [pool[i % len(pool)] for i in range(budget.eval_episodes)]
    sets = {train_set_name(cfg): (train_maps, jittered)}
    if budget.eval_maps > 0:
        plain = OmegaConf.merge(cfg, {"map": {"resample": "fixed"}})
        sets[HELD_OUT] = (held_out_maps(cfg.map, budget.eval_maps, budget.eval_map_seed), plain)
    return sets


def evaluate_policy_sets(
    cfg: Any,
    policy: Callable,
    algorithm: str,
    run_dir: str | Path | None = None,
    *,
    training_map_only: bool = False,
    seed: int | None = None,
) -> dict[str, dict[str, Any]]:
    """Greedy records for every evaluation set; writes trajectory pictures into ``run_dir``.

    ``seed`` (default ``cfg.seed``) draws the jittered starts."""
    records = {}
    for set_name, (maps, set_cfg) in evaluation_sets(cfg).items():
        if training_map_only and set_name == HELD_OUT:
            continue
        env = make_env(
            set_cfg, batch_size=len(maps), maps=maps, seed=cfg.seed if seed is None else seed
        )
        per_boat = run_episodes(env, policy)
        bounds_m = episode_bounds_m(maps, len(maps), cfg.map.clearance_cells)
        records[set_name] = summarize(
            per_boat, algorithm=algorithm, map_name=set_name, bounds_m=bounds_m
        )
        if run_dir is not None:
            picture = "trajectories_held_out.png" if set_name == HELD_OUT else "trajectories.png"
            fig = plot_paths(
                maps[0],
                {algorithm: per_boat["trajectories"][0]},
                title=f"{algorithm} on {maps[0].name or set_name}",
                flows=flows_of(set_cfg.env),
            )
            save_png(fig, Path(run_dir) / picture)
    return records


def greedy_check(cfg: Any, policy: Callable, algorithm: str) -> dict[str, Any]:
    """A greedy check during training: the training map only, with jittered starts drawn from
    ``seed + budget.check_seed_offset``, so that a check that stops training is never the same
    set of episodes as the final evaluation."""
    (record,) = evaluate_policy_sets(
        cfg,
        policy,
        algorithm,
        training_map_only=True,
        seed=cfg.seed + cfg.budget.check_seed_offset,
    ).values()
    return record


def evaluate_agent_sets(cfg: Any, agent: Any, run_dir: str | Path | None = None) -> dict:
    """:func:`evaluate_policy_sets` with the agent's greedy policy."""
    return evaluate_policy_sets(cfg, agent.greedy_policy, cfg.algo.name, run_dir)


def is_solved(record: dict[str, Any], budget: Any) -> bool:
    """The learning target: collision-free success rate, mean path over the exact bound of each
    episode's map, and turns."""
    if record["success_rate"] < budget.solved_success_rate or record["path_ratio"] is None:
        return False
    if record["path_ratio"] > budget.solved_path_ratio:
        return False
    return record["turns"] <= budget.solved_max_turns


def check_rank(record: dict[str, Any], budget: Any) -> tuple[bool, float, float]:
    """How good a greedy check is, larger is better: meets the target, then collision-free
    success rate, then how far path ratio and turns are above their targets (each excess over
    its own target, summed: 1.12 x the bound with 1 turn ranks above 1.09 with 6 turns)."""
    ratio, turns = record["path_ratio"], record["turns"]
    if ratio is None or turns is None:
        excess = math.inf
    else:
        excess = max(0.0, ratio - budget.solved_path_ratio) / max(
            budget.solved_path_ratio - 1, 0.01
        )
        excess += max(0.0, turns - budget.solved_max_turns) / max(budget.solved_max_turns, 1.0)
    return is_solved(record, budget), record["success_rate"], -excess

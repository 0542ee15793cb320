"""Greedy evaluation: one episode per boat, all boats at once, scored by the env's own counters.

Every method (the learners, A* sailed by a line-of-sight follower) is scored by this one
function, so that reward, steps, path length and turns come from the same metric code.

An episode is a *success* when the boat reaches the goal without a single collision; a *reach*
when it gets there at all (with ``env.collision=block`` a boat that pushed into an obstacle is
stopped, charged, and may still arrive). Path length, ``path_ratio`` (path over the exact
shortest-path bound of the episode's map) and turns are means over the successes.

With target ships the record adds the traffic metrics of :func:`traffic_scores`: per episode and
ship the realised closest approach, DCPA and TCPA at the first encounter, steps inside the own
ship's domain, and the COLREG behaviour scores of docs/colreg.md.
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

from usv_rl.colreg import give_way_scores, stand_on_scores
from usv_rl.encounters import Encounter, classify, closest_approach
from usv_rl.env import at_map_starts, make_env
from usv_rl.errors import UsvConfigError
from usv_rl.map_config import map_pool
from usv_rl.maps import Map
from usv_rl.planners.visibility import shortest_path_length_m
from usv_rl.plots import flows_of, plot_encounter, plot_path_grid, plot_paths, save_png
from usv_rl.traffic import TrafficConfig, open_water_map

COUNTER_KEYS = ("path_length_m", "turns", "collisions", "success", "reached", "invalid_actions")
SHIP_COUNTER_KEYS = ("separation_min", "domain_steps", "vessel_collisions")  # with traffic
SHIELD_COUNTER_KEYS = ("shield_interventions",)  # with env.shield_steps
HELD_OUT = "held_out"  # the evaluation set of random maps no learner trained on
SHIELDED = "held_out_shielded"  # the same maps with the shield (budget.eval_shield_steps)
VALIDATION = "validation"  # the greedy checks' random maps with budget.check_maps (neither)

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
    """Run each boat of ``env`` for one episode with ``policy``; per-boat results as arrays
    (with target ships also their tracks, and the own ship's headings)."""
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
        traffic = "ship_position" in td.keys()  # noqa: SIM118
        shielded = env.base_env.env_cfg.shield_steps > 0
        counters = (
            COUNTER_KEYS
            + (SHIP_COUNTER_KEYS if traffic else ())
            + (SHIELD_COUNTER_KEYS if shielded else ())
        )
        if shielded:
            results["shield_interventions"] = torch.zeros(n, dtype=torch.int64, **on)
        if traffic:
            for key in SHIP_COUNTER_KEYS:
                results[key] = td[key].clone()
            results["ship_mask"] = td["ship_mask"].clone()
        positions = [td["position"].clone()]
        logged = ("heading", "ship_position", "ship_course") if traffic else ()
        logs = {key: [td[key].clone()] for key in logged}
        for _ in range(max_steps):
            td = policy(td)
            full = env.step(td)
            nxt = full["next"]
            active = ~finished
            positions.append(nxt["position"].clone())
            for key in logged:
                logs[key].append(nxt[key].clone())
            done = nxt["done"].reshape(n) & active
            results["reward"] += torch.where(active, nxt["reward"].reshape(n), 0.0)
            for key in counters:
                keep = active.reshape(n, *([1] * (results[key].ndim - 1)))
                results[key] = torch.where(keep, nxt[key], results[key])
            results["steps"] = torch.where(active, nxt["step_count"].reshape(n), results["steps"])
            finished |= done
            if bool(finished.all()):
                break
            td = step_mdp(full)
    out = {key: value.cpu().numpy() for key, value in results.items()}
    track = torch.stack(positions).cpu().numpy()  # [T + 1, N, 2]
    out["trajectories"] = [track[: out["steps"][i] + 1, i] for i in range(n)]
    for key, rows in logs.items():  # heading [T + 1, N], ship tracks [T + 1, N, S, ...]
        stacked = torch.stack(rows).cpu().numpy()
        out[f"{key}_tracks"] = [stacked[: out["steps"][i] + 1, i] for i in range(n)]
    return out


def _rate(flags: list[bool]) -> float | None:
    return float(np.mean(flags)) if flags else None


def ship_encounters(per_boat: dict[str, Any], traffic: TrafficConfig) -> list[dict[str, Any]]:
    """One record per episode and target ship: its realised closest approach (cells, the least
    distance during any step), whether the boat hit it, the steps it spent inside the own
    ship's domain, and, from the first step it came within ``colreg.encounter_range_cells``
    (the first encounter), the encounter class, DCPA (cells) and TCPA (steps) on the courses of that
    step, and the COLREG scores of docs/colreg.md that the class calls for (head-on and crossing
    give-way: rules 14-16; crossing stand-on and being overtaken: rule 17)."""
    rows = []
    for i, own in enumerate(per_boat["trajectories"]):
        own_t = torch.as_tensor(own, dtype=torch.float64)
        heading = torch.as_tensor(per_boat["heading_tracks"][i], dtype=torch.float64)
        steps = torch.linalg.vector_norm(own_t[1:] - own_t[:-1], dim=-1)
        speed = torch.cat([steps[:1], steps]) if len(steps) else torch.zeros(1)
        for s in np.flatnonzero(per_boat["ship_mask"][i]):
            ship = torch.as_tensor(per_boat["ship_position_tracks"][i][:, s], dtype=torch.float64)
            course = torch.as_tensor(per_boat["ship_course_tracks"][i][:, s], dtype=torch.float64)
            separation = float(per_boat["separation_min"][i, s])
            row: dict[str, Any] = {
                "episode": i,
                "ship": int(s),
                "min_separation_cells": separation,
                "collision": separation <= traffic.radius_cells,
                "domain_steps": int(per_boat["domain_steps"][i, s]),
                "encounter": None,
            }
            near = torch.linalg.vector_norm(ship - own_t, dim=-1)
            near = near <= traffic.colreg.encounter_range_cells
            if bool(near.any()) and len(own_t) > 1:
                t = int(near.nonzero()[0, 0])
                a = min(t, len(own_t) - 2)  # the step's velocities: from t to t + 1
                dcpa, tcpa = closest_approach(
                    own_t[t][None],
                    (own_t[a + 1] - own_t[a])[None],
                    ship[t][None],
                    (ship[a + 1] - ship[a])[None],
                )
                kind = Encounter(
                    int(
                        classify(
                            own_t[t][None],
                            heading[t][None],
                            ship[t][None],
                            course[t][None],
                            traffic.encounter,
                        )
                    )  # fmt: skip
                )
                row.update(
                    {"encounter": kind.name, "dcpa_cells": float(dcpa), "tcpa_steps": float(tcpa)}
                )
                track = (own_t[t:], heading[t:], speed[t:], ship[t:])
                if kind in (Encounter.head_on, Encounter.crossing_give_way):
                    crossing = kind == Encounter.crossing_give_way
                    scores = give_way_scores(*track, course[t:], traffic.colreg, crossing=crossing)
                    if crossing and row["collision"]:  # sampled at steps, a hit can look astern
                        scores["astern"] = False
                    row["give_way"] = scores
                elif kind in (Encounter.crossing_stand_on, Encounter.overtaken):
                    row["stand_on"] = stand_on_scores(*track, traffic.colreg)
            rows.append(row)
    return rows


def traffic_scores(rows: list[dict[str, Any]], episodes: int) -> dict[str, Any]:
    """The record's traffic metrics from :func:`ship_encounters` rows: the rate of episodes
    with a vessel collision; means over ships of the closest approach, domain steps, DCPA and
    TCPA; each COLREG score's pass rate over the ships it applies to (None where none does)."""
    hit = {row["episode"] for row in rows if row["collision"]}
    met = [row for row in rows if row["encounter"] is not None]
    give_way = [row["give_way"] for row in rows if "give_way" in row]
    stand_on = [row["stand_on"] for row in rows if "stand_on" in row]
    return {
        "vessel_collision_rate": len(hit) / episodes if episodes else 0.0,
        "min_separation_cells": _mean(np.array([r["min_separation_cells"] for r in rows])),
        "domain_steps": _mean(np.array([r["domain_steps"] for r in rows])),
        "dcpa_cells": _mean(np.array([r["dcpa_cells"] for r in met])),
        "tcpa_steps": _mean(np.array([r["tcpa_steps"] for r in met])),
        "colreg_apparent": _rate([g["apparent"] for g in give_way]),
        "colreg_early": _rate([g["early"] for g in give_way]),
        "colreg_starboard": _rate([g["starboard"] for g in give_way]),
        "colreg_astern": _rate([g["astern"] for g in give_way if "astern" in g]),
        "colreg_stand_on": _rate([g["kept"] for g in stand_on]),
        "ship_encounters": rows,
    }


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
    env: TransformedEnv | None = None,
) -> dict[str, Any]:
    """The eval.json record. Path length, path ratio (over ``bounds_m``, each episode's exact
    bound) and turns are means over successful (collision-free) episodes only; with target
    ships (``env``, the env the episodes ran in, has traffic) the traffic metrics follow."""
    success = per_boat["success"].astype(bool)
    ratio = None
    if bounds_m is not None:
        ratios = per_boat["path_length_m"][success] / np.asarray(bounds_m)[success]
        ratio = _mean(ratios[np.isfinite(ratios)])
    record = {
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
    if "shield_interventions" in per_boat:  # env.shield_steps: the steps the shield steered
        record["shield_interventions"] = float(per_boat["shield_interventions"].mean())
    if env is not None and "ship_position_tracks" in per_boat:
        rows = ship_encounters(per_boat, env.base_env.traffic_cfg)
        record.update(traffic_scores(rows, len(success)))
    return record


def held_out_maps(cfg_map: Any, n: int, seed: int) -> list:
    """``n`` seeded random maps of the config's size and random parameters (never trained on
    when ``seed`` differs from the training pool's ``map.seed``)."""
    random_cfg = OmegaConf.merge(cfg_map, {"source": "random", "name": "held-out"})
    return map_pool(random_cfg, n, seed)


def train_set_name(cfg: Any) -> str:
    """The name of the training map's evaluation set: the map's name, else its source."""
    return cfg.map.name or str(cfg.map.source)


def evaluation_sets(cfg: Any) -> dict[str, tuple[list, Any]]:
    """The maps and env config of each evaluation set: the training map(s), held-out maps (and
    with ``budget.eval_shield_steps`` the same maps with the shield), and the Imazu cases of
    ``budget.eval_imazu_cases``."""
    budget = cfg.budget
    plain = at_map_starts(cfg)
    jittered = OmegaConf.merge(
        plain,
        {
            "env": {
                "start_jitter_cells": budget.eval_start_jitter_cells,
                "start_heading_jitter_deg": budget.eval_start_heading_jitter_deg,
            }
        },
    )
    pool = map_pool(cfg.map, cfg.map.pool_size, cfg.map.seed)
    train_maps = [pool[i % len(pool)] for i in range(budget.eval_episodes)]
    sets = {train_set_name(cfg): (train_maps, jittered)}
    if budget.eval_maps > 0:
        sets[HELD_OUT] = (held_out_maps(cfg.map, budget.eval_maps, budget.eval_map_seed), plain)
        if budget.eval_shield_steps > 0:
            shielded = OmegaConf.merge(plain, {"env": {"shield_steps": budget.eval_shield_steps}})
            sets[SHIELDED] = (sets[HELD_OUT][0], shielded)
    for case in budget.eval_imazu_cases:
        name = imazu_set_name(case)
        sea = open_water_map(
            tuple(cfg.map.size), cfg.map.cell_size_m, cfg.traffic.own_distance_cells, name
        )
        traffic = {"mode": "imazu", "case": case}
        sets[name] = ([sea] * budget.eval_episodes, OmegaConf.merge(jittered, {"traffic": traffic}))
    return sets


IMAZU_PREFIX = "imazu_"


def imazu_set_name(case: int) -> str:
    """The evaluation set of Imazu case ``case``."""
    return f"{IMAZU_PREFIX}{int(case):02d}"


def evaluate_policy_sets(
    cfg: Any,
    policy: Callable,
    algorithm: str,
    run_dir: str | Path | None = None,
    *,
    training_map_only: bool = False,
    seed: int | None = None,
) -> dict[str, dict[str, Any]]:
    """Greedy records for every evaluation set; writes trajectory pictures into ``run_dir`` (a
    set of several maps, such as the held-out one, as one panel per map with its outcome).

    ``seed`` (default ``cfg.seed``) draws the jittered starts."""
    records = {}
    seed = cfg.seed if seed is None else seed
    for index, (set_name, (maps, set_cfg)) in enumerate(evaluation_sets(cfg).items()):
        if training_map_only and index > 0:  # the training set comes first
            break
        records[set_name], per_boat = sail_set(
            cfg, set_cfg, maps, policy, algorithm, set_name, seed
        )
        if run_dir is not None:
            title = f"{algorithm} on {maps[0].name or set_name}"
            if "ship_position_tracks" in per_boat:
                fig = plot_encounter(maps[0], {algorithm: first_encounter(per_boat)}, title=title)
            elif len({id(m) for m in maps}) > 1:  # held-out maps, or a pool: one panel each
                titles = [f"map {i}: {outcome}" for i, outcome in enumerate(outcomes(per_boat))]
                fig = plot_path_grid(
                    maps,
                    per_boat["trajectories"],
                    titles,
                    label=algorithm,
                    suptitle=title,
                    flows=flows_of(set_cfg.env),
                )
            else:
                fig = plot_paths(
                    maps[0],
                    {algorithm: per_boat["trajectories"][0]},
                    title=title,
                    flows=flows_of(set_cfg.env),
                )
            save_png(fig, Path(run_dir) / picture_name(set_name, index))
    return records


def sail_set(
    cfg: Any,
    set_cfg: Any,
    maps: list[Map],
    policy: Callable,
    algorithm: str,
    set_name: str,
    seed: int,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One greedy episode per map, all at once under ``set_cfg``: the record and per-boat data."""
    env = make_env(set_cfg, batch_size=len(maps), maps=maps, seed=seed)
    per_boat = run_episodes(env, policy)
    bounds_m = episode_bounds_m(maps, len(maps), cfg.map.clearance_cells)
    record = summarize(per_boat, algorithm=algorithm, map_name=set_name, bounds_m=bounds_m, env=env)
    return record, per_boat


def outcomes(per_boat: dict[str, Any]) -> list[str]:
    """Each episode as ``success`` (the goal, no collision), ``touch`` (a collision) or
    ``stall`` (neither)."""
    return [
        "touch" if collisions > 0 else "success" if success else "stall"
        for success, collisions in zip(per_boat["success"], per_boat["collisions"], strict=True)
    ]


def picture_name(set_name: str, index: int) -> str:
    """The trajectory picture of an evaluation set (the training set's first: index 0)."""
    return "trajectories.png" if index == 0 else f"trajectories_{set_name}.png"


def first_encounter(per_boat: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first episode's own track [T, 2], ship tracks [T, S, 2] and ship mask [S]."""
    return (
        per_boat["trajectories"][0],
        per_boat["ship_position_tracks"][0],
        per_boat["ship_mask"][0],
    )


def greedy_check(cfg: Any, policy: Callable, algorithm: str, draw: int = 0) -> dict[str, Any]:
    """A greedy check during training: the training map only, with jittered starts drawn from
    ``seed + budget.check_seed_offset + draw``, so that a check that stops training is never the
    same set of episodes as the final evaluation (``draw`` > 0: a confirmation's new starts).

    With ``budget.check_maps`` > 0, instead ``check_maps`` validation maps, one episode each
    from the map's start (set VALIDATION): the maps of ``budget.check_map_seed``, and for a
    confirmation those of :func:`validation_map_seed`. ``budget.check_shield_steps``, when
    set, is the checks' shield horizon instead of ``env.shield_steps``."""
    budget = cfg.budget
    if budget.check_shield_steps is not None:
        cfg = OmegaConf.merge(cfg, {"env": {"shield_steps": budget.check_shield_steps}})
    env_seed = cfg.seed + budget.check_seed_offset + draw
    if budget.check_maps > 0:
        seed = validation_map_seed(budget.check_map_seed, draw)
        maps = held_out_maps(cfg.map, budget.check_maps, seed)
        plain = at_map_starts(cfg)
        return sail_set(cfg, plain, maps, policy, algorithm, VALIDATION, env_seed)[0]
    (record,) = evaluate_policy_sets(
        cfg,
        policy,
        algorithm,
        training_map_only=True,
        seed=env_seed,
    ).values()
    return record


def check_settings(budget: Any, shield_steps: int) -> dict[str, Any]:
    """What a greedy check (:func:`greedy_check`) of a run whose env has the shield of
    ``shield_steps`` sails, by the budget field that sets it: the fields it does not read (the
    jittered starts with validation maps, their seed without) are left out."""
    shield = shield_steps if budget.check_shield_steps is None else budget.check_shield_steps
    settings = {
        "check_seed_offset": budget.check_seed_offset,
        "check_shield_steps": shield,
        "check_maps": budget.check_maps,
    }
    if budget.check_maps > 0:
        return {**settings, "check_map_seed": budget.check_map_seed}
    return {
        **settings,
        "eval_episodes": budget.eval_episodes,
        "eval_start_jitter_cells": budget.eval_start_jitter_cells,
        "eval_start_heading_jitter_deg": budget.eval_start_heading_jitter_deg,
    }


def validation_map_seed(check_map_seed: int, draw: int) -> int:
    """The seed of a check's validation maps: ``check_map_seed`` itself, and for confirmation
    ``draw`` > 0 one derived from both (NumPy's ``SeedSequence``), so that no count of draws
    walks onto the seed of the training pool or of the held-out maps."""
    if draw == 0:
        return check_map_seed
    return int(np.random.SeedSequence([check_map_seed, draw]).generate_state(1)[0])


def confirmations(
    cfg: Any, policy: Callable, algorithm: str, draws_done: int
) -> list[dict[str, Any]]:
    """Greedy checks of a policy that met the target, on up to ``budget.confirm_checks`` sets of
    new starts, draws ``draws_done + 1`` on (``draws_done``: the draws this run has sailed, so
    that none is sailed twice); the records up to the first that misses the target."""
    records = []
    for draw in range(draws_done + 1, draws_done + cfg.budget.confirm_checks + 1):
        records.append(greedy_check(cfg, policy, algorithm, draw))
        if not is_solved(records[-1], cfg.budget):
            break
    return records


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

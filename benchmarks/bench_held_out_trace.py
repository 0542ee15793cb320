"""How trained agents fail on held-out maps: per checkpoint, each held-out episode's outcome and,
where the boat touched an obstacle, what it was doing in the steps before the first touch.

    python benchmarks/bench_held_out_trace.py CHECKPOINT [CHECKPOINT ...] [--sign actual|zero]

Each checkpoint sails its own final evaluation's held-out set (``budget.eval_maps`` random maps
of ``budget.eval_map_seed``, one greedy episode from each map's start, the best check's policy;
``--training-map``: its training map(s) instead, one episode from each start, no jitter).
An episode is a success (the goal, no touch), a touch (collisions > 0), or a stall (neither: it
circled or timed out). For a touch: how many of the ``--lookback`` steps before the first one
were turning steps (the env's own: |dpsi| >= ``env.turn_threshold_deg``), and the nearest
obstacle that the three forward beams (ahead and the two beside it) saw at the first of those
steps, in cells. For every episode: the share of its steps that turn, of those that do not
turn but steer by at least ``--near-deg`` (5 deg: just below the default 10-deg threshold), and
of its positions within ``--edge-cells`` of the map's border; a checkpoint's figures are the
means of its episodes'.

``--sign zero`` feeds the policy 0 for the turn-sign component (``turn_direction``) of its
observation at every step, whatever the boat did: the agent then always reads "the last step
did not turn", so every turn looks like a charged turn start. Agents without the component are
sailed as they are.

Prints a table, one row per checkpoint, and writes outputs/benchmarks/held_out_trace.json and
one picture per checkpoint beside it (``<held-out|training>_sign-<sign>_<n>_<run folder>.png``:
every map sailed, the first touch of each episode marked). Each record also holds the policy's
rudder's sensitivity: per observation component, the mean over the states the policy was shown
of its summed |d rudder / d input| (the rudder: the action's first dimension, in [-1, 1]).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.figure import Figure
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from usv_rl.algos import make_agent, restore_evaluated_policy
from usv_rl.checkpoint import load_checkpoint
from usv_rl.config import exit_with, with_overrides
from usv_rl.env import at_map_starts, make_env
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import held_out_maps, outcomes
from usv_rl.map_config import map_pool
from usv_rl.maps import Map
from usv_rl.plots import plot_path_grid, save_png
from usv_rl.tracking import provenance
from usv_rl.transforms import observation_size

FORWARD_BEAMS = [-1, 0, 1]  # beam j at heading + 2 pi j / n_rays: ahead and the two beside it


def component_columns(cfg: Any) -> dict[str, slice]:
    """Each observation component's columns in the agent's observation vector."""
    columns, start = {}, 0
    for name in cfg.env.observation:
        size = observation_size([name], cfg.env.n_rays, cfg.traffic.nearest_ships)
        columns[str(name)] = slice(start, start + size)
        start += size
    return columns


def sign_column(cfg: Any) -> int | None:
    """The observation column of ``turn_direction``, None where the agent does not see it."""
    column = component_columns(cfg).get("turn_direction")
    return None if column is None else column.start


def sensitivity(agent: Any, observations: torch.Tensor, columns: dict[str, slice]) -> dict:
    """Per observation component: the mean over ``observations`` [M, D] of the summed
    |d rudder / d input| over its columns (the rudder: the action's first dimension)."""
    obs = observations.clone().requires_grad_(True)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = agent.greedy_policy(TensorDict({"observation": obs}, batch_size=[len(obs)]))
    # each row's rudder depends on its own observation only
    (gradient,) = torch.autograd.grad(td["action"][..., 0].sum(), obs)
    return {name: float(gradient[:, cols].abs().sum(-1).mean()) for name, cols in columns.items()}


def sail(cfg: Any, agent: Any, maps: list[Map], sign: str) -> dict[str, np.ndarray]:
    """One greedy episode per map; per-step heading, forward range, turn sign and touches."""
    env = make_env(at_map_starts(cfg), batch_size=len(maps), maps=maps, seed=cfg.seed)
    column = sign_column(cfg) if sign == "zero" else None
    n, max_steps = len(maps), int(cfg.env.max_steps)
    logs: dict[str, list[torch.Tensor]] = {
        k: [] for k in ("position", "heading", "forward", "turning", "collisions", "observation")
    }
    reached, finished = torch.zeros(n, dtype=torch.bool), torch.zeros(n, dtype=torch.bool)
    steps = torch.zeros(n, dtype=torch.int64)
    turns = torch.zeros(n, dtype=torch.int64)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        logs["position"].append(td["position"].clone())
        logs["heading"].append(td["heading"].clone())
        for _ in range(max_steps):
            logs["forward"].append(td["ranges"][:, FORWARD_BEAMS].min(-1).values)
            if column is not None:
                td["observation"][:, column] = 0.0
            logs["observation"].append(torch.where(finished[:, None], torch.nan, td["observation"]))
            full = env.step(agent.greedy_policy(td))
            nxt = full["next"]
            active = ~finished
            logs["position"].append(nxt["position"].clone())
            logs["heading"].append(nxt["heading"].clone())
            logs["turning"].append(nxt["turn_direction"] != 0)  # the env's own turning step
            logs["collisions"].append(nxt["collisions"].clone())
            reached = torch.where(active, nxt["reached"], reached)
            turns = torch.where(active, nxt["turns"], turns)
            steps = torch.where(active, nxt["step_count"].reshape(n), steps)
            finished |= nxt["done"].reshape(n)
            if bool(finished.all()):
                break
            td = step_mdp(full)
    heading = torch.stack(logs["heading"])
    change = torch.remainder(heading.diff(dim=0) + math.pi, 2 * math.pi) - math.pi
    return {
        "position": torch.stack(logs["position"]).numpy(),  # [T + 1, N, 2]
        "heading_change_deg": torch.rad2deg(change).abs().numpy(),  # [T, N]: |dpsi| of step t
        "turning": torch.stack(logs["turning"]).numpy(),  # [T, N]: step t turned (the env's)
        "forward_cells": torch.stack(logs["forward"]).numpy(),  # [T, N]: before step t
        "collisions": torch.stack(logs["collisions"]).numpy(),  # [T, N]: the count after step t
        "observation": torch.cat(logs["observation"]),  # [T * N, D]: NaN once finished
        "reached": reached.numpy(),
        "turns": turns.numpy(),
        "steps": steps.numpy(),
    }


def episodes(
    sailed: dict[str, np.ndarray],
    lookback: int,
    near_deg: float,
    map_size: tuple[float, float],
    edge_cells: float,
) -> list[dict[str, Any]]:
    """Each episode's outcome, steering and time by the border (module docstring)."""
    width, height = map_size
    n = len(sailed["steps"])
    final_collisions = sailed["collisions"][sailed["steps"] - 1, np.arange(n)]
    success = sailed["reached"] & (final_collisions == 0)
    labels = outcomes({"success": success, "collisions": final_collisions})
    rows = []
    for i in range(n):
        steps = int(sailed["steps"][i])
        touched = sailed["collisions"][:steps, i] > 0
        change = sailed["heading_change_deg"][:steps, i]
        turning = sailed["turning"][:steps, i]
        x, y = sailed["position"][: steps + 1, i].T
        to_border = np.minimum.reduce([x, y, width - x, height - y])
        row: dict[str, Any] = {
            "map": i,
            "outcome": labels[i],
            "steps": steps,
            "turns": int(sailed["turns"][i]),
            "turning_share": float(turning.mean()),
            "near_threshold_share": float(((change >= near_deg) & ~turning).mean()),
            "edge_share": float((to_border < edge_cells).mean()),
        }
        if labels[i] == "touch":
            first = int(np.argmax(touched))  # step index of the first touch
            before = slice(max(0, first - lookback), first)
            row.update(
                first_touch_step=first,
                turning_steps_before=int(turning[before].sum()),
                forward_cells_before=float(sailed["forward_cells"][max(0, first - lookback), i]),
            )
        elif labels[i] == "success":
            track = sailed["position"][: steps + 1, i]
            row["path_cells"] = float(np.linalg.norm(np.diff(track, axis=0), axis=1).sum())
        rows.append(row)
    return rows


def summary(rows: list[dict[str, Any]], lookback: int) -> dict[str, Any]:
    """Counts of each outcome, and of the touches those with no turn in the lookback."""
    touches = [r for r in rows if r["outcome"] == "touch"]
    straight = [r for r in touches if r["turning_steps_before"] == 0]
    successes = [r for r in rows if r["outcome"] == "success"]
    return {
        "episodes": len(rows),
        "success": len(successes),
        "touch": len(touches),
        "stall": sum(r["outcome"] == "stall" for r in rows),
        f"touch_without_a_turn_in_{lookback}_steps": len(straight),
        "turning_share": float(np.mean([r["turning_share"] for r in rows])),
        "near_threshold_share": float(np.mean([r["near_threshold_share"] for r in rows])),
        "edge_share": float(np.mean([r["edge_share"] for r in rows])),
        "mean_turns_of_successes": float(np.mean([r["turns"] for r in successes]))
        if successes
        else None,
        "mean_forward_cells_before_touch": float(
            np.mean([r["forward_cells_before"] for r in touches])
        )
        if touches
        else None,
    }


def picture(
    maps: list[Map], sailed: dict[str, np.ndarray], rows: list[dict[str, Any]], title: str
) -> Figure:
    """Every map sailed with the boat's path; the first touch of each episode as a red x."""
    paths = [sailed["position"][: row["steps"] + 1, row["map"]] for row in rows]
    marks = [
        sailed["position"][row["first_touch_step"] + 1, row["map"]]
        if row["outcome"] == "touch"
        else None
        for row in rows
    ]
    titles = [f"map {row['map']}: {row['outcome']}" for row in rows]
    return plot_path_grid(maps, paths, titles, marks=marks, suptitle=title, max_panels=len(maps))


def trace(path: str, state: dict[str, Any], args: argparse.Namespace) -> tuple[dict, Figure]:
    """One checkpoint's record (every episode in ``episodes_detail``) and its picture."""
    cfg = with_overrides(state["config"], [], "evaluate")
    if args.training_map:
        maps = map_pool(cfg.map, cfg.map.pool_size, cfg.map.seed)
    else:
        maps = held_out_maps(cfg.map, cfg.budget.eval_maps, cfg.budget.eval_map_seed)
    agent = make_agent(cfg.algo, make_env(cfg, batch_size=cfg.algo.num_envs))
    policy_frames = restore_evaluated_policy(agent, state, path, cfg.budget.keep_best)
    sailed = sail(cfg, agent, maps, args.sign)
    rows = episodes(sailed, args.lookback, args.near_deg, maps[0].size, args.edge_cells)
    record = {
        "checkpoint": str(path),
        "observation": list(cfg.env.observation),
        "observation_size": observation_size(
            cfg.env.observation, cfg.env.n_rays, cfg.traffic.nearest_ships
        ),
        "maps": "training" if args.training_map else "held-out",
        "sign": args.sign if sign_column(cfg) is not None else "not seen",
        "seed": int(cfg.seed),
        "policy_at_frames": policy_frames,
        **summary(rows, args.lookback),
        # mean |d rudder / d input| per component over the states the policy was shown
        "sensitivity": sensitivity(
            agent,
            sailed["observation"][~sailed["observation"].isnan().any(-1)],
            component_columns(cfg),
        ),
        "episodes_detail": rows,
    }
    return record, picture(maps, sailed, rows, f"{path}: sign {record['sign']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--sign", choices=("actual", "zero"), default="actual")
    parser.add_argument(
        "--training-map", action="store_true", help="sail the training map(s) instead"
    )
    parser.add_argument("--lookback", type=int, default=3, help="steps before a first touch")
    parser.add_argument(
        "--near-deg", type=float, default=5.0, help="|dpsi| from which a non-turning step counts"
    )
    parser.add_argument("--edge-cells", type=float, default=20.0, help="near the border")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", default="outputs/benchmarks/held_out_trace.json")
    args = parser.parse_args()
    for name in ("lookback", "near_deg", "edge_cells", "threads"):
        if getattr(args, name) < (1 if name == "threads" else 0):
            limit = "at least 1" if name == "threads" else ">= 0"
            exit_with(
                UsvConfigError(f"--{name.replace('_', '-')}: {getattr(args, name)} must be {limit}")
            )
    torch.set_num_threads(args.threads)

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    results = []
    print(
        "| checkpoint | seed | observation | sign | success | touch | stall | turns (successes)"
        " | near-threshold steps | near the border |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    try:
        for n, path in enumerate(args.checkpoints):
            record, fig = trace(path, load_checkpoint(path), args)
            results.append(record)
            run = Path(path).parent.name
            save_png(fig, out.with_name(f"{record['maps']}_sign-{args.sign}_{n}_{run}.png"))
            turns = record["mean_turns_of_successes"]
            print(
                f"| {path} | {record['seed']} | {record['observation_size']}-D"
                f" | {record['sign']} | {record['success']}/{record['episodes']}"
                f" | {record['touch']} | {record['stall']}"
                f" | {'-' if turns is None else f'{turns:.2f}'}"
                f" | {record['near_threshold_share']:.2f} | {record['edge_share']:.2f} |"
            )
            gains = ", ".join(f"{k} {v:.3f}" for k, v in record["sensitivity"].items())
            print(f"|  | mean abs d rudder / d input: {gains} |")
    except UsvConfigError as err:
        exit_with(err)
    out.write_text(json.dumps({"args": vars(args), **provenance(), "results": results}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

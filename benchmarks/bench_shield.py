"""The safety shield (``env.shield_steps``) on trained agents: each checkpoint sails the same
random maps without the shield and with each horizon asked for, and the table compares them.

    python benchmarks/bench_shield.py CHECKPOINT [CHECKPOINT ...] [--horizons 5] [--map-seed 20000]

Each checkpoint sails ``--maps`` random maps of its own ``map`` config drawn from ``--map-seed``
(one greedy episode from each map's start, the best check's policy, as ``usv-evaluate`` does),
scored by the evaluation's own code. For every horizon: collision-free success, touches,
stalls, mean path over the bound and turns on the successes, the steps the shield steered an
episode, and the mean path ratio and turns on the maps that both the unshielded agent and
the shielded one solve (the same maps, so the shield's cost on paths is not mixed up with the
harder maps it rescues). Prints a table, writes ``--out`` (JSON) and beside it one picture per
checkpoint and horizon of the maps whose outcome the shield changed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf

from usv_rl.algos import make_agent, restore_evaluated_policy
from usv_rl.checkpoint import load_checkpoint
from usv_rl.config import exit_with, with_overrides
from usv_rl.env import at_map_starts, make_env
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import episode_bounds_m, held_out_maps, outcomes, sail_set
from usv_rl.plots import plot_path_grid, save_png
from usv_rl.tracking import provenance


def common_means(ratio: np.ndarray, turns: np.ndarray, both: np.ndarray) -> tuple:
    """Mean path ratio and turns over the episodes ``both`` flags (None where there are none)."""
    if not both.any():
        return None, None
    return float(np.nanmean(ratio[both])), float(np.mean(turns[both]))


def compare(path: str, args: argparse.Namespace, out: Path, n: int) -> dict[str, Any]:
    """One checkpoint: its maps sailed without and with each horizon, and the pictures."""
    state = load_checkpoint(path)
    cfg = with_overrides(state["config"], [], "evaluate")
    maps = held_out_maps(cfg.map, args.maps, args.map_seed)
    agent = make_agent(cfg.algo, make_env(cfg, batch_size=cfg.algo.num_envs))
    policy_frames = restore_evaluated_policy(agent, state, path, cfg.budget.keep_best)
    bounds = episode_bounds_m(maps, len(maps), cfg.map.clearance_cells)
    sailed = {}
    for horizon in [0, *args.horizons]:
        set_cfg = OmegaConf.merge(at_map_starts(cfg), {"env": {"shield_steps": horizon}})
        record, per_boat = sail_set(
            cfg, set_cfg, maps, agent.greedy_policy, cfg.algo.name, "maps", int(cfg.seed)
        )
        sailed[horizon] = (record, per_boat)
    base_record, base = sailed[0]
    rows = {"0": {**base_record, "outcomes": outcomes(base)}}
    for horizon in args.horizons:
        record, per_boat = sailed[horizon]
        both = base["success"].astype(bool) & per_boat["success"].astype(bool)
        before, after = outcomes(base), outcomes(per_boat)
        changed = [i for i in range(len(maps)) if before[i] != after[i]]
        rows[str(horizon)] = {
            **record,
            "outcomes": after,
            "common_successes": int(both.sum()),
            "common_path_ratio": common_means(
                per_boat["path_length_m"] / bounds, per_boat["turns"], both
            ),
            "unshielded_common_path_ratio": common_means(
                base["path_length_m"] / bounds, base["turns"], both
            ),
            "changed_maps": changed,
        }
        if changed:
            paths = [
                {"shield": per_boat["trajectories"][i], "no shield": base["trajectories"][i]}
                for i in changed
            ]
            titles = [f"map {i}: {outcomes(base)[i]} -> {outcomes(per_boat)[i]}" for i in changed]
            fig = plot_path_grid(
                [maps[i] for i in changed],
                paths,
                titles,
                suptitle=f"{Path(path).parent.name}: shield_steps={horizon}, changed outcomes",
            )
            save_png(fig, out.with_name(f"shield_{horizon}_{n}_{Path(path).parent.name}.png"))
    return {
        "checkpoint": str(path),
        "seed": int(cfg.seed),
        "policy_at_frames": policy_frames,
        "map_seed": args.map_seed,
        "horizons": rows,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--horizons", type=int, nargs="+", default=[5], help="shield_steps")
    parser.add_argument("--maps", type=int, default=50, help="random maps to sail")
    parser.add_argument("--map-seed", type=int, default=20_000, help="seed of those maps")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", default="outputs/benchmarks/shield.json")
    args = parser.parse_args()
    for name, low in (("horizons", 1), ("maps", 1), ("map_seed", 0), ("threads", 1)):
        value = getattr(args, name)
        if min(value if isinstance(value, list) else [value]) < low:
            flag = f"--{name.replace('_', '-')}"
            exit_with(UsvConfigError(f"{flag}: {value} must be at least {low}"))
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    print(
        "| checkpoint | seed | shield_steps | collision-free | touch / stall | path / bound"
        " | turns | shield steers an episode | path / bound, turns on the common successes"
        " (without the shield) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    results = []
    try:
        for n, path in enumerate(args.checkpoints):
            result = compare(path, args, out, n)
            results.append(result)
            for horizon, row in result["horizons"].items():
                kinds = row["outcomes"]
                ratio, turns = row["path_ratio"], row["turns"]
                common = "-"
                if horizon != "0" and row["common_path_ratio"][0] is not None:
                    (r1, t1), (r0, t0) = (
                        row["common_path_ratio"],
                        row["unshielded_common_path_ratio"],
                    )
                    common = f"{r1:.3f}, {t1:.2f} ({r0:.3f}, {t0:.2f}) on {row['common_successes']}"
                print(
                    f"| {path} | {result['seed']} | {horizon} | {row['success_rate']:.2f}"
                    f" | {kinds.count('touch')} / {kinds.count('stall')}"
                    f" | {'-' if ratio is None else f'{ratio:.3f}'}"
                    f" | {'-' if turns is None else f'{turns:.2f}'}"
                    f" | {row.get('shield_interventions', 0.0):.2f} | {common} |"
                )
    except UsvConfigError as err:
        exit_with(err)
    out.write_text(json.dumps({"args": vars(args), **provenance(), "results": results}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

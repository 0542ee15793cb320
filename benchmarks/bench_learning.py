"""Learning targets (DDPG by default; any learner with algo=...): frames and wall time to the
target, over seeds.

    python benchmarks/bench_learning.py [--seeds 0 1 2] [--max-frames 200000] [overrides ...]

The target (budget.solved_*): collision-free greedy success in >= 95% of 20 jittered episodes,
mean path within 10% of each map's exact shortest path, at most 3 turns. Each seed trains with
the default config plus ``budget.eval_every`` greedy checks and stops when solved (or at
--max-frames, counted from the last restart where ``algo.restart_frames`` restarts A2C, or
after --max-minutes of training if given; no time limit otherwise), then
runs the final evaluation (training map and 20 held-out random maps). Prints a table and writes
outputs/benchmarks/learning.json. Each seed trains in ``<out's folder>/learning/<tag>-seed<S>``,
the tag being the learner's name unless --tag gives one, so that two learners' runs beside one
another never share a folder. A bad override prints one line and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from usv_rl import compose
from usv_rl.config import exit_with
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import HELD_OUT, train_set_name
from usv_rl.tracking import git_commit, provenance
from usv_rl.training import train


def run_folder(out: str, tag: str | None, learner: str, seed: int) -> Path:
    """Where one seed trains: ``<out's folder>/learning/<tag or learner>-seed<seed>``."""
    return Path(out).parent / "learning" / f"{tag or learner}-seed{seed}"


def main() -> None:
    commit = git_commit()  # HEAD at the start: it may move during a long run
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--max-frames", type=int, default=200_000)
    parser.add_argument(
        "--eval-every", type=int, default=None, help="default: the learner's algo.eval_every"
    )
    parser.add_argument("--max-minutes", type=float, default=None, help="default: no limit")
    parser.add_argument("--out", default="outputs/benchmarks/learning.json")
    parser.add_argument("--tag", default=None, help="default: the learner's name (algo.name)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. algo.replay=uniform")
    args = parser.parse_args()

    try:
        record = learn(args, commit)
    except UsvConfigError as err:
        exit_with(err)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=2))
    print(f"wrote {out}")


def learn(args: argparse.Namespace, commit: str | None) -> dict:
    """Train and evaluate every seed; print the table; the record to write."""
    rows = []
    for seed in args.seeds:
        overrides = [
            f"seed={seed}",
            f"budget.total_frames={args.max_frames}",
            f"budget.eval_every={'null' if args.eval_every is None else args.eval_every}",
            f"budget.max_minutes={'null' if args.max_minutes is None else args.max_minutes}",
            "budget.stop_when_solved=true",
            "logger=none",
            *args.overrides,
        ]
        cfg = compose(overrides)
        run_dir = run_folder(args.out, args.tag, cfg.algo.name, seed)
        torch.manual_seed(seed)
        start = time.perf_counter()
        result = train(cfg, run_dir, overrides)
        wall_s = time.perf_counter() - start
        counters = result.counters
        train_set = result.eval[train_set_name(cfg)]
        held_out = result.eval.get(HELD_OUT, {})
        rows.append(
            {
                "seed": seed,
                "solved": "solved_at_frames" in counters,
                "solved_at_frames": counters.get("solved_at_frames"),
                "solved_at_s": counters.get("solved_at_s"),
                "frames": counters["frames"],
                "restarts": counters.get("restarts", 0),  # algo.restart_frames
                "wall_s": round(wall_s, 1),
                "success_rate": train_set["success_rate"],  # reached, no collision
                "reach_rate": train_set["reach_rate"],
                "collisions": train_set["collisions"],
                "path_length_m": train_set["path_length_m"],
                "path_ratio": train_set["path_ratio"],  # over the exact bound
                "turns": train_set["turns"],
                "held_out_success_rate": held_out.get("success_rate"),
                "held_out_path_ratio": held_out.get("path_ratio"),
            }
        )
        print(json.dumps(rows[-1]))

    learner = cfg.algo.name.upper()
    print(
        f"\n{learner} on {cfg.map.name or cfg.map.source} ({args.tag or cfg.algo.name}; overrides:"
        f" {' '.join(args.overrides) or 'none'}); success: reached with no collision"
    )
    header = (
        f"{'seed':>4} {'solved':>6} {'frames@solve':>12} {'s@solve':>8} {'success':>7} "
        f"{'path m':>8} {'ratio':>6} {'turns':>5} {'held-out':>8} {'ratio':>6}"
    )
    print(header)
    for r in rows:
        path = f"{r['path_length_m']:.0f}" if r["path_length_m"] is not None else "-"
        ratio = f"{r['path_ratio']:.3f}" if r["path_ratio"] is not None else "-"
        held_ratio = f"{r['held_out_path_ratio']:.3f}" if r["held_out_path_ratio"] else "-"
        print(
            f"{r['seed']:>4} {str(r['solved']):>6} {r['solved_at_frames'] or '-':>12} "
            f"{r['solved_at_s'] or '-':>8} {r['success_rate']:>7.2f} {path:>8} {ratio:>6} "
            f"{r['turns'] or 0:>5.1f} {r['held_out_success_rate'] or 0:>8.2f} {held_ratio:>6}"
        )
    solved = [r for r in rows if r["solved"]]
    summary = {
        "seeds_solved": len(solved),
        "seeds": len(rows),
        "median_frames_to_solve": float(np.median([r["solved_at_frames"] for r in solved]))
        if solved
        else None,
        "median_seconds_to_solve": float(np.median([r["solved_at_s"] for r in solved]))
        if solved
        else None,
    }
    print(json.dumps(summary))
    record = {"tag": args.tag or cfg.algo.name, "overrides": args.overrides, "rows": rows}
    return record | summary | provenance() | {"commit": commit}


if __name__ == "__main__":
    main()

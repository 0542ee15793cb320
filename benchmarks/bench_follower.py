"""A* sailed by the follower in the three worlds: collision-free success and path quality.

    python benchmarks/bench_follower.py [--tuning-maps 40] [--speed-control]
        [--out outputs/benchmarks/follower.json]

Plans A* on the paper map (20 jittered starts) and on the 20 held-out random maps of the
evaluation (``budget.eval_map_seed``), sails the plans in the kinematic, calm 3-DOF and
disturbed 3-DOF (``+experiment=dynamic_disturbed``) worlds and scores them with the shared
evaluation. Rows: the follower before issue 12 (plain LOS, 5-cell look-ahead, no margin) and
the default one (integral LOS, 8-cell look-ahead, 3-cell margin); ``--tuning-maps`` more random
maps of seed 1 (the maps the defaults were chosen on, never the held-out seed) as a third set.
``--speed-control`` turns on ``env.speed_control`` in every world and adds a third follower,
the default one slowing down as the aim point swings off the bow (``slow_from_deg``);
``--tuning-seed`` draws the third set from another seed (a set no setting was chosen on).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from usv_rl import compose
from usv_rl.evaluation import HELD_OUT, evaluation_sets, held_out_maps
from usv_rl.planners.sailing import plan_and_sail
from usv_rl.tracking import provenance

WORLDS = {
    "kinematic": [],
    "calm 3-DOF": ["env=fossen3dof"],
    "disturbed 3-DOF": ["+experiment=dynamic_disturbed"],
}
FOLLOWERS = {
    "plain LOS, look-ahead 5, no margin (before)": [
        "planner.follower.guidance=los",
        "planner.follower.lookahead_cells=5",
        "planner.margin_cells=0",
    ],
    "ILOS, look-ahead 8, margin 3 (default)": [],
}
SLOWING = {  # with --speed-control only: the env must take speed commands for it to matter
    "ILOS, slowing from 30 to 90 deg off the bow": [
        "planner.follower.slow_from_deg=30",
        "planner.follower.slowest_at_deg=90",
    ],
}
TUNING_SEED = 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tuning-maps", type=int, default=40)
    parser.add_argument("--speed-control", action="store_true", help="env.speed_control=true")
    parser.add_argument(
        "--tuning-seed", type=int, default=TUNING_SEED, help="map seed of the tuning set"
    )
    parser.add_argument("--out", default="outputs/benchmarks/follower.json")
    args = parser.parse_args()

    rows = []
    print(f"{'world':16} {'follower':44} {'set':10} success  reached  path/bound  turns")
    followers = {**FOLLOWERS, **SLOWING} if args.speed_control else FOLLOWERS
    speed = ["env.speed_control=true"] if args.speed_control else []
    for world, world_overrides in WORLDS.items():
        for follower, follower_overrides in followers.items():
            cfg = compose([*world_overrides, *speed, *follower_overrides], "plan")
            sets = dict(evaluation_sets(cfg))
            if args.tuning_maps:
                maps = held_out_maps(cfg.map, args.tuning_maps, args.tuning_seed)
                sets["tuning"] = (maps, sets[HELD_OUT][1])
            for set_name, (maps, set_cfg) in sets.items():
                tick = time.perf_counter()
                record, per_boat, _ = plan_and_sail(set_cfg, maps=maps)
                collided = [i for i, c in enumerate(per_boat["collisions"].tolist()) if c > 0]
                row = {
                    "world": world,
                    "follower": follower,
                    "set": set_name,
                    "maps": len(maps),
                    **{k: record[k] for k in ("success_rate", "reach_rate", "path_ratio")},
                    "turns": record["turns"],
                    "collided_episodes": collided,
                    "wall_s": round(time.perf_counter() - tick, 1),
                }
                rows.append(row)
                ratio = "-" if row["path_ratio"] is None else f"{row['path_ratio']:.3f}"
                turns = "-" if row["turns"] is None else f"{row['turns']:.2f}"
                print(
                    f"{world:16} {follower:44} {set_name:10} {row['success_rate']:7.3f}"
                    f"  {row['reach_rate']:7.3f}  {ratio:>10}  {turns:>5}",
                    flush=True,
                )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"speed_control": args.speed_control, "tuning_seed": args.tuning_seed, **provenance()}
    out.write_text(json.dumps({**meta, "rows": rows}, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

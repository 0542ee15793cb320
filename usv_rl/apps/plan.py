"""``usv-plan``: plan a path with A*, Theta* or the exact shortest path, sail it, score it.

usv-plan map=paper                                # A* -> outputs/plan/paper_astar.json (+ .png)
usv-plan planner=theta_star map=cluttered out=theta.json
usv-plan map=random episodes=20 env=fossen3dof    # 20 random maps, one boat each
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from usv_rl.config import hydra_app
from usv_rl.jsonfile import write_json
from usv_rl.planners.sailing import plan_and_sail, planning_maps, save_picture
from usv_rl.plots import flows_of

OUT_DIR = Path("outputs/plan")


@hydra_app("plan")
def cli(cfg: DictConfig) -> None:
    """Plan, sail, write the JSON record and the picture, print a one-line summary."""
    maps = planning_maps(cfg, cfg.episodes)
    record, per_boat, paths = plan_and_sail(cfg, maps)
    planner = str(cfg.planner.name)
    out = Path(cfg.out or OUT_DIR / f"{record['map']}_{planner}.json")
    picture = Path(cfg.picture or out.with_suffix(".png"))
    write_json(record, out)
    flows = flows_of(cfg.env)
    save_picture(maps[0], planner, paths[0], per_boat["trajectories"][0], picture, flows)
    print(f"wrote {out} and {picture}")
    print(
        f"{planner} on {record['map']}: planning {record['planning_time_ms']:.1f} ms, "
        f"planned {record['planned_length_m']:.1f} m "
        f"(shortest {record['shortest_path_length_m']:.1f} m), "
        f"sailed {record['path_length_m']} m, success {record['success_rate']:.2f}, "
        f"collisions {record['collisions']:g}, turns {record['turns']}"
    )


if __name__ == "__main__":
    cli()

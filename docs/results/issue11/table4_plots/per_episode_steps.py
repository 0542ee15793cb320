"""A DDPG seed of usv-table4, its final evaluation episode by episode: steps, path / bound, turns.

    python per_episode_steps.py <out_dir>/ddpg/seed<S> <S>     # one torch thread
"""

import sys
from pathlib import Path

import numpy as np
import torch

from usv_rl import compose, make_env
from usv_rl.algos import make_agent, restore_evaluated_policy
from usv_rl.checkpoint import load_checkpoint
from usv_rl.evaluation import episode_bounds_m, evaluation_sets, run_episodes

torch.set_num_threads(1)
run_dir, seed = Path(sys.argv[1]), int(sys.argv[2])
cfg = compose(["algo=ddpg", "logger=none", f"seed={seed}"], "table4")
agent = make_agent(cfg.algo, make_env(cfg, batch_size=cfg.algo.num_envs, seed=seed))
checkpoint = run_dir / "checkpoint.pt"
frames = restore_evaluated_policy(agent, load_checkpoint(checkpoint), checkpoint, True)
maps, set_cfg = next(iter(evaluation_sets(cfg).values()))  # the training map, jittered starts
per_boat = run_episodes(make_env(set_cfg, batch_size=len(maps), maps=maps, seed=seed),
                        agent.greedy_policy)  # fmt: skip
ratios = per_boat["path_length_m"] / episode_bounds_m(maps, len(maps), cfg.map.clearance_cells)
print(f"seed {seed}, the policy at {frames} frames, {len(maps)} episodes")
print("steps:", per_boat["steps"].tolist())
print("path / bound:", np.round(ratios, 4).tolist())
print("turns:", per_boat["turns"].tolist(), "collisions:", per_boat["collisions"].tolist())
print(f"mean over successes: {ratios[per_boat['success']].mean():.4f}")

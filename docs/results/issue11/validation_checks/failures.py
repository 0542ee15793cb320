"""Where the failing fresh-map episodes go wrong: `python failures.py <checkpoint.pt> <prefix>`
sails the 50 fresh maps (seed 20000) with the checkpoint's kept policy, prints each failure's
last six actions and writes `<prefix>_fail_<map>.png` for each."""

import sys

import numpy as np
import torch
from omegaconf import OmegaConf

from usv_rl.algos import make_agent, restore_evaluated_policy
from usv_rl.checkpoint import load_checkpoint
from usv_rl.config import with_overrides
from usv_rl.env import at_map_starts, make_env
from usv_rl.evaluation import held_out_maps, run_episodes
from usv_rl.plots import plot_paths, save_png

ckpt = sys.argv[1]
state = load_checkpoint(ckpt)
cfg = with_overrides(state["config"], [], "evaluate")
cfg = OmegaConf.merge(cfg, {"logger": {"backend": "none"}})
agent = make_agent(cfg.algo, make_env(cfg, batch_size=cfg.algo.num_envs))
restore_evaluated_policy(agent, state, ckpt, True)
maps = held_out_maps(cfg.map, 50, 20000)
env = make_env(at_map_starts(cfg), batch_size=50, maps=maps, seed=cfg.seed)
recorded = []


def policy(td):
    td = agent.greedy_policy(td)
    recorded.append(td["action"].clone())
    return td


per = run_episodes(env, policy)
actions = torch.stack(recorded).numpy()
fail = np.where(~per["success"].astype(bool))[0]
ok = np.where(per["success"].astype(bool))[0]
print("failing", fail.tolist(), "steps", per["steps"][fail].tolist())
print(
    "mean speed action, successes:",
    float(np.mean([actions[: per["steps"][i], i, 1].mean() for i in ok])),
)
for i in fail:
    t = per["steps"][i]
    steer = actions[max(0, t - 6) : t, i, 0].round(2).tolist()
    speed = actions[max(0, t - 6) : t, i, 1].round(2).tolist()
    print(f"ep {i}: steps {t}; last 6 steer {steer} speed {speed}")
    fig = plot_paths(maps[i], {"ddpg": per["trajectories"][i]}, title=f"fresh map {i}")
    save_png(fig, f"{sys.argv[2]}_fail_{i}.png")

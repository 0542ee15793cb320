"""Greedy steering (degrees a step) of a DDPG checkpoint from the map's start, one episode.

    python docs/results/issue11/actor_smoothness/steering.py RUN/checkpoint.pt
"""

import sys

import numpy as np
import torch
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from usv_rl.algos import make_agent, restore_evaluated_policy
from usv_rl.checkpoint import load_checkpoint
from usv_rl.env import make_env

torch.set_num_threads(1)
path = sys.argv[1]
state = load_checkpoint(path)
cfg = OmegaConf.merge(state["config"], {"logger": {"backend": "none"}})
env = make_env(cfg, batch_size=1, seed=123)
agent = make_agent(cfg.algo, make_env(cfg, batch_size=cfg.algo.num_envs))
restore_evaluated_policy(agent, state, path, cfg.budget.keep_best)
steer = []
with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
    td = env.reset()
    for _ in range(cfg.env.max_steps):
        td = agent.greedy_policy(td)
        steer.append(float(td["action"][0, 0]) * cfg.env.kinematic.max_turn_deg)
        full = env.step(td)
        if bool(full["next", "done"].all()):
            break
        td = step_mdp(full)
np.set_printoptions(precision=0, suppress=True, linewidth=100)
print(path, f"{len(steer)} steps")
print(np.array(steer).round())

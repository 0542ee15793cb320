"""Probe a DDPG checkpoint: its greedy steering (degrees a step) over one episode from the map's
start, and the critic's slope along the action, |dQ/da|, over 800 greedy states (8 boats x 100
steps), with how far the actor's action moves under observation noise of a few sizes.

    python docs/results/issue11/actor_smoothness/probe.py RUN/checkpoint.pt
"""

import sys

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from usv_rl.algos import make_agent, restore_evaluated_policy
from usv_rl.checkpoint import load_checkpoint
from usv_rl.env import make_env

torch.set_num_threads(1)
path = sys.argv[1]
state = load_checkpoint(path)
cfg = OmegaConf.merge(state["config"], {"logger": {"backend": "none"}})
agent = make_agent(cfg.algo, make_env(cfg, batch_size=cfg.algo.num_envs))
restore_evaluated_policy(agent, state, path, cfg.budget.keep_best)


def greedy_states(boats: int, steps: int, seed: int) -> tuple[torch.Tensor, list[float]]:
    """Observations [steps * boats, obs] of greedy episodes, and boat 0's steering in degrees."""
    env = make_env(cfg, batch_size=boats, seed=seed)
    observations, steer = [], []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(steps):
            td = agent.greedy_policy(td)
            observations.append(td["observation"].clone())
            steer.append(float(td["action"][0, 0]) * cfg.env.kinematic.max_turn_deg)
            full = env.step(td)
            if bool(full["next", "done"].all()):
                break
            td = step_mdp(full)
    return torch.cat(observations), steer


_, steer = greedy_states(1, cfg.env.max_steps, seed=123)
np.set_printoptions(precision=0, suppress=True, linewidth=100)
print(f"{path}\ngreedy steering from the start, {len(steer)} steps (degrees):")
print(np.array(steer).round())

obs, _ = greedy_states(8, 100, seed=5)
n = obs.shape[0]
action = agent.actor(TensorDict({"observation": obs}, [n]))["action"].detach().requires_grad_()
q = agent.critic(TensorDict({"observation": obs, "action": action}, [n]))["state_action_value"]
(slope,) = torch.autograd.grad(q.sum(), action)
print(f"{n} greedy states, mean Q {q.mean():.1f}")
print(f"|dQ/d steer| median {slope[:, 0].abs().median():.2f}, mean {slope[:, 0].abs().mean():.2f}")
with torch.no_grad():
    for sigma in (0.02, 0.05, 0.1):
        near = agent.actor(TensorDict({"observation": obs + sigma * torch.randn_like(obs)}, [n]))
        moved = (near["action"] - action).norm(dim=-1).mean()
        print(f"sigma {sigma}: mean ||mu(s) - mu(s + e)|| = {moved:.3f}")

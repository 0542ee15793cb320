"""Throwaway: the frame at which A2C's first training episode reaches the goal (default config)."""
import json, sys, tempfile, torch
from usv_rl import compose, training
from usv_rl.algos import make_agent as real_make_agent

seed, limit = int(sys.argv[1]), int(sys.argv[2])
found = {}

class Reached(Exception):
    pass

def make_agent(cfg_algo, env):
    agent = real_make_agent(cfg_algo, env)
    learn = agent.learn
    def wrapped(batch, frames):
        stats = learn(batch, frames)
        done = batch["next", "done"].squeeze(-1)
        reached = batch["next", "reached"].reshape(done.shape)[done]
        if bool(reached.any()):
            found["frames"] = frames
            found["episodes_reached_in_batch"] = int(reached.sum())
            raise Reached()
        return stats
    agent.learn = wrapped
    return agent

training.make_agent = make_agent
cfg = compose(["algo=a2c", "logger=none", "budget.threads=1", f"seed={seed}",
               f"budget.total_frames={limit}", "budget.eval_every=0", "budget.eval_maps=0", "budget.eval_episodes=1"])
torch.manual_seed(seed)
try:
    training.train(cfg, tempfile.mkdtemp())
except Reached:
    pass
print(json.dumps({"seed": seed, **found}))

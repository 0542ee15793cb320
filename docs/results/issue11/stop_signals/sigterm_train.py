"""Train DDPG smoke in-process; on SIGTERM report how train() ended (which exception)."""
import sys, traceback, signal
import torch
torch.set_num_threads(1)
from usv_rl import compose
from usv_rl.training import train
cfg = compose(["algo=ddpg_smoke", "budget=smoke", "logger=none", "budget.total_frames=100000000", "budget.max_minutes=2"])
try:
    train(cfg, sys.argv[1])
except BaseException as e:
    print("ENDED WITH", type(e).__name__, repr(e)[:200], flush=True)
    traceback.print_exc()

"""Time DDPG sample+update on a warmed buffer; print a hash of the final params for bitwise checks."""
import hashlib, sys, time
import torch
from usv_rl import compose, make_env
from usv_rl.algos import make_agent
torch.set_num_threads(1)
cfg = compose(["logger=none", *sys.argv[2:]])
torch.manual_seed(0); import numpy as np; np.random.seed(0)
env = make_env(cfg, batch_size=cfg.algo.num_envs, seed=0)
agent = make_agent(cfg.algo, env)
import os
mode = os.environ.get("ADAM", "single")
if mode != "single":
    for name, o in list(agent.optimizers.items()):
        params = [p for g in o.param_groups for p in g["params"]]
        agent.optimizers[name] = torch.optim.Adam(params, lr=o.param_groups[0]["lr"], **({"fused": True} if mode == "fused" else {"foreach": True}))
warm = cfg.algo.init_random_frames
collector = agent.make_collector(env, total_frames=warm + 2048)
seen = 0
for batch in collector:
    seen += batch.numel()
    agent.learn(batch, seen)
collector.shutdown()
n = int(sys.argv[1])
t_s = t_u = 0.0
for i in range(n):
    t0 = time.perf_counter(); s = agent.buffer.sample(); t1 = time.perf_counter()
    agent.step(s); t2 = time.perf_counter()
    t_s += t1 - t0; t_u += t2 - t1
h = hashlib.sha256()
for p in agent.loss.parameters():
    h.update(p.detach().numpy().tobytes())
print(f"sample {1000*t_s/n:.2f} ms  update {1000*t_u/n:.2f} ms  total {1000*(t_s+t_u)/n:.2f} ms  hash {h.hexdigest()[:16]}")

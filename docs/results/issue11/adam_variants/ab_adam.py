import time, sys, torch, numpy as np, hashlib
from usv_rl import compose, make_env
from usv_rl.algos import make_agent
torch.set_num_threads(1)
def build(mode):
    torch.manual_seed(0); np.random.seed(0)
    cfg = compose(["logger=none"])
    env = make_env(cfg, batch_size=cfg.algo.num_envs, seed=0)
    agent = make_agent(cfg.algo, env)
    if mode != "single":
        for name, o in list(agent.optimizers.items()):
            params = [p for g in o.param_groups for p in g["params"]]
            lr = o.param_groups[0]["lr"]
            agent.optimizers[name] = torch.optim.Adam(params, lr=lr, **({"fused": True} if mode == "fused" else {"foreach": True}))
    collector = agent.make_collector(env, total_frames=cfg.algo.init_random_frames + 2048)
    seen = 0
    for b in collector:
        seen += b.numel(); agent.learn(b, seen)
    collector.shutdown()
    return agent
agents = {m: build(m) for m in ["single", "fused", "foreach"]}
times = {m: [] for m in agents}
for rep in range(20):
    for m, a in agents.items():
        t0 = time.perf_counter()
        for _ in range(30):
            a.step(a.buffer.sample())
        times[m].append((time.perf_counter() - t0) / 30 * 1000)
for m, a in agents.items():
    h = hashlib.sha256()
    for p in a.loss.parameters(): h.update(p.detach().numpy().tobytes())
    print(m, f"median {np.median(times[m]):.2f} ms min {min(times[m]):.2f}", h.hexdigest()[:12])

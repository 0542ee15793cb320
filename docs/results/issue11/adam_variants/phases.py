"""Where a DDPG training's time goes: learn (updates), checks, saves, the rest (collection)."""
import sys, time, collections
import torch
import usv_rl.training as T
from usv_rl import compose
torch.set_num_threads(1)
acc = collections.defaultdict(float); cnt = collections.Counter()
def wrap(mod, name, key):
    f = getattr(mod, name)
    def g(*a, **k):
        t0 = time.perf_counter(); r = f(*a, **k); acc[key] += time.perf_counter() - t0; cnt[key] += 1; return r
    setattr(mod, name, g)
wrap(T, "check_greedy", "checks")
wrap(T, "log_iteration", "log_iteration")
wrap(T, "record_episodes", "record_episodes")
orig_run_save = T.Run.save
def save(self, *a, **k):
    t0 = time.perf_counter(); r = orig_run_save(self, *a, **k); acc["save"] += time.perf_counter() - t0; cnt["save"] += 1; return r
T.Run.save = save
import usv_rl.algos.replay as R
orig_learn = R.OffPolicyAgent.learn
def learn(self, *a, **k):
    t0 = time.perf_counter(); r = orig_learn(self, *a, **k); acc["learn"] += time.perf_counter() - t0; cnt["learn"] += 1; return r
R.OffPolicyAgent.learn = learn
seed, frames = int(sys.argv[1]), int(sys.argv[2])
cfg = compose(["logger=none", f"seed={seed}", f"algo.total_frames={frames}", "budget.threads=1"])
t0 = time.perf_counter()
res = T.train(cfg, f"/tmp/phases_run{seed}")
total = time.perf_counter() - t0
print(f"total {total:.1f}s train_s {res.counters['train_s']:.1f} frames {res.counters['frames']}")
for k, v in sorted(acc.items(), key=lambda x: -x[1]):
    print(f"{k:16s} {v:8.1f}s  n={cnt[k]}")

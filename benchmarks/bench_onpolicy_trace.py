"""What an on-policy learner's first batches do: per batch, the mean steering action, the
policy's loc and scale (first action dimension, before tanh), the turns so far, the mean
of every reward term, the critic's mean value against its GAE target (in the learner's
reward units: ``algo.reward_scale`` times the env's), the actor's rate, with
``algo.target_kl`` or ``algo.kl_cap`` the KL the batch moved the policy by (with ``kl_cap``: the
KL after the pull-back, ``step_kl`` the whole step's, ``kl_halvings`` the halvings), and the
seconds its learning took (with ``algo.compile=true``, a batch that compiles or recompiles the
step stands out).

    python benchmarks/bench_onpolicy_trace.py [--batches 30] [overrides ...]

Defaults: ``algo=a2c map=open_water seed=0`` (open water, the goal straight ahead, so any
circling is the learner's doing). Prints one line per batch and writes
outputs/benchmarks/onpolicy_trace.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from tqdm import tqdm

from usv_rl import compose, make_env
from usv_rl.algos import make_agent
from usv_rl.tracking import provenance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, default=30)
    parser.add_argument("--out", default="outputs/benchmarks/onpolicy_trace.json")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. reward.turn_start=0")
    args = parser.parse_args()

    overrides = ["algo=a2c", "map=open_water", "seed=0", "logger=none", *args.overrides]
    cfg = compose(overrides)
    torch.manual_seed(cfg.seed)
    env = make_env(cfg, batch_size=cfg.algo.num_envs, staggered_start=cfg.algo.staggered_start)
    agent = make_agent(cfg.algo, env)
    collector = agent.make_collector(env, total_frames=cfg.algo.frames_per_batch * args.batches)
    rows = []
    for i, batch in enumerate(tqdm(collector, total=args.batches, leave=False, mininterval=5)):
        start = time.perf_counter()
        stats = agent.learn(batch, (i + 1) * batch.numel())
        learn_s = time.perf_counter() - start
        terms = batch["next", "reward_terms"]
        row = {
            "batch": i,
            "action": float(batch["action"][..., 0].mean()),
            "loc": float(batch["loc"][..., 0].mean()),
            "scale": float(batch["scale"][..., 0].mean()),
            "turns": float(batch["next", "turns"].float().mean()),
            "reward": float(batch["next", "reward"].mean()),
            **{f"r_{k}": float(terms[k].mean()) for k in terms.keys()},  # noqa: SIM118
            # the learner's: the critic's mean value against its GAE target, |advantage|, the
            # actor's rate and (with algo.target_kl or algo.kl_cap) the batch's policy KL
            **{
                k: stats[k]
                for k in (
                    "value",
                    "value_target",
                    "advantage_abs",
                    "kl",
                    "step_kl",
                    "kl_halvings",
                    "actor_lr",
                )
                if k in stats
            },
            "learn_s": learn_s,
        }
        rows.append(row)
        tqdm.write(" ".join(f"{k}={v:.3g}" for k, v in row.items()))
    collector.shutdown()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"overrides": overrides, **provenance(), "rows": rows}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

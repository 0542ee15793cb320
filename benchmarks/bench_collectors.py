"""Collection frames/s with one collector and with K collector processes (algo.collector_workers).

    python benchmarks/bench_collectors.py [--workers 1 2] [--models kinematic disturbed]
        [--boats 16 256] [--batches 6] [--threads 1]

Each row collects ``--batches`` batches (after one warm-up batch) of ``frames_per_batch = boats
x 64`` frames with DDPG's exploring policy (actor + OU noise) on the paper map, as usv-train's
collector does, and reports frames per second of collection alone (no learning). With K > 1 the
boats are split over K processes (TorchRL's MultiSyncCollector), each with ``--threads`` torch
threads. Run it on a quiet machine: prints a table and writes outputs/benchmarks/collectors.json.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import torch

from usv_rl import compose, make_env
from usv_rl.algos import make_agent
from usv_rl.env import worker_env_factories
from usv_rl.tracking import provenance

MODELS = {"kinematic": [], "disturbed": ["+experiment=dynamic_disturbed"]}
STEPS_PER_BATCH = 64


def frames_per_second(model: str, boats: int, workers: int, batches: int) -> float:
    cfg = compose(
        [
            *MODELS[model],
            f"algo.num_envs={boats}",
            f"algo.frames_per_batch={boats * STEPS_PER_BATCH}",
            f"algo.collector_workers={workers}",
            "algo.init_random_frames=0",
        ]
    )
    env = make_env(cfg, batch_size=boats)
    agent = make_agent(cfg.algo, env)
    factories = worker_env_factories(cfg, boats, workers) if workers > 1 else None
    total = (batches + 1) * cfg.algo.frames_per_batch
    collector = agent.make_collector(env, total_frames=total, worker_envs=factories)
    try:
        batches_in = iter(collector)
        next(batches_in)  # warm-up: processes started, kernels compiled
        start, frames = time.perf_counter(), 0
        for batch in batches_in:
            frames += batch.numel()
            collector.update_policy_weights_()  # as the training loop does after each update
        return frames / (time.perf_counter() - start)
    finally:
        collector.shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--models", nargs="+", choices=list(MODELS), default=list(MODELS))
    parser.add_argument("--boats", type=int, nargs="+", default=[16, 256])
    parser.add_argument("--batches", type=int, default=6)
    parser.add_argument("--threads", type=int, default=1, help="torch threads per process")
    parser.add_argument("--out", default="outputs/benchmarks/collectors.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    os.environ["OMP_NUM_THREADS"] = str(args.threads)  # the collector processes' threads

    rows = []
    print(f"{'model':<10} {'boats':>6} {'workers':>8} {'frames/s':>10}")
    for model in args.models:
        for boats in args.boats:
            for workers in args.workers:
                fps = frames_per_second(model, boats, workers, args.batches)
                rows.append({"model": model, "boats": boats, "workers": workers, "fps": fps})
                print(f"{model:<10} {boats:>6} {workers:>8} {fps:>10,.0f}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "threads_per_process": args.threads,
        "steps_per_batch": STEPS_PER_BATCH,
        "batches": args.batches,
        "cpus": os.cpu_count(),
        **provenance(),
    }
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

"""DDPG training throughput (env frames per second, learning included) per replay mode.

    python benchmarks/bench_ddpg_fps.py [--frames 20480]

Trains the default DDPG for ``--frames`` frames (after the 10,240 random warm-up frames have
been collected, so every measured batch pays for its gradient updates) with each replay mode and
reports frames per second over the learning part. Writes outputs/benchmarks/ddpg_fps.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from usv_rl import compose, make_env
from usv_rl.algos import make_agent
from usv_rl.tracking import provenance


def measure(replay: str, n_steps: int, frames: int) -> float:
    cfg = compose([f"algo.replay={replay}", f"algo.n_steps={n_steps}", "logger=none"])
    torch.set_num_threads(cfg.budget.threads)
    env = make_env(cfg, batch_size=cfg.algo.num_envs, seed=0)
    agent = make_agent(cfg.algo, env)
    warmup = cfg.algo.init_random_frames
    collector = agent.make_collector(env, total_frames=warmup + frames)
    seen, start = 0, None
    for batch in collector:
        seen += batch.numel()
        agent.learn(batch, seen)
        if seen >= warmup and start is None:
            start = time.perf_counter()
    collector.shutdown()
    return frames / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20_480)
    parser.add_argument("--out", default="outputs/benchmarks/ddpg_fps.json")
    args = parser.parse_args()
    rows = []
    for replay, n_steps in [("uniform", 1), ("uniform", 8), ("prioritized", 8),
                            ("prioritized_sequences", 8)]:  # fmt: skip
        fps = measure(replay, n_steps, args.frames)
        rows.append({"replay": replay, "n_steps": n_steps, "frames_per_s": round(fps, 1)})
        print(f"{replay:<22} n_steps={n_steps}  {fps:8.1f} frames/s")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"frames": args.frames, **provenance(), "rows": rows}, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

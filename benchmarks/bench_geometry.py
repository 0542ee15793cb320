"""Time usv_rl.geometry on CPU (2 threads): cast_rays eager/compiled and the per-step tests.

Usage: PYTHONPATH=. .venv/bin/python benchmarks/bench_geometry.py [--no-compiled] [--reps 200]
Prints a table (median and best of `reps` calls, in ms) and writes
outputs/benchmarks/geometry.json. The compiled path compiles once per batch size. On a shared
machine the median suffers from other processes; the best call is the uncontended estimate.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import torch

from usv_rl.geometry import (
    cast_rays,
    points_outside,
    segment_hits_rects,
    segment_point_distance,
)
from usv_rl.tracking import provenance

THREADS = 2
BATCHES = (1, 64, 1024, 4096)
N_RAYS = 16
N_RECTS = 20
MAP_SIZE = (100.0, 100.0)
MAX_RANGE = 30.0
TARGET_MS = 2.5  # cast_rays budget at batch 4096 for 1e6 boat-steps/s of the whole env


def scene(n: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """Random boats, headings and N_RECTS rectangles per boat (about 20% padding)."""
    g = torch.Generator().manual_seed(seed)
    low = torch.rand(n, N_RECTS, 2, generator=g) * 90
    high = low + 1 + torch.rand(n, N_RECTS, 2, generator=g) * 10
    return {
        "origin": torch.rand(n, 2, generator=g) * 100,
        "heading": (torch.rand(n, generator=g) * 2 - 1) * math.pi,
        "step": torch.randn(n, 2, generator=g),
        "rects": torch.cat([low, high], dim=-1),
        "mask": torch.rand(n, N_RECTS, generator=g) > 0.2,
        "size": torch.tensor(MAP_SIZE),
    }


def timed(fn: Callable[[], object], reps: int) -> tuple[float, float]:
    """(median, best) wall time of fn() in ms after a warm-up."""
    for _ in range(max(3, reps // 20)):
        fn()
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    times.sort()
    return times[len(times) // 2] * 1e3, times[0] * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=200)
    parser.add_argument("--no-compiled", action="store_true", help="skip the torch.compile path")
    parser.add_argument("--out", default="outputs/benchmarks/geometry.json")
    args = parser.parse_args()
    torch.set_num_threads(THREADS)

    rows = []
    compile_s: dict[int, float] = {}  # first compiled call per batch size (one compile each)
    for n in BATCHES:
        s = scene(n)
        p1 = s["origin"] + s["step"]

        def rays(compiled: bool, s=s) -> torch.Tensor:
            return cast_rays(
                s["origin"],
                s["heading"],
                s["rects"],
                s["mask"],
                s["size"],
                N_RAYS,
                MAX_RANGE,
                compiled=compiled,
            )

        cases: dict[str, Callable[[], object]] = {
            "cast_rays": lambda: rays(False),
            "segment_hits_rects": lambda s=s, p1=p1: segment_hits_rects(
                s["origin"], p1, s["rects"], s["mask"]
            ),
            "points_outside": lambda s=s, p1=p1: points_outside(p1, s["size"]),
            "segment_point_distance": lambda s=s, p1=p1: segment_point_distance(
                s["origin"], p1, s["origin"][0].expand_as(p1)
            ),
        }
        if not args.no_compiled:
            start = time.perf_counter()
            same = torch.allclose(rays(True), rays(False), atol=1e-4)
            compile_s[n] = time.perf_counter() - start
            if not same:
                raise SystemExit(f"compiled cast_rays disagrees with eager at batch {n}")
            cases["cast_rays compiled"] = lambda: rays(True)
        for name, fn in cases.items():
            median, best = timed(fn, args.reps)
            rows.append(
                {
                    "op": name,
                    "batch": n,
                    "median_ms": median,
                    "best_ms": best,
                    "per_s_median": n / (median / 1e3),
                }
            )

    header = f"{'op':<24}{'batch':>7}{'median ms':>11}{'best ms':>10}{'boats/s':>13}"
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['op']:<24}{r['batch']:>7}{r['median_ms']:>11.3f}{r['best_ms']:>10.3f}"
            f"{r['per_s_median']:>13.3g}"
        )
    for n, seconds in compile_s.items():
        print(f"first compiled call at batch {n} (compile or cache load): {seconds:.1f} s")

    result = {
        "threads": THREADS,
        "n_rays": N_RAYS,
        "n_rects": N_RECTS,
        "max_range": MAX_RANGE,
        "target_ms_cast_rays_4096": TARGET_MS,
        **provenance(),
        "first_compiled_call_s": {str(n): seconds for n, seconds in compile_s.items()},
        "rows": rows,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

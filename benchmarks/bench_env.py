"""Env throughput: boat-steps per second at several batch sizes and motion models.

    python benchmarks/bench_env.py [--threads 2] [--batches 1 64 1024 4096] [--compiled-step]
        [--models kinematic fossen3dof disturbed traffic]  # default: all but fossen3dof
        [--integrator compiled|torch]               # the 3-DOF rows' env.fossen.integrator
        [--device cuda]                             # default batches there: 1024 to 65536

16 rays, 20 rectangles per map (one random map per boat), random actions. Three figures per row:
``sim`` is the physics + sensing + reward (``USVEnv._step``) alone; ``env`` is the TorchRL
``USVEnv.step_and_maybe_reset`` (spec handling and the partial resets of boats that reached
their goal included); ``torchrl`` is ``TransformedEnv.step_and_maybe_reset`` with the
observation, step-counter, init and reward-sum transforms, as a collector runs it.
Prints a table and writes outputs/benchmarks/env.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numba
import torch

from usv_rl import compose, make_env
from usv_rl.devices import resolve_device
from usv_rl.errors import UsvConfigError
from usv_rl.map_config import map_pool
from usv_rl.tracking import provenance


def steps_per_second(fn, n_boats: int, min_time_s: float, device: torch.device) -> float:
    """Run ``fn`` until ``min_time_s`` passes (after a warm-up); boat-steps per second (on a
    GPU, the clock stops when its queue has run)."""

    def sync() -> None:
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    for _ in range(3):
        fn()
    sync()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < min_time_s:
        fn()
        calls += 1
    sync()
    return calls * n_boats / (time.perf_counter() - start)


# The motion models a row can measure: the paper's kinematic step, the calm 3-DOF model, and the
# 3-DOF model with waves, current and wind (the paper's dynamic setting).
MODELS = {
    "kinematic": ["env=kinematic"],
    "fossen3dof": ["env=fossen3dof"],
    "disturbed": ["+experiment=dynamic_disturbed"],
    # the kinematic step with 3 target ships per boat (random encounters, redrawn at resets)
    "traffic": ["env=kinematic", "traffic=random", "traffic.random.min_ships=3"],
}


def numba_layer() -> str | None:
    """The threading layer the 3-DOF kernel ran its parallel blocks on (None: it never did)."""
    try:
        return numba.threading_layer()
    except ValueError:  # no parallel numba function has run in this process
        return None


def bench(
    model: str,
    batch: int,
    maps,
    compiled: bool,
    compiled_step: bool,
    integrator: str,
    device: str = "cpu",
) -> dict[str, float]:
    integrate = [] if model == "kinematic" else [f"env.fossen.integrator={integrator}"]
    cfg = compose(
        [
            f"device={device}",
            *MODELS[model],
            *integrate,
            "map=random",
            "map.resample=fixed",
            f"env.compiled_sensor={compiled}",
            f"env.compiled_step={compiled_step}",
        ]
    )
    env = make_env(cfg, batch_size=batch, maps=maps[:batch] if batch <= len(maps) else maps)
    base = env.base_env
    td = env.reset()
    generator = torch.Generator().manual_seed(0)
    actions = (torch.rand(64, batch, 2, generator=generator) * 2 - 1).to(env.device)
    state = {"i": 0, "td": td}

    def sim_step():
        state["i"] = (state["i"] + 1) % 64
        base_td = state["td"].select("action", strict=False)
        base_td["action"] = actions[state["i"]]
        base._step(base_td)

    def stepper(stepped_env):
        state = {"i": 0, "td": stepped_env.reset()}

        def one_step():
            state["i"] = (state["i"] + 1) % 64
            state["td"]["action"] = actions[state["i"]]
            _, state["td"] = stepped_env.step_and_maybe_reset(state["td"])

        return one_step

    min_time = 1.0 if model in ("kinematic", "traffic") else 0.5
    return {
        "sim_steps_per_s": steps_per_second(sim_step, batch, min_time, env.device),
        "env_steps_per_s": steps_per_second(stepper(base), batch, min_time, env.device),
        "torchrl_steps_per_s": steps_per_second(stepper(env), batch, min_time, env.device),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batches", type=int, nargs="+", help="default: 1 64 1024 4096 (cpu)")
    parser.add_argument(
        "--models", nargs="+", choices=list(MODELS), default=["kinematic", "disturbed", "traffic"]
    )
    parser.add_argument("--compiled", action="store_true", help="env.compiled_sensor=true")
    parser.add_argument("--compiled-step", action="store_true", help="env.compiled_step=true")
    parser.add_argument(
        "--integrator", choices=["compiled", "torch"], default="compiled", help="3-DOF rows"
    )
    parser.add_argument("--device", default="cpu", help="cpu, cuda, cuda:N or mps")
    parser.add_argument("--out", help="default: outputs/benchmarks/env.json (env_<device>.json)")
    args = parser.parse_args()
    try:
        resolve_device(args.device, "--device")
    except UsvConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    torch.set_num_threads(args.threads)
    on_cpu = args.device == "cpu"
    batches = args.batches or ([1, 64, 1024, 4096] if on_cpu else [1024, 4096, 16384, 65536])
    name = "env.json" if on_cpu else f"env_{args.device.replace(':', '')}.json"
    out = Path(args.out or f"outputs/benchmarks/{name}")

    cfg = compose(["map=random", "map.random.n_obstacles=[20,20]"])
    maps = map_pool(cfg.map, 256, seed=0)
    rows = []
    header = ("model", "batch", "sim steps/s", "env steps/s", "torchrl steps/s")
    print("{:<11} {:>6} {:>14} {:>14} {:>16}".format(*header))
    for model in args.models:
        for batch in batches:
            result = bench(
                model,
                batch,
                maps,
                args.compiled,
                args.compiled_step,
                args.integrator,
                args.device,
            )
            rows.append({"model": model, "batch": batch, **result})
            print(
                f"{model:<11} {batch:>6} {result['sim_steps_per_s']:>14,.0f} "
                f"{result['env_steps_per_s']:>14,.0f} {result['torchrl_steps_per_s']:>16,.0f}"
            )
    out.parent.mkdir(parents=True, exist_ok=True)
    device = torch.device(args.device)
    card = torch.cuda.get_device_name(device) if device.type == "cuda" else None
    meta = {
        "device": args.device,
        "card": card,
        "compiled_sensor": args.compiled,
        "compiled_step": args.compiled_step,
        "integrator": args.integrator,
        "threads": args.threads,
        "numba_threading_layer": numba_layer(),
        **provenance(),
    }
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

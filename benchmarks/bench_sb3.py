"""Peer comparison: Stable-Baselines3 DDPG on the gymnasium adapter of the same map.

    python benchmarks/bench_sb3.py [--seed 0] [--time-limit-s 900] [--eval-every 5000]
    python benchmarks/bench_sb3.py --rate-only --time-limit-s 240 +experiment=dynamic_disturbed

SB3's DDPG with the paper's hyper-parameters (Adam 1e-3, gamma 0.99, tau 0.005, 256-256 MLPs,
batch 256, OU noise theta 0.15 sigma 0.2, 10,240 random warm-up steps) on one boat through
``gymnasium.make("usv_rl/USV-v0")``. Every ``--eval-every`` env steps its greedy policy is scored
by the same evaluation as ours (20 jittered episodes on the paper map, the same target); the
wall time and env steps at the first solved check that new starts confirm are reported.
Writes outputs/benchmarks/sb3.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium
import numpy as np
import torch
from stable_baselines3 import DDPG
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise
from tensordict.nn import TensorDictModuleBase

import usv_rl.gym_adapter  # noqa: F401  (registers usv_rl/USV-v0)
from usv_rl import compose
from usv_rl.evaluation import confirmations, greedy_check, is_solved
from usv_rl.tracking import git_commit, provenance


class SB3Policy(TensorDictModuleBase):
    """An SB3 model's deterministic policy as a TorchRL-style module for run_episodes."""

    in_keys = ["observation"]
    out_keys = ["action"]

    def __init__(self, model: DDPG) -> None:
        super().__init__()
        self.model = model

    def forward(self, td):
        action, _ = self.model.predict(td["observation"].numpy(), deterministic=True)
        td["action"] = torch.as_tensor(action, dtype=torch.float32)
        return td


class SolvedCheck(BaseCallback):
    """Greedy check every ``every`` steps; stops training at the first solved check that new
    starts confirm (``budget.confirm_checks``, as in usv-train)."""

    def __init__(self, cfg, every: int | None, time_limit_s: float, warm_up_steps: int) -> None:
        super().__init__()
        self.cfg, self.every, self.time_limit_s = cfg, every, time_limit_s
        self.warm_up_steps = warm_up_steps
        self.start = time.perf_counter()
        self.learning_start: float | None = None  # when the first learning step began
        self.checks: list[dict] = []
        self.solved_at: dict | None = None
        self.confirmation_draws = 0  # new starts sailed so far

    def _on_step(self) -> bool:
        elapsed = time.perf_counter() - self.start
        if self.learning_start is None and self.num_timesteps >= self.warm_up_steps:
            self.learning_start = time.perf_counter()
        if self.every and self.num_timesteps % self.every == 0:
            record = greedy_check(self.cfg, SB3Policy(self.model), "sb3_ddpg")
            record = {"steps": self.num_timesteps, "wall_s": round(elapsed, 1), **record}
            self.checks.append(record)
            print(json.dumps(record))
            if is_solved(record, self.cfg.budget):  # confirmed on new starts, as usv-train does
                policy = SB3Policy(self.model)
                again = confirmations(self.cfg, policy, "sb3_ddpg", self.confirmation_draws)
                self.confirmation_draws += len(again)
                record["confirmations"] = again
                if all(is_solved(r, self.cfg.budget) for r in again):
                    # the time when the confirmation ended, as usv-train's solved_at_s
                    record["wall_s"] = round(time.perf_counter() - self.start, 1)
                    self.solved_at = record
                    return False
        return elapsed < self.time_limit_s


def main() -> None:
    commit = git_commit()  # HEAD at the start: it may move during a long run
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit-s", type=float, default=900.0)
    parser.add_argument("--eval-every", type=int, default=5000)
    parser.add_argument("--out", default="outputs/benchmarks/sb3.json")
    parser.add_argument("--rate-only", action="store_true", help="no checks: step rates only")
    parser.add_argument(
        "overrides", nargs="*", help="Hydra overrides, e.g. budget.solved_max_turns=1000"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)

    cfg = compose([f"seed={args.seed}", "logger=none", *args.overrides])
    env = gymnasium.make("usv_rl/USV-v0", cfg=cfg)
    noise = OrnsteinUhlenbeckActionNoise(
        mean=np.zeros(2), sigma=cfg.algo.ou_sigma * np.ones(2), theta=cfg.algo.ou_theta
    )
    model = DDPG(
        "MlpPolicy",
        env,
        learning_rate=cfg.algo.actor_lr,
        buffer_size=cfg.algo.buffer_size,
        learning_starts=cfg.algo.init_random_frames,
        batch_size=cfg.algo.batch_size,
        tau=cfg.algo.tau,
        gamma=cfg.algo.gamma,
        action_noise=noise,
        policy_kwargs={"net_arch": list(cfg.algo.hidden_sizes)},
        seed=args.seed,
        device="cpu",
    )
    every = None if args.rate_only else args.eval_every
    check = SolvedCheck(cfg, every, args.time_limit_s, cfg.algo.init_random_frames)
    start = time.perf_counter()
    model.learn(total_timesteps=10_000_000, callback=check)
    end = time.perf_counter()
    wall_s = end - start
    warm_up = cfg.algo.init_random_frames
    learning_s = None if check.learning_start is None else end - check.learning_start
    result = {
        "overrides": list(args.overrides),
        "warm_up_steps_per_s": (
            None
            if check.learning_start is None
            else round(warm_up / (check.learning_start - start), 1)
        ),
        "learning_steps_per_s": (
            None if not learning_s else round((model.num_timesteps - warm_up) / learning_s, 1)
        ),
        "seed": args.seed,
        "solved": check.solved_at is not None,
        "solved_at_steps": check.solved_at["steps"] if check.solved_at else None,
        "solved_at_s": check.solved_at["wall_s"] if check.solved_at else None,
        "steps": int(model.num_timesteps),
        "wall_s": round(wall_s, 1),
        "steps_per_s": round(model.num_timesteps / wall_s, 1),
        **provenance(),
        "commit": commit,
        "checks": check.checks,
    }
    print(json.dumps({k: v for k, v in result.items() if k != "checks"}))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

"""Greedy checks during training draw other starts than the final evaluation."""

from __future__ import annotations

import torch

from usv_rl import compose
from usv_rl.evaluation import evaluate_policy_sets, greedy_check


def straight_ahead(td):
    """Full speed, no steering: where each episode ends depends only on its start."""
    td["action"] = torch.tensor([0.0, 1.0]).expand(td.batch_size[0], 2).clone()
    return td


def test_greedy_check_uses_offset_seed_not_the_final_evaluation_starts():
    cfg = compose(["budget.eval_episodes=4", "budget.eval_maps=0", "env.max_steps=40"])
    offset = cfg.budget.check_seed_offset
    assert offset != 0
    check = greedy_check(cfg, straight_ahead, "straight")
    (same,) = evaluate_policy_sets(cfg, straight_ahead, "straight", seed=cfg.seed + offset).values()
    (final,) = evaluate_policy_sets(cfg, straight_ahead, "straight").values()
    assert check == same
    assert check["avg_reward"] != final["avg_reward"]

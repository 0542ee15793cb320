"""Staggered first episodes (``algo.staggered_start``): each boat's first truncation moves to a
seeded uniform step, later episodes run the full ``env.max_steps``, nothing else changes."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from usv_rl import compose, make_env

MAX_STEPS = 12
STEPS = 30  # two and a half episodes of straight sailing in open water: no goal, no collision


def straight_rollout(staggered: bool, seed: int = 5, boats: int = 16) -> TensorDictBase:
    cfg = compose(["map=open_water", f"env.max_steps={MAX_STEPS}"])
    env = make_env(cfg, batch_size=boats, seed=seed, staggered_start=staggered)
    zero = env.action_spec.zero()
    return env.rollout(STEPS, policy=lambda td: td.set("action", zero), break_when_any_done=False)


def truncation_steps(td: TensorDictBase) -> list[list[int]]:
    """Per boat, the rollout steps whose transition was truncated."""
    truncated = td["next", "truncated"][..., 0]
    return [row.nonzero().flatten().tolist() for row in truncated]


def test_first_truncation_follows_each_boats_draw_then_every_max_steps():
    td = straight_rollout(staggered=True)
    assert not td["next", "terminated"].any()  # only the step limit ends these episodes
    first_counts = td["step_count"][:, 0, 0].tolist()
    assert all(0 <= c < MAX_STEPS for c in first_counts)
    assert len(set(first_counts)) > 3  # 16 boats out of phase, not one shared count
    for count, steps in zip(first_counts, truncation_steps(td), strict=True):
        first = MAX_STEPS - count - 1  # the step whose count reaches MAX_STEPS
        expected = list(range(first, STEPS, MAX_STEPS))
        assert steps == expected, (count, steps)


def test_without_it_every_boat_times_out_together():
    td = straight_rollout(staggered=False)
    assert td["step_count"][:, 0, 0].eq(0).all()
    assert truncation_steps(td) == [[MAX_STEPS - 1, 2 * MAX_STEPS - 1]] * 16


def test_the_draws_follow_the_seed_and_leave_the_boats_motion_alone():
    a, b, c = (
        straight_rollout(True, seed=5),
        straight_rollout(True, seed=5),
        straight_rollout(True, 6),
    )
    assert torch.equal(a["step_count"][:, 0], b["step_count"][:, 0])
    assert not torch.equal(a["step_count"][:, 0], c["step_count"][:, 0])
    plain = straight_rollout(staggered=False)
    for boat, count in enumerate(a["step_count"][:, 0, 0].tolist()):
        first = MAX_STEPS - count  # steps this boat sails before its first reset
        same = a["next", "position"][boat, :first], plain["next", "position"][boat, :first]
        assert first >= 1 and torch.equal(*same)

"""The held-out trace benchmark's episode classification, on hand-made episodes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from usv_rl import compose
from usv_rl.env import make_env
from usv_rl.map_config import map_pool

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_held_out_trace.py"
spec = importlib.util.spec_from_file_location("bench_held_out_trace", SCRIPT)
trace = importlib.util.module_from_spec(spec)
spec.loader.exec_module(trace)


def hand_made() -> dict[str, np.ndarray]:
    """Three boats on a 100 x 100 map, 4 steps: a success, a touch at step 2, a stall."""
    position = np.zeros((5, 3, 2))
    position[:, 0] = [[50, 50], [50, 55], [50, 60], [50, 65], [50, 70]]  # all mid-map
    position[:, 1] = [[5, 50], [5, 55], [5, 60], [5, 60], [5, 60]]  # all within 10 of the west
    position[:, 2] = [[50, 50], [8, 50], [50, 50], [50, 50], [50, 50]]  # one of 5 near the edge
    return {
        "position": position,
        # |dpsi| per step: boat 1 turns at step 0 (12 deg) and steers below the 10-deg threshold
        # at step 1 (6 deg: in [5, 10)), then touches at step 2
        "heading_change_deg": np.array(
            [[0.0, 12.0, 30.0], [4.0, 6.0, 30.0], [0.0, 0.0, 30.0], [0.0, 0.0, 30.0]]
        ),
        "turning": np.array(
            [[False, True, True], [False, False, True], [False, False, True], [False, False, True]]
        ),
        "forward_cells": np.array(
            [[9.0, 7.5, 40.0], [9.0, 3.0, 40.0], [9.0, 1.0, 40.0], [9.0, 0.0, 40.0]]
        ),
        "collisions": np.array([[0, 0, 0], [0, 0, 0], [0, 1, 0], [0, 2, 0]]),
        "reached": np.array([True, False, False]),
        "turns": np.array([0, 1, 1]),
        "steps": np.array([4, 4, 4]),
    }


def test_each_episode_is_classified_as_computed_by_hand() -> None:
    rows = trace.episodes(
        hand_made(), lookback=2, near_deg=5.0, map_size=(100, 100), edge_cells=10.0
    )
    success, touch, stall = rows
    assert success["outcome"] == "success"
    assert success["path_cells"] == pytest.approx(20.0)
    assert success["turning_share"] == 0.0
    assert success["edge_share"] == 0.0
    assert touch["outcome"] == "touch"
    assert touch["first_touch_step"] == 2
    assert touch["turning_steps_before"] == 1  # steps 0 (12 deg) and 1 (6 deg): one turns
    assert touch["forward_cells_before"] == 7.5  # before step 0, two steps before the touch
    assert touch["turning_share"] == pytest.approx(1 / 4)
    assert touch["near_threshold_share"] == pytest.approx(1 / 4)
    assert touch["edge_share"] == 1.0
    assert stall["outcome"] == "stall"
    assert stall["turning_share"] == 1.0
    assert stall["edge_share"] == pytest.approx(1 / 5)

    totals = trace.summary(rows, lookback=2)
    assert (totals["success"], totals["touch"], totals["stall"]) == (1, 1, 1)
    assert totals["touch_without_a_turn_in_2_steps"] == 0
    assert totals["mean_turns_of_successes"] == 0.0
    assert totals["edge_share"] == pytest.approx((0 + 1 + 1 / 5) / 3)


def test_the_sign_column_is_the_default_observations_last() -> None:
    assert trace.sign_column(compose(["logger=none"])) == 19  # 2 + 1 + 16 before it
    assert trace.sign_column(compose(["logger=none", "+experiment=paper_observation"])) is None


class FullRudder:
    """A stub agent: full rudder every step, recording the turn sign its policy is shown."""

    def __init__(self, action_size: int) -> None:
        self.action_size, self.seen = action_size, []

    def greedy_policy(self, td):
        self.seen.append(td["observation"][:, 19].clone())
        td["action"] = torch.ones(td.batch_size[0], self.action_size)
        return td


@pytest.mark.parametrize("sign", ["actual", "zero"])
def test_sign_zero_hides_the_turn_sign_from_the_policy(sign: str) -> None:
    cfg = compose(["logger=none", "env.max_steps=4"])
    maps = map_pool(cfg.map, 1, cfg.map.seed)
    agent = FullRudder(make_env(cfg, batch_size=1).action_spec.shape[-1])
    sailed = trace.sail(cfg, agent, maps, sign)
    seen = torch.stack(agent.seen)[:, 0].tolist()
    assert sailed["turning"][:, 0].all()  # every full-rudder step turns (30 deg)
    assert seen == ([0.0, 1.0, 1.0, 1.0] if sign == "actual" else [0.0] * 4)


class Linear:
    """A stub agent whose rudder is w . observation (and a second action dimension, 9 w . obs,
    that the sensitivity must leave out)."""

    def __init__(self, weights: list[float]) -> None:
        self.weights = torch.tensor(weights)

    def greedy_policy(self, td):
        rudder = (td["observation"] * self.weights).sum(-1, keepdim=True)
        td["action"] = torch.cat([rudder, 9 * rudder], dim=-1)
        return td


def test_sensitivity_is_the_summed_absolute_weight_of_each_component() -> None:
    agent = Linear([0.5, -0.25, 2.0, -1.0])
    observations = torch.rand(7, 4)
    columns = {"position": slice(0, 2), "yaw_to_goal": slice(2, 3), "turn_direction": slice(3, 4)}
    gains = trace.sensitivity(agent, observations, columns)
    assert gains == pytest.approx({"position": 0.75, "yaw_to_goal": 2.0, "turn_direction": 1.0})

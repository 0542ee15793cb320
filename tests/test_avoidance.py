"""The velocity-obstacle baseline: free water leaves the follower alone, a head-on ship is
avoided to starboard, and on every Imazu case A* with it misses every ship where A* alone
hits one."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase

from usv_rl import compose
from usv_rl.planners.avoidance import AvoidanceConfig, VelocityObstacleAvoider
from usv_rl.planners.sailing import plan_and_sail


class Straight(TensorDictModuleBase):
    """A follower that always wants steer 0 at full speed."""

    in_keys, out_keys = ["position"], ["action"]

    def forward(self, td):
        return td.set("action", torch.tensor([[0.0, 1.0]]).expand(td.batch_size[0], 2))


class SlowStraight(TensorDictModuleBase):
    """A follower that wants steer 0 at its slowest (speed -1), as one slowing for a bend."""

    in_keys, out_keys = ["position"], ["action"]

    def forward(self, td):
        return td.set("action", torch.tensor([[0.0, -1.0]]).expand(td.batch_size[0], 2))


def scene(ship_xy, ship_course_rad, ship_speed=5.0, ranges=60.0):
    return TensorDict(
        {
            "position": torch.tensor([[0.0, 0.0]]),
            "heading": torch.tensor([math.pi / 2]),  # north
            "ranges": torch.full((1, 16), ranges),
            "ship_position": torch.tensor([[ship_xy]]),
            "ship_course": torch.tensor([[ship_course_rad]]),
            "ship_speed": torch.tensor([[ship_speed]]),
            "ship_mask": torch.tensor([[True]]),
        },
        batch_size=[1],
    )


def avoider(**cfg) -> VelocityObstacleAvoider:
    return VelocityObstacleAvoider(Straight(), AvoidanceConfig(**cfg), 30.0, 5.0, 4.0, 0.2)


def test_a_ship_far_off_the_track_leaves_the_followers_command():
    td = avoider()(scene([100.0, 0.0], math.pi / 2))  # abeam, on a parallel course
    assert td["action"].tolist() == [[0.0, 1.0]]


def test_a_head_on_ship_is_avoided_to_starboard():
    """Dead ahead on the reciprocal course, 60 cells off: straight on is a collision; the
    cheapest safe command turns right (negative steer: clockwise, to starboard)."""
    td = avoider()(scene([0.0, 60.0], -math.pi / 2))
    steer = float(td["action"][0, 0])
    assert steer < 0
    # by hand: after the chosen command the two would miss by more than radius + safety
    heading = math.pi / 2 + steer * math.radians(30)
    speed = 5.0 * (0.2 + 0.8 * (float(td["action"][0, 1]) + 1) / 2)
    own_v = torch.tensor([math.cos(heading), math.sin(heading)]) * speed
    closing = own_v - torch.tensor([0.0, -5.0])
    offset = torch.tensor([0.0, 60.0])
    t = float(offset @ closing / (closing @ closing))
    miss = float(torch.linalg.vector_norm(offset - closing * min(max(t, 0), 15)))
    assert miss >= 10.0


def test_the_followers_own_command_is_judged_at_the_speed_it_asks_for():
    """A ship crossing from the east at 5 cells a step, 30 cells off and 6 ahead: at full speed
    (5 cells a step) the boat would pass 17 cells ahead of it, at its slowest (1 cell a step)
    the two meet at step 6. The follower asks for the slowest: the avoider must not keep it."""
    ship = scene([30.0, 6.0], math.pi)  # course west
    slow = VelocityObstacleAvoider(SlowStraight(), AvoidanceConfig(), 30.0, 5.0, 4.0, 0.2)
    action = slow(ship)["action"][0].tolist()
    assert action != [0.0, -1.0]
    heading = math.pi / 2 + action[0] * math.radians(30)
    speed = 5.0 * (0.2 + 0.8 * (action[1] + 1) / 2)
    closing = torch.tensor([math.cos(heading), math.sin(heading)]) * speed - torch.tensor([-5.0, 0])
    offset = torch.tensor([30.0, 6.0])
    t = float(offset @ closing / (closing @ closing))
    miss = float(torch.linalg.vector_norm(offset - closing * min(max(t, 0), 15)))
    assert miss >= 10.0  # the command kept misses by more than radius + safety


def test_a_blocked_beam_rules_a_heading_out():
    td = scene([100.0, 0.0], math.pi / 2)
    td["ranges"][0, 0] = 3.0  # dead ahead: a wall 3 cells off
    out = avoider()(td)
    assert float(out["action"][0, 0]) != 0.0


@pytest.mark.parametrize("case", [1, 10, 17])
def test_velocity_obstacles_miss_the_ships_that_blind_astar_hits(case):
    blind, _, _ = plan_and_sail(compose([f"+scenario=imazu_{case:02d}"], "plan"))
    seeing, _, _ = plan_and_sail(
        compose([f"+scenario=imazu_{case:02d}", "planner.avoidance.enabled=true"], "plan")
    )
    assert blind["vessel_collision_rate"] == 1.0 and blind["success_rate"] == 0.0
    assert seeing["vessel_collision_rate"] == 0.0 and seeing["success_rate"] == 1.0
    assert seeing["min_separation_cells"] > 4.0  # the ships' radius


def test_avoidance_needs_a_continuous_action_space():
    from usv_rl.errors import UsvConfigError

    cfg = compose(["+scenario=imazu_01", "planner.avoidance.enabled=true", "env=discrete5"], "plan")
    with pytest.raises(UsvConfigError, match="planner.avoidance.enabled: true needs env"):
        plan_and_sail(cfg)

"""COLREG behaviour scores and the ship domain on hand-made tracks that pass and fail them."""

from __future__ import annotations

import math

import pytest
import torch

from usv_rl.colreg import (
    ColregConfig,
    ShipDomainConfig,
    give_way_scores,
    in_domain,
    stand_on_scores,
)

NORTH, WEST = math.pi / 2, math.pi
STEPS = 120


def track(start, headings, speeds):
    """Positions [T, 2] of a ship sailing ``headings`` [T] at ``speeds`` [T] from ``start``
    (each row: where it is before that step's move)."""
    moves = torch.stack([torch.cos(headings), torch.sin(headings)], -1) * speeds[:, None]
    return torch.tensor(start, dtype=torch.float64) + torch.cat(
        [torch.zeros(1, 2, dtype=torch.float64), moves[:-1].cumsum(0)]
    )


def own_ship(turn_at=None, turn_deg=0.0, slow_at=None):
    """Own ship from (0, 0) heading north at 1 cell/step; turning ``turn_deg`` (positive to
    port) at step ``turn_at``, or halving its speed at ``slow_at``."""
    heading = torch.full((STEPS,), NORTH, dtype=torch.float64)
    speed = torch.ones(STEPS, dtype=torch.float64)
    if turn_at is not None:
        heading[turn_at:] += math.radians(turn_deg)
    if slow_at is not None:
        speed[slow_at:] = 0.5
    return track((0.0, 0.0), heading, speed), heading, speed


# A crossing from starboard: westbound at 1 cell/step from (60, 60); unmanoeuvred, both ships
# would be at (0, 60) at step 60.
TARGET_HEADING = torch.full((STEPS,), WEST, dtype=torch.float64)
TARGET = track((60.0, 60.0), TARGET_HEADING, torch.ones(STEPS, dtype=torch.float64))


def scores(**own):
    position, heading, speed = own_ship(**own)
    return give_way_scores(
        position, heading, speed, TARGET, TARGET_HEADING, ColregConfig(), crossing=True
    )


def test_an_early_turn_to_starboard_passing_astern_passes_every_score():
    assert scores(turn_at=5, turn_deg=-45.0) == {
        "apparent": True,
        "early": True,
        "starboard": True,
        "astern": True,
    }


def test_a_turn_to_port_fails_starboard_and_astern():
    got = scores(turn_at=5, turn_deg=45.0)
    assert got["apparent"] and got["early"]
    assert not got["starboard"] and not got["astern"]


def test_a_late_turn_is_not_early():
    got = scores(turn_at=40, turn_deg=-45.0)  # 28 cells from the target then
    assert got["apparent"] and got["starboard"] and not got["early"]


def test_a_small_turn_is_not_readily_apparent():
    got = scores(turn_at=5, turn_deg=-20.0)
    assert got == {"apparent": False, "early": False, "starboard": False, "astern": got["astern"]}


def test_an_early_slow_down_is_a_manoeuvre():
    got = scores(slow_at=5)
    assert got["apparent"] and got["early"] and got["starboard"]
    assert got["astern"]  # at half speed the target crosses ahead first


def test_holding_on_regardless_fails_every_give_way_score():
    got = scores()
    assert got == {"apparent": False, "early": False, "starboard": False, "astern": False}


def test_stand_on_keeps_course_and_speed_until_action_is_required():
    cfg = ColregConfig()
    position, heading, speed = own_ship(turn_at=45, turn_deg=-60.0)  # 21 cells apart at 45
    assert stand_on_scores(position, heading, speed, TARGET, cfg) == {"kept": True}
    position, heading, speed = own_ship(turn_at=10, turn_deg=-60.0)  # 71 cells apart at 10
    assert stand_on_scores(position, heading, speed, TARGET, cfg) == {"kept": False}
    position, heading, speed = own_ship(slow_at=10)
    assert stand_on_scores(position, heading, speed, TARGET, cfg) == {"kept": False}


@pytest.mark.parametrize(
    ("ahead", "port", "inside"),
    [
        (15.0, 0.0, True),  # fore semi-axis 16
        (17.0, 0.0, False),
        (-5.0, 0.0, True),  # aft 6
        (-7.0, 0.0, False),
        (0.0, -9.0, True),  # starboard 10
        (0.0, 9.0, False),  # port 6
        (11.3, -7.0, True),  # (11.3/16)^2 + (7/10)^2 = 0.989
        (11.5, -7.2, False),  # 1.035
    ],
)
def test_the_four_quadrant_domain(ahead, port, inside):
    heading = torch.tensor([NORTH], dtype=torch.float64)  # ahead = +y, port = -x
    own = torch.tensor([[10.0, 10.0]], dtype=torch.float64)
    target = own + torch.tensor([[-port, ahead]], dtype=torch.float64)
    assert in_domain(own, heading, target, ShipDomainConfig()).tolist() == [inside]

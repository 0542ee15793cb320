"""Encounters between vessels: COLREG classification (rules 13-15), closest point of approach,
and the 22 Imazu cases placed on a map by back-tracing from one collision point.

Angles follow the rest of usv-rl: the world frame has x east and y north, headings and courses
are counter-clockwise from +x, relative bearings counter-clockwise from the bow (positive: to
port, negative: to starboard). All functions take batched tensors ``[N]`` / ``[N, 2]``.

Classification, from the own ship's point of view (``EncounterConfig`` holds the thresholds):

* ``head_on`` (rule 14): the target is within ``head_on_deg`` of dead ahead and its course
  within ``head_on_deg`` of the reciprocal of ours;
* ``overtaking`` (rule 13, we give way): we come up on the target from more than
  ``abaft_beam_deg`` abaft its beam (our bearing from its bow is beyond 90 + abaft_beam_deg);
* ``overtaken`` (rule 13, we stand on): the target comes up on us from more than
  ``abaft_beam_deg`` abaft our beam;
* ``crossing_give_way`` (rule 15): otherwise, the target on our starboard side;
* ``crossing_stand_on`` (rules 15 and 17): otherwise, the target on our port side.

This is the classification by bearings and courses alone, as the rules define the situations;
whether a situation is an encounter at all (the ships close, TCPA > 0, DCPA small) is the
question :func:`closest_approach` answers, so two ships moving apart still get a class here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import torch

from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged


class Encounter(IntEnum):
    """What a target ship is to the own ship (the tensor codes of :func:`classify`)."""

    head_on = 0
    overtaking = 1
    overtaken = 2
    crossing_give_way = 3
    crossing_stand_on = 4


@dataclass
class EncounterConfig:
    """Thresholds of the COLREG encounter classification."""

    head_on_deg: float = ranged(5.0, ge=0, le=90)  # of dead ahead, and of reciprocal courses
    abaft_beam_deg: float = ranged(22.5, ge=0, le=90)  # rule 13: "more than 22.5 deg abaft"

    def __post_init__(self) -> None:
        check_fields(self, "encounter")


def wrap_rad(angle: torch.Tensor) -> torch.Tensor:
    """``angle`` wrapped into [-pi, pi)."""
    return torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


def relative_bearing_rad(
    position: torch.Tensor, heading_rad: torch.Tensor, other: torch.Tensor
) -> torch.Tensor:
    """Bearing [N] of ``other`` [N, 2] from the bow of a ship at ``position`` [N, 2] heading
    ``heading_rad`` [N]: 0 dead ahead, positive to port."""
    offset = other - position
    return wrap_rad(torch.atan2(offset[:, 1], offset[:, 0]) - heading_rad)


def classify(
    own_position: torch.Tensor,
    own_course_rad: torch.Tensor,
    target_position: torch.Tensor,
    target_course_rad: torch.Tensor,
    cfg: EncounterConfig,
) -> torch.Tensor:
    """The :class:`Encounter` code [N] of each target for each own ship (module docstring)."""
    head_on = math.radians(cfg.head_on_deg)
    abaft = math.pi / 2 + math.radians(cfg.abaft_beam_deg)
    bearing = relative_bearing_rad(own_position, own_course_rad, target_position)
    our_bearing_from_target = relative_bearing_rad(target_position, target_course_rad, own_position)
    reciprocal = wrap_rad(target_course_rad - own_course_rad - math.pi)
    code = torch.where(bearing > 0, Encounter.crossing_stand_on, Encounter.crossing_give_way)
    code = torch.where(bearing.abs() > abaft, Encounter.overtaken, code)
    code = torch.where(our_bearing_from_target.abs() > abaft, Encounter.overtaking, code)
    is_head_on = (bearing.abs() <= head_on) & (reciprocal.abs() <= head_on)
    return torch.where(is_head_on, Encounter.head_on, code)


def closest_approach(
    own_position: torch.Tensor,
    own_velocity: torch.Tensor,
    target_position: torch.Tensor,
    target_velocity: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(DCPA, TCPA) [N] of two ships on straight courses: the distance at the closest point of
    approach and the time to it (negative: it is past; 0 when they move alike). Units are those
    of the positions and velocities (cells and cells per step, metres and m/s, ...)."""
    offset = target_position - own_position
    closing = target_velocity - own_velocity
    speed_sq = (closing * closing).sum(-1)
    moving = speed_sq > 0
    tcpa = torch.where(
        moving, -(offset * closing).sum(-1) / torch.where(moving, speed_sq, 1.0), 0.0
    )
    dcpa = torch.linalg.vector_norm(offset + closing * tcpa[:, None], dim=-1)
    return dcpa, tcpa


# ----------------------------------------------------------------------------------------------
# The Imazu cases
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TargetShip:
    """One target ship of a case: its compass course (deg, clockwise from north, as the Imazu
    figures give them) and its speed as a fraction of the own ship's."""

    compass_course_deg: float
    speed_ratio: float = 1.0


SLOW = 0.5  # the overtaken ships' speed ratio

# docs/imazu.md states this encoding, case by case, and why it reads cases 8 and 22 as it does.
# The own ship steers compass 000 (north) in every case.
IMAZU_CASES: dict[int, tuple[TargetShip, ...]] = {
    1: (TargetShip(180),),
    2: (TargetShip(270),),
    3: (TargetShip(0, SLOW),),
    4: (TargetShip(45),),
    5: (TargetShip(180), TargetShip(270)),
    6: (TargetShip(350), TargetShip(315)),
    7: (TargetShip(0, SLOW), TargetShip(315)),
    8: (TargetShip(180), TargetShip(90)),
    9: (TargetShip(330), TargetShip(270)),
    10: (TargetShip(270), TargetShip(15)),
    11: (TargetShip(90), TargetShip(330)),
    12: (TargetShip(180), TargetShip(315), TargetShip(350)),
    13: (TargetShip(180), TargetShip(10), TargetShip(45)),
    14: (TargetShip(350), TargetShip(315), TargetShip(270)),
    15: (TargetShip(0, SLOW), TargetShip(315), TargetShip(270)),
    16: (TargetShip(45), TargetShip(90), TargetShip(270)),
    17: (TargetShip(0, SLOW), TargetShip(10), TargetShip(315)),
    18: (TargetShip(225), TargetShip(345), TargetShip(330)),
    19: (TargetShip(15), TargetShip(345), TargetShip(225)),
    20: (TargetShip(0, SLOW), TargetShip(345), TargetShip(270)),
    21: (TargetShip(345), TargetShip(15), TargetShip(270)),
    22: (TargetShip(0, SLOW), TargetShip(45), TargetShip(270)),
}


@dataclass
class PlacementConfig:
    """How a case is scaled onto a map (cells): where the ships would all meet, and how far
    the own ship starts from there."""

    collision_point_cells: list[float] = ranged(factory=lambda: [160.0, 160.0], ge=0)
    own_distance_cells: float = ranged(120.0, gt=0)  # 600 m on the paper's 5 m cells

    def __post_init__(self) -> None:
        check_fields(self, "placement")
        if len(self.collision_point_cells) != 2:
            raise UsvConfigError(
                f"placement.collision_point_cells: {list(self.collision_point_cells)} must be"
                " [x, y]"
            )


def compass_to_world_rad(compass_deg: float) -> float:
    """A compass course (clockwise from north) as a world heading (counter-clockwise from east)."""
    return math.radians(90.0 - compass_deg)


def place_case(case: int, cfg: PlacementConfig) -> dict[str, torch.Tensor]:
    """Start positions [S, 2] (cells), world courses [S] (rad) and speed ratios [S] of the own
    ship (row 0) and the target ships of Imazu case ``case``, back-traced from
    ``cfg.collision_point_cells``: unmanoeuvred, every ship reaches that point when the own
    ship has sailed ``own_distance_cells``."""
    if case not in IMAZU_CASES:
        raise UsvConfigError(f"scenario.case: {case!r} is not an Imazu case (1 to 22)")
    ships = (TargetShip(0.0), *IMAZU_CASES[case])
    courses = torch.tensor(
        [compass_to_world_rad(s.compass_course_deg) for s in ships], dtype=torch.float64
    )
    ratios = torch.tensor([s.speed_ratio for s in ships], dtype=torch.float64)
    point = torch.tensor(cfg.collision_point_cells, dtype=torch.float64)
    travel = cfg.own_distance_cells * ratios  # each ship's distance to the point
    heading = torch.stack([torch.cos(courses), torch.sin(courses)], dim=-1)
    return {
        "start_cells": point - travel[:, None] * heading,
        "course_rad": courses,
        "speed_ratio": ratios,
    }

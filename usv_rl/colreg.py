"""Scores of one own-ship track against one target-ship track: separation, ship-domain time and
the COLREG behaviour of rules 14-17. Formulas: docs/colreg.md.

Tracks are ``[T, 2]`` positions (cells) with ``[T]`` headings (radians, counter-clockwise from
+x) and speeds (cells per step), one row per step; the target's course is its heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from usv_rl.encounters import wrap_rad
from usv_rl.fields import check_fields, ranged


@dataclass
class ShipDomainConfig:
    """The four-quadrant ellipse about the own ship (semi-axes in cells)."""

    fore_cells: float = ranged(16.0, gt=0)
    aft_cells: float = ranged(6.0, gt=0)
    starboard_cells: float = ranged(10.0, gt=0)
    port_cells: float = ranged(6.0, gt=0)

    def __post_init__(self) -> None:
        check_fields(self, "colreg.domain")


@dataclass
class ColregConfig:
    """Thresholds of the behaviour scores (docs/colreg.md)."""

    # the scored track begins when a ship first comes this close (500 m on 5 m cells): the
    # first encounter, at which DCPA and TCPA are taken
    encounter_range_cells: float = ranged(100.0, gt=0)
    manoeuvre_deg: float = ranged(30.0, gt=0, le=180)  # a readily apparent course change ...
    speed_reduction: float = ranged(0.5, gt=0, le=1)  # ... or a speed cut by this fraction
    early_range_cells: float = ranged(60.0, gt=0)  # the give-way manoeuvre starts beyond this
    action_range_cells: float = ranged(30.0, gt=0)  # the stand-on ship holds on until this
    keep_deg: float = ranged(5.0, ge=0)  # "keep her course": within this of the first course
    keep_speed: float = ranged(0.1, ge=0, le=1)  # "and speed": within this fraction

    def __post_init__(self) -> None:
        check_fields(self, "colreg")


def in_domain(
    own: torch.Tensor, own_heading: torch.Tensor, target: torch.Tensor, cfg: ShipDomainConfig
) -> torch.Tensor:
    """True [T] where ``target`` [T, 2] is inside the own ship's domain: with (x, y) the target
    in the own ship's frame (x ahead, y to port), ``(x / a)^2 + (y / b)^2 <= 1``, ``a`` the fore
    or aft and ``b`` the port or starboard semi-axis of the quadrant it is in."""
    offset = target - own
    cos, sin = torch.cos(own_heading), torch.sin(own_heading)
    ahead = offset[:, 0] * cos + offset[:, 1] * sin
    port = -offset[:, 0] * sin + offset[:, 1] * cos
    a = torch.where(ahead >= 0, cfg.fore_cells, cfg.aft_cells)
    b = torch.where(port >= 0, cfg.port_cells, cfg.starboard_cells)
    return (ahead / a) ** 2 + (port / b) ** 2 <= 1.0


def separation(own: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Distance [T] between the two ships at each step."""
    return torch.linalg.vector_norm(target - own, dim=-1)


def first_manoeuvre(
    heading: torch.Tensor, speed: torch.Tensor, cfg: ColregConfig
) -> tuple[int | None, float]:
    """The first step at which the ship has turned ``manoeuvre_deg`` or more from its first
    heading, or slowed to ``1 - speed_reduction`` of its first speed or less, and its heading
    change then (radians, positive to port); (None, 0) if it never does."""
    turned = wrap_rad(heading - heading[0])
    apparent = (turned.abs() >= math.radians(cfg.manoeuvre_deg)) | (
        speed <= (1.0 - cfg.speed_reduction) * speed[0]
    )
    if not bool(apparent.any()):
        return None, 0.0
    step = int(apparent.nonzero()[0, 0])
    return step, float(turned[step])


def give_way_scores(
    own: torch.Tensor,
    heading: torch.Tensor,
    speed: torch.Tensor,
    target: torch.Tensor,
    target_heading: torch.Tensor,
    cfg: ColregConfig,
    crossing: bool,
) -> dict[str, bool]:
    """Rules 14-16 for the give-way ship: ``apparent`` (a manoeuvre at all), ``early`` (it
    began beyond ``early_range_cells``), ``starboard`` (its heading change then was to
    starboard, or a pure slow-down), and for a crossing ``astern`` (at the closest approach the
    own ship was behind the target: abaft its beam, not beside or on it)."""
    step, turned = first_manoeuvre(heading, speed, cfg)
    distance = separation(own, target)
    scores = {
        "apparent": step is not None,
        "early": step is not None and float(distance[step]) > cfg.early_range_cells,
        "starboard": step is not None and turned <= 0.0,
    }
    if crossing:  # behind the target at the closest approach: (own - target) . its heading < 0
        cpa = int(distance.argmin())
        behind = (own[cpa] - target[cpa]) @ torch.stack(
            [torch.cos(target_heading[cpa]), torch.sin(target_heading[cpa])]
        )
        scores["astern"] = bool(behind < -1e-6)  # a collision (0 apart) is not passing astern
    return scores


def stand_on_scores(
    own: torch.Tensor,
    heading: torch.Tensor,
    speed: torch.Tensor,
    target: torch.Tensor,
    cfg: ColregConfig,
) -> dict[str, bool]:
    """Rule 17 for the stand-on ship: ``kept`` (course within ``keep_deg`` and speed within
    ``keep_speed`` of the first ones at every step before the ships first came within
    ``action_range_cells``, when action was required)."""
    close = separation(own, target) <= cfg.action_range_cells
    until = int(close.nonzero()[0, 0]) if bool(close.any()) else len(close)
    before = torch.arange(len(close)) < until
    course_kept = wrap_rad(heading - heading[0]).abs() <= math.radians(cfg.keep_deg)
    speed_kept = (speed - speed[0]).abs() <= cfg.keep_speed * speed[0]
    return {"kept": bool((course_kept & speed_kept)[before].all())}

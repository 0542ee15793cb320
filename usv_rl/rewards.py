"""The reward of section 3.2.2 as separate, weighted terms.

Each term is returned on its own so that logs can show what drove learning:

- ``goal``: ``goal`` when the boat reaches the goal this step (paper: +100).
- ``collision``: ``collision`` when the move hit an obstacle or the border (paper: -2; the
  default -5 costs more than a turn start, so cutting a corner never pays over one more turn).
- ``distance``: ``sign`` mode (paper): ``+distance`` if the distance to the goal shrank,
  ``-distance`` if it grew; ``potential`` mode: ``distance * (d_before - d_after) / step_cells``,
  a potential-based shaping whose sum over an episode telescopes, so it cannot be farmed. The
  distance is ``distance_measure``: the straight line to the goal (default), or the shortest
  route round the obstacles (``shortest_route``, :mod:`usv_rl.routes`), whose steepest descent
  from every point is the way the shortest path goes.
- ``yaw``: ``yaw * (cos(alpha) - yaw_offset)``, alpha the yaw angle after the step to
  ``yaw_reference``: the goal (the paper), or the first node of the shortest route to it
  (``route``: the goal where it is in sight, else the corner the shortest route rounds first), so
  that the term points the way the shortest path goes instead of into the obstacle in between.
- ``steering``: ``steering * (cos(dpsi) - steering_offset)``, dpsi the heading change this step.
- ``step``: a constant ``step`` every step (a cost when negative).
- ``turn``: ``turn`` on every turning step, one whose |dpsi| reaches ``env.turn_threshold_deg``
  (the steps the turn count is made of); a cost when negative. Not in the paper (weight 0 there):
  steering below the threshold stays free, so a boat can still bend its path in gentle arcs.
- ``turn_start``: ``turn_start`` on every step that starts a new turn (a turning step whose
  direction differs from the previous step's turn), i.e. once per counted turn. The previous
  step's turn direction is the raw key ``turn_direction``; the observation component of that
  name makes this term Markov for the agent.
- ``clearance``: ``clearance * max(0, 1 - d / clearance_margin_cells)``, d the distance in
  cells from the boat's position after the step to the nearest rectangle or the map's border
  (target ships are not counted): 0 from the margin out, the whole weight touching; a cost when
  negative (default 0: off). Not in the paper: it asks for a margin where a touch is an
  accident, not a detour.
- ``shield``: ``shield`` on every step where the safety shield (``env.shield_steps``,
  :mod:`usv_rl.shield`) sailed another steering than the policy's; a cost when negative (default
  0: off; nothing without the shield). Not in the paper: the learners store the policy's own
  command, so the cost tells them which commands the shield had to correct (shielding with
  punishment, Alshiekh et al. 2018).

With the paper's offsets of 0 the steering term is never below cos(30 deg) ~ 0.87, so a boat
that circles earns about +0.9 a step; offsets of 1 make both angle terms penalties only.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import torch

from usv_rl.fields import check_fields, ranged

ADDED_AFTER = ("clearance", "shield")  # terms reward_sum adds after the stacked sum of the rest
REWARD_TERMS: tuple[str, ...] = (
    "goal",
    "collision",
    "distance",
    "yaw",
    "steering",
    "step",
    "turn",
    "turn_start",
    "clearance",
    "shield",
)


class DistanceMeasure(StrEnum):
    """What the distance term measures the distance to the goal by."""

    straight_line = "straight_line"  # the paper: |goal - position|
    shortest_route = "shortest_route"  # the shortest obstacle-free route (usv_rl.routes)


class YawReference(StrEnum):
    """What the yaw term measures the yaw angle to."""

    goal = "goal"  # the paper: the bearing of the goal
    route = "route"  # the bearing of the shortest route's first node (usv_rl.routes)


class DistanceMode(StrEnum):
    """How the distance term rewards progress."""

    sign = "sign"  # the paper: +-distance as the distance to the goal shrinks or grows
    potential = "potential"  # distance * (d_before - d_after) / step_cells; telescopes


@dataclass
class RewardConfig:
    """Weights of the reward terms (``conf/reward/*.yaml``); the defaults are ``reward=shaped``."""

    name: str = "shaped"
    goal: float = ranged(100.0)
    collision: float = ranged(-5.0)  # paper: -2; above a turn start, so no corner pays
    distance: float = ranged(1.0)
    distance_mode: DistanceMode = DistanceMode.potential
    distance_measure: DistanceMeasure = DistanceMeasure.straight_line
    yaw: float = ranged(0.5)
    yaw_offset: float = ranged(1.0)
    yaw_reference: YawReference = YawReference.goal
    steering: float = ranged(2.0)
    steering_offset: float = ranged(1.0)
    clearance: float = ranged(0.0)  # weight of the margin term; 0: off
    clearance_margin_cells: float = ranged(5.0, gt=0)  # the margin: one kinematic step (25 m)
    step: float = ranged(-0.05)
    turn: float = ranged(0.0)
    turn_start: float = ranged(-3.0)
    shield: float = ranged(0.0)  # on each step the safety shield corrected; 0: off

    def __post_init__(self) -> None:
        check_fields(self, "reward")


def reward_terms(
    cfg: RewardConfig,
    *,
    reached: torch.Tensor,
    collided: torch.Tensor,
    distance_before: torch.Tensor,
    distance_after: torch.Tensor,
    yaw_angle: torch.Tensor,
    heading_change: torch.Tensor,
    turning: torch.Tensor,
    new_turn: torch.Tensor,
    step_cells: float,
    obstacle_distance_cells: torch.Tensor | None = None,
    shield_override: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Each weighted reward term, shape [N]; the reward is their sum. ``yaw_angle`` is alpha,
    the yaw angle to the ``yaw_reference``; ``obstacle_distance_cells`` the distance to the nearest
    obstacle or border after the step (needed only when ``cfg.clearance`` is set);
    ``shield_override`` where the safety shield changed the steering (None: no shield)."""
    dtype = distance_after.dtype
    if cfg.distance_mode == DistanceMode.sign:
        distance = cfg.distance * torch.sign(distance_before - distance_after)
    else:
        distance = cfg.distance * (distance_before - distance_after) / step_cells
    if cfg.clearance == 0:
        clearance = torch.zeros_like(distance_after)
    elif obstacle_distance_cells is None:
        raise ValueError("reward_terms: reward.clearance is set but no obstacle_distance_cells")
    else:
        intrusion = (1 - obstacle_distance_cells / cfg.clearance_margin_cells).clamp_min(0)
        clearance = cfg.clearance * intrusion.to(dtype)
    return {
        "goal": cfg.goal * reached.to(dtype),
        "collision": cfg.collision * collided.to(dtype),
        "distance": distance,
        "yaw": cfg.yaw * (torch.cos(yaw_angle) - cfg.yaw_offset),
        "steering": cfg.steering * (torch.cos(heading_change) - cfg.steering_offset),
        "step": torch.full_like(distance_after, cfg.step),
        "turn": cfg.turn * turning.to(dtype),
        "turn_start": cfg.turn_start * new_turn.to(dtype),
        "clearance": clearance,
        "shield": (
            torch.zeros_like(distance_after)
            if shield_override is None
            else cfg.shield * shield_override.to(dtype)
        ),
    }


def reward_sum(terms: dict[str, torch.Tensor]) -> torch.Tensor:
    """The reward [N]: the sum of the terms. The terms before ``clearance`` are stacked and summed
    as before it existed and ``clearance`` and ``shield`` are added after, so that their default
    weight 0 leaves every earlier run bitwise unchanged (a stacked sum's rounding depends on the
    rows it holds: a zero row among them changed the results of runs)."""
    earlier = [terms[term] for term in REWARD_TERMS if term not in ADDED_AFTER]
    total = torch.stack(earlier, dim=0).sum(0)
    for term in ADDED_AFTER:
        total = total + terms[term]
    return total

"""Velocity-obstacle collision avoidance on top of a path follower: the classical baseline
against which learners are scored in traffic.

Each step, the follower says which heading it wants; the avoider tries ``candidates`` headings
the boat can take in one step (its turn authority either side of its heading), each at every
speed command of ``speeds`` (full speed only when the env has no speed control), and keeps the
cheapest. A heading is in a target ship's velocity obstacle when, both
holding their velocities, the ships would come within ``ship radius + safety_cells`` inside
``horizon_steps``. The cost of a heading is its angle off the wanted one, plus ``port_penalty``
per radian of that angle to port (rules 14-15 ask the give-way ship to turn to starboard), plus
``slow_penalty`` per fraction of full speed given up (slowing lets a ship alongside draw ahead,
so that the boat can pass astern of it instead of shadowing it), plus
``unsafe_cost`` for every velocity obstacle it is in, scaled by how deep and how soon, plus
``unsafe_cost`` where the range beam nearest the heading reads less than
``clearance_cells`` (the rectangles and the map edge: a velocity obstacle alone would push the
boat along beside a ship, into whatever lies there). All boats and ships are handled with
tensor ops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from usv_rl.dynamics import speed_fraction
from usv_rl.fields import check_fields, ranged
from usv_rl.traffic import Ships

SHIP_KEYS = ("ship_position", "ship_course", "ship_speed", "ship_mask")  # Ships' fields, in order


@dataclass
class AvoidanceConfig:
    """Velocity-obstacle settings (``planner.avoidance``)."""

    enabled: bool = False  # false: the follower alone, blind to traffic
    candidates: int = ranged(15, ge=3)  # headings tried, spread over the turn authority
    horizon_steps: float = ranged(15.0, gt=0)  # how far ahead a velocity obstacle reaches
    safety_cells: float = ranged(6.0, ge=0)  # kept clear beyond the target ship's radius
    port_penalty: float = ranged(1.0, ge=0)  # extra cost per radian to port of the wanted one
    clearance_cells: float = ranged(10.0, ge=0)  # a heading whose beam reads less is unsafe
    speeds: list[float] = ranged(factory=lambda: [1.0, 0.0, -1.0], ge=-1, le=1)  # commands
    slow_penalty: float = ranged(0.5, ge=0)  # cost per fraction of full speed given up
    unsafe_cost: float = ranged(100.0, gt=0)

    def __post_init__(self) -> None:
        check_fields(self, "planner.avoidance")


class VelocityObstacleAvoider(TensorDictModuleBase):
    """Policy: ``follower``'s action, turned out of the target ships' velocity obstacles.

    Args:
        follower: a policy writing a continuous ``action`` (steer, speed) in [-1, 1].
        config: the avoidance settings.
        max_turn_deg: the env's steering authority per step.
        speed_cells: the own ship's full speed (cells per step).
        ship_radius_cells: the target ships' disc radius.
        min_speed_fraction: the fraction of full speed at speed command -1, or None when the env
            has no speed control (every candidate at full speed).
    """

    def __init__(
        self,
        follower: TensorDictModuleBase,
        config: AvoidanceConfig,
        max_turn_deg: float,
        speed_cells: float,
        ship_radius_cells: float,
        min_speed_fraction: float | None = None,
    ) -> None:
        super().__init__()
        self.follower = follower
        self.config = config
        self.in_keys = ["position", "heading", "ranges", *SHIP_KEYS]
        self.out_keys = ["action"]
        self.max_turn_rad = math.radians(max_turn_deg)
        self.speed_cells = float(speed_cells)
        self.reach_cells = float(ship_radius_cells + config.safety_cells)
        self.min_speed_fraction = min_speed_fraction
        commands = torch.tensor(list(config.speeds) if min_speed_fraction is not None else [1.0])
        steers = torch.linspace(-1.0, 1.0, config.candidates)
        # every (steer, speed) pair, row-major: [H * V]
        self.register_buffer("steers", steers.repeat_interleave(len(commands)))
        self.register_buffer("commands", commands.repeat(len(steers)))

    def _fractions(self, commands: torch.Tensor) -> torch.Tensor:
        """The fractions of full speed that speed commands give (all full without speed control)."""
        if self.min_speed_fraction is None:
            return torch.ones_like(commands)
        return speed_fraction(commands, self.min_speed_fraction)

    def _intrusions(
        self, tensordict: TensorDictBase, headings: torch.Tensor, fractions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """For headings [N, C] at fractions [N, C] of full speed: how deep and soon they go
        into the velocity obstacles, summed over ships [N, C], and whether they are in any."""
        cfg = self.config
        speed_cells = self.speed_cells * fractions[..., None]
        velocity = speed_cells * torch.stack([headings.cos(), headings.sin()], -1)
        ships = Ships(*(tensordict[key] for key in SHIP_KEYS))
        ship_velocity = ships.velocity()
        offset = tensordict["ship_position"] - tensordict["position"][:, None, :]  # [N, S, 2]
        closing = velocity[:, :, None, :] - ship_velocity[:, None, :, :]  # [N, C, S, 2]
        speed_sq = (closing * closing).sum(-1)
        t = (offset[:, None] * closing).sum(-1) / speed_sq.clamp_min(1e-9)
        t = t.clamp(0.0, cfg.horizon_steps)  # when the ships are closest within the horizon
        miss = torch.linalg.vector_norm(offset[:, None] - closing * t[..., None], dim=-1)
        mask = ships.mask[:, None, :]
        depth = ((self.reach_cells - miss) / self.reach_cells).clamp_min(0.0)
        soon = 1.0 - t / (cfg.horizon_steps + 1.0)
        return (depth * soon * mask).sum(-1), ((miss < self.reach_cells) & mask).any(-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Write the avoiding action for every boat into ``tensordict``."""
        tensordict = self.follower(tensordict)
        action = tensordict["action"]
        wanted, wanted_speed = action[..., 0], action[..., 1]
        n = wanted.shape[0]
        # candidate 0 is the follower's own command: it wins (argmin takes the first) when free
        steers = torch.cat([wanted[:, None], self.steers.to(wanted).expand(n, -1)], dim=1)
        commands = torch.cat([wanted_speed[:, None], self.commands.to(wanted).expand(n, -1)], 1)
        fractions = self._fractions(commands)  # candidate 0 too: a follower may slow for a bend
        heading = tensordict["heading"].reshape(-1)
        headings = heading[:, None] + steers * self.max_turn_rad
        depth, inside = self._intrusions(tensordict, headings, fractions)
        off = (steers - wanted[:, None]) * self.max_turn_rad  # positive: to port
        cost = off.abs() + self.config.port_penalty * off.clamp_min(0.0)
        cost = cost + self.config.slow_penalty * (1.0 - fractions)
        cost = cost + self.config.unsafe_cost * (inside.to(cost.dtype) + depth)
        ranges = tensordict["ranges"]
        n_rays = ranges.shape[-1]
        beam = torch.round(steers * self.max_turn_rad / (2 * math.pi / n_rays)).long() % n_rays
        blocked = torch.gather(ranges, 1, beam) < self.config.clearance_cells
        cost = cost + self.config.unsafe_cost * blocked.to(cost.dtype)
        best = cost.argmin(dim=-1, keepdim=True)
        steer = torch.gather(steers, 1, best).squeeze(1)
        speed = torch.gather(commands, 1, best).squeeze(1)
        tensordict.set("action", torch.stack([steer, speed], dim=-1))
        return tensordict

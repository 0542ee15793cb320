"""Line-of-sight waypoint follower: sails planned paths in the env, one path per boat.

LOS guidance (Fossen, *Handbook of Marine Craft Hydrodynamics*, ch. 12): project the boat on its
current path segment, go ``lookahead_cells`` further along the path from that projection, and
steer toward that point. The look-ahead point continues onto the next segments when it passes the
current segment's end, so the boat starts each turn about one look-ahead before the waypoint; on a
grid path that bends in open water just before running along a wall, clamping the point at the
segment end instead makes the boat overshoot the bend into the wall. The boat moves on to the next
segment when it is within ``acceptance_cells`` of the segment's end or has passed it (projection
beyond the end). All boats are handled with tensor ops; the only Python loop walks over waypoints
when several short segments are passed in one step.

Plain LOS under a steady cross current or wind ends a straight leg with a steady offset (the boat
points at the look-ahead point and drifts; the offset is where the two balance). ``guidance=ilos``
adds integral line-of-sight guidance (Borhaug, Pavlov & Pettersen, IEEE CDC 2008): an integral of
the cross-track error shifts the aim sideways until the offset is gone, i.e. the boat crabs into
the drift. The integral is kept as a world-frame vector (the drift is a world-frame quantity), of
which each segment uses the part along its own normal; per env step k, with cross-track error
y_k (cells, left of the segment positive), look-ahead Delta and gain kappa::

    I_k = I_{k-1} + y_k n Delta^2 / (Delta^2 + (y_k + kappa I_{k-1}.n)^2)   (anti-windup)
    aim = look-ahead point - kappa (I_k.n) n

The integral is held while the boat turns (the look-ahead point past the segment's end, or the
last steer command above ``hold_above_steer`` of the authority): a corner's cross-track error
and its overshoot are the turn, not drift, and integrating them made the boat swing wide into
the next obstacle.

The speed command is full ahead unless ``slow_from_deg`` is set: then it falls to the slowest as
the aim point swings off the bow, for a tighter turn where the env takes speed commands
(``env.speed_control``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from usv_rl.dynamics import wrap_angle
from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged


class Guidance(StrEnum):
    """How the follower turns the look-ahead point into a heading."""

    los = "los"  # steer at the look-ahead point
    ilos = "ilos"  # ... shifted sideways by the cross-track integral (corrects steady drift)


@dataclass
class FollowerConfig:
    """LOS guidance settings (``planner.follower``)."""

    # 1.6 kinematic steps: shorter look-aheads zig-zag and make the 3-DOF boat overshoot sharp
    # bends; longer ones cut corners (chosen with planner.margin_cells=3 on 40 random maps of
    # seed 1, never the held-out seed, in the kinematic, calm and disturbed 3-DOF worlds).
    lookahead_cells: float = ranged(8.0, gt=0)
    acceptance_cells: float = ranged(2.0, ge=0)
    guidance: Guidance = Guidance.ilos
    integral_gain: float = ranged(0.25, ge=0, lt=2)  # kappa, per env step (ilos only)
    # The integral is held after a steer command above this fraction of the authority (a turn).
    hold_above_steer: float = ranged(0.5, ge=0, le=1)
    # Speed: full ahead while the aim point lies within slow_from_deg of the bow, the slowest
    # command (speed -1) from slowest_at_deg on, linear between, so that the boat turns on a
    # tighter circle; None: full ahead throughout (the env's speed_control must be on to matter)
    slow_from_deg: float | None = ranged(None, ge=0, le=180)
    slowest_at_deg: float = ranged(90.0, gt=0, le=180)

    def __post_init__(self) -> None:
        check_fields(self, "planner.follower")
        if self.slow_from_deg is not None and not self.slow_from_deg < self.slowest_at_deg:
            raise UsvConfigError(
                f"planner.follower.slow_from_deg: {self.slow_from_deg} must be <"
                f" slowest_at_deg={self.slowest_at_deg}"
            )


def max_turn_deg(env_cfg: Any) -> float:
    """The steering authority per step (degrees) of the env's motion model."""
    model = env_cfg.fossen if env_cfg.dynamics == "fossen3dof" else env_cfg.kinematic
    return float(model.max_turn_deg)


def min_speed_fraction(env_cfg: Any) -> float | None:
    """The fraction of full speed at speed command -1 of the env's motion model, or None
    when the env ignores speed commands (``env.speed_control: false``)."""
    if not env_cfg.speed_control:
        return None
    model = env_cfg.fossen if env_cfg.dynamics == "fossen3dof" else env_cfg.kinematic
    return float(model.min_speed_fraction)


def pad_paths(paths: Sequence[np.ndarray]) -> tuple[torch.Tensor, torch.Tensor]:
    """Waypoints [N, K, 2] float32 (each path padded with its last point) and lengths [N]."""
    if not paths:
        raise UsvConfigError("follower.paths: need at least one path")
    arrays = [np.asarray(p, dtype=np.float32).reshape(-1, 2) for p in paths]
    for i, array in enumerate(arrays):
        if len(array) == 0:
            raise UsvConfigError(f"follower.paths[{i}]: empty path")
    k = max(len(a) for a in arrays)
    padded = np.stack([np.concatenate([a, np.repeat(a[-1:], k - len(a), axis=0)]) for a in arrays])
    lengths = torch.tensor([len(a) for a in arrays], dtype=torch.int64)
    return torch.from_numpy(padded), lengths


class LOSFollower(TensorDictModuleBase):
    """Policy writing ``action`` = (steer, speed) from ``position`` and ``heading``.

    Args:
        paths: one waypoint path [K_i, 2] (cells, start .. goal) per boat.
        config: guidance settings.
        max_turn_deg: the env's steering authority per step (:func:`max_turn_deg`).
        discrete_steer: for a discrete action space, its steering fractions; the action is then
            the index of the one nearest the wanted steer.
    """

    def __init__(
        self,
        paths: Sequence[np.ndarray],
        config: FollowerConfig,
        max_turn_deg: float,
        discrete_steer: Sequence[float] | None = None,
    ) -> None:
        super().__init__()
        self.config = config
        waypoints, lengths = pad_paths(paths)
        self.in_keys = ["position", "heading"]
        self.out_keys = ["action"]
        self.register_buffer("waypoints", waypoints)  # [N, K, 2]
        self.register_buffer("last_segment", (lengths - 2).clamp(min=0))  # [N]
        self.register_buffer("segment", torch.zeros_like(lengths))  # [N] current segment
        steps = (waypoints[:, 1:] - waypoints[:, :-1]).norm(dim=-1)
        arc = torch.cat([torch.zeros(len(waypoints), 1), steps.cumsum(dim=1)], dim=1)
        self.register_buffer("arc_length", arc)  # [N, K] path length up to each waypoint
        steer_set = None if discrete_steer is None else torch.tensor(discrete_steer)
        self.register_buffer("discrete_steer", steer_set)
        self.register_buffer("integral", torch.zeros(len(waypoints), 2))  # [N, 2] cells (ilos)
        self.register_buffer("last_steer", torch.zeros(len(waypoints)))  # [N] the last command
        self.max_turn_rad = math.radians(max_turn_deg)

    @property
    def n_boats(self) -> int:
        """Number of paths (boats)."""
        return self.waypoints.shape[0]

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Send the boats in ``mask`` (all when None) back to their first segment."""
        if mask is None:
            self.segment.zero_()
            self.integral.zero_()
            self.last_steer.zero_()
        else:
            mask = mask.reshape(-1).to(self.segment.device)
            self.segment.masked_fill_(mask, 0)
            self.integral.masked_fill_(mask[:, None], 0.0)
            self.last_steer.masked_fill_(mask, 0.0)

    def _segment_ends(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Start and end points [N, 2] of every boat's current segment."""
        rows = torch.arange(self.n_boats, device=self.segment.device)
        end = (self.segment + 1).clamp(max=self.waypoints.shape[1] - 1)
        return self.waypoints[rows, self.segment], self.waypoints[rows, end]

    @staticmethod
    def _project(
        position: torch.Tensor, a: torch.Tensor, b: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Segment length [N] and the position's projection as a fraction of it [N] (1: a point)."""
        delta = b - a
        length = delta.norm(dim=-1)
        safe = length.clamp(min=1e-9)
        along = ((position - a) * delta).sum(-1) / safe
        fraction = torch.where(length > 0, along / safe, torch.ones_like(along))
        return length, fraction

    def _advance(self, position: torch.Tensor) -> None:
        """Move boats past every segment whose end they are near or beyond."""
        for _ in range(self.waypoints.shape[1]):
            a, b = self._segment_ends()
            _, fraction = self._project(position, a, b)
            near = (b - position).norm(dim=-1) <= self.config.acceptance_cells
            move = (near | (fraction >= 1.0)) & (self.segment < self.last_segment)
            if not bool(move.any()):
                return
            self.segment += move.long()

    def lookahead_point(self, position: torch.Tensor) -> torch.Tensor:
        """LOS target [N, 2]: ``lookahead_cells`` along the path from the boat's projection."""
        a, b = self._segment_ends()
        length, fraction = self._project(position, a, b)
        rows = torch.arange(self.n_boats, device=position.device)
        arc = self.arc_length
        wanted = arc[rows, self.segment] + fraction.clamp(0.0, 1.0) * length
        wanted = torch.minimum(wanted + self.config.lookahead_cells, arc[:, -1])
        last = arc.shape[1] - 1
        end = torch.searchsorted(arc, wanted[:, None], right=True).squeeze(1).clamp(1, max(last, 1))
        start = end - 1
        end = end.clamp(max=last)
        span = (arc[rows, end] - arc[rows, start]).clamp(min=1e-9)
        weight = ((wanted - arc[rows, start]) / span).clamp(0.0, 1.0)[:, None]
        p0, p1 = self.waypoints[rows, start], self.waypoints[rows, end]
        return p0 + (p1 - p0) * weight

    def _aim_and_integrate(self, position: torch.Tensor) -> torch.Tensor:
        """The point [N, 2] to steer at: the look-ahead point, shifted by the ILOS integral,
        which this advances by one env step (call once per step)."""
        target = self.lookahead_point(position)
        if self.config.guidance == Guidance.los:
            return target
        a, b = self._segment_ends()
        delta = b - a
        normal = torch.stack([-delta[:, 1], delta[:, 0]], dim=-1)
        normal = normal / delta.norm(dim=-1, keepdim=True).clamp(min=1e-9)  # left unit normal
        cross_track = ((position - a) * normal).sum(-1)  # [N] cells, left positive
        kappa, lookahead = self.config.integral_gain, self.config.lookahead_cells
        shift = cross_track + kappa * (self.integral * normal).sum(-1)
        weight = lookahead**2 / (lookahead**2 + shift**2)
        # Held while turning (look-ahead point past this segment's end, or the last steer above
        # hold_above_steer): a corner's cross-track error and its overshoot are the turn, not
        # drift.
        straight = (target - a).norm(dim=-1) < delta.norm(dim=-1)
        straight &= self.last_steer.abs() <= self.config.hold_above_steer
        self.integral += (weight * cross_track * straight)[:, None] * normal
        return target - kappa * (self.integral * normal).sum(-1, keepdim=True) * normal

    def speed(self, error_rad: torch.Tensor) -> torch.Tensor:
        """The speed command [N] in [-1, 1] for the aim point ``error_rad`` off the bow: 1 up to
        ``slow_from_deg``, -1 from ``slowest_at_deg``, linear between (1 throughout when off)."""
        if self.config.slow_from_deg is None:
            return torch.ones_like(error_rad)
        low = math.radians(self.config.slow_from_deg)
        high = math.radians(self.config.slowest_at_deg)
        slowing = ((error_rad.abs() - low) / (high - low)).clamp(0.0, 1.0)
        return 1.0 - 2.0 * slowing

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Write the LOS action for every boat into ``tensordict``."""
        position = tensordict["position"].to(self.waypoints)
        heading = tensordict["heading"].to(self.waypoints).reshape(-1)
        if "is_init" in tensordict.keys():  # noqa: SIM118
            self.reset(tensordict["is_init"])
        self._advance(position)
        to_target = self._aim_and_integrate(position) - position
        bearing = torch.atan2(to_target[:, 1], to_target[:, 0])
        error = wrap_angle(bearing - heading)
        steer = (error / self.max_turn_rad).clamp(-1.0, 1.0)
        if self.discrete_steer is None:
            action = torch.stack([steer, self.speed(error)], dim=-1)
            self.last_steer = steer
        else:
            action = (steer[:, None] - self.discrete_steer[None, :]).abs().argmin(dim=-1)
            self.last_steer = self.discrete_steer[action]  # the command the boat executes
        tensordict.set("action", action.to(tensordict.device or action.device))
        return tensordict

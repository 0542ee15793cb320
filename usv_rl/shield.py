"""A safety shield for the paper's step model: before a step, the steering command closest to the
policy's own among those that keep the boat off the rectangles and the border the longest.

Not in the paper. Each candidate command (the policy's own, and ``candidates``) is judged by a
lookahead: its move, then ``horizon_steps - 1`` more moves holding one of three commands (hard
port, straight on, hard starboard). Its safe depth is the number of collision-free moves of its
best continuation, ``horizon_steps`` when that continuation reaches the goal first; a move that
collides has depth 0. The policy's command is kept where no candidate is safer; else the safest
candidate closest to it is sailed. Twelve steps of a 30-degree hard turn close a circle, so with
``horizon_steps=12`` a boat that can keep turning one way without a touch can always loiter.

Target ships are not looked at: the shield knows the rectangles and the border only. It never
changes the speed command: with ``env.speed_control`` every move of the lookahead is as long as
the step's own. A lookahead of a few steps is not a guarantee: a boat can still sail into a
pocket that no candidate gets out of within the horizon, and there it touches or stalls.
"""

from __future__ import annotations

import math

import torch

from usv_rl.dynamics import wrap_angle
from usv_rl.geometry import segment_hits_sides, segment_point_distance

HOLD_COMMANDS = (-1.0, 0.0, 1.0)  # the continuations: hard one way, straight on, hard the other


def _moves(x, y, heading, steer, distance_cells, max_turn_rad):
    """One kinematic move of every row, as ``dynamics.kinematic_step`` makes it: x, y, heading."""
    heading = wrap_angle(heading + steer * max_turn_rad)
    return x + distance_cells * torch.cos(heading), y + distance_cells * torch.sin(heading), heading


def _collides(x0, y0, x1, y1, sides, padding, width, height) -> torch.Tensor:
    """Bool [N]: the move leaves the map or meets a rectangle (as the env's step decides it)."""
    outside = (x1 < 0) | (y1 < 0) | (x1 > width) | (y1 > height)
    return outside | segment_hits_sides(x0, y0, x1, y1, sides, padding)


def _reaches(x0, y0, x1, y1, goal, goal_radius_cells) -> torch.Tensor:
    """Bool [N]: the move passes within the goal radius (as the env's step decides it)."""
    p0, p1 = torch.stack((x0, y0), -1), torch.stack((x1, y1), -1)
    return segment_point_distance(p0, p1, goal) <= goal_radius_cells


def safe_depths(
    x: torch.Tensor,
    y: torch.Tensor,
    heading: torch.Tensor,
    commands: torch.Tensor,
    distance_cells: torch.Tensor,
    *,
    goal: torch.Tensor,
    goal_radius_cells: float,
    sides: torch.Tensor,
    padding: torch.Tensor,
    size_cells: tuple[float, float],
    max_turn_rad: float,
    horizon_steps: int,
) -> torch.Tensor:
    """Safe depth [N, M] of each boat's M steering ``commands`` [N, M] (see the module): boats at
    x, y [N] in cells, heading [N] in radians, moving ``distance_cells`` [N] a step, their
    rectangles as :func:`usv_rl.geometry.rects_by_side` sides [4, K, N] and padding [K, N]."""
    n, m = commands.shape
    width, height = float(size_cells[0]), float(size_cells[1])
    rows = torch.arange(n, device=x.device).repeat_interleave(m)  # boat of each candidate
    cx, cy, ch, cd, cg = x[rows], y[rows], heading[rows], distance_cells[rows], goal[rows]
    c_sides, c_padding = sides[..., rows], padding[:, rows]
    x1, y1, h1 = _moves(cx, cy, ch, commands.reshape(-1), cd, max_turn_rad)
    hit = _collides(cx, cy, x1, y1, c_sides, c_padding, width, height)
    arrived = _reaches(cx, cy, x1, y1, cg, goal_radius_cells) & ~hit
    # Each continuation from each candidate's first move: rows [N * M * 3].
    k = len(HOLD_COMMANDS)
    holds = torch.tensor(HOLD_COMMANDS, dtype=x.dtype, device=x.device).repeat(n * m)
    again = torch.arange(n * m, device=x.device).repeat_interleave(k)
    hx, hy, hh, hd, hg = x1[again], y1[again], h1[again], cd[again], cg[again]
    h_sides, h_padding = c_sides[..., again], c_padding[:, again]
    alive = ~hit[again]
    done = arrived[again]
    survived = alive.long()  # collision-free moves so far, the first included
    for _ in range(horizon_steps - 1):
        nx, ny, nh = _moves(hx, hy, hh, holds, hd, max_turn_rad)
        going = alive & ~done
        crash = _collides(hx, hy, nx, ny, h_sides, h_padding, width, height)
        done = done | (going & ~crash & _reaches(hx, hy, nx, ny, hg, goal_radius_cells))
        alive = alive & ~(going & crash)
        survived = survived + (going & ~crash).long()
        hx, hy, hh = nx, ny, nh
    survived = torch.where(done, horizon_steps, survived)
    return survived.reshape(n, m, k).amax(dim=-1)


def shielded_steer(
    x: torch.Tensor,
    y: torch.Tensor,
    heading: torch.Tensor,
    steer: torch.Tensor,
    distance_cells: torch.Tensor,
    *,
    candidates: torch.Tensor,
    goal: torch.Tensor,
    goal_radius_cells: float,
    sides: torch.Tensor,
    padding: torch.Tensor,
    size_cells: tuple[float, float],
    max_turn_deg: float,
    horizon_steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The steering command [N] each boat sails, and whether the shield changed it [N]: the
    policy's ``steer`` [N], or the safest of ``candidates`` [M] closest to it (see the module)."""
    n = steer.shape[0]
    commands = torch.cat((steer[:, None], candidates[None].expand(n, -1).to(steer.dtype)), dim=1)
    depth = safe_depths(
        x, y, heading, commands, distance_cells,
        goal=goal, goal_radius_cells=goal_radius_cells, sides=sides, padding=padding,
        size_cells=size_cells, max_turn_rad=math.radians(max_turn_deg),
        horizon_steps=horizon_steps,
    )  # fmt: skip
    best = depth.amax(dim=1, keepdim=True)
    gap = (commands - steer[:, None]).abs()
    gap = torch.where(depth == best, gap, torch.inf)  # the policy's own is column 0, gap 0
    chosen = gap.argmin(dim=1)
    intervened = chosen != 0
    return commands.gather(1, chosen[:, None]).squeeze(1), intervened

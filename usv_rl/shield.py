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

import functools

import torch

from usv_rl.dynamics import KinematicParams, kinematic_step
from usv_rl.geometry import move_collides, segment_point_distance

HOLD_COMMANDS = (-1.0, 0.0, 1.0)  # the continuations: hard one way, straight on, hard the other


def _move(p, h, steer, speed, goal, sides, padding, *, params, goal_radius_cells, size_cells):
    """One kinematic move of every row: position, heading, whether it collided, and whether it
    reached the goal without colliding (both as the env's step decides them)."""
    p1, h1, _ = kinematic_step(p, h, steer, speed, params)
    hit = move_collides(p[:, 0], p[:, 1], p1[:, 0], p1[:, 1], sides, padding, *size_cells)
    reached = (segment_point_distance(p, p1, goal) <= goal_radius_cells) & ~hit
    return p1, h1, hit, reached


def safe_depths(
    position: torch.Tensor,
    heading: torch.Tensor,
    commands: torch.Tensor,
    speed: torch.Tensor | None,
    *,
    params: KinematicParams,
    goal: torch.Tensor,
    goal_radius_cells: float,
    sides: torch.Tensor,
    padding: torch.Tensor,
    size_cells: tuple[float, float],
    horizon_steps: int,
) -> torch.Tensor:
    """Safe depth [N, M] of each boat's M steering ``commands`` [N, M] (see the module): boats at
    ``position`` [N, 2] in cells, heading [N] in radians, moving by :func:`kinematic_step` at
    ``speed`` [N] (None: full speed), their rectangles as :func:`usv_rl.geometry.rects_by_side`
    sides [4, K, N] and padding [K, N]."""
    n, m = commands.shape
    size = (float(size_cells[0]), float(size_cells[1]))
    move = functools.partial(
        _move, params=params, goal_radius_cells=goal_radius_cells, size_cells=size
    )

    def of_boats(boat: torch.Tensor) -> tuple:
        """Each row's speed, goal and rectangles, from the boat it belongs to."""
        return (
            (None if speed is None else speed[boat]),
            goal[boat],
            sides[..., boat],
            padding[:, boat],
        )

    rows = torch.arange(n, device=position.device).repeat_interleave(m)  # boat of each candidate
    p1, h1, hit, arrived = move(
        position[rows], heading[rows], commands.reshape(-1), *of_boats(rows)
    )
    # Each continuation from each candidate's first move: rows [N * M * 3].
    k = len(HOLD_COMMANDS)
    holds = torch.tensor(HOLD_COMMANDS, dtype=heading.dtype, device=heading.device).repeat(n * m)
    again = torch.arange(n * m, device=position.device).repeat_interleave(k)
    tables = of_boats(rows[again])
    hp, hh, alive, done = p1[again], h1[again], ~hit[again], arrived[again]
    survived = alive.long()  # collision-free moves so far, the first included
    for _ in range(horizon_steps - 1):
        going = alive & ~done
        hp, hh, crash, reached = move(hp, hh, holds, *tables)
        done = done | (going & reached)
        alive = alive & ~(going & crash)
        survived = survived + (going & ~crash).long()
    survived = torch.where(done, horizon_steps, survived)
    return survived.reshape(n, m, k).amax(dim=-1)


def shielded_steer(
    position: torch.Tensor,
    heading: torch.Tensor,
    steer: torch.Tensor,
    speed: torch.Tensor | None,
    *,
    params: KinematicParams,
    candidates: torch.Tensor,
    goal: torch.Tensor,
    goal_radius_cells: float,
    sides: torch.Tensor,
    padding: torch.Tensor,
    size_cells: tuple[float, float],
    horizon_steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The steering command [N] each boat sails, and whether the shield changed it [N]: the
    policy's ``steer`` [N], or the safest of ``candidates`` [M] closest to it (see the module)."""
    n = steer.shape[0]
    commands = torch.cat((steer[:, None], candidates[None].expand(n, -1).to(steer.dtype)), dim=1)
    depth = safe_depths(
        position, heading, commands, speed, params=params, goal=goal,
        goal_radius_cells=goal_radius_cells, sides=sides, padding=padding,
        size_cells=size_cells, horizon_steps=horizon_steps,
    )  # fmt: skip
    best = depth.amax(dim=1, keepdim=True)
    gap = (commands - steer[:, None]).abs()
    gap = torch.where(depth == best, gap, torch.inf)  # the policy's own is column 0, gap 0
    chosen = gap.argmin(dim=1)
    intervened = chosen != 0
    return commands.gather(1, chosen[:, None]).squeeze(1), intervened

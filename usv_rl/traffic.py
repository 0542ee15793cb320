"""Target ships as tensors: straight-line motion, exact range beams against them, collisions.

Every function works on all boats at once. Target ships are padded ``[N, S, ...]`` tensors with
a ``mask [N, S]`` (True: a ship), as the obstacles are; a ship is a disc of ``radius`` cells
about its position (a ship of length L: radius L / 2). Positions are cells, courses radians
counter-clockwise from +x, speeds cells per step.
"""

from __future__ import annotations

import math

import torch


def advance(
    position: torch.Tensor, course_rad: torch.Tensor, speed: torch.Tensor, steps: float = 1.0
) -> torch.Tensor:
    """Positions [N, S, 2] after ``steps`` steps on straight courses [N, S] at ``speed`` [N, S]."""
    heading = torch.stack([torch.cos(course_rad), torch.sin(course_rad)], dim=-1)
    return position + (speed * steps)[..., None] * heading


def beam_directions(heading_rad: torch.Tensor, n_rays: int) -> torch.Tensor:
    """Unit vectors [N, n_rays, 2] of beams at heading + 2 pi j / n_rays (the sensor's beams)."""
    steps = torch.arange(n_rays, dtype=heading_rad.dtype, device=heading_rad.device)
    angle = heading_rad[:, None] + steps * (2.0 * math.pi / n_rays)
    return torch.stack([torch.cos(angle), torch.sin(angle)], dim=-1)


def ranges_to_ships(
    origin: torch.Tensor,
    heading_rad: torch.Tensor,
    centers: torch.Tensor,
    radius: torch.Tensor,
    mask: torch.Tensor,
    n_rays: int,
    max_range: float,
) -> torch.Tensor:
    """Exact range [N, n_rays] along each beam to the first ship disc, clipped to ``max_range``
    (0 on every beam from inside a disc; ``max_range`` where no ship is hit).

    Beam ``o + t d`` meets the disc ``|p - c| = r`` where ``t^2 + 2 b t + q = 0`` with
    ``b = (o - c) . d`` and ``q = |o - c|^2 - r^2``: the nearer root ``-b - sqrt(b^2 - q)``
    when it is real and not behind the origin.
    """
    if centers.shape[1] == 0:  # no ships at all
        return torch.full(
            (origin.shape[0], n_rays), max_range, dtype=origin.dtype, device=origin.device
        )
    direction = beam_directions(heading_rad, n_rays)  # [N, R, 2]
    offset = origin[:, None, :] - centers  # [N, S, 2]
    b = torch.einsum("nrk,nsk->nrs", direction, offset)  # [N, R, S]
    q = (offset * offset).sum(-1) - radius * radius  # [N, S]
    discriminant = b * b - q[:, None, :]
    nearer = -b - torch.sqrt(discriminant.clamp_min(0.0))
    hit = (discriminant >= 0) & (nearer >= 0) & mask[:, None, :]
    t = torch.where(hit, nearer, max_range)
    inside = (q <= 0) & mask  # [N, S]
    t = torch.where(inside[:, None, :], 0.0, t)
    return t.min(dim=-1).values.clamp_max(max_range)


def hits_ship(
    position: torch.Tensor, centers: torch.Tensor, radius: torch.Tensor, mask: torch.Tensor
) -> torch.Tensor:
    """True [N] where the boat at ``position`` [N, 2] is inside (or on) a ship's disc."""
    distance = torch.linalg.vector_norm(position[:, None, :] - centers, dim=-1)
    return ((distance <= radius) & mask).any(dim=-1)

"""Batched geometry: exact ray casting and segment/point tests against axis-aligned rectangles.

Rectangles are `(x_min, y_min, x_max, y_max)` in cells and closed, one padded set per boat:
`rects [N, K, 4]` with `mask [N, K]` (False marks padding; padding rows must hold finite numbers).
The map is `[0, W] x [0, H]`. Everything is tensor code without loops over boats, beams or
rectangles and keeps the dtype of the positions it is given (float32 by default).

Ray casting is the slab method, arranged for speed on CPU:
- beams j and j + n/2 lie on one line, so one slab interval per line gives both beams; each line
  is oriented so that its y component is >= 0, which fixes the order of the y slab bounds;
- boats are the contiguous axis ([K, lines, N] temporaries) and the work runs in cache-sized
  blocks of boats; no boolean temporaries (they are slow on CPU): a miss is pushed out of reach
  by a large multiple of its miss margin instead of a `where`;
- offsets that are exactly zero are moved off zero by `_EDGE_NUDGE`, far below float resolution,
  so a beam exactly along an edge still touches it; reciprocals are capped at `_MAX_INVERSE`, so
  no 0 * inf = NaN and no infinities reach the arithmetic.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence

import torch

from usv_rl.errors import UsvConfigError

_EDGE_NUDGE = 1e-20  # added to edge offsets: an exactly-zero offset becomes a signed one
_MAX_INVERSE = 1e30  # cap on 1 / direction component; _EDGE_NUDGE * _MAX_INVERSE acts as infinity
_FAR = 1e6  # padding rectangles get an empty y interval [+_FAR, -_FAR] (relative to the boat)
_MISS_SCALE = 1e30  # a miss margin times this is far beyond any range
_BLOCK_BOATS = 512  # boats per block in the eager kernel, so its temporaries stay in cache

SizeLike = torch.Tensor | Sequence[float]
Kernel = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]]


# --------------------------------------------------------------------------- ray casting
def cast_rays(
    origin: torch.Tensor,
    heading: torch.Tensor,
    rects: torch.Tensor,
    mask: torch.Tensor,
    size_cells: SizeLike,
    n_rays: int,
    max_range: float,
    *,
    compiled: bool = False,
) -> torch.Tensor:
    """Exact range [N, n_rays] to the first rectangle or map border, beam j at heading+2*pi*j/n.

    Ranges are clipped to `max_range`; an origin inside a rectangle, on or outside the border
    gives 0 on every beam. `compiled=True` runs a `torch.compile`d version (falls back to eager).
    """
    if isinstance(n_rays, bool) or not isinstance(n_rays, int) or n_rays < 1:
        raise UsvConfigError(f"n_rays: {n_rays!r} must be an integer >= 1")
    if not 0 < max_range < _FAR:
        raise UsvConfigError(f"max_range: {max_range!r} must be > 0 and < {_FAR:g} cells")
    size = _size_rows(size_cells, origin.shape[0], origin.dtype, origin.device)
    args = (origin, heading.to(origin.dtype), rects.to(origin.dtype), mask, size, n_rays)
    if compiled:
        ranges = _run_compiled(*args, float(max_range))
        if ranges is not None:
            return ranges
    return _cast_rays(*args, float(max_range), _blocked_slab_hits)


def _cast_rays(
    origin: torch.Tensor,
    heading: torch.Tensor,
    rects: torch.Tensor,
    mask: torch.Tensor,
    size: torch.Tensor,
    n_rays: int,
    max_range: float,
    kernel: Kernel,
) -> torch.Tensor:
    """`cast_rays` body; `kernel` finds the nearest rectangle hit along and against each line."""
    n_lines = n_rays // 2 if n_rays % 2 == 0 else n_rays
    # Line l carries beam l (and beam l + n/2 when n is even). Orient it so that its y component
    # is >= 0: `flip` is 1 where the line points opposite to beam l, else 0.
    beam_step = torch.arange(n_lines, dtype=torch.float64, device=origin.device)
    angle = heading[None, :] + (beam_step * (2 * math.pi / n_rays)).to(origin.dtype)[:, None]
    sin = torch.sin(angle)
    sign = torch.copysign(torch.ones_like(sin), sin)
    inv_x = torch.cos(angle).mul_(sign).reciprocal_().clamp_(-_MAX_INVERSE, _MAX_INVERSE)
    inv_y = sin.mul_(sign).reciprocal_().clamp_max_(_MAX_INVERSE)  # [L, N], >= 1
    flip = sign.sub_(1).mul_(-0.5)

    along, against = _border_exits(origin, size, inv_x, inv_y, max_range)
    if rects.shape[1] > 0:
        hit_along, hit_against = kernel(inv_x, inv_y, _rect_offsets(origin, rects, mask))
        torch.minimum(along, hit_along, out=along)
        torch.minimum(against, hit_against, out=against)

    # Beam l is `along` unless its line was flipped; beam l + n/2 is the other one. Blending
    # with 0/1 weights is exact for finite ranges; `inside` zeroes boats on or off the border.
    x, y = origin[:, 0], origin[:, 1]
    inside = ((x > 0) & (x < size[:, 0]) & (y > 0) & (y < size[:, 1])).to(origin.dtype)
    keep = (1 - flip).mul_(inside)
    flip.mul_(inside)
    beams = [torch.addcmul(along * keep, against, flip)]
    if n_rays % 2 == 0:
        beams.append(torch.addcmul(against * keep, along, flip))
    return torch.cat(beams, dim=0).T.contiguous()


def _border_exits(
    origin: torch.Tensor,
    size: torch.Tensor,
    inv_x: torch.Tensor,
    inv_y: torch.Tensor,
    max_range: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance along and against each line to the map border, clipped to [0, max_range]."""
    x, y = origin[:, 0], origin[:, 1]
    to_left = (-x - _EDGE_NUDGE) * inv_x
    to_right = (size[:, 0] - x + _EDGE_NUDGE) * inv_x
    along = torch.minimum(torch.maximum(to_left, to_right), (size[:, 1] - y) * inv_y)
    against = torch.minimum(torch.minimum(to_left, to_right).neg_(), y * inv_y)
    return along.clamp_(0, max_range), against.clamp_(0, max_range)


def _rect_offsets(origin: torch.Tensor, rects: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Rectangle sides minus the origin as [4, K, N]; zeros nudged, padding made unhittable."""
    n_boats, n_rects = rects.shape[0], rects.shape[1]
    offsets = torch.empty(4, n_rects, n_boats, dtype=origin.dtype, device=origin.device)
    origin4 = origin.T.repeat(2, 1)[:, None, :]  # [4, 1, N]: x, y, x, y
    torch.sub(rects.permute(2, 1, 0), origin4, out=offsets)
    offsets[:2] -= _EDGE_NUDGE
    offsets[2:] += _EDGE_NUDGE
    padding = (~mask.T).to(origin.dtype).mul_(_FAR)  # [K, N]
    offsets[1] += padding  # y_min -> far above, y_max -> far below: empty for every line
    offsets[3] -= padding
    return offsets


def _blocked_slab_hits(
    inv_x: torch.Tensor, inv_y: torch.Tensor, offsets: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """`_slab_hits` over blocks of `_BLOCK_BOATS` boats, so its temporaries stay in cache."""
    n_boats = inv_x.shape[1]
    if n_boats <= _BLOCK_BOATS:
        return _slab_hits(inv_x, inv_y, offsets)
    along, against = torch.empty_like(inv_x), torch.empty_like(inv_x)
    for start in range(0, n_boats, _BLOCK_BOATS):
        block = slice(start, start + _BLOCK_BOATS)
        hits = _slab_hits(inv_x[:, block], inv_y[:, block], offsets[:, :, block])
        along[:, block], against[:, block] = hits
    return along, against


def _slab_hits(
    inv_x: torch.Tensor, inv_y: torch.Tensor, offsets: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Nearest rectangle hit along and against each line, [L, B] each; in-place, 4 buffers."""
    off = offsets[:, :, None, :]  # [4, K, 1, B] against line reciprocals [L, B]
    t_near = off[0] * inv_x
    t_tmp = off[2] * inv_x
    t_far = torch.maximum(t_near, t_tmp)
    torch.minimum(t_near, t_tmp, out=t_near)
    torch.maximum(t_near, torch.mul(off[1], inv_y, out=t_tmp), out=t_near)  # inv_y >= 0
    torch.minimum(t_far, torch.mul(off[3], inv_y, out=t_tmp), out=t_far)
    # Along: entry max(t_near, 0) counts if <= t_far. lerp(e, t_far, -S) = e + S * (e - t_far)
    # is <= e for a hit and far beyond any range for a miss.
    entry = torch.clamp_min(t_near, 0, out=t_tmp)
    trial = torch.lerp(entry, t_far, -_MISS_SCALE)
    along = torch.maximum(entry, trial, out=trial).amin(dim=0)
    # Against (parameter -t): entry min(t_far, 0) counts if >= t_near.
    entry = torch.clamp_max(t_far, 0, out=t_tmp)
    trial = torch.lerp(entry, t_near, -_MISS_SCALE, out=t_far)
    against = torch.minimum(entry, trial, out=trial).amax(dim=0).neg_()
    return along, against


def _slab_hits_fused(
    inv_x: torch.Tensor, inv_y: torch.Tensor, offsets: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """`_slab_hits` without out= or blocks, for torch.compile to fuse into one loop."""
    off = offsets[:, :, None, :]
    t_a, t_b = off[0] * inv_x, off[2] * inv_x
    t_near = torch.maximum(torch.minimum(t_a, t_b), off[1] * inv_y)
    t_far = torch.minimum(torch.maximum(t_a, t_b), off[3] * inv_y)
    entry = t_near.clamp_min(0)
    along = torch.maximum(entry, torch.lerp(entry, t_far, -_MISS_SCALE)).amin(dim=0)
    entry = t_far.clamp_max(0)
    against = -torch.minimum(entry, torch.lerp(entry, t_near, -_MISS_SCALE)).amax(dim=0)
    return along, against


def _size_rows(
    size_cells: SizeLike, n: int, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """Map size as [N, 2] (W, H), from a [2] or [N, 2] tensor or a pair of numbers."""
    size = torch.as_tensor(size_cells, dtype=dtype, device=device)
    return size.reshape(-1, 2).expand(n, 2)


_COMPILED: dict[str, Callable | None] = {}


def _run_compiled(*args: object) -> torch.Tensor | None:
    """`_cast_rays` through torch.compile (built on first use); None if compiling fails."""
    if "cast_rays" not in _COMPILED:
        _COMPILED["cast_rays"] = torch.compile(_cast_rays_fused, dynamic=False)
    fn = _COMPILED["cast_rays"]
    if fn is None:
        return None
    try:
        return fn(*args)
    except Exception as err:  # any compiler or toolchain failure: use the eager kernel
        warnings.warn(f"cast_rays: torch.compile failed, using eager ({err})", stacklevel=3)
        _COMPILED["cast_rays"] = None
        return None


def _cast_rays_fused(*args: object) -> torch.Tensor:
    """`_cast_rays` with the fused kernel (the function that gets compiled)."""
    return _cast_rays(*args, _slab_hits_fused)


# ------------------------------------------------------------------ segments and points
def segment_hits_rects(
    p0: torch.Tensor, p1: torch.Tensor, rects: torch.Tensor, mask: torch.Tensor
) -> torch.Tensor:
    """Bool [N]: the segment p0 -> p1 touches a closed rectangle (either end inside counts)."""
    delta = (p1 - p0)[:, None, :]  # [N, 1, 2]
    offsets = rects.to(p0.dtype) - p0.repeat(1, 2)[:, None, :]  # [N, K, 4]
    offsets[..., :2] -= _EDGE_NUDGE
    offsets[..., 2:] += _EDGE_NUDGE
    t_lo = offsets[..., :2] / delta  # division keeps an end exactly on an edge at t == 1
    t_hi = offsets[..., 2:] / delta
    t_near = torch.minimum(t_lo, t_hi).amax(dim=-1).clamp_min_(0)
    t_far = torch.maximum(t_lo, t_hi).amin(dim=-1).clamp_max_(1)
    return ((t_near <= t_far) & mask).any(dim=-1)


def points_in_rects(
    p: torch.Tensor, rects: torch.Tensor, mask: torch.Tensor, inflate: float = 0.0
) -> torch.Tensor:
    """Bool [N]: the point lies in a closed rectangle grown by `inflate` on every side."""
    x, y = p[:, None, 0], p[:, None, 1]
    inside = (
        (x >= rects[..., 0] - inflate)
        & (x <= rects[..., 2] + inflate)
        & (y >= rects[..., 1] - inflate)
        & (y <= rects[..., 3] + inflate)
    )
    return (inside & mask).any(dim=-1)


def points_outside(p: torch.Tensor, size_cells: SizeLike) -> torch.Tensor:
    """Bool [N]: the point lies outside the closed map [0, W] x [0, H]."""
    size = _size_rows(size_cells, p.shape[0], p.dtype, p.device)
    return ((p < 0) | (p > size)).any(dim=-1)


def segment_point_distance(p0: torch.Tensor, p1: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Distance [N] from q to the closest point of the segment p0 -> p1."""
    delta = p1 - p0
    length_sq = (delta * delta).sum(dim=-1)
    along = ((q - p0) * delta).sum(dim=-1)
    t = torch.where(length_sq > 0, along / length_sq.clamp_min(torch.finfo(p0.dtype).tiny), 0.0)
    closest = p0 + t.clamp(0, 1)[:, None] * delta
    return (q - closest).norm(dim=-1)

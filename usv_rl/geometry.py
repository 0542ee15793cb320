"""Batched geometry: exact ray casting and segment/point tests against axis-aligned rectangles.

Rectangles are `(x_min, y_min, x_max, y_max)` in cells and closed, one padded set per boat:
`rects [N, K, 4]` with `mask [N, K]` (False marks padding, whose values are ignored). The map is
`[0, W] x [0, H]`. Everything is tensor code without loops over boats, beams or rectangles and
keeps the dtype of the positions it is given (float32 by default).

Ray casting is the slab method, arranged for speed on CPU:
- rays j and j + n/2 lie on one line, so one slab interval per line gives both rays; each line
  is oriented so that its y component is >= 0, which fixes the order of the y slab bounds;
- boats are the contiguous axis ([K, lines, N] temporaries, origins as separate x and y rows,
  so that every load in the inner loop is contiguous and vectorises) and the eager kernel runs in
  cache-sized blocks of boats; there are no boolean temporaries (slow on CPU): a miss is pushed
  out of reach by a large multiple of its miss margin instead of a `where`;
- offsets that are exactly zero are moved off zero by `_EDGE_NUDGE`, far below float resolution,
  so a beam exactly along an edge still touches it; reciprocals are capped at `_MAX_INVERSE`, so
  no 0 * inf = NaN and no infinities reach the arithmetic.
The side-major copy of the rectangles is cached for the last few `(rects, mask)` pairs (by
identity and in-place version), so an env that passes the same tensors every step transposes
them once. `cast_rays(..., compiled=True)` runs the same maths through `torch.compile`.

For a caller that compiles its own step (the env's `compiled_step`), the pieces are pure tensor
functions without caches: `rects_by_side` (once per map change), `beam_lines` (`ray_lines` of
each beam's rays), `beam_ranges` (`ranges_from_lines[_compiled]`, then `beam_minima`) and
`segment_hits_sides`.
"""

from __future__ import annotations

import math
import warnings
import weakref
from collections.abc import Callable, Sequence

import torch
from torch import Tensor

from usv_rl.errors import UsvConfigError

_EDGE_NUDGE = 1e-20  # added to edge offsets: an exactly-zero offset becomes a signed one
_MAX_INVERSE = 1e30  # cap on 1 / direction component; _EDGE_NUDGE * _MAX_INVERSE acts as infinity
_FAR = 1e6  # padding: y interval [+_FAR, -_FAR] (empty for rays), miss margin (for segments)
_MISS_SCALE = 1e30  # a miss margin times this is far beyond any range
_BLOCK_BOATS_PER_THREAD = 512  # eager kernel block size per intra-op thread (fits in L2)

SizeLike = torch.Tensor | Sequence[float]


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
    rays_per_beam: int = 1,
    compiled: bool = False,
) -> torch.Tensor:
    """Exact range [N, n_rays] to the first rectangle or map border, beam j at heading+2*pi*j/n.

    Ranges are clipped to `max_range`; an origin inside a rectangle, on or outside the border
    gives 0 on every beam. `rays_per_beam` > 1 makes each beam a sector: the least range of
    that many rays spread evenly across its 2*pi/n (`beam_lines`, `beam_minima`).
    `compiled=True` runs a `torch.compile`d version (falls back to eager).
    """
    _check_rays(n_rays, max_range)
    _check_rays_per_beam(rays_per_beam)
    dtype = origin.dtype
    sides, _ = _rects_by_side(rects, mask, dtype)
    size = _size_rows(size_cells, origin.shape[0], dtype, origin.device)
    x, y = origin.T.contiguous()  # one contiguous row per coordinate: the kernels vectorise
    lines = beam_lines(heading.to(dtype), n_rays, rays_per_beam)
    args = (x, y, lines, sides, size[:, 0], size[:, 1], n_rays, rays_per_beam, max_range)
    return beam_ranges(*args, compiled=compiled)


def beam_ranges(
    x: torch.Tensor,
    y: torch.Tensor,
    lines: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
    sides: torch.Tensor,
    width: torch.Tensor | float,
    height: torch.Tensor | float,
    n_rays: int,
    rays_per_beam: int,
    max_range: float,
    *,
    compiled: bool = False,
) -> torch.Tensor:
    """Ranges [N, n_rays] of each beam, the least of its rays, from origins x, y [N],
    `beam_lines` and `rects_by_side` sides: the compiled kernel when `compiled` (the eager
    blocked one if compiling fails), else the eager one."""
    paired = (n_rays * rays_per_beam) % 2 == 0
    args = (x, y, *lines, sides, width, height, paired, max_range)
    ranges = ranges_from_lines_compiled(*args) if compiled else None
    if ranges is None:  # eager, or compiling failed
        ranges = ranges_from_lines(*args, blocked=True)
    return beam_minima(ranges, rays_per_beam)[0]


def _check_rays_per_beam(rays_per_beam: int) -> None:
    if isinstance(rays_per_beam, bool) or not isinstance(rays_per_beam, int) or rays_per_beam < 1:
        raise UsvConfigError(f"rays_per_beam: {rays_per_beam!r} must be an integer >= 1")


def beam_offset_rad(n_rays: int, rays_per_beam: int) -> float:
    """How far a sector beam's first ray lies clockwise of the beam's centre, in radians."""
    return (rays_per_beam - 1) * math.pi / (n_rays * rays_per_beam)  # half the k-1 gaps


def beam_lines(
    heading: torch.Tensor, n_rays: int, rays_per_beam: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """`ray_lines` of `n_rays * rays_per_beam` rays, ray j*k + m of beam j at
    heading + 2*pi*j/n + (m - (k - 1)/2) * 2*pi/(n*k): k rays centred on each beam's heading."""
    if rays_per_beam == 1:
        return ray_lines(heading, n_rays)
    offset = beam_offset_rad(n_rays, rays_per_beam)
    return ray_lines(heading - offset, n_rays * rays_per_beam)


def beam_minima(
    ranges: torch.Tensor, rays_per_beam: int, index: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Per beam, the least of its rays' ``ranges`` [N, n*k] -> [N, n], and the ``index`` [N, n*k]
    (e.g. of the ship each ray hit) of the ray that gave it."""
    if rays_per_beam == 1:
        return ranges, index
    n = ranges.shape[0]
    least, which = ranges.reshape(n, -1, rays_per_beam).min(dim=-1)
    if index is not None:
        index = index.reshape(n, -1, rays_per_beam).gather(-1, which[..., None]).squeeze(-1)
    return least, index


def _check_rays(n_rays: int, max_range: float) -> None:
    if isinstance(n_rays, bool) or not isinstance(n_rays, int) or n_rays < 1:
        raise UsvConfigError(f"n_rays: {n_rays!r} must be an integer >= 1")
    if not 0 < max_range < _FAR:
        raise UsvConfigError(f"max_range: {max_range!r} must be > 0 and < {_FAR:g} cells")


def ray_lines(
    heading: torch.Tensor, n_rays: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per line [L, N]: 1 / direction x, 1 / direction y (>= 1) and flip (1.0 or 0.0).

    Line l carries beam l (and beam l + n/2 when n is even). It is oriented so that its y
    component is >= 0; `flip` is 1 where that points opposite to beam l. Pure tensor code
    (no caches), so it can run inside a `torch.compile`d step.
    """
    n_lines = n_rays // 2 if n_rays % 2 == 0 else n_rays
    steps = torch.arange(n_lines, dtype=torch.float64, device=heading.device) * (
        2 * math.pi / n_rays
    )
    angle = heading[None, :] + steps.to(heading.dtype)[:, None]
    sin = torch.sin(angle)
    sign = torch.copysign(torch.ones_like(sin), sin)
    inv_x = (torch.cos(angle) * sign).reciprocal().clamp(-_MAX_INVERSE, _MAX_INVERSE)
    inv_y = (sin * sign).reciprocal().clamp_max(_MAX_INVERSE)
    return inv_x, inv_y, (sign - 1) * -0.5


def ranges_from_lines(
    x: torch.Tensor,
    y: torch.Tensor,
    inv_x: torch.Tensor,
    inv_y: torch.Tensor,
    flip: torch.Tensor,
    sides: torch.Tensor,
    width: torch.Tensor | float,
    height: torch.Tensor | float,
    paired: bool,
    max_range: float,
    blocked: bool = False,
) -> torch.Tensor:
    """Ranges [N, n_rays] from origins x, y [N], `ray_lines` and `rects_by_side` sides.

    `paired` is True for an even number of rays. By default the plain-expression form that
    `torch.compile` fuses into one loop over (rectangle, line, boat); `blocked=True` runs the
    in-place eager kernel in cache-sized blocks of boats instead (the fast form without compile).
    """
    along, against = _border_exits(x, y, width, height, inv_x, inv_y, max_range)
    if sides.shape[1] > 0:
        kernel = _blocked_slab_hits if blocked else _slab_hits_fused
        along, against = kernel(inv_x, inv_y, _side_offsets(sides, x, y), along, against)
    # Beam l is `along` unless its line was flipped; beam l + n/2 is the other one. Blending
    # with 0/1 weights is exact for finite ranges.
    keep = 1 - flip
    beams = [torch.addcmul(along * keep, against, flip)]
    if paired:
        beams.append(torch.addcmul(against * keep, along, flip))
    return torch.cat(beams, dim=0).T.contiguous()


def _border_exits(
    x: torch.Tensor,
    y: torch.Tensor,
    width: torch.Tensor | float,
    height: torch.Tensor | float,
    inv_x: torch.Tensor,
    inv_y: torch.Tensor,
    max_range: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance along / against each line to the border, in [0, max_range]; 0 if not inside."""
    to_left, to_right = -x * inv_x, (width - x) * inv_x
    along = torch.minimum(torch.maximum(to_left, to_right), (height - y) * inv_y)
    against = -torch.maximum(torch.minimum(to_left, to_right), -y * inv_y)
    inside = (x > 0) & (y > 0) & (x < width) & (y < height)  # strictly inside the map
    cap = inside.to(x.dtype) * max_range
    return torch.minimum(along.clamp_min(0), cap), torch.minimum(against.clamp_min(0), cap)


def _side_offsets(sides: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Rectangle sides minus the origin, [4, K, N], with exact zeros nudged outwards."""
    nudge = torch.tensor([-_EDGE_NUDGE, -_EDGE_NUDGE, _EDGE_NUDGE, _EDGE_NUDGE], dtype=sides.dtype)
    offsets = sides - torch.stack((x, y, x, y))[:, None, :]
    return offsets + nudge.to(sides.device)[:, None, None]


def _blocked_slab_hits(
    inv_x: Tensor, inv_y: Tensor, offsets: Tensor, along: Tensor, against: Tensor
) -> tuple[Tensor, Tensor]:
    """Lower `along` / `against` [L, N] in place to the rectangle hits, in cache-sized blocks."""
    block_size = _BLOCK_BOATS_PER_THREAD * torch.get_num_threads()
    for start in range(0, inv_x.shape[1], block_size):
        block = slice(start, start + block_size)
        hit_along, hit_against = _slab_hits(inv_x[:, block], inv_y[:, block], offsets[..., block])
        torch.minimum(along[:, block], hit_along, out=along[:, block])
        torch.minimum(against[:, block], hit_against, out=against[:, block])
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
    inv_x: Tensor, inv_y: Tensor, offsets: Tensor, along: Tensor, against: Tensor
) -> tuple[Tensor, Tensor]:
    """`_blocked_slab_hits` as plain expressions, for torch.compile to fuse into one loop."""
    off = offsets[:, :, None, :]
    t_a, t_b = off[0] * inv_x, off[2] * inv_x
    t_near = torch.maximum(torch.minimum(t_a, t_b), off[1] * inv_y)
    t_far = torch.minimum(torch.maximum(t_a, t_b), off[3] * inv_y)
    entry = t_near.clamp_min(0)
    hit_along = torch.maximum(entry, torch.lerp(entry, t_far, -_MISS_SCALE)).amin(dim=0)
    entry = t_far.clamp_max(0)
    hit_against = -torch.minimum(entry, torch.lerp(entry, t_near, -_MISS_SCALE)).amax(dim=0)
    return torch.minimum(along, hit_along), torch.minimum(against, hit_against)


_COMPILED: dict[str, Callable | None] = {}
# Let inductor recompute the slab bounds inside its one loop over (rect, line, boat) instead of
# writing them out as [K, L, N] buffers (its default when a value feeds two reductions).
_INDUCTOR_OPTIONS = {
    "realize_reads_threshold": 100,
    "realize_opusers_threshold": 100,
    "realize_cpu_opcount_threshold": 1000,
    "realize_cpu_acc_reads_threshold": 100,
}


def ranges_from_lines_compiled(*args: object) -> torch.Tensor | None:
    """`ranges_from_lines` through torch.compile (built on first use); None if compiling fails.

    Its inputs must be materialised tensors (not values computed in the same compiled graph):
    the options above make inductor recompute any fused producer inside the big loop.
    """
    if "cast_rays" not in _COMPILED:
        _COMPILED["cast_rays"] = torch.compile(
            ranges_from_lines, dynamic=False, options=_INDUCTOR_OPTIONS
        )
    fn = _COMPILED["cast_rays"]
    if fn is None:
        return None
    try:
        return fn(*args)
    except Exception as err:  # any compiler or toolchain failure: use the eager kernel
        warnings.warn(f"cast_rays: torch.compile failed, using eager ({err})", stacklevel=3)
        _COMPILED["cast_rays"] = None
        return None


# ------------------------------------------------------------------ segments and points
def segment_hits_rects(
    p0: torch.Tensor, p1: torch.Tensor, rects: torch.Tensor, mask: torch.Tensor
) -> torch.Tensor:
    """Bool [N]: the segment p0 -> p1 touches a closed rectangle (either end inside counts)."""
    if rects.shape[1] == 0:
        return torch.zeros(p0.shape[0], dtype=torch.bool, device=p0.device)
    sides, padding = _rects_by_side(rects, mask, p0.dtype)
    x0, y0 = p0.T.contiguous()
    x1, y1 = p1.to(p0.dtype).T.contiguous()
    return segment_hits_sides(x0, y0, x1, y1, sides, padding)


def segment_hits_sides(
    x0: torch.Tensor,
    y0: torch.Tensor,
    x1: torch.Tensor,
    y1: torch.Tensor,
    sides: torch.Tensor,
    padding: torch.Tensor,
) -> torch.Tensor:
    """`segment_hits_rects` on `rects_by_side` sides, ends as x, y rows [N] (compile-friendly)."""
    t = _side_offsets(sides, x0, y0)  # [4, K, N]
    dx, dy = x1 - x0, y1 - y0
    t = t / torch.stack((dx, dy, dx, dy))[:, None, :]  # division: an end on an edge is t == 1
    t_near = torch.maximum(torch.minimum(t[0], t[2]), torch.minimum(t[1], t[3])).clamp_min(0)
    t_far = torch.minimum(torch.maximum(t[0], t[2]), torch.maximum(t[1], t[3])).clamp_max(1)
    margin = t_near - t_far + padding  # <= 0: the segment meets the rectangle
    return margin.amin(dim=0) <= 0


def move_collides(
    x0: torch.Tensor,
    y0: torch.Tensor,
    x1: torch.Tensor,
    y1: torch.Tensor,
    sides: torch.Tensor,
    padding: torch.Tensor,
    width: float,
    height: float,
) -> torch.Tensor:
    """Bool [N]: the move x0, y0 -> x1, y1 (rows [N]) ends outside the closed map [0, W] x [0, H]
    or meets a rectangle (`rects_by_side` sides): an env step's collision."""
    outside = (x1 < 0) | (y1 < 0) | (x1 > width) | (y1 > height)
    return outside | segment_hits_sides(x0, y0, x1, y1, sides, padding)


def points_in_rects(
    p: torch.Tensor, rects: torch.Tensor, mask: torch.Tensor, inflate: float = 0.0
) -> torch.Tensor:
    """Bool [...]: the point lies in a closed rectangle grown by `inflate` on every side (points
    [..., 2] against rectangles [..., R, 4] and mask [..., R] that broadcast with them)."""
    x, y = p[..., None, 0], p[..., None, 1]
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


def clearance_from_sides(
    x: torch.Tensor,
    y: torch.Tensor,
    sides: torch.Tensor,
    width: float,
    height: float,
) -> torch.Tensor:
    """Distance [N] in cells from each point (x, y rows [N]) to the nearest `rects_by_side`
    rectangle or the map's border; 0 inside a rectangle or outside the map. A padding row's
    empty y interval puts it about _FAR away."""
    dx = torch.maximum(sides[0] - x, x - sides[2]).clamp_min(0)  # [K, N]
    dy = torch.maximum(sides[1] - y, y - sides[3]).clamp_min(0)
    to_rects = torch.hypot(dx, dy).amin(dim=0) if sides.shape[1] else torch.full_like(x, _FAR)
    to_border = torch.minimum(torch.minimum(x, width - x), torch.minimum(y, height - y))
    return torch.minimum(to_rects, to_border).clamp_min(0)


def segment_point_distance(p0: torch.Tensor, p1: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Distance [N] from q to the closest point of the segment p0 -> p1."""
    delta = p1 - p0
    length_sq = (delta * delta).sum(dim=-1)
    along = ((q - p0) * delta).sum(dim=-1)
    t = torch.where(length_sq > 0, along / length_sq.clamp_min(torch.finfo(p0.dtype).tiny), 0.0)
    closest = p0 + t.clamp(0, 1)[:, None] * delta
    return (q - closest).norm(dim=-1)


# --------------------------------------------------------------------------- shared helpers
def _size_rows(
    size_cells: SizeLike, n: int, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """Map size as [N, 2] (W, H), from a [2] or [N, 2] tensor or a pair of numbers."""
    size = torch.as_tensor(size_cells, dtype=dtype, device=device)
    return size.reshape(-1, 2).expand(n, 2)


_SIDES_CACHE: dict[tuple[int, int, torch.dtype], tuple] = {}  # (ids, dtype) -> refs, versions
_SIDES_CACHE_SIZE = 4  # a few (rects, mask) pairs: e.g. a training and an evaluation env


def rects_by_side(
    rects: torch.Tensor, mask: torch.Tensor, dtype: torch.dtype = torch.float32
) -> tuple[torch.Tensor, torch.Tensor]:
    """Rectangles side-major [4, K, N] and padding [K, N] (_FAR on padding rows, else 0).

    Padding rows become (0, +_FAR, 0, -_FAR): an empty y interval for every upward ray line.
    """
    keep = mask.to(torch.bool).T[None]  # [1, K, N]
    empty = torch.tensor([0.0, _FAR, 0.0, -_FAR], dtype=dtype, device=rects.device)
    sides = torch.where(keep, rects.to(dtype).permute(2, 1, 0), empty[:, None, None])
    padding = (~keep[0]).to(dtype).mul_(_FAR)
    return sides.contiguous(), padding.contiguous()


def _rects_by_side(
    rects: torch.Tensor, mask: torch.Tensor, dtype: torch.dtype
) -> tuple[torch.Tensor, torch.Tensor]:
    """`rects_by_side`, reused while the same rects and mask tensors are alive and unmodified."""
    key = (id(rects), id(mask), dtype)
    versions = (_version(rects), _version(mask))
    cached = _SIDES_CACHE.get(key)
    if cached is not None:
        rects_ref, mask_ref, cached_versions, out = cached
        if rects_ref() is rects and mask_ref() is mask and cached_versions == versions:
            return out
    out = rects_by_side(rects, mask, dtype)
    if None not in versions:
        if len(_SIDES_CACHE) >= _SIDES_CACHE_SIZE:
            del _SIDES_CACHE[next(iter(_SIDES_CACHE))]  # the oldest entry
        _SIDES_CACHE[key] = (weakref.ref(rects), weakref.ref(mask), versions, out)
    return out


def _version(t: torch.Tensor) -> int | None:
    """The tensor's in-place version counter; None where it has none (inference tensors)."""
    try:
        return t._version
    except RuntimeError:
        return None

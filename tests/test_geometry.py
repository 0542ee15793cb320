"""Geometry against independent float64 oracles: ray march, ray/segment intersection, sampling."""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest
import torch

from usv_rl import geometry
from usv_rl.errors import UsvConfigError
from usv_rl.geometry import (
    cast_rays,
    clearance_from_sides,
    points_in_rects,
    points_outside,
    rects_by_side,
    segment_hits_rects,
    segment_point_distance,
)

MAP_W, MAP_H = 20.0, 15.0
MARCH_STEP = 1e-3
RECT = [4.0, 5.0, 6.0, 8.0]  # x 4..6, y 5..8


# ----------------------------------------------------------------------------- scenes
def random_scene(seed: int, n_boats: int, n_rects: int, dtype=torch.float32):
    """Random boats and per-boat rectangle sets (some padding) on a MAP_W x MAP_H map."""
    rng = np.random.default_rng(seed)
    origin = rng.uniform([0.5, 0.5], [MAP_W - 0.5, MAP_H - 0.5], size=(n_boats, 2))
    heading = rng.uniform(-math.pi, math.pi, size=n_boats)
    low = rng.uniform([0.0, 0.0], [MAP_W - 1, MAP_H - 1], size=(n_boats, n_rects, 2))
    high = low + rng.uniform(0.2, 4.0, size=(n_boats, n_rects, 2))
    rects = np.concatenate([low, high], axis=-1)
    mask = rng.uniform(size=(n_boats, n_rects)) > 0.2
    rects[~mask] = rng.uniform(-50, 50, size=(int((~mask).sum()), 4))  # padding holds junk
    return (
        torch.tensor(origin, dtype=dtype),
        torch.tensor(heading, dtype=dtype),
        torch.tensor(rects, dtype=dtype),
        torch.tensor(mask),
    )


def beam_directions(heading: np.ndarray, n_rays: int) -> np.ndarray:
    """[N, n_rays, 2] unit vectors, beam j at heading + 2 pi j / n_rays, in float64."""
    angle = heading[:, None] + 2 * math.pi * np.arange(n_rays) / n_rays
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def as_np(*tensors):
    return [t.detach().cpu().numpy().astype(np.float64) for t in tensors]


# ----------------------------------------------------------------------------- oracles
def march_bounds(origin, heading, rects, mask, size, n_rays, max_range, step=MARCH_STEP):
    """Ray march: (lower, upper) bounds on the true range, from samples every `step` cells.

    upper: first sample inside a closed rectangle or not strictly inside the map (a hit point).
    lower: first sample within `step` of a rectangle or the border, minus step / 2.
    """
    origin, heading, rects = as_np(origin, heading, rects)
    mask = mask.numpy()
    direction = beam_directions(heading, n_rays)  # [N, R, 2]
    t = np.arange(0.0, max_range + step / 2, step)  # [S]
    points = origin[:, None, None, :] + t[None, None, :, None] * direction[:, :, None, :]
    x, y = points[..., 0], points[..., 1]
    width, height = size

    def first(hit):
        index = np.where(hit.any(-1), hit.argmax(-1), len(t) - 1)
        return np.minimum(t[index], max_range)

    strict = (x <= 0) | (x >= width) | (y <= 0) | (y >= height)
    loose = (x <= step) | (x >= width - step) | (y <= step) | (y >= height - step)
    for k in range(rects.shape[1]):
        r = rects[:, k][:, None, None, :]
        use = mask[:, k][:, None, None]
        strict |= use & (x >= r[..., 0]) & (x <= r[..., 2]) & (y >= r[..., 1]) & (y <= r[..., 3])
        loose |= (
            use
            & (x >= r[..., 0] - step)
            & (x <= r[..., 2] + step)
            & (y >= r[..., 1] - step)
            & (y <= r[..., 3] + step)
        )
    return np.maximum(first(loose) - step / 2, 0.0), first(strict)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def ray_segment_t(origin, direction, a, b):
    """Smallest t >= 0 with origin + t * direction on segment a-b (inf if none); float64."""
    edge = b - a
    rel = a - origin
    denom = _cross(direction, edge)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(rel, edge) / denom
        s = _cross(rel, direction) / denom
    crossing = (denom != 0) & (t >= 0) & (s >= 0) & (s <= 1)
    out = np.where(crossing, t, np.inf)
    # Parallel and collinear: the nearest point of the segment ahead of the origin.
    collinear = (denom == 0) & (_cross(rel, direction) == 0)
    ta = (rel * direction).sum(-1)
    tb = ((b - origin) * direction).sum(-1)
    ahead = collinear & (np.maximum(ta, tb) >= 0)
    return np.where(ahead, np.maximum(np.minimum(ta, tb), 0.0), out)


def exact_ranges(origin, heading, rects, mask, size, n_rays, max_range):
    """Range by intersecting each beam with every rectangle edge and border side; float64."""
    origin, heading, rects = as_np(origin, heading, rects)
    mask = mask.numpy()
    size = np.broadcast_to(np.asarray(size, dtype=np.float64).reshape(-1, 2), origin.shape)
    direction = beam_directions(heading, n_rays)  # [N, R, 2]
    o = np.broadcast_to(origin[:, None, :], direction.shape)
    best = np.full(direction.shape[:2], float(max_range))
    width, height = size[:, None, 0], size[:, None, 1]
    zero = np.zeros_like(width)

    def corners(x0, y0, x1, y1):
        p = [
            np.stack(np.broadcast_arrays(cx, cy), -1)
            for cx, cy in [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        ]
        return list(zip(p, p[1:] + p[:1], strict=True))

    for a, b in corners(zero, zero, width, height):
        best = np.minimum(best, ray_segment_t(o, direction, a, b))
    for k in range(rects.shape[1]):
        r = rects[:, k][:, None, :]
        use = mask[:, k][:, None]
        for a, b in corners(r[..., 0], r[..., 1], r[..., 2], r[..., 3]):
            best = np.where(use, np.minimum(best, ray_segment_t(o, direction, a, b)), best)
        inside = (
            (origin[:, None, 0] >= r[..., 0])
            & (origin[:, None, 0] <= r[..., 2])
            & (origin[:, None, 1] >= r[..., 1])
            & (origin[:, None, 1] <= r[..., 3])
        )
        best = np.where(use & inside, 0.0, best)
    in_map = (
        (origin[:, 0] > 0)
        & (origin[:, 0] < size[:, 0])
        & (origin[:, 1] > 0)
        & (origin[:, 1] < size[:, 1])
    )
    return np.where(in_map[:, None], best, 0.0)


def rays(origin, heading, rects, mask, n_rays=4, max_range=50.0, **kwargs):
    """cast_rays for one boat given as plain lists, on the MAP_W x MAP_H map."""
    return cast_rays(
        torch.tensor([origin]),
        torch.tensor([heading]),
        torch.tensor([rects], dtype=torch.float32).reshape(1, -1, 4),
        torch.tensor([mask], dtype=torch.bool).reshape(1, -1),
        torch.tensor([MAP_W, MAP_H]),
        n_rays,
        max_range,
        **kwargs,
    )


# -------------------------------------------------------------------------- cast_rays: oracles
@pytest.mark.parametrize("n_rays", [16, 7])
def test_cast_rays_matches_ray_march(n_rays):
    origin, heading, rects, mask = random_scene(seed=n_rays, n_boats=8, n_rects=6)
    mask[0, 0] = True
    origin[0] = (rects[0, 0, :2] + rects[0, 0, 2:]) / 2  # boat 0 sits inside a rectangle
    max_range = 6.0
    got = cast_rays(origin, heading, rects, mask, torch.tensor([MAP_W, MAP_H]), n_rays, max_range)
    assert got.shape == (8, n_rays) and got.dtype == torch.float32
    lower, upper = march_bounds(origin, heading, rects, mask, (MAP_W, MAP_H), n_rays, max_range)
    got = got.double().numpy()
    tol = 1e-4
    assert np.all(got >= lower - tol) and np.all(got <= upper + tol)
    # The first hit sample lies within one step past the true hit, unless a corner sliver
    # thinner than the step was stepped over (then `lower` still bounds it).
    within_step = upper - got <= MARCH_STEP + tol
    assert within_step.mean() > 0.99
    assert (got == 0).any() and (got == max_range).any() and ((got > 0) & (got < max_range)).any()


@pytest.mark.parametrize("n_rays", [16, 10, 9, 1])
def test_cast_rays_float64_matches_segment_intersection(n_rays):
    origin, heading, rects, mask = random_scene(
        seed=100 + n_rays, n_boats=40, n_rects=8, dtype=torch.float64
    )
    size = torch.tensor([MAP_W, MAP_H], dtype=torch.float64)
    got = cast_rays(origin, heading, rects, mask, size, n_rays, 12.0)
    assert got.dtype == torch.float64
    want = exact_ranges(origin, heading, rects, mask, (MAP_W, MAP_H), n_rays, 12.0)
    np.testing.assert_allclose(got.numpy(), want, atol=1e-9, rtol=0)


@pytest.mark.parametrize(("n_rays", "rays_per_beam"), [(16, 4), (7, 3), (9, 2), (1, 5)])
def test_sector_beams_are_the_least_of_their_rays_by_segment_intersection(n_rays, rays_per_beam):
    """Beam j with k rays per beam: the least exact range over the k directions
    heading + 2 pi j / n + (m - (k - 1) / 2) 2 pi / (n k), m = 0 .. k - 1."""
    origin, heading, rects, mask = random_scene(
        seed=300 + n_rays, n_boats=30, n_rects=8, dtype=torch.float64
    )
    size = torch.tensor([MAP_W, MAP_H], dtype=torch.float64)
    got = cast_rays(origin, heading, rects, mask, size, n_rays, 12.0, rays_per_beam=rays_per_beam)
    assert got.shape == (30, n_rays)
    spacing = 2 * math.pi / (n_rays * rays_per_beam)
    per_ray = [
        exact_ranges(origin, heading + (m - (rays_per_beam - 1) / 2) * spacing, rects, mask,
                     (MAP_W, MAP_H), n_rays, 12.0)
        for m in range(rays_per_beam)
    ]  # fmt: skip
    np.testing.assert_allclose(got.numpy(), np.min(per_ray, axis=0), atol=1e-9, rtol=0)
    one_ray = cast_rays(origin, heading, rects, mask, size, n_rays, 12.0)
    assert (got < one_ray).any()  # some sectors see nearer than their centre ray
    if rays_per_beam % 2 == 1:  # an odd k has a ray at the centre: never farther than it
        assert np.all(got.numpy() <= one_ray.numpy() + 1e-12)


def test_beam_minima_by_hand():
    """Two beams of three rays: each beam's least range, and the index of the ray that gave it."""
    ranges = torch.tensor([[5.0, 2.0, 7.0, 9.0, 9.5, 4.0]])
    index = torch.tensor([[10, 11, 12, 20, 21, 22]])
    least, which = geometry.beam_minima(ranges, 3, index)
    assert least.tolist() == [[2.0, 4.0]] and which.tolist() == [[11, 22]]
    same, none = geometry.beam_minima(ranges, 1)
    assert same is ranges and none is None


def test_a_post_between_two_beams_is_seen_only_by_sector_beams():
    # A 0.4-cell post 4 cells off at 15 deg: inside beam 0's sector of 8 beams (+-22.5 deg), 15
    # deg from beam 0 and 30 from beam 1, so both point beams miss it (it spans about +-3.5 deg).
    angle = math.radians(15.0)
    cx, cy = 5.0 + 4.0 * math.cos(angle), 7.0 + 4.0 * math.sin(angle)
    post = [cx - 0.2, cy - 0.2, cx + 0.2, cy + 0.2]

    def beams(per_beam):
        return rays([5.0, 7.0], 0.0, [post], [True], n_rays=8, max_range=6.0,
                    rays_per_beam=per_beam)[0]  # fmt: skip

    assert beams(1)[:2].tolist() == [6.0, 6.0]
    assert beams(2)[:2].tolist() == [6.0, 6.0]  # rays at +-11.25 deg: 3.75 deg off, a miss
    # k = 3: rays at 0 and +-15 deg; the +15 deg ray runs through the post's centre and enters
    # through its west face, x = cx - 0.2, at t = 4 - 0.2 / cos 15 deg. Beam 1's rays (30, 45,
    # 60 deg) still miss it.
    assert beams(3)[0].item() == pytest.approx(4.0 - 0.2 / math.cos(angle), abs=1e-5)
    assert beams(3)[1].item() == 6.0


def test_cast_rays_many_boats_cover_every_block():
    n_boats = 2 * geometry._BLOCK_BOATS_PER_THREAD * torch.get_num_threads() + 37
    origin, heading, rects, mask = random_scene(seed=5, n_boats=n_boats, n_rects=5)
    size = torch.tensor([MAP_W, MAP_H])
    got = cast_rays(origin, heading, rects, mask, size, 16, 10.0).double().numpy()
    want = exact_ranges(origin, heading, rects, mask, (MAP_W, MAP_H), 16, 10.0)
    # float32 directions differ from float64 ones by ~1e-7 rad: a rare graze may flip.
    close = np.abs(got - want) <= 1e-3
    assert close.mean() > 0.999


def test_cast_rays_fused_kernel_matches_oracle():
    """The compile-friendly pieces (what compiled=True and the compiled env step run), eagerly."""
    origin, heading, rects, mask = random_scene(seed=9, n_boats=30, n_rects=6, dtype=torch.float64)
    sides, _ = geometry.rects_by_side(rects, mask, torch.float64)
    lines = geometry.ray_lines(heading, 12)
    x, y = origin.T.contiguous()
    got = geometry.ranges_from_lines(x, y, *lines, sides, float(MAP_W), float(MAP_H), True, 9.0)
    want = exact_ranges(origin, heading, rects, mask, (MAP_W, MAP_H), 12, 9.0)
    np.testing.assert_allclose(got.numpy(), want, atol=1e-9, rtol=0)


def test_boat_result_ignores_other_boats_rects():
    origin, heading, rects, mask = random_scene(seed=3, n_boats=4, n_rects=6)
    origin[:] = origin[0]
    heading[:] = heading[0]
    size = torch.tensor([MAP_W, MAP_H])
    base = cast_rays(origin, heading, rects, mask, size, 16, 30.0)
    _, _, other_rects, other_mask = random_scene(seed=4, n_boats=4, n_rects=6)
    rects2, mask2 = rects.clone(), mask.clone()
    rects2[1:], mask2[1:] = other_rects[1:], other_mask[1:]
    again = cast_rays(origin, heading, rects2, mask2, size, 16, 30.0)
    assert torch.equal(base[0], again[0])
    alone = cast_rays(origin[:1], heading[:1], rects[:1], mask[:1], size, 16, 30.0)
    assert torch.equal(base[:1], alone)
    want = exact_ranges(origin, heading, rects2, mask2, (MAP_W, MAP_H), 16, 30.0)
    np.testing.assert_allclose(again.double().numpy(), want, atol=1e-4)


def test_in_place_changes_to_rects_or_mask_are_seen():
    """The side-major copy is cached per (rects, mask) pair; in-place edits must invalidate it."""
    origin = torch.tensor([[1.0, 6.0]])
    rects = torch.tensor([[[4.0, 5.0, 6.0, 8.0]]])
    mask = torch.tensor([[True]])
    args = (torch.zeros(1), rects, mask, (MAP_W, MAP_H), 4, 50.0)
    assert cast_rays(origin, *args)[0, 0].item() == pytest.approx(3.0)
    rects[0, 0, 0] = 2.0
    assert cast_rays(origin, *args)[0, 0].item() == pytest.approx(1.0)
    mask[0, 0] = False
    assert cast_rays(origin, *args)[0, 0].item() == pytest.approx(MAP_W - 1.0)
    assert segment_hits_rects(origin, origin + 2, rects, mask).tolist() == [False]
    mask[0, 0] = True
    assert segment_hits_rects(origin, origin + 2, rects, mask).tolist() == [True]


def test_inference_mode_tensors_work():
    with torch.inference_mode():  # no version counters: nothing is cached, results still right
        got = rays([1.0, 6.0], 0.0, [RECT], [True])
    assert got[0].tolist() == pytest.approx([3.0, MAP_H - 6.0, 1.0, 6.0])


# ------------------------------------------------------------------------ cast_rays: hand cases
def test_beam_along_an_edge_touches_it():
    # Beam 0 (+x, exact direction) runs along y = 5, the rectangle's bottom edge.
    got = rays([3.0, 5.0], 0.0, [RECT], [True])
    assert got[0].tolist() == pytest.approx([1.0, MAP_H - 5.0, 3.0, 5.0])
    # Beam 2 (-x) of the same line runs along the top edge y = 8 of a rectangle to the left.
    got = rays([3.0, 8.0], 0.0, [[0.5, 6.0, 1.0, 8.0]], [True])
    assert got[0].tolist() == pytest.approx([MAP_W - 3.0, MAP_H - 8.0, 2.0, 8.0])
    # One beam direction for the line pair: a rectangle above the edge line, touching it.
    got = rays([3.0, 5.0], 0.0, [[4.0, 2.0, 6.0, 5.0]], [True])
    assert got[0, 0].item() == pytest.approx(1.0)


def test_beam_parallel_to_an_axis():
    got = rays([1.0, 6.0], 0.0, [RECT], [True])
    assert got[0].tolist() == pytest.approx([3.0, MAP_H - 6.0, 1.0, 6.0])
    # Same line, beam just above and below the rectangle's y range: misses.
    for y in [4.999, 8.001]:
        assert rays([1.0, y], 0.0, [RECT], [True])[0, 0].item() == pytest.approx(MAP_W - 1.0)


def test_beam_hits_a_corner():
    got = rays([1.0, 2.0], math.pi / 4, [RECT], [True], n_rays=1)
    assert got[0, 0].item() == pytest.approx(3 * math.sqrt(2), abs=1e-5)  # corner (4, 5)
    # Two rectangles meeting at a corner: a diagonal beam into the corner point stops there.
    two = [[4.0, 2.0, 6.0, 5.0], [2.0, 5.0, 4.0, 7.0]]
    got = rays([1.0, 2.0], math.pi / 4, two, [True, True], n_rays=1)
    assert got[0, 0].item() == pytest.approx(3 * math.sqrt(2), abs=1e-5)


@pytest.mark.parametrize("point", [[4.0, 6.0], [5.0, 8.0], [4.0, 5.0], [6.0, 8.0], [5.0, 6.5]])
@pytest.mark.parametrize("n_rays", [8, 5])
def test_origin_on_edge_corner_or_inside_gives_zero(point, n_rays):
    got = rays(point, 0.3, [RECT], [True], n_rays=n_rays)
    assert torch.equal(got, torch.zeros(1, n_rays))


def test_origin_on_or_outside_the_border_gives_zero():
    for point in [[0.0, 5.0], [MAP_W, 5.0], [3.0, MAP_H], [-1.0, 5.0], [3.0, MAP_H + 2]]:
        assert torch.equal(rays(point, 0.0, [RECT], [True]), torch.zeros(1, 4))


def test_padding_is_ignored_even_around_the_boat():
    nan = float("nan")
    padding = [RECT, [0.0, 0.0, 20.0, 15.0], [nan, nan, nan, nan]]
    got = rays([5.0, 6.0], 0.0, padding, [False, False, False])
    assert got[0].tolist() == pytest.approx([MAP_W - 5.0, MAP_H - 6.0, 5.0, 6.0])
    hit = segment_hits_rects(
        torch.tensor([[5.0, 6.0]]),
        torch.tensor([[7.0, 6.0]]),
        torch.tensor([padding]),
        torch.tensor([[False, False, False]]),
    )
    assert hit.tolist() == [False]


def test_no_rects_and_max_range():
    origin = torch.tensor([[2.0, 3.0]])
    empty, no_mask = torch.zeros(1, 0, 4), torch.zeros(1, 0, dtype=torch.bool)
    got = cast_rays(origin, torch.zeros(1), empty, no_mask, torch.tensor([MAP_W, MAP_H]), 4, 50.0)
    assert got[0].tolist() == pytest.approx([MAP_W - 2.0, MAP_H - 3.0, 2.0, 3.0])
    got = cast_rays(origin, torch.zeros(1), empty, no_mask, torch.tensor([MAP_W, MAP_H]), 4, 2.5)
    assert got[0].tolist() == pytest.approx([2.5, 2.5, 2.0, 2.5])


@pytest.mark.parametrize("n_rays", [3, 4, 6])
def test_beam_order_counter_clockwise_from_heading(n_rays):
    # One small square 3.5 cells away in the direction of beam j only.
    heading, half = 0.7, 0.5
    for j in range(n_rays):
        angle = heading + 2 * math.pi * j / n_rays
        cx, cy = 10.0 + 3.5 * math.cos(angle), 7.5 + 3.5 * math.sin(angle)
        square = [cx - half, cy - half, cx + half, cy + half]
        got = rays([10.0, 7.5], heading, [square], [True], n_rays=n_rays, max_range=5.0)[0]
        face = 3.5 - half / max(abs(math.cos(angle)), abs(math.sin(angle)))
        assert got[j].item() == pytest.approx(face, abs=1e-4)
        assert all(got[i].item() == 5.0 for i in range(n_rays) if i != j)


def test_per_boat_map_sizes():
    origin = torch.tensor([[2.0, 3.0], [2.0, 3.0]])
    size = torch.tensor([[10.0, 10.0], [5.0, 4.0]])
    got = cast_rays(
        origin, torch.zeros(2), torch.zeros(2, 0, 4), torch.zeros(2, 0, dtype=bool), size, 4, 50.0
    )
    assert got.tolist() == [
        pytest.approx([8.0, 7.0, 2.0, 3.0]),
        pytest.approx([3.0, 1.0, 2.0, 3.0]),
    ]


def test_bad_arguments_raise_config_errors():
    origin, heading, rects, mask = random_scene(seed=1, n_boats=2, n_rects=2)
    for n_rays in [0, -3, 2.0]:
        with pytest.raises(UsvConfigError, match="n_rays"):
            cast_rays(origin, heading, rects, mask, (MAP_W, MAP_H), n_rays, 5.0)
    for max_range in [0.0, -1.0, 1e9]:
        with pytest.raises(UsvConfigError, match="max_range"):
            cast_rays(origin, heading, rects, mask, (MAP_W, MAP_H), 4, max_range)
    for per_beam in [0, 2.0, True]:
        with pytest.raises(UsvConfigError, match="rays_per_beam"):
            cast_rays(origin, heading, rects, mask, (MAP_W, MAP_H), 4, 5.0, rays_per_beam=per_beam)


def test_compiled_falls_back_to_eager_when_compiling_fails(monkeypatch):
    def broken_compile(fn, **kwargs):
        def run(*args):
            raise RuntimeError("no compiler here")

        return run

    monkeypatch.setattr(torch, "compile", broken_compile)
    monkeypatch.setattr(geometry, "_COMPILED", {})
    origin, heading, rects, mask = random_scene(seed=2, n_boats=3, n_rects=4)
    args = (origin, heading, rects, mask, (MAP_W, MAP_H), 8, 9.0)
    with pytest.warns(UserWarning, match="torch.compile failed"):
        got = cast_rays(*args, compiled=True)
    assert torch.equal(got, cast_rays(*args))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once, then quietly eager
        cast_rays(*args, compiled=True)


@pytest.mark.skipif(not os.environ.get("USV_TEST_COMPILE"), reason="slow: set USV_TEST_COMPILE=1")
def test_compiled_matches_oracle():
    origin, heading, rects, mask = random_scene(seed=11, n_boats=64, n_rects=6)
    got = cast_rays(origin, heading, rects, mask, (MAP_W, MAP_H), 16, 9.0, compiled=True)
    want = exact_ranges(origin, heading, rects, mask, (MAP_W, MAP_H), 16, 9.0)
    assert (np.abs(got.double().numpy() - want) <= 1e-3).mean() > 0.999


@pytest.mark.skipif(not os.environ.get("USV_TEST_COMPILE"), reason="slow: set USV_TEST_COMPILE=1")
def test_compiled_sector_beams_match_the_oracle():
    origin, heading, rects, mask = random_scene(seed=12, n_boats=64, n_rects=6)
    got = cast_rays(
        origin, heading, rects, mask, (MAP_W, MAP_H), 16, 9.0, rays_per_beam=3, compiled=True
    )
    spacing = 2 * math.pi / 48
    per_ray = [
        exact_ranges(origin, heading + m * spacing, rects, mask, (MAP_W, MAP_H), 16, 9.0)
        for m in (-1, 0, 1)
    ]
    assert (np.abs(got.double().numpy() - np.min(per_ray, axis=0)) <= 1e-3).mean() > 0.999


# ----------------------------------------------------------------------------- segments
def sample_segment(p0, p1, n=4001):
    s = np.linspace(0.0, 1.0, n)
    return p0[:, None, :] + s[None, :, None] * (p1 - p0)[:, None, :]


def test_segment_hits_rects_matches_dense_sampling():
    rng = np.random.default_rng(7)
    n, k = 300, 8
    _, _, rects, mask = random_scene(seed=8, n_boats=n, n_rects=k)
    p0 = rng.uniform(0, [MAP_W, MAP_H], size=(n, 2))
    p1 = p0 + rng.normal(scale=5.0, size=(n, 2))
    got = segment_hits_rects(torch.tensor(p0), torch.tensor(p1), rects.double(), mask).numpy()

    points = sample_segment(p0, p1)
    step = np.linalg.norm(p1 - p0, axis=-1)[:, None] / 4000
    r = rects.double().numpy()[:, None, :, :]
    x, y = points[..., 0, None], points[..., 1, None]
    use = mask.numpy()[:, None, :]

    def hit(grow):
        inside = (
            (x >= r[..., 0] - grow[..., None])
            & (x <= r[..., 2] + grow[..., None])
            & (y >= r[..., 1] - grow[..., None])
            & (y <= r[..., 3] + grow[..., None])
        )
        return (inside & use).any(axis=(1, 2))

    assert np.all(got[hit(np.zeros_like(step))])  # a sampled point inside: must hit
    assert not np.any(got[~hit(step)])  # no sample even near a rectangle: must miss
    assert 0.2 < got.mean() < 0.8  # both outcomes well represented


SQUARE = [1.0, 1.0, 3.0, 3.0]


@pytest.mark.parametrize(
    ("p0", "p1", "expected"),
    [
        ([0.0, 2.0], [2.0, 2.0], True),  # p1 inside
        ([2.0, 2.0], [5.0, 5.0], True),  # p0 inside
        ([1.5, 1.5], [2.5, 2.5], True),  # both inside
        ([0.0, 2.0], [1.0, 2.0], True),  # ends exactly on the left edge
        ([0.0, 2.0], [0.999, 2.0], False),  # stops short
        ([-2.0, 2.0], [1.0, 2.0], True),  # ends on the edge, non-unit length (t == 1 exactly)
        ([0.0, 2.0], [2.0, 0.0], True),  # touches the corner (1, 1) only
        ([0.0, 1.9], [1.9, 0.0], False),  # passes just outside the corner
        ([0.0, 1.0], [5.0, 1.0], True),  # along the bottom edge
        ([0.0, 0.999], [5.0, 0.999], False),  # parallel, just below
        ([3.0, 0.0], [3.0, 5.0], True),  # along the right edge
        ([0.0, 4.0], [5.0, 4.0], False),  # passes above
        ([0.0, 0.0], [4.0, 4.0], True),  # crosses the diagonal
        ([2.0, 2.0], [2.0, 2.0], True),  # zero length, inside
        ([1.0, 2.0], [1.0, 2.0], True),  # zero length, on the edge
        ([0.5, 2.0], [0.5, 2.0], False),  # zero length, outside
    ],
)
def test_segment_hits_rects_hand_cases(p0, p1, expected):
    for a, b in [(p0, p1), (p1, p0)]:
        got = segment_hits_rects(
            torch.tensor([a]), torch.tensor([b]), torch.tensor([[SQUARE]]), torch.tensor([[True]])
        )
        assert got.tolist() == [expected]


def test_segment_hits_rects_ignores_padding_and_per_boat_sets():
    p0 = torch.tensor([[0.0, 2.0], [0.0, 2.0]])
    p1 = torch.tensor([[2.0, 2.0], [2.0, 2.0]])
    rects = torch.tensor([[SQUARE, SQUARE], [[10.0, 10.0, 11.0, 11.0], SQUARE]])
    mask = torch.tensor([[False, False], [True, True]])
    assert segment_hits_rects(p0, p1, rects, mask).tolist() == [False, True]
    mask = torch.tensor([[True, False], [True, False]])
    assert segment_hits_rects(p0, p1, rects, mask).tolist() == [True, False]
    empty = segment_hits_rects(p0, p1, torch.zeros(2, 0, 4), torch.zeros(2, 0, dtype=bool))
    assert empty.tolist() == [False, False]


def test_segment_point_distance_matches_dense_sampling():
    rng = np.random.default_rng(12)
    p0, p1, q = (rng.uniform(-5, 5, size=(200, 2)) for _ in range(3))
    p1[:10] = p0[:10]  # degenerate segments
    got = segment_point_distance(torch.tensor(p0), torch.tensor(p1), torch.tensor(q)).numpy()
    points = sample_segment(p0, p1, n=20001)
    want = np.linalg.norm(points - q[:, None, :], axis=-1).min(axis=1)
    step = np.linalg.norm(p1 - p0, axis=-1) / 20000
    assert np.all(got <= want + 1e-12) and np.all(got >= want - step)


def test_segment_point_distance_hand_cases():
    p0 = torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    p1 = torch.tensor([[4.0, 0.0], [4.0, 0.0], [4.0, 0.0], [1.0, 1.0]])
    q = torch.tensor([[2.0, 3.0], [-3.0, 4.0], [7.0, -4.0], [4.0, 5.0]])
    assert segment_point_distance(p0, p1, q).tolist() == pytest.approx([3.0, 5.0, 5.0, 5.0])


# ----------------------------------------------------------------------------- points
def test_points_in_rects_matches_loops():
    rng = np.random.default_rng(13)
    _, _, rects, mask = random_scene(seed=14, n_boats=500, n_rects=5)
    p = rng.uniform(-1, [MAP_W + 1, MAP_H + 1], size=(500, 2))
    for inflate in [0.0, 0.7]:
        got = points_in_rects(torch.tensor(p, dtype=torch.float32), rects, mask, inflate=inflate)
        want = [
            any(
                mask[i, k]
                and rects[i, k, 0] - inflate <= p[i, 0] <= rects[i, k, 2] + inflate
                and rects[i, k, 1] - inflate <= p[i, 1] <= rects[i, k, 3] + inflate
                for k in range(5)
            )
            for i in range(500)
        ]
        assert got.tolist() == want


def test_points_in_rects_hand_cases():
    rects = torch.tensor([[SQUARE]] * 5)
    p = torch.tensor([[1.0, 1.0], [3.0, 2.0], [0.999, 2.0], [0.5, 0.5], [2.0, 2.0]])
    mask = torch.tensor([[True]] * 4 + [[False]])
    assert points_in_rects(p, rects, mask).tolist() == [True, True, False, False, False]
    assert points_in_rects(p, rects, mask, inflate=0.5).tolist() == [True, True, True, True, False]


def test_points_outside():
    p = torch.tensor([[0.0, 0.0], [MAP_W, MAP_H], [5.0, 5.0], [-1e-3, 5.0], [5.0, MAP_H + 1e-3]])
    assert points_outside(p, torch.tensor([MAP_W, MAP_H])).tolist() == [
        False,
        False,
        False,
        True,
        True,
    ]
    sizes = torch.tensor([[MAP_W, MAP_H]] * 4 + [[MAP_W, MAP_H + 1]])
    assert points_outside(p, sizes).tolist() == [False, False, False, True, False]
    assert points_outside(p, (MAP_W, MAP_H)).tolist() == [False, False, False, True, True]


def sampled_clearance(origin, rects, mask, spacing=2e-3):
    """Oracle: least distance to points sampled along every real rectangle's edges (0 inside),
    or to the nearest map edge, per boat."""
    out = []
    for (x, y), boat_rects, boat_mask in zip(*as_np(origin, rects, mask), strict=True):
        best = min(x, y, MAP_W - x, MAP_H - y)
        for (x0, y0, x1, y1), real in zip(boat_rects, boat_mask, strict=True):
            if not real:
                continue
            if x0 <= x <= x1 and y0 <= y <= y1:
                best = 0.0
                continue
            n = int(max(x1 - x0, y1 - y0) / spacing) + 2
            ts = np.linspace(0.0, 1.0, n)
            xs, ys = x0 + ts * (x1 - x0), y0 + ts * (y1 - y0)
            edge_x = np.concatenate([xs, xs, np.full(n, x0), np.full(n, x1)])
            edge_y = np.concatenate([np.full(n, y0), np.full(n, y1), ys, ys])
            best = min(best, float(np.hypot(edge_x - x, edge_y - y).min()))
        out.append(best)
    return np.array(out)


def test_clearance_matches_sampled_edges():
    """Distance to the nearest rectangle or border, against points sampled on the edges."""
    origin, _, rects, mask = random_scene(7, n_boats=200, n_rects=6)
    sides, _ = rects_by_side(rects, mask)
    got = clearance_from_sides(origin[:, 0].contiguous(), origin[:, 1].contiguous(), sides,
                               MAP_W, MAP_H)  # fmt: skip
    want = sampled_clearance(origin, rects, mask)
    assert (want == 0).sum() > 5 and (want > 1).sum() > 5  # inside some, well clear of others
    np.testing.assert_allclose(got.numpy(), want, atol=2e-3)


def test_clearance_by_hand():
    """Beside an edge, off a corner, inside, near the border, and with padding only."""
    rects = torch.tensor([[RECT, RECT], [RECT, RECT], [RECT, RECT], [RECT, RECT], [RECT, RECT]])
    mask = torch.tensor([[True, False]] * 4 + [[False, False]])
    x = torch.tensor([7.5, 8.0, 5.0, 1.0, 10.0])
    y = torch.tensor([6.0, 10.0, 6.0, 6.0, 7.0])
    sides, _ = rects_by_side(rects, mask)
    got = clearance_from_sides(x, y, sides, MAP_W, MAP_H)
    # east of x 4..6 by 1.5; off corner (6, 8) by (2, 2); inside; border x=0 at 1; only the border
    want = [1.5, math.hypot(2.0, 2.0), 0.0, 1.0, 7.0]
    assert got.tolist() == pytest.approx(want, abs=1e-6)


def test_clearance_without_rectangles_and_outside_the_map():
    """No rectangle rows at all: the border alone; a point past the border is at 0."""
    sides = torch.zeros(4, 0, 3)
    x = torch.tensor([2.0, 5.0, -1.0])
    y = torch.tensor([5.0, 9.5, 5.0])
    got = clearance_from_sides(x, y, sides, 10.0, 10.0)
    assert got.tolist() == pytest.approx([2.0, 0.5, 0.0], abs=1e-6)

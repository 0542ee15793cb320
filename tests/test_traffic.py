"""Target ships: straight-line motion by hand, range beams against a brute-force march,
collisions by hand."""

from __future__ import annotations

import math

import pytest
import torch

from usv_rl.traffic import advance, beam_directions, beam_ship_hits, hits_ship


def ranges_to_ships(*args):
    return beam_ship_hits(*args)[0]


MAX_RANGE = 60.0


def test_ships_advance_on_straight_courses():
    position = torch.tensor([[[10.0, 20.0], [0.0, 0.0]]], dtype=torch.float64)
    course = torch.tensor([[0.0, math.pi / 2]], dtype=torch.float64)  # east, north
    speed = torch.tensor([[2.0, 0.5]], dtype=torch.float64)
    moved = advance(position, course, speed, steps=3)
    torch.testing.assert_close(moved, torch.tensor([[[16.0, 20.0], [0.0, 1.5]]]).double())


def marched(origin, direction, centers, radius, mask, step=1e-3):
    """The first point along the beam inside a disc, marched in ``step`` cells; MAX_RANGE if
    none."""
    t = torch.arange(0.0, MAX_RANGE + step, step, dtype=torch.float64)
    points = origin + t[:, None] * direction  # [T, 2]
    inside = torch.zeros(len(t), dtype=torch.bool)
    for c, r, m in zip(centers, radius, mask, strict=True):
        if m:
            inside |= torch.linalg.vector_norm(points - c, dim=-1) <= r
    return float(t[inside.nonzero()[0, 0]]) if bool(inside.any()) else MAX_RANGE


def test_beams_against_discs_match_a_brute_force_march():
    g = torch.Generator().manual_seed(0)
    n, ships, rays = 6, 4, 16
    origin = torch.rand(n, 2, generator=g, dtype=torch.float64) * 40
    heading = torch.rand(n, generator=g, dtype=torch.float64) * 2 * math.pi
    centers = torch.rand(n, ships, 2, generator=g, dtype=torch.float64) * 80 - 20
    radius = torch.rand(n, ships, generator=g, dtype=torch.float64) * 6 + 1
    mask = torch.rand(n, ships, generator=g) > 0.25
    got = ranges_to_ships(origin, heading, centers, radius, mask, rays, MAX_RANGE)
    directions = beam_directions(heading, rays)
    hits = 0
    for i in range(n):
        if bool(
            hits_ship(origin[i : i + 1], centers[i : i + 1], radius[i : i + 1], mask[i : i + 1])
        ):
            continue  # inside a disc: checked below
        for j in range(rays):
            want = marched(origin[i], directions[i, j], centers[i], radius[i], mask[i])
            assert float(got[i, j]) == pytest.approx(want, abs=2e-3)
            hits += want < MAX_RANGE
    assert hits >= 10  # the case is not all misses


def test_a_boat_inside_a_ship_reads_zero_and_padding_is_not_seen():
    origin = torch.tensor([[0.0, 0.0]], dtype=torch.float64)
    heading = torch.zeros(1, dtype=torch.float64)
    centers = torch.tensor([[[1.0, 0.0], [10.0, 0.0]]], dtype=torch.float64)
    radius = torch.tensor([[2.0, 1.0]], dtype=torch.float64)
    inside = ranges_to_ships(origin, heading, centers, radius, torch.tensor([[True, True]]), 4, 60)
    assert inside.tolist() == [[0.0] * 4]
    padded = ranges_to_ships(origin, heading, centers, radius, torch.tensor([[False, True]]), 4, 60)
    assert padded[0, 0] == pytest.approx(9.0)  # dead ahead: the far disc's near edge
    assert padded[0, 1:].tolist() == [60.0] * 3
    none = ranges_to_ships(origin, heading, centers, radius, torch.tensor([[False, False]]), 4, 60)
    assert none.tolist() == [[60.0] * 4]


def test_a_ship_behind_the_boat_is_not_hit_along_the_beam_that_points_away():
    origin = torch.tensor([[0.0, 0.0]], dtype=torch.float64)
    heading = torch.zeros(1, dtype=torch.float64)  # beam 0 east, beam 1 west (2 rays)
    centers = torch.tensor([[[-5.0, 0.0]]], dtype=torch.float64)
    radius = torch.tensor([[1.0]], dtype=torch.float64)
    got = ranges_to_ships(origin, heading, centers, radius, torch.tensor([[True]]), 2, 60)
    assert got.tolist() == [[60.0, 4.0]]


def test_collision_is_being_inside_or_on_a_ship():
    centers = torch.tensor([[[0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]]], dtype=torch.float64)
    radius = torch.full((3, 1), 2.0, dtype=torch.float64)
    boats = torch.tensor([[1.0, 1.0], [2.0, 0.0], [2.0, 0.1]], dtype=torch.float64)
    mask = torch.ones(3, 1, dtype=torch.bool)
    assert hits_ship(boats, centers, radius, mask).tolist() == [True, True, False]
    assert not bool(hits_ship(boats, centers, radius, ~mask).any())

"""COLREG encounter classification on hand-made geometries, CPA against a brute-force march,
and the Imazu cases: every ship of every case reaches the collision point at the same time."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import torch

from usv_rl.encounters import (
    IMAZU_CASES,
    Encounter,
    EncounterConfig,
    PlacementConfig,
    classify,
    closest_approach,
    compass_to_world_rad,
    place_case,
)
from usv_rl.errors import UsvConfigError

DOCS = Path(__file__).resolve().parent.parent / "docs" / "imazu.md"
NORTH = math.pi / 2  # the own ship's heading in the hand cases: world frame, CCW from east


def one(own_xy, own_heading, target_xy, target_heading, **thresholds) -> Encounter:
    code = classify(
        torch.tensor([own_xy], dtype=torch.float64),
        torch.tensor([own_heading], dtype=torch.float64),
        torch.tensor([target_xy], dtype=torch.float64),
        torch.tensor([target_heading], dtype=torch.float64),
        EncounterConfig(**thresholds),
    )
    return Encounter(int(code[0]))


def at_bearing(relative_deg: float, distance: float = 100.0) -> tuple[float, float]:
    """A point ``distance`` from the origin at ``relative_deg`` from a north-pointing bow
    (positive to port)."""
    angle = NORTH + math.radians(relative_deg)
    return (distance * math.cos(angle), distance * math.sin(angle))


@pytest.mark.parametrize(
    ("bearing_deg", "target_heading_deg", "expected"),
    [
        (0.0, 270.0, Encounter.head_on),  # dead ahead, reciprocal course
        (4.0, 270.0, Encounter.head_on),  # within 5 deg of dead ahead
        (0.0, 274.0, Encounter.head_on),  # courses within 5 deg of reciprocal
        (6.0, 270.0, Encounter.crossing_stand_on),  # just outside, on the port bow
        (-6.0, 270.0, Encounter.crossing_give_way),  # just outside, on the starboard bow
        (-90.0, 180.0, Encounter.crossing_give_way),  # starboard beam, heading west
        (90.0, 0.0, Encounter.crossing_stand_on),  # port beam, heading east
        (0.0, 90.0, Encounter.overtaking),  # ahead on our course: we come up from astern
        (180.0, 90.0, Encounter.overtaken),  # astern on our course: it comes up on us
        (-110.0, 90.0, Encounter.crossing_give_way),  # 20 deg abaft the beam: not overtaken
        (-115.0, 90.0, Encounter.overtaken),  # 25 deg abaft the beam
    ],
)
def test_hand_made_encounters(bearing_deg, target_heading_deg, expected):
    got = one((0.0, 0.0), NORTH, at_bearing(bearing_deg), math.radians(target_heading_deg))
    assert got == expected


def test_the_thresholds_come_from_config():
    ahead_8_deg = at_bearing(8.0)
    assert one((0, 0), NORTH, ahead_8_deg, -NORTH) == Encounter.crossing_stand_on
    assert one((0, 0), NORTH, ahead_8_deg, -NORTH, head_on_deg=10.0) == Encounter.head_on
    abaft_25 = at_bearing(-115.0)
    assert one((0, 0), NORTH, abaft_25, NORTH, abaft_beam_deg=30.0) != Encounter.overtaken


def test_a_bad_threshold_is_one_line():
    with pytest.raises(UsvConfigError, match=r"^encounter.head_on_deg: 95"):
        EncounterConfig(head_on_deg=95.0)


def test_closest_approach_matches_a_brute_force_march():
    g = torch.Generator().manual_seed(0)
    own, target = (torch.rand(64, 2, generator=g, dtype=torch.float64) * 100 for _ in range(2))
    v_own, v_target = (torch.randn(64, 2, generator=g, dtype=torch.float64) for _ in range(2))
    closing = torch.linalg.vector_norm(v_target - v_own, dim=-1) >= 0.5  # CPA within 300 steps
    own, target, v_own, v_target = own[closing], target[closing], v_own[closing], v_target[closing]
    dcpa, tcpa = closest_approach(own, v_own, target, v_target)
    times = torch.linspace(-400.0, 400.0, 400_001, dtype=torch.float64)  # 2e-3 apart
    for i in range(len(own)):
        gap = (target[i] - own[i]) + (v_target[i] - v_own[i]) * times[:, None]
        distance = torch.linalg.vector_norm(gap, dim=-1)
        k = int(distance.argmin())
        assert float(dcpa[i]) == pytest.approx(float(distance[k]), abs=1e-4)
        assert float(tcpa[i]) == pytest.approx(float(times[k]), abs=2e-3)


def test_ships_that_move_alike_have_their_distance_as_dcpa():
    dcpa, tcpa = closest_approach(
        torch.tensor([[0.0, 0.0]]), torch.ones(1, 2), torch.tensor([[3.0, 4.0]]), torch.ones(1, 2)
    )
    assert float(dcpa[0]) == pytest.approx(5.0) and float(tcpa[0]) == 0.0


def test_the_cases_have_one_two_then_three_targets_and_no_two_are_alike():
    assert sorted(IMAZU_CASES) == list(range(1, 23))
    counts = {case: len(ships) for case, ships in IMAZU_CASES.items()}
    assert all(counts[c] == 1 for c in range(1, 5))
    assert all(counts[c] == 2 for c in range(5, 12))
    assert all(counts[c] == 3 for c in range(12, 23))
    shapes = [tuple(sorted(ships, key=repr)) for ships in IMAZU_CASES.values()]
    assert len(set(shapes)) == 22


@pytest.mark.parametrize("case", range(1, 23))
def test_unmanoeuvred_ships_all_meet_at_the_collision_point(case):
    cfg = PlacementConfig()
    placed = place_case(case, cfg)
    position = placed["start_cells"].clone()
    step = torch.stack([torch.cos(placed["course_rad"]), torch.sin(placed["course_rad"])], -1)
    step = step * placed["speed_ratio"][:, None]  # cells per step; the own ship sails 1
    point = torch.tensor(cfg.collision_point_cells, dtype=torch.float64)
    steps = int(cfg.own_distance_cells)
    for k in range(1, steps + 1):  # straight on, one step at a time
        position = position + step
        spread = torch.linalg.vector_norm(position - point, dim=-1).max()
        if k < steps:
            assert float(spread) > 0.25  # not all there before
    assert float(spread) < 1e-9  # all there at once
    assert bool(((placed["start_cells"] >= 0) & (placed["start_cells"] <= 320)).all())


def test_overtaken_ships_are_slower_and_ahead():
    for case, ships in IMAZU_CASES.items():
        placed = place_case(case, PlacementConfig())
        for i, ship in enumerate(ships, start=1):
            if ship.speed_ratio < 1.0:
                assert ship.compass_course_deg == 0
                assert float(placed["start_cells"][i, 1]) > float(placed["start_cells"][0, 1])


def test_docs_table_is_what_the_code_encodes_and_classifies():
    block = re.search(r"<!-- imazu -->\n(.*?)<!-- /imazu -->", DOCS.read_text(), re.S)
    rows = [line for line in block.group(1).splitlines() if re.match(r"\| \d", line)]
    assert len(rows) == 22
    for row in rows:
        case_text, courses_text, encounters_text = (c.strip() for c in row.strip("|").split("|"))
        case = int(case_text)
        ships = IMAZU_CASES[case]
        listed = [re.match(r"(\d+)(?: \(([\d.]+)\))?", c.strip()) for c in courses_text.split(",")]
        assert [float(m.group(1)) for m in listed] == [s.compass_course_deg for s in ships]
        assert [float(m.group(2) or 1.0) for m in listed] == [s.speed_ratio for s in ships]
        placed = place_case(case, PlacementConfig())
        n = len(ships)
        codes = classify(
            placed["start_cells"][:1].expand(n, 2),
            placed["course_rad"][:1].expand(n),
            placed["start_cells"][1:],
            placed["course_rad"][1:],
            EncounterConfig(),
        )
        assert [Encounter(int(c)).name for c in codes] == encounters_text.split(", ")


def test_compass_courses_turn_into_world_headings():
    assert compass_to_world_rad(0.0) == pytest.approx(math.pi / 2)  # north
    assert compass_to_world_rad(90.0) == pytest.approx(0.0)  # east
    assert compass_to_world_rad(270.0) == pytest.approx(-math.pi)  # west


def test_an_unknown_case_is_one_line():
    with pytest.raises(UsvConfigError, match=r"^scenario.case: 23 is not an Imazu case"):
        place_case(23, PlacementConfig())

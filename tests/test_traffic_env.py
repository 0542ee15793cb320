"""Target ships in the env: Imazu scenarios that meet where they should, random encounters with
the drawn DCPA and TCPA, beams that see ships (brute-force march), a vessel collision that ends
the episode and counts, the give-way option and the traffic observation parts."""

from __future__ import annotations

import math

import pytest
import torch

from usv_rl import compose, make_env
from usv_rl.encounters import IMAZU_CASES, Encounter, closest_approach
from usv_rl.env import EnvConfig, USVEnv
from usv_rl.errors import UsvConfigError
from usv_rl.maps import Map
from usv_rl.rewards import RewardConfig
from usv_rl.traffic import (
    EncounterKind,
    GiveWayConfig,
    RandomEncounterConfig,
    RouteConfig,
    TrafficConfig,
    advance,
    beam_directions,
    encounter_codes,
    random_ships,
)

OPEN = Map((320, 320), 5.0, (160.0, 40.0), (160.0, 280.0), (), name="open")
STRAIGHT = torch.zeros(1, 2)  # steer 0: straight on at full speed


def env_of(traffic: TrafficConfig, boats: int = 1, maps=(OPEN,), **env) -> USVEnv:
    return USVEnv(list(maps), EnvConfig(**env), RewardConfig(), batch_size=boats,
                  traffic_cfg=traffic)  # fmt: skip


@pytest.mark.parametrize("case", sorted(IMAZU_CASES))
def test_every_scenario_file_places_ships_that_meet_at_its_collision_point(case):
    """Sailed forward (not back-traced) for the time the own ship needs to reach the point
    120 cells ahead, every target ship of +scenario=imazu_NN is there too."""
    cfg = compose([f"+scenario=imazu_{case:02d}", "map.pool_size=1"])
    env = make_env(cfg, batch_size=1)
    td = env.reset()
    base = env.base_env
    mask = td["ship_mask"][0]
    assert int(mask.sum()) == len(IMAZU_CASES[case])
    steps = cfg.traffic.own_distance_cells / base.own_speed_cells
    point = torch.tensor([160.0, 160.0])  # open_water: 120 cells north of the start
    own = td["position"][0] + steps * base.own_speed_cells * torch.tensor([0.0, 1.0])
    torch.testing.assert_close(own, point)
    ships = advance(td["ship_position"], td["ship_course"], td["ship_speed"], steps)[0]
    torch.testing.assert_close(ships[mask], point.expand(int(mask.sum()), 2), atol=1e-3, rtol=0)
    # the env moves them as `advance` does
    nxt = env.step(td.set("action", STRAIGHT))["next"]
    moved = advance(td["ship_position"], td["ship_course"], td["ship_speed"])
    torch.testing.assert_close(nxt["ship_position"][0][mask], moved[0][mask])


def test_a_case_is_turned_to_the_boats_heading():
    """Laid out from a boat heading east, case 2 (a target crossing from starboard) keeps its
    geometry: the target starts to the south-east and heads north."""
    east = Map((320, 320), 5.0, (40.0, 160.0), (300.0, 160.0), (), name="east")
    env = env_of(TrafficConfig(mode="imazu", case=2), maps=(east,))
    td = env.reset()
    start = td["ship_position"][0, 0]
    torch.testing.assert_close(start, torch.tensor([160.0, 40.0]), atol=1e-4, rtol=0)
    assert float(td["ship_course"][0, 0]) == pytest.approx(math.pi / 2, abs=1e-5)  # north


def test_a_head_on_collision_ends_the_episode_and_counts_as_a_collision():
    env = env_of(TrafficConfig(mode="imazu", case=1))  # head-on, meeting after 24 steps
    td = env.reset()
    steps = 0
    while not bool(td["done"]) and steps < 40:
        td = env.step(td.set("action", STRAIGHT))["next"]
        steps += 1
    # closing at 10 cells a step, 240 cells apart: within the 4-cell radius during step 24
    assert steps == 24
    assert bool(td["terminated"]) and int(td["vessel_collisions"]) == 1
    assert int(td["collisions"]) == 1 and not bool(td["success"])
    assert float(td["separation_min"][0, 0]) == pytest.approx(0.0, abs=1e-4)
    assert float(td["reward_terms", "collision"]) < 0


def test_a_vessel_collision_ends_the_episode_even_when_rectangles_only_block():
    env = env_of(TrafficConfig(mode="imazu", case=1), collision="block")
    td = env.reset()
    for _ in range(30):
        td = env.step(td.set("action", STRAIGHT))["next"]
        if bool(td["done"]):
            break
    assert bool(td["terminated"]) and int(td["vessel_collisions"]) == 1


def test_a_miss_is_no_collision_and_its_least_separation_is_the_miss_distance():
    """Case 1 with the target shifted 6 cells east: head-on, passing starboard to starboard at
    6 cells, more than the 4-cell radius."""
    env = env_of(TrafficConfig(mode="imazu", case=1))
    td = env.reset()
    env._ships.position = env._ships.position + torch.tensor([6.0, 0.0])
    for _ in range(40):
        td = env.step(td.set("action", STRAIGHT))["next"]
    assert int(td["vessel_collisions"]) == 0 and int(td["collisions"]) == 0
    assert float(td["separation_min"][0, 0]) == pytest.approx(6.0, abs=1e-4)


def marched(origin, direction, centers, radius, max_range, step=1e-3):
    t = torch.arange(0.0, max_range + step, step, dtype=torch.float64)
    points = origin.double() + t[:, None] * direction.double()
    inside = torch.zeros(len(t), dtype=torch.bool)
    for c in centers:
        inside |= torch.linalg.vector_norm(points - c.double(), dim=-1) <= radius
    return float(t[inside.nonzero()[0, 0]]) if bool(inside.any()) else max_range


@pytest.mark.parametrize("rays_per_beam", [1, 3])
def test_the_beams_see_the_ships_and_the_rectangles_as_a_brute_force_march_does(rays_per_beam):
    """Each beam: the least over its rays (``env.rays_per_beam``, spread across its sector) of
    the marched range to a ship disc, and the rectangles' range as the env without ships reads
    it."""
    rect = (100.0, 120.0, 120.0, 140.0)  # west of the track
    walled = Map((320, 320), 5.0, (160.0, 40.0), (160.0, 280.0), (rect,), name="walled")
    cfg = TrafficConfig(mode="imazu", case=5)
    env = env_of(cfg, maps=(walled,), rays_per_beam=rays_per_beam)
    ships_td = env.reset()
    calm = env_of(TrafficConfig(), maps=(walled,), rays_per_beam=rays_per_beam)
    calm_td = calm.reset()  # the rectangles alone
    for _ in range(18):  # the ships come within the 60-cell range
        ships_td = env.step(ships_td.set("action", STRAIGHT))["next"]
        calm_td = calm.step(calm_td.set("action", STRAIGHT))["next"]
    origin, heading = ships_td["position"][0], ships_td["heading"][:1]
    spacing = 2 * math.pi / (16 * rays_per_beam)
    offsets = [(k - (rays_per_beam - 1) / 2) * spacing for k in range(rays_per_beam)]
    directions = [beam_directions(heading + offset, 16)[0] for offset in offsets]
    centers = ships_td["ship_position"][0][ships_td["ship_mask"][0]]
    seen = 0
    for j in range(16):
        to_ship = min(marched(origin, d[j], centers, cfg.radius_cells, 60.0) for d in directions)
        want = min(to_ship, float(calm_td["ranges"][0, j]))
        assert float(ships_td["ranges"][0, j]) == pytest.approx(want, abs=2e-3)
        seen += to_ship < float(calm_td["ranges"][0, j])
    assert seen >= 2  # some beams see a ship first


def test_beam_speed_is_the_hit_ships_speed_along_the_beam():
    observation = [*EnvConfig().observation, "beam_speed"]
    # head-on: dead ahead, coming at us
    env = env_of(TrafficConfig(mode="imazu", case=1), observation=observation)
    td = env.reset()
    for _ in range(20):  # 40 cells apart after 20 steps: within range
        td = env.step(td.set("action", STRAIGHT))["next"]
    assert float(td["beam_speed"][0, 0]) == pytest.approx(-5.0, abs=1e-5)  # closing at 5/step
    assert (td["beam_speed"][0, 1:].abs() < 1e-6).all()
    assert "beam_speed" not in env_of(TrafficConfig(mode="imazu", case=1)).reset().keys()  # noqa: SIM118


def test_a_sector_beam_reports_the_speed_of_a_ship_only_an_off_centre_ray_hits():
    """Head-on, the ship moved one cell more than its radius east of the own track: beam 0's
    centre ray misses it, its -7.5 deg ray (rays_per_beam=3) hits it. The beam then reads the
    ship's speed along the beam, -5 cells a step, as a point beam on the ship would."""
    observation = [*EnvConfig().observation, "beam_speed"]
    cfg = TrafficConfig(mode="imazu", case=1)
    reads = {}
    for per_beam in (1, 3):
        env = env_of(cfg, observation=observation, rays_per_beam=per_beam)
        td = env.reset()
        for _ in range(20):
            td = env.step(td.set("action", STRAIGHT))["next"]
        gap = float(env._ships.position[0, 0, 1] - td["position"][0, 1])  # north of us
        lateral = cfg.radius_cells + 1.0
        assert abs((gap - 10.0) * math.tan(math.radians(7.5)) - lateral) < cfg.radius_cells
        env._ships.position = env._ships.position + torch.tensor([lateral, 0.0])
        td = env.step(td.set("action", STRAIGHT))["next"]
        reads[per_beam] = (float(td["ranges"][0, 0]), float(td["beam_speed"][0, 0]))
    assert reads[1] == (60.0, 0.0)  # the point beam misses it
    assert reads[3][0] < 60.0 and reads[3][1] == pytest.approx(-5.0, abs=1e-4)


@pytest.mark.parametrize("kind", list(EncounterKind))
def test_random_encounters_have_the_drawn_kind_dcpa_and_tcpa(kind):
    cfg = TrafficConfig(mode="random", n_ships=3, random=RandomEncounterConfig(kinds=[kind]))
    n = 64
    g = torch.Generator().manual_seed(1)
    start = torch.rand(n, 2, generator=g, dtype=torch.float64) * 320
    heading = torch.rand(n, generator=g, dtype=torch.float64) * 2 * math.pi
    ships, _ = random_ships(cfg, start, heading, 5.0, torch.Generator().manual_seed(2))
    own_velocity = 5.0 * torch.stack([heading.cos(), heading.sin()], -1)
    velocity = ships.velocity()
    for s in range(3):
        dcpa, tcpa = closest_approach(start, own_velocity, ships.position[:, s], velocity[:, s])
        assert ((tcpa >= 20 - 1e-6) & (tcpa <= 50 + 1e-6)).all()
        assert ((dcpa >= -1e-6) & (dcpa <= 6 + 1e-6)).all()
    codes = encounter_codes(start, heading, ships, cfg.encounter)
    expected = {
        EncounterKind.head_on: Encounter.head_on,
        EncounterKind.overtaking: Encounter.overtaking,
        EncounterKind.crossing_give_way: Encounter.crossing_give_way,
        EncounterKind.crossing_stand_on: Encounter.crossing_stand_on,
    }[kind]
    assert (codes == expected).all(), codes.unique()
    assert ships.mask[:, 0].all() and (ships.mask.sum(1) >= 1).all()


def test_random_encounters_are_seeded_and_redrawn_per_episode():
    cfg = compose(["traffic=random", "map=random", "map.pool_size=1"])  # resample=per_episode
    first = make_env(cfg, batch_size=4, seed=3).reset()["ship_position"]
    again = make_env(cfg, batch_size=4, seed=3).reset()["ship_position"]
    other = make_env(cfg, batch_size=4, seed=4).reset()["ship_position"]
    torch.testing.assert_close(first, again)
    assert not torch.allclose(first, other)
    env = make_env(cfg, batch_size=4, seed=3)
    td = env.reset()
    reset = torch.tensor([True, False, True, False])
    td2 = env.reset(td.clone().set("_reset", reset[:, None]))
    assert not torch.allclose(td2["ship_position"][reset], td["ship_position"][reset])
    torch.testing.assert_close(td2["ship_position"][~reset], td["ship_position"][~reset])


def test_with_fixed_maps_each_boat_keeps_its_encounter():
    cfg = compose(["traffic=random", "map.pool_size=1"])  # the paper map, resample=fixed
    env = make_env(cfg, batch_size=4, seed=3)
    td = env.reset()
    for _ in range(3):
        td = env.step(td.set("action", torch.zeros(4, 2)))["next"]
    again = env.reset(td.clone().set("_reset", torch.ones(4, 1, dtype=torch.bool)))
    torch.testing.assert_close(again["ship_position"], env.reset()["ship_position"])
    assert not torch.allclose(again["ship_position"][0], again["ship_position"][1])


def test_ships_sail_with_the_3dof_model_too():
    """In the 3-DOF model a ship of speed ratio 1 makes the own ship's full speed per step:
    2.5 m/s for 10 s over 5 m cells = 5 cells."""
    cfg = compose(["+scenario=imazu_01", "env=fossen3dof", "env.speed_control=true"])
    env = make_env(cfg, batch_size=1)
    td = env.reset()
    assert float(td["ship_speed"][0, 0]) == pytest.approx(5.0)
    for _ in range(60):
        td = env.step(td.set("action", torch.tensor([[0.0, 1.0]])))["next"]
        if bool(td["done"]):
            break
    assert int(td["vessel_collisions"]) == 1 and bool(td["terminated"])


def test_a_give_way_target_turns_to_starboard_once():
    """Case 1 head-on: the target is the give-way vessel too; with give_way on it turns 30 deg
    to starboard when the ships would meet within 20 steps, and the ships miss."""
    turning = TrafficConfig(mode="imazu", case=1, give_way=GiveWayConfig(enabled=True))
    env = env_of(turning)
    td = env.reset()
    course0 = float(td["ship_course"][0, 0])  # south
    courses = []
    for _ in range(40):
        td = env.step(td.set("action", STRAIGHT))["next"]
        courses.append(float(td["ship_course"][0, 0]))
    turned = [c for c in courses if abs(c - course0) > 1e-6]
    assert turned and all(c == pytest.approx(course0 - math.radians(30)) for c in turned)
    assert int(td["vessel_collisions"]) == 0


def test_the_nearest_ships_part_lists_the_riskiest_first():
    cfg = compose(
        [
            "+scenario=imazu_05",  # head-on (collision course) and a crossing from starboard
            "env.observation=[position,yaw_to_goal,ranges,nearest_ships]",
            "traffic.nearest_ships=3",
        ]
    )
    env = make_env(cfg, batch_size=1)
    td = env.reset()
    assert td["observation"].shape == (1, 2 + 1 + 16 + 7 * 3)
    rows = td["observation"][0, 19:].reshape(3, 7)
    assert rows[:2, 0].tolist() == [1.0, 1.0] and rows[2].abs().sum() == 0  # 2 ships, a pad
    listed = td["nearest_ships"][0]
    # both are on collision courses (DCPA 0); the head-on one is 240 cells away, the crossing
    # one 120 * sqrt(2): ties in risk break by nothing, so check the features instead
    assert listed[:2, 4].abs().max() < 1e-3  # DCPA
    assert sorted(listed[:2, 5].tolist()) == pytest.approx([24.0, 24.0], abs=1e-3)  # TCPA


def test_ship_parts_of_the_observation_need_traffic():
    cfg = compose(["env.observation=[position,ranges,beam_speed]"])
    with pytest.raises(UsvConfigError, match=r"env.observation: \['beam_speed'\] need target"):
        make_env(cfg)


def test_an_imazu_traffic_without_a_case_is_one_line():
    with pytest.raises(UsvConfigError, match="traffic.case: None"):
        compose(["traffic.mode=imazu"])
    with pytest.raises(UsvConfigError, match="traffic.n_ships: 2 is fewer than the 3 ships"):
        compose(["+scenario=imazu_15", "traffic.n_ships=2"])


def test_a_route_turns_a_ship_at_its_waypoint_by_hand():
    """legs=2, a 90 deg turn to port after 10 steps: case 2's target, from (280, 160) heading
    west at 5 cells a step, is at (230, 160) after 10 steps; turned to port (south) it is at
    (230, 140) 4 steps later."""
    route = RouteConfig(legs=2, leg_steps=10.0, turn_deg=[90.0, 90.0])
    env = env_of(TrafficConfig(mode="imazu", case=2, route=route))
    td = env.reset()
    torch.testing.assert_close(td["ship_position"][0, 0], torch.tensor([280.0, 160.0]))
    far = torch.tensor([[1.0, 1.0]])  # steer hard to port, away from the ship
    for _ in range(10):
        td = env.step(td.set("action", far))["next"]
    torch.testing.assert_close(td["ship_position"][0, 0], torch.tensor([230.0, 160.0]))
    for _ in range(4):
        td = env.step(td.set("action", far))["next"]
    torch.testing.assert_close(
        td["ship_position"][0, 0], torch.tensor([230.0, 140.0]), atol=1e-4, rtol=0
    )
    assert float(td["ship_course"][0, 0]) == pytest.approx(-math.pi / 2, abs=1e-5)


def test_the_open_water_map_file_is_the_map_the_imazu_sets_build():
    from usv_rl.map_config import map_from_config
    from usv_rl.traffic import open_water_map

    cfg = compose(["map=open_water"])
    built = open_water_map((320, 320), 5.0, cfg.traffic.own_distance_cells, "open_water")
    assert map_from_config(cfg.map) == built
    with pytest.raises(UsvConfigError, match="traffic.own_distance_cells: 200 does not fit"):
        open_water_map((320, 320), 5.0, 200.0, "x")


def test_the_imazu_experiment_adds_every_case_as_an_evaluation_set():
    from usv_rl.evaluation import evaluation_sets

    cfg = compose(["+experiment=imazu", "map.pool_size=4", "budget.eval_maps=2"])
    sets = evaluation_sets(cfg)
    names = [name for name in sets if name.startswith("imazu_")]
    assert names == [f"imazu_{case:02d}" for case in range(1, 23)]
    maps, set_cfg = sets["imazu_07"]
    assert len(maps) == cfg.budget.eval_episodes and not maps[0].obstacles
    assert (set_cfg.traffic.mode, set_cfg.traffic.case) == ("imazu", 7)
    assert set_cfg.env.start_jitter_cells == cfg.budget.eval_start_jitter_cells

"""Shortest routes to the goal (usv_rl.routes) against hand values and the exact planner, and the
reward's ``distance_measure=shortest_route`` and ``yaw_reference=route`` against those routes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from usv_rl import compose
from usv_rl.env import EnvConfig, USVEnv
from usv_rl.geometry import rects_by_side
from usv_rl.map_config import RandomMapParams, map_pool, random_map
from usv_rl.maps import Map, stack_obstacles
from usv_rl.planners.visibility import shortest_path, shortest_path_length_m
from usv_rl.rewards import RewardConfig
from usv_rl.routes import CORNER_OFFSET_CELLS, route_and_first_node, route_distance, route_tables

ROUTE_REWARD = RewardConfig(distance_measure="shortest_route")
ROUTE_YAW_REWARD = RewardConfig(yaw_reference="route")


def a_map(start, goal, obstacles=(), heading_deg=0.0) -> Map:
    return Map((320, 320), 5.0, start, goal, tuple(obstacles), heading_deg, "test")


def routes(m: Map, points: list[tuple[float, float]]) -> list[float]:
    """route_distance of each point on map m."""
    nodes, cost = route_tables([m])
    rects, mask = stack_obstacles([m])
    n = len(points)
    sides, padding = rects_by_side(rects.expand(n, -1, -1), mask.expand(n, -1))
    p = torch.tensor(points, dtype=torch.float32)
    return route_distance(p, nodes.expand(n, -1, -1), cost.expand(n, -1), sides, padding).tolist()


def test_open_water_route_is_the_straight_line():
    m = a_map((10.0, 10.0), (250.0, 50.0), [(100, 200, 120, 220)])  # the box is off the line
    got = routes(m, [(10.0, 10.0), (200.0, 40.0), (250.0, 50.0)])
    assert got == pytest.approx([math.hypot(240, 40), math.hypot(50, 10), 0.0], abs=1e-3)


def test_route_round_one_box_by_hand():
    """From (30, 50) to (70, 50) past the box [40, 40, 60, 60]: to a corner, along a side, on."""
    m = a_map((30.0, 50.0), (70.0, 50.0), [(40, 40, 60, 60)])
    (got,) = routes(m, [(30.0, 50.0)])
    assert got == pytest.approx(2 * math.hypot(10, 10) + 20, abs=4 * CORNER_OFFSET_CELLS)


def test_walled_off_point_and_point_inside_are_inf():
    wall = [(100, 0, 110, 320)]  # from border to border
    m = a_map((50.0, 50.0), (200.0, 50.0), wall)
    behind, inside = routes(m, [(50.0, 50.0), (105.0, 50.0)])
    assert math.isinf(behind) and math.isinf(inside)


@pytest.mark.parametrize("seed", range(6))
def test_route_from_the_start_matches_the_exact_planner(seed):
    """The start's route on random maps against the visibility-graph planner at clearance 0."""
    params = RandomMapParams()
    m = random_map(np.random.default_rng(seed), params, size=(320, 320), cell_size_m=5.0,
                   clearance_cells=1.0)  # fmt: skip
    (got,) = routes(m, [m.start])
    exact = shortest_path_length_m(m, clearance=0.0) / m.cell_size_m
    assert got == pytest.approx(exact, rel=1e-5, abs=0.02)


def test_shortest_route_distance_term_by_the_planner():
    """One step of the env: the distance term is the change of the planner's exact route length
    over the step (cells), on the paper map, where the straight line runs through obstacles."""
    cfg = compose()
    (paper,) = map_pool(cfg.map, 1, cfg.map.seed)
    env = USVEnv([paper], EnvConfig(), ROUTE_REWARD)
    td = env.reset()
    td["action"] = torch.tensor([[0.0, 1.0]])
    out = env.step(td)["next"]
    x, y = out["position"][0].tolist()
    before = shortest_path_length_m(paper, 0.0) / 5.0
    after = shortest_path_length_m(dataclasses.replace(paper, start=(x, y)), 0.0) / 5.0
    step_cells = EnvConfig().kinematic.step_cells
    straight = (math.dist(paper.start, paper.goal) - math.dist((x, y), paper.goal)) / step_cells
    got = out["reward_terms", "distance"].item()
    assert got == pytest.approx((before - after) / step_cells, abs=1e-3)
    assert abs(got - straight) > 0.05  # the two measures differ here


def test_shortest_route_falls_back_to_the_straight_line_when_walled_off():
    """A start with no route to the goal: the term is the straight line's, not inf or NaN."""
    m = a_map((50.0, 50.0), (200.0, 50.0), [(100, 0, 110, 320)])
    env = USVEnv([m], EnvConfig(), ROUTE_REWARD)
    td = env.reset()
    td["action"] = torch.tensor([[0.0, 1.0]])
    out = env.step(td)["next"]
    assert out["reward_terms", "distance"].item() == pytest.approx(1.0, abs=1e-4)


def test_boats_on_maps_with_different_obstacle_counts_get_their_own_maps_routes():
    """A batch of boats on maps of 0, 1 and 3 obstacles (padded tables): each boat's route is
    what its map alone gives, and the hand value where there is one."""
    goal = (70.0, 50.0)
    maps = [
        a_map((30.0, 50.0), goal),
        a_map((30.0, 50.0), goal, [(40, 40, 60, 60)]),
        a_map((30.0, 50.0), goal, [(40, 40, 60, 60), (200, 200, 210, 210), (5, 300, 9, 310)]),
    ]
    nodes, cost = route_tables(maps)
    rects, mask = stack_obstacles(maps)
    sides, padding = rects_by_side(rects, mask)
    points = torch.tensor([[30.0, 50.0]] * 3)
    got = route_distance(points, nodes, cost, sides, padding).tolist()
    alone = [routes(m, [(30.0, 50.0)])[0] for m in maps]
    assert got == pytest.approx(alone, abs=1e-4)
    assert got[0] == pytest.approx(40.0, abs=1e-4)
    assert got[1] == got[2] == pytest.approx(2 * math.hypot(10, 10) + 20, abs=4e-3)


def test_a_step_into_an_obstacle_under_terminate_pays_no_progress():
    """Under env.collision=terminate a boat may end inside an obstacle, where no route exists:
    the colliding step's distance term is 0, not the straight line's progress."""
    m = a_map((30.0, 50.0), (70.0, 50.0), [(33, 40, 60, 60)])  # 3 cells ahead, 5-cell step
    env = USVEnv([m], EnvConfig(collision="terminate"), ROUTE_REWARD)
    td = env.reset()
    td["action"] = torch.tensor([[0.0, 1.0]])
    out = env.step(td)["next"]
    assert out["collisions"].item() == 1 and out["terminated"].item()
    assert out["reward_terms", "distance"].item() == 0.0
    straight = USVEnv([m], EnvConfig(collision="terminate"), RewardConfig())
    td = straight.reset()
    td["action"] = torch.tensor([[0.0, 1.0]])
    assert straight.step(td)["next", "reward_terms", "distance"].item() == pytest.approx(1.0)


def first_nodes(m: Map, points: list[tuple[float, float]]) -> list[list[float]]:
    """route_and_first_node's first node of each point on map m."""
    nodes, cost = route_tables([m])
    rects, mask = stack_obstacles([m])
    n = len(points)
    sides, padding = rects_by_side(rects.expand(n, -1, -1), mask.expand(n, -1))
    p = torch.tensor(points, dtype=torch.float32)
    _, first = route_and_first_node(p, nodes.expand(n, -1, -1), cost.expand(n, -1), sides, padding)
    return first.tolist()


@pytest.mark.parametrize("seed", range(6))
def test_first_node_is_the_exact_planners_first_waypoint(seed):
    """On random maps the route's first node from the start is the second vertex of the
    visibility-graph planner's shortest path at clearance 0 (the goal where it is in sight)."""
    m = random_map(np.random.default_rng(seed), RandomMapParams(), size=(320, 320),
                   cell_size_m=5.0, clearance_cells=1.0)  # fmt: skip
    path = shortest_path(m, clearance=0.0)
    (got,) = first_nodes(m, [m.start])
    assert got == pytest.approx(path[1].tolist(), abs=2 * CORNER_OFFSET_CELLS)


def test_first_node_is_the_goal_in_sight_and_where_walled_off():
    in_sight = a_map((10.0, 10.0), (250.0, 50.0), [(100, 200, 120, 220)])
    assert first_nodes(in_sight, [(10.0, 10.0)]) == [[250.0, 50.0]]
    walled = a_map((50.0, 50.0), (200.0, 50.0), [(100, 0, 110, 320)])
    assert first_nodes(walled, [(50.0, 50.0)]) == [[200.0, 50.0]]


def yaw_term_after_one_straight_step(m: Map, reward: RewardConfig) -> tuple[float, list[float]]:
    env = USVEnv([m], EnvConfig(), reward)
    td = env.reset()
    td["action"] = torch.tensor([[0.0, 1.0]])  # no rudder: the heading stays
    out = env.step(td)["next"]
    assert out["collisions"].item() == 0
    return out["reward_terms", "yaw"].item(), out["position"][0].tolist()


def test_route_yaw_is_to_the_corner_the_route_rounds_first_by_hand():
    """Start (30, 50), goal (70, 50), box [40, 45, 60, 60] in between: the shortest route rounds
    the corner (40, 45) first. A boat heading straight for that corner pays no yaw term under
    yaw_reference=route, and 0.5 (cos alpha - 1) with alpha its angle off the goal's bearing under
    the paper's reference."""
    heading_deg = math.degrees(math.atan2(-5.0, 10.0))
    m = a_map((30.0, 50.0), (70.0, 50.0), [(40, 45, 60, 60)], heading_deg)
    route_term, (x, y) = yaw_term_after_one_straight_step(m, ROUTE_YAW_REWARD)
    assert route_term == pytest.approx(0.0, abs=1e-6)
    goal_term, _ = yaw_term_after_one_straight_step(m, RewardConfig())
    alpha = math.atan2(50.0 - y, 70.0 - x) - math.radians(heading_deg)
    assert goal_term == pytest.approx(0.5 * (math.cos(alpha) - 1.0), abs=1e-5)
    assert goal_term < -0.05  # the two references differ here


def test_route_yaw_is_the_paper_yaw_where_the_goal_is_in_sight():
    m = a_map((30.0, 50.0), (250.0, 90.0), [(100, 200, 120, 220)], heading_deg=30.0)
    route_term, _ = yaw_term_after_one_straight_step(m, ROUTE_YAW_REWARD)
    goal_term, _ = yaw_term_after_one_straight_step(m, RewardConfig())
    assert route_term == pytest.approx(goal_term, abs=1e-6) and goal_term < -0.01

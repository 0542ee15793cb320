"""LOS follower and ``usv-plan``: plans sailed in the env and scored by the shared metric code."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import run_in_process

from usv_rl import compose, make_env
from usv_rl.env import DISCRETE5_STEER
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import EVAL_KEYS, run_episodes
from usv_rl.maps import Map
from usv_rl.planners.follower import FollowerConfig, LOSFollower, max_turn_deg
from usv_rl.planners.sailing import plan_and_sail, planning_maps

REPO = Path(__file__).resolve().parent.parent
# Hand-made L: 130 cells east, then 130 cells north (length 260 cells = 1300 m).
L_PATH = np.array([[20.0, 20.0], [150.0, 20.0], [150.0, 150.0]])
L_LENGTH_M = 260 * 5.0
# Room with its door closed: the goal at (50, 24) is walled in on all four sides.
WALLED_IN = {
    "name": "walled",
    "size": [64, 48],
    "cell_size_m": 5.0,
    "start": [5.0, 5.0],
    "goal": [50.0, 24.0],
    "obstacles": [[44, 18, 56, 20], [44, 28, 56, 30], [44, 18, 46, 30], [54, 18, 56, 30]],
}


def open_map(start, goal, heading_deg=0.0) -> Map:
    return Map(
        size=(200, 200),
        cell_size_m=5.0,
        start=tuple(start),
        goal=tuple(goal),
        obstacles=(),
        start_heading_deg=heading_deg,
        name="open",
    )


def door_map() -> Map:
    """A wall with a 4-cell door: open at clearance 1, shut at clearance 2 and more."""
    return Map(
        size=(100, 60),
        cell_size_m=5.0,
        start=(10.0, 30.0),
        goal=(90.0, 30.0),
        obstacles=((45.0, 0.0, 55.0, 28.0), (45.0, 32.0, 55.0, 60.0)),
    )


def sail(paths, maps, overrides=()):
    cfg = compose(list(overrides))
    env = make_env(cfg, batch_size=len(maps), maps=maps)
    discrete = DISCRETE5_STEER if cfg.env.action_space == "discrete5" else None
    follower = LOSFollower(paths, FollowerConfig(), max_turn_deg(cfg.env), discrete_steer=discrete)
    return run_episodes(env, follower), follower, env


def test_follower_sails_l_path_on_open_map():
    m = open_map(L_PATH[0], L_PATH[-1])
    result, _, _ = sail([L_PATH], [m])
    assert bool(result["success"][0])
    assert int(result["collisions"][0]) == 0
    # Within 10% of the L's length (the goal radius of 5 cells and the cut corner shorten it).
    assert abs(result["path_length_m"][0] - L_LENGTH_M) <= 0.1 * L_LENGTH_M
    assert int(result["turns"][0]) <= 2  # one 90-degree corner
    # The boat stays on the L except at the corner, where it cannot leave it by more than the
    # radius of its tightest turn (30 degrees per 5-cell step).
    track = result["trajectories"][0]
    east = np.hypot(np.clip(track[:, 0], 20, 150) - track[:, 0], track[:, 1] - 20)
    north = np.hypot(track[:, 0] - 150, np.clip(track[:, 1], 20, 150) - track[:, 1])
    off_path = np.minimum(east, north)
    assert off_path.max() < 5.0 / (2 * math.sin(math.radians(15.0)))
    assert np.median(off_path) < 0.5


def test_follower_batches_paths_of_different_lengths_and_restarts():
    paths = [
        L_PATH,
        np.array([[20.0, 100.0], [180.0, 100.0]]),  # straight east
        np.array([[180.0, 180.0], [100.0, 180.0], [100.0, 100.0], [30.0, 30.0]]),
    ]
    headings = (0.0, 0.0, 180.0)
    maps = [open_map(p[0], p[-1], heading_deg=h) for p, h in zip(paths, headings, strict=True)]
    first, follower, env = sail(paths, maps)
    assert first["success"].all() and (first["collisions"] == 0).all()
    assert follower.waypoints.shape == (3, 4, 2)
    # The straight run: 160 cells minus the 5-cell goal radius, in 5-cell steps, no turns.
    assert first["steps"][1] == math.ceil((160 - 5) / 5)
    assert first["turns"][1] == 0
    # A second episode starts from the first segment again (is_init resets the progress).
    again = run_episodes(env, follower)
    np.testing.assert_array_equal(again["steps"], first["steps"])
    np.testing.assert_allclose(again["path_length_m"], first["path_length_m"])


def test_follower_discrete_actions():
    m = open_map(L_PATH[0], L_PATH[-1])
    result, follower, _ = sail([L_PATH], [m], ["env=discrete5"])
    assert bool(result["success"][0]) and int(result["collisions"][0]) == 0
    td = follower(make_env(compose(["env=discrete5"]), maps=[m]).reset())
    assert td["action"].dtype == torch.int64 and td["action"].shape == (1,)


def test_follower_config_follows_env_and_validates():
    cfg = compose(["env=fossen3dof", "env.fossen.max_turn_deg=20"])
    assert max_turn_deg(cfg.env) == 20.0
    assert max_turn_deg(compose().env) == 30.0
    assert compose(["planner.follower.lookahead_cells=7"], "plan").planner.follower == {
        "lookahead_cells": 7.0,
        "acceptance_cells": 2.0,
        "guidance": "ilos",
        "integral_gain": 0.25,
        "hold_above_steer": 0.5,
        "slow_from_deg": None,
        "slowest_at_deg": 90.0,
    }
    with pytest.raises(UsvConfigError, match=r"^planner.follower.lookahead_cells: 0.0 must be"):
        FollowerConfig(lookahead_cells=0.0)
    with pytest.raises(UsvConfigError, match=r"^planner.follower.integral_gain: 2.0 must be"):
        FollowerConfig(integral_gain=2.0)
    with pytest.raises(UsvConfigError, match=r"planner.follower.guidance"):
        compose(["planner.follower.guidance=pid"], "plan")
    with pytest.raises(UsvConfigError, match=r"paths\[0\]"):
        LOSFollower([np.zeros((0, 2))], FollowerConfig(), 30.0)
    with pytest.raises(UsvConfigError, match=r"^planner.follower.slow_from_deg: 90.0 must be <"):
        FollowerConfig(slow_from_deg=90.0, slowest_at_deg=90.0)


def test_the_follower_slows_as_the_aim_point_swings_off_the_bow():
    """Speed 1 up to slow_from_deg off the bow, -1 from slowest_at_deg, linear between."""
    leg = np.array([[0.0, 0.0], [10.0, 0.0]])
    off = LOSFollower([leg], FollowerConfig(), 30.0)
    slow = LOSFollower([leg], FollowerConfig(slow_from_deg=30.0, slowest_at_deg=90.0), 30.0)
    error_deg = torch.tensor([0.0, 20.0, 30.0, 45.0, 60.0, -75.0, 90.0, -150.0])
    want = torch.tensor([1.0, 1.0, 1.0, 0.5, 0.0, -0.5, -1.0, -1.0])
    torch.testing.assert_close(slow.speed(torch.deg2rad(error_deg)), want)
    torch.testing.assert_close(off.speed(torch.deg2rad(error_deg)), torch.ones(8))


def test_slowing_for_a_bend_turns_the_boat_on_a_tighter_circle():
    """East, then a right-angle bend north: with speed control the slowing follower overshoots
    the corner less than the full-speed one (a shorter step at the same turn per step)."""
    bend = np.array([[20.0, 40.0], [120.0, 40.0], [120.0, 190.0]])
    m = open_map(bend[0], bend[-1])
    cfg = compose(["env.speed_control=true"])
    overshoot = {}
    for name, config in {
        "full": FollowerConfig(),
        "slowing": FollowerConfig(slow_from_deg=30.0, slowest_at_deg=90.0),
    }.items():
        env = make_env(cfg, maps=[m])
        result = run_episodes(env, LOSFollower([bend], config, max_turn_deg(cfg.env)))
        assert bool(result["success"][0]) and int(result["collisions"][0]) == 0
        overshoot[name] = float(result["trajectories"][0][:, 0].max()) - 120.0
    assert overshoot["slowing"] < 0.75 * overshoot["full"], overshoot  # 1.06 against 1.83 cells


# A steady cross current on a straight leg: the calm 3-DOF model with only the current on.
CROSS_CURRENT = [
    "env=fossen3dof",
    "env.fossen.disturbances=true",
    "env.fossen.wave=false",
    "env.fossen.wind=false",
    "env.fossen.current_speed_mps=0.5",
    "env.fossen.current_toward_deg=90",  # toward +y: across the eastbound leg
]


@pytest.mark.parametrize("lookahead", [5.0, 8.0])
def test_ilos_removes_the_steady_offset_of_plain_los_under_a_cross_current(lookahead):
    # Plain LOS settles where the boat, pointing at the look-ahead point Delta ahead from an
    # offset y, crabs against the current: U sin(atan(y / Delta)) = c, so
    # y = Delta tan(asin(c / U)) with U = 2.5 m/s through the water and c = 0.5 m/s.
    expected_offset = lookahead * math.tan(math.asin(0.5 / 2.5))
    leg = np.array([[20.0, 100.0], [190.0, 100.0]])
    m = open_map(leg[0], leg[-1])
    cfg = compose(CROSS_CURRENT)
    offsets = {}
    for guidance in ("los", "ilos"):
        env = make_env(cfg, maps=[m])
        config = FollowerConfig(lookahead_cells=lookahead, guidance=guidance)
        result = run_episodes(env, LOSFollower([leg], config, max_turn_deg(cfg.env)))
        assert bool(result["success"][0])
        track = result["trajectories"][0]
        offsets[guidance] = track[-6:, 1] - 100.0  # the last 6 steps: 60 s of a steady leg
    np.testing.assert_allclose(offsets["los"], expected_offset, rtol=0.02)
    assert np.abs(offsets["ilos"]).max() < 0.05 * expected_offset


def test_ilos_integral_starts_at_zero_each_episode():
    leg = np.array([[20.0, 100.0], [190.0, 100.0]])
    env = make_env(compose(CROSS_CURRENT), maps=[open_map(leg[0], leg[-1])])
    follower = LOSFollower([leg], FollowerConfig(), max_turn_deg(env.env_cfg))
    first = run_episodes(env, follower)
    assert follower.integral.abs().sum() > 0  # the drift was integrated ...
    again = run_episodes(env, follower)  # ... and is_init resets it: the same episode again
    np.testing.assert_allclose(again["trajectories"][0], first["trajectories"][0], atol=1e-4)


def test_margin_is_planned_where_the_map_allows_it():
    # Through the 4-cell door only at clearance 1: margin 3 tries 4, 3 and 2 cells first.
    door = door_map()
    wall = Map(
        size=(100, 60),
        cell_size_m=5.0,
        start=(10.0, 30.0),
        goal=(90.0, 30.0),
        obstacles=((45.0, 0.0, 55.0, 40.0),),
    )
    cfg = compose(["map.clearance_cells=1", "planner.margin_cells=3"], "plan")
    record, _, paths = plan_and_sail(cfg, maps=[door, wall])
    assert record["planned_clearance_cells_per_map"] == [1.0, 4.0]
    # Around the wall's top end (y = 40) with 4 cells clear: the path's highest point.
    assert paths[1][:, 1].max() >= 44.0
    plain = compose(["map.clearance_cells=1", "planner.margin_cells=0"], "plan")
    _, _, plain_paths = plan_and_sail(plain, maps=[wall])
    assert plain_paths[0][:, 1].max() < 42.0


def test_astar_plan_on_paper_sails_without_collisions():
    record, per_boat, paths = plan_and_sail(compose(["map=paper"], "plan"))
    assert record["success_rate"] == 1.0
    assert record["collisions"] == 0.0
    planned = record["planned_length_m"]
    assert abs(record["path_length_m"] - planned) <= 0.1 * planned
    # The exact visibility-graph length is a lower bound of the 8-connected grid path.
    assert record["shortest_path_length_m"] <= planned
    assert record["planning_time_ms"] > 0
    np.testing.assert_allclose(paths[0][0], [20.0, 20.0])
    np.testing.assert_allclose(paths[0][-1], [300.0, 300.0])
    assert per_boat["trajectories"][0].shape[1] == 2


def test_plan_on_random_maps_one_boat_each():
    cfg = compose(["map=random", "planner=theta_star"], "plan")
    maps = planning_maps(cfg, episodes=3)
    record, per_boat, paths = plan_and_sail(cfg, maps=maps)
    assert record["algorithm"] == "theta_star"
    assert record["episodes"] == 3 and len(paths) == 3
    assert len(record["planning_time_ms_per_map"]) == 3
    assert record["planning_time_ms"] == float(np.median(record["planning_time_ms_per_map"]))
    starts = np.array([t[0] for t in per_boat["trajectories"]])
    np.testing.assert_allclose(starts, [m.start for m in maps], atol=1e-4)


def test_planner_unreachable_at_larger_clearance():
    # A 4-cell door: open at clearance 1, shut at clearance 3 (the planner's error path).
    door = door_map()
    plan_and_sail(compose(["planner.clearance_cells=1"], "plan"), maps=[door])
    with pytest.raises(UsvConfigError, match="unreachable"):
        plan_and_sail(compose(["planner.clearance_cells=3"], "plan"), maps=[door])


def test_cli_writes_eval_keys_and_picture(tmp_path, monkeypatch):
    assert run_in_process(monkeypatch, tmp_path, "plan", "map=paper", f"out={tmp_path}/p.json") == 0
    record = json.loads((tmp_path / "p.json").read_text())
    for key in (*EVAL_KEYS, "planning_time_ms", "planned_length_m", "shortest_path_length_m"):
        assert key in record
    assert record["algorithm"] == "astar" and record["map"] == "paper"
    assert (tmp_path / "p.png").stat().st_size > 0


def test_cli_unreachable_goal_is_one_line(tmp_path, monkeypatch, capsys):
    # Map loading checks reachability, so the walled-in goal fails before any planner runs.
    (tmp_path / "walled.json").write_text(json.dumps(WALLED_IN))
    assert run_in_process(monkeypatch, tmp_path, "plan", "map=file", "map.path=walled.json") == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("error: map.goal: [50, 24] is unreachable from start [5, 5]")
    assert not (tmp_path / "outputs").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["planner=dijkstra"], "Could not find 'planner/dijkstra' Available options in 'planner'"),
        (["planner.clearance_cells=wide"], "planner.clearance_cells: Value 'wide'"),
        (["planner.clearance_cells=-1"], "planner.clearance_cells: -1.0 must be >= 0"),
        (["episodes=3", "map=paper"], "episodes: 3 needs map=random"),
        (["nosuch=1"], "Could not override 'nosuch'"),
    ],
)
def test_cli_bad_arguments_exit_2(capsys, monkeypatch, tmp_path, args, message):
    assert run_in_process(monkeypatch, tmp_path, "plan", *args) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert not list(tmp_path.iterdir())  # nothing written


def test_planners_sail_from_the_map_start_whatever_the_training_starts():
    """Exploring starts are for training: a plan from the start is sailed from the start."""
    cfg = compose(["env.start_anywhere_fraction=1.0"], "plan")
    m = door_map()
    record, per_boat, _ = plan_and_sail(cfg, maps=[m, m, m])
    for track in per_boat["trajectories"]:
        assert track[0].tolist() == pytest.approx(list(m.start))
    assert record["success_rate"] == 1.0

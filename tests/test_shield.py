"""The safety shield (env.shield_steps) against a brute-force oracle: plain-Python moves whose
collisions are found by sampling points densely along each segment, not by the slab test."""

from __future__ import annotations

import dataclasses
import math
import random

import pytest
import torch

from usv_rl import compose, make_env
from usv_rl.dynamics import KinematicParams
from usv_rl.env import EnvConfig, USVEnv
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import (
    HELD_OUT,
    SHIELDED,
    evaluation_sets,
    greedy_check,
    run_episodes,
    summarize,
)
from usv_rl.geometry import rects_by_side
from usv_rl.maps import Map
from usv_rl.rewards import REWARD_TERMS, RewardConfig
from usv_rl.shield import safe_depths, shielded_steer
from usv_rl.training import record_line

SIZE = (320.0, 320.0)
STEP, MAX_TURN_DEG, GOAL_RADIUS = 5.0, 30.0, 5.0
PARAMS = KinematicParams(max_turn_deg=MAX_TURN_DEG, step_cells=STEP)
SAMPLES = 2000  # points per move: 0.0025 cells apart
HOLDS = (-1.0, 0.0, 1.0)  # the continuations the module's docstring names


def oracle_hits(x0, y0, x1, y1, rects) -> bool:
    """The move leaves the map or meets a closed rectangle, by sampling points along it."""
    for i in range(SAMPLES + 1):
        t = i / SAMPLES
        px, py = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        if not (0 <= px <= SIZE[0] and 0 <= py <= SIZE[1]):
            return True
        if any(a <= px <= c and b <= py <= d for a, b, c, d in rects):
            return True
    return False


def oracle_reaches(x0, y0, x1, y1, goal) -> bool:
    for i in range(SAMPLES + 1):
        t = i / SAMPLES
        if math.hypot(x0 + t * (x1 - x0) - goal[0], y0 + t * (y1 - y0) - goal[1]) <= GOAL_RADIUS:
            return True
    return False


def oracle_depth(x, y, heading, command, rects, goal, horizon) -> int:
    """The module's safe depth, move by move in plain Python."""
    turn = math.radians(MAX_TURN_DEG)

    def move(x, y, h, steer):
        h = h + steer * turn
        return x + STEP * math.cos(h), y + STEP * math.sin(h), h

    x1, y1, h1 = move(x, y, heading, command)
    if oracle_hits(x, y, x1, y1, rects):
        return 0
    if oracle_reaches(x, y, x1, y1, goal):
        return horizon
    best = 0
    for hold in HOLDS:
        px, py, ph, survived = x1, y1, h1, 1
        for _ in range(horizon - 1):
            nx, ny, nh = move(px, py, ph, hold)
            if oracle_hits(px, py, nx, ny, rects):
                break
            survived += 1
            if oracle_reaches(px, py, nx, ny, goal):
                survived = horizon
                break
            px, py, ph = nx, ny, nh
        best = max(best, survived)
    return best


def tensors(boats, rects_per_boat, goals):
    """Positions [N, 2], headings [N], goals [N, 2] and the side-major rectangles of each boat."""
    k = max(len(r) for r in rects_per_boat)
    rects = torch.zeros(len(boats), k, 4)
    mask = torch.zeros(len(boats), k, dtype=torch.bool)
    for i, rs in enumerate(rects_per_boat):
        for j, r in enumerate(rs):
            rects[i, j], mask[i, j] = torch.tensor(r), True
    sides, padding = rects_by_side(rects, mask)
    boats = torch.tensor(boats, dtype=torch.float32)
    return boats[:, :2], boats[:, 2], torch.tensor(goals, dtype=torch.float32), sides, padding


def depths(boats, rects_per_boat, goals, commands, horizon):
    p, h, goal, sides, padding = tensors(boats, rects_per_boat, goals)
    return safe_depths(
        p, h, torch.tensor(commands, dtype=torch.float32), None, params=PARAMS,
        goal=goal, goal_radius_cells=GOAL_RADIUS, sides=sides, padding=padding,
        size_cells=SIZE, horizon_steps=horizon,
    )  # fmt: skip


def test_safe_depths_match_the_brute_force_oracle_on_random_scenes():
    """40 boats among dense random rectangles (and the border), 9 commands each, horizons 1, 4
    and 12: every depth equals the oracle's, and the scenes give depths of every kind."""
    rnd = random.Random(7)
    boats, rects_per_boat, goals = [], [], []
    for i in range(40):
        low = 0 if i % 4 == 0 else 100  # every fourth scene by the map's corner: the border
        rects = []
        for _ in range(rnd.randint(4, 12)):
            a, b = rnd.randint(low, low + 90), rnd.randint(low, low + 90)
            rects.append((a, b, a + rnd.randint(3, 20), b + rnd.randint(3, 20)))
        while True:  # a start outside every rectangle
            x, y = rnd.uniform(low + 1, low + 100), rnd.uniform(low + 1, low + 100)
            if not any(a <= x <= c and b <= y <= d for a, b, c, d in rects):
                break
        boats.append((x, y, rnd.uniform(-math.pi, math.pi)))
        rects_per_boat.append(rects)
        goals.append((rnd.uniform(low, low + 100), rnd.uniform(low, low + 100)))
    commands = [[-1.0, -0.75, -0.5, -0.2, 0.0, 0.3, 0.5, 0.75, 1.0]] * len(boats)
    seen = set()
    for horizon in (1, 4, 12):
        got = depths(boats, rects_per_boat, goals, commands, horizon)
        want = [
            [oracle_depth(*boat, c, rects, goal, horizon) for c in row]
            for boat, rects, goal, row in zip(boats, rects_per_boat, goals, commands, strict=True)
        ]
        assert got.tolist() == want, f"horizon {horizon}"
        seen |= {(horizon, d) for row in want for d in row}
    assert {(12, 0), (12, 12)} < seen and len({d for h, d in seen if h == 12}) >= 5


def test_a_wall_ahead_by_hand():
    """East-bound at x=30, a wall from x=40. Straight on (to x=35) leaves 2 safe moves: straight
    on again touches the wall at x=40, and a hard turn from there clears it on its first move
    (x=39.3) but not its second (x=41.8). A hard port turn first circles clear of it."""
    wall = [(40.0, 0.0, 60.0, 320.0)]
    got = depths([(30.0, 160.0, 0.0)], [wall], [(300.0, 300.0)], [[0.0, 1.0]], 12)
    assert got.tolist() == [[2, 12]]
    p, h, goal, sides, padding = tensors([(30.0, 160.0, 0.0)], [wall], [(300.0, 300.0)])
    candidates = torch.linspace(-1, 1, 9)
    steer, intervened = shielded_steer(
        p, h, torch.tensor([0.0]), None, params=PARAMS, candidates=candidates, goal=goal,
        goal_radius_cells=GOAL_RADIUS, sides=sides, padding=padding, size_cells=SIZE,
        horizon_steps=12,
    )  # fmt: skip
    # the oracle's depths of the candidates: the closest to 0 among the safest is sailed
    want = [
        oracle_depth(30.0, 160.0, 0.0, c, wall, (300.0, 300.0), 12) for c in candidates.tolist()
    ]
    safest = [c for c, d in zip(candidates.tolist(), want, strict=True) if d == max(want)]
    assert bool(intervened) and steer.item() == pytest.approx(min(safest, key=abs))
    assert min(safest, key=abs) != 0.0


def test_the_goal_in_front_of_a_wall_counts_as_safe():
    """A move that reaches the goal ends the episode: no lookahead past it. In a corridor
    (y in 156.5..163.5) east-bound at x=20, a wall from x=40: a hard turn from x=25 leaves the
    corridor on its second move (y 162.5, then 166.8), straight on touches the wall at x=40, so
    the straight command is 3 moves safe (25, 30, 35); with the goal at x=38 the move 30 -> 35
    passes within its 5 cells (the first, 20 -> 25, does not), so it is safe for the horizon."""
    walls = [(40.0, 0.0, 60.0, 320.0), (0.0, 163.5, 320.0, 170.0), (0.0, 150.0, 320.0, 156.5)]
    boat = [(20.0, 160.0, 0.0)]
    assert depths(boat, [walls], [(300.0, 300.0)], [[0.0]], 12).tolist() == [[3]]
    assert depths(boat, [walls], [(38.0, 160.0)], [[0.0]], 12).tolist() == [[12]]
    # a goal reached on the first move: safe whatever lies beyond it
    assert depths([(30.0, 160.0, 0.0)], [walls], [(38.0, 160.0)], [[0.0]], 12).tolist() == [[12]]


def test_the_speed_shortens_every_move_of_the_lookahead():
    """The speed is per boat. East-bound at x=32, a wall from x=40: at full speed the move to 37
    leaves no safe second move (42 straight on, 41.3 turning hard); at half a step (the slowest
    speed, at a minimum fraction of 0.5) 34.5, 37 and 39.5 are clear."""
    wall = [[(40.0, 0.0, 60.0, 320.0)]] * 2
    p, h, goal, sides, padding = tensors([(32.0, 160.0, 0.0)] * 2, wall, [(300.0, 300.0)] * 2)
    half = dataclasses.replace(PARAMS, min_speed_fraction=0.5)
    for horizon, want in ((2, [[1], [2]]), (3, [[1], [3]])):
        got = safe_depths(
            p, h, torch.tensor([[0.0], [0.0]]), torch.tensor([1.0, -1.0]), params=half,
            goal=goal, goal_radius_cells=GOAL_RADIUS, sides=sides, padding=padding,
            size_cells=SIZE, horizon_steps=horizon,
        )  # fmt: skip
        assert got.tolist() == want


def test_a_safe_command_is_left_as_it_is():
    """In open water every command is safe: the policy's own is sailed, no intervention."""
    p, h, goal, sides, padding = tensors(
        [(160.0, 160.0, 0.3)] * 3, [[(10.0, 10.0, 12.0, 12.0)]] * 3, [(300.0, 300.0)] * 3
    )
    proposal = torch.tensor([0.137, -0.9, 1.0])
    steer, intervened = shielded_steer(
        p, h, proposal, None, params=PARAMS, candidates=torch.linspace(-1, 1, 9),
        goal=goal, goal_radius_cells=GOAL_RADIUS, sides=sides, padding=padding,
        size_cells=SIZE, horizon_steps=12,
    )  # fmt: skip
    assert steer.tolist() == proposal.tolist()
    assert not intervened.any()


def wall_map() -> Map:
    return Map(
        size=(320, 320), cell_size_m=5.0, start=(100.0, 160.0), goal=(300.0, 20.0),
        obstacles=((140.0, 100.0, 160.0, 220.0),), start_heading_deg=0.0, name="wall",
    )  # fmt: skip


@pytest.mark.parametrize("shield_steps", [0, 12])
def test_the_env_keeps_a_boat_sailing_straight_at_a_wall_off_it(shield_steps):
    """A policy that always steers straight on hits the wall 40 cells ahead; with the shield the
    boat turns away instead, and the env counts the steps it did."""
    env = USVEnv([wall_map()], EnvConfig(shield_steps=shield_steps), RewardConfig())
    td = env.reset()
    for _ in range(60):
        td["action"] = torch.tensor([[0.0, 1.0]])
        td = env.step(td)["next"]
    if shield_steps:
        assert td["collisions"].item() == 0
        assert td["shield_interventions"].item() > 0
    else:
        assert td["collisions"].item() > 0
        assert td["shield_interventions"].item() == 0


@pytest.mark.parametrize("shield_steps", [0, 12])
def test_the_shield_cost_is_paid_on_the_steps_the_shield_corrected(shield_steps):
    """reward.shield is charged once on each step the counter counts (never without the
    shield), and the reward stays the sum of its terms."""
    env = USVEnv([wall_map()], EnvConfig(shield_steps=shield_steps), RewardConfig(shield=-5.0))
    td = env.reset()
    counted, charged = 0, 0.0
    for _ in range(60):
        td["action"] = torch.tensor([[0.0, 1.0]])
        td = env.step(td)["next"]
        count, term = td["shield_interventions"].item(), td["reward_terms", "shield"].item()
        assert term == (-5.0 if count > counted else 0.0)
        terms = sum(td["reward_terms", name].item() for name in REWARD_TERMS)
        assert td["reward"].item() == pytest.approx(terms, abs=1e-4)
        counted, charged = count, charged + term
    assert charged == -5.0 * counted
    assert (counted > 0) == (shield_steps > 0)


def test_a_partial_reset_clears_the_count_of_the_boat_that_resets_only():
    env = USVEnv([wall_map()], EnvConfig(shield_steps=12), RewardConfig(), batch_size=2)
    td = env.reset()
    for _ in range(30):
        td["action"] = torch.tensor([[0.0, 1.0]] * 2)
        td = env.step(td)["next"]
    before = td["shield_interventions"].tolist()
    assert min(before) > 0
    td["_reset"] = torch.tensor([[True], [False]])
    after = env.reset(td)["shield_interventions"].tolist()
    assert after == [0, before[1]]


def test_the_discrete_action_set_is_shielded_with_its_own_commands():
    env = USVEnv([wall_map()], EnvConfig(shield_steps=12, action_space="discrete5"), RewardConfig())
    td = env.reset()
    headings = []
    for _ in range(60):
        td["action"] = torch.tensor([2])  # straight on
        td = env.step(td)["next"]
        headings.append(td["heading"].item())
    assert td["collisions"].item() == 0
    steps = {round(math.degrees(b - a)) % 360 for a, b in zip(headings, headings[1:], strict=False)}
    assert steps <= {0, 15, 30, 330, 345}  # only the five commands' heading changes


def test_the_shield_needs_the_kinematic_step():
    with pytest.raises(UsvConfigError, match="env.shield_steps: 12 needs env.dynamics=kinematic"):
        make_env(compose(["env=fossen3dof", "env.shield_steps=12"]))


def test_the_evaluation_reports_the_shield_only_when_it_is_on():
    def straight(td):
        td["action"] = torch.zeros(td.batch_size[0], 2)
        return td

    for steps, present in ((0, False), (12, True)):
        env = make_env(compose([f"env.shield_steps={steps}"]), batch_size=2)
        record = summarize(run_episodes(env, straight), algorithm="x", map_name="m")
        assert ("shield_interventions" in record) is present


def test_the_final_evaluation_adds_the_shielded_held_out_set():
    """budget.eval_shield_steps: the held-out maps again, with the shield; 0: no such set."""
    cfg = compose(["map=random", "budget.eval_maps=3", "budget.eval_shield_steps=5"])
    sets = evaluation_sets(cfg)
    assert list(sets)[1:] == [HELD_OUT, SHIELDED]
    assert sets[SHIELDED][0] == sets[HELD_OUT][0]  # the same maps
    assert sets[SHIELDED][1].env.shield_steps == 5 and sets[HELD_OUT][1].env.shield_steps == 0
    assert SHIELDED not in evaluation_sets(compose(["map=random", "budget.eval_maps=3"]))


@pytest.mark.parametrize("field", ["eval_shield_steps", "check_shield_steps"])
def test_a_budget_shield_horizon_needs_the_kinematic_step(field):
    with pytest.raises(UsvConfigError, match=f"budget.{field}: 5 needs env.dynamics"):
        make_env(compose(["env=fossen3dof", f"budget.{field}=5"]))


@pytest.mark.parametrize("where", [[], ["map=random", "budget.check_maps=2"]])
def test_the_greedy_checks_sail_with_the_shield_that_budget_check_shield_steps_names(where):
    """A boat held straight on hits the block ahead of the paper map's start (or an obstacle or
    the border of a validation map): the checks of a shield-trained run sail it into it with
    budget.check_shield_steps=0 and keep it off with the training shield; unset, they sail as the
    run trains, and a run trained without the shield can be checked with one."""

    def straight(td):
        td["action"] = torch.zeros(td.batch_size[0], 2)
        return td

    def check(*overrides):
        cfg = compose(["budget.eval_episodes=2", *where, *overrides])
        return greedy_check(cfg, straight, "x")

    for record, shielded in (
        (check("env.shield_steps=12"), True),
        (check("env.shield_steps=12", "budget.check_shield_steps=0"), False),
        (check("budget.check_shield_steps=5"), True),
        (check(), False),
    ):
        assert ("shield_interventions" in record) is shielded
        assert (record["collisions"] == 0) is shielded


def test_the_printed_line_says_how_often_the_shield_steered():
    record = {"success_rate": 1.0, "reach_rate": 1.0, "path_length_m": 250.0, "turns": 2.0}
    assert "shield" not in record_line(record)
    line = record_line({**record, "shield_interventions": 1.5})
    assert line.endswith("shield steered 1.50 steps an episode")

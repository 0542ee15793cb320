"""Greedy evaluation: the metrics by hand, and checks that draw other starts than the final
evaluation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.quiver import Quiver
from PIL import Image

from usv_rl import compose, make_env
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import (
    check_rank,
    episode_bounds_m,
    evaluate_policy_sets,
    greedy_check,
    is_solved,
    outcomes,
    run_episodes,
    summarize,
    validation_map_seed,
)
from usv_rl.maps import Map
from usv_rl.plots import plot_encounter, plot_path_grid, plot_paths


def straight_ahead(td):
    """Full speed, no steering: where each episode ends depends only on its start."""
    td["action"] = torch.tensor([0.0, 1.0]).expand(td.batch_size[0], 2).clone()
    return td


def test_greedy_check_uses_offset_seed_not_the_final_evaluation_starts():
    cfg = compose(["budget.eval_episodes=4", "budget.eval_maps=0", "env.max_steps=40"])
    offset = cfg.budget.check_seed_offset
    assert offset != 0
    check = greedy_check(cfg, straight_ahead, "straight")
    (same,) = evaluate_policy_sets(cfg, straight_ahead, "straight", seed=cfg.seed + offset).values()
    (final,) = evaluate_policy_sets(cfg, straight_ahead, "straight").values()
    assert check == same
    assert check["avg_reward"] != final["avg_reward"]
    confirmation = greedy_check(cfg, straight_ahead, "straight", draw=1)
    (one_on,) = evaluate_policy_sets(
        cfg, straight_ahead, "straight", seed=cfg.seed + offset + 1
    ).values()
    assert confirmation == one_on
    assert confirmation["avg_reward"] not in (check["avg_reward"], final["avg_reward"])


def test_checks_on_validation_maps_sail_the_held_out_set_of_another_seed():
    # budget.check_maps: a check sails that many random maps of check_map_seed, one episode each
    # from the map's start, as the held-out set sails eval_map_seed's; a confirmation the maps
    # of a seed derived from check_map_seed and its draw; both on the checks' env seed.
    base = ["map=random", "map.pool_size=4", "budget.eval_episodes=3", "env.max_steps=40"]
    cfg = compose([*base, "budget.check_maps=2", "budget.check_map_seed=777", "budget.eval_maps=0"])
    check = greedy_check(cfg, straight_ahead, "straight")
    confirmation = greedy_check(cfg, straight_ahead, "straight", draw=1)
    derived = int(np.random.SeedSequence([777, 1]).generate_state(1)[0])
    assert validation_map_seed(777, 0) == 777 and validation_map_seed(777, 1) == derived
    offset = cfg.budget.check_seed_offset
    held_out = {}
    for seed, draw in ((777, 0), (derived, 1)):
        as_test = compose([*base, "budget.eval_maps=2", f"budget.eval_map_seed={seed}"])
        sets = evaluate_policy_sets(as_test, straight_ahead, "straight", seed=offset + draw)
        held_out[draw] = sets["held_out"]
    assert check["map"] == confirmation["map"] == "validation"
    assert check["episodes"] == 2  # check_maps, not eval_episodes
    assert {**check, "map": "held_out"} == held_out[0]
    assert {**confirmation, "map": "held_out"} == held_out[1]
    assert check["avg_reward"] != confirmation["avg_reward"]  # a confirmation: other maps
    training = greedy_check(compose(base), straight_ahead, "straight")
    assert training["map"] == "random" and training["avg_reward"] != check["avg_reward"]


def test_validation_map_seeds_do_not_walk_onto_other_sets():
    # check_map_seed + draw would reach eval_map_seed 10000 from 9999 at the first confirmation
    seeds = {validation_map_seed(9999, draw) for draw in range(1, 200)}
    assert len(seeds) == 199 and not seeds & {0, 9999, 10000, 20000}


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        (["budget.check_map_seed=10000"], "budget.check_map_seed: 10000 is budget.eval_map_seed"),
        (
            ["map=random", "map.seed=5", "budget.check_map_seed=5"],
            "budget.check_map_seed: 5 is map.seed",
        ),
    ],
)
def test_validation_maps_must_be_neither_training_nor_held_out_maps(overrides, field):
    with pytest.raises(UsvConfigError, match=field):
        compose(["budget.check_maps=2", *overrides])


@pytest.mark.parametrize(
    "overrides",
    [
        ["budget.check_map_seed=10000", "budget.eval_maps=0"],  # no held-out maps to collide with
        ["map.seed=5", "budget.check_map_seed=5"],  # the paper map: no pool of map.seed
    ],
)
def test_validation_seeds_that_collide_with_nothing_are_taken(overrides):
    assert compose(["budget.check_maps=2", *overrides]).budget.check_maps == 2


# ----------------------------------------------------------------------------------------------
# The metrics: a success is an arrival with no collision; path ratio is over each map's bound
# ----------------------------------------------------------------------------------------------


def north_map(obstacles=()) -> Map:
    """Start (50, 50) heading east, goal 25 cells north; 5 m cells."""
    return Map(
        size=(100, 100),
        cell_size_m=5.0,
        start=(50.0, 50.0),
        goal=(50.0, 75.0),
        obstacles=tuple(obstacles),
        start_heading_deg=0.0,
    )


def towards_goal(td):
    """Steer towards the goal's bearing (at most 30 deg a step), full speed."""
    to_goal = td["goal"] - td["position"]
    bearing = torch.atan2(to_goal[:, 1], to_goal[:, 0])
    error = torch.remainder(bearing - td["heading"] + math.pi, 2 * math.pi) - math.pi
    steer = (error / math.radians(30.0)).clamp(-1.0, 1.0)
    td["action"] = torch.stack([steer, torch.ones_like(steer)], -1)
    return td


def test_an_arrival_after_a_collision_is_a_reach_not_a_success():
    # Boat 0: a wall just east of the start. Turning towards the goal due north, its first two
    # moves (heading 30 and 60 deg, 5 cells) end inside the wall and are undone
    # (env.collision=block); the third (heading 90 deg) clears it, and it sails north to the
    # goal. Boat 1: the same, no wall.
    wall = (52.0, 40.0, 60.0, 60.0)
    maps = [north_map([wall]), north_map()]
    cfg = compose(["env.start_jitter_cells=0", "env.start_heading_jitter_deg=0"])
    env = make_env(cfg, batch_size=2, maps=maps)
    per_boat = run_episodes(env, towards_goal)
    assert per_boat["collisions"].tolist() == [2, 0]
    assert per_boat["reached"].tolist() == [True, True]
    assert per_boat["success"].tolist() == [False, True]
    record = summarize(per_boat, algorithm="scripted", map_name="north")
    assert record["success_rate"] == 0.5 and record["reach_rate"] == 1.0
    assert record["collisions"] == 1.0
    assert record["path_length_m"] == pytest.approx(float(per_boat["path_length_m"][1]))


def test_path_ratio_over_each_episodes_bound_by_hand():
    per_boat = {
        "reward": np.array([1.0, 2.0, 3.0, 4.0]),
        "steps": np.array([10, 20, 30, 40]),
        "success": np.array([True, True, False, True]),
        "reached": np.array([True, True, True, True]),
        "path_length_m": np.array([110.0, 300.0, 999.0, 50.0]),
        "turns": np.array([1, 3, 7, 0]),
        "collisions": np.array([0, 0, 4, 0]),
        "invalid_actions": np.array([0, 0, 0, 0]),
    }
    bounds = np.array([100.0, 250.0, 100.0, 50.0])
    record = summarize(per_boat, algorithm="hand", map_name="m", bounds_m=bounds)
    # successes 0, 1 and 3; episode 2 reached the goal after 4 collisions: a reach only
    assert record["success_rate"] == 0.75 and record["reach_rate"] == 1.0
    assert record["path_ratio"] == pytest.approx((1.1 + 1.2 + 1.0) / 3)
    assert record["path_length_m"] == pytest.approx((110.0 + 300.0 + 50.0) / 3)
    assert record["turns"] == pytest.approx(4 / 3)
    assert record["collisions"] == 1.0
    assert summarize(per_boat, algorithm="hand", map_name="m")["path_ratio"] is None


def test_episode_bounds_of_an_open_map_are_the_straight_line():
    # No obstacles: the exact bound is the straight start-goal distance, 25 cells of 5 m.
    open_map, walled = north_map(), north_map([(40.0, 60.0, 60.0, 65.0)])
    bounds = episode_bounds_m([open_map, walled], 4, clearance_cells=0.0)
    assert bounds[0] == bounds[2] == pytest.approx(125.0)
    # around the wall's corner (40, 60) or (60, 60) then (40, 65): by hand, from (50, 50)
    detour = math.hypot(10.0, 10.0) + 5.0 + math.hypot(10.0, 10.0)
    assert bounds[1] == bounds[3] == pytest.approx(detour * 5.0)


def test_is_solved_reads_success_path_ratio_and_turns():
    budget = compose().budget
    good = {"success_rate": 0.95, "path_ratio": 1.10, "turns": 3.0}
    assert is_solved(good, budget)
    assert not is_solved({**good, "success_rate": 0.9}, budget)
    assert not is_solved({**good, "path_ratio": 1.11}, budget)
    assert not is_solved({**good, "path_ratio": None}, budget)
    assert not is_solved({**good, "turns": 3.5}, budget)


def test_check_rank_puts_the_target_first_then_success_then_the_excess_over_the_targets():
    budget = compose().budget  # targets: 0.95, 1.10 x the bound, 3 turns
    solved = {"success_rate": 0.95, "path_ratio": 1.10, "turns": 3.0}
    unsolved_but_surer = {"success_rate": 1.00, "path_ratio": 1.30, "turns": 9.0}
    # excess: (1.12 - 1.10) / 0.10 + 0 = 0.2 against 0 + (6 - 3) / 3 = 1.0
    few_turns = {"success_rate": 1.00, "path_ratio": 1.12, "turns": 1.0}
    short_but_wiggly = {"success_rate": 1.00, "path_ratio": 1.09, "turns": 6.0}
    nothing = {"success_rate": 0.0, "path_ratio": None, "turns": None}
    ranked = sorted(
        [nothing, short_but_wiggly, solved, unsolved_but_surer, few_turns],
        key=lambda record: check_rank(record, budget),
        reverse=True,
    )
    assert ranked == [solved, few_turns, short_but_wiggly, unsolved_but_surer, nothing]
    assert check_rank(few_turns, budget)[2] == pytest.approx(-0.2)
    assert check_rank(short_but_wiggly, budget)[2] == pytest.approx(-1.0)


# ------------------------------------------------------------------------------ traffic metrics
def _head_on_episode(turn_at: int | None = None) -> dict:
    """One hand-made episode: the own ship north from (0, 0) at 5 cells a step for 30 steps
    (turning 40 deg to starboard for good at step ``turn_at``), a target south from (3, 300)."""
    import math

    steps = 30
    heading = np.full(steps + 1, math.pi / 2)
    if turn_at is not None:
        heading[turn_at:] -= math.radians(40)
    own = np.zeros((steps + 1, 2))
    for t in range(1, steps + 1):
        own[t] = own[t - 1] + 5 * np.array([math.cos(heading[t]), math.sin(heading[t])])
    ship = np.stack([np.full(steps + 1, 3.0), 300.0 - 5 * np.arange(steps + 1)], -1)
    distance = np.linalg.norm(ship - own, axis=-1)
    return {
        "trajectories": [own],
        "heading_tracks": [heading],
        "ship_position_tracks": [ship[:, None, :]],
        "ship_course_tracks": [np.full((steps + 1, 1), -math.pi / 2)],
        "ship_mask": np.array([[True]]),
        "separation_min": np.array([[distance.min()]]),
        "domain_steps": np.array([[4]]),
    }


def test_the_first_encounter_gives_the_class_dcpa_and_tcpa_by_hand():
    from usv_rl.evaluation import ship_encounters, traffic_scores
    from usv_rl.traffic import TrafficConfig

    (row,) = ship_encounters(_head_on_episode(), TrafficConfig())
    # within 100 cells first at step 21 (at step 20: hypot(100, 3) > 100), 90 cells ahead and
    # 3 abeam, closing at 10 cells a step
    assert row["encounter"] == "head_on"
    assert row["dcpa_cells"] == pytest.approx(3.0) and row["tcpa_steps"] == pytest.approx(9.0)
    assert row["collision"] and row["min_separation_cells"] == pytest.approx(3.0)
    assert row["give_way"] == {"apparent": False, "early": False, "starboard": False}
    scores = traffic_scores([row], episodes=1)
    assert scores["vessel_collision_rate"] == 1.0 and scores["colreg_apparent"] == 0.0
    assert scores["colreg_stand_on"] is None and scores["domain_steps"] == 4.0


def test_an_early_turn_to_starboard_passes_the_give_way_scores():
    from usv_rl.evaluation import ship_encounters
    from usv_rl.traffic import TrafficConfig

    (row,) = ship_encounters(_head_on_episode(turn_at=23), TrafficConfig())
    # met at step 21, turned at step 23: 300 - 10 * 23 = 70 cells apart (> 60, early)
    assert row["give_way"] == {"apparent": True, "early": True, "starboard": True}
    assert not row["collision"]


def test_an_imazu_episode_through_the_env_scores_its_collision():
    from usv_rl.evaluation import summarize

    cfg = compose(["+scenario=imazu_01", "map.pool_size=1"])
    env = make_env(cfg, batch_size=1)

    def straight(td):
        return td.set("action", torch.tensor([[0.0, 1.0]]))

    per_boat = run_episodes(env, straight)
    record = summarize(per_boat, algorithm="straight", map_name="imazu_01", env=env)
    assert record["success_rate"] == 0.0 and record["vessel_collision_rate"] == 1.0
    assert record["min_separation_cells"] == pytest.approx(0.0, abs=1e-3)
    assert record["colreg_apparent"] == 0.0 and record["avg_steps"] == 24
    assert record["tcpa_steps"] == pytest.approx(10.0, abs=1e-3)  # 100 cells at 10 per step


def test_outcomes_by_hand():
    per_boat = {
        "success": np.array([True, False, False, False]),
        "collisions": np.array([0, 2, 0, 1]),  # boat 3 reached the goal after a touch
    }
    assert outcomes(per_boat) == ["success", "touch", "stall", "touch"]


def test_a_set_of_several_maps_is_drawn_one_panel_per_map(tmp_path):
    cfg = compose(["budget.eval_episodes=2", "budget.eval_maps=3", "env.max_steps=5"])
    evaluate_policy_sets(cfg, straight_ahead, "straight", tmp_path)
    with Image.open(tmp_path / "trajectories.png") as single:
        assert single.size == (936, 720)  # the training map: 7.8 x 6 in (its legend beside)
    with Image.open(tmp_path / "trajectories_held_out.png") as grid:
        assert grid.size == (3 * 360, 360)  # three 3-inch panels side by side


def test_path_grid_panels_titles_and_marks():
    maps = [Map(size=(10, 10), cell_size_m=5.0, start=(1, 1), goal=(9, 9), obstacles=[])] * 7
    paths = [np.array([[1.0, 1.0], [5.0, 5.0]])] * 7
    marks = [None] * 6 + [np.array([5.0, 5.0])]
    fig = plot_path_grid(maps, paths, [f"map {i}" for i in range(7)], marks=marks, max_panels=6)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in shown] == [f"map {i}" for i in range(6)]  # capped at 6
    assert len(fig.axes) == 10  # 2 rows of 5, the last 4 hidden
    crosses = [line for ax in shown for line in ax.get_lines() if line.get_marker() == "x"]
    assert crosses == []  # the only mark was on the 7th map, past the cap
    fig = plot_path_grid(maps[:2], paths[:2], ["a", "b"], marks=[None, np.array([5.0, 5.0])])
    crosses = [line for ax in fig.axes for line in ax.get_lines() if line.get_marker() == "x"]
    assert len(crosses) == 1 and crosses[0].get_color() == "red"
    fig = plot_path_grid(maps[:2], paths[:2], ["a", "b"], flows={"current": (0.5, 0.2)})
    assert all(any(isinstance(c, Quiver) for c in ax.collections) for ax in fig.axes)
    # several paths a panel: each drawn with its label, one legend for the figure
    pairs = [{"with": p, "without": p[::-1]} for p in paths[:2]]
    fig = plot_path_grid(maps[:2], pairs, ["a", "b"])
    for ax in fig.axes:
        assert {"with", "without"} <= {line.get_label() for line in ax.get_lines()}
        assert ax.get_legend() is None
    (legend,) = fig.legends
    assert {"with", "without"} <= {text.get_text() for text in legend.get_texts()}


def test_a_maps_own_figure_has_its_legend_beside_the_map_not_on_it():
    """Inside the axes the legend hid the paper map's top-left obstacle (30-75, 265-300)."""
    m = Map(size=(320, 320), cell_size_m=5.0, start=(20, 20), goal=(300, 300),
            obstacles=[(30, 265, 75, 300)])  # fmt: skip
    fig = plot_paths(m, {"ddpg": np.array([[20.0, 20.0], [300.0, 300.0]])}, title="paper")
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    legend, axes_box = ax.get_legend().get_window_extent(), ax.get_window_extent()
    (x0, y0), (x1, y1) = ax.transData.transform([(30, 265), (75, 300)])
    assert not (legend.x0 < x1 and legend.x1 > x0 and legend.y0 < y1 and legend.y1 > y0)
    assert legend.x0 >= axes_box.x1  # right of the map
    assert legend.x1 <= fig.bbox.x1  # and inside the picture
    assert {"ddpg", "start", "goal"} <= {t.get_text() for t in ax.get_legend().get_texts()}


def test_an_encounter_picture_draws_ships_and_closest_approach_with_the_legend_beside():
    m = Map(size=(100, 100), cell_size_m=5.0, start=(10, 50), goal=(90, 50), obstacles=[])
    own = np.array([[10.0, 50.0], [20.0, 50.0], [30.0, 50.0]])
    ships = np.array([[[40.0, 50.0]], [[34.0, 50.0]], [[28.0, 53.0]]])  # [T, S, 2], one ship
    fig = plot_encounter(m, {"ddpg": (own, ships, np.array([True]))}, title="case")
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    # the closest approach: step 2, (30, 50) to (28, 53), sqrt(13) = 3.6 cells
    assert "3.6" in {t.get_text() for t in ax.texts}
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert {"ddpg", "target ships", "closest approach (cells)"} <= labels
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1


def test_a_panel_leaves_its_figures_layout_to_the_figure():
    """plot_paths on a given axes draws the panel only: laying out the whole figure once per
    panel made a 20-map grid take seconds, and the figure is laid out once at the end."""
    m = Map(size=(10, 10), cell_size_m=5.0, start=(1, 1), goal=(9, 9), obstacles=[])
    fig = Figure(figsize=(6, 3))
    axes = fig.subplots(1, 2)
    before = vars(fig.subplotpars).copy()
    plot_paths(m, {"path": np.array([[1.0, 1.0], [5.0, 5.0]])}, ax=axes[0], title="panel")
    assert vars(fig.subplotpars) == before
    own = plot_paths(m, {"path": np.array([[1.0, 1.0], [5.0, 5.0]])}, title="alone")
    assert vars(own.subplotpars) != vars(Figure().subplotpars)  # its own figure: laid out

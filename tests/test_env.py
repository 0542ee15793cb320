"""USVEnv: specs, batching, partial resets, seeding, and every reward term against hand sums."""

from __future__ import annotations

import math
import os

import gymnasium
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs.utils import check_env_specs

import usv_rl.gym_adapter  # noqa: F401  (registers usv_rl/USV-v0)
from usv_rl import compose, make_env
from usv_rl.env import EnvConfig, USVEnv
from usv_rl.errors import UsvConfigError
from usv_rl.geometry import cast_rays
from usv_rl.maps import Map
from usv_rl.rewards import ADDED_AFTER, REWARD_TERMS, RewardConfig, reward_sum

PAPER_REWARD = RewardConfig(
    name="paper",
    goal=100.0,
    collision=-2.0,
    distance=1.0,
    distance_mode="sign",
    yaw=1.0,
    yaw_offset=0.0,
    steering=1.0,
    steering_offset=0.0,
    step=0.0,
    turn=0.0,
    turn_start=0.0,
)


def open_map(start=(50.0, 50.0), goal=(250.0, 50.0), obstacles=(), heading_deg=0.0) -> Map:
    return Map(
        size=(320, 320),
        cell_size_m=5.0,
        start=start,
        goal=goal,
        obstacles=tuple(obstacles),
        start_heading_deg=heading_deg,
        name="test",
    )


def step(env: USVEnv, steer: float, speed: float = 1.0):
    td = env.reset() if not hasattr(env, "_last") else env._last
    td["action"] = torch.tensor([[steer, speed]] * env.n_boats)
    out = env.step(td)["next"]
    env._last = out
    return out


@pytest.mark.parametrize("batch", [1, 7, 256])
def test_specs_kinematic(batch):
    env = make_env(compose(), batch_size=batch)
    check_env_specs(env, seed=0)
    assert env.observation_spec["observation"].shape == (batch, 20)  # the paper's 19 + turn sign


@pytest.mark.parametrize(
    "overrides", [["env=fossen3dof"], ["env=discrete5"], ["map=random"], ["reward=paper"]]
)
def test_specs_variants(overrides):
    env = make_env(compose(overrides), batch_size=7)
    check_env_specs(env, seed=0)


def test_paper_observation_by_hand():
    """x/W, y/H, alpha/pi and ranges/max_range for a known pose; the default appends the
    previous step's turn sign, 0 after a reset."""
    cfg = compose(["+experiment=paper_observation"])
    m = open_map(start=(40.0, 80.0), goal=(40.0, 280.0), heading_deg=0.0)
    env = make_env(cfg, maps=[m])
    td = env.reset()
    obs = td["observation"][0]
    assert obs.shape == (19,)
    default_obs = make_env(compose(), maps=[m]).reset()["observation"][0]
    assert default_obs.tolist() == [*obs.tolist(), 0.0]
    assert obs[0].item() == pytest.approx(40 / 320)
    assert obs[1].item() == pytest.approx(80 / 320)
    # goal straight north, heading east: alpha = +90 deg -> 0.5
    assert obs[2].item() == pytest.approx(0.5, abs=1e-6)
    max_range = cfg.env.max_range_cells
    # beam 0 east: open water up to 60 cells; beam 8 west: border at 40 cells; beam 12 south: 80
    assert obs[3 + 0].item() == pytest.approx(min(280, max_range) / max_range)
    assert obs[3 + 8].item() == pytest.approx(40 / max_range, abs=1e-5)
    assert obs[3 + 4].item() == pytest.approx(1.0)  # north: clipped at max range


def test_reward_terms_by_hand_paper():
    """One step of +15 deg on open water: every term of section 3.2.2 by hand."""
    m = open_map(start=(50.0, 50.0), goal=(250.0, 150.0), heading_deg=0.0)
    env = USVEnv([m], EnvConfig(), PAPER_REWARD)
    out = step(env, steer=0.5)
    psi = math.radians(15)
    x, y = 50 + 5 * math.cos(psi), 50 + 5 * math.sin(psi)
    alpha = math.atan2(150 - y, 250 - x) - psi
    terms = out["reward_terms"]
    assert terms["goal"].item() == 0.0
    assert terms["collision"].item() == 0.0
    assert terms["distance"].item() == 1.0  # got closer
    assert terms["yaw"].item() == pytest.approx(math.cos(alpha), abs=1e-5)
    assert terms["steering"].item() == pytest.approx(math.cos(psi), abs=1e-6)
    assert terms["turn"].item() == 0.0  # not in the paper
    total = 1.0 + math.cos(alpha) + math.cos(psi)
    assert out["reward"].item() == pytest.approx(total, abs=1e-5)
    assert out["position"][0].tolist() == pytest.approx([x, y], abs=1e-4)
    assert out["path_length_m"].item() == pytest.approx(25.0, abs=1e-4)


def test_reward_terms_by_hand_shaped():
    """The default reward: potential distance, cos - 1 angle terms, a step cost."""
    cfg = RewardConfig()
    m = open_map(start=(50.0, 50.0), goal=(250.0, 150.0), heading_deg=0.0)
    env = USVEnv([m], EnvConfig(), cfg)
    out = step(env, steer=-1.0)
    psi = math.radians(-30)
    x, y = 50 + 5 * math.cos(psi), 50 + 5 * math.sin(psi)
    d0 = math.hypot(200, 100)
    d1 = math.hypot(250 - x, 150 - y)
    alpha = math.atan2(150 - y, 250 - x) - psi
    terms = out["reward_terms"]
    assert terms["distance"].item() == pytest.approx(cfg.distance * (d0 - d1) / 5, abs=1e-4)
    assert terms["yaw"].item() == pytest.approx(cfg.yaw * (math.cos(alpha) - 1), abs=1e-5)
    assert terms["steering"].item() == pytest.approx(cfg.steering * (math.cos(psi) - 1), abs=1e-6)
    assert terms["step"].item() == pytest.approx(cfg.step)


@pytest.mark.parametrize(
    ("start", "obstacles", "clear_cells", "margin_cells"),
    [
        ((50.0, 50.0), [(58.0, 40.0, 70.0, 60.0)], 3.0, 5.0),  # the block 3 cells ahead of (55, 50)
        ((50.0, 50.0), [(58.0, 40.0, 70.0, 60.0)], 3.0, 4.0),  # the same, a 4-cell margin
        ((50.0, 3.0), [], 3.0, 5.0),  # the border 3 cells south of (55, 3)
        ((50.0, 50.0), [(65.0, 40.0, 70.0, 60.0)], 10.0, 5.0),  # 10 cells: beyond the margin
    ],
)
def test_clearance_term_by_hand(start, obstacles, clear_cells, margin_cells):
    """weight * max(0, 1 - d / margin) after a straight 5-cell step east, d by hand."""
    cfg = RewardConfig(clearance=-1.5, clearance_margin_cells=margin_cells)
    m = open_map(start=start, goal=(250.0, start[1]), obstacles=obstacles, heading_deg=0.0)
    out = step(USVEnv([m], EnvConfig(), cfg), steer=0.0)
    assert out["position"][0].tolist() == pytest.approx([55.0, start[1]], abs=1e-4)
    assert out["reward_terms", "collision"].item() == 0.0
    want = -1.5 * max(0.0, 1 - clear_cells / margin_cells)
    assert out["reward_terms", "clearance"].item() == pytest.approx(want, abs=1e-5)
    terms = out["reward_terms"]
    total = sum(terms[term].item() for term in terms.keys())  # noqa: SIM118 (td iterates rows)
    assert out["reward"].item() == pytest.approx(total, abs=1e-5)


def test_clearance_term_is_off_by_default():
    """The default reward charges nothing beside an obstacle."""
    m = open_map(start=(50.0, 50.0), obstacles=[(56.0, 40.0, 70.0, 60.0)], heading_deg=0.0)
    out = step(USVEnv([m], EnvConfig(), RewardConfig()), steer=0.0)
    assert out["reward_terms", "clearance"].item() == 0.0


def test_reward_without_clearance_sums_as_before_it_existed():
    """At weight 0 the reward is bitwise the stacked sum of the other terms, the sum before the
    clearance and shield terms existed, so that earlier runs retrace to the digit."""
    gen = torch.Generator().manual_seed(0)
    terms = {term: torch.rand(16, generator=gen) * 10 - 5 for term in REWARD_TERMS}
    terms["clearance"] = terms["shield"] = torch.zeros(16)
    earlier = torch.stack([terms[t] for t in REWARD_TERMS if t not in ADDED_AFTER], dim=0).sum(0)
    assert torch.equal(reward_sum(terms), earlier)
    # the premise: a zero row among the stacked terms does change the bits on this data
    zero_among = [terms[t] for t in REWARD_TERMS if t not in ADDED_AFTER]
    zero_among.insert(5, terms["clearance"])
    assert not torch.equal(torch.stack(zero_among, dim=0).sum(0), earlier)


@pytest.mark.parametrize(("steer", "turning"), [(-1.0, True), (0.34, True), (0.33, False)])
def test_turn_term_charges_turning_steps_only(steer, turning):
    """The turn cost applies when |dpsi| = |steer| * 30 deg reaches the 10 deg threshold."""
    cfg = RewardConfig(turn=-0.7)
    m = open_map(start=(50.0, 50.0), goal=(250.0, 150.0), heading_deg=0.0)
    out = step(USVEnv([m], EnvConfig(), cfg), steer=steer)
    assert out["reward_terms", "turn"].item() == pytest.approx(-0.7 if turning else 0.0)
    terms = out["reward_terms"]
    total = sum(terms[term].item() for term in terms.keys())  # noqa: SIM118 (td iterates rows)
    assert out["reward"].item() == pytest.approx(total, abs=1e-5)
    assert out["turns"].item() == int(turning)


def test_turn_start_term_charges_once_per_counted_turn():
    """Steering +30, +30, -30, 0, +6, +30 deg: turns start at steps 1, 3 and 6 only; the
    default observation's last component, turn_direction, reads the previous step's turning sign."""
    cfg = compose(["reward.turn_start=-3.0"])
    m = open_map(start=(160.0, 160.0), goal=(300.0, 300.0), heading_deg=0.0)
    env = make_env(cfg, maps=[m])
    td = env.reset()
    assert td["observation"].shape == (1, 20) and td["observation"][0, -1].item() == 0.0
    charges, directions = [], []
    for steer in (1.0, 1.0, -1.0, 0.0, 0.2, 1.0):
        td["action"] = torch.tensor([[steer, 1.0]])
        td = env.step(td)["next"]
        charges.append(td["reward_terms", "turn_start"].item())
        directions.append(td["observation"][0, -1].item())
    assert charges == [-3.0, 0.0, -3.0, 0.0, 0.0, -3.0]
    assert directions == [1.0, 1.0, -1.0, 0.0, 0.0, 1.0]
    assert td["turns"].item() == 3


def test_circling_does_not_pay_under_shaped_reward_but_does_under_paper():
    """The known flaw: with the literal reward a circling boat earns ~+0.9 a step."""
    m = open_map(start=(160.0, 160.0), goal=(300.0, 300.0), heading_deg=0.0)
    returns = {}
    for name, reward in {"paper": PAPER_REWARD, "shaped": RewardConfig()}.items():
        env = USVEnv([m], EnvConfig(), reward)
        td = env.reset()
        total = 0.0
        for _ in range(120):  # 12 steps of 30 deg is a full circle; 10 circles
            td["action"] = torch.tensor([[1.0, 1.0]])
            td = env.step(td)["next"]
            total += td["reward"].item()
        returns[name] = total / 120
    assert returns["paper"] > 0.8
    assert returns["shaped"] < 0.0


def test_collision_blocks_and_penalises():
    m = open_map(start=(50.0, 50.0), obstacles=[(53.0, 40.0, 60.0, 60.0)], heading_deg=0.0)
    env = USVEnv([m], EnvConfig(), PAPER_REWARD)
    out = step(env, steer=0.0)
    assert out["position"][0].tolist() == pytest.approx([50.0, 50.0])
    assert out["reward_terms", "collision"].item() == -2.0
    assert out["reward_terms", "distance"].item() == 0.0  # no move, no distance change
    assert out["collisions"].item() == 1
    assert out["path_length_m"].item() == 0.0
    assert not out["terminated"].item()

    env = USVEnv([m], EnvConfig(collision="terminate"), PAPER_REWARD)
    assert step(env, steer=0.0)["terminated"].item()


def test_border_is_a_collision():
    m = open_map(start=(2.0, 50.0), heading_deg=180.0)
    env = USVEnv([m], EnvConfig(), PAPER_REWARD)
    out = step(env, steer=0.0)
    assert out["collisions"].item() == 1
    assert out["position"][0, 0].item() == pytest.approx(2.0)


def test_goal_reached_on_the_way():
    """The goal counts when the step's segment passes within the goal radius."""
    m = open_map(start=(50.0, 50.0), goal=(53.0, 51.0), heading_deg=0.0)
    env = USVEnv([m], EnvConfig(goal_radius_cells=2.0), PAPER_REWARD)
    out = step(env, steer=0.0)  # passes (53, 50): 1 cell from the goal, ends at (55, 50)
    assert out["terminated"].item() and out["success"].item()
    assert out["reward_terms", "goal"].item() == 100.0


def test_turn_counting():
    """Consecutive turning steps (|dpsi| >= 10 deg) in one direction are one turn."""
    m = open_map(start=(160.0, 160.0), goal=(300.0, 300.0))
    env = USVEnv([m], EnvConfig(), PAPER_REWARD)
    # left, left | straight | right, right | small left (6 deg, no turn) | left | right
    steers = [1.0, 1.0, 0.0, -1.0, -1.0, 0.2, 1.0, -1.0]
    expected = [1, 1, 1, 2, 2, 2, 3, 4]
    counts = [step(env, s)["turns"].item() for s in steers]
    assert counts == expected


def test_partial_reset_only_touches_masked_boats():
    cfg = compose()
    env = make_env(cfg, batch_size=4)
    td = env.reset()
    for _ in range(3):
        td["action"] = torch.zeros(4, 2)
        td = env.step(td)["next"]
    before = td["position"].clone()
    reset = torch.tensor([True, False, True, False])
    td["_reset"] = reset[:, None]
    out = env.reset(td)
    start = torch.tensor(env.base_env.maps[0].start)
    assert torch.allclose(out["position"][0], start)
    assert torch.allclose(out["position"][2], start)
    assert torch.equal(out["position"][1], before[1])
    assert torch.equal(out["position"][3], before[3])
    assert out["step_count"][:, 0].tolist() == [0, 3, 0, 3]


def test_partial_reset_senses_the_new_map_of_each_reset_boat():
    """After a partial reset that draws new maps, every boat senses exactly what a lone boat
    on its map senses, at the reset and on the next step (the partial path recasts only the
    reset boats and patches their rectangles in)."""
    cfg = compose(["map=random", "map.pool_size=6", "map.resample=per_episode"])
    env = make_env(cfg, batch_size=6, seed=1)
    td = env.reset()
    for _ in range(4):
        td["action"] = torch.full((6, 2), 0.3)
        td = env.step(td)["next"]
    before = td["ranges"].clone()
    reset = torch.tensor([True, False, False, True, True, False])
    td["_reset"] = reset[:, None]
    out = env.reset(td)
    assert torch.equal(out["ranges"][~reset], before[~reset])
    out["action"] = torch.full((6, 2), -0.4)
    stepped = env.step(out.clone())["next"]
    maps = env.base_env.maps
    for i in range(6):
        alone = make_env(cfg, batch_size=1, maps=[maps[int(out["map_index"][i])]])
        alone.base_env.map_index[:] = 0
        lone = alone.reset()
        if reset[i]:
            assert torch.allclose(lone["ranges"][0], out["ranges"][i], atol=1e-4)
        base = alone.base_env
        base._xy = tuple(out["position"][i : i + 1].T.contiguous())
        base._heading = out["heading"][i : i + 1].clone()
        lone["action"] = torch.full((1, 2), -0.4)
        lone_next = alone.step(lone)["next"]
        assert torch.allclose(lone_next["position"][0], stepped["position"][i])
        assert torch.allclose(lone_next["ranges"][0], stepped["ranges"][i], atol=1e-4)


def sector_oracle(td, maps, n_rays: int, per_beam: int, max_range: float) -> torch.Tensor:
    """The least range over each beam's rays by the one-ray caster (tested against exact
    segment intersection), one heading offset at a time."""
    spacing = 2 * math.pi / (n_rays * per_beam)
    rows = []
    for i, index in enumerate(td["map_index"].tolist()):
        m = maps[index]
        rects = torch.tensor([m.obstacles], dtype=torch.float32).reshape(1, -1, 4)
        per_ray = [
            cast_rays(
                td["position"][i : i + 1],
                td["heading"][i : i + 1] + (k - (per_beam - 1) / 2) * spacing,
                rects,
                torch.ones(rects.shape[:2], dtype=torch.bool),
                m.size,
                n_rays,
                max_range,
            )
            for k in range(per_beam)
        ]
        rows.append(torch.stack(per_ray).amin(0)[0])
    return torch.stack(rows)


def test_sector_beams_read_the_least_range_of_their_rays_at_reset_step_and_partial_reset():
    cfg = compose(["map=random", "map.pool_size=4", "env.rays_per_beam=3"])
    env = make_env(cfg, batch_size=4, seed=2)
    maps = env.base_env.maps
    td = env.reset()
    assert td["ranges"].shape == (4, 16)
    want = sector_oracle(td, maps, 16, 3, cfg.env.max_range_cells)
    assert torch.allclose(td["ranges"], want, atol=1e-4)
    for _ in range(3):
        td["action"] = torch.full((4, 2), 0.4)
        td = env.step(td)["next"]
    assert torch.allclose(td["ranges"], sector_oracle(td, maps, 16, 3, 60.0), atol=1e-4)
    td["_reset"] = torch.tensor([[True], [False], [True], [False]])
    td = env.reset(td)
    assert torch.allclose(td["ranges"], sector_oracle(td, maps, 16, 3, 60.0), atol=1e-4)
    point = make_env(compose(["map=random", "map.pool_size=4"]), batch_size=4, seed=2).reset()
    assert torch.equal(point["position"], make_env(cfg, batch_size=4, seed=2).reset()["position"])
    assert (want < point["ranges"] - 1e-3).any()  # the sectors see more than the centre rays


def rollout_positions(seed: int, steps: int = 60) -> tuple[torch.Tensor, torch.Tensor]:
    cfg = compose(["map=random", "map.pool_size=8", "env.max_steps=20"])
    env = make_env(cfg, batch_size=5, seed=seed)
    torch.manual_seed(123)
    td = env.rollout(steps, break_when_any_done=False)
    return td["next", "position"], td["next", "map_index"]


def test_same_seed_same_rollout():
    pos_a, idx_a = rollout_positions(seed=3)
    pos_b, idx_b = rollout_positions(seed=3)
    assert torch.equal(pos_a, pos_b) and torch.equal(idx_a, idx_b)
    _, idx_c = rollout_positions(seed=4)
    assert not torch.equal(idx_a, idx_c)  # per-episode map draws follow the env seed


def test_each_boat_senses_its_own_map():
    """Boats on different maps in one batch read the same ranges as alone in a batch of 1."""
    cfg = compose(["map=random", "map.pool_size=3", "map.resample=fixed"])
    batched = make_env(cfg, batch_size=3)
    td = batched.reset()
    maps = batched.base_env.maps
    assert len({m.obstacles for m in maps}) == 3
    for i in range(3):
        alone = make_env(cfg, batch_size=1, maps=[maps[i]])
        assert torch.allclose(alone.reset()["ranges"][0], td["ranges"][i])


def test_fossen_model_moves_about_one_kinematic_step():
    cfg = compose(["env=fossen3dof", "env.fossen.disturbances=false"])
    env = make_env(cfg, maps=[open_map(start=(50.0, 160.0), goal=(300.0, 160.0))])
    td = env.reset()
    for _ in range(5):
        td["action"] = torch.tensor([[0.0, 1.0]])
        td = env.step(td)["next"]
    assert 60.0 < td["path_length_m"].item() < 130.0  # accelerating from rest toward 25 m/step
    assert td["nu"][0, 0].item() > 1.5


def test_the_disturbed_env_steps_alike_with_either_integrator():
    """The full env step (collisions, sensors, reward) under waves, current and wind: the compiled
    3-DOF loop and the tensor one give the same episode (float32 state; float64 inside)."""
    runs = {}
    for integrator in ("compiled", "torch"):
        cfg = compose(["+experiment=dynamic_disturbed", f"env.fossen.integrator={integrator}"])
        env = make_env(cfg, batch_size=4, seed=0)
        td = env.reset()
        gen = torch.Generator().manual_seed(0)
        observations = []
        for _ in range(25):
            td["action"] = torch.rand(4, 2, generator=gen) * 2 - 1
            td = env.step(td)["next"]
            observations.append(td["observation"].clone())
        runs[integrator] = torch.stack(observations)
    torch.testing.assert_close(runs["compiled"], runs["torch"], rtol=1e-4, atol=1e-4)


def test_bad_env_config_values():
    with pytest.raises(UsvConfigError, match=r"^env.dynamics: Invalid value 'warp', expected one"):
        compose(["env.dynamics=warp"])
    with pytest.raises(UsvConfigError, match=r"^env.observation\[1\]: Invalid value 'speed'"):
        compose(["env.observation=[position,speed]"])
    with pytest.raises(UsvConfigError, match=r"^env.n_rays: 0 must be >= 1$"):
        EnvConfig(n_rays=0)
    with pytest.raises(UsvConfigError, match=r"^env.observation: \[\] needs at least one"):
        EnvConfig(observation=[])


def test_gymnasium_adapter_passes_check_env():
    env = gymnasium.make("usv_rl/USV-v0", overrides=["map=paper"])
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (20,)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert set(info) >= {"path_length_m", "turns", "collisions", "success"}


COMPILE_REASON = "compiles with inductor (~30 s); set USV_TEST_COMPILE=1"


@pytest.mark.skipif(not os.environ.get("USV_TEST_COMPILE"), reason=COMPILE_REASON)
def test_compiled_step_matches_eager():
    overrides = ["map=random", "map.pool_size=4", "map.resample=fixed"]
    rollouts = []
    for compiled in (False, True):
        env = make_env(compose([*overrides, f"env.compiled_step={compiled}"]), batch_size=4)
        torch.manual_seed(0)
        rollouts.append(env.rollout(30, break_when_any_done=False))
    eager, compiled = rollouts
    for key in ("position", "ranges", "reward", "turns", "collisions"):
        close = torch.allclose(eager["next", key].float(), compiled["next", key].float(), atol=1e-4)
        assert close, key


def test_exploring_starts_are_clear_of_obstacles_border_and_goal():
    """env.start_anywhere_fraction: each moved start is checked by hand against every rectangle
    (grown by the clearance), the border and the goal; the others keep the map's start."""
    rects = [(60.0, 60.0, 200.0, 120.0), (100.0, 180.0, 140.0, 300.0), (230.0, 20.0, 300.0, 250.0)]
    m = open_map(start=(20.0, 20.0), goal=(260.0, 290.0), obstacles=rects)
    clearance = 8.0
    cfg = EnvConfig(start_anywhere_fraction=0.6, start_clearance_cells=clearance)
    env = USVEnv([m], cfg, RewardConfig(), batch_size=2000, seed=3)
    td = env.reset()
    xy, heading = td["position"], td["heading"]
    moved = (xy - torch.tensor(m.start)).norm(dim=-1) > 1e-6
    assert 0.5 < moved.float().mean() < 0.7
    for x, y in xy[moved].tolist():
        assert clearance <= x <= 320 - clearance and clearance <= y <= 320 - clearance
        for x0, y0, x1, y1 in rects:
            assert not (x0 - clearance < x < x1 + clearance and y0 - clearance < y < y1 + clearance)
        assert math.hypot(x - 260.0, y - 290.0) >= clearance + cfg.goal_radius_cells
    assert heading[moved].min() < -2.5 and heading[moved].max() > 2.5  # uniform headings
    assert torch.all(heading[~moved] == heading[~moved][0])
    # an env without the option starts every boat at the map's start
    plain = USVEnv([m], EnvConfig(), RewardConfig(), batch_size=50, seed=3).reset()
    assert torch.all(plain["position"] == torch.tensor(m.start))


def test_evaluation_sets_never_use_exploring_starts():
    from usv_rl.evaluation import evaluation_sets

    cfg = compose(["env.start_anywhere_fraction=1.0", "budget.eval_maps=2"])
    for _, env_cfg in evaluation_sets(cfg).values():
        assert env_cfg.env.start_anywhere_fraction == 0.0

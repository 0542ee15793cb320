"""The disturbed 3-DOF world as configs and env: what dynamic_disturbed changes, per-episode
current and wind, and the course-over-ground observation."""

from __future__ import annotations

import math

import pytest
import torch
from omegaconf import OmegaConf

from usv_rl import compose, make_env
from usv_rl.dynamics import fixed_flows, wave_force
from usv_rl.errors import UsvConfigError
from usv_rl.maps import Map

OPEN = Map(
    size=(200, 200), cell_size_m=5.0, start=(100.0, 100.0), goal=(190.0, 100.0), obstacles=()
)


def leaves(node, prefix=""):
    """Every leaf of a config as {dotted key: value}."""
    if not isinstance(node, dict):
        return {prefix: node}
    out = {}
    for key, value in node.items():
        out.update(leaves(value, f"{prefix}.{key}" if prefix else key))
    return out


def test_dynamic_disturbed_is_fossen3dof_with_the_papers_disturbances_on():
    calm = compose(["env=fossen3dof"])
    disturbed = compose(["+experiment=dynamic_disturbed"])
    a = leaves(OmegaConf.to_container(calm, resolve=True))
    b = leaves(OmegaConf.to_container(disturbed, resolve=True))
    differ = {key for key in a.keys() | b.keys() if a.get(key) != b.get(key)}
    assert differ == {"env.fossen.disturbances"}
    # What the switch turns on, in the world frame (x east, y north): ...
    cfg = OmegaConf.to_object(disturbed).env.fossen
    current, wind = fixed_flows(cfg, torch.zeros(1, 2, dtype=torch.float64))
    torch.testing.assert_close(current, torch.tensor([[-0.5, 0.0]], dtype=torch.float64))  # E->W
    torch.testing.assert_close(wind, torch.tensor([[0.0, -8.0]], dtype=torch.float64))  # from N
    t = torch.tensor([100.0], dtype=torch.float64)
    w = 0.1  # tau_w of Table 3 at t = 100 s
    want = [math.sin(w + 0.3 * math.pi), math.cos(w + 0.1 * math.pi), math.sin(w + 0.2 * math.pi)]
    torch.testing.assert_close(wave_force(t, cfg)[0], torch.tensor(want, dtype=torch.float64))
    # ... and the calm model has none of them.
    calm_fossen = OmegaConf.to_object(calm).env.fossen
    assert all(bool((f == 0).all()) for f in fixed_flows(calm_fossen, torch.zeros(1, 2)))
    assert bool((wave_force(t, calm_fossen) == 0).all())


def drawn_env(n=6, seed=0, extra=()):
    cfg = compose(["+experiment=disturbed_drawn", *extra])
    return make_env(cfg, batch_size=n, maps=[OPEN], seed=seed)


def test_each_reset_draws_each_boats_current_and_wind_in_range_and_seeded():
    env = drawn_env()
    td = env.reset()
    current, wind = td["current_mps"], td["wind_mps"]
    assert len({tuple(row) for row in current.tolist()}) == 6
    assert (current.norm(dim=-1) <= 0.5 + 1e-6).all() and (wind.norm(dim=-1) <= 8 + 1e-6).all()
    torch.testing.assert_close(drawn_env().reset()["current_mps"], current)  # same seed
    assert not torch.equal(drawn_env(seed=1).reset()["current_mps"], current)
    # The flows hold through an episode's steps and are redrawn at the next reset.
    action = torch.zeros(6, 2)
    stepped = env.step(td.set("action", action))["next"]
    torch.testing.assert_close(stepped["current_mps"], current)
    assert not torch.equal(env.reset()["current_mps"], current)


def test_a_partial_reset_redraws_only_the_reset_boats():
    env = drawn_env(n=4)
    td = env.reset()
    before = td["wind_mps"].clone()
    td = env.step(td.set("action", torch.zeros(4, 2)))["next"]
    reset = torch.tensor([True, False, True, False])
    after = env.reset(td.set("_reset", reset[:, None]))["wind_mps"]
    torch.testing.assert_close(after[~reset], before[~reset])
    assert not torch.equal(after[reset], before[reset])


def test_the_drawn_current_moves_the_boat():
    # A still boat (speed command ignored would sail it; the kinematic part is the same) in a
    # pure current drifts with that current: the current of each boat, not the fixed one.
    env = drawn_env(n=3, extra=["env.fossen.wind=false", "env.fossen.wave=false"])
    td = env.reset()
    start, current = td["position"].clone(), td["current_mps"]
    td = env.step(td.set("action", torch.zeros(3, 2)))["next"]
    heading = torch.stack([td["heading"].cos(), td["heading"].sin()], -1)
    moved_m = (td["position"] - start) * 5.0
    # Remove the boat's own motion through the water (along its heading, 2.5 m/s x 10 s at
    # most): what is left across the heading is the current's cross component times 10 s.
    across = torch.stack([-heading[:, 1], heading[:, 0]], -1)
    drift = (moved_m * across).sum(-1)
    want = (current * across).sum(-1) * 10.0
    torch.testing.assert_close(drift, want, atol=0.3, rtol=0.0)


def test_course_over_ground_is_the_ground_velocitys_direction():
    env = drawn_env(n=3)
    td = env.reset()
    # At rest in the water the boat goes where the current takes it.
    current = td["current_mps"]
    torch.testing.assert_close(td["course"], torch.atan2(current[:, 1], current[:, 0]))
    # Sailing straight on in a steady current (no wind, no waves): from the second step on the
    # boat moves at a steady ground velocity, so its course is where the step took it.
    env = drawn_env(n=3, extra=["env.fossen.wind=false", "env.fossen.wave=false"])
    td = env.reset()
    for _ in range(3):
        before = td["position"].clone()
        td = env.step(td.set("action", torch.zeros(3, 2)))["next"]
    moved = td["position"] - before
    torch.testing.assert_close(
        td["course"], torch.atan2(moved[:, 1], moved[:, 0]), atol=1e-4, rtol=0
    )
    # With no current and no speed: the heading.
    calm = make_env(compose(["env=fossen3dof"]), maps=[OPEN])
    td = calm.reset()
    torch.testing.assert_close(td["course"], td["heading"])
    # The kinematic boat moves along its heading.
    kinematic = make_env(compose(), maps=[OPEN])
    td = kinematic.step(kinematic.reset().set("action", torch.tensor([[0.5, 1.0]])))["next"]
    torch.testing.assert_close(td["course"], td["heading"])


def test_the_velocity_observation_variant_is_23_d_and_computed_by_hand():
    env = drawn_env(n=2)
    td = env.reset()
    td = env.step(td.set("action", torch.tensor([[0.3, 1.0], [-0.7, 1.0]])))["next"]
    obs = td["observation"]
    assert obs.shape == (2, 23)
    u_max = env.env_cfg.fossen.u_max_mps  # the velocity scale (env.make_env)
    # position 2, yaw_to_goal 1, ranges 16, then u / u_max, v / u_max, r, course error
    torch.testing.assert_close(obs[:, 19:21], td["nu"][:, :2] / u_max)
    torch.testing.assert_close(obs[:, 21], td["nu"][:, 2])  # r, rad/s
    to_goal = td["goal"] - td["position"]
    bearing = torch.atan2(to_goal[:, 1], to_goal[:, 0])
    error = (bearing - td["course"] + math.pi) % (2 * math.pi) - math.pi
    torch.testing.assert_close(obs[:, -1], error / math.pi)


def test_bad_flow_range_from_the_command_line_is_one_line():
    with pytest.raises(UsvConfigError, match=r"^env.fossen.current_speed_mps_range: \[0.5, 0.1\]"):
        compose(["+experiment=disturbed_drawn", "env.fossen.current_speed_mps_range=[0.5,0.1]"])


def test_figures_draw_the_fixed_current_and_wind_as_arrows():
    from matplotlib.quiver import Quiver

    from usv_rl.plots import flows_of, plot_paths

    flows = flows_of(compose(["+experiment=dynamic_disturbed"]).env)
    assert flows == {"current": pytest.approx((-0.5, 0.0)), "wind": pytest.approx((0.0, -8.0))}
    assert flows_of(compose(["env=fossen3dof"]).env) == {}
    assert flows_of(compose([]).env) == {}
    assert flows_of(compose(["+experiment=disturbed_drawn"]).env) == {}  # differs per episode
    fig = plot_paths(OPEN, {"ddpg": [[100.0, 100.0], [150.0, 120.0]]}, flows=flows)
    arrows = {q.get_label(): q for q in fig.axes[0].collections if isinstance(q, Quiver)}
    assert set(arrows) == {"current 0.5 m/s", "wind 8 m/s"}
    current, wind = arrows["current 0.5 m/s"], arrows["wind 8 m/s"]
    assert (current.U < 0).all() and (abs(current.V) < 1e-9).all()  # toward the west
    assert (abs(wind.U) < 1e-9).all() and (wind.V < 0).all()  # toward the south
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "current 0.5 m/s" in labels and "wind 8 m/s" in labels

"""Every config file composes; each experiment builds its env and agent and changes what it says."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from omegaconf import DictConfig, OmegaConf

from usv_rl import compose, make_env
from usv_rl.algos import make_agent
from usv_rl.maps import map_pool

CONF = Path(__file__).resolve().parent.parent / "conf"
GROUPS = sorted(p.name for p in CONF.iterdir() if p.is_dir() and p.name != "experiment")
OPTIONS = [(group, p.stem) for group in GROUPS for p in sorted((CONF / group).glob("*.yaml"))]
EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
SMALL = ["algo.num_envs=2", "map.pool_size=4"]  # enough to build env and agent quickly


@pytest.fixture(scope="module")
def default() -> DictConfig:
    return compose([])


def as_plain(cfg: DictConfig) -> dict:
    return OmegaConf.to_container(cfg, resolve=True)


def test_every_group_has_options_and_the_default_config_composes(default):
    assert set(GROUPS) >= {"map", "env", "reward", "algo", "logger", "budget"}
    assert (default.algo.name, default.env.dynamics, default.reward.name) == (
        "ddpg",
        "kinematic",
        "shaped",
    )
    OmegaConf.to_object(default)  # every schema's own checks run


@pytest.mark.parametrize(("group", "option"), OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_group_option_composes(group, option):
    cfg = compose([f"{group}={option}"])
    OmegaConf.to_object(cfg)
    assert group in cfg and isinstance(cfg[group], DictConfig)


def test_experiment_folder_is_not_empty_and_every_file_is_global():
    assert set(CLAIMS) <= set(EXPERIMENTS)
    for name in EXPERIMENTS:
        first = (CONF / "experiment" / f"{name}.yaml").read_text().splitlines()[0]
        assert first.strip() == "# @package _global_", name


def check_dynamic_disturbed(cfg: DictConfig, default: DictConfig) -> None:
    assert default.env.dynamics == "kinematic"
    assert cfg.env.dynamics == "fossen3dof"
    fossen = cfg.env.fossen
    assert fossen.disturbances and fossen.wave and fossen.current and fossen.wind
    assert (fossen.current_speed_mps, fossen.current_toward_deg) == (0.5, 180.0)  # east -> west
    assert (fossen.wind_speed_mps, fossen.wind_from_deg) == (8.0, 90.0)  # from the north


def check_cluttered_generalisation(cfg: DictConfig, default: DictConfig) -> None:
    assert default.map.source != "random"
    assert cfg.map.source == "random" and cfg.map.resample == "per_episode"
    assert default.budget.stop_when_solved and not cfg.budget.stop_when_solved
    assert cfg.budget.eval_maps > 0 and cfg.budget.eval_map_seed != cfg.map.seed
    train = {m.obstacles for m in map_pool(cfg.map, 8, cfg.map.seed)}
    held_out = {m.obstacles for m in map_pool(cfg.map, 8, cfg.budget.eval_map_seed)}
    assert len(train) == 8 and not train & held_out  # distinct maps, none shared


def check_no_macro_reward(cfg: DictConfig, default: DictConfig) -> None:
    assert (default.algo.n_steps, default.algo.replay) == (8, "prioritized")
    assert cfg.algo.name == "ddpg"
    assert (cfg.algo.n_steps, cfg.algo.replay) == (1, "uniform")


def check_paper_reward(cfg: DictConfig, default: DictConfig) -> None:
    assert default.reward.name == "shaped"
    assert cfg.reward.name == "paper" and cfg.reward.distance_mode == "sign"
    reward = cfg.reward
    offsets = (
        reward.yaw_offset,
        reward.steering_offset,
        reward.step,
        reward.turn,
        reward.turn_start,
    )
    assert offsets == (0.0, 0.0, 0.0, 0.0, 0.0)


def check_few_turns(cfg: DictConfig, default: DictConfig) -> None:
    assert (default.reward.turn, default.reward.turn_start) == (0.0, -3.0)
    assert cfg.reward.name == default.reward.name
    assert cfg.reward.turn < 0 and cfg.reward.turn_start == 0.0


def check_turn_aware(cfg: DictConfig, default: DictConfig) -> None:
    assert default.reward.turn_start < 0 and "turn_direction" not in default.env.observation
    assert cfg.reward == default.reward
    assert list(cfg.env.observation) == [*default.env.observation, "turn_direction"]


CLAIMS: dict[str, Callable[[DictConfig, DictConfig], None]] = {
    "turn_aware": check_turn_aware,
    "few_turns": check_few_turns,
    "dynamic_disturbed": check_dynamic_disturbed,
    "cluttered_generalisation": check_cluttered_generalisation,
    "no_macro_reward": check_no_macro_reward,
    "paper_reward": check_paper_reward,
}


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_composes_and_changes_what_it_claims(name, default):
    cfg = compose([f"+experiment={name}"])
    OmegaConf.to_object(cfg)
    assert as_plain(cfg) != as_plain(default), f"experiment {name} changes nothing"
    if name in CLAIMS:
        CLAIMS[name](cfg, default)


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_builds_its_env_and_agent(name):
    cfg = compose([f"+experiment={name}", *SMALL])
    env = make_env(cfg, batch_size=cfg.algo.num_envs)
    agent = make_agent(cfg.algo, env)
    with torch.no_grad():  # as the collectors run it
        td = env.step(agent.policy(env.reset()))
    assert td["next", "observation"].shape[0] == 2
    assert env.base_env.env_cfg.dynamics == cfg.env.dynamics

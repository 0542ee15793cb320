"""Every config composes; each default is stated once; experiments change what they claim."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import torch
import yaml
from omegaconf import DictConfig, OmegaConf

from usv_rl import compose, make_env
from usv_rl.algos import make_agent
from usv_rl.config import ALGO_SCHEMAS, SCHEMAS, Table4Config
from usv_rl.map_config import map_pool

CONF = Path(__file__).resolve().parent.parent / "conf"
APPS = ("config", "evaluate", "plan", "table4")
GLOBAL_GROUPS = ("experiment", "preset", "scenario")  # `# @package _global_` options
GROUPS = sorted(p.name for p in CONF.iterdir() if p.is_dir() and p.name not in GLOBAL_GROUPS)
OPTIONS = [(group, p.stem) for group in GROUPS for p in sorted((CONF / group).glob("*.yaml"))]
EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
PRESETS = sorted(p.stem for p in (CONF / "preset").glob("*.yaml"))
SCENARIOS = sorted(p.stem for p in (CONF / "scenario").glob("*.yaml"))
APP_OF_GROUP = {"planner": "plan", "preset": "table4"}  # groups only those apps compose
SMALL = ["algo.num_envs=2", "map.pool_size=4"]  # enough to build env and agent quickly
NODE_TYPES = typing.get_type_hints(Table4Config)  # map -> MapConfig, ..., planner -> ...


@pytest.fixture(scope="module")
def default() -> DictConfig:
    return compose([])


def as_plain(cfg: DictConfig) -> dict:
    return OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)


def leaves(node: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted keys of the non-mapping values of a nested dict."""
    if not isinstance(node, dict):
        return {prefix: node}
    found = {}
    for key, value in node.items():
        found.update(leaves(value, f"{prefix}.{key}" if prefix else str(key)))
    return found


def changed(cfg: DictConfig, base: DictConfig) -> dict[str, Any]:
    """The dotted keys whose value in cfg differs from base's, with cfg's values."""
    mine, theirs = leaves(as_plain(cfg)), leaves(as_plain(base))
    return {key: value for key, value in mine.items() if theirs[key] != value}


def raw(path: Path) -> tuple[list, dict]:
    """A YAML option's defaults list and body."""
    data = yaml.safe_load(path.read_text()) or {}
    return data.pop("defaults", []), data


def inherited(group: str, option: str) -> dict:
    """What an option of ``group`` builds on before its own body: its schema's defaults, or
    the option it extends (with that one's own body)."""
    defaults, _ = raw(CONF / group / f"{option}.yaml")
    typed = group != "algo"  # the algo node takes its option's schema
    node = OmegaConf.structured(NODE_TYPES[group]) if typed else OmegaConf.create()
    for entry in defaults:
        if entry == "_self_":
            continue
        if entry in ALGO_SCHEMAS:
            node = OmegaConf.merge(node, OmegaConf.structured(ALGO_SCHEMAS[entry]))
        else:
            node = OmegaConf.merge(
                node, inherited(group, entry), raw(CONF / group / f"{entry}.yaml")[1]
            )
    return OmegaConf.to_container(node, enum_to_str=True)


# ------------------------------------------------------------------------------ composition
def test_every_group_has_options_and_the_default_config_composes(default):
    assert set(GROUPS) >= {"map", "env", "reward", "algo", "logger", "budget", "planner"}
    assert (default.algo.name, default.env.dynamics, default.reward.name) == (
        "ddpg",
        "kinematic",
        "shaped",
    )
    OmegaConf.to_object(default)  # every schema's own checks run


@pytest.mark.parametrize(("group", "option"), OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_group_option_composes(group, option):
    cfg = compose([f"{group}={option}"], APP_OF_GROUP.get(group, "config"))
    assert group in cfg and isinstance(cfg[group], DictConfig)


@pytest.mark.parametrize("app", APPS)
def test_every_app_config_composes_with_its_schema(app):
    cfg = compose(["checkpoint=c.pt"] if app == "evaluate" else [], app)
    schema = SCHEMAS[f"{app}_schema"]
    assert OmegaConf.get_type(cfg) is schema
    assert isinstance(OmegaConf.to_object(cfg), schema)


# ------------------------------------------------------------------------------ each default once
def test_schemas_hold_every_default_and_group_options_only_what_differs():
    """A group option states no value its schema (or the option it extends) already has."""
    restated = []
    for group, option in OPTIONS:
        _, body = raw(CONF / group / f"{option}.yaml")
        parent = leaves(inherited(group, option))
        for key, value in leaves(body).items():
            if key in parent and parent[key] == value:
                restated.append(f"{group}/{option}.yaml: {key}: {value!r}")
    assert not restated, restated


@pytest.mark.parametrize(
    ("group", "name"),
    [("experiment", e) for e in EXPERIMENTS]
    + [("preset", p) for p in PRESETS]
    + [("scenario", s) for s in SCENARIOS],
)
def test_global_options_state_only_what_they_change(group, name):
    """Every value an experiment or preset sets differs from the config it is applied to."""
    defaults, body = raw(CONF / group / f"{name}.yaml")
    # `override /env: x` entries, and plain names: another option of the same group it extends
    overrides = [
        f"+{group}={d}" if isinstance(d, str) else f"{k.split()[-1].lstrip('/')}={v}"
        for d in defaults
        for k, v in ([(None, None)] if isinstance(d, str) else d.items())
    ]
    before = leaves(as_plain(compose(overrides, APP_OF_GROUP.get(group, "config"))))
    same = {k: v for k, v in leaves(body).items() if before.get(k, object()) == v}
    assert not same, same


def test_the_default_of_each_field_is_the_schema_default():
    """The dataclasses code and tests build directly are what usv-train composes (the map but
    for the paper map's own geometry)."""
    cfg = OmegaConf.to_object(compose([]))
    for group in ("env", "reward", "logger", "budget", "traffic"):
        assert getattr(cfg, group) == NODE_TYPES[group](), group
    _, paper = raw(CONF / "map" / "paper.yaml")
    assert cfg.map == dataclasses.replace(NODE_TYPES["map"](), **paper)
    assert cfg.algo == ALGO_SCHEMAS["ddpg_schema"]()


def test_no_schema_field_lacks_a_default_but_the_app_nodes():
    for schema in [*SCHEMAS.values(), *ALGO_SCHEMAS.values()]:
        for f in dataclasses.fields(schema):
            has_default = f.default is not dataclasses.MISSING or (
                f.default_factory is not dataclasses.MISSING
            )
            assert has_default or f.name in ("checkpoint",), (schema.__name__, f.name)


# ------------------------------------------------------------------------------ experiments
def test_experiment_folder_is_not_empty_and_every_file_is_global():
    assert set(CLAIMS) <= set(EXPERIMENTS)
    for group, names in (
        ("experiment", EXPERIMENTS),
        ("preset", PRESETS),
        ("scenario", SCENARIOS),
    ):
        for name in names:
            first = (CONF / group / f"{name}.yaml").read_text().splitlines()[0]
            assert first.strip() == "# @package _global_", name


def check_dynamic_disturbed(cfg: DictConfig, default: DictConfig) -> None:
    calm = compose(["env=fossen3dof"])
    assert not calm.env.fossen.disturbances
    assert changed(cfg, calm) == {"env.fossen.disturbances": True}
    fossen = cfg.env.fossen
    assert fossen.wave and fossen.current and fossen.wind
    assert (fossen.current_speed_mps, fossen.current_toward_deg) == (0.5, 180.0)  # east -> west
    assert (fossen.wind_speed_mps, fossen.wind_from_deg) == (8.0, 90.0)  # from the north


def check_cluttered_generalisation(cfg: DictConfig, default: DictConfig) -> None:
    assert default.map.source != "random"
    assert cfg.map.source == "random" and cfg.map.resample == "per_episode"
    assert default.budget.stop_when_solved and not cfg.budget.stop_when_solved
    assert (default.env.collision, cfg.env.collision) == ("block", "terminate")
    assert "turn_direction" in default.env.observation
    assert list(cfg.env.observation) == ["position", "yaw_to_goal", "ranges"]  # the paper's 19-D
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
    assert (reward.goal, reward.collision, reward.distance) == (100.0, -2.0, 1.0)
    assert (reward.yaw, reward.steering) == (1.0, 1.0)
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


def check_paper_observation(cfg: DictConfig, default: DictConfig) -> None:
    assert default.reward.turn_start < 0
    assert list(default.env.observation) == ["position", "yaw_to_goal", "ranges", "turn_direction"]
    assert set(changed(cfg, default)) == {"env.observation"}
    assert list(cfg.env.observation) == ["position", "yaw_to_goal", "ranges"]


def check_exploring_starts(cfg: DictConfig, default: DictConfig) -> None:
    assert (default.env.start_anywhere_fraction, cfg.env.start_anywhere_fraction) == (0.0, 0.5)
    assert set(changed(cfg, default)) == {"env.start_anywhere_fraction"}


def check_shortest_route_reward(cfg: DictConfig, default: DictConfig) -> None:
    assert (default.reward.distance_measure, cfg.reward.distance_measure) == (
        "straight_line",
        "shortest_route",
    )
    assert set(changed(cfg, default)) == {"reward.distance_measure"}


def check_follow_route_reward(cfg: DictConfig, default: DictConfig) -> None:
    assert (default.reward.yaw_reference, cfg.reward.yaw_reference) == ("goal", "route")
    assert set(changed(cfg, default)) == {"reward.distance_measure", "reward.yaw_reference"}
    assert cfg.reward.distance_measure == "shortest_route"


CLAIMS: dict[str, Callable[[DictConfig, DictConfig], None]] = {
    "paper_observation": check_paper_observation,
    "few_turns": check_few_turns,
    "dynamic_disturbed": check_dynamic_disturbed,
    "cluttered_generalisation": check_cluttered_generalisation,
    "exploring_starts": check_exploring_starts,
    "no_macro_reward": check_no_macro_reward,
    "paper_reward": check_paper_reward,
    "shortest_route_reward": check_shortest_route_reward,
    "follow_route_reward": check_follow_route_reward,
}


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_composes_and_changes_what_it_claims(name, default):
    cfg = compose([f"+experiment={name}"])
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


TUNING = [name for name in EXPERIMENTS if name.startswith("tune_")]


def test_every_learner_has_a_tuning_sweep_of_the_same_size():
    from usv_rl.algos import ALGORITHMS

    assert sorted(name.removeprefix("tune_") for name in TUNING) == sorted(ALGORITHMS)
    sizes = {}
    for name in TUNING:
        learner = name.removeprefix("tune_")
        params = yaml.safe_load((CONF / "experiment" / f"{name}.yaml").read_text())["hydra"][
            "sweeper"
        ]["params"]
        cfg = compose([f"+experiment={name}"])
        assert cfg.algo.name == learner and cfg.seed not in Table4Config().seeds
        size = 1
        for key, values in params.items():
            section, field = key.split(".")
            assert section == "algo" and field in cfg.algo, (name, key)  # its own parameters
            options = str(values).split(",")
            assert len(set(options)) == len(options) > 1, (name, key)
            size *= len(options)
        sizes[name] = size
    assert set(sizes.values()) == {4}, sizes


def test_the_paper_budget_has_no_time_limit_and_the_default_fifteen_minutes():
    assert compose(["budget=paper"]).budget.max_minutes is None
    assert compose([]).budget.max_minutes == 15.0
    assert compose([]).budget.total_frames is None  # each learner's own algo.total_frames

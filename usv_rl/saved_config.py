"""A run's saved config read back: today's schemas, with the saved values on top.

Checkpoints, ``config.yaml`` files and MLflow runs keep the resolved config a run was trained
with. Schemas change between versions, so reading one back is lenient: a field the saved config
lacks takes today's default, and one that no longer exists is dropped with a warning (such as
``env.kinematic.speed_control``, which ``env.speed_control`` always overrode). A field added with
a default that changes what a run does (:data:`BEFORE_ADDED`) takes instead the value every run
had before it existed, so that a resumed or re-read run keeps its own problem. Every node still
gets its schema's type and range checks.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from usv_rl.algos import ALGORITHMS
from usv_rl.budget import BudgetConfig
from usv_rl.env import EnvConfig
from usv_rl.fields import user_error
from usv_rl.map_config import MapConfig
from usv_rl.planners.sailing import PlannerConfig
from usv_rl.rewards import RewardConfig
from usv_rl.tracking import LoggerConfig
from usv_rl.traffic import TrafficConfig

NODES = {
    "map": MapConfig,
    "env": EnvConfig,
    "reward": RewardConfig,
    "logger": LoggerConfig,
    "budget": BudgetConfig,
    "planner": PlannerConfig,
    "traffic": TrafficConfig,
}


# node -> field -> the value runs saved before the field existed were trained with
BEFORE_ADDED: dict[str, dict[str, Any]] = {
    "algo": {"actor_smoothness_weight": 0.0},  # DDPG's default 2.0 since 6362964
}


def read_saved_config(saved: Mapping[str, Any]) -> DictConfig:
    """A saved config as today's schemas would compose it (nodes typed; other keys as saved)."""
    data = OmegaConf.to_container(OmegaConf.create(dict(saved)), enum_to_str=True)
    dropped: list[str] = []
    nodes = {}
    for key, value in data.items():
        if key in NODES:
            nodes[key] = _onto(NODES[key], value, key, dropped)
        elif key == "algo" and isinstance(value, Mapping) and value.get("name") in ALGORITHMS:
            schema = ALGORITHMS[value["name"]][0]
            nodes[key] = _onto(schema, _as_trained(schema, value, key), key, dropped)
        else:
            nodes[key] = value
    if dropped:
        warnings.warn(f"saved config: {', '.join(dropped)} no longer exist; ignored", stacklevel=2)
    return OmegaConf.create(nodes)


def _as_trained(schema: type, value: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``value`` with each :data:`BEFORE_ADDED` field of ``schema`` it lacks set as it was then."""
    fields = {field.name for field in dataclasses.fields(schema)}
    then = BEFORE_ADDED.get(where, {})
    return {**{k: v for k, v in then.items() if k in fields}, **value}


def _onto(schema: type, value: Any, where: str, dropped: list[str]) -> DictConfig:
    node = OmegaConf.structured(schema)
    try:
        return OmegaConf.merge(node, _known(node, value, where, dropped))
    except OmegaConfBaseException as err:
        raise user_error(err, where) from None


def _known(node: Any, value: Any, where: str, dropped: list[str]) -> Any:
    """``value`` without the keys the schema node does not have (recorded in ``dropped``)."""
    if not isinstance(node, DictConfig) or not isinstance(value, Mapping):
        return value
    kept = {}
    for key, item in value.items():
        if key in node:
            kept[key] = _known(node.get(key), item, f"{where}.{key}", dropped)
        else:
            dropped.append(f"{where}.{key}")
    return kept

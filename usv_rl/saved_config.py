"""A run's saved config read back: today's schemas, with the saved values on top.

Checkpoints, ``config.yaml`` files and MLflow runs keep the resolved config a run was trained
with. Schemas change between versions, so reading one back is lenient: a field the saved config
lacks takes today's default (or, for a field whose default changes what a run does, the value
of before it: ``ADDED_SINCE_SAVED``), and one that no longer exists is dropped with a warning
(such as ``env.kinematic.speed_control``, which ``env.speed_control`` always overrode). Every
node still gets its schema's type and range checks.
"""

from __future__ import annotations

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

# Fields added to a learner's schema with a default that changes what a run does, and the
# value that sails a run saved before them as it ran (where its saved config lacks the field).
# e75f9f5: A2C's adaptive actor rate; then its restarts
ADDED_SINCE_SAVED = {"a2c": {"target_kl": None, "restart_frames": None}}

NODES = {
    "map": MapConfig,
    "env": EnvConfig,
    "reward": RewardConfig,
    "logger": LoggerConfig,
    "budget": BudgetConfig,
    "planner": PlannerConfig,
    "traffic": TrafficConfig,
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
            value = {**ADDED_SINCE_SAVED.get(value["name"], {}), **value}
            nodes[key] = _onto(ALGORITHMS[value["name"]][0], value, key, dropped)
        else:
            nodes[key] = value
    if dropped:
        warnings.warn(f"saved config: {', '.join(dropped)} no longer exist; ignored", stacklevel=2)
    return OmegaConf.create(nodes)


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

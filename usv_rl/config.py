"""Structured configs: one dataclass schema per Hydra group, registered in Hydra's ConfigStore.

The schemas live beside the code they configure (``maps.MapConfig``, ``env.EnvConfig``, ...);
this module only assembles them, so a wrong type or an unknown key fails when Hydra composes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig

from usv_rl.algos.a2c import A2CConfig
from usv_rl.algos.ddpg import DDPGConfig
from usv_rl.budget import BudgetConfig
from usv_rl.env import EnvConfig
from usv_rl.maps import MapConfig
from usv_rl.rewards import RewardConfig
from usv_rl.table4 import Table4Config
from usv_rl.tracking import LoggerConfig

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


@dataclass
class Config:
    """The top-level config every app composes (``conf/config.yaml``)."""

    map: MapConfig = MISSING
    env: EnvConfig = MISSING
    reward: RewardConfig = MISSING
    logger: LoggerConfig = MISSING
    algo: Any = MISSING  # DDPGConfig | A2CConfig, checked by the algo file's own schema
    budget: BudgetConfig = MISSING
    seed: int = 0
    device: str = "cpu"
    resume: str | None = None  # checkpoint file, run folder or MLflow run id to continue
    run_dir: str | None = None  # output folder outside Hydra (None: Hydra's run dir)
    table4: Table4Config | None = None  # usv-table4 only (conf/experiment/table4.yaml)


def register_configs() -> None:
    """Register every group's schema as ``<group>/schema`` (idempotent)."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    cs.store(group="map", name="schema", node=MapConfig)
    cs.store(group="env", name="schema", node=EnvConfig)
    cs.store(group="reward", name="schema", node=RewardConfig)
    cs.store(group="logger", name="schema", node=LoggerConfig)
    cs.store(group="budget", name="schema", node=BudgetConfig)
    cs.store(group="algo", name="ddpg_schema", node=DDPGConfig)
    cs.store(group="algo", name="a2c_schema", node=A2CConfig)


def compose(overrides: list[str] | tuple[str, ...] = (), config_name: str = "config") -> DictConfig:
    """The config the apps see, composed from ``conf/`` with Hydra overrides."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register_configs()
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides))

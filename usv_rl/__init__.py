"""usv-rl: a TorchRL experiment framework for USV path planning."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from omegaconf import DictConfig
    from torchrl.envs import TransformedEnv

    from usv_rl.maps import Map

__all__ = ["compose", "make_env"]


def compose(overrides: Sequence[str] = ()) -> DictConfig:
    """The composed config the apps see, from ``conf/`` and Hydra overrides."""
    from usv_rl.config import compose as _compose

    return _compose(list(overrides))


def make_env(
    cfg: DictConfig,
    batch_size: int = 1,
    device: str = "cpu",
    seed: int | None = None,
    maps: Sequence[Map] | None = None,
) -> TransformedEnv:
    """The batched USV env of ``cfg`` with its observation, step-counter and reward-sum transforms.

    ``maps`` overrides the map pool built from ``cfg.map`` (for evaluation on held-out maps).
    """
    from omegaconf import OmegaConf
    from torchrl.envs import Compose, InitTracker, RewardSum, StepCounter, TransformedEnv

    from usv_rl.env import USVEnv
    from usv_rl.maps import map_pool
    from usv_rl.transforms import USVObservation

    env_cfg = OmegaConf.to_object(cfg.env)  # the dataclass, so its own checks run
    reward_cfg = OmegaConf.to_object(cfg.reward)
    if maps is None:
        maps = map_pool(cfg.map, cfg.map.pool_size, cfg.map.seed)
    base = USVEnv(
        maps,
        env_cfg,
        reward_cfg,
        batch_size=batch_size,
        resample=cfg.map.resample,
        device=device,
        seed=cfg.seed if seed is None else seed,
    )
    observation = USVObservation(
        base.map_size_cells,
        env_cfg.max_range_cells,
        env_cfg.n_rays,
        components=list(env_cfg.observation),
        velocity_scale_mps=env_cfg.fossen.u_max_mps,
        compiled=env_cfg.compiled_step,
    )
    transforms = Compose(
        observation,
        StepCounter(max_steps=env_cfg.max_steps),
        InitTracker(),
        RewardSum(),
    )
    return TransformedEnv(base, transforms)


def _register_gym() -> None:
    try:
        from usv_rl.gym_adapter import register
    except ImportError:  # gymnasium missing: the TorchRL env still works
        return
    register()


_register_gym()

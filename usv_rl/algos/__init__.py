"""Algorithms: one module of builders each, and an agent object the shared loop drives.

An agent has ``policy`` (exploring, for the collector), ``greedy_policy`` (for evaluation),
``make_collector(env, total_frames=, warmup=)``, ``learn(batch, frames) -> metrics``,
``state_dict()`` and ``load_state_dict()``.
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, OmegaConf
from torch import nn

from usv_rl.errors import UsvConfigError

ALGORITHMS = ("ddpg", "a2c")
ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU}  # for the MLPs' hidden layers

# The entries a learner needs from a collector batch; the rest (env diagnostics, counters, OU
# state, ...) is dropped before replay or GAE so it costs neither memory nor copies.
TRANSITION_KEYS: tuple[Any, ...] = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "truncated"),
)


def make_agent(cfg_algo: DictConfig | Any, env: Any) -> Any:
    """The agent named by ``cfg_algo.name``, built for ``env``."""
    cfg = OmegaConf.to_object(cfg_algo) if isinstance(cfg_algo, DictConfig) else cfg_algo
    if cfg.name == "ddpg":
        from usv_rl.algos.ddpg import DDPGAgent

        return DDPGAgent(cfg, env)
    if cfg.name == "a2c":
        from usv_rl.algos.a2c import A2CAgent

        return A2CAgent(cfg, env)
    raise UsvConfigError(f"algo.name: {cfg.name!r} is not one of {', '.join(ALGORITHMS)}")


def whole_batches(frames: int, frames_per_batch: int) -> int:
    """``frames`` rounded up to whole collector batches (what the collector collects anyway;
    asking for exactly that spares its warning)."""
    return -(-frames // frames_per_batch) * frames_per_batch


def make_batch_collector(cfg: Any, env: Any, policy: Any, *, total_frames: int = -1) -> Any:
    """The unified TorchRL ``Collector`` both algorithms use: ``[num_envs, T]`` batches.

    Batches follow each other without resets (``reset_at_each_iter=False``): the n-step replay
    transform and GAE both rely on consecutive batches of the same episodes.
    """
    from torchrl.collectors import Collector
    from torchrl.envs.utils import ExplorationType

    if env.batch_size.numel() != cfg.num_envs:
        raise UsvConfigError(
            f"algo.num_envs: {cfg.num_envs} but the env has batch_size {tuple(env.batch_size)}"
        )
    return Collector(
        env,
        policy,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        init_random_frames=cfg.init_random_frames,
        exploration_type=ExplorationType.RANDOM,
        device="cpu",
        reset_at_each_iter=False,
    )

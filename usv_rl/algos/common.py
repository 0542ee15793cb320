"""What every learner shares: MLPs, action bounds, the collector, transition keys, averages."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import StrEnum
from typing import Any

import torch
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded, TensorSpec
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP

from usv_rl.errors import UsvConfigError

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


class Activation(StrEnum):
    """The hidden layers' activation."""

    relu = "relu"
    tanh = "tanh"
    elu = "elu"


ACTIVATIONS = {Activation.relu: nn.ReLU, Activation.tanh: nn.Tanh, Activation.elu: nn.ELU}


def mlp(hidden_sizes: Sequence[int], activation: Activation, in_features: int, out: int) -> MLP:
    """A fully connected net with the given hidden sizes and activation."""
    return MLP(
        in_features=in_features,
        out_features=out,
        num_cells=[int(h) for h in hidden_sizes],
        activation_class=ACTIVATIONS[Activation(activation)],
    )


def check_collection(cfg: Any, where: str = "algo") -> None:
    """Cross-field checks of the collection settings every learner has."""
    if not cfg.hidden_sizes:
        raise UsvConfigError(f"{where}.hidden_sizes: [] needs at least one hidden layer")
    if cfg.frames_per_batch % cfg.num_envs:
        raise UsvConfigError(
            f"{where}.frames_per_batch: {cfg.frames_per_batch} is not a multiple of "
            f"num_envs={cfg.num_envs}"
        )


def action_bounds(action_spec: TensorSpec, learner: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-dimension (low, high) of a (possibly batched) Bounded action spec."""
    if not isinstance(action_spec, Bounded):
        kind = type(action_spec).__name__
        raise UsvConfigError(f"env.action_space: {learner} needs a Bounded action spec, got {kind}")
    dim = action_spec.shape[-1]
    low = torch.as_tensor(action_spec.space.low).reshape(-1, dim)[0].float()
    high = torch.as_tensor(action_spec.space.high).reshape(-1, dim)[0].float()
    return low, high


def whole_batches(frames: int, frames_per_batch: int) -> int:
    """``frames`` rounded up to whole collector batches (what the collector collects anyway;
    asking for exactly that spares its warning)."""
    return -(-frames // frames_per_batch) * frames_per_batch


def make_collector(
    cfg: Any, env: EnvBase, policy: Any, *, total_frames: int, warmup: bool = True
) -> Collector:
    """The TorchRL ``Collector`` every learner uses: ``[num_envs, T]`` batches.

    Batches follow each other without resets (``reset_at_each_iter=False``): the n-step replay
    transform and GAE both rely on consecutive batches of the same episodes. ``warmup=False``
    (resuming) skips the uniform-random warm-up frames.
    """
    if env.batch_size.numel() != cfg.num_envs:
        raise UsvConfigError(
            f"algo.num_envs: {cfg.num_envs} but the env has batch_size {tuple(env.batch_size)}"
        )
    return Collector(
        env,
        policy,
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        init_random_frames=cfg.init_random_frames if warmup else 0,
        exploration_type=ExplorationType.RANDOM,
        device="cpu",
        reset_at_each_iter=False,
    )


def mean_stats(updates: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Each statistic averaged over the gradient steps of one batch."""
    keys = {key for update in updates for key in update}
    return {key: sum(u[key] for u in updates) / len(updates) for key in sorted(keys)}

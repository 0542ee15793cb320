"""What every off-policy learner (DDPG, TD3, SAC) shares: its schema's replay and collection
fields, the n-step prioritised replay buffer of Algorithm 1, and the agent that feeds it.

How the n-step ("macro action", section 3.2.2) target is built in torchrl 0.14.1:

* The buffer is a ``LazyTensorStorage(ndim=2)`` extended with collector batches of shape
  ``[n_envs, T]``; the storage is ``[capacity / n_envs, n_envs]`` (time first), so every boat keeps
  its own column and n-step sums never cross from one boat into another.
* ``MultiStepTransform(n, gamma)`` is the buffer's transform. On ``extend`` it holds back the last
  ``n`` frames of every boat until the next batch arrives (so windows span batch boundaries), and
  for each frame ``t`` with ``m = min(n, steps to the end of the episode)`` it writes
  ``("next", "reward") = sum_{k<m} gamma^k r_{t+k}``, moves every other ``("next", ...)`` entry to
  frame ``t + m - 1`` and writes ``steps_to_next_obs = m``.
* The TD0 estimator of ``DDPGLoss`` reads ``steps_to_next_obs`` and bootstraps with ``gamma**m``.
* The transform leaves the done keys at frame ``t``; the episode end inside the window would then
  be missed and the terminal observation bootstrapped. We therefore give the transform
  ``done_keys=["done", "truncated"]`` only, so ``("next", "terminated")`` is moved like an
  observation: in the buffer it is the terminated flag of the bootstrap frame ``t + m - 1``.
  ``("next", "done")`` / ``("next", "truncated")`` stay those of frame ``t`` (the slice sampler
  finds episode boundaries with ``("next", "done")``).

Result, with ``s_{t+m}`` the stored ``("next", "observation")``::

    y = sum_{k<m} gamma^k r_{t+k} + gamma^m (1 - terminated_{t+m-1}) Q'(s_{t+m}, mu'(s_{t+m}))

With ``n_steps=1`` no transform is used and this is eq. (1) of the paper.

``TD3Loss`` and ``SACLoss`` use the same TD0 estimator on the same keys (each with its own
bootstrap value: the smaller twin target, with target-policy noise or the entropy term).
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import (
    PrioritizedSampler,
    PrioritizedSliceSampler,
    RandomSampler,
)
from torchrl.envs import MultiStepTransform
from torchrl.objectives import SoftUpdate

import usv_rl.algos.common as common
from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged

# torchrl 0.14.1's PrioritizedSampler hands numpy a tensor in np.ravel_multi_index, which
# numpy 2 answers with a DeprecationWarning on every training; the result is right. Silence that
# one warning, from that one module.
warnings.filterwarnings(
    "ignore",
    message=r"__array__ implementation doesn't accept a copy keyword",
    category=DeprecationWarning,
    module=r"torchrl\.data\.replay_buffers\.samplers\.prioritized",
)


class Replay(StrEnum):
    """How the replay buffer samples."""

    uniform = "uniform"
    prioritized = "prioritized"  # transitions by |TD error| ** alpha
    prioritized_sequences = "prioritized_sequences"  # slice_len-long runs by priority


@dataclass
class OffPolicyConfig(common.ExecutionConfig):
    """Networks, optimisation, replay and collection of an off-policy learner (``algo``)."""

    name: str = "ddpg"
    # networks (section 3.2.3; the paper's 19 inputs, 20 by default): 20 -> 256 -> 256 -> 2 actor,
    # (20 + 2) -> 256 -> 256 -> 1 critic
    hidden_sizes: list[int] = ranged(factory=lambda: [256, 256], ge=1)
    activation: common.Activation = (
        common.Activation.relu
    )  # not given in the paper; ReLU as in Lillicrap et al.
    actor_lr: float = ranged(1e-3, gt=0)
    critic_lr: float = ranged(1e-3, gt=0)
    weight_decay: float = ranged(0.0, ge=0)
    grad_clip: float | None = ranged(None, gt=0)  # max grad L2 norm per network; None: no clip
    gamma: float = ranged(0.99, gt=0, le=1)
    tau: float = ranged(0.005, gt=0, le=1)  # soft update, eq. (4)
    # replay (Algorithm 1)
    batch_size: int = ranged(256, ge=1)
    buffer_size: int = ranged(1_000_000, ge=1)
    n_steps: int = ranged(8, ge=1)  # macro-action reward sum of section 3.2.2; 1 = plain DDPG
    replay: Replay = Replay.prioritized
    alpha: float = ranged(0.6, ge=0)  # priority exponent
    beta: float = ranged(0.4, ge=0)  # importance-sampling exponent at the start ...
    beta_final: float = ranged(1.0, ge=0)  # ... annealed linearly to this over ...
    beta_annealing_frames: int = ranged(200_000, ge=1)  # ... this many frames
    slice_len: int = ranged(8, ge=1)  # sequence length for prioritized_sequences
    # collection: the paper trains 2000 episodes of at most 500 steps (<= 1M frames)
    total_frames: int = ranged(100_000, ge=1)  # frames to train for, unless budget.total_frames
    num_envs: int = ranged(16, ge=1)
    frames_per_batch: int = ranged(1024, ge=1)  # 64 steps per boat per batch
    init_random_frames: int = ranged(10_240, ge=0)
    utd_ratio: float = ranged(0.25, gt=0)  # gradient updates per collected frame
    eval_every: int = ranged(5, ge=0)  # iterations between greedy checks, unless budget.eval_every

    def __post_init__(self) -> None:
        check_fields(self, "algo")
        common.check_collection(self)
        if self.replay == Replay.prioritized_sequences and self.batch_size % self.slice_len:
            raise UsvConfigError(
                f"algo.batch_size: {self.batch_size} is not a multiple of "
                f"slice_len={self.slice_len}"
            )


def buffer_capacity(cfg: OffPolicyConfig) -> int:
    """``buffer_size`` rounded up to whole rows of ``num_envs`` boats (the ndim=2 storage size)."""
    return math.ceil(cfg.buffer_size / cfg.num_envs) * cfg.num_envs


def make_replay_buffer(
    cfg: OffPolicyConfig, device: str | torch.device = "cpu"
) -> TensorDictReplayBuffer:
    """Replay buffer of Algorithm 1: ``[n_envs, T]`` batches, n-step transform, ``replay`` sampler.

    Extend it with :func:`extend_buffer` (collector batches of shape ``[num_envs, T]``, in order).
    The storage is on ``device``. The ``prioritized`` trees stay on the CPU whatever ``device``
    is (the installed torchrl wheel has no CUDA segment trees); ``prioritized_sequences`` finds
    its slices in the storage with CPU code, so its storage stays on the CPU and samples are
    moved to ``device`` by the agent.
    """
    capacity = buffer_capacity(cfg)
    storage_device = "cpu" if cfg.replay == Replay.prioritized_sequences else device
    if cfg.replay == Replay.uniform:
        sampler = RandomSampler()
    elif cfg.replay == Replay.prioritized:
        sampler = PrioritizedSampler(
            max_capacity=capacity, alpha=cfg.alpha, beta=cfg.beta, device="cpu"
        )
    else:
        # Two-level sampling of Algorithm 1: sequence starts drawn by priority, then slice_len
        # consecutive transitions of the same boat and episode.
        sampler = PrioritizedSliceSampler(
            max_capacity=capacity,
            alpha=cfg.alpha,
            beta=cfg.beta,
            slice_len=cfg.slice_len,
            end_key=("next", "done"),
            traj_key=None,
            truncated_key=None,  # keep the stored flags: every transition has its own target
            init_key=None,
            strict_length=True,
            cache_values=True,  # boundaries are recomputed after each write, not each sample
        )
    transform = None
    if cfg.n_steps > 1:
        transform = MultiStepTransform(
            n_steps=cfg.n_steps, gamma=cfg.gamma, done_keys=["done", "truncated"]
        )
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity, ndim=2, device=storage_device),
        sampler=sampler,
        batch_size=cfg.batch_size,
        transform=transform,
    )


def extend_buffer(buffer: TensorDictReplayBuffer, data: TensorDictBase) -> torch.Tensor:
    """Write a collector batch ``[num_envs, T]`` (only the transition keys); returns indices."""
    if data.ndim != 2:
        raise ValueError(f"expected a [num_envs, T] batch, got batch_size {tuple(data.shape)}")
    return buffer.extend(data.select(*common.TRANSITION_KEYS))


def set_beta(buffer: TensorDictReplayBuffer, cfg: OffPolicyConfig, frames: int) -> float | None:
    """Anneal the importance-sampling exponent linearly to ``beta_final``; None if uniform."""
    sampler = buffer.sampler
    if not isinstance(sampler, PrioritizedSampler):
        return None
    fraction = min(1.0, frames / cfg.beta_annealing_frames)
    beta = cfg.beta + (cfg.beta_final - cfg.beta) * fraction
    sampler.beta = beta
    return beta


def updates_per_batch(cfg: OffPolicyConfig) -> int:
    """Gradient steps after each collected batch: ``round(utd_ratio * frames_per_batch)``, >= 1."""
    return max(1, round(cfg.utd_ratio * cfg.frames_per_batch))


@torch.no_grad()
def update_priorities(
    buffer: TensorDictReplayBuffer, sample: TensorDictBase, abs_td_error: torch.Tensor
) -> None:
    """Set the sampled transitions' priority to |TD error| (no-op for a uniform buffer); the
    sampler stores ``(|delta| + eps) ** alpha``. (TorchRL's ``DDPGLoss`` and ``TD3Loss`` give the
    squared error, one row per critic for TD3; ``SACLoss`` the largest absolute one: each
    learner turns its own into ``abs_td_error`` [batch].)"""
    if not isinstance(buffer.sampler, PrioritizedSampler):
        return
    buffer.update_priority(sample["index"].cpu(), abs_td_error.detach().reshape(-1).cpu())


class FusedSoftUpdate(SoftUpdate):
    """TorchRL's ``SoftUpdate`` (eq. 4: theta' <- tau theta + (1 - tau) theta') whose step is one
    fused lerp over every target tensor; ``SoftUpdate.step`` walks a TensorDict per tensor,
    about 2 ms of each 27 ms DDPG update here."""

    def init_(self) -> None:
        """TorchRL's checks and the initial copy, then the (source, target) tensor lists."""
        super().init_()
        self._source_tensors, self._target_tensors = [], []
        for key in self._sources.keys(include_nested=True, leaves_only=True):
            key = key if isinstance(key, tuple) else (key,)
            target = self._targets.get(("target_" + key[0], *key[1:]))
            self._source_tensors.append(self._sources.get(key))  # the parameters themselves,
            self._target_tensors.append(target)  # which a .to() or a load keeps

    @torch.no_grad()
    def step(self) -> None:
        """One soft update of every target tensor at once."""
        torch._foreach_lerp_(self._target_tensors, self._source_tensors, 1.0 - self.eps)


def actor_critic_adams(
    cfg: OffPolicyConfig, actor_params: TensorDictBase, critic_params: TensorDictBase
) -> dict[str, torch.optim.Optimizer]:
    """Adam over the actor's parameters (``actor_lr``); Adam over the critics' (``critic_lr``)."""
    return {
        "actor": torch.optim.Adam(
            list(actor_params.flatten_keys().values()),
            lr=cfg.actor_lr,
            weight_decay=cfg.weight_decay,
        ),
        "critic": torch.optim.Adam(
            list(critic_params.flatten_keys().values()),
            lr=cfg.critic_lr,
            weight_decay=cfg.weight_decay,
        ),
    }


def clip_gradients(optimizer: torch.optim.Optimizer, max_norm: float | None) -> None:
    """Clip the gradient norm of an optimizer's parameters when ``max_norm`` is set."""
    if max_norm is not None:
        params = [p for group in optimizer.param_groups for p in group["params"]]
        nn.utils.clip_grad_norm_(params, max_norm)


def descend(optimizer: torch.optim.Optimizer, loss: torch.Tensor, max_norm: float | None) -> None:
    """One step of ``optimizer`` down ``loss``, gradients clipped to ``max_norm`` when set."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    clip_gradients(optimizer, max_norm)
    optimizer.step()


class OffPolicyAgent(common.CollectingAgent):
    """An :class:`usv_rl.algos.Agent` that stores every batch in the replay buffer and, once
    warm-up is over, takes ``updates_per_batch`` gradient steps on samples of it.

    A learner sets ``cfg``, ``device`` (its env's), ``policy``, ``greedy_policy``, ``loss``,
    ``buffer`` and ``optimizers`` (name -> optimiser), and defines :meth:`update` (one gradient
    step on a sample) and :meth:`explore` (its exploration schedule at ``frames``).
    """

    cfg: OffPolicyConfig
    device: torch.device
    policy: Any
    greedy_policy: Any
    loss: nn.Module
    buffer: TensorDictReplayBuffer
    optimizers: dict[str, torch.optim.Optimizer]

    def update(self, sample: TensorDictBase) -> dict[str, float]:
        """One gradient step on a replay sample; each learner defines its own."""
        raise NotImplementedError(type(self).__name__)

    def explore(self, frames: int) -> dict[str, float]:
        """Set the exploration for ``frames`` collected frames; the statistics to log."""
        return {}

    @functools.cached_property
    def step(self) -> Callable[[TensorDictBase], dict[str, float]]:
        """:meth:`update`, compiled and under autocast as ``cfg.compile`` / ``cfg.amp`` say."""
        return common.accelerated(self.update, self.cfg, self.device)

    def learn(self, batch: TensorDictBase, frames: int) -> dict[str, float]:
        """Store the batch, then ``updates_per_batch`` gradient steps once warm-up is over."""
        stats = self.explore(frames)
        beta = set_beta(self.buffer, self.cfg, frames)
        if beta is not None:
            stats["per_beta"] = beta
        extend_buffer(self.buffer, batch)
        if frames < self.cfg.init_random_frames or len(self.buffer) < self.cfg.batch_size:
            return stats
        updates = [
            self.step(self.buffer.sample().to(self.device))
            for _ in range(updates_per_batch(self.cfg))
        ]
        return {**stats, **common.mean_stats(updates)}

    def state_dict(self) -> dict[str, Any]:
        """Networks with their targets, optimisers, and a summary of the replay buffer."""
        return {
            "loss": self.loss.state_dict(),
            **{f"{name}_optimizer": opt.state_dict() for name, opt in self.optimizers.items()},
            "buffer": {"transitions": len(self.buffer)},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved (the replay buffer starts empty)."""
        self.loss.load_state_dict(state["loss"])
        for name, optimizer in self.optimizers.items():
            optimizer.load_state_dict(state[f"{name}_optimizer"])

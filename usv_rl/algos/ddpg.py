"""DDPG builders for the USV task (paper sections 2.1, 3.2.2, 3.2.3 and Algorithm 1).

Shaped like TorchRL's ``sota-implementations/ddpg/utils.py``: one small builder per piece
(actor, critic, OU exploration, loss, soft update, optimizers, replay buffer) and
:func:`ddpg_update` for one gradient step. One algorithm, its schema and its agent, a little
over 400 lines because the n-step replay below is explained where it is built.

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
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, NamedTuple

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer, TensorSpec
from torchrl.data.replay_buffers.samplers import (
    PrioritizedSampler,
    PrioritizedSliceSampler,
    RandomSampler,
)
from torchrl.envs import EnvBase, MultiStepTransform
from torchrl.modules import OrnsteinUhlenbeckProcessModule, TanhModule, ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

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
class DDPGConfig:
    """DDPG hyperparameters (Hydra node ``algo``); the paper's numbers where it gives them."""

    name: str = "ddpg"
    # networks (section 3.2.3): 19 -> 256 -> 256 -> 2 actor, (19 + 2) -> 256 -> 256 -> 1 critic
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
    # OU exploration (Algorithm 1 line 4): dx = theta (mu - x) dt + sigma sqrt(dt) W
    ou_theta: float = ranged(0.15, gt=0)
    ou_sigma: float = ranged(0.2, gt=0)
    ou_sigma_min: float = ranged(0.05, ge=0)  # sigma anneals linearly to this over ...
    ou_annealing_frames: int = ranged(150_000, ge=1)  # ... this many frames
    ou_dt: float = ranged(1.0, gt=0)  # Lillicrap et al.'s step; stationary std ~0.38, ~7 steps
    # collection: the paper trains 2000 episodes of at most 500 steps (<= 1M frames)
    num_envs: int = ranged(16, ge=1)
    frames_per_batch: int = ranged(1024, ge=1)  # 64 steps per boat per batch
    init_random_frames: int = ranged(10_240, ge=0)
    utd_ratio: float = ranged(0.25, gt=0)  # gradient updates per collected frame

    def __post_init__(self) -> None:
        check_fields(self, "algo")
        common.check_collection(self)
        if not self.ou_sigma_min <= self.ou_sigma:
            raise UsvConfigError(
                f"algo.ou_sigma_min: {self.ou_sigma_min} must be <= ou_sigma={self.ou_sigma}"
            )
        if self.replay == Replay.prioritized_sequences and self.batch_size % self.slice_len:
            raise UsvConfigError(
                f"algo.batch_size: {self.batch_size} is not a multiple of "
                f"slice_len={self.slice_len}"
            )


class DDPGOptimizers(NamedTuple):
    """The two Adams: one over the actor's parameters, one over the critic's."""

    actor: torch.optim.Optimizer
    critic: torch.optim.Optimizer


def make_actor(cfg: DDPGConfig, obs_dim: int, action_spec: TensorSpec) -> TensorDictSequential:
    """mu(s): ``observation`` -> MLP (19 -> 256 -> 256 -> 2) -> tanh onto the box -> ``action``."""
    low, high = common.action_bounds(action_spec, "DDPG")
    net = common.mlp(cfg.hidden_sizes, cfg.activation, obs_dim, low.numel())
    return TensorDictSequential(
        TensorDictModule(net, in_keys=["observation"], out_keys=["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], low=low, high=high),
    )


def make_critic(cfg: DDPGConfig, obs_dim: int, action_dim: int) -> ValueOperator:
    """Q(s, a): (``observation``, ``action``) -> 256 -> 256 -> 1 ``state_action_value``."""
    # The paper's "input layer: total state and action size 20" is a typo: 19 + 2 = 21.
    net = common.mlp(cfg.hidden_sizes, cfg.activation, obs_dim + action_dim, 1)
    return ValueOperator(net, in_keys=["observation", "action"])


def make_exploration_policy(
    actor: TensorDictSequential, cfg: DDPGConfig, action_spec: TensorSpec
) -> TensorDictSequential:
    """beta = mu(s) + OU noise, clipped onto the action box; the noise restarts where ``is_init``.

    TorchRL's OU module keeps the noise state in ``_ou_prev_noise`` (carried by the collector,
    excluded from its output as a private key) and zeroes it where ``is_init`` is set (the env's
    ``InitTracker``). Sigma is annealed over *training frames* through the module's ``eps`` factor
    (``action = mu + eps * x`` with ``eps`` from 1 to ``ou_sigma_min / ou_sigma``): the module's own
    ``sigma_min`` schedule counts steps of the current episode, so it is left off.
    Call :func:`set_exploration_frames` once per collected batch.
    """
    low, high = common.action_bounds(action_spec, "DDPG")
    ou = OrnsteinUhlenbeckProcessModule(
        spec=Bounded(low=low, high=high, shape=low.shape),
        eps_init=1.0,
        eps_end=cfg.ou_sigma_min / cfg.ou_sigma,
        annealing_num_steps=cfg.ou_annealing_frames,
        theta=cfg.ou_theta,
        mu=0.0,
        sigma=cfg.ou_sigma,
        dt=cfg.ou_dt,
        sigma_min=None,
        safe=True,
    )
    return TensorDictSequential(actor, ou)


def ou_module(policy: TensorDictSequential) -> OrnsteinUhlenbeckProcessModule:
    """The OU module of an exploration policy built by :func:`make_exploration_policy`."""
    module = policy.module[-1]
    if not isinstance(module, OrnsteinUhlenbeckProcessModule):
        raise TypeError(f"the last module of the policy is {type(module).__name__}, not OU")
    return module


def set_exploration_frames(policy: TensorDictSequential, frames: int) -> float:
    """Set the OU annealing factor for ``frames`` collected frames; returns the effective sigma.

    Closed form of ``OrnsteinUhlenbeckProcessModule.step(frames)`` from a fresh module, which in
    torchrl 0.14.1 is a Python loop of one tensor op per frame.
    """
    ou = ou_module(policy)
    eps_init, eps_end = float(ou.eps_init), float(ou.eps_end)
    fraction = min(1.0, frames / ou.annealing_num_steps)
    eps = max(eps_end, eps_init - (eps_init - eps_end) * fraction)
    ou.eps.fill_(eps)
    return eps * float(ou.ou.sigma)


def make_loss(cfg: DDPGConfig, actor: TensorDictSequential, critic: ValueOperator) -> DDPGLoss:
    """``DDPGLoss`` with target actor and critic (eqs. 1, 5, 8) and a TD0 estimator of ``gamma``."""
    loss = DDPGLoss(actor, critic, loss_function="l2", delay_actor=True, delay_value=True)
    # TD0 bootstraps with gamma ** steps_to_next_obs when the n-step transform wrote that key.
    loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
    return loss


def make_target_updater(loss: DDPGLoss, cfg: DDPGConfig) -> SoftUpdate:
    """Eq. (4): theta' <- tau * theta + (1 - tau) * theta' for both target networks."""
    return SoftUpdate(loss, tau=cfg.tau)


def make_optimizers(cfg: DDPGConfig, loss: DDPGLoss) -> DDPGOptimizers:
    """One Adam for the actor's parameters, one for the critic's (learning rates of 3.2.3)."""
    actor_params = list(loss.actor_network_params.flatten_keys().values())
    critic_params = list(loss.value_network_params.flatten_keys().values())
    return DDPGOptimizers(
        actor=torch.optim.Adam(actor_params, lr=cfg.actor_lr, weight_decay=cfg.weight_decay),
        critic=torch.optim.Adam(critic_params, lr=cfg.critic_lr, weight_decay=cfg.weight_decay),
    )


def buffer_capacity(cfg: DDPGConfig) -> int:
    """``buffer_size`` rounded up to whole rows of ``num_envs`` boats (the ndim=2 storage size)."""
    return math.ceil(cfg.buffer_size / cfg.num_envs) * cfg.num_envs


def make_replay_buffer(
    cfg: DDPGConfig, device: str | torch.device = "cpu"
) -> TensorDictReplayBuffer:
    """Replay buffer of Algorithm 1: ``[n_envs, T]`` batches, n-step transform, ``replay`` sampler.

    Extend it with :func:`extend_buffer` (collector batches of shape ``[num_envs, T]``, in order).
    The ``prioritized`` trees stay on the CPU whatever ``device`` is (the installed torchrl wheel
    has no CUDA segment trees); ``prioritized_sequences`` has no such option, so keep its storage
    on the CPU.
    """
    capacity = buffer_capacity(cfg)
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
        storage=LazyTensorStorage(capacity, ndim=2, device=device),
        sampler=sampler,
        batch_size=cfg.batch_size,
        transform=transform,
    )


def extend_buffer(buffer: TensorDictReplayBuffer, data: TensorDictBase) -> torch.Tensor:
    """Write a collector batch ``[num_envs, T]`` (only the transition keys); returns indices."""
    if data.ndim != 2:
        raise ValueError(f"expected a [num_envs, T] batch, got batch_size {tuple(data.shape)}")
    return buffer.extend(data.select(*common.TRANSITION_KEYS))


def set_beta(buffer: TensorDictReplayBuffer, cfg: DDPGConfig, frames: int) -> float | None:
    """Anneal the importance-sampling exponent linearly to ``beta_final``; None if uniform."""
    sampler = buffer.sampler
    if not isinstance(sampler, PrioritizedSampler):
        return None
    fraction = min(1.0, frames / cfg.beta_annealing_frames)
    beta = cfg.beta + (cfg.beta_final - cfg.beta) * fraction
    sampler.beta = beta
    return beta


def updates_per_batch(cfg: DDPGConfig) -> int:
    """Gradient steps after each collected batch: ``round(utd_ratio * frames_per_batch)``, >= 1."""
    return max(1, round(cfg.utd_ratio * cfg.frames_per_batch))


@torch.no_grad()
def update_priorities(
    buffer: TensorDictReplayBuffer, sample: TensorDictBase, loss_td: Mapping[str, torch.Tensor]
) -> None:
    """Set the sampled transitions' priority to |TD error| (no-op for a uniform buffer).

    ``DDPGLoss`` writes the *squared* error under ``td_error``; its square root is |delta|.
    The sampler stores ``(|delta| + eps) ** alpha``.
    """
    if not isinstance(buffer.sampler, PrioritizedSampler):
        return
    priority = loss_td["td_error"].detach().reshape(-1).clamp_min(0.0).sqrt()
    buffer.update_priority(sample["index"], priority)


def _clip(optimizer: torch.optim.Optimizer, max_norm: float | None) -> None:
    """Clip the gradient norm of an optimizer's parameters when ``max_norm`` is set."""
    if max_norm is not None:
        params = [p for group in optimizer.param_groups for p in group["params"]]
        nn.utils.clip_grad_norm_(params, max_norm)


def ddpg_update(
    batch: TensorDictBase,
    loss: DDPGLoss,
    optimizers: DDPGOptimizers,
    target_updater: SoftUpdate,
    buffer: TensorDictReplayBuffer,
    cfg: DDPGConfig,
) -> dict[str, float]:
    """One step of Algorithm 1 lines 17-19: critic, then actor, then targets; and priorities."""
    loss_value, metadata = loss.loss_value(batch)
    optimizers.critic.zero_grad(set_to_none=True)
    loss_value.backward()
    _clip(optimizers.critic, cfg.grad_clip)
    optimizers.critic.step()

    # The actor's gradient (eq. 8) goes through the critic just updated; critic weights detached.
    loss_actor, _ = loss.loss_actor(batch)
    optimizers.actor.zero_grad(set_to_none=True)
    loss_actor.backward()
    _clip(optimizers.actor, cfg.grad_clip)
    optimizers.actor.step()

    target_updater.step()
    update_priorities(buffer, batch, metadata)
    stats = torch.stack(
        [
            loss_value.detach(),
            loss_actor.detach(),
            metadata["pred_value"].mean(),
            metadata["target_value"].mean(),
            metadata["td_error"].sqrt().mean(),
        ]
    ).tolist()
    names = ("loss_value", "loss_actor", "q_pred", "q_target", "td_abs")
    return dict(zip(names, stats, strict=True))


class DDPGAgent:
    """The pieces above wired together as an :class:`usv_rl.algos.Agent` for the training loop."""

    def __init__(self, cfg: DDPGConfig, env: EnvBase) -> None:
        self.cfg = cfg
        obs_dim = env.observation_spec["observation"].shape[-1]
        self.actor = make_actor(cfg, obs_dim, env.action_spec)
        self.critic = make_critic(cfg, obs_dim, env.action_spec.shape[-1])
        self.policy = make_exploration_policy(self.actor, cfg, env.action_spec)
        self.loss = make_loss(cfg, self.actor, self.critic)
        self.target_updater = make_target_updater(self.loss, cfg)
        self.optimizers = make_optimizers(cfg, self.loss)
        self.buffer = make_replay_buffer(cfg)

    @property
    def greedy_policy(self) -> TensorDictSequential:
        """mu(s) without noise, for evaluation."""
        return self.actor

    def make_collector(self, env: EnvBase, *, total_frames: int, warmup: bool = True) -> Collector:
        """The collector; ``warmup=False`` (resuming) skips the random warm-up frames."""
        return common.make_collector(
            self.cfg, env, self.policy, total_frames=total_frames, warmup=warmup
        )

    def learn(self, batch: TensorDictBase, frames: int) -> dict[str, float]:
        """Store the batch, then ``updates_per_batch`` gradient steps once warm-up is over."""
        stats = {"ou_sigma": set_exploration_frames(self.policy, frames)}
        beta = set_beta(self.buffer, self.cfg, frames)
        if beta is not None:
            stats["per_beta"] = beta
        extend_buffer(self.buffer, batch)
        if frames < self.cfg.init_random_frames or len(self.buffer) < self.cfg.batch_size:
            return stats
        updates = [
            ddpg_update(
                self.buffer.sample(),
                self.loss,
                self.optimizers,
                self.target_updater,
                self.buffer,
                self.cfg,
            )
            for _ in range(updates_per_batch(self.cfg))
        ]
        return {**stats, **common.mean_stats(updates)}

    def state_dict(self) -> dict[str, Any]:
        """Networks with their targets, optimisers, and a summary of the replay buffer."""
        return {
            "loss": self.loss.state_dict(),
            "actor_optimizer": self.optimizers.actor.state_dict(),
            "critic_optimizer": self.optimizers.critic.state_dict(),
            "buffer": {"transitions": len(self.buffer)},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved (the replay buffer starts empty)."""
        self.loss.load_state_dict(state["loss"])
        self.optimizers.actor.load_state_dict(state["actor_optimizer"])
        self.optimizers.critic.load_state_dict(state["critic_optimizer"])

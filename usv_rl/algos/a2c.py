"""Advantage Actor-Critic builders: the paper's "full Actor-Critic" baseline of Table 4.

Shaped like TorchRL's ``sota-implementations/a2c``: a stochastic ``ProbabilisticActor`` and a
state-value ``ValueOperator`` of the same sizes as DDPG's networks, ``A2CLoss`` with an entropy
bonus, and generalised advantage estimation (``GAE``) on every collected ``[num_envs, T]`` batch.
A2C is on-policy: each batch is used for ``updates_per_batch`` gradient steps, then dropped.

The policy follows the env's action spec:

* ``Bounded`` (``env.action_space=continuous``): MLP -> (loc, scale) with ``NormalParamExtractor``
  (scale through a biased softplus, ``init_scale`` where the network outputs 0) -> ``TanhNormal``
  squashed onto the action box. Its deterministic action is ``tanh(loc)`` mapped onto the box.
  ``TanhNormal`` has no closed-form entropy, so ``A2CLoss`` estimates it from
  ``samples_mc_entropy`` samples.
* ``Categorical`` (``env=discrete5``): MLP -> logits -> ``torch.distributions.Categorical`` over
  the action indices; its deterministic action is the argmax.

Per batch, with ``V`` the critic, ``d`` = ``("next", "done")`` and ``term`` = ``terminated``::

    delta_t = r_t + gamma (1 - term_t) V(s'_t) - V(s_t)
    A_t = delta_t + gamma lambda (1 - d_t) A_{t+1}              (GAE, per boat, backwards in t)
    loss = -mean(log pi(a_t | s_t) A_t) + critic_coef mean((A_t + V_old(s_t) - V(s_t))^2)
           - entropy_coef mean(H[pi(. | s_t)])

``A_t`` is standardised over the batch when ``normalize_advantage`` (the critic target is not).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictModuleBase
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded, Categorical, TensorSpec
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import A2CLoss, ValueEstimators

import usv_rl.algos.common as common
from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged


class CriticLoss(StrEnum):
    """The critic's regression loss."""

    l2 = "l2"
    smooth_l1 = "smooth_l1"
    l1 = "l1"


@dataclass
class A2CConfig:
    """A2C hyperparameters (Hydra node ``algo``); sizes and learning rate as the paper's DDPG."""

    name: str = "a2c"
    # networks: actor 19 -> 256 -> 256 -> 2 x (loc, scale) or 5 logits; critic 19 -> 256 -> 256 -> 1
    hidden_sizes: list[int] = ranged(factory=lambda: [256, 256], ge=1)
    activation: common.Activation = common.Activation.tanh
    init_scale: float = ranged(1.0, gt=0)  # policy std (before tanh) where the scale output is 0
    min_scale: float = ranged(1e-4, gt=0)  # lower bound of that std
    # optimisation: one Adam over actor and critic
    lr: float = ranged(1e-3, gt=0)  # the paper's learning rate (section 3.2.3)
    anneal_lr: bool = False  # decay lr linearly to 0 over lr_annealing_frames
    lr_annealing_frames: int = ranged(1_000_000, ge=1)
    max_grad_norm: float | None = ranged(0.5, gt=0)  # L2 clip over all parameters; None: none
    updates_per_batch: int = ranged(1, ge=1)  # gradient steps on each whole batch (1 = A2C)
    # loss
    gamma: float = ranged(0.99, gt=0, le=1)
    gae_lambda: float = ranged(0.95, gt=0, le=1)
    normalize_advantage: bool = True  # standardise the advantages of each batch
    entropy_coef: float = ranged(0.01, ge=0)
    critic_coef: float = ranged(0.5, ge=0)
    critic_loss: CriticLoss = CriticLoss.l2
    samples_mc_entropy: int = ranged(1, ge=1)  # Monte-Carlo samples for the TanhNormal entropy
    # collection: on-policy, no replay
    num_envs: int = ranged(16, ge=1)
    frames_per_batch: int = ranged(1024, ge=1)  # 64 steps per boat per batch
    init_random_frames: int = ranged(0, ge=0)  # uniform-random warm-up frames (no learning)

    def __post_init__(self) -> None:
        check_fields(self, "algo")
        common.check_collection(self)
        if not self.init_scale > self.min_scale:
            raise UsvConfigError(
                f"algo.init_scale: {self.init_scale} must be > min_scale={self.min_scale}"
            )


def make_actor(cfg: A2CConfig, obs_dim: int, action_spec: TensorSpec) -> ProbabilisticActor:
    """pi(a|s): TanhNormal on a Bounded action spec, Categorical on a Categorical one."""
    if isinstance(action_spec, Bounded):
        low, high = common.action_bounds(action_spec, "A2C")
        scale_mapping = f"biased_softplus_{cfg.init_scale!r}_{cfg.min_scale!r}"
        net = nn.Sequential(
            common.mlp(cfg.hidden_sizes, cfg.activation, obs_dim, 2 * low.numel()),
            NormalParamExtractor(scale_mapping=scale_mapping, scale_lb=cfg.min_scale),
        )
        module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
        return ProbabilisticActor(
            module,
            in_keys=["loc", "scale"],
            spec=Bounded(low=low, high=high, shape=low.shape),
            distribution_class=TanhNormal,
            distribution_kwargs={"low": low, "high": high, "tanh_loc": False},
            return_log_prob=True,
            default_interaction_type=ExplorationType.RANDOM,
        )
    if isinstance(action_spec, Categorical):
        n = int(action_spec.n)
        net = common.mlp(cfg.hidden_sizes, cfg.activation, obs_dim, n)
        module = TensorDictModule(net, in_keys=["observation"], out_keys=["logits"])
        return ProbabilisticActor(
            module,
            in_keys=["logits"],
            spec=Categorical(n=n, shape=(), dtype=action_spec.dtype),
            distribution_class=torch.distributions.Categorical,
            return_log_prob=True,
            default_interaction_type=ExplorationType.RANDOM,
        )
    kind = type(action_spec).__name__
    raise UsvConfigError(f"env.action_space: A2C needs a Bounded or Categorical spec, got {kind}")


def make_critic(cfg: A2CConfig, obs_dim: int) -> ValueOperator:
    """V(s): ``observation`` -> 256 -> 256 -> 1 ``state_value``."""
    return ValueOperator(
        common.mlp(cfg.hidden_sizes, cfg.activation, obs_dim, 1), in_keys=["observation"]
    )


def make_loss(cfg: A2CConfig, actor: ProbabilisticActor, critic: ValueOperator) -> A2CLoss:
    """``A2CLoss`` (entropy bonus, weighted critic loss) with a GAE value estimator."""
    loss = A2CLoss(
        actor_network=actor,
        critic_network=critic,
        entropy_bonus=cfg.entropy_coef > 0,
        samples_mc_entropy=cfg.samples_mc_entropy,
        entropy_coeff=cfg.entropy_coef,
        critic_coeff=cfg.critic_coef,
        loss_critic_type=str(cfg.critic_loss),
    )
    loss.make_value_estimator(
        ValueEstimators.GAE,
        gamma=cfg.gamma,
        lmbda=cfg.gae_lambda,
        average_gae=cfg.normalize_advantage,
    )
    return loss


@torch.no_grad()
def compute_advantage(loss: A2CLoss, batch: TensorDictBase) -> TensorDictBase:
    """Write ``advantage``, ``value_target`` and ``state_value`` into a ``[N, T]`` batch (GAE)."""
    if batch.ndim != 2:
        raise ValueError(f"expected a [num_envs, T] batch, got batch_size {tuple(batch.shape)}")
    params = loss.critic_network_params.detach()
    return loss.value_estimator(batch, params=params, target_params=params)


def make_optimizer(cfg: A2CConfig, loss: A2CLoss) -> torch.optim.Adam:
    """One Adam over the actor's and the critic's parameters."""
    return torch.optim.Adam(loss.parameters(), lr=cfg.lr)


def learning_rate(cfg: A2CConfig, frames: int) -> float:
    """``lr``, or with ``anneal_lr`` decayed linearly to 0 at ``lr_annealing_frames``."""
    if not cfg.anneal_lr:
        return cfg.lr
    return cfg.lr * max(0.0, 1.0 - frames / cfg.lr_annealing_frames)


def a2c_update(
    batch: TensorDictBase, loss: A2CLoss, optimizer: torch.optim.Optimizer, cfg: A2CConfig
) -> dict[str, float]:
    """One gradient step on the whole batch (which already holds its advantages)."""
    loss_td = loss(batch)
    total = loss_td["loss_objective"] + loss_td["loss_critic"]
    if "loss_entropy" in loss_td:
        total = total + loss_td["loss_entropy"]
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    params = [p for group in optimizer.param_groups for p in group["params"]]
    max_norm = float("inf") if cfg.max_grad_norm is None else cfg.max_grad_norm
    grad_norm = nn.utils.clip_grad_norm_(params, max_norm)  # the norm before clipping
    optimizer.step()
    stats = {k: float(v.detach()) for k, v in loss_td.items() if k.startswith("loss_")}
    if "entropy" in loss_td:
        stats["entropy"] = float(loss_td["entropy"])
    stats["loss"] = float(total.detach())
    stats["grad_norm"] = float(grad_norm)
    return stats


class GreedyPolicy(TensorDictModuleBase):
    """An actor run under ``ExplorationType.DETERMINISTIC``: tanh(loc) or argmax(logits)."""

    def __init__(self, actor: ProbabilisticActor) -> None:
        super().__init__()
        self.actor = actor
        self.in_keys = list(actor.in_keys)
        self.out_keys = list(actor.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The actor's deterministic action, whatever exploration context the caller is in."""
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            return self.actor(tensordict)


class A2CAgent:
    """The pieces above wired together as an :class:`usv_rl.algos.Agent` for the training loop."""

    def __init__(self, cfg: A2CConfig, env: EnvBase) -> None:
        self.cfg = cfg
        obs_dim = env.observation_spec["observation"].shape[-1]
        self.actor = make_actor(cfg, obs_dim, env.action_spec)
        self.critic = make_critic(cfg, obs_dim)
        self.loss = make_loss(cfg, self.actor, self.critic)
        self.optimizer = make_optimizer(cfg, self.loss)
        self.greedy_policy = GreedyPolicy(self.actor)
        self._random_frames = cfg.init_random_frames

    @property
    def policy(self) -> ProbabilisticActor:
        """The stochastic actor (samples under the collector's RANDOM exploration type)."""
        return self.actor

    def make_collector(self, env: EnvBase, *, total_frames: int, warmup: bool = True) -> Collector:
        """The collector; ``warmup=False`` (resuming) skips the random warm-up frames."""
        self._random_frames = self.cfg.init_random_frames if warmup else 0
        return common.make_collector(
            self.cfg, env, self.policy, total_frames=total_frames, warmup=warmup
        )

    def learn(self, batch: TensorDictBase, frames: int) -> dict[str, float]:
        """GAE on the batch, then ``updates_per_batch`` gradient steps on all of it."""
        lr = learning_rate(self.cfg, frames)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        stats = {"lr": lr}
        if frames - batch.numel() < self._random_frames:  # collected by the random policy
            return stats
        data = compute_advantage(self.loss, batch.select(*common.TRANSITION_KEYS))
        stats["advantage_abs"] = float(data["advantage"].abs().mean())
        stats["value"] = float(data["state_value"].mean())
        stats["value_target"] = float(data["value_target"].mean())
        updates = [
            a2c_update(data, self.loss, self.optimizer, self.cfg)
            for _ in range(self.cfg.updates_per_batch)
        ]
        return {**stats, **common.mean_stats(updates)}

    def state_dict(self) -> dict[str, Any]:
        """Actor and critic parameters and the optimiser state."""
        return {"loss": self.loss.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])

"""Soft Actor-Critic builders (Haarnoja et al. 2018) from TorchRL parts, on DDPG's replay.

A ``TanhNormal`` policy (the stochastic actor A2C and PPO use), two Q critics of DDPG's shape
with target copies, and a learned temperature, all in ``SACLoss``; the 8-step prioritised
replay and the collection are DDPG's (:mod:`usv_rl.algos.replay`). With ``a'`` drawn from the
policy at ``s'``::

    V'(s') = min_i Q'_i(s', a') - alpha log pi(a'|s')
    y = sum_{k<m} gamma^k r_{t+k} + gamma^m (1 - terminated) V'(s')
    critic loss = sum_i l2(Q_i(s, a), y)
    actor loss = alpha log pi(a~|s) - min_i Q_i(s, a~),  a~ ~ pi(.|s)
    temperature loss = -log(alpha) (log pi(a~|s) + target_entropy)

Exploration is the policy's own sampling; the greedy policy is ``tanh(loc)`` on the box.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.data import TensorDictReplayBuffer, TensorSpec
from torchrl.envs import EnvBase
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import SACLoss, ValueEstimators

import usv_rl.algos.common as common
import usv_rl.algos.ddpg as ddpg
import usv_rl.algos.replay as replay
from usv_rl.errors import UsvConfigError
from usv_rl.fields import ranged


@dataclass
class SACConfig(replay.OffPolicyConfig):
    """SAC hyperparameters (Hydra node ``algo``): the off-policy ones, the policy's scale and
    the temperature."""

    name: str = "sac"
    init_scale: float = ranged(1.0, gt=0)  # policy std (before tanh) where the scale output is 0
    min_scale: float = ranged(1e-4, gt=0)  # lower bound of that std
    alpha_init: float = ranged(1.0, gt=0)  # the entropy temperature at the start ...
    fixed_alpha: bool = False  # ... kept, or learned towards target_entropy with ...
    alpha_lr: float = ranged(3e-4, gt=0)  # ... this learning rate
    target_entropy: float | None = ranged(None)  # None: -(action dimensions)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.init_scale > self.min_scale:
            raise UsvConfigError(
                f"algo.init_scale: {self.init_scale} must be > min_scale={self.min_scale}"
            )


def make_loss(
    cfg: SACConfig, actor: ProbabilisticActor, critic: ValueOperator, action_spec: TensorSpec
) -> SACLoss:
    """``SACLoss`` (v2: no state-value net) with two critics, their targets, and TD0."""
    low, _ = common.action_bounds(action_spec, "SAC")
    target = -float(low.numel()) if cfg.target_entropy is None else cfg.target_entropy
    loss = SACLoss(
        actor,
        critic,
        num_qvalue_nets=2,
        loss_function="l2",
        alpha_init=cfg.alpha_init,
        fixed_alpha=cfg.fixed_alpha,
        target_entropy=target,
        delay_qvalue=True,
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
    return loss


def make_optimizers(cfg: SACConfig, loss: SACLoss) -> dict[str, torch.optim.Optimizer]:
    """Adam over the actor, Adam over both critics, and (learned alpha) Adam over log alpha."""
    optimizers = replay.actor_critic_adams(
        cfg, loss.actor_network_params, loss.qvalue_network_params
    )
    if not cfg.fixed_alpha:
        optimizers["alpha"] = torch.optim.Adam([loss.log_alpha], lr=cfg.alpha_lr)
    return optimizers


def sac_update(
    batch: TensorDictBase,
    loss: SACLoss,
    optimizers: dict[str, torch.optim.Optimizer],
    target_updater: replay.FusedSoftUpdate,
    buffer: TensorDictReplayBuffer,
    cfg: SACConfig,
) -> dict[str, float]:
    """One step on critics, actor and temperature (their gradients do not mix), then the
    target critics; and the priorities."""
    loss_td = loss(batch)
    total = loss_td["loss_qvalue"] + loss_td["loss_actor"] + loss_td["loss_alpha"]
    for optimizer in optimizers.values():
        optimizer.zero_grad(set_to_none=True)
    total.backward()
    replay.clip_gradients(optimizers["critic"], cfg.grad_clip)
    replay.clip_gradients(optimizers["actor"], cfg.grad_clip)
    for optimizer in optimizers.values():
        optimizer.step()
    target_updater.step()
    replay.update_priorities(buffer, batch, batch["td_error"])  # SACLoss: max_i |delta_i|
    keys = ("loss_qvalue", "loss_actor", "loss_alpha", "alpha", "entropy")
    values = torch.stack([loss_td[key].detach().reshape(()) for key in keys]).tolist()
    return dict(zip(keys, values, strict=True))


class SACAgent(replay.OffPolicyAgent):
    """The pieces above wired together as an :class:`usv_rl.algos.Agent` for the training loop."""

    def __init__(self, cfg: SACConfig, env: EnvBase) -> None:
        self.cfg, self.device = cfg, env.device
        obs_dim = env.observation_spec["observation"].shape[-1]
        self.actor = common.make_stochastic_actor(
            cfg, obs_dim, env.action_spec, "SAC", common.PolicyScale.state, loc_bound=None
        )
        self.actor.to(self.device)
        critic = ddpg.make_critic(cfg, obs_dim, env.action_spec.shape[-1]).to(self.device)
        self.policy = self.actor  # samples under the collector's RANDOM exploration type
        self.greedy_policy = common.GreedyPolicy(self.actor)
        self.loss = make_loss(cfg, self.actor, critic, env.action_spec)
        self.target_updater = replay.FusedSoftUpdate(self.loss, tau=cfg.tau)
        self.optimizers = make_optimizers(cfg, self.loss)
        self.buffer = replay.make_replay_buffer(cfg, self.device)

    def update(self, sample: TensorDictBase) -> dict[str, float]:
        """One SAC step on a replay sample."""
        return sac_update(
            sample, self.loss, self.optimizers, self.target_updater, self.buffer, self.cfg
        )

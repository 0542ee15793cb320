"""TD3 builders (Fujimoto et al. 2018) from TorchRL parts, in the loop and replay DDPG uses.

TD3 is DDPG with three changes: two critics and the smaller of their targets, and noise on the
target policy's action (``policy_noise``, clipped to ``noise_clip``), both in ``TD3Loss``; and
the actor and the target networks updated only every ``policy_delay`` critic steps
(:class:`TD3Agent`). Actor, OU exploration, the 8-step prioritised replay and the collection are
DDPG's::

    a' = clip(mu'(s') + clip(N(0, policy_noise), +-noise_clip), low, high)
    y  = sum_{k<m} gamma^k r_{t+k} + gamma^m (1 - terminated) min_i Q'_i(s', a')
    critic loss = sum_i l2(Q_i(s, a), y);  actor loss = -Q_1(s, mu(s))
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.data import TensorDictReplayBuffer, TensorSpec
from torchrl.envs import EnvBase
from torchrl.modules import ValueOperator
from torchrl.objectives import TD3Loss, ValueEstimators

import usv_rl.algos.common as common
import usv_rl.algos.ddpg as ddpg
import usv_rl.algos.replay as replay
from usv_rl.fields import ranged


@dataclass
class TD3Config(ddpg.DDPGConfig):
    """TD3 hyperparameters (Hydra node ``algo``): DDPG's, and the three of TD3."""

    name: str = "td3"
    # TD3 keeps the replay learners' 100k frames, at which its Table 4 rows and tuning sweep were
    # measured (docs/results/log.md); DDPG's 200k was not tried with TD3
    total_frames: int = ranged(replay.OffPolicyConfig.total_frames, ge=1)
    policy_noise: float = ranged(0.2, ge=0)  # std of the target policy's action noise ...
    noise_clip: float = ranged(0.5, ge=0)  # ... clipped to +-this
    policy_delay: int = ranged(2, ge=1)  # critic steps per actor and target update


def make_loss(
    cfg: TD3Config, actor: TensorDictSequential, critic: ValueOperator, action_spec: TensorSpec
) -> TD3Loss:
    """``TD3Loss`` with two critics, target actor and critics, and a TD0 estimator."""
    low, high = common.action_bounds(action_spec, "TD3")
    loss = TD3Loss(
        actor,
        critic,
        bounds=(low, high),
        num_qvalue_nets=2,
        policy_noise=cfg.policy_noise,
        noise_clip=cfg.noise_clip,
        loss_function="l2",
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
    return loss


def td3_update(
    batch: TensorDictBase,
    loss: TD3Loss,
    optimizers: dict[str, torch.optim.Optimizer],
    target_updater: replay.FusedSoftUpdate,
    buffer: TensorDictReplayBuffer,
    cfg: TD3Config,
    update_actor: bool,
) -> dict[str, float]:
    """One critic step; with ``update_actor`` also one actor step and the soft target update."""
    loss_value, metadata = loss.value_loss(batch)
    replay.descend(optimizers["critic"], loss_value, cfg.grad_clip)
    stats = {
        "loss_value": loss_value.detach(),
        "q_pred": metadata["pred_value"].mean(),
        "q_target": metadata["target_value"].mean(),
    }
    if update_actor:
        loss_actor, _ = loss.actor_loss(batch)
        total_actor, smoothness = ddpg.smoothed_actor_loss(loss, batch, loss_actor, cfg)
        replay.descend(optimizers["actor"], total_actor, cfg.grad_clip)
        stats |= {"loss_actor": loss_actor.detach(), **smoothness}
        target_updater.step()
    squared = metadata["td_error"].max(0).values  # [2 critics, batch]: the larger
    replay.update_priorities(buffer, batch, squared.clamp_min(0.0).sqrt())
    values = torch.stack(list(stats.values())).tolist()  # one sync for all of them
    return dict(zip(stats, values, strict=True))


class TD3Agent(replay.OffPolicyAgent):
    """The pieces above wired together as an :class:`usv_rl.algos.Agent` for the training loop."""

    def __init__(self, cfg: TD3Config, env: EnvBase) -> None:
        self.cfg, self.device = cfg, env.device
        obs_dim = env.observation_spec["observation"].shape[-1]
        self.actor = ddpg.make_actor(cfg, obs_dim, env.action_spec).to(self.device)
        critic = ddpg.make_critic(cfg, obs_dim, env.action_spec.shape[-1]).to(self.device)
        self.policy = ddpg.make_exploration_policy(self.actor, cfg, env.action_spec)
        self.policy.to(self.device)
        self.greedy_policy = self.actor
        self.loss = make_loss(cfg, self.actor, critic, env.action_spec)
        self.target_updater = replay.FusedSoftUpdate(self.loss, tau=cfg.tau)
        self.optimizers = replay.actor_critic_adams(
            cfg, self.loss.actor_network_params, self.loss.qvalue_network_params
        )
        self.buffer = replay.make_replay_buffer(cfg, self.device)
        self.critic_steps = 0

    def explore(self, frames: int) -> dict[str, float]:
        """The OU sigma for ``frames`` collected frames (as DDPG's)."""
        return {"ou_sigma": ddpg.set_exploration_frames(self.policy, frames)}

    def update(self, sample: TensorDictBase) -> dict[str, float]:
        """One TD3 step; the actor and the targets move every ``policy_delay`` steps."""
        self.critic_steps += 1
        update_actor = self.critic_steps % self.cfg.policy_delay == 0
        return td3_update(
            sample,
            self.loss,
            self.optimizers,
            self.target_updater,
            self.buffer,
            self.cfg,
            update_actor,
        )

    def state_dict(self) -> dict[str, Any]:
        """The off-policy state, and the critic steps (the phase of ``policy_delay``)."""
        return {**super().state_dict(), "critic_steps": self.critic_steps}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        super().load_state_dict(state)
        self.critic_steps = int(state["critic_steps"])

"""PPO builders (Schulman et al. 2017) from TorchRL parts: A2C's networks, GAE and agent, with
``ClipPPOLoss`` and several epochs of minibatches on every collected batch.

Per batch, GAE as in :mod:`usv_rl.algos.a2c` (advantages standardised over the whole batch
when ``normalize_advantage``), then ``epochs`` passes over the batch in shuffled minibatches of
``minibatch_size`` frames, each one gradient step of::

    r = pi(a|s) / pi_old(a|s)
    loss = -mean(min(r A, clip(r, 1 - clip_epsilon, 1 + clip_epsilon) A))
           + critic_coef mean((V(s) - V_target)^2) - entropy_coef mean(H[pi(.|s)])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss

import usv_rl.algos.a2c as a2c
from usv_rl.errors import UsvConfigError
from usv_rl.fields import ranged


@dataclass
class PPOConfig(a2c.OnPolicyConfig):
    """PPO hyperparameters (Hydra node ``algo``): A2C's, and the clip, epochs and minibatches."""

    name: str = "ppo"
    # the best of its tuning sweep (seed 100), then collision-free on seeds 0-2
    # (docs/results/log.md, "Fair tuning"): A2C's lr of 1e-3 and a starting spread of 1.0
    # before the tanh
    init_scale: float = ranged(1.0, gt=0)
    # rewards x 0.01 before GAE, so that the critic fits values of a few units: at 1.0 PPO
    # learned on 2 of seeds 0-2 of the paper map, at 0.01 on all 3 (docs/results/log.md,
    # "Learners")
    reward_scale: float = ranged(0.01, gt=0)
    frames_per_batch: int = ranged(4096, ge=1)  # 16 steps per boat per batch
    eval_every: int = ranged(25, ge=0)  # a check every ~100k frames, as A2C's
    clip_epsilon: float = ranged(0.2, gt=0, lt=1)  # ratio clip
    epochs: int = ranged(4, ge=1)  # passes over each batch
    minibatch_size: int = ranged(1024, ge=1)  # frames per gradient step

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.frames_per_batch % self.minibatch_size:
            raise UsvConfigError(
                f"algo.minibatch_size: {self.minibatch_size} does not divide "
                f"frames_per_batch={self.frames_per_batch}"
            )


def make_loss(cfg: PPOConfig, actor: ProbabilisticActor, critic: ValueOperator) -> ClipPPOLoss:
    """``ClipPPOLoss`` (entropy bonus, weighted critic loss) with a GAE value estimator."""
    loss = ClipPPOLoss(
        actor_network=actor,
        critic_network=critic,
        clip_epsilon=cfg.clip_epsilon,
        entropy_bonus=cfg.entropy_coef > 0,
        samples_mc_entropy=cfg.samples_mc_entropy,
        entropy_coeff=cfg.entropy_coef,
        critic_coeff=cfg.critic_coef,
        loss_critic_type=str(cfg.critic_loss),
        normalize_advantage=False,  # GAE standardises over the whole batch instead
    )
    a2c.add_gae(loss, cfg)
    return loss


def minibatches(data: TensorDictBase, cfg: PPOConfig) -> list[TensorDictBase]:
    """``epochs`` shuffled passes over a ``[N, T]`` batch, as ``[minibatch_size]`` minibatches."""
    flat = data.reshape(-1)
    return [
        flat[index]
        for _ in range(cfg.epochs)
        for index in torch.randperm(flat.numel(), device=flat.device).split(cfg.minibatch_size)
    ]


class PPOAgent(a2c.OnPolicyAgent):
    """A2C's agent with PPO's loss and minibatch epochs."""

    def __init__(self, cfg: PPOConfig, env: EnvBase) -> None:
        super().__init__(cfg, env, make_loss)

    def gradient_steps(self, data: TensorDictBase, train_actor: bool) -> list[dict[str, float]]:
        """One step per minibatch of every epoch."""
        return [
            self.step(batch, self.loss, self.optimizer, self.cfg, train_actor)
            for batch in minibatches(data, self.cfg)
        ]

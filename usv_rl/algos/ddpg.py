"""DDPG builders for the USV task (paper sections 2.1, 3.2.2, 3.2.3 and Algorithm 1).

Shaped like TorchRL's ``sota-implementations/ddpg/utils.py``: one small builder per piece
(actor, critic, OU exploration, loss, soft update, optimizers) and :func:`ddpg_update` for
one gradient step.

The replay of Algorithm 1 (8-step macro reward, prioritised sampling, how the n-step target
is built) is :mod:`usv_rl.algos.replay`, which TD3 and SAC share; with ``n_steps=1`` the target
is eq. (1) of the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.data import Bounded, TensorDictReplayBuffer, TensorSpec
from torchrl.envs import EnvBase
from torchrl.modules import OrnsteinUhlenbeckProcessModule, TanhModule, ValueOperator
from torchrl.objectives import DDPGLoss, TD3Loss, ValueEstimators

import usv_rl.algos.common as common
import usv_rl.algos.replay as replay
from usv_rl.errors import UsvConfigError
from usv_rl.fields import ranged


@dataclass
class DDPGConfig(replay.OffPolicyConfig):
    """DDPG hyperparameters (Hydra node ``algo``); the paper's numbers where it gives them."""

    name: str = "ddpg"
    # OU exploration (Algorithm 1 line 4): dx = theta (mu - x) dt + sigma sqrt(dt) W
    ou_theta: float = ranged(0.15, gt=0)
    ou_sigma: float = ranged(0.2, gt=0)
    ou_sigma_min: float = ranged(0.05, ge=0)  # sigma anneals linearly to this over ...
    ou_annealing_frames: int = ranged(150_000, ge=1)  # ... this many frames
    ou_dt: float = ranged(1.0, gt=0)  # Lillicrap et al.'s step; stationary std ~0.38, ~7 steps
    # CAPS's spatial smoothness (Mysore et al. 2021; also TD3's; 0: off): the actor's loss adds
    # weight * mean ||mu(s) - mu(s + e)||_2 over the sample, e ~ N(0, sigma^2) per observation
    # component, so nearby observations get nearby actions. Tried at 2.0, not the default: the
    # whole target on 4 of Table 4's seeds 0-4 (2 at 0), on 1 of seeds 5-8 (as at 0), in
    # usv-table4 on 2 of 5, and ~30% slower (docs/results/log.md, "DDPG's actor smoothness term")
    actor_smoothness_weight: float = ranged(0.0, ge=0)
    actor_smoothness_sigma: float = ranged(0.05, gt=0)
    # 200k frames (within budget.max_minutes; a run stops at the first confirmed check that
    # meets the target), so that checks follow the end of the OU annealing: at 100k DDPG's final
    # evaluation met the whole target on none of Table 4's 5 seeds (seed 3: 1.1003 x the bound),
    # at 200k on 2, with confirmed checks on 3 (docs/results/log.md, "Table 4 (issue 11, 5 seeds)")
    total_frames: int = ranged(200_000, ge=1)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.ou_sigma_min <= self.ou_sigma:
            raise UsvConfigError(
                f"algo.ou_sigma_min: {self.ou_sigma_min} must be <= ou_sigma={self.ou_sigma}"
            )


def make_actor(
    cfg: replay.OffPolicyConfig, obs_dim: int, action_spec: TensorSpec
) -> TensorDictSequential:
    """mu(s): ``observation`` -> MLP (20 -> 256 -> 256 -> 2) -> tanh onto the box -> ``action``."""
    low, high = common.action_bounds(action_spec, "DDPG")
    net = common.mlp(cfg.hidden_sizes, cfg.activation, obs_dim, low.numel())
    return TensorDictSequential(
        TensorDictModule(net, in_keys=["observation"], out_keys=["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], low=low, high=high),
    )


def make_critic(cfg: replay.OffPolicyConfig, obs_dim: int, action_dim: int) -> ValueOperator:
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


def make_target_updater(loss: DDPGLoss, cfg: DDPGConfig) -> replay.FusedSoftUpdate:
    """Eq. (4): theta' <- tau * theta + (1 - tau) * theta' for both target networks."""
    return replay.FusedSoftUpdate(loss, tau=cfg.tau)


def make_optimizers(cfg: DDPGConfig, loss: DDPGLoss) -> dict[str, torch.optim.Optimizer]:
    """One Adam for the actor's parameters, one for the critic's (learning rates of 3.2.3)."""
    return replay.actor_critic_adams(cfg, loss.actor_network_params, loss.value_network_params)


def actor_smoothness(loss: DDPGLoss | TD3Loss, batch: TensorDictBase, sigma: float) -> torch.Tensor:
    """CAPS's spatial term: mean over the sample of ||mu(s) - mu(s + e)||_2, e ~ N(0, sigma^2)."""
    obs = batch["observation"].detach()
    near = obs + sigma * torch.randn_like(obs)
    both = TensorDict({"observation": torch.cat([obs, near])}, batch_size=[2 * obs.shape[0]])
    with loss.actor_network_params.to_module(loss.actor_network, preserve_module_state=False):
        action = loss.actor_network(both)["action"]
    here, there = action.chunk(2)
    return torch.linalg.vector_norm(here - there, dim=-1).mean()


def smoothed_actor_loss(
    loss: DDPGLoss | TD3Loss, batch: TensorDictBase, loss_actor: torch.Tensor, cfg: DDPGConfig
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The actor's loss plus ``actor_smoothness_weight`` times :func:`actor_smoothness` when the
    weight is set, and the term (detached) to log; ``loss_actor`` itself and nothing when 0."""
    if cfg.actor_smoothness_weight == 0:
        return loss_actor, {}
    smoothness = actor_smoothness(loss, batch, cfg.actor_smoothness_sigma)
    total = loss_actor + cfg.actor_smoothness_weight * smoothness
    return total, {"actor_smoothness": smoothness.detach()}


def ddpg_update(
    batch: TensorDictBase,
    loss: DDPGLoss,
    optimizers: dict[str, torch.optim.Optimizer],
    target_updater: replay.FusedSoftUpdate,
    buffer: TensorDictReplayBuffer,
    cfg: DDPGConfig,
) -> dict[str, float]:
    """One step of Algorithm 1 lines 17-19: critic, then actor, then targets; and priorities."""
    loss_value, metadata = loss.loss_value(batch)
    replay.descend(optimizers["critic"], loss_value, cfg.grad_clip)

    # The actor's gradient (eq. 8) goes through the critic just updated; critic weights detached.
    loss_actor, _ = loss.loss_actor(batch)
    total_actor, smoothness = smoothed_actor_loss(loss, batch, loss_actor, cfg)
    replay.descend(optimizers["actor"], total_actor, cfg.grad_clip)

    target_updater.step()
    replay.update_priorities(buffer, batch, metadata["td_error"].clamp_min(0.0).sqrt())
    stats = {
        "loss_value": loss_value.detach(),
        "loss_actor": loss_actor.detach(),
        "q_pred": metadata["pred_value"].mean(),
        "q_target": metadata["target_value"].mean(),
        "td_abs": metadata["td_error"].sqrt().mean(),
        **smoothness,
    }
    values = torch.stack(list(stats.values())).tolist()  # one sync for all of them
    return dict(zip(stats, values, strict=True))


class DDPGAgent(replay.OffPolicyAgent):
    """The pieces above wired together as an :class:`usv_rl.algos.Agent` for the training loop."""

    def __init__(self, cfg: DDPGConfig, env: EnvBase) -> None:
        self.cfg, self.device = cfg, env.device
        obs_dim = env.observation_spec["observation"].shape[-1]
        self.actor = make_actor(cfg, obs_dim, env.action_spec).to(self.device)
        self.critic = make_critic(cfg, obs_dim, env.action_spec.shape[-1]).to(self.device)
        self.policy = make_exploration_policy(self.actor, cfg, env.action_spec).to(self.device)
        self.greedy_policy = self.actor  # mu(s) without noise, for evaluation
        self.loss = make_loss(cfg, self.actor, self.critic)
        self.target_updater = make_target_updater(self.loss, cfg)
        self.optimizers = make_optimizers(cfg, self.loss)
        self.buffer = replay.make_replay_buffer(cfg, self.device)

    def explore(self, frames: int) -> dict[str, float]:
        """The OU sigma for ``frames`` collected frames."""
        return {"ou_sigma": set_exploration_frames(self.policy, frames)}

    def update(self, sample: TensorDictBase) -> dict[str, float]:
        """One DDPG step on a replay sample."""
        return ddpg_update(
            sample, self.loss, self.optimizers, self.target_updater, self.buffer, self.cfg
        )

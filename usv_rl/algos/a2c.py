"""Advantage Actor-Critic builders: the paper's "full Actor-Critic" baseline of Table 4.

Shaped like TorchRL's ``sota-implementations/a2c``: a stochastic ``ProbabilisticActor`` and a
state-value ``ValueOperator`` of the same sizes as DDPG's networks, ``A2CLoss`` with an entropy
bonus, and generalised advantage estimation (``GAE``) on every collected ``[num_envs, T]`` batch.
A2C is on-policy: each batch is used for ``updates_per_batch`` gradient steps, then dropped.

The policy follows the env's action spec (:func:`usv_rl.algos.common.make_stochastic_actor`):
``TanhNormal`` on the continuous action, categorical on ``env=discrete5``. ``TanhNormal`` has no
closed-form entropy, so ``A2CLoss`` estimates it from ``samples_mc_entropy`` samples. PPO
(:mod:`usv_rl.algos.ppo`) shares the schema's fields, the networks, GAE and the agent.

Per batch, with ``V`` the critic, ``r`` the env's reward times ``reward_scale``, ``d`` =
``("next", "done")`` and ``term`` = ``terminated``::

    delta_t = r_t + gamma (1 - term_t) V(s'_t) - V(s_t)
    A_t = delta_t + gamma lambda (1 - d_t) A_{t+1}              (GAE, per boat, backwards in t)
    loss = -mean(log pi(a_t | s_t) A_t) + critic_coef mean((A_t + V_old(s_t) - V(s_t))^2)
           - entropy_coef mean(H[pi(. | s_t)])

``A_t`` is standardised over the batch when ``normalize_advantage`` (the critic target is not).
With ``target_kl`` the actor's rate is adapted after every batch to the KL between the policy
before and after its gradient steps, on the batch's states (rsl_rl's adaptive schedule). With
``restart_frames`` networks whose boats have not reached the goal once in that many frames are
drawn again and train for the whole frame budget (:meth:`OnPolicyAgent.restart_if_stuck`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import Bounded, TensorSpec
from torchrl.envs import EnvBase
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import A2CLoss, ClipPPOLoss, ValueEstimators

import usv_rl.algos.common as common
from usv_rl.algos.correlated_noise import CorrelatedSampling
from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged


class CriticLoss(StrEnum):
    """The critic's regression loss."""

    l2 = "l2"
    smooth_l1 = "smooth_l1"
    l1 = "l1"


@dataclass
class OnPolicyConfig(common.ExecutionConfig):
    """What A2C and PPO share (Hydra node ``algo``): DDPG's network sizes, hundreds of boats
    per batch, GAE (docs/results/log.md, "Learners": how these defaults were found)."""

    name: str = "a2c"
    # networks: actor 20 -> 256 -> 256 -> 2 x (loc, scale) or 5 logits; critic 20 -> 256 -> 256 -> 1
    hidden_sizes: list[int] = ranged(factory=lambda: [256, 256], ge=1)
    activation: common.Activation = common.Activation.tanh
    init_scale: float = ranged(0.3, gt=0)  # policy std (before tanh) where the scale output is 0
    min_scale: float = ranged(1e-4, gt=0)  # lower bound of that std
    # the scale: an output of the network (state), one learned number per action dimension for
    # every state (learned), or init_scale throughout (fixed)
    policy_scale: common.PolicyScale = common.PolicyScale.state
    # the loc before tanh kept within +-loc_bound (loc_bound * tanh(loc / loc_bound)), so that a
    # policy cannot saturate its rudder out of reach of its own noise; None: unbounded
    loc_bound: float | None = ranged(None, gt=0)
    # optimisation: one Adam over actor and critic
    lr: float = ranged(1e-3, gt=0)  # the paper's learning rate (section 3.2.3)
    actor_lr: float | None = ranged(None, gt=0)  # the actor's own rate; None: lr for both
    # the batches that start within this many frames train the critic alone (no actor gradient,
    # no Adam moments for it), so that the first advantages to move the policy come from a
    # critic that has learned some values; 0: both learn from the first batch
    actor_start_frames: int = ranged(0, ge=0)
    # the actor's rate adapted after every batch so that a batch moves the policy by about this
    # KL (nats, averaged over the batch's states; rsl_rl's adaptive schedule): divided by
    # kl_rate_factor after a batch whose KL was above 2 target_kl, multiplied after one in
    # (0, target_kl / 2), kept within [kl_min_lr, kl_max_lr], from actor_lr (or lr) clamped
    # into them; the critic keeps lr; None: the rates as set
    target_kl: float | None = ranged(None, gt=0)
    kl_rate_factor: float = ranged(1.5, gt=1)
    kl_min_lr: float = ranged(1e-6, gt=0)
    kl_max_lr: float = ranged(1e-2, gt=0)
    # a batch whose gradient steps moved the policy by more than this KL (nats, as target_kl)
    # is pulled back along its step: the actor's parameters go half-way back to where the batch
    # found them, again while the KL stays above, at most kl_cap_halvings times (the KL half of
    # TRPO's backtracking line search; no check that the objective improved, and Adam's moments
    # keep the whole step); target_kl's rate still adapts to the whole step's KL; None: no cap
    kl_cap: float | None = ranged(None, gt=0)
    kl_cap_halvings: int = ranged(10, ge=1)
    anneal_lr: bool = False  # decay lr linearly to 0 over lr_annealing_frames
    lr_annealing_frames: int = ranged(1_000_000, ge=1)
    max_grad_norm: float | None = ranged(0.5, gt=0)  # L2 clip over all parameters; None: none
    # loss
    gamma: float = ranged(0.99, gt=0, le=1)
    # rewards are multiplied by this before GAE, so that the critic regresses values of a few
    # units rather than hundreds (the optimal policy does not change); returns log unscaled
    reward_scale: float = ranged(1.0, gt=0)
    gae_lambda: float = ranged(0.95, gt=0, le=1)
    normalize_advantage: bool = True  # standardise the advantages of each batch
    entropy_coef: float = ranged(0.001, ge=0)
    critic_coef: float = ranged(0.5, ge=0)
    critic_loss: CriticLoss = CriticLoss.l2
    samples_mc_entropy: int = ranged(1, ge=1)  # Monte-Carlo samples for the TanhNormal entropy
    # exploration: lag-one correlation of the sampling noise (usv_rl.algos.correlated_noise);
    # 0: a fresh draw every step
    noise_correlation: float = ranged(0.0, ge=0, lt=1)
    # a random restart: once this many frames have passed since the networks were last drawn
    # and none of the training episodes that ended in them reached the goal, actor, critic,
    # Adam's moments and the adapted rate start again from new random weights (drawn on from
    # the run's seed), as a local search restarts from a new point, and train for the whole
    # frame budget (budget.total_frames, else total_frames) again, within budget.max_minutes of
    # the whole run, at most max_restarts times; lr annealing and actor_start_frames start
    # again with them, the greedy checks' kept policy too; None: never
    restart_frames: int | None = ranged(None, ge=1)
    max_restarts: int = ranged(2, ge=1)
    # collection: on-policy, no replay
    total_frames: int = ranged(1_000_000, ge=1)  # frames to train for, unless budget.total_frames
    num_envs: int = ranged(256, ge=1)
    frames_per_batch: int = ranged(2048, ge=1)  # 8 steps per boat per batch
    init_random_frames: int = ranged(0, ge=0)  # uniform-random warm-up frames (no learning)
    eval_every: int = ranged(50, ge=0)  # iterations between greedy checks, unless budget.eval_every

    def __post_init__(self) -> None:
        check_fields(self, "algo")
        common.check_collection(self)
        if not self.init_scale > self.min_scale:
            raise UsvConfigError(
                f"algo.init_scale: {self.init_scale} must be > min_scale={self.min_scale}"
            )
        if not self.kl_max_lr > self.kl_min_lr:
            raise UsvConfigError(
                f"algo.kl_max_lr: {self.kl_max_lr} must be > kl_min_lr={self.kl_min_lr}"
            )
        if self.target_kl is not None and self.anneal_lr:
            raise UsvConfigError(
                f"algo.anneal_lr: true sets the actor's rate, which algo.target_kl="
                f"{self.target_kl} adapts; add algo.target_kl=null to anneal"
            )


@dataclass
class A2CConfig(OnPolicyConfig):
    """A2C hyperparameters (Hydra node ``algo``)."""

    name: str = "a2c"
    updates_per_batch: int = ranged(1, ge=1)  # gradient steps on each whole batch (1 = A2C)
    # the actor's rate held to a policy KL of 0.01 a batch, with PPO's reward scale, over 3M
    # frames: collision-free on seeds 0, 1, 3 and 4 of the paper map with the spread of 0.3 its
    # tuning sweep ranked first (0 and 4 with a spread of 1.0, none of the two without the KL
    # schedule); the 1M-frame defaults of before reached the goal on none
    # (docs/results/log.md, "A2C with an adaptive rate", "A2C's spread from its sweep")
    target_kl: float | None = ranged(0.01, gt=0)
    reward_scale: float = ranged(0.01, gt=0)
    total_frames: int = ranged(3_000_000, ge=1)
    # networks whose boats have not reached the goal once in 1.5M frames (half the budget) are
    # drawn again: seed 2 of Table 4 never arrived, its third draw learns
    # (docs/results/log.md, "A2C's restarts"); the seeds that arrive earlier train as without
    # it, to the digit
    restart_frames: int | None = ranged(1_500_000, ge=1)


def make_actor(cfg: OnPolicyConfig, obs_dim: int, action_spec: TensorSpec) -> ProbabilisticActor:
    """pi(a|s): TanhNormal on a Bounded action spec, Categorical on a Categorical one."""
    return common.make_stochastic_actor(
        cfg, obs_dim, action_spec, "A2C", cfg.policy_scale, cfg.loc_bound
    )


def make_critic(cfg: OnPolicyConfig, obs_dim: int) -> ValueOperator:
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
    add_gae(loss, cfg)
    return loss


def add_gae(loss: A2CLoss | ClipPPOLoss, cfg: OnPolicyConfig) -> None:
    """Give the loss its GAE estimator (advantages standardised over the batch when
    ``normalize_advantage``)."""
    loss.make_value_estimator(
        ValueEstimators.GAE,
        gamma=cfg.gamma,
        lmbda=cfg.gae_lambda,
        average_gae=cfg.normalize_advantage,
    )


@torch.no_grad()
def compute_advantage(loss: A2CLoss | ClipPPOLoss, batch: TensorDictBase) -> TensorDictBase:
    """Write ``advantage``, ``value_target`` and ``state_value`` into a ``[N, T]`` batch (GAE)."""
    if batch.ndim != 2:
        raise ValueError(f"expected a [num_envs, T] batch, got batch_size {tuple(batch.shape)}")
    params = loss.critic_network_params.detach()
    return loss.value_estimator(batch, params=params, target_params=params)


def make_optimizer(cfg: OnPolicyConfig, loss: A2CLoss | ClipPPOLoss) -> torch.optim.Adam:
    """One Adam over two parameter groups: the actor's (``actor_lr``, or ``lr`` when None) and
    the rest, the critic's (``lr``)."""
    actor_ids = {id(p) for p in loss.actor_network_params.values(True, True)}
    actor = [p for p in loss.parameters() if id(p) in actor_ids]
    critic = [p for p in loss.parameters() if id(p) not in actor_ids]
    rates = learning_rates(cfg, frames=0)
    return torch.optim.Adam([{"params": actor, "lr": rates[0]}, {"params": critic, "lr": rates[1]}])


def learning_rates(cfg: OnPolicyConfig, frames: int) -> tuple[float, float]:
    """The actor's and the critic's rates after ``frames``: ``actor_lr`` (or ``lr``) and
    ``lr``, with ``anneal_lr`` both decayed linearly to 0 at ``lr_annealing_frames``."""
    factor = max(0.0, 1.0 - frames / cfg.lr_annealing_frames) if cfg.anneal_lr else 1.0
    actor_lr = cfg.lr if cfg.actor_lr is None else cfg.actor_lr
    return actor_lr * factor, cfg.lr * factor


def gradient_step(
    batch: TensorDictBase,
    loss: A2CLoss | ClipPPOLoss,
    optimizer: torch.optim.Optimizer,
    cfg: OnPolicyConfig,
    train_actor: bool = True,
) -> dict[str, float]:
    """One gradient step on a batch that already holds its advantages (A2C: the whole batch;
    PPO: a minibatch); the critic's alone unless ``train_actor``."""
    loss_td = loss(batch)
    total = loss_td["loss_critic"]
    if train_actor:
        total = total + loss_td["loss_objective"]
        if "loss_entropy" in loss_td:
            total = total + loss_td["loss_entropy"]
    optimizer.zero_grad(set_to_none=True)
    total.backward()
    params = [p for group in optimizer.param_groups for p in group["params"]]
    max_norm = float("inf") if cfg.max_grad_norm is None else cfg.max_grad_norm
    grad_norm = nn.utils.clip_grad_norm_(params, max_norm)  # the norm before clipping
    optimizer.step()
    stats = {k: float(v.detach()) for k, v in loss_td.items() if k.startswith("loss_")}
    for key in ("entropy", "clip_fraction", "kl_approx"):  # the last two: PPO's
        if key in loss_td:
            stats[key] = float(loss_td[key])
    stats["loss"] = float(total.detach())
    stats["grad_norm"] = float(grad_norm)
    return stats


@torch.no_grad()
def policy_distribution(
    actor: ProbabilisticActor, batch: TensorDictBase
) -> torch.distributions.Distribution:
    """The policy on the batch's observations: its Normal before the tanh (a bijection, so the
    KL between two squashed policies is the KL between their Normals), or its categorical."""
    dist = actor.get_dist(batch.select("observation"))  # a new tensordict: the batch keeps its keys
    return getattr(dist, "root_dist", dist)  # TanhNormal's Normal; the categorical as it is


def mean_kl(
    before: torch.distributions.Distribution, after: torch.distributions.Distribution
) -> float:
    """KL(before || after), summed over the action dimensions, averaged over the states."""
    kl = torch.distributions.kl_divergence(before, after)
    if isinstance(before, torch.distributions.Normal):
        kl = kl.sum(-1)
    return float(kl.mean())


def adapted_rate(cfg: OnPolicyConfig, rate: float, kl: float) -> float:
    """The actor's next rate after a batch that moved the policy by ``kl`` (``target_kl``): as
    rsl_rl's schedule, unchanged at a KL of 0 or NaN. (TorchRL's ``KLAdaptiveLR`` has the rule
    too, but scales every parameter group, the critic's as well.)"""
    if kl > 2 * cfg.target_kl:
        return max(cfg.kl_min_lr, rate / cfg.kl_rate_factor)
    if 0 < kl < cfg.target_kl / 2:
        return min(cfg.kl_max_lr, rate * cfg.kl_rate_factor)
    return rate


@torch.no_grad()
def pull_back(
    cfg: OnPolicyConfig,
    actor: ProbabilisticActor,
    params: list[torch.Tensor],
    start: list[torch.Tensor],
    before: torch.distributions.Distribution,
    batch: TensorDictBase,
    kl: float,
) -> tuple[float, float]:
    """Halve the actor's move on a batch (``params`` from ``start``) while the policy's KL from
    ``before`` on the batch exceeds ``kl_cap``, at most ``kl_cap_halvings`` times; the KL it
    ends at and the number of halvings taken (a float, as every logged stat)."""
    moves = [p - s for p, s in zip(params, start, strict=True)]
    fraction, halvings = 1.0, 0
    while kl > cfg.kl_cap and halvings < cfg.kl_cap_halvings:
        fraction, halvings = fraction / 2, halvings + 1
        for p, s, move in zip(params, start, moves, strict=True):
            p.copy_(s + fraction * move)
        kl = mean_kl(before, policy_distribution(actor, batch))
    return kl, float(halvings)


class OnPolicyAgent(common.CollectingAgent):
    """An :class:`usv_rl.algos.Agent` that computes GAE on every batch, takes the learner's
    :meth:`gradient_steps` on it and drops it. ``build_loss`` makes the learner's loss."""

    def __init__(self, cfg: OnPolicyConfig, env: EnvBase, build_loss: Callable) -> None:
        self.cfg, self.device = cfg, env.device
        self.obs_dim = env.observation_spec["observation"].shape[-1]
        self.action_spec, self.build_loss = env.action_spec, build_loss
        self.actor = make_actor(cfg, self.obs_dim, env.action_spec).to(self.device)
        self.critic = make_critic(cfg, self.obs_dim).to(self.device)
        self.loss = build_loss(cfg, self.actor, self.critic)
        self.optimizer = make_optimizer(cfg, self.loss)
        self.greedy_policy = common.GreedyPolicy(self.actor)
        self._policy = self.actor
        if cfg.noise_correlation > 0:
            if not isinstance(env.action_spec, Bounded):
                raise UsvConfigError(
                    f"algo.noise_correlation: {cfg.noise_correlation} needs a continuous action"
                    " (env.action_space=continuous); set it to 0 for discrete actions"
                )
            log_prob_key = self.loss.tensor_keys.sample_log_prob
            self._policy = CorrelatedSampling(self.actor, cfg.noise_correlation, log_prob_key)
        self.random_frames = cfg.init_random_frames
        self.adapted_actor_lr: float | None = None  # with target_kl, from the first batch on
        # restart_frames: restarts so far, the frames the networks were last drawn at, and
        # whether a training episode has reached the goal since
        self.restart: dict[str, int | bool] = {
            "restarts": 0,
            "drawn_at_frames": 0,
            "reached": False,
        }
        # one gradient step, compiled and under autocast as configured
        self.step = common.accelerated(gradient_step, cfg, self.device)

    @property
    def policy(self) -> ProbabilisticActor | CorrelatedSampling:
        """The stochastic actor (samples under the collector's RANDOM exploration type), with
        correlated noise when ``noise_correlation`` > 0."""
        return self._policy

    def learn(self, batch: TensorDictBase, frames: int) -> dict[str, float]:
        """GAE on the batch, then the learner's gradient steps on it; then, with
        ``restart_frames``, a restart where it is due."""
        stats = self.update(batch, frames)
        if self.cfg.restart_frames is not None:
            self.restart_if_stuck(batch, frames)
            stats["restarts"] = float(self.restart["restarts"])
        return stats

    def restart_if_stuck(self, batch: TensorDictBase, frames: int) -> None:
        """Draw new networks when ``restart_frames`` have passed since the last draw and no
        training episode that ended since reached the goal (``("next", "reached")``), at most
        ``max_restarts`` times."""
        if self.restart["reached"] or self.restart["restarts"] >= self.cfg.max_restarts:
            return  # nothing left to decide: these networks stay
        done = batch["next", "done"].squeeze(-1)
        if bool(batch["next", "reached"].reshape(done.shape)[done].any()):
            self.restart["reached"] = True
        since = frames - self.restart["drawn_at_frames"]
        if self.restart["reached"] or since < self.cfg.restart_frames:
            return
        fresh_actor = make_actor(self.cfg, self.obs_dim, self.action_spec).to(self.device)
        fresh_critic = make_critic(self.cfg, self.obs_dim).to(self.device)
        fresh = self.build_loss(self.cfg, fresh_actor, fresh_critic)
        self.loss.load_state_dict(fresh.state_dict())  # in place: the collector's actor too
        self.optimizer.state.clear()  # Adam's moments and step counts
        self.adapted_actor_lr = None  # target_kl: from actor_lr (or lr) again
        self.restart["restarts"] += 1
        self.restart["drawn_at_frames"] = frames

    def update(self, batch: TensorDictBase, frames: int) -> dict[str, float]:
        """GAE on the batch, then the learner's gradient steps on it. The rates' annealing and
        ``actor_start_frames`` count the frames since the networks were drawn (restarts)."""
        drawn_frames = frames - self.restart["drawn_at_frames"]  # frames: the run's, for warm-up
        rates = learning_rates(self.cfg, drawn_frames)
        if self.cfg.target_kl is not None:
            if self.adapted_actor_lr is None:
                self.adapted_actor_lr = min(max(rates[0], self.cfg.kl_min_lr), self.cfg.kl_max_lr)
            rates = (self.adapted_actor_lr, rates[1])
        for group, lr in zip(self.optimizer.param_groups, rates, strict=True):
            group["lr"] = lr
        # a batch that starts within actor_start_frames trains the critic alone
        train_actor = drawn_frames - batch.numel() >= self.cfg.actor_start_frames
        stats = {"lr": rates[1], "actor_lr": rates[0] if train_actor else 0.0}
        if frames - batch.numel() < self.random_frames:  # collected by the random policy
            return stats
        # the transition, and the behaviour policy's log-probability (PPO's ratio reads it)
        keys = (*common.TRANSITION_KEYS, self.loss.tensor_keys.sample_log_prob)
        data = batch.select(*keys)  # a new entry of this selection; the batch keeps its rewards
        data["next", "reward"] = data["next", "reward"] * self.cfg.reward_scale
        data = compute_advantage(self.loss, data)
        stats["advantage_abs"] = float(data["advantage"].abs().mean())
        stats["value"] = float(data["state_value"].mean())
        stats["value_target"] = float(data["value_target"].mean())
        adapt = self.cfg.target_kl is not None and train_actor
        cap = self.cfg.kl_cap is not None and train_actor
        before = policy_distribution(self.actor, data) if adapt or cap else None
        actor_params = self.optimizer.param_groups[0]["params"]
        start = [p.detach().clone() for p in actor_params] if cap else None
        stats.update(common.mean_stats(self.gradient_steps(data, train_actor)))
        if adapt or cap:
            stats["kl"] = step_kl = mean_kl(before, policy_distribution(self.actor, data))
        if cap:
            stats["kl"], stats["kl_halvings"] = pull_back(
                self.cfg, self.actor, actor_params, start, before, data, step_kl
            )
            stats["step_kl"] = step_kl
        if adapt:
            self.adapted_actor_lr = adapted_rate(self.cfg, self.adapted_actor_lr, step_kl)
        return stats

    def gradient_steps(self, data: TensorDictBase, train_actor: bool) -> list[dict[str, float]]:
        """The gradient steps on a batch with its advantages (the critic's alone unless
        ``train_actor``); each learner defines its own."""
        raise NotImplementedError(type(self).__name__)

    def state_dict(self) -> dict[str, Any]:
        """Actor and critic parameters, the optimiser state, the adapted actor rate and the
        restarts' bookkeeping."""
        return {
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "adapted_actor_lr": self.adapted_actor_lr,
            "restart": dict(self.restart),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        self.loss.load_state_dict(state["loss"])
        self.adapted_actor_lr = state.get("adapted_actor_lr")  # absent: saved before target_kl
        self.restart = dict(state.get("restart", self.restart))  # absent: before restart_frames
        optimizer = state["optimizer"]
        if len(optimizer["param_groups"]) == 1:  # saved before the actor had a group of its own
            (group,) = optimizer["param_groups"]
            split = len(self.optimizer.param_groups[0]["params"])
            optimizer = {
                "state": optimizer["state"],
                "param_groups": [
                    {**group, "params": group["params"][:split]},
                    {**group, "params": group["params"][split:]},
                ],
            }
        self.optimizer.load_state_dict(optimizer)


class A2CAgent(OnPolicyAgent):
    """A2C: ``updates_per_batch`` gradient steps on each whole batch."""

    def __init__(self, cfg: A2CConfig, env: EnvBase) -> None:
        super().__init__(cfg, env, make_loss)

    def gradient_steps(self, data: TensorDictBase, train_actor: bool) -> list[dict[str, float]]:
        """``updates_per_batch`` steps on all of the batch."""
        return [
            self.step(data, self.loss, self.optimizer, self.cfg, train_actor)
            for _ in range(self.cfg.updates_per_batch)
        ]

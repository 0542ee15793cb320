"""What every learner shares: MLPs, action bounds, the stochastic actor, the collector,
transition keys, averages."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import (
    AddStateIndependentNormalScale,
    NormalParamExtractor,
    TensorDictModule,
    TensorDictModuleBase,
)
from torch import nn
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.data import Bounded, Categorical, TensorSpec
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal

from usv_rl.devices import autocast
from usv_rl.errors import UsvConfigError
from usv_rl.fields import ranged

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


class PolicyScale(StrEnum):
    """Where a TanhNormal policy's scale (its std before the tanh) comes from."""

    state = "state"  # a second output of the policy network: it may differ from state to state
    learned = "learned"  # one learned parameter per action dimension, the same in every state
    fixed = "fixed"  # init_scale throughout, never learned


def mlp(hidden_sizes: Sequence[int], activation: Activation, in_features: int, out: int) -> MLP:
    """A fully connected net with the given hidden sizes and activation."""
    return MLP(
        in_features=in_features,
        out_features=out,
        num_cells=[int(h) for h in hidden_sizes],
        activation_class=ACTIVATIONS[Activation(activation)],
    )


@dataclass
class ExecutionConfig:
    """How a learner runs, whatever it learns (the first fields of every ``algo`` schema)."""

    # processes collecting at once (TorchRL's MultiSyncCollector), each stepping num_envs / K
    # boats of its own; 1: the one Collector in the training process
    collector_workers: int = ranged(1, ge=1)
    compile: bool = False  # torch.compile of the gradient step (README, "Devices")
    amp: bool = False  # the gradient step under bfloat16 autocast
    # the training boats' first episodes end at uniform random steps, so that their episodes
    # are out of phase (usv_rl.staggered_start); evaluation envs never are
    staggered_start: bool = False


def check_collection(cfg: Any, where: str = "algo") -> None:
    """Cross-field checks of the collection settings every learner has."""
    if cfg.num_envs % cfg.collector_workers:
        raise UsvConfigError(
            f"{where}.collector_workers: {cfg.collector_workers} does not divide "
            f"num_envs={cfg.num_envs} (each worker steps num_envs / collector_workers boats)"
        )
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


def make_stochastic_actor(
    cfg: Any,
    obs_dim: int,
    action_spec: TensorSpec,
    learner: str,
    policy_scale: PolicyScale,
    loc_bound: float | None,
) -> ProbabilisticActor:
    """pi(a|s) of the stochastic learners (A2C, PPO, SAC) from ``cfg.hidden_sizes``,
    ``activation``, ``init_scale`` and ``min_scale``.

    * ``Bounded`` (``env.action_space=continuous``): MLP -> loc, and a scale through a biased
      softplus (``init_scale`` where its input is 0, at least ``min_scale``): an MLP output
      (``NormalParamExtractor``) for ``policy_scale=state``, a parameter or a constant of
      TorchRL's ``AddStateIndependentNormalScale`` for ``learned`` or ``fixed``; then
      ``TanhNormal`` squashed onto the action box. With ``loc_bound`` the loc is first mapped
      to ``loc_bound * tanh(loc / loc_bound)`` (TorchRL's ``tanh_loc``), so that the rudder it
      asks for stays within ``tanh(loc_bound)``, where samples around it still differ. Its
      deterministic action is ``tanh(loc)`` mapped onto the box.
    * ``Categorical`` (``env=discrete5``): MLP -> logits -> a categorical over the indices; its
      deterministic action is the argmax.
    """
    if isinstance(action_spec, Bounded):
        low, high = action_bounds(action_spec, learner)
        scale_mapping = f"biased_softplus_{cfg.init_scale!r}_{cfg.min_scale!r}"
        policy_scale = PolicyScale(policy_scale)
        if policy_scale == PolicyScale.state:
            net = nn.Sequential(
                mlp(cfg.hidden_sizes, cfg.activation, obs_dim, 2 * low.numel()),
                NormalParamExtractor(scale_mapping=scale_mapping, scale_lb=cfg.min_scale),
            )
        else:
            net = nn.Sequential(
                mlp(cfg.hidden_sizes, cfg.activation, obs_dim, low.numel()),
                AddStateIndependentNormalScale(
                    low.shape,
                    scale_mapping=scale_mapping,
                    scale_lb=cfg.min_scale,
                    make_param=policy_scale == PolicyScale.learned,
                ),
            )
        module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
        return ProbabilisticActor(
            module,
            in_keys=["loc", "scale"],
            spec=Bounded(low=low, high=high, shape=low.shape),
            distribution_class=TanhNormal,
            distribution_kwargs={
                "low": low,
                "high": high,
                "tanh_loc": loc_bound is not None,
                **({} if loc_bound is None else {"upscale": loc_bound}),
            },
            return_log_prob=True,
            default_interaction_type=ExplorationType.RANDOM,
        )
    if isinstance(action_spec, Categorical):
        n = int(action_spec.n)
        net = mlp(cfg.hidden_sizes, cfg.activation, obs_dim, n)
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
    raise UsvConfigError(
        f"env.action_space: {learner} needs a Bounded or Categorical spec, got {kind}"
    )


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


def whole_batches(frames: int, frames_per_batch: int) -> int:
    """``frames`` rounded up to whole collector batches (what the collector collects anyway;
    asking for exactly that spares its warning)."""
    return -(-frames // frames_per_batch) * frames_per_batch


def make_collector(
    cfg: Any,
    env: EnvBase,
    policy: Any,
    *,
    total_frames: int,
    warmup: bool = True,
    worker_envs: Sequence[Callable[[], EnvBase]] | None = None,
) -> Collector | MultiSyncCollector:
    """The TorchRL collector every learner uses: ``[num_envs, T]`` batches on ``env.device``.

    Batches follow each other without resets (``reset_at_each_iter=False``): the n-step replay
    transform and GAE both rely on consecutive batches of the same episodes. ``warmup=False``
    (resuming) skips the uniform-random warm-up frames. With ``cfg.collector_workers`` K > 1,
    ``worker_envs`` are K factories of ``num_envs / K`` boats each: a ``MultiSyncCollector``
    runs one per process and concatenates their ``[num_envs / K, T]`` batches along the boats,
    in worker order, so the learner sees the same ``[num_envs, T]`` layout. Call
    ``update_policy_weights_()`` after each update (the workers hold copies of the policy).
    """
    if env.batch_size.numel() != cfg.num_envs:
        raise UsvConfigError(
            f"algo.num_envs: {cfg.num_envs} but the env has batch_size {tuple(env.batch_size)}"
        )
    shared = dict(
        frames_per_batch=cfg.frames_per_batch,
        total_frames=total_frames,
        init_random_frames=cfg.init_random_frames if warmup else 0,
        exploration_type=ExplorationType.RANDOM,
        device=env.device,  # the env, the policy and the batches: one device
        reset_at_each_iter=False,
    )
    if cfg.collector_workers == 1:
        return Collector(env, policy, **shared)
    if worker_envs is None or len(worker_envs) != cfg.collector_workers:
        given = 0 if worker_envs is None else len(worker_envs)
        raise ValueError(f"collector_workers={cfg.collector_workers} but {given} env factories")
    return MultiSyncCollector(
        list(worker_envs),
        policy,
        cat_results=0,
        use_buffers=True,
        num_threads=torch.get_num_threads(),  # the learner keeps its budget.threads
        **shared,
    )


class CollectingAgent:
    """The collector builder every agent shares: ``cfg`` and ``policy`` are the agent's;
    ``random_frames`` is what its collector collects with the uniform-random policy."""

    cfg: Any
    policy: Any
    random_frames: int = 0

    def make_collector(
        self,
        env: EnvBase,
        *,
        total_frames: int,
        warmup: bool = True,
        worker_envs: Sequence[Callable[[], EnvBase]] | None = None,
    ) -> Collector | MultiSyncCollector:
        """The collector; ``warmup=False`` (resuming) skips the random warm-up frames;
        ``worker_envs``: the env factories of ``algo.collector_workers`` > 1."""
        self.random_frames = self.cfg.init_random_frames if warmup else 0
        return make_collector(
            self.cfg,
            env,
            self.policy,
            total_frames=total_frames,
            warmup=warmup,
            worker_envs=worker_envs,
        )


def accelerated(step: Callable, cfg: Any, device: torch.device) -> Callable:
    """A gradient step compiled with ``torch.compile`` when ``cfg.compile`` and run under
    bfloat16 autocast on ``device`` when ``cfg.amp``; ``step`` itself when neither."""
    if cfg.compile:
        # Inductor draws its own random numbers unless told to draw eager's: with eager's the
        # compiled step stays the eager one (DDPG's smoothness noise, TD3's target noise). An
        # option of this compile, not the process-wide inductor config.
        step = torch.compile(step, options={"fallback_random": True})
    if not cfg.amp:
        return step

    def under_autocast(*args: Any, **kwargs: Any) -> Any:
        with autocast(device, enabled=True):
            return step(*args, **kwargs)

    return under_autocast


def mean_stats(updates: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Each statistic averaged over the gradient steps of one batch that have it (TD3's actor
    loss: every ``policy_delay``-th step)."""
    keys = {key for update in updates for key in update}
    means = {}
    for key in sorted(keys):
        values = [u[key] for u in updates if key in u]
        means[key] = sum(values) / len(values)
    return means

"""Temporally correlated sampling of a stochastic policy, for the on-policy learners.

A2C and PPO explore by sampling their ``TanhNormal`` policy. Drawn afresh every step, the noise
flips the rudder's sign every few steps, and under the default reward each flip past the turn
threshold is a charged turn start; a boat that saturates its rudder and circles pays one. That
makes circling the first thing their gradient finds (docs/results/log.md, "Learners"). Here the
standard normal behind each sample is an AR(1) process per boat instead::

    eps_0 ~ N(0, 1) at each episode start,   eps_t = rho eps_{t-1} + sqrt(1 - rho^2) xi_t

so every ``eps_t`` is still N(0, 1) and the action ``tanh(loc + scale eps_t)`` (mapped onto the
box) has the policy's own marginal distribution; its log-probability is the policy's, as the
losses recompute it. Consecutive actions are correlated (about ``1 / (1 - rho)`` steps), as
DDPG's Ornstein-Uhlenbeck noise is. This is the correlated ("coloured") action sampling of
Hollenstein et al., "Colored Noise in PPO" (TMLR 2024), with an AR(1) process. ``rho = 0`` is
the plain independent sampling. The noise of each boat is carried between steps in the
tensordict key ``_correlated_eps`` (the collector keeps it, as it keeps DDPG's OU state) and
drawn afresh where ``is_init`` (the ``InitTracker`` of :func:`usv_rl.env.make_env`) is set.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.modules import ProbabilisticActor

EPS_KEY = "_correlated_eps"


class CorrelatedSampling(TensorDictModuleBase):
    """The collector's policy: ``actor``'s TanhNormal sampled with AR(1) noise of lag-one
    correlation ``rho`` in [0, 1), its log-probability written to ``log_prob_key`` (the key
    the loss reads)."""

    def __init__(self, actor: ProbabilisticActor, rho: float, log_prob_key: str) -> None:
        super().__init__()
        if not 0.0 <= rho < 1.0:
            raise ValueError(f"rho: {rho} must be in [0, 1)")
        self.actor, self.rho, self.log_prob_key = actor, rho, log_prob_key
        self.in_keys = [*actor.in_keys, "is_init"]
        self.out_keys = ["loc", "scale", "action", self.log_prob_key, EPS_KEY]

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Write the action, its log-probability and the carried noise."""
        dist = self.actor.get_dist(tensordict)  # also writes the network's loc and scale
        loc, scale = dist.loc, dist.scale  # the distribution's: its loc is bounded (loc_bound)
        fresh = torch.randn(loc.shape, device=loc.device)  # the global generator, as the actor's
        prev = tensordict.get(EPS_KEY, None)
        if prev is None:
            eps = fresh
        else:
            carried = self.rho * prev + math.sqrt(1.0 - self.rho**2) * fresh
            is_init = tensordict["is_init"].reshape(*loc.shape[:-1], 1)
            eps = torch.where(is_init, fresh, carried)
        action = dist.transforms[0](loc + scale * eps)
        tensordict.set("action", action)
        tensordict.set(self.log_prob_key, dist.log_prob(action))
        tensordict.set(EPS_KEY, eps)
        return tensordict

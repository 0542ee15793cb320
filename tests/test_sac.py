"""SAC: the soft twin-critic target, the actor and temperature losses, checked by hand."""

from __future__ import annotations

import math

import pytest
import torch
from conftest import ACT_DIM, OBS_DIM, SMALL_OFF_POLICY, transitions, twin_q_values
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from usv_rl.algos import common, ddpg, replay, sac
from usv_rl.algos.sac import SACConfig

ACTION_SPEC = Bounded(low=-1.0, high=1.0, shape=(ACT_DIM,))


def small_cfg(**overrides) -> SACConfig:
    return SACConfig(**{**SMALL_OFF_POLICY, **overrides})


def build(cfg: SACConfig):
    actor = common.make_stochastic_actor(
        cfg, OBS_DIM, ACTION_SPEC, "SAC", common.PolicyScale.state, None
    )
    critic = ddpg.make_critic(cfg, OBS_DIM, ACT_DIM)
    loss = sac.make_loss(cfg, actor, critic, ACTION_SPEC)
    with torch.no_grad():
        for params in (loss.qvalue_network_params, loss.target_qvalue_network_params):
            for p in params.values(True, True):
                p.add_(0.1 * torch.randn_like(p))
    return actor, critic, loss


def tanh_normal_log_prob(actor, obs, action) -> torch.Tensor:
    """log pi(a|s) by the formula: a = tanh(u), u ~ N(loc, scale), summed over dimensions."""
    with torch.no_grad():
        params = actor.module[0](TensorDict({"observation": obs}, [obs.shape[0]]))
    loc, scale = params["loc"], params["scale"]
    u = torch.atanh(action)
    log_normal = -((u - loc) ** 2) / (2 * scale**2) - scale.log() - 0.5 * math.log(2 * math.pi)
    return (log_normal - torch.log1p(-(action**2))).sum(-1)


def test_soft_twin_target_by_hand():
    torch.manual_seed(0)
    cfg = small_cfg(gamma=0.9, alpha_init=0.3)
    actor, critic, loss = build(cfg)
    batch = transitions(6, terminated_rows=(2,))
    next_obs = batch["next", "observation"]
    torch.manual_seed(4)  # the loss's first draw: a' ~ pi(.|s'), with the online actor
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        a_next = actor.get_dist(TensorDict({"observation": next_obs}, [6])).rsample()
    log_pi = tanh_normal_log_prob(actor, next_obs, a_next)
    q_next = twin_q_values(critic, loss.target_qvalue_network_params, next_obs, a_next)
    soft_value = (q_next - 0.3 * log_pi).min(0).values
    done = batch["next", "terminated"].squeeze(-1).float()
    y = batch["next", "reward"].squeeze(-1) + 0.9 * (1 - done) * soft_value
    q = twin_q_values(critic, loss.qvalue_network_params, batch["observation"], batch["action"])
    torch.manual_seed(4)
    loss_q, meta = loss.qvalue_v2_loss(batch)
    torch.testing.assert_close(loss_q, ((q - y) ** 2).sum(0).mean(), atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(meta["td_error"], (q - y).abs().max(0).values, atol=1e-4, rtol=1e-4)


def test_actor_and_temperature_losses_by_hand():
    torch.manual_seed(1)
    cfg = small_cfg(alpha_init=0.5)
    actor, critic, loss = build(cfg)
    assert float(loss.target_entropy) == -2.0  # -(action dimensions) of one boat
    batch = transitions(6, seed=1)
    obs = batch["observation"]
    torch.manual_seed(6)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        a = actor.get_dist(TensorDict({"observation": obs}, [6])).rsample()
    log_pi = tanh_normal_log_prob(actor, obs, a)
    q_min = twin_q_values(critic, loss.qvalue_network_params, obs, a).min(0).values
    torch.manual_seed(6)
    loss_actor, meta = loss.actor_loss(batch)
    torch.testing.assert_close(loss_actor, (0.5 * log_pi - q_min).mean(), atol=1e-4, rtol=1e-4)
    loss_alpha = loss._alpha_loss(meta["log_prob"])  # -log(alpha) (log pi + target entropy)
    expected = -math.log(0.5) * (meta["log_prob"] - 2.0)
    torch.testing.assert_close(loss_alpha, expected)


def test_update_moves_alpha_towards_the_target_entropy_and_sets_priorities():
    torch.manual_seed(2)
    cfg = small_cfg(replay="prioritized", alpha_init=1.0, alpha_lr=0.1)
    _, _, loss = build(cfg)
    optimizers = sac.make_optimizers(cfg, loss)
    assert set(optimizers) == {"actor", "critic", "alpha"}
    updater = replay.FusedSoftUpdate(loss, tau=cfg.tau)
    buffer = replay.make_replay_buffer(cfg)
    replay.extend_buffer(buffer, transitions(16, seed=2).reshape(2, 8))
    sample = buffer.sample()
    stats = sac.sac_update(sample, loss, optimizers, updater, buffer, cfg)
    assert set(stats) == {"loss_qvalue", "loss_actor", "loss_alpha", "alpha", "entropy"}
    # a fresh policy's entropy is far above -2: the temperature goes down
    assert float(loss.log_alpha.exp()) < 1.0
    # priority (|delta| + eps) ** alpha, |delta| the larger of the two critics' (SACLoss's)
    # (a transition drawn twice gets two draws of a': the last one written stays)
    last = {
        row * 2 + boat: delta
        for (row, boat), delta in zip(
            sample["index"].tolist(), sample["td_error"].tolist(), strict=True
        )
    }
    for flat, delta in last.items():
        stored = buffer.sampler._sum_tree[flat]
        assert stored == pytest.approx((delta + 1e-8) ** cfg.alpha, rel=1e-4)


def test_fixed_alpha_has_no_temperature_optimizer():
    _, _, loss = build(small_cfg(fixed_alpha=True, alpha_init=0.2))
    optimizers = sac.make_optimizers(small_cfg(fixed_alpha=True), loss)
    assert set(optimizers) == {"actor", "critic"}
    assert float(loss.log_alpha.exp()) == pytest.approx(0.2)
    assert not loss.log_alpha.requires_grad

"""TD3: the twin-critic target with clipped target-policy noise, the actor loss and the delayed
actor / target updates, checked by hand on tiny batches."""

from __future__ import annotations

import copy

import pytest
import torch
from conftest import ACT_DIM, OBS_DIM, SMALL_OFF_POLICY, transitions, twin_q_values
from tensordict import TensorDict
from torchrl.data import Bounded

from usv_rl.algos import ddpg, replay, td3
from usv_rl.algos.td3 import TD3Config

ACTION_SPEC = Bounded(low=-1.0, high=1.0, shape=(ACT_DIM,))


def small_cfg(**overrides) -> TD3Config:
    return TD3Config(**{**SMALL_OFF_POLICY, **overrides})


def build(cfg: TD3Config):
    actor = ddpg.make_actor(cfg, OBS_DIM, ACTION_SPEC)
    critic = ddpg.make_critic(cfg, OBS_DIM, ACT_DIM)
    loss = td3.make_loss(cfg, actor, critic, ACTION_SPEC)
    with torch.no_grad():  # targets that differ from the online nets, critics that differ
        for params in (loss.target_actor_network_params, loss.target_qvalue_network_params):
            for key, p in params.items(True, True):
                if key[-1] in ("weight", "bias"):  # not TanhModule's bounds
                    p.add_(0.1 * torch.randn_like(p))
    return actor, critic, loss


def learner_parts(cfg: TD3Config, loss, seed: int):
    """Adams, the soft updater and a replay buffer holding 16 transitions drawn with ``seed``."""
    optimizers = replay.actor_critic_adams(
        cfg, loss.actor_network_params, loss.qvalue_network_params
    )
    updater = replay.FusedSoftUpdate(loss, tau=cfg.tau)
    buffer = replay.make_replay_buffer(cfg)
    replay.extend_buffer(buffer, transitions(16, seed=seed).reshape(2, 8))
    return optimizers, updater, buffer


def target_action(actor, loss, next_obs) -> torch.Tensor:
    net = copy.deepcopy(actor)
    loss.target_actor_network_params.to_module(net)
    with torch.no_grad():
        return net(TensorDict({"observation": next_obs}, [next_obs.shape[0]]))["action"]


@pytest.mark.parametrize("policy_noise, noise_clip", [(0.0, 0.5), (0.8, 0.1)])
def test_twin_target_with_clipped_policy_noise_by_hand(policy_noise, noise_clip):
    torch.manual_seed(0)
    cfg = small_cfg(gamma=0.9, policy_noise=policy_noise, noise_clip=noise_clip)
    actor, critic, loss = build(cfg)
    batch = transitions(6)
    torch.manual_seed(5)  # TD3Loss draws its target noise first, like torch.randn_like(action)
    noise = (torch.randn(6, ACT_DIM) * policy_noise).clamp(-noise_clip, noise_clip)
    a_next = (target_action(actor, loss, batch["next", "observation"]) + noise).clamp(-1.0, 1.0)
    q_next = twin_q_values(
        critic, loss.target_qvalue_network_params, batch["next", "observation"], a_next
    )
    done = batch["next", "terminated"].squeeze(-1).float()
    y = batch["next", "reward"].squeeze(-1) + 0.9 * (1 - done) * q_next.min(0).values
    q = twin_q_values(critic, loss.qvalue_network_params, batch["observation"], batch["action"])
    torch.manual_seed(5)
    loss_value, meta = loss.value_loss(batch)
    torch.testing.assert_close(meta["target_value"], y)
    torch.testing.assert_close(loss_value, ((q - y) ** 2).sum(0).mean())
    torch.testing.assert_close(meta["td_error"], (q - y) ** 2)


def test_actor_loss_is_minus_the_first_critic():
    torch.manual_seed(1)
    actor, critic, loss = build(small_cfg())
    batch = transitions(6, seed=1)
    with torch.no_grad():
        mu = actor(TensorDict({"observation": batch["observation"]}, [6]))["action"]
    q1 = twin_q_values(critic, loss.qvalue_network_params, batch["observation"], mu)[0]
    loss_actor, _ = loss.actor_loss(batch)
    torch.testing.assert_close(loss_actor, -q1.mean())


def test_actor_and_targets_move_every_policy_delay_steps():
    torch.manual_seed(2)
    cfg = small_cfg(policy_delay=2, replay="prioritized")
    actor, critic, loss = build(cfg)
    optimizers = replay.actor_critic_adams(
        cfg, loss.actor_network_params, loss.qvalue_network_params
    )
    updater = replay.FusedSoftUpdate(loss, tau=cfg.tau)
    buffer = replay.make_replay_buffer(cfg)
    frames = transitions(16, seed=2).reshape(2, 8)
    replay.extend_buffer(buffer, frames)

    def snapshot():
        return [
            p.detach().clone()
            for params in (
                loss.actor_network_params,
                loss.qvalue_network_params,
                loss.target_actor_network_params,
                loss.target_qvalue_network_params,
            )
            for p in [next(iter(params.values(True, True)))]
        ]

    before = snapshot()
    stats = td3.td3_update(buffer.sample(), loss, optimizers, updater, buffer, cfg, False)
    after = snapshot()
    assert "loss_actor" not in stats
    moved = [not torch.equal(b, a) for b, a in zip(before, after, strict=True)]
    assert moved == [False, True, False, False]  # only the critics
    stats = td3.td3_update(buffer.sample(), loss, optimizers, updater, buffer, cfg, True)
    assert "loss_actor" in stats
    moved = [not torch.equal(b, a) for b, a in zip(after, snapshot(), strict=True)]
    assert moved == [True, True, True, True]


def delayed_pair(weight: float) -> tuple[dict[str, float], dict[str, float], torch.Tensor]:
    """Stats of a critic-only step and then a full step with ``actor_smoothness_weight``, and an
    actor weight after them; the same nets, data and draws whatever the weight."""
    torch.manual_seed(6)
    cfg = small_cfg(actor_smoothness_weight=weight)
    _, _, loss = build(cfg)
    optimizers, updater, buffer = learner_parts(cfg, loss, seed=6)
    sample = buffer.sample()
    critic_only = td3.td3_update(sample, loss, optimizers, updater, buffer, cfg, False)
    full = td3.td3_update(sample, loss, optimizers, updater, buffer, cfg, True)
    return critic_only, full, next(iter(loss.actor_network_params.values(True, True))).clone()


def test_actor_smoothness_joins_the_actor_step_only():
    critic_only, full, actor_weight = delayed_pair(3.0)
    _, plain, plain_actor_weight = delayed_pair(0.0)
    assert "actor_smoothness" not in critic_only and "actor_smoothness" not in plain
    assert full["actor_smoothness"] > 0
    assert full["loss_actor"] == pytest.approx(plain["loss_actor"], rel=1e-6)  # -Q is logged
    assert not torch.equal(actor_weight, plain_actor_weight)  # the term moved the actor


def test_agent_delays_the_actor_and_keeps_the_phase_in_its_state():
    from usv_rl import compose, make_env
    from usv_rl.algos import make_agent

    cfg = compose(["algo=td3", "algo.hidden_sizes=[16,16]", "algo.num_envs=2"])
    env = make_env(cfg, batch_size=2, seed=0)
    agent = make_agent(cfg.algo, env)
    assert isinstance(agent, td3.TD3Agent)
    replay.extend_buffer(agent.buffer, transitions(32, seed=3).reshape(2, 16))
    firsts = [agent.update(agent.buffer.sample()) for _ in range(4)]
    assert ["loss_actor" in s for s in firsts] == [False, True, False, True]
    state = agent.state_dict()
    assert state["critic_steps"] == 4 and set(state) >= {"actor_optimizer", "critic_optimizer"}
    other = make_agent(cfg.algo, env)
    other.load_state_dict(state)
    assert other.critic_steps == 4


def test_priority_is_the_larger_critics_abs_td_error_pow_alpha():
    torch.manual_seed(3)
    cfg = small_cfg(replay="prioritized", alpha=0.6, gamma=0.9, policy_noise=0.0)
    actor, critic, loss = build(cfg)
    # before the hand target: creating the updater may sync the targets
    optimizers, updater, buffer = learner_parts(cfg, loss, seed=3)
    sample = buffer.sample()
    next_obs = sample["next", "observation"]
    a_next = target_action(actor, loss, next_obs)  # no target noise: deterministic
    q_next = twin_q_values(critic, loss.target_qvalue_network_params, next_obs, a_next)
    done = sample["next", "terminated"].squeeze(-1).float()
    y = sample["next", "reward"].squeeze(-1) + 0.9 * (1 - done) * q_next.min(0).values
    q = twin_q_values(critic, loss.qvalue_network_params, sample["observation"], sample["action"])
    delta = (q - y).abs().max(0).values  # before the update, by hand
    td3.td3_update(sample, loss, optimizers, updater, buffer, cfg, True)
    flat = (sample["index"][:, 0] * 2 + sample["index"][:, 1]).tolist()
    stored = torch.tensor([buffer.sampler._sum_tree[i] for i in flat])
    torch.testing.assert_close(stored, (delta + 1e-8) ** 0.6, rtol=1e-4, atol=1e-6)


def test_td3_keeps_the_replay_frames_that_ddpg_doubled():
    """TD3's schema inherits DDPG's; DDPG's 200k frames (its OU annealing) must not leak in."""
    assert ddpg.DDPGConfig().total_frames == 200_000
    assert TD3Config().total_frames == replay.OffPolicyConfig().total_frames == 100_000

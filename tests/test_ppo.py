"""PPO: the clipped surrogate and critic terms by hand, and the minibatch epochs."""

from __future__ import annotations

import pytest
import torch
from conftest import policy_kl_by_hand
from tensordict import TensorDict
from torchrl.data import Bounded

from usv_rl.algos import a2c, ppo
from usv_rl.algos.ppo import PPOConfig
from usv_rl.errors import UsvConfigError

OBS_DIM = 20  # the default observation: the paper's 19-D and the turn sign
BOX = Bounded(low=-1.0, high=1.0, shape=(3, 2))


def small_cfg(**overrides) -> PPOConfig:
    base = dict(
        hidden_sizes=[16, 16],
        num_envs=2,
        frames_per_batch=8,
        minibatch_size=4,
        normalize_advantage=False,
    )
    base.update(overrides)
    return PPOConfig(**base)


def test_clipped_surrogate_and_critic_terms_by_hand():
    torch.manual_seed(0)
    cfg = small_cfg(clip_epsilon=0.2, entropy_coef=0.0, critic_coef=0.5)
    actor, critic = a2c.make_actor(cfg, OBS_DIM, BOX), a2c.make_critic(cfg, OBS_DIM)
    loss = ppo.make_loss(cfg, actor, critic)
    b = 6
    g = torch.Generator().manual_seed(1)
    td = TensorDict(
        {
            "observation": torch.randn(b, OBS_DIM, generator=g),
            "action": torch.rand(b, 2, generator=g) * 1.6 - 0.8,
            "advantage": torch.tensor([1.0, 1.0, -1.0, -1.0, 2.0, -0.5])[:, None],
            "value_target": torch.tensor([0.5, -1.0, 2.0, 0.0, 1.0, -0.5])[:, None],
        },
        [b],
    )
    with torch.no_grad():
        log_prob = actor.get_dist(td.select("observation")).log_prob(td["action"])
    # choose the behaviour log-probs so the ratios pi / pi_old are known
    ratio = torch.tensor([1.5, 0.7, 1.5, 0.7, 1.1, 0.9])
    td["action_log_prob"] = log_prob - ratio.log()
    adv = td["advantage"].squeeze(-1)
    clipped = ratio.clamp(0.8, 1.2)
    gain = torch.minimum(ratio * adv, clipped * adv)
    # by hand: (1.2, 0.7, -1.5, -0.8, 2.2, -0.45)
    torch.testing.assert_close(gain, torch.tensor([1.2, 0.7, -1.5, -0.8, 2.2, -0.45]))
    out = loss(td)
    torch.testing.assert_close(out["loss_objective"], -gain.mean(), atol=1e-5, rtol=1e-5)
    with torch.no_grad():
        values = critic(td.select("observation"))["state_value"]
    expected_critic = 0.5 * ((td["value_target"] - values) ** 2).mean()
    torch.testing.assert_close(out["loss_critic"], expected_critic)
    assert "loss_entropy" not in out


def test_minibatches_cover_each_frame_once_per_epoch():
    cfg = small_cfg(epochs=3, minibatch_size=4, frames_per_batch=8)
    data = TensorDict({"frame": torch.arange(8).reshape(2, 4)}, [2, 4])
    torch.manual_seed(0)
    batches = ppo.minibatches(data, cfg)
    assert len(batches) == 3 * 2 and all(b.shape == (4,) for b in batches)
    for epoch in range(3):
        frames = torch.cat([b["frame"] for b in batches[2 * epoch : 2 * epoch + 2]])
        assert sorted(frames.tolist()) == list(range(8))


def test_minibatch_must_divide_the_batch():
    with pytest.raises(UsvConfigError, match="algo.minibatch_size: 3"):
        small_cfg(minibatch_size=3)


def test_learn_takes_epochs_times_minibatches_steps(monkeypatch):
    from usv_rl import compose, make_env
    from usv_rl.algos import make_agent

    cfg = compose(
        [
            "algo=ppo",
            "algo.hidden_sizes=[16,16]",
            "algo.num_envs=4",
            "algo.frames_per_batch=16",
            "algo.minibatch_size=8",
            "algo.epochs=2",
        ]
    )
    torch.manual_seed(0)
    env = make_env(cfg, batch_size=4, seed=0)
    agent = make_agent(cfg.algo, env)
    assert isinstance(agent, ppo.PPOAgent)
    collector = agent.make_collector(env, total_frames=16)
    batch = next(iter(collector))
    collector.shutdown()
    calls = []
    step = agent.step  # a2c.gradient_step (algo.compile and algo.amp are off)

    def counting(*args, **kwargs):
        calls.append(args[0].shape)
        return step(*args, **kwargs)

    monkeypatch.setattr(agent, "step", counting)
    stats = agent.learn(batch, frames=16)
    assert calls == [torch.Size([8])] * 4
    assert {"loss_objective", "loss_critic", "clip_fraction", "kl_approx"} <= set(stats)


def test_ppo_with_target_kl_measures_the_kl_after_all_its_epochs():
    """PPO's schedule is off by default; with ``algo.target_kl`` its KL is the policy's move
    over the whole batch's epochs (a copy of the actor before against after, in closed form)."""
    import copy

    from usv_rl import compose, make_env
    from usv_rl.algos import make_agent

    common = ["algo=ppo", "algo.hidden_sizes=[16,16]", "algo.num_envs=4"]
    common += ["algo.frames_per_batch=16", "algo.minibatch_size=8", "algo.epochs=2"]
    assert compose(common).algo.target_kl is None
    cfg = compose([*common, "algo.target_kl=1e-9"])
    torch.manual_seed(0)
    env = make_env(cfg, batch_size=4, seed=0)
    agent = make_agent(cfg.algo, env)
    collector = agent.make_collector(env, total_frames=16)
    batch = next(iter(collector))
    collector.shutdown()
    before = copy.deepcopy(agent.actor)
    stats = agent.learn(batch.clone(), frames=16)
    hand = policy_kl_by_hand(before, agent.actor, batch)
    assert stats["kl"] == pytest.approx(hand, rel=1e-4)
    assert agent.adapted_actor_lr == pytest.approx(1e-3 / 1.5)  # any move is above 2e-9

"""A2C builders against hand computations: GAE, the policy-gradient, critic and entropy terms."""

from __future__ import annotations

import dataclasses
import io
import math

import pytest
import torch
from conftest import policy_kl_by_hand
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, OneHot
from torchrl.envs.utils import ExplorationType, set_exploration_type

from usv_rl.algos import a2c, common, make_agent
from usv_rl.algos.a2c import A2CAgent, A2CConfig
from usv_rl.errors import UsvConfigError

OBS_DIM = 20  # the default observation: the paper's 19-D and the turn sign
BOX = Bounded(low=-1.0, high=1.0, shape=(3, 2))  # batched like the env's: [N, 2]
FIVE = Categorical(n=5, shape=(3,), dtype=torch.int64)  # discrete5: [N] indices


def small_cfg(**overrides) -> A2CConfig:
    """Small nets, 4 boats, 16 frames a batch, no advantage normalisation."""
    base = dict(hidden_sizes=[16, 16], num_envs=4, frames_per_batch=16, normalize_advantage=False)
    base.update(overrides)
    return A2CConfig(**base)


def flag(values: list[int]) -> torch.Tensor:
    """A [1, T, 1] bool tensor."""
    return torch.tensor(values, dtype=torch.bool).reshape(1, -1, 1)


def hand_trajectory(seed: int = 0) -> TensorDict:
    """One boat, T = 6: terminated at t = 1, truncated at t = 3, cut by the batch end at t = 5."""
    g = torch.Generator().manual_seed(seed)
    t_len = 6
    obs = torch.randn(1, t_len, OBS_DIM, generator=g)
    next_obs = torch.cat([obs[:, 1:], torch.randn(1, 1, OBS_DIM, generator=g)], dim=1)
    next_obs[:, 1] = torch.randn(OBS_DIM, generator=g)  # terminal states differ from the resets
    next_obs[:, 3] = torch.randn(OBS_DIM, generator=g)
    terminated = flag([0, 1, 0, 0, 0, 0])
    truncated = flag([0, 0, 0, 1, 0, 0])
    return TensorDict(
        {
            "observation": obs,
            "action": torch.rand(1, t_len, 2, generator=g) * 1.6 - 0.8,
            "next": {
                "observation": next_obs,
                "reward": torch.tensor([1.0, -2.0, 0.5, 3.0, -1.0, 2.0]).reshape(1, -1, 1),
                "done": terminated | truncated,
                "terminated": terminated,
                "truncated": truncated,
            },
        },
        [1, t_len],
    )


def hand_gae(values, next_values, rewards, done, terminated, gamma, lmbda) -> list[float]:
    """A_t = delta_t + gamma lambda (1 - done_t) A_{t+1}, delta_t = r + gamma V' (1 - term) - V."""
    advantages, running = [0.0] * len(rewards), 0.0
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * next_values[t] * (1 - terminated[t]) - values[t]
        running = delta + gamma * lmbda * (1 - done[t]) * running
        advantages[t] = running
    return advantages


def state_values(critic, obs: torch.Tensor) -> list[float]:
    """V(s) of each row of ``obs`` [1, T, D], straight from the critic network."""
    with torch.no_grad():
        values = critic(TensorDict({"observation": obs}, obs.shape[:-1]))["state_value"]
    return values.flatten().tolist()


# --------------------------------------------------------------------------- config and nets
def test_defaults():
    cfg = A2CConfig()
    assert cfg.hidden_sizes == [256, 256] and cfg.lr == 1e-3 and cfg.gamma == 0.99
    assert (cfg.gae_lambda, cfg.entropy_coef, cfg.critic_coef) == (0.95, 0.001, 0.5)
    # hundreds of boats, 8 steps each per batch: what a batched simulator is for
    assert (cfg.num_envs, cfg.frames_per_batch, cfg.init_random_frames) == (256, 2048, 0)
    # the actor's rate held to a policy KL of 0.01, PPO's reward scale, the sweep's spread, 3M
    assert (cfg.target_kl, cfg.reward_scale, cfg.init_scale) == (0.01, 0.01, 0.3)
    assert (cfg.total_frames, cfg.kl_rate_factor, cfg.kl_min_lr, cfg.kl_max_lr) == (
        3_000_000,
        1.5,
        1e-6,
        1e-2,
    )


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("activation", "sigmoid", "algo.activation"),
        ("critic_loss", "huber", "algo.critic_loss"),
        ("gae_lambda", 1.5, "algo.gae_lambda"),
        ("gamma", 0.0, "algo.gamma"),
        ("lr", 0.0, "algo.lr"),
        ("entropy_coef", -0.1, "algo.entropy_coef"),
        ("frames_per_batch", 1000, "algo.frames_per_batch"),
        ("max_grad_norm", 0.0, "algo.max_grad_norm"),
        ("init_scale", 1e-5, "algo.init_scale"),
        ("hidden_sizes", [], "algo.hidden_sizes"),
        ("target_kl", 0.0, "algo.target_kl"),
        ("kl_rate_factor", 1.0, "algo.kl_rate_factor"),
        ("kl_cap", 0.0, "algo.kl_cap"),
        ("kl_cap_halvings", 0, "algo.kl_cap_halvings"),
        ("kl_max_lr", 1e-6, "algo.kl_max_lr: 1e-06 must be > kl_min_lr=1e-06"),
    ],
)
def test_construction_checks_name_the_field(field, value, match):
    with pytest.raises(UsvConfigError, match=match):
        dataclasses.replace(A2CConfig(), **{field: value})


def test_network_shapes_follow_the_action_spec():
    cfg = A2CConfig()
    weight_shapes = lambda net: [tuple(p.shape) for n, p in net.named_parameters() if "weight" in n]  # noqa: E731
    assert weight_shapes(a2c.make_actor(cfg, OBS_DIM, BOX)) == [(256, 20), (256, 256), (4, 256)]
    assert weight_shapes(a2c.make_actor(cfg, OBS_DIM, FIVE)) == [(256, 20), (256, 256), (5, 256)]
    assert weight_shapes(a2c.make_critic(cfg, OBS_DIM)) == [(256, 20), (256, 256), (1, 256)]
    with pytest.raises(UsvConfigError, match="env.action_space"):
        a2c.make_actor(cfg, OBS_DIM, OneHot(n=5, shape=(3, 5)))


# --------------------------------------------------------------------------- GAE
@pytest.mark.parametrize("gamma, lmbda", [(0.9, 0.8), (0.99, 1.0)])
def test_gae_by_hand(gamma, lmbda):
    torch.manual_seed(0)
    cfg = small_cfg(gamma=gamma, gae_lambda=lmbda)
    actor, critic = a2c.make_actor(cfg, OBS_DIM, BOX), a2c.make_critic(cfg, OBS_DIM)
    loss = a2c.make_loss(cfg, actor, critic)
    td = hand_trajectory()
    values = state_values(critic, td["observation"])
    next_values = state_values(critic, td["next", "observation"])
    flat = lambda key: td["next", key].flatten().float().tolist()  # noqa: E731
    expected = hand_gae(
        values, next_values, flat("reward"), flat("done"), flat("terminated"), gamma, lmbda
    )
    out = a2c.compute_advantage(loss, td.clone())
    assert out["advantage"].shape == (1, 6, 1)
    torch.testing.assert_close(out["advantage"].flatten(), torch.tensor(expected))
    target = torch.tensor(expected) + torch.tensor(values)  # critic regresses on A + V
    torch.testing.assert_close(out["value_target"].flatten(), target)
    torch.testing.assert_close(out["state_value"].flatten(), torch.tensor(values))


def test_gae_is_per_boat_and_normalised():
    torch.manual_seed(1)
    cfg = small_cfg(gamma=0.9, gae_lambda=0.8, normalize_advantage=True)
    actor, critic = a2c.make_actor(cfg, OBS_DIM, BOX), a2c.make_critic(cfg, OBS_DIM)
    loss = a2c.make_loss(cfg, actor, critic)
    two = torch.cat([hand_trajectory(0), hand_trajectory(1)], dim=0)  # [2, 6]: two boats
    raw = []
    for boat in range(2):
        td = two[boat : boat + 1]
        flat = lambda key, td=td: td["next", key].flatten().float().tolist()  # noqa: E731
        raw += hand_gae(
            state_values(critic, td["observation"]),
            state_values(critic, td["next", "observation"]),
            flat("reward"),
            flat("done"),
            flat("terminated"),
            0.9,
            0.8,
        )
    raw = torch.tensor(raw)
    out = a2c.compute_advantage(loss, two.clone())
    normalised = (raw - raw.mean()) / raw.std()
    torch.testing.assert_close(out["advantage"].flatten(), normalised, atol=1e-4, rtol=1e-4)


# --------------------------------------------------------------------------- loss terms
def test_actor_critic_and_entropy_terms_by_hand_tanh_normal():
    torch.manual_seed(2)
    cfg = small_cfg(entropy_coef=0.05, critic_coef=0.5)
    actor, critic = a2c.make_actor(cfg, OBS_DIM, BOX), a2c.make_critic(cfg, OBS_DIM)
    loss = a2c.make_loss(cfg, actor, critic)
    td = hand_trajectory()
    td["advantage"] = torch.tensor([0.5, -1.0, 2.0, 0.25, -0.75, 1.5]).reshape(1, 6, 1)
    td["value_target"] = torch.tensor([1.0, 0.0, -1.0, 2.0, 0.5, -0.5]).reshape(1, 6, 1)
    with torch.no_grad():
        params = actor.module[0](td.select("observation").clone())  # loc, scale of the net
    loc, scale, a = params["loc"], params["scale"], td["action"]
    u = torch.atanh(a)  # TanhNormal on [-1, 1]: a = tanh(u), u ~ N(loc, scale)
    log_normal = -((u - loc) ** 2) / (2 * scale**2) - scale.log() - 0.5 * math.log(2 * math.pi)
    log_prob = (log_normal - torch.log1p(-(a**2))).sum(-1, keepdim=True)
    out = loss(td)
    expected = -(log_prob * td["advantage"]).mean()
    torch.testing.assert_close(out["loss_objective"], expected, atol=1e-5, rtol=1e-5)
    values = torch.tensor(state_values(critic, td["observation"])).reshape(1, 6, 1)
    critic_expected = 0.5 * ((td["value_target"] - values) ** 2).mean()
    torch.testing.assert_close(out["loss_critic"], critic_expected)
    # entropy bonus: the loss *subtracts* coef * H, so more entropy lowers the loss
    torch.testing.assert_close(out["loss_entropy"], -0.05 * out["entropy"])


def test_actor_and_entropy_terms_by_hand_categorical():
    torch.manual_seed(3)
    cfg = small_cfg(entropy_coef=0.1)
    actor, critic = a2c.make_actor(cfg, OBS_DIM, FIVE), a2c.make_critic(cfg, OBS_DIM)
    loss = a2c.make_loss(cfg, actor, critic)
    td = hand_trajectory().exclude("action")
    td["action"] = torch.tensor([[0, 4, 2, 1, 3, 2]])
    td["advantage"] = torch.tensor([0.5, -1.0, 2.0, 0.25, -0.75, 1.5]).reshape(1, 6, 1)
    td["value_target"] = torch.zeros(1, 6, 1)
    with torch.no_grad():
        logits = actor.module[0](td.select("observation").clone())["logits"]
    log_p = torch.log_softmax(logits, dim=-1)
    chosen = log_p.gather(-1, td["action"].unsqueeze(-1))
    out = loss(td)
    torch.testing.assert_close(out["loss_objective"], -(chosen * td["advantage"]).mean())
    entropy = -(log_p.exp() * log_p).sum(-1).mean()
    torch.testing.assert_close(out["entropy"], entropy)
    torch.testing.assert_close(out["loss_entropy"], -0.1 * entropy)
    assert out["loss_entropy"] < 0


def test_entropy_step_raises_entropy():
    """With only the entropy term weighted, a gradient step makes the policy more random."""
    torch.manual_seed(4)
    cfg = small_cfg(entropy_coef=1.0, critic_coef=0.0, lr=1e-2, max_grad_norm=None)
    actor, critic = a2c.make_actor(cfg, OBS_DIM, FIVE), a2c.make_critic(cfg, OBS_DIM)
    loss = a2c.make_loss(cfg, actor, critic)
    optimizer = a2c.make_optimizer(cfg, loss)
    td = hand_trajectory().exclude("action")
    td["action"] = torch.tensor([[0, 4, 2, 1, 3, 2]])
    td["advantage"] = torch.zeros(1, 6, 1)  # no policy-gradient signal
    td["value_target"] = torch.zeros(1, 6, 1)
    before = a2c.gradient_step(td, loss, optimizer, cfg)["entropy"]
    after = float(loss(td)["entropy"])
    assert after > before


# --------------------------------------------------------------------------- policies
@pytest.mark.parametrize("spec", [BOX, FIVE], ids=["continuous", "discrete5"])
def test_greedy_is_deterministic_and_stochastic_stays_valid(spec):
    torch.manual_seed(5)
    cfg = small_cfg()
    actor = a2c.make_actor(cfg, OBS_DIM, spec)
    greedy = common.GreedyPolicy(actor)
    td = TensorDict({"observation": 3 * torch.randn(256, OBS_DIM)}, [256])
    with torch.no_grad():
        net = actor.module[0](td.clone())
        first = greedy(td.clone())["action"]
        with set_exploration_type(ExplorationType.RANDOM):  # greedy whatever the context
            second = greedy(td.clone())["action"]
        with set_exploration_type(ExplorationType.DETERMINISTIC):  # as run_episodes calls it
            third = actor(td.clone())["action"]
        with set_exploration_type(ExplorationType.RANDOM):
            samples = [actor(td.clone())["action"] for _ in range(2)]
    assert torch.equal(first, second) and torch.equal(first, third)
    assert not torch.equal(samples[0], samples[1])
    if spec is BOX:
        torch.testing.assert_close(first, torch.tanh(net["loc"]))
        for action in samples:
            assert action.shape == (256, 2) and action.abs().max() <= 1.0
    else:
        assert torch.equal(first, net["logits"].argmax(-1))
        for action in samples:
            assert action.shape == (256,) and action.dtype == torch.int64
            assert int(action.min()) >= 0 and int(action.max()) < 5


def test_lr_annealing():
    cfg = small_cfg(anneal_lr=True, target_kl=None, lr=1e-3, lr_annealing_frames=1000)
    assert a2c.learning_rates(cfg, 0) == pytest.approx((1e-3, 1e-3))
    assert a2c.learning_rates(cfg, 250) == pytest.approx((0.75e-3, 0.75e-3))
    assert a2c.learning_rates(cfg, 5000) == (0.0, 0.0)
    assert a2c.learning_rates(small_cfg(), 5000) == pytest.approx((1e-3, 1e-3))
    own = small_cfg(
        anneal_lr=True, target_kl=None, lr=1e-3, actor_lr=1e-4, lr_annealing_frames=1000
    )
    assert a2c.learning_rates(own, 250) == pytest.approx((0.75e-4, 0.75e-3))


def test_actor_lr_moves_only_the_actor_at_its_own_rate():
    """With ``actor_lr``, the first Adam step moves each actor parameter by at most that rate
    (Adam's first step is lr * sign(grad)) and each critic parameter by at most ``lr``."""
    from usv_rl.algos.a2c import make_critic, make_loss, make_optimizer

    cfg = small_cfg(lr=1e-3, actor_lr=1e-5)
    actor, critic = a2c.make_actor(cfg, OBS_DIM, BOX), make_critic(cfg, OBS_DIM)
    loss = make_loss(cfg, actor, critic)
    optimizer = make_optimizer(cfg, loss)
    assert [g["lr"] for g in optimizer.param_groups] == [1e-5, 1e-3]
    before_actor = [p.detach().clone() for p in actor.parameters()]
    before_critic = [p.detach().clone() for p in critic.parameters()]
    batch = a2c.compute_advantage(loss, hand_trajectory())
    a2c.gradient_step(batch, loss, optimizer, cfg)
    pairs = zip(actor.parameters(), before_actor, strict=True)
    actor_moves = [(p.detach() - b).abs().max() for p, b in pairs]
    pairs = zip(critic.parameters(), before_critic, strict=True)
    critic_moves = [(p.detach() - b).abs().max() for p, b in pairs]
    assert max(actor_moves) <= 1e-5 * 1.001 and max(actor_moves) > 0.5e-5
    assert max(critic_moves) <= 1e-3 * 1.001 and max(critic_moves) > 0.5e-3


def test_target_kl_and_annealing_both_setting_the_actor_rate_are_refused():
    match = "algo.anneal_lr: true sets the actor's rate, which algo.target_kl=0.01 adapts"
    with pytest.raises(UsvConfigError, match=match):
        small_cfg(target_kl=0.01, anneal_lr=True)


def test_policy_distribution_is_the_normal_before_the_tanh_and_its_kl_is_closed_form():
    """The Normal the actor's loc and scale outputs define (TanhNormal's root), and its KL
    against the closed form KL(N(m0, s0) || N(m1, s1)) = log(s1 / s0) + (s0^2 + (m0 - m1)^2)
    / (2 s1^2) - 1/2, summed over the two action dimensions and averaged over the states."""
    torch.manual_seed(0)
    cfg = small_cfg()
    actor = a2c.make_actor(cfg, OBS_DIM, BOX)
    batch = TensorDict({"observation": torch.randn(5, 3, OBS_DIM)}, [5, 3])
    with torch.no_grad():
        out = actor.module[0](batch.clone())  # the loc and scale, before any distribution
    dist = a2c.policy_distribution(actor, batch)
    torch.testing.assert_close(dist.loc, out["loc"])
    torch.testing.assert_close(dist.scale, out["scale"])
    m0, s0 = torch.tensor([[0.0, 1.0]]), torch.tensor([[1.0, 0.5]])
    m1, s1 = torch.tensor([[1.0, 1.0]]), torch.tensor([[2.0, 0.5]])
    hand = (math.log(2.0) + (1.0 + 1.0) / 8 - 0.5) + 0.0  # the second dimension: equal
    got = a2c.mean_kl(torch.distributions.Normal(m0, s0), torch.distributions.Normal(m1, s1))
    assert got == pytest.approx(hand)
    logits0, logits1 = torch.tensor([[0.0, 0.0]]), torch.tensor([[math.log(3.0), 0.0]])
    hand = 0.5 * math.log(0.5 / 0.75) + 0.5 * math.log(0.5 / 0.25)  # p = (.5, .5), q = (.75, .25)
    got = a2c.mean_kl(
        torch.distributions.Categorical(logits=logits0),
        torch.distributions.Categorical(logits=logits1),
    )
    assert got == pytest.approx(hand)


@pytest.mark.parametrize(
    ("rate", "kl", "expected"),
    [
        (1e-3, 0.03, 1e-3 / 1.5),  # above 2 x target: slower
        (1e-3, 0.004, 1.5e-3),  # below target / 2: faster
        (1e-3, 0.01, 1e-3),  # within: unchanged
        (1e-3, 0.02, 1e-3),  # at 2 x target: unchanged
        (1.2e-6, 1.0, 1e-6),  # never below kl_min_lr
        (9e-3, 0.001, 1e-2),  # never above kl_max_lr
        (1e-3, 0.0, 1e-3),  # a step that did not move the policy says nothing: unchanged
        (1e-3, float("nan"), 1e-3),  # nor does a NaN
    ],
)
def test_adapted_rate_by_hand(rate, kl, expected):
    cfg = small_cfg(target_kl=0.01)
    assert a2c.adapted_rate(cfg, rate, kl) == pytest.approx(expected)


# --------------------------------------------------------------------------- the real env
@pytest.fixture(scope="module")
def composed():
    """``compose`` with ``algo=a2c``."""
    from usv_rl import compose

    def _compose(*overrides: str):
        return compose(["algo=a2c", "logger=none", *overrides])

    return _compose


def test_the_a2c_option_is_the_schema_defaults(composed):
    cfg = composed()
    assert OmegaConf.to_object(cfg.algo) == A2CConfig()


def agent_and_batch(composed, env_group: str, *overrides: str, seed: int = 0):
    """An A2CAgent (small nets, 4 boats) on the real env and one 16-frame batch it collected."""
    from usv_rl import make_env

    cfg = composed(
        f"env={env_group}",
        "algo.hidden_sizes=[16,16]",
        "algo.num_envs=4",
        "algo.frames_per_batch=16",
        *overrides,
    )
    torch.manual_seed(seed)
    env = make_env(cfg, batch_size=4, seed=seed)
    agent = make_agent(cfg.algo, env)
    collector = agent.make_collector(env, total_frames=16)
    batch = next(iter(collector))
    collector.shutdown()
    return agent, batch, env


@pytest.mark.parametrize("env_group", ["kinematic", "discrete5"])
def test_learn_on_real_env_batch(composed, env_group):
    agent, batch, _ = agent_and_batch(composed, env_group)
    assert isinstance(agent, A2CAgent) and batch.shape == (4, 4)
    if env_group == "discrete5":
        assert batch["action"].dtype == torch.int64
        assert int(batch["action"].min()) >= 0 and int(batch["action"].max()) < 5
    else:
        assert batch["action"].shape == (4, 4, 2) and batch["action"].abs().max() <= 1.0
    before = [p.detach().clone() for p in agent.loss.parameters()]
    stats = agent.learn(batch, frames=16)
    after = list(agent.loss.parameters())
    expected = {"loss_objective", "loss_critic", "loss_entropy", "entropy", "grad_norm", "lr"}
    assert expected <= set(stats)
    assert all(isinstance(v, float) and math.isfinite(v) for v in stats.values())
    assert all(not torch.equal(b, a) for b, a in zip(before, after, strict=True))
    assert "advantage" not in batch  # the caller's batch is left as it was


def test_actor_start_frames_trains_the_critic_alone_first(composed):
    """The batches that start within ``actor_start_frames`` move the critic only: the actor gets
    no gradient and no Adam moments, so its first step after the hold is a fresh Adam step."""
    agent, batch, _ = agent_and_batch(composed, "kinematic", "algo.actor_start_frames=32")
    actor_params = list(agent.actor.parameters())

    def moved(module, frames: int) -> list[bool]:
        before = [p.detach().clone() for p in module.parameters()]
        agent.learn(batch, frames=frames)
        return [not torch.equal(b, p) for b, p in zip(before, module.parameters(), strict=True)]

    for frames in (16, 32):  # the batches of frames 0-15 and 16-31
        assert not any(moved(agent.actor, frames)) and all(moved(agent.critic, frames))
    assert all(p.grad is None and p not in agent.optimizer.state for p in actor_params)
    assert all(moved(agent.actor, 48))  # frames 32-47
    assert all(agent.optimizer.state[p]["step"] == 1 for p in actor_params)


def test_reward_scale_multiplies_the_rewards_gae_sees(composed):
    agent, batch, _ = agent_and_batch(composed, "kinematic", "algo.reward_scale=0.1")
    rewards = batch["next", "reward"].clone()
    assert rewards.abs().sum() > 0
    cfg, targets = agent.cfg, []
    for boat in range(batch.shape[0]):
        td = batch[boat : boat + 1]
        flat = lambda key, td=td: td["next", key].flatten().float().tolist()  # noqa: E731
        values = state_values(agent.critic, td["observation"])
        advantages = hand_gae(
            values,
            state_values(agent.critic, td["next", "observation"]),
            [0.1 * r for r in flat("reward")],
            flat("done"),
            flat("terminated"),
            cfg.gamma,
            cfg.gae_lambda,
        )
        targets += [a + v for a, v in zip(advantages, values, strict=True)]
    stats = agent.learn(batch, frames=16)
    assert stats["value_target"] == pytest.approx(sum(targets) / len(targets), rel=1e-5)
    assert torch.equal(batch["next", "reward"], rewards)  # the logged rewards stay the env's


def test_target_kl_adapts_the_actor_rate_to_the_kl_the_batch_moved_the_policy_by(composed):
    """The stats' KL is KL(policy before || after) on the batch's observations, computed here
    from a copy of the actor taken before the step; the next batch's actor rate is the first
    rate divided or multiplied by 1.5 as that KL says; the critic keeps ``lr``."""
    import copy

    agent, batch, _ = agent_and_batch(composed, "kinematic")  # A2C's default target_kl: 0.01
    assert agent.cfg.target_kl == 0.01
    before = copy.deepcopy(agent.actor)
    stats = agent.learn(batch.clone(), frames=16)
    hand = policy_kl_by_hand(before, agent.actor, batch)
    assert stats["kl"] == pytest.approx(hand, rel=1e-4)
    assert stats["actor_lr"] == 1e-3
    expected = 1e-3 / 1.5 if stats["kl"] > 0.02 else 1.5e-3 if stats["kl"] < 0.005 else 1e-3
    assert agent.adapted_actor_lr == pytest.approx(expected)
    second = agent.learn(batch.clone(), frames=32)
    assert second["actor_lr"] == pytest.approx(expected)
    assert [g["lr"] for g in agent.optimizer.param_groups] == pytest.approx([expected, 1e-3])
    unadapted = agent_and_batch(composed, "kinematic", "algo.target_kl=null")[0]
    assert "kl" not in unadapted.learn(batch.clone(), frames=16)


def test_kl_cap_halves_the_actors_move_until_the_batch_moved_the_policy_by_at_most_it(composed):
    """With ``kl_cap`` the actor ends at start + move / 2^k, the move being the one an uncapped
    twin (same seed, same batch) takes, k the fewest halvings that bring the closed-form KL
    within the cap; the rate adapts to the whole move's KL (with a target equal to it, the rate
    stays, where the pulled-back KL, below half the target, would raise it); the critic moves
    as the twin's."""
    import copy

    twin, batch, _ = agent_and_batch(composed, "kinematic")
    start = copy.deepcopy(twin.actor)
    full = twin.learn(batch.clone(), frames=16)
    full_kl = policy_kl_by_hand(start, twin.actor, batch)
    assert full_kl > 1e-5
    cap = full_kl / 30  # the KL falls about 4x a halving: 3 halvings at least
    agent, same, _ = agent_and_batch(
        composed, "kinematic", f"algo.kl_cap={cap}", f"algo.target_kl={full_kl}"
    )
    assert torch.equal(same["observation"], batch["observation"])
    stats = agent.learn(same.clone(), frames=16)
    k = stats["kl_halvings"]
    assert k >= 3 and stats["step_kl"] == pytest.approx(full["kl"], rel=1e-5)

    def halfway(k: int):  # start + (twin's move) / 2^k, by hand
        actor = copy.deepcopy(start)
        with torch.no_grad():
            trio = zip(actor.parameters(), start.parameters(), twin.actor.parameters(), strict=True)
            for p, s, f in trio:
                p.copy_(s + (f - s) / 2**k)
        return actor

    for p, q in zip(agent.actor.parameters(), halfway(k).parameters(), strict=True):
        torch.testing.assert_close(p, q)
    assert policy_kl_by_hand(start, halfway(k), batch) <= cap
    assert policy_kl_by_hand(start, halfway(k - 1), batch) > cap
    assert stats["kl"] == pytest.approx(policy_kl_by_hand(start, agent.actor, batch), rel=1e-2)
    assert agent.adapted_actor_lr == 1e-3  # the whole step's KL is the target: unchanged
    for p, q in zip(agent.critic.parameters(), twin.critic.parameters(), strict=True):
        torch.testing.assert_close(p, q)
    # at most kl_cap_halvings; a cap the move stays within takes none
    agent, same, _ = agent_and_batch(
        composed, "kinematic", f"algo.kl_cap={cap}", "algo.kl_cap_halvings=1"
    )
    assert agent.learn(same.clone(), frames=16)["kl_halvings"] == 1
    for p, q in zip(agent.actor.parameters(), halfway(1).parameters(), strict=True):
        torch.testing.assert_close(p, q)
    agent, same, _ = agent_and_batch(composed, "kinematic", f"algo.kl_cap={2 * full_kl}")
    assert agent.learn(same.clone(), frames=16)["kl_halvings"] == 0
    for p, q in zip(agent.actor.parameters(), twin.actor.parameters(), strict=True):
        torch.testing.assert_close(p, q)


def test_the_adapted_rate_starts_within_its_bounds_and_waits_for_the_actor(composed):
    """A first rate above ``kl_max_lr`` starts at it; batches that train the critic alone
    (``actor_start_frames``) measure no KL and leave the rate as it was."""
    agent, batch, _ = agent_and_batch(composed, "kinematic", "algo.actor_lr=0.5")
    assert agent.learn(batch.clone(), frames=16)["actor_lr"] == 1e-2
    agent, batch, _ = agent_and_batch(composed, "kinematic", "algo.actor_start_frames=32")
    for frames in (16, 32):  # batches starting at frames 0 and 16: the critic alone
        stats = agent.learn(batch.clone(), frames=frames)
        assert "kl" not in stats and stats["actor_lr"] == 0.0
        assert agent.adapted_actor_lr == 1e-3
    assert "kl" in agent.learn(batch.clone(), frames=48)


def test_an_a2c_run_saved_before_the_adaptive_rate_reads_back_without_it():
    """A saved A2C config that lacks ``target_kl`` (saved before e75f9f5) comes back with the
    schedule off, as it trained, and with ``anneal_lr`` (refused beside the schedule) intact;
    one that has the field keeps it."""
    from dataclasses import asdict

    from usv_rl.saved_config import read_saved_config

    old = asdict(A2CConfig())
    del old["target_kl"], old["restart_frames"], old["max_restarts"]
    old["anneal_lr"] = True
    back = read_saved_config({"algo": old})
    assert back.algo.target_kl is None and back.algo.anneal_lr is True
    assert back.algo.restart_frames is None  # saved before the restarts: none, as it trained
    now = read_saved_config({"algo": asdict(A2CConfig())}).algo
    assert now.target_kl == 0.01 and now.restart_frames == 1_500_000


def test_random_warmup_batches_are_not_learned(composed):
    agent, batch, _ = agent_and_batch(composed, "discrete5")
    agent.random_frames = 32
    before = [p.detach().clone() for p in agent.loss.parameters()]
    assert set(agent.learn(batch, frames=32)) == {"lr", "actor_lr", "restarts"}  # 16..31: random
    assert all(torch.equal(b, a) for b, a in zip(before, agent.loss.parameters(), strict=True))
    assert "loss_objective" in agent.learn(batch, frames=48)  # frames 32..47: the policy's


def test_state_dict_round_trip(composed):
    agent, batch, env = agent_and_batch(composed, "kinematic", seed=0)
    agent.learn(batch, frames=16)
    buffer = io.BytesIO()
    torch.save(agent.state_dict(), buffer)  # as checkpoint.py writes it
    buffer.seek(0)
    torch.manual_seed(123)
    other = A2CAgent(agent.cfg, env)
    other.load_state_dict(torch.load(buffer, weights_only=False))
    for p, q in zip(agent.loss.parameters(), other.loss.parameters(), strict=True):
        assert torch.equal(p, q)
    td = TensorDict({"observation": torch.randn(8, OBS_DIM)}, [8])
    with torch.no_grad():
        mine, theirs = agent.greedy_policy(td.clone()), other.greedy_policy(td.clone())
    assert torch.equal(mine["action"], theirs["action"])
    # the optimiser's moments came too: the next step is the same in both
    for a in (agent, other):
        torch.manual_seed(9)
        a.learn(batch.clone(), frames=32)
    for p, q in zip(agent.loss.parameters(), other.loss.parameters(), strict=True):
        torch.testing.assert_close(p, q)


def test_the_adapted_actor_rate_survives_a_checkpoint(composed):
    agent, batch, env = agent_and_batch(composed, "kinematic", "algo.target_kl=1e-9")
    agent.learn(batch, frames=16)  # any KL is above 2e-9: the rate falls to 1e-3 / 1.5
    buffer = io.BytesIO()
    torch.save(agent.state_dict(), buffer)
    buffer.seek(0)
    other = A2CAgent(agent.cfg, env)
    other.load_state_dict(torch.load(buffer, weights_only=False))
    assert other.adapted_actor_lr == pytest.approx(1e-3 / 1.5) == agent.adapted_actor_lr
    assert other.learn(batch.clone(), frames=32)["actor_lr"] == pytest.approx(1e-3 / 1.5)


def test_a_checkpoint_with_one_optimiser_group_still_loads():
    """Checkpoints saved before ``actor_lr`` hold one Adam group over actor then critic."""
    from usv_rl.algos.a2c import make_critic, make_loss

    cfg = small_cfg()
    actor, critic = a2c.make_actor(cfg, OBS_DIM, BOX), make_critic(cfg, OBS_DIM)
    loss = make_loss(cfg, actor, critic)
    old = torch.optim.Adam(loss.parameters(), lr=cfg.lr)  # the one group of before
    batch = a2c.compute_advantage(loss, hand_trajectory())
    a2c.gradient_step(batch, loss, old, cfg)
    saved = {"loss": loss.state_dict(), "optimizer": old.state_dict()}

    class Env:  # what OnPolicyAgent reads of an env
        device = torch.device("cpu")
        observation_spec = {"observation": Bounded(low=-1.0, high=1.0, shape=(3, OBS_DIM))}
        action_spec = BOX

    agent = A2CAgent(cfg, Env())
    agent.load_state_dict(saved)
    moments = [agent.optimizer.state[p]["exp_avg"] for p in agent.loss.parameters()]
    expected = [old.state[p]["exp_avg"] for p in loss.parameters()]
    for mine, theirs in zip(moments, expected, strict=True):
        torch.testing.assert_close(mine, theirs)


def test_greedy_evaluation_runs(composed):
    from usv_rl import make_env
    from usv_rl.evaluation import run_episodes

    cfg = composed("env.max_steps=5", "algo.hidden_sizes=[16,16]", "algo.num_envs=2")
    torch.manual_seed(0)
    env = make_env(cfg, batch_size=2, seed=0)
    agent = make_agent(cfg.algo, env)
    first, second = run_episodes(env, agent.greedy_policy), run_episodes(env, agent.greedy_policy)
    assert (first["steps"] <= 5).all()
    for i in range(2):
        assert (first["trajectories"][i] == second["trajectories"][i]).all()


@pytest.mark.parametrize("policy_scale", ["state", "learned", "fixed"])
def test_policy_scale_is_per_state_learned_or_constant(policy_scale):
    """``state``: the scale varies with the observation and trains; ``learned``: one trained
    number per action dimension, ``init_scale`` at first; ``fixed``: ``init_scale`` always."""
    torch.manual_seed(0)
    cfg = small_cfg(init_scale=0.2, policy_scale=policy_scale)
    actor = a2c.make_actor(cfg, OBS_DIM, BOX)
    td = actor(TensorDict({"observation": torch.randn(3, OBS_DIM)}, [3]))
    scale = td["scale"]
    assert scale.shape == (3, 2)
    if policy_scale == "state":
        assert not torch.allclose(scale[0], scale[1])
    else:
        torch.testing.assert_close(scale, torch.full((3, 2), 0.2))
    scale_params = [p for name, p in actor.named_parameters() if "scale" in name]
    if policy_scale == "fixed":  # a constant: nothing of the actor moves it
        assert scale_params == [] and not scale.requires_grad
        return
    scale.sum().backward()
    if policy_scale == "learned":
        assert len(scale_params) == 1 and scale_params[0].shape == (2,)
        assert scale_params[0].grad.abs().min() > 0
    else:  # the network's last layer makes it
        assert scale_params == [] and scale.requires_grad


@pytest.mark.parametrize("loc_bound", [None, 1.5])
def test_loc_bound_keeps_the_rudder_and_the_samples_off_saturation(loc_bound):
    """A network whose loc is 50: unbounded, every action is the box's edge; with
    ``loc_bound=1.5`` the greedy action is tanh(1.5) and samples still spread around it, from
    the actor and from correlated sampling alike."""
    from usv_rl.algos.correlated_noise import CorrelatedSampling

    torch.manual_seed(0)
    boats = 2000
    box = Bounded(low=-1.0, high=1.0, shape=(boats, 2))
    cfg = small_cfg(policy_scale="fixed", init_scale=0.3, loc_bound=loc_bound)
    actor = a2c.make_actor(cfg, OBS_DIM, box)
    with torch.no_grad():
        last = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)][-1]
        last.weight.zero_()
        last.bias.fill_(50.0)
    obs = TensorDict({"observation": torch.randn(boats, OBS_DIM)}, [boats])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        greedy = actor(obs.clone())["action"]
    sampled = actor(obs.clone())["action"]
    td = obs.clone()
    td["is_init"] = torch.ones(boats, 1, dtype=torch.bool)
    correlated = CorrelatedSampling(actor, 0.9, "action_log_prob")(td)["action"]
    if loc_bound is None:
        torch.testing.assert_close(greedy, torch.ones(boats, 2))
        assert float(sampled.std()) < 1e-6
        return
    torch.testing.assert_close(greedy, torch.full((boats, 2), math.tanh(1.5)))
    for actions in (sampled, correlated):  # tanh(1.5 + 0.3 eps): mean and spread by hand
        eps = torch.randn(200_000, generator=torch.Generator().manual_seed(1))
        hand = torch.tanh(1.5 + 0.3 * eps)
        assert abs(float(actions.mean()) - float(hand.mean())) < 0.005
        assert abs(float(actions.std()) - float(hand.std())) < 0.005


def correlated_rollout(rho: float, steps: int, boats: int = 4000, reset_at: int | None = None):
    """The noise, actions and log-probs of CorrelatedSampling on a fixed observation."""
    from usv_rl.algos.correlated_noise import EPS_KEY, CorrelatedSampling

    torch.manual_seed(0)
    box = Bounded(low=-1.0, high=1.0, shape=(boats, 2))
    actor = a2c.make_actor(small_cfg(init_scale=0.5), OBS_DIM, box)
    policy = CorrelatedSampling(actor, rho, "action_log_prob")
    td = TensorDict({"observation": torch.randn(boats, OBS_DIM)}, [boats])
    eps, records = [], []
    for t in range(steps):
        td["is_init"] = torch.full((boats, 1), t == 0 or t == reset_at)
        td = policy(td)
        eps.append(td[EPS_KEY].clone())
        keys = ("observation", "loc", "scale", "action", "action_log_prob")
        records.append(td.select(*keys).clone())
    return actor, torch.stack(eps), records


@pytest.mark.parametrize("rho", [0.0, 0.9])
def test_correlated_sampling_keeps_the_marginal_and_has_lag_one_correlation_rho(rho):
    _, eps, _ = correlated_rollout(rho, steps=30)
    assert abs(float(eps.mean())) < 0.02
    assert abs(float(eps.var()) - 1.0) < 0.03  # each eps_t is N(0, 1)
    lag1 = float((eps[1:] * eps[:-1]).mean())
    assert abs(lag1 - rho) < 0.02


def test_correlated_sampling_redraws_at_episode_starts_and_scores_by_the_policy():
    actor, eps, records = correlated_rollout(0.99, steps=6, reset_at=3)
    assert float((eps[2] * eps[1]).mean()) > 0.95  # carried
    assert abs(float((eps[3] * eps[2]).mean())) < 0.05  # fresh at is_init
    for rec, e in zip(records, eps, strict=True):
        pre = rec["loc"] + rec["scale"] * e
        lo, hi = -1.0, 1.0
        assert torch.allclose(rec["action"], lo + (hi - lo) * (torch.tanh(pre) + 1) / 2, atol=1e-6)
        # the log-probability is the policy's own TanhNormal density, as the loss recomputes it
        dist = actor.get_dist(rec.select("observation"))
        assert torch.allclose(rec["action_log_prob"], dist.log_prob(rec["action"]), atol=1e-4)


def test_noise_correlation_needs_a_continuous_action(composed):
    from usv_rl import make_env

    cfg = composed("env=discrete5", "algo.noise_correlation=0.9")
    with pytest.raises(UsvConfigError, match="algo.noise_correlation: 0.9"):
        make_agent(cfg.algo, make_env(cfg, batch_size=2))


def test_the_collector_carries_the_correlated_noise_from_step_to_step(composed):
    """Through the real env and collector the noise behind consecutive actions, read back as
    (atanh(action) - loc) / scale, keeps correlation rho (a collector that dropped the carried
    noise would sample afresh: correlation 0)."""
    from usv_rl import make_env

    torch.manual_seed(0)
    cfg = composed("algo.noise_correlation=0.8", "algo.num_envs=256", "algo.frames_per_batch=4096")
    env = make_env(cfg, batch_size=256)
    agent = make_agent(cfg.algo, env)
    collector = agent.make_collector(env, total_frames=4096)
    batch = next(iter(collector))
    collector.shutdown()
    action = batch["action"].clamp(-1 + 1e-6, 1 - 1e-6)  # the box is [-1, 1]: action = tanh
    eps = (torch.atanh(action) - batch["loc"]) / batch["scale"]  # [256, 16, 2]
    assert abs(float(eps.var()) - 1.0) < 0.05
    fresh = batch["is_init"][:, 1:, 0]
    now, before = eps[:, 1:][~fresh], eps[:, :-1][~fresh]
    corr = float((now * before).mean() / (now.square().mean() * before.square().mean()).sqrt())
    assert abs(corr - 0.8) < 0.1  # ~7,700 strongly correlated pairs: a standard error of ~0.03


def test_restart_draws_new_networks_once_no_training_episode_reached_the_goal(
    composed, monkeypatch
):
    """With ``restart_frames``, once that many frames have passed since the networks were drawn
    and no training episode that ended reached the goal, actor and critic become the ones a
    fresh draw from the same RNG state makes, Adam's moments go and the adapted rate starts
    from ``actor_lr`` again; fewer frames, or one episode that reached the goal, leave them."""
    drawn = []
    make_actor = a2c.make_actor

    def recording_make_actor(*args):  # the RNG state each draw starts from
        drawn.append(torch.get_rng_state())
        return make_actor(*args)

    monkeypatch.setattr(a2c, "make_actor", recording_make_actor)
    restart = ("algo.restart_frames=32", "algo.target_kl=0.01")
    agent, batch, _ = agent_and_batch(composed, "kinematic", *restart)
    assert not bool(batch["next", "done"].any())  # 4 steps of 500: no episode ended
    stats = agent.learn(batch.clone(), frames=16)  # 16 frames since the draw: too few
    assert stats["restarts"] == 0.0 and len(agent.optimizer.state) > 0
    assert agent.adapted_actor_lr != 1e-3  # the first batch's KL moved the rate
    old = [p.detach().clone() for p in agent.loss.parameters()]
    stats = agent.learn(batch.clone(), frames=32)
    assert stats["restarts"] == 1.0 and agent.restart["drawn_at_frames"] == 32
    assert len(agent.optimizer.state) == 0 and agent.adapted_actor_lr is None
    torch.set_rng_state(drawn[-1])  # the draw, by hand: a new actor, then a new critic
    actor = make_actor(agent.cfg, agent.obs_dim, agent.action_spec)
    critic = a2c.make_critic(agent.cfg, agent.obs_dim)
    for p, q in zip(agent.actor.parameters(), actor.parameters(), strict=True):
        assert torch.equal(p, q)
    for p, q in zip(agent.critic.parameters(), critic.parameters(), strict=True):
        assert torch.equal(p, q)
    assert all(not torch.equal(p, q) for p, q in zip(old, agent.loss.parameters(), strict=True))
    with torch.no_grad():  # the greedy policy the checks sail is the new actor
        greedy = agent.greedy_policy(batch[:, 0].select("observation").clone())["action"]
        loc = actor(batch[:, 0].select("observation").clone())["loc"]
    torch.testing.assert_close(greedy, torch.tanh(loc))
    stats = agent.learn(batch.clone(), frames=48)  # 16 frames since the draw: too few
    assert stats["actor_lr"] == 1e-3 and stats["restarts"] == 1.0  # the rate from lr again
    assert agent.learn(batch.clone(), frames=64)["restarts"] == 2.0  # 32 since: the second
    assert agent.learn(batch.clone(), frames=128)["restarts"] == 2.0  # max_restarts (2) spent
    # a reached flag on a step that ends no episode does not count; one episode that reached
    # the goal: no restart however long the networks run
    agent, batch, _ = agent_and_batch(composed, "kinematic", *restart)
    batch["next", "reached"][2, 1] = True
    agent.learn(batch.clone(), frames=16)
    assert agent.restart["reached"] is False
    batch["next", "done"][2, 1] = True
    agent.learn(batch.clone(), frames=16)
    batch["next", "done"][:] = False
    assert agent.learn(batch.clone(), frames=1_000)["restarts"] == 0.0
    assert agent.restart == {"restarts": 0, "drawn_at_frames": 0, "reached": True}


def test_restart_bookkeeping_survives_a_checkpoint(composed):
    agent, batch, _ = agent_and_batch(composed, "kinematic", "algo.restart_frames=16")
    agent.learn(batch.clone(), frames=16)
    resumed, _, _ = agent_and_batch(composed, "kinematic", "algo.restart_frames=16", seed=1)
    resumed.load_state_dict(agent.state_dict())
    assert resumed.restart == {"restarts": 1, "drawn_at_frames": 16, "reached": False}
    saved = agent.state_dict()
    del saved["restart"]  # a checkpoint from before restart_frames: never restarted
    fresh, _, _ = agent_and_batch(composed, "kinematic", "algo.restart_frames=16", seed=1)
    fresh.load_state_dict(saved)
    assert fresh.restart == {"restarts": 0, "drawn_at_frames": 0, "reached": False}


def test_actor_start_frames_and_annealing_count_from_the_restart(composed):
    """After a restart at 32 frames the batch that ends at 48 is the new networks' first: with
    ``actor_start_frames=16`` it trains the critic alone, and an annealed rate starts from lr."""
    start = ("algo.restart_frames=32", "algo.actor_start_frames=16")
    agent, batch, _ = agent_and_batch(composed, "kinematic", *start)
    agent.learn(batch.clone(), frames=16)
    assert agent.learn(batch.clone(), frames=32)["restarts"] == 1.0  # its actor trained
    assert agent.learn(batch.clone(), frames=48)["actor_lr"] == 0.0  # frames 32..47 of the run
    assert agent.learn(batch.clone(), frames=64)["actor_lr"] > 0.0
    anneal = ("algo.restart_frames=32", "algo.target_kl=null", "algo.anneal_lr=true")
    agent, batch, _ = agent_and_batch(composed, "kinematic", *anneal, "algo.lr_annealing_frames=64")
    agent.learn(batch.clone(), frames=16)
    agent.learn(batch.clone(), frames=32)
    assert agent.learn(batch.clone(), frames=48)["lr"] == pytest.approx(1e-3 * (1 - 16 / 64))


def test_training_prints_counts_and_extends_each_restart(tmp_path, capsys):
    """Through the shared loop: episodes of 50 steps on the paper map never reach its goal,
    so a restart every 256 frames up to ``max_restarts``, each printed and counted, each giving
    the new networks the whole 512-frame budget: the run ends at 512 + 512 = 1,024 frames."""
    from usv_rl import compose, training
    from usv_rl.evaluation import train_set_name

    quick = ["budget=smoke", "budget.eval_episodes=1", "budget.eval_maps=0", "env.max_steps=50"]
    cfg = compose(
        ["algo=a2c_smoke", "logger=none", *quick, "budget.total_frames=512"]
        + ["algo.restart_frames=256", "algo.max_restarts=2", "budget.eval_every=1"]
    )
    result = training.train(cfg, tmp_path / "run")
    assert result.counters["restarts"] == 2 and result.counters["frames"] == 1024
    assert result.counters["restarted_at_frames"] == 512
    # every check fails alike, so the earliest ranks first; the networks of before are dropped
    assert result.eval[train_set_name(cfg)]["policy_at_frames"] == 512
    out = capsys.readouterr()
    lines = [line for line in (out.out + out.err).splitlines() if line.startswith("restart at")]
    assert [line.split()[2] for line in lines] == ["256", "512"]
    assert "no training episode reached the goal in the last 256 frames" in lines[0]
    assert lines[0].endswith("new networks, for up to 512 more frames")


def test_a_resumed_run_ends_a_whole_budget_after_its_restart(tmp_path):
    """The frame target after a restart survives the checkpoint: resumed with a larger budget,
    the run ends that budget after its restart, with no restart more (max_restarts spent)."""
    from usv_rl import compose, training

    quick = ["budget=smoke", "budget.eval_episodes=1", "budget.eval_maps=0", "env.max_steps=50"]
    common = ["algo=a2c_smoke", "logger=none", *quick]
    common += ["algo.restart_frames=256", "algo.max_restarts=1"]
    first = training.train(compose([*common, "budget.total_frames=512"]), tmp_path / "run")
    assert first.counters["frames"] == 768 and first.counters["restarted_at_frames"] == 256
    checkpoint = tmp_path / "run" / "checkpoint.pt"
    resumed = compose([*common, "budget.total_frames=1024", f"resume={checkpoint}"])
    again = training.train(resumed, tmp_path / "run")
    assert again.counters["frames"] == 256 + 1024 and again.counters["restarts"] == 1

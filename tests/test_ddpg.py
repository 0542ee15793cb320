"""DDPG builders against hand computations: eq. (1), (4), the n-step target, PER, OU statistics."""

from __future__ import annotations

import copy
import dataclasses

import pytest
import torch
from conftest import ACT_DIM, OBS_DIM, SMALL_OFF_POLICY
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import Compose, EnvBase, InitTracker, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from usv_rl.algos import ddpg, replay
from usv_rl.algos.common import make_collector
from usv_rl.algos.ddpg import DDPGConfig
from usv_rl.errors import UsvConfigError

ACTION_SPEC = Bounded(low=-1.0, high=1.0, shape=(ACT_DIM,))


def small_cfg(**overrides) -> DDPGConfig:
    """A tiny config: small nets, 2 boats, short batches."""
    return DDPGConfig(**{**SMALL_OFF_POLICY, "slice_len": 4, **overrides})


def build(cfg: DDPGConfig):
    """Actor, critic, loss, target updater and optimizers of ``cfg``."""
    actor = ddpg.make_actor(cfg, OBS_DIM, ACTION_SPEC)
    critic = ddpg.make_critic(cfg, OBS_DIM, ACT_DIM)
    loss = ddpg.make_loss(cfg, actor, critic)
    return actor, critic, loss, ddpg.make_target_updater(loss, cfg), ddpg.make_optimizers(cfg, loss)


def weights(params) -> list[torch.Tensor]:
    """The weight and bias tensors of a loss's parameter TensorDict (not TanhModule's bounds)."""
    return [p for key, p in sorted(params.items(True, True)) if key[-1] in ("weight", "bias")]


def perturb_targets(loss) -> None:
    """Make the target networks differ from the online ones."""
    with torch.no_grad():
        for params in (loss.target_actor_network_params, loss.target_value_network_params):
            for p in weights(params):
                p.add_(0.1 * torch.randn_like(p))


def target_q(loss, actor, critic, next_obs: torch.Tensor) -> torch.Tensor:
    """Q'(s', mu'(s')) [B], the loss's target parameters loaded into copies of the nets."""
    actor_t, critic_t = copy.deepcopy(actor), copy.deepcopy(critic)
    loss.target_actor_network_params.to_module(actor_t)
    loss.target_value_network_params.to_module(critic_t)
    with torch.no_grad():
        td = actor_t(TensorDict({"observation": next_obs}, [next_obs.shape[0]]))
        return critic_t(td)["state_action_value"].squeeze(-1)


def online_q(actor, critic, loss, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """Q(s, a) [B] with the loss's online critic parameters."""
    critic_o = copy.deepcopy(critic)
    loss.value_network_params.to_module(critic_o)
    with torch.no_grad():
        td = TensorDict({"observation": obs, "action": action}, [obs.shape[0]])
        return critic_o(td)["state_action_value"].squeeze(-1)


# --------------------------------------------------------------------------- config and nets
def test_defaults_are_the_papers():
    cfg = DDPGConfig()
    assert cfg.hidden_sizes == [256, 256]
    assert (cfg.actor_lr, cfg.critic_lr, cfg.gamma, cfg.tau) == (1e-3, 1e-3, 0.99, 0.005)
    assert cfg.n_steps == 8


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("replay", "bogus", "algo.replay: 'bogus' is not one of uniform, prioritized"),
        ("gamma", 1.5, r"algo.gamma: 1.5 must be in \(0, 1\]"),
        ("frames_per_batch", 1001, "algo.frames_per_batch: 1001 is not a multiple of"),
        ("ou_sigma_min", 0.5, "algo.ou_sigma_min"),
        ("n_steps", 0, "algo.n_steps: 0 must be >= 1"),
        ("actor_lr", float("inf"), "algo.actor_lr: inf must be > 0"),
        ("hidden_sizes", [], r"algo.hidden_sizes: \[\] needs at least one"),
        ("actor_smoothness_weight", -1.0, "algo.actor_smoothness_weight: -1.0 must be >= 0"),
        ("actor_smoothness_sigma", 0.0, "algo.actor_smoothness_sigma: 0.0 must be > 0"),
    ],
)
def test_construction_checks_name_the_field(field, value, match):
    with pytest.raises(UsvConfigError, match=f"^{match}"):
        dataclasses.replace(DDPGConfig(), **{field: value})


def test_network_shapes_and_action_bounds():
    cfg = DDPGConfig()
    actor = ddpg.make_actor(cfg, OBS_DIM, Bounded(low=-1.0, high=1.0, shape=(4, ACT_DIM)))
    critic = ddpg.make_critic(cfg, OBS_DIM, ACT_DIM)
    actor_shapes = [tuple(p.shape) for n, p in actor.named_parameters() if n.endswith("weight")]
    critic_shapes = [tuple(p.shape) for n, p in critic.named_parameters() if n.endswith("weight")]
    assert actor_shapes == [(256, 20), (256, 256), (2, 256)]
    assert critic_shapes == [(256, 22), (256, 256), (1, 256)]  # 20 + 2 inputs
    td = actor(TensorDict({"observation": 100 * torch.randn(64, OBS_DIM)}, [64]))
    assert td["action"].shape == (64, 2) and td["action"].abs().max() <= 1.0
    assert critic(td)["state_action_value"].shape == (64, 1)


# --------------------------------------------------------------------------- eq. (4) and eq. (1)
def test_soft_update_is_eq4():
    cfg = small_cfg(hidden_sizes=[3], tau=0.25)
    _, _, loss, updater, _ = build(cfg)
    perturb_targets(loss)
    sources = (loss.actor_network_params, loss.value_network_params)
    targets = (loss.target_actor_network_params, loss.target_value_network_params)
    online = [p.detach().clone() for params in sources for p in weights(params)]
    before = [p.detach().clone() for params in targets for p in weights(params)]
    updater.step()
    after = [p.detach().clone() for params in targets for p in weights(params)]
    assert len(after) == 8  # 2 nets x (2 weights + 2 biases)
    for theta, old, new in zip(online, before, after, strict=True):
        torch.testing.assert_close(new, 0.25 * theta + 0.75 * old)


def test_the_fused_soft_update_is_torchrls_also_after_a_checkpoint_load():
    """Every tensor torchrl's own ``SoftUpdate.step`` moves, moved alike, before and after the
    loss loads a state dict (a resume), and with both sources changed by hand."""
    from torchrl.objectives import SoftUpdate

    torch.manual_seed(4)
    cfg = small_cfg(hidden_sizes=[3], tau=0.25)
    _, _, loss, fused, _ = build(cfg)
    reference_loss = copy.deepcopy(loss)
    reference = SoftUpdate(reference_loss, tau=cfg.tau)  # may sync targets: before perturbing
    perturb_targets(loss)
    reference_loss.load_state_dict(loss.state_dict())

    def targets(of):
        return [p.detach().clone() for p in of.target_actor_network_params.values(True, True)] + [
            p.detach().clone() for p in of.target_value_network_params.values(True, True)
        ]

    for _ in range(2):
        fused.step()
        reference.step()
        for a, b in zip(targets(loss), targets(reference_loss), strict=True):
            torch.testing.assert_close(a, b)
        state = copy.deepcopy(loss.state_dict())
        online = [k for k in state if k.startswith(("actor_network", "value_network"))]
        assert any(k.endswith("weight") for k in online)
        for key in online:
            if key.endswith("weight"):
                state[key] = state[key] + 1.0  # the online nets move (a load, a resume)
        loss.load_state_dict(state)
        reference_loss.load_state_dict(state)


def test_critic_target_is_eq1():
    torch.manual_seed(0)
    cfg = small_cfg(gamma=0.9)
    actor, critic, loss, _, _ = build(cfg)
    perturb_targets(loss)
    b = 6
    obs, next_obs = torch.randn(b, OBS_DIM), torch.randn(b, OBS_DIM)
    action = torch.rand(b, ACT_DIM) * 2 - 1
    reward = torch.randn(b, 1)
    terminated = torch.tensor([[False], [True], [False], [False], [True], [False]])
    batch = TensorDict(
        {
            "observation": obs,
            "action": action,
            ("next", "observation"): next_obs,
            ("next", "reward"): reward,
            ("next", "terminated"): terminated,
            ("next", "done"): terminated.clone(),
        },
        [b],
    )
    q_next = target_q(loss, actor, critic, next_obs)
    y = reward.squeeze(-1) + 0.9 * (~terminated).squeeze(-1) * q_next
    q = online_q(actor, critic, loss, obs, action)
    loss_value, meta = loss.loss_value(batch)
    torch.testing.assert_close(meta["target_value"], y)
    torch.testing.assert_close(loss_value, ((q - y) ** 2).mean())
    torch.testing.assert_close(meta["td_error"], (q - y) ** 2)


# --------------------------------------------------------------------------- n-step target
N_ENVS, GAMMA, N_STEPS = 2, 0.9, 3
TERMINATES = {0: 4}  # env 0 reaches the goal at t = 4 (terminated)
TRUNCATES = {1: 6}  # env 1 times out at t = 6 (truncated: bootstrap from its last observation)


def hand_chunk(t0: int, length: int) -> TensorDict:
    """[2 envs, length] frames from time t0: obs = 1000 env + t, reward = 1000 env + t + 1."""
    env = torch.arange(N_ENVS)[:, None]
    t = torch.arange(t0, t0 + length)[None, :]
    code = (1000 * env + t).float()
    terminated = torch.zeros(N_ENVS, length, 1, dtype=torch.bool)
    truncated = torch.zeros_like(terminated)
    for e, at in TERMINATES.items():
        if t0 <= at < t0 + length:
            terminated[e, at - t0] = True
    for e, at in TRUNCATES.items():
        if t0 <= at < t0 + length:
            truncated[e, at - t0] = True
    return TensorDict(
        {
            "observation": code[..., None].expand(-1, -1, OBS_DIM).clone(),
            "action": torch.zeros(N_ENVS, length, ACT_DIM),
            "diagnostic": torch.zeros(N_ENVS, length),  # dropped by extend_buffer
            ("next", "observation"): (code + 0.5)[..., None].expand(-1, -1, OBS_DIM).clone(),
            ("next", "reward"): (code + 1)[..., None],
            ("next", "terminated"): terminated,
            ("next", "truncated"): truncated,
            ("next", "done"): terminated | truncated,
        },
        [N_ENVS, length],
    )


def hand_nstep(env: int, t: int, horizon: int) -> tuple[float, float, int, bool]:
    """(reward sum, bootstrap obs code, m, bootstrap terminated) for frame t, by the book."""
    ends = sorted(at for e, at in {**TERMINATES, **TRUNCATES}.items() if e == env)
    end = next((at for at in ends if at >= t), horizon)
    m = min(N_STEPS, end - t + 1)
    rewards = [1000 * env + k + 1 for k in range(t, t + m)]
    total = sum(GAMMA**k * r for k, r in enumerate(rewards))
    boot = t + m - 1
    return total, 1000 * env + boot + 0.5, m, TERMINATES.get(env) == boot


def test_nstep_buffer_by_hand():
    cfg = small_cfg(gamma=GAMMA, n_steps=N_STEPS)
    buffer = replay.make_replay_buffer(cfg)
    replay.extend_buffer(buffer, hand_chunk(0, 5))  # 5 - 3 frames written, 3 held back
    replay.extend_buffer(buffer, hand_chunk(5, 7))  # windows now span the two batches
    stored = buffer[:]  # [envs, time]
    assert stored.shape == (N_ENVS, 9) and "diagnostic" not in stored.keys()  # noqa: SIM118
    for env in range(N_ENVS):
        for t in range(9):
            frame = stored[env, t]
            total, boot_obs, m, boot_term = hand_nstep(env, t, horizon=12)
            assert frame["observation"][0].item() == 1000 * env + t
            assert frame["next", "reward"].item() == pytest.approx(total, rel=1e-6)
            assert frame["next", "observation"][0].item() == boot_obs
            assert frame["steps_to_next_obs"].item() == m
            assert frame["next", "terminated"].item() == boot_term
    # boat 0's rewards (< 1000) never reach boat 1's sums, and the reverse
    assert (stored[1]["next", "reward"] > 1000).all()
    assert (stored[0]["next", "reward"] < 100).all()


def test_nstep_loss_target_by_hand():
    torch.manual_seed(1)
    cfg = small_cfg(gamma=GAMMA, n_steps=N_STEPS)
    actor, critic, loss, _, _ = build(cfg)
    perturb_targets(loss)
    buffer = replay.make_replay_buffer(cfg)
    replay.extend_buffer(buffer, hand_chunk(0, 5))
    replay.extend_buffer(buffer, hand_chunk(5, 7))
    batch = buffer[:].reshape(-1)
    env = torch.arange(N_ENVS).repeat_interleave(9)
    t = torch.arange(9).repeat(N_ENVS)
    expected = []
    boot_obs = []
    for e, tt in zip(env.tolist(), t.tolist(), strict=True):
        total, obs_code, m, term = hand_nstep(e, tt, horizon=12)
        expected.append((total, GAMMA**m * (0.0 if term else 1.0)))
        boot_obs.append(obs_code)
    rewards = torch.tensor([r for r, _ in expected])
    discount = torch.tensor([d for _, d in expected])
    q_next = target_q(loss, actor, critic, torch.tensor(boot_obs)[:, None].expand(-1, OBS_DIM))
    _, meta = loss.loss_value(batch)
    torch.testing.assert_close(meta["target_value"], rewards + discount * q_next)


def test_uniform_one_step_buffer_is_plain():
    cfg = small_cfg(n_steps=1)
    buffer = replay.make_replay_buffer(cfg)
    data = hand_chunk(0, 5)
    replay.extend_buffer(buffer, data)
    stored = buffer[:]
    assert buffer.transform is None or len(buffer.transform) == 0
    assert "steps_to_next_obs" not in stored.keys()  # noqa: SIM118
    torch.testing.assert_close(stored["next", "reward"], data["next", "reward"])


# --------------------------------------------------------------------------- CAPS smoothness
def hand_actor(loss, obs: torch.Tensor) -> torch.Tensor:
    """mu(obs) written out for a one-hidden-layer actor: tanh(W2 relu(W1 x + b1) + b2)."""
    (b1, w1), (b2, w2) = zip(*[iter(weights(loss.actor_network_params))] * 2, strict=True)
    return torch.tanh(torch.relu(obs @ w1.T + b1) @ w2.T + b2)  # the box is [-1, 1]


def test_actor_smoothness_by_hand():
    torch.manual_seed(3)
    cfg = small_cfg(hidden_sizes=[5])
    _, _, loss, _, _ = build(cfg)
    obs = torch.rand(7, OBS_DIM) * 2 - 1
    batch = TensorDict({"observation": obs}, [7])
    torch.manual_seed(11)
    value = ddpg.actor_smoothness(loss, batch, sigma=0.3)
    torch.manual_seed(11)
    near = obs + 0.3 * torch.randn_like(obs)  # the same draw
    expected = (hand_actor(loss, obs) - hand_actor(loss, near)).pow(2).sum(-1).sqrt().mean()
    torch.testing.assert_close(value, expected)
    # the gradient reaches the loss's actor parameters, and only them
    value.backward()
    w1 = weights(loss.actor_network_params)[1]
    assert w1.grad is not None and w1.grad.abs().sum() > 0
    assert all(p.grad is None for p in weights(loss.value_network_params))


def smoothness_after(weight: float, steps: int = 60) -> tuple[float, dict[str, float]]:
    """The smoothness term on a fixed batch after ``steps`` DDPG updates with ``weight``."""
    torch.manual_seed(4)
    cfg = small_cfg(actor_smoothness_weight=weight, actor_smoothness_sigma=0.2)
    _, _, loss, updater, optimizers = build(cfg)
    buffer = replay.make_replay_buffer(cfg)
    data = hand_chunk(0, 10)
    data["observation"] = torch.rand(N_ENVS, 10, OBS_DIM) * 2 - 1
    data["next", "observation"] = torch.rand(N_ENVS, 10, OBS_DIM) * 2 - 1
    data["next", "reward"] = torch.randn(N_ENVS, 10, 1)
    replay.extend_buffer(buffer, data)
    sample = buffer.sample()
    for _ in range(steps):
        stats = ddpg.ddpg_update(sample, loss, optimizers, updater, buffer, cfg)
    torch.manual_seed(5)
    with torch.no_grad():
        return float(ddpg.actor_smoothness(loss, sample, sigma=0.2)), stats


def test_actor_smoothness_weight_smooths_the_actor_and_is_logged():
    off, stats_off = smoothness_after(0.0)
    on, stats_on = smoothness_after(20.0)
    assert "actor_smoothness" not in stats_off and stats_on["actor_smoothness"] > 0
    assert on < 0.5 * off, (on, off)


def test_the_logged_actor_loss_is_minus_q_alone():
    _, first_off = smoothness_after(0.0, steps=1)  # the same nets and critic step either way
    _, first_on = smoothness_after(20.0, steps=1)
    assert first_on["loss_actor"] == pytest.approx(first_off["loss_actor"], rel=1e-6)
    assert first_on["loss_value"] == pytest.approx(first_off["loss_value"], rel=1e-6)


# --------------------------------------------------------------------------- priorities
def test_update_sets_priority_to_abs_td_pow_alpha():
    torch.manual_seed(2)
    cfg = small_cfg(replay="prioritized", alpha=0.6, gamma=GAMMA)
    actor, critic, loss, updater, optimizers = build(cfg)
    perturb_targets(loss)
    buffer = replay.make_replay_buffer(cfg)
    data = hand_chunk(0, 10)
    data["observation"] = torch.randn(N_ENVS, 10, OBS_DIM)
    data["next", "observation"] = torch.randn(N_ENVS, 10, OBS_DIM)
    replay.extend_buffer(buffer, data)
    sample = buffer.sample()
    index = sample["index"]  # [B, 2] = (time row, boat)
    # |delta| by hand with the networks as they are before the update
    y = sample["next", "reward"].squeeze(-1) + GAMMA * (
        ~sample["next", "terminated"].squeeze(-1)
    ) * target_q(loss, actor, critic, sample["next", "observation"])
    delta = (online_q(actor, critic, loss, sample["observation"], sample["action"]) - y).abs()
    ddpg.ddpg_update(sample, loss, optimizers, updater, buffer, cfg)
    flat = (index[:, 0] * N_ENVS + index[:, 1]).tolist()
    stored = torch.tensor([buffer.sampler._sum_tree[i] for i in flat])
    torch.testing.assert_close(stored, (delta + 1e-8) ** 0.6, rtol=1e-4, atol=1e-6)
    untouched = sorted(set(range(20)) - set(flat))
    assert all(buffer.sampler._sum_tree[i] == pytest.approx(1.0) for i in untouched)


def test_update_priorities_with_given_td_error():
    cfg = small_cfg(replay="prioritized", alpha=0.5)
    buffer = replay.make_replay_buffer(cfg)
    replay.extend_buffer(buffer, hand_chunk(0, 10))
    sample = buffer.sample()
    index = sample["index"]
    flat = index[:, 0] * N_ENVS + index[:, 1]
    td = flat.float() + 1.0  # |delta| as a function of the transition, so duplicates agree
    replay.update_priorities(buffer, sample, td)
    for (row, boat), value in zip(index.tolist(), td.tolist(), strict=True):
        stored = buffer.sampler._sum_tree[row * N_ENVS + boat]
        assert stored == pytest.approx((value + 1e-8) ** 0.5, rel=1e-5)
    assert replay.set_beta(buffer, cfg, cfg.beta_annealing_frames // 2) == pytest.approx(0.7)
    assert buffer.sampler.beta == pytest.approx(0.7)


def test_prioritized_sequences_stay_in_one_boat_and_episode():
    torch.manual_seed(3)
    cfg = small_cfg(replay="prioritized_sequences", slice_len=4, batch_size=8, n_steps=1)
    buffer = replay.make_replay_buffer(cfg)
    replay.extend_buffer(buffer, hand_chunk(0, 12))
    done = buffer[:]["next", "done"].squeeze(-1)  # [boats, time]
    for _ in range(30):
        sample = buffer.sample()
        assert "priority_weight" in sample.keys()  # noqa: SIM118
        index = sample["index"].reshape(2, 4, 2)  # 2 slices of 4 (time row, boat)
        for rows in index:
            assert (rows[:, 1] == rows[0, 1]).all()  # one boat
            assert (rows[1:, 0] - rows[:-1, 0] == 1).all()  # consecutive steps
            assert not done[rows[0, 1], rows[:-1, 0]].any()  # no episode end inside
        obs = sample["observation"][:, 0].reshape(2, 4)
        assert ((obs[:, 1:] - obs[:, :-1]) == 1).all()


# --------------------------------------------------------------------------- OU exploration
def zero_policy(cfg: DDPGConfig):
    """The exploration policy of cfg around an actor that always outputs 0."""
    zero = TensorDictModule(
        lambda obs: torch.zeros(*obs.shape[:-1], ACT_DIM),
        in_keys=["observation"],
        out_keys=["action"],
    )
    return ddpg.make_exploration_policy(zero, cfg, ACTION_SPEC)


def run_ou(policy, td: TensorDict, steps: int) -> list[torch.Tensor]:
    """Noise states x_1..x_steps of the OU module, carrying its state as the collector does."""
    states = []
    with set_exploration_type(ExplorationType.RANDOM):
        for _ in range(steps):
            td = policy(td.exclude("action"))
            states.append(td["_ou_prev_noise"].clone())
            td["is_init"] = torch.zeros_like(td["is_init"])
    return states


def test_ou_mean_reversion_and_stationary_variance():
    torch.manual_seed(4)
    theta, sigma, dt = 0.5, 0.3, 0.5
    cfg = small_cfg(ou_theta=theta, ou_sigma=sigma, ou_dt=dt, ou_sigma_min=0.3)
    policy = zero_policy(cfg)
    b = 20_000
    td = TensorDict(
        {
            "observation": torch.zeros(b, OBS_DIM),
            "is_init": torch.zeros(b, 1, dtype=torch.bool),
            "_ou_prev_noise": torch.ones(b, ACT_DIM),  # displaced start x_0 = 1
            "_ou_steps": torch.zeros(b, dtype=torch.long),
        },
        [b],
    )
    states = run_ou(policy, td, 60)
    # x_{k+1} = x_k + theta (0 - x_k) dt + sigma sqrt(dt) W = a x_k + s W
    a, s2 = 1 - theta * dt, sigma**2 * dt
    x3 = states[2]
    assert x3.mean().item() == pytest.approx(a**3, abs=0.01)
    assert x3.var().item() == pytest.approx(s2 * (1 - a**6) / (1 - a**2), rel=0.04)
    x_inf = states[-1]
    # = sigma^2 / (theta (2 - theta dt)), which tends to sigma^2 / (2 theta) as dt -> 0
    stationary = s2 / (1 - a**2)
    assert stationary == pytest.approx(sigma**2 / (theta * (2 - theta * dt)))
    assert abs(x_inf.mean().item()) < 0.01
    assert x_inf.var().item() == pytest.approx(stationary, rel=0.04)
    assert abs(x_inf.var().item() - sigma**2 / (2 * theta)) > 0.08 * stationary  # discrete != limit


def test_ou_resets_at_is_init_and_anneals_sigma():
    torch.manual_seed(5)
    cfg = small_cfg(ou_sigma=0.2, ou_sigma_min=0.05, ou_annealing_frames=1000, ou_dt=1.0)
    policy = zero_policy(cfg)
    b = 4
    td = TensorDict(
        {
            "observation": torch.zeros(b, OBS_DIM),
            "is_init": torch.tensor([[True], [False], [True], [False]]),
            "_ou_prev_noise": torch.full((b, ACT_DIM), 0.5),
            "_ou_steps": torch.full((b,), 7, dtype=torch.long),
        },
        [b],
    )
    torch.manual_seed(6)
    w = torch.randn(b, ACT_DIM)
    torch.manual_seed(6)
    with set_exploration_type(ExplorationType.RANDOM):
        out = policy(td.clone())
    prev = torch.tensor([0.0, 0.5, 0.0, 0.5])[:, None]  # is_init rows restart from 0
    noise = prev + 0.15 * (0 - prev) + 0.2 * w
    torch.testing.assert_close(out["_ou_prev_noise"], noise)
    torch.testing.assert_close(out["action"], noise.clamp(-1, 1))
    # sigma annealed over training frames: eps from 1 to 0.05 / 0.2 in 1000 frames
    assert ddpg.set_exploration_frames(policy, 500) == pytest.approx(0.2 * (1 - 0.75 * 0.5))
    assert ddpg.set_exploration_frames(policy, 10_000) == pytest.approx(0.05)
    reference = zero_policy(cfg)
    ddpg.ou_module(reference).step(300)  # torchrl's per-frame loop
    ddpg.set_exploration_frames(policy, 300)
    torch.testing.assert_close(ddpg.ou_module(policy).eps, ddpg.ou_module(reference).eps)
    torch.manual_seed(6)
    with set_exploration_type(ExplorationType.RANDOM):
        out = policy(td.clone())
    eps = 1 - 0.75 * 0.3
    torch.testing.assert_close(out["action"], (eps * noise).clamp(-1, 1))
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        greedy = policy(td.clone())
    assert (greedy["action"] == 0).all()


# --------------------------------------------------------------------------- wiring
class ToyEnv(EnvBase):
    """Batch-locked [N] env with the USV key layout; episodes end (terminated) after 5 steps."""

    batch_locked = True

    def __init__(self, n: int) -> None:
        super().__init__(device="cpu", batch_size=torch.Size([n]))
        self.observation_spec = Composite(observation=Unbounded(shape=(n, OBS_DIM)), shape=(n,))
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(n, ACT_DIM))
        self.reward_spec = Unbounded(shape=(n, 1))
        flag = dict(n=1, shape=(n, 1), dtype=torch.bool)
        self.full_done_spec = Composite(
            done=Binary(**flag), terminated=Binary(**flag), truncated=Binary(**flag), shape=(n,)
        )
        self._t = torch.zeros(n)

    def _obs(self) -> torch.Tensor:
        return self._t[:, None].expand(-1, OBS_DIM) / 5

    def _reset(self, tensordict=None, **kwargs):
        if tensordict is not None and "_reset" in tensordict.keys():  # noqa: SIM118
            self._t[tensordict["_reset"].view(-1)] = 0
        else:
            self._t.zero_()
        flag = torch.zeros(self.batch_size[0], 1, dtype=torch.bool)
        return TensorDict(
            {"observation": self._obs(), "done": flag, "terminated": flag, "truncated": flag},
            self.batch_size,
        )

    def _step(self, tensordict):
        self._t += 1
        end = (self._t >= 5)[:, None]
        reward = tensordict["action"][:, :1] - self._t[:, None] / 10
        return TensorDict(
            {
                "observation": self._obs(),
                "reward": reward,
                "done": end.clone(),
                "terminated": end,
                "truncated": torch.zeros_like(end),
            },
            self.batch_size,
        )

    def _set_seed(self, seed):
        return seed


@pytest.mark.parametrize("sampling", ["uniform", "prioritized", "prioritized_sequences"])
def test_collect_store_update_loop(sampling):
    torch.manual_seed(7)
    cfg = small_cfg(replay=sampling, n_steps=3, utd_ratio=0.125)
    env = TransformedEnv(ToyEnv(cfg.num_envs), Compose(InitTracker(), StepCounter(4)))
    actor, _, loss, updater, optimizers = build(cfg)
    policy = ddpg.make_exploration_policy(actor, cfg, env.action_spec)
    collector = make_collector(cfg, env, policy, total_frames=4 * cfg.frames_per_batch)
    buffer = replay.make_replay_buffer(cfg)
    frames, stats = 0, []
    for data in collector:
        assert data.shape == (cfg.num_envs, cfg.frames_per_batch // cfg.num_envs)
        frames += data.numel()
        ddpg.set_exploration_frames(policy, frames)
        replay.set_beta(buffer, cfg, frames)
        replay.extend_buffer(buffer, data)
        if frames > cfg.init_random_frames:
            for _ in range(replay.updates_per_batch(cfg)):
                stats.append(
                    ddpg.ddpg_update(buffer.sample(), loss, optimizers, updater, buffer, cfg)
                )
    collector.shutdown()
    assert len(buffer) == 4 * cfg.frames_per_batch - cfg.num_envs * cfg.n_steps
    assert len(stats) == 3 * replay.updates_per_batch(cfg)
    assert all(torch.isfinite(torch.tensor(list(s.values()))).all() for s in stats)
    assert set(stats[0]) == {"loss_value", "loss_actor", "q_pred", "q_target", "td_abs"}

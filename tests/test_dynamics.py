"""Tests for usv_rl.dynamics against hand computations and an independent numpy/scipy oracle."""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest
import torch
from scipy.integrate import solve_ivp

from usv_rl.dynamics import (
    Fossen3DOFParams,
    KinematicParams,
    flow_velocities,
    fossen_rhs,
    fossen_step,
    fossen_step_to_refs,
    heading_surge_controller,
    kinematic_step,
    wrap_angle,
)
from usv_rl.errors import UsvConfigError
from usv_rl.fossen_compiled import fossen_step_to_refs_compiled

F64 = torch.float64
# Every integrator the config exposes (env.fossen.integrator): the same sub-steps, two codes.
INTEGRATORS = {"torch": fossen_step_to_refs, "compiled": fossen_step_to_refs_compiled}

# ----------------------------------------------------------------------------- oracle (numpy)
# Written from the paper's matrices (eqs. 9-15, Table 3, section 3), not from usv_rl.dynamics.


def oracle_rhs(t: float, state: np.ndarray, tau: np.ndarray, p: Fossen3DOFParams) -> np.ndarray:
    """d/dt of state = (x, y, psi, u, v, r) with eta_dot = R nu + V_c, M nu_dot = sum of forces."""
    x, y, psi, u, v, r = state
    nu = np.array([u, v, r])
    rot = np.array(
        [[math.cos(psi), -math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0], [0, 0, 1.0]]
    )
    mass = np.array([[p.m11, 0, 0], [0, p.m22, p.m23], [0, p.m32, p.m33]])
    damping = np.array([[p.d11, 0, 0], [0, p.d22, p.d23], [0, p.d32, p.d33]])
    c13 = -(p.m22 * v + p.m23 * r)
    c23 = p.m11 * u
    coriolis = np.array([[0, 0, c13], [0, 0, c23], [-c13, -c23, 0]])
    on = p.disturbances
    current = np.zeros(3)
    if on and p.current:
        a = math.radians(p.current_toward_deg)
        current[:2] = p.current_speed_mps * np.array([math.cos(a), math.sin(a)])
    eta_dot = rot @ nu + current
    force = np.array(tau, dtype=float) - coriolis @ nu - damping @ nu
    if on and p.wave:
        phase = 0.001 * t + np.array([0.3, 0.1, 0.2]) * math.pi
        force += p.wave_gain * np.array(
            [math.sin(phase[0]), math.cos(phase[1]), math.sin(phase[2])]
        )
    if on and p.wind:
        a = math.radians(p.wind_from_deg) + math.pi
        apparent = p.wind_speed_mps * np.array([math.cos(a), math.sin(a)]) - eta_dot[:2]
        body = rot[:2, :2].T @ apparent
        speed = np.linalg.norm(apparent)
        force += speed * np.array(
            [p.wind_drag_x * body[0], p.wind_drag_y * body[1], p.wind_drag_n * body[1]]
        )
    return np.concatenate([eta_dot, np.linalg.solve(mass, force)])


def oracle_controller(state: np.ndarray, psi_ref: float, u_ref: float, p: Fossen3DOFParams):
    """Surge feed-forward + P; heading PD with exact model cancellation of the yaw terms."""
    _, _, psi, u, v, r = state
    tau_u = p.d11 * u_ref + p.m11 * p.kp_surge * (u_ref - u)
    err = (psi_ref - psi + math.pi) % (2 * math.pi) - math.pi
    r_dot_want = p.kp_heading * err - p.kd_heading * r
    # Solve M nu_dot = tau - C nu - D nu for tau_r given r_dot = r_dot_want and tau_v = 0.
    nu = np.array([u, v, r])
    mass = np.array([[p.m11, 0, 0], [0, p.m22, p.m23], [0, p.m32, p.m33]])
    damping = np.array([[p.d11, 0, 0], [0, p.d22, p.d23], [0, p.d32, p.d33]])
    c13, c23 = -(p.m22 * v + p.m23 * r), p.m11 * u
    coriolis = np.array([[0, 0, c13], [0, 0, c23], [-c13, -c23, 0]])
    g = -(coriolis @ nu + damping @ nu)
    minv = np.linalg.inv(mass)
    # r_dot = minv[2,1] * g_v + minv[2,2] * (tau_r + g_r)
    tau_r = (r_dot_want - minv[2, 1] * g[1]) / minv[2, 2] - g[2]
    return np.array(
        [np.clip(tau_u, -p.tau_u_max, p.tau_u_max), 0.0, np.clip(tau_r, -p.tau_r_max, p.tau_r_max)]
    )


def solve(state0, t0, t1, tau, p):
    """Integrate the oracle with constant tau to rtol 1e-9."""
    sol = solve_ivp(oracle_rhs, (t0, t1), state0, args=(tau, p), rtol=1e-9, atol=1e-11)
    assert sol.success
    return sol.y[:, -1]


def to_state(eta: torch.Tensor, nu: torch.Tensor) -> np.ndarray:
    return torch.cat((eta, nu), dim=-1).numpy()


def coupled_params(**kw) -> Fossen3DOFParams:
    """Table 3 plus non-zero off-diagonal terms, so every entry of M, C, D is exercised; all
    disturbances on unless ``disturbances=False``."""
    base = dict(m23=0.6, m32=0.4, d23=0.3, d32=0.2, wind_drag_n=0.004, disturbances=True)
    base.update(kw)
    return Fossen3DOFParams(**base)


# ----------------------------------------------------------------------------- kinematic model


def test_wrap_angle_interval():
    x = torch.tensor([math.pi, -math.pi, 3 * math.pi, -1.5 * math.pi, 0.1, 7.0], dtype=F64)
    expected = [math.pi, math.pi, math.pi, 0.5 * math.pi, 0.1, 7.0 - 2 * math.pi]
    assert wrap_angle(x).tolist() == pytest.approx(expected, abs=1e-12)


def test_kinematic_turn_then_advance():
    pos = torch.tensor([[10.0, 20.0]], dtype=F64)
    pos1, head1, dpsi = kinematic_step(
        pos, torch.zeros(1, dtype=F64), torch.ones(1, dtype=F64), None, KinematicParams()
    )
    c30, s30 = math.sqrt(3) / 2, 0.5
    assert dpsi.item() == pytest.approx(math.pi / 6)
    assert head1.item() == pytest.approx(math.pi / 6)
    assert pos1[0].tolist() == pytest.approx([10 + 5 * c30, 20 + 5 * s30])


def test_kinematic_speed_scaling_and_clipping():
    p = KinematicParams()
    n = 5
    speed = torch.tensor([-1.0, 0.0, 1.0, -7.0, 3.0], dtype=F64)
    steer = torch.tensor([0.0, 0.0, 0.0, 5.0, -9.0], dtype=F64)
    pos1, head1, dpsi = kinematic_step(
        torch.zeros(n, 2, dtype=F64), torch.zeros(n, dtype=F64), steer, speed, p
    )
    dist = torch.linalg.vector_norm(pos1, dim=-1).tolist()
    assert dist == pytest.approx([1.0, 3.0, 5.0, 1.0, 5.0])  # 5 * (0.2 + 0.8 * (s + 1) / 2)
    assert dpsi.tolist() == pytest.approx([0, 0, 0, math.pi / 6, -math.pi / 6])
    # no speed command (env.speed_control=false): every step at full length
    pos2, _, _ = kinematic_step(
        torch.zeros(n, 2, dtype=F64), torch.zeros(n, dtype=F64), steer, None, KinematicParams()
    )
    assert torch.linalg.vector_norm(pos2, dim=-1).tolist() == pytest.approx([5.0] * n)


def test_kinematic_heading_wraps():
    head0 = torch.tensor([math.radians(170.0), math.radians(-170.0)], dtype=F64)
    steer = torch.tensor([1.0, -1.0], dtype=F64)
    pos1, head1, _ = kinematic_step(
        torch.zeros(2, 2, dtype=F64), head0, steer, None, KinematicParams()
    )
    assert head1.tolist() == pytest.approx([math.radians(-160.0), math.radians(160.0)])
    assert pos1[0].tolist() == pytest.approx(
        [5 * math.cos(math.radians(200)), 5 * math.sin(math.radians(200))]
    )


def test_kinematic_keeps_dtype():
    out = kinematic_step(torch.zeros(3, 2), torch.zeros(3), torch.ones(3), None, KinematicParams())
    assert all(t.dtype == torch.float32 for t in out)


# ----------------------------------------------------------------------------- Fossen: oracle


@pytest.mark.parametrize("disturbances", [False, True])
def test_rhs_matches_oracle_pointwise(disturbances):
    p = coupled_params(disturbances=disturbances)
    gen = torch.Generator().manual_seed(0)
    eta = torch.randn(6, 3, generator=gen, dtype=F64) * torch.tensor([50.0, 50.0, 2.0], dtype=F64)
    nu = torch.randn(6, 3, generator=gen, dtype=F64)
    tau = torch.randn(6, 3, generator=gen, dtype=F64) * 5
    t = torch.linspace(0.0, 3000.0, 6, dtype=F64)
    eta_dot, nu_dot = fossen_rhs(eta, nu, tau, t, p)
    for i in range(6):
        want = oracle_rhs(t[i].item(), to_state(eta[i], nu[i]), tau[i].numpy(), p)
        got = torch.cat((eta_dot[i], nu_dot[i])).numpy()
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("disturbances", [False, True])
def test_rk4_step_matches_solve_ivp_constant_tau(disturbances, integrator):
    # Zero controller gains: the controller outputs the constant tau = (d11 * u_ref, 0, 0).
    p = coupled_params(
        disturbances=disturbances,
        kp_surge=0.0,
        kp_heading=0.0,
        kd_heading=0.0,
        yaw_compensation=False,
        dt_s=8.0,
        n_substeps=160,
    )
    eta0 = torch.tensor([[3.0, -2.0, 0.4]], dtype=F64)
    nu0 = torch.tensor([[1.0, 0.1, 0.05]], dtype=F64)
    u_ref = torch.tensor([1.5], dtype=F64)
    t0 = 1000.0
    eta1, nu1, t1, _ = INTEGRATORS[integrator](eta0, nu0, t0, eta0[:, 2], u_ref, p)
    assert t1.item() == pytest.approx(t0 + 8.0)
    want = solve(to_state(eta0, nu0)[0], t0, t0 + 8.0, np.array([p.d11 * 1.5, 0, 0]), p)
    got = to_state(eta1, nu1)[0]
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_closed_loop_step_matches_oracle_zero_order_hold(integrator):
    # Oracle: controller evaluated at each sub-step start, then held while solve_ivp integrates.
    p = coupled_params(n_substeps=200)
    eta0 = torch.tensor([[0.0, 0.0, 0.3]], dtype=F64)
    nu0 = torch.tensor([[2.0, 0.0, 0.0]], dtype=F64)
    steer, speed = torch.tensor([0.8], dtype=F64), torch.tensor([0.2], dtype=F64)
    eta1, nu1, _, travelled = fossen_step(eta0, nu0, 0.0, steer, speed, p, INTEGRATORS[integrator])
    psi_ref = 0.3 + 0.8 * math.radians(30.0)
    u_ref = 2.5 * (0.2 + 0.8 * 1.2 / 2)
    state, h, chord = to_state(eta0, nu0)[0], p.dt_s / p.n_substeps, 0.0
    for k in range(p.n_substeps):
        new = solve(state, k * h, (k + 1) * h, oracle_controller(state, psi_ref, u_ref, p), p)
        chord += math.hypot(new[0] - state[0], new[1] - state[1])
        state = new
    got = to_state(eta1, nu1)[0]
    np.testing.assert_allclose(got, state, rtol=1e-4, atol=1e-5)
    assert travelled.item() == pytest.approx(chord, rel=1e-4)


# ----------------------------------------------------------------------------- Fossen: physics


def test_steady_surge_speed_is_tau_over_d11():
    p = Fossen3DOFParams(disturbances=False, kp_surge=0.0, kp_heading=0.0, kd_heading=0.0)
    eta, nu = torch.zeros(1, 3, dtype=F64), torch.zeros(1, 3, dtype=F64)
    tau_u = 6.0  # the controller's feed-forward d11 * u_ref with u_ref = tau_u / d11
    t = 0.0
    for _ in range(20):  # 200 s = 42 surge time constants m11 / d11
        eta, nu, t, _ = fossen_step_to_refs(
            eta, nu, t, torch.zeros(1, dtype=F64), torch.tensor([tau_u / p.d11], dtype=F64), p
        )
    assert nu[0].tolist() == pytest.approx([tau_u / 4.0, 0.0, 0.0], abs=1e-9)
    assert eta[0, 1].item() == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("disturbances", [False, True])
def test_controller_converges_to_references(disturbances):
    p = Fossen3DOFParams(disturbances=disturbances)
    eta = torch.zeros(2, 3, dtype=F64)
    nu = torch.zeros(2, 3, dtype=F64)
    psi_ref = torch.tensor([1.0, -2.5], dtype=F64)
    u_ref = torch.tensor([2.0, 1.0], dtype=F64)
    t = 0.0
    for _ in range(6):
        eta, nu, t, _ = fossen_step_to_refs(eta, nu, t, psi_ref, u_ref, p)
    heading_err = wrap_angle(eta[:, 2] - psi_ref).abs()
    surge_err = (nu[:, 0] - u_ref).abs()
    if disturbances:  # P-only loops: small steady offsets against waves and wind
        assert heading_err.max().item() < math.radians(3.0)
        assert surge_err.max().item() < 0.3
    else:
        assert heading_err.max().item() < 1e-4
        assert surge_err.max().item() < 1e-4
        assert nu[:, 2].abs().max().item() < 1e-4


def test_current_alone_drifts_boat_west():
    p = Fossen3DOFParams(disturbances=True, wave=False, wind=False)
    eta = torch.tensor([[100.0, 50.0, 0.7]], dtype=F64)
    nu = torch.zeros(1, 3, dtype=F64)
    eta1, nu1, t1, travelled = fossen_step_to_refs(
        eta, nu, 0.0, eta[:, 2], torch.zeros(1, dtype=F64), p
    )
    assert eta1[0].tolist() == pytest.approx([100.0 - 0.5 * p.dt_s, 50.0, 0.7], abs=1e-12)
    assert nu1.abs().max().item() == 0.0
    assert travelled.item() == pytest.approx(0.5 * p.dt_s)


def test_wind_from_north_pushes_south():
    p = Fossen3DOFParams(disturbances=True, wave=False, current=False)
    eta, nu = torch.zeros(1, 3, dtype=F64), torch.zeros(1, 3, dtype=F64)  # heading east
    _, nu_dot = fossen_rhs(eta, nu, torch.zeros(1, 3, dtype=F64), 0.0, p)
    assert nu_dot[0, 0].item() == pytest.approx(0.0, abs=1e-15)
    assert nu_dot[0, 1].item() == pytest.approx(-p.wind_drag_y * 64.0 / p.m22)


def test_controller_is_underactuated_and_clipped():
    p = Fossen3DOFParams()
    nu = torch.tensor([[0.0, 0.0, 0.0], [5.0, 1.0, -1.0]], dtype=F64)
    tau = heading_surge_controller(
        nu,
        torch.zeros(2, dtype=F64),
        torch.tensor([3.0, -3.0], dtype=F64),
        torch.tensor([100.0, 0.0], dtype=F64),
        p,
    )
    assert tau[:, 1].abs().max().item() == 0.0
    assert tau[:, 0].tolist() == pytest.approx([p.tau_u_max, -p.tau_u_max])
    assert tau[:, 2].abs().max().item() <= p.tau_r_max


def test_fossen_batch_independence_and_dtype():
    p = Fossen3DOFParams(disturbances=True)
    gen = torch.Generator().manual_seed(1)
    n = 5
    eta = torch.randn(n, 3, generator=gen, dtype=F64)
    nu = torch.rand(n, 3, generator=gen, dtype=F64)
    steer = torch.rand(n, generator=gen, dtype=F64) * 2 - 1
    speed = torch.rand(n, generator=gen, dtype=F64) * 2 - 1
    t = torch.rand(n, generator=gen, dtype=F64) * 100
    batch = fossen_step(eta, nu, t, steer, speed, p)
    perm = torch.tensor([3, 0, 4, 1, 2])
    permuted = fossen_step(eta[perm], nu[perm], t[perm], steer[perm], speed[perm], p)
    for i in range(n):
        alone = fossen_step(
            eta[i : i + 1], nu[i : i + 1], t[i : i + 1], steer[i : i + 1], speed[i : i + 1], p
        )
        for b, a in zip(batch, alone, strict=True):
            torch.testing.assert_close(b[i : i + 1], a, rtol=1e-12, atol=1e-12)
    for b, q in zip(batch, permuted, strict=True):
        torch.testing.assert_close(b[perm], q, rtol=1e-12, atol=1e-12)
    out32 = fossen_step(eta.float(), nu.float(), 0.0, steer.float(), None, p)
    assert all(x.dtype == torch.float32 for x in out32)


def test_full_speed_step_covers_about_25_m():
    p = Fossen3DOFParams(disturbances=False)
    eta = torch.zeros(1, 3, dtype=F64)
    nu = torch.tensor([[p.u_max_mps, 0.0, 0.0]], dtype=F64)
    _, _, _, travelled = fossen_step(eta, nu, 0.0, torch.zeros(1, dtype=F64), None, p)
    assert travelled.item() == pytest.approx(25.0, rel=1e-9)


# ----------------------------------------------------------------------------- config errors


@pytest.mark.parametrize(
    ("cls", "fields", "named"),
    [
        (KinematicParams, {"step_cells": 0.0}, "env.kinematic.step_cells: 0.0 must be > 0"),
        (KinematicParams, {"min_speed_fraction": 1.5}, "env.kinematic.min_speed_fraction: 1.5"),
        (Fossen3DOFParams, {"m11": -1.0}, "env.fossen.m11: -1.0 must be > 0"),
        (Fossen3DOFParams, {"n_substeps": 0}, "env.fossen.n_substeps: 0 must be >= 1"),
        (Fossen3DOFParams, {"kd_heading": 50.0}, "env.fossen.kd_heading: 50.0"),
        (Fossen3DOFParams, {"m23": 100.0, "m32": 100.0}, "env.fossen.m22*m33-m23*m32"),
        (Fossen3DOFParams, {"dt_s": float("nan")}, "env.fossen.dt_s: nan must be > 0"),
    ],
)
def test_bad_params_raise_config_error(cls, fields, named):
    with pytest.raises(UsvConfigError) as info:
        cls(**fields)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(named)


def test_params_replace_revalidates():
    with pytest.raises(UsvConfigError):
        replace(Fossen3DOFParams(), dt_s=-1.0)


# ----------------------------------------------------------------------------- Fossen: episodes


def oracle_episode(state, actions, p):
    """The closed loop by the oracle: per env step the references from the action, per sub-step
    the controller at its start, held while solve_ivp integrates (eqs. 9-15, disturbances)."""
    h, t, states = p.dt_s / p.n_substeps, 0.0, []
    for steer, speed in actions:
        psi_ref = state[2] + steer * math.radians(p.max_turn_deg)
        u_ref = p.u_max_mps * (p.min_speed_fraction + (1 - p.min_speed_fraction) * (speed + 1) / 2)
        for _ in range(p.n_substeps):
            state = solve(state, t, t + h, oracle_controller(state, psi_ref, u_ref, p), p)
            state[2] = (state[2] + math.pi) % (2 * math.pi) - math.pi
            t += h
        states.append(state.copy())
    return np.array(states)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_a_disturbed_episode_at_the_default_sub_steps_follows_solve_ivp(integrator):
    """30 env steps (300 s, 1,200 sub-steps) of random actions with waves, current and wind at
    the default 40 sub-steps: over about 330 m the RK4 loop stays within 2 cm, 2e-4 rad and
    5e-4 m/s (rad/s) of the oracle; its error is that of RK4 at h = 0.25 s, not of the code."""
    p = coupled_params()
    gen = torch.Generator().manual_seed(7)
    actions = (torch.rand(30, 2, generator=gen, dtype=F64) * 2 - 1).tolist()
    eta = torch.tensor([[10.0, 20.0, 0.5]], dtype=F64)
    nu = torch.tensor([[1.0, 0.0, 0.0]], dtype=F64)
    want = oracle_episode(to_state(eta, nu)[0], actions, p)
    t, got = 0.0, []
    for steer, speed in actions:
        steer_t, speed_t = torch.tensor([steer], dtype=F64), torch.tensor([speed], dtype=F64)
        eta, nu, t, _ = fossen_step(eta, nu, t, steer_t, speed_t, p, INTEGRATORS[integrator])
        got.append(to_state(eta, nu)[0])
    got = np.array(got)
    assert np.abs(got[:, :2] - want[:, :2]).max() < 0.02  # metres (measured: 0.014)
    heading_error = (got[:, 2] - want[:, 2] + math.pi) % (2 * math.pi) - math.pi
    assert np.abs(heading_error).max() < 2e-4  # rad (7e-5)
    assert np.abs(got[:, 3:] - want[:, 3:]).max() < 5e-4  # m/s, rad/s (2e-4)


DRAWN = dict(
    current_speed_mps_range=[0.0, 1.0],
    current_toward_deg_range=[-180.0, 180.0],
    wind_speed_mps_range=[0.0, 12.0],
    wind_from_deg_range=[0.0, 360.0],
)


def as_fixed(p: Fossen3DOFParams, current: list[float], wind: list[float]) -> Fossen3DOFParams:
    """``p`` with one boat's drawn current and wind written as its fixed speeds and angles."""
    return replace(
        p,
        current_speed_mps=math.hypot(*current),
        current_toward_deg=math.degrees(math.atan2(current[1], current[0])),
        wind_speed_mps=math.hypot(*wind),
        wind_from_deg=math.degrees(math.atan2(wind[1], wind[0])) + 180.0,
        **{name: None for name in DRAWN},
    )


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_each_boat_sails_its_own_drawn_current_and_wind_as_solve_ivp_does(integrator):
    """Three boats, each with its own drawn current and wind, 5 env steps: each follows the
    oracle run with that boat's flows as the fixed ones."""
    p = coupled_params(**DRAWN)
    gen = torch.Generator().manual_seed(3)
    current, wind = flow_velocities(p, 3, gen)
    assert len({tuple(row) for row in current.tolist()}) == 3  # three different currents
    assert (current.norm(dim=-1) <= 1.0).all() and (wind.norm(dim=-1) <= 12.0).all()
    actions = (torch.rand(5, 2, generator=gen, dtype=F64) * 2 - 1).tolist()
    eta0 = torch.tensor([[10.0, 20.0, 0.5], [50.0, 0.0, -2.0], [0.0, 0.0, 3.0]], dtype=F64)
    nu0 = torch.tensor([[1.0, 0.0, 0.0], [2.0, 0.1, 0.0], [0.0, 0.0, 0.1]], dtype=F64)
    eta, nu, t = eta0, nu0, 0.0
    for steer, speed in actions:
        steer_t, speed_t = torch.full((3,), steer, dtype=F64), torch.full((3,), speed, dtype=F64)
        eta, nu, t, _ = fossen_step(
            eta, nu, t, steer_t, speed_t, p, INTEGRATORS[integrator], (current, wind)
        )
    for i in range(3):
        boat = as_fixed(p, current[i].tolist(), wind[i].tolist())
        want = oracle_episode(to_state(eta0[i : i + 1], nu0[i : i + 1])[0], actions, boat)[-1]
        got = to_state(eta[i : i + 1], nu[i : i + 1])[0]
        assert np.abs(got[:2] - want[:2]).max() < 0.02
        assert abs((got[2] - want[2] + math.pi) % (2 * math.pi) - math.pi) < 2e-4
        assert np.abs(got[3:] - want[3:]).max() < 5e-4


def test_flow_draws_are_seeded_and_switched_off_with_the_disturbances():
    p = coupled_params(**DRAWN)
    a = flow_velocities(p, 4, torch.Generator().manual_seed(1))
    b = flow_velocities(p, 4, torch.Generator().manual_seed(1))
    c = flow_velocities(p, 4, torch.Generator().manual_seed(2))
    torch.testing.assert_close(a, b)
    assert not torch.equal(a[0], c[0])
    calm = flow_velocities(replace(p, disturbances=False), 4, torch.Generator().manual_seed(1))
    assert all(bool((f == 0).all()) for f in calm)
    # A fixed range [v, v] is the fixed value v: the paper's current, toward the west.
    fixed = coupled_params(current_speed_mps_range=[0.5, 0.5], current_toward_deg_range=[180, 180])
    current, wind = flow_velocities(fixed, 2)
    torch.testing.assert_close(current, torch.tensor([[-0.5, 0.0]] * 2, dtype=F64))
    torch.testing.assert_close(wind, torch.tensor([[0.0, -8.0]] * 2, dtype=F64))


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("current_speed_mps_range", [1.0, 0.5], "low <= high"),
        ("wind_speed_mps_range[0]", [-1.0, 2.0], "must be >= 0"),
        ("current_toward_deg_range", 90.0, "must be"),
        ("wind_from_deg_range", [0.0], r"\[low, high\]"),
    ],
)
def test_bad_flow_ranges_name_the_field(field, value, message):
    with pytest.raises(UsvConfigError, match=rf"^env.fossen.{re.escape(field)}: .*{message}"):
        Fossen3DOFParams(**{field.split("[")[0]: value})


def test_the_compiled_loop_is_the_tensor_loop_over_an_episode_of_many_boats():
    p = coupled_params()
    gen = torch.Generator().manual_seed(3)
    n = 9
    eta = torch.randn(n, 3, generator=gen, dtype=F64) * torch.tensor([100.0, 100.0, 3.0], dtype=F64)
    nu = torch.rand(n, 3, generator=gen, dtype=F64)
    t = torch.rand(n, generator=gen, dtype=F64) * 1000
    state = {name: (eta, nu, t) for name in INTEGRATORS}
    for _ in range(50):
        steer = torch.rand(n, generator=gen, dtype=F64) * 2 - 1
        speed = torch.rand(n, generator=gen, dtype=F64) * 2 - 1
        travelled = {}
        for name, integrate in INTEGRATORS.items():
            *state[name], travelled[name] = fossen_step(*state[name], steer, speed, p, integrate)
        for a, b in zip(state["torch"], state["compiled"], strict=True):
            torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-9)
        torch.testing.assert_close(travelled["torch"], travelled["compiled"], rtol=1e-9, atol=1e-9)
    out32 = fossen_step(
        eta.float(), nu.float(), 0.0, steer.float(), None, p, INTEGRATORS["compiled"]
    )
    assert all(x.dtype == torch.float32 for x in out32)


def test_the_compiled_sine_and_cosine_are_libms_to_about_one_ulp():
    import numba

    from usv_rl.fossen_compiled import FASTMATH, _sincos

    @numba.njit(fastmath=FASTMATH, error_model="numpy")  # the kernel's own flags
    def both(x):
        s, c = np.empty_like(x), np.empty_like(x)
        for i in range(x.size):
            s[i], c[i] = _sincos(x[i])
        return s, c

    rng = np.random.default_rng(0)
    x = np.concatenate(
        [
            np.linspace(-20.0, 20.0, 100_001),
            rng.uniform(-1e4, 1e4, 100_000),
            rng.uniform(-1e6, 1e6, 100_000),
            np.arange(-64, 65) * (math.pi / 4),  # the quadrant edges
        ]
    )
    sin, cos = both(x)
    # one ulp of 1 is 2.2e-16: fdlibm's polynomials without their last-ulp corrections
    np.testing.assert_allclose(sin, np.sin(x), rtol=0, atol=2.5e-16)
    np.testing.assert_allclose(cos, np.cos(x), rtol=0, atol=2.5e-16)


def test_the_compiled_wave_forces_are_table_3s():
    """The kernel's tau_w from one (sin, cos) pair by the angle sums: Table 3's three phases."""
    import numba

    from usv_rl.fossen_compiled import FASTMATH, _wave

    @numba.njit(fastmath=FASTMATH, error_model="numpy")  # the kernel's own flags
    def waves(t, gain):
        out = np.empty((t.size, 3))
        for i in range(t.size):
            out[i, 0], out[i, 1], out[i, 2] = _wave(t[i], gain)
        return out

    t = np.linspace(0.0, 20_000.0, 10_001)  # four 500-step episodes of 10 s steps
    w = 0.001 * t
    want = 1.7 * np.stack(
        [np.sin(w + 0.3 * np.pi), np.cos(w + 0.1 * np.pi), np.sin(w + 0.2 * np.pi)], axis=1
    )
    np.testing.assert_allclose(waves(t, 1.7), want, rtol=0, atol=1e-14)
    assert not waves(t, 0.0).any()  # gain 0 (waves off): exactly no force


def test_the_parallel_compiled_path_is_the_serial_one():
    """Over 512 boats with two threads the blocks of boats run in parallel: the same result."""
    from usv_rl.fossen_compiled import BLOCK

    p = coupled_params(**DRAWN)
    gen = torch.Generator().manual_seed(5)
    n = 2 * BLOCK + 77
    eta = torch.randn(n, 3, generator=gen, dtype=F64) * 50
    nu = torch.rand(n, 3, generator=gen, dtype=F64)
    steer = torch.rand(n, generator=gen, dtype=F64) * 2 - 1
    flows = flow_velocities(p, n, gen)  # each boat its own current and wind
    compiled = INTEGRATORS["compiled"]
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        parallel = fossen_step(eta, nu, 0.0, steer, None, p, compiled, flows)
        torch.set_num_threads(1)
        serial = fossen_step(eta, nu, 0.0, steer, None, p, compiled, flows)
    finally:
        torch.set_num_threads(threads)
    # Each boat reads its own flows in the blocks: the tensor loop agrees boat by boat.
    tensor = fossen_step(eta, nu, 0.0, steer, None, p, INTEGRATORS["torch"], flows)
    for a, b in zip(parallel, tensor, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-9)
    # The same arithmetic; the two compilations may contract multiply-adds differently
    # (differences ~1e-14 m), so equal to far below any physical tolerance.
    for a, b in zip(parallel, serial, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-10)


def test_the_compiled_loop_leaves_its_inputs_alone():
    p = coupled_params()
    eta, nu = torch.zeros(2, 3, dtype=F64), torch.ones(2, 3, dtype=F64)
    t = torch.tensor([5.0, 7.0], dtype=F64)
    before = (eta.clone(), nu.clone(), t.clone())
    _, _, t1, _ = INTEGRATORS["compiled"](eta, nu, t, torch.zeros(2, dtype=F64), nu[:, 0], p)
    assert all(torch.equal(a, b) for a, b in zip((eta, nu, t), before, strict=True))
    assert t1.tolist() == [5.0 + p.dt_s, 7.0 + p.dt_s]

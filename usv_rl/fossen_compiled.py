"""The Fossen 3-DOF step of :mod:`usv_rl.dynamics` as compiled loops (numba), for the CPU.

The torch step runs 40 RK4 sub-steps of about 200 tensor operations each: at batch 1 that is
~8,000 dispatches of a few microseconds for a step of ~50 floating-point operations per boat.
Here the sub-steps run in machine code, float64 inside: the loop over boats is innermost and
branch-free, so that the compiler vectorises it (AVX2 here), and blocks of boats run on the
torch threads. The same equations, controller and zero-order hold as
``dynamics.fossen_step_to_refs``: the two are tested against each other and both against
``scipy.integrate.solve_ivp``. Compiled once per machine (``cache=True`` keeps the machine code
beside this file, under ``__pycache__``); about 30 s the first time."""

from __future__ import annotations

import math
import os

import numba
import numpy as np
import torch

from usv_rl.dynamics import Flows, Fossen3DOFParams, fixed_flows, inverse_mass

# numba's OpenMP pool where the system has one, else its own workqueue threads
# (docs/results/log.md, "The 3-DOF kernel's threads": on 2026-12-18 the workqueue pool ran
# the 4096-boat kernel no faster than one thread and left the torch operations after it
# 7-12x slower than after one thread; the OpenMP pool ran it 1.3-1.9x faster than one thread).
if not {"NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY"} & set(os.environ):
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]  # a user's choice stands
TWO_PI = 2.0 * math.pi
# the wave phases of Table 3 (0.3 pi, 0.1 pi, 0.2 pi), for the angle-sum identities in _wave
SIN_03PI, COS_03PI = math.sin(0.3 * math.pi), math.cos(0.3 * math.pi)
SIN_01PI, COS_01PI = math.sin(0.1 * math.pi), math.cos(0.1 * math.pi)
SIN_02PI, COS_02PI = math.sin(0.2 * math.pi), math.cos(0.2 * math.pi)
PIO2_HI = 1.5707963267341256  # pi / 2 in two parts (Cody-Waite): hi has 33 significant bits,
PIO2_LO = 6.077100506506192e-11  # so q * PIO2_HI is exact for |q| < 2^20
# FMAs, reciprocals of constants, no NaN / signed-zero care, but never reassociation: the
# two-part argument reduction above needs its order.
BLOCK = 512  # boats per parallel task (a batch of at most this many runs on the calling thread)
# fdlibm's (k_sin.c, k_cos.c) minimax coefficients of sin t = t + t^3 (S1 + t^2 S2 + ...) and
# cos t = 1 - t^2 / 2 + t^4 (C1 + t^2 C2 + ...) on |t| <= pi/4, errors below 2^-58
S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
FASTMATH = {"nnan", "ninf", "nsz", "contract", "arcp"}


@numba.njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _sincos(x):
    """(sin x, cos x) to within 2.5e-16 for |x| < 1e6 (tested), branch-free so that the
    loop over boats vectorises (libm's sin and cos would not): x = q pi/2 + t, |t| <= pi/4,
    fdlibm's minimax polynomials for sin t and cos t on [-pi/4, pi/4] (its __kernel_sin and
    __kernel_cos, without the last-ulp corrections), then the quadrant's signs and swap."""
    q = math.floor(x * (2.0 / math.pi) + 0.5)
    t = (x - q * PIO2_HI) - q * PIO2_LO
    z = t * t
    sin_t = t + t * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))))
    cos_t = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))
    quadrant = q - 4.0 * math.floor(q * 0.25)  # q mod 4 in {0, 1, 2, 3}
    odd = quadrant - 2.0 * math.floor(quadrant * 0.5)  # 1: sin and cos swap places
    sin_x = odd * cos_t + (1.0 - odd) * sin_t
    cos_x = odd * sin_t + (1.0 - odd) * cos_t
    sin_sign = 1.0 - 2.0 * (quadrant >= 2.0)  # quadrants 2, 3: sin < 0
    cos_sign = 1.0 - 2.0 * ((quadrant == 1.0) | (quadrant == 2.0))  # 1, 2: cos < 0
    return sin_sign * sin_x, cos_sign * cos_x


@numba.njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _wrap(x):
    return x - TWO_PI * math.ceil((x - math.pi) / TWO_PI)


@numba.njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _wave(t, gain):
    """tau_w of Table 3 at t seconds, times ``gain``: the three phases from one (sin, cos) of
    0.001 t by the angle-sum identities, sin(w + a) = sin w cos a + cos w sin a."""
    sin_w, cos_w = _sincos(0.001 * t)
    wave_u = sin_w * COS_03PI + cos_w * SIN_03PI  # sin(w + 0.3 pi)
    wave_v = cos_w * COS_01PI - sin_w * SIN_01PI  # cos(w + 0.1 pi)
    wave_r = sin_w * COS_02PI + cos_w * SIN_02PI  # sin(w + 0.2 pi)
    return gain * wave_u, gain * wave_v, gain * wave_r


@numba.njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _rhs(psi, u, v, r, tau_u, tau_r, wave_u, wave_v, wave_r, k, cx, cy, wx, wy):
    """(x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot): eqs. 9-10 with the wave forces given
    (:func:`_wave`, zero when off) and the wind scaled by its switch (k[19]: 0 when off), so
    that nothing branches; the boat's current (cx, cy) and wind (wx, wy), world frame, m/s."""
    # k: m11 m22 m23 m32 m33 d11 d22 d23 d32 d33 (0-9); M^-1 a00 a11 a12 a21 a22 (10-14);
    # wind drag x y n (15-17); the wave gain (18, read by the caller for _wave); wind on (19)
    sin, cos = _sincos(psi)
    x_dot = cos * u - sin * v + cx
    y_dot = sin * u + cos * v + cy
    c13 = -(k[1] * v + k[2] * r)
    c23 = k[0] * u
    f_u = tau_u - (c13 * r + k[5] * u) + wave_u
    f_v = -(c23 * r + k[6] * v + k[7] * r) + wave_v
    f_r = tau_r - (-c13 * u - c23 * v + k[8] * v + k[9] * r) + wave_r
    rel_x, rel_y = wx - x_dot, wy - y_dot  # apparent wind, world frame
    rel_speed = k[19] * math.sqrt(rel_x * rel_x + rel_y * rel_y)
    rel_bx = cos * rel_x + sin * rel_y
    rel_by = cos * rel_y - sin * rel_x
    f_u += k[15] * rel_speed * rel_bx
    f_v += k[16] * rel_speed * rel_by
    f_r += k[17] * rel_speed * rel_by
    return x_dot, y_dot, r, k[10] * f_u, k[11] * f_v + k[12] * f_r, k[13] * f_v + k[14] * f_r


@numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _substeps(
    x, y, psi, u, v, r, t, heading_ref, surge_ref, k, control, n_substeps, h, travelled,
    current_x, current_y, wind_x, wind_y,
):  # fmt: skip
    """Advance the boats' state rows (x, y, psi, u, v, r, t [N] each) in place by n_substeps
    RK4 sub-steps of h seconds, adding the chord lengths to ``travelled``; each boat's current
    and wind (world frame, m/s) are rows [N] too. control: kp_surge
    kp_heading kd_heading tau_u_max tau_r_max yaw_compensation (0/1). The loop over boats is
    innermost, over separate 1-D rows and without a branch, so that it vectorises."""
    for _ in range(n_substeps):
        for i in range(x.shape[0]):
            ui, vi, ri, psii, ti = u[i], v[i], r[i], psi[i], t[i]
            cx, cy, wx, wy = current_x[i], current_y[i], wind_x[i], wind_y[i]
            # the controller, held over the sub-step (zero-order hold)
            tau_u = k[5] * surge_ref[i] + k[0] * control[0] * (surge_ref[i] - ui)
            r_dot_wanted = control[1] * _wrap(heading_ref[i] - psii) - control[2] * ri
            cd_v = k[0] * ui * ri + k[6] * vi + k[7] * ri
            cd_r = (k[1] * vi + k[2] * ri) * ui - k[0] * ui * vi + k[8] * vi + k[9] * ri
            compensated = (r_dot_wanted + k[13] * cd_v) / k[14] + cd_r
            tau_r = control[5] * compensated + (1.0 - control[5]) * k[4] * r_dot_wanted
            tau_u = min(max(tau_u, -control[3]), control[3])
            tau_r = min(max(tau_r, -control[4]), control[4])
            # RK4; the wave forces at the stages' three times (the two midpoints share one)
            w0u, w0v, w0r = _wave(ti, k[18])
            w1u, w1v, w1r = _wave(ti + 0.5 * h, k[18])
            w2u, w2v, w2r = _wave(ti + h, k[18])
            a0, a1, a2, a3, a4, a5 = _rhs(
                psii, ui, vi, ri, tau_u, tau_r, w0u, w0v, w0r, k, cx, cy, wx, wy
            )
            b0, b1, b2, b3, b4, b5 = _rhs(
                psii + 0.5 * h * a2, ui + 0.5 * h * a3, vi + 0.5 * h * a4, ri + 0.5 * h * a5,
                tau_u, tau_r, w1u, w1v, w1r, k, cx, cy, wx, wy,
            )  # fmt: skip
            c0, c1, c2, c3, c4, c5 = _rhs(
                psii + 0.5 * h * b2, ui + 0.5 * h * b3, vi + 0.5 * h * b4, ri + 0.5 * h * b5,
                tau_u, tau_r, w1u, w1v, w1r, k, cx, cy, wx, wy,
            )  # fmt: skip
            d0, d1, d2, d3, d4, d5 = _rhs(
                psii + h * c2, ui + h * c3, vi + h * c4, ri + h * c5, tau_u, tau_r,
                w2u, w2v, w2r, k, cx, cy, wx, wy,
            )  # fmt: skip
            dx = h / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
            dy = h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            x[i] += dx
            y[i] += dy
            psi[i] = _wrap(psii + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2))
            u[i] = ui + h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
            v[i] = vi + h / 6.0 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
            r[i] = ri + h / 6.0 * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
            travelled[i] += math.sqrt(dx * dx + dy * dy)
            t[i] = ti + h


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _substeps_parallel(
    x, y, psi, u, v, r, t, heading_ref, surge_ref, k, control, n_substeps, h, travelled,
    current_x, current_y, wind_x, wind_y,
):  # fmt: skip
    """:func:`_substeps` on blocks of ``BLOCK`` boats, the blocks in parallel."""
    n = x.shape[0]
    for block in numba.prange((n + BLOCK - 1) // BLOCK):
        s = slice(block * BLOCK, min(n, (block + 1) * BLOCK))
        _substeps(
            x[s], y[s], psi[s], u[s], v[s], r[s], t[s], heading_ref[s], surge_ref[s], k,
            control, n_substeps, h, travelled[s], current_x[s], current_y[s], wind_x[s],
            wind_y[s],
        )  # fmt: skip


def model_constants(p: Fossen3DOFParams) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's two parameter vectors (model and disturbances; controller) for ``p``."""
    a = inverse_mass(p)
    wave_gain = p.wave_gain if (p.disturbances and p.wave) else 0.0
    wind_on = 1.0 if (p.disturbances and p.wind) else 0.0
    model = np.array(
        [p.m11, p.m22, p.m23, p.m32, p.m33, p.d11, p.d22, p.d23, p.d32, p.d33,
         a[0][0], a[1][1], a[1][2], a[2][1], a[2][2],
         p.wind_drag_x, p.wind_drag_y, p.wind_drag_n, wave_gain, wind_on],
        dtype=np.float64,
    )  # fmt: skip
    control = np.array(
        [p.kp_surge, p.kp_heading, p.kd_heading, p.tau_u_max, p.tau_r_max,
         1.0 if p.yaw_compensation else 0.0],
        dtype=np.float64,
    )  # fmt: skip
    return model, control


def fossen_step_to_refs_compiled(
    eta: torch.Tensor,
    nu: torch.Tensor,
    t_s: torch.Tensor | float,
    heading_ref: torch.Tensor,
    surge_ref_mps: torch.Tensor,
    p: Fossen3DOFParams,
    flows: Flows | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """``dynamics.fossen_step_to_refs`` in the compiled loop: (eta, nu, t_s [N], travelled_m
    [N]) in the dtype and device of ``eta`` (computed in float64 on the CPU)."""
    dtype, device = eta.dtype, eta.device
    rows = torch.cat((eta, nu), dim=-1).detach().to("cpu", torch.float64).T.contiguous()
    n = rows.shape[1]
    t = torch.as_tensor(t_s, dtype=torch.float64).detach().cpu().expand(n).clone()  # own copy
    refs = [
        ref.detach().to("cpu", torch.float64).contiguous() for ref in (heading_ref, surge_ref_mps)
    ]
    travelled = torch.zeros(n, dtype=torch.float64)
    like = rows.T
    current, wind = fixed_flows(p, like) if flows is None else flows
    flow_rows = torch.cat((current, wind), dim=-1).detach().to("cpu", torch.float64)
    flow_rows = flow_rows.expand(n, 4)
    flow_rows = flow_rows.T.contiguous()
    model, control = model_constants(p)
    threads = min(torch.get_num_threads(), numba.config.NUMBA_NUM_THREADS)
    substeps = _substeps
    if n > BLOCK and threads > 1:  # only then is numba's thread pool started at all
        substeps = _substeps_parallel
        numba.set_num_threads(threads)
    x, y, psi, u, v, r = rows.numpy()
    substeps(
        x, y, psi, u, v, r, t.numpy(), refs[0].numpy(), refs[1].numpy(), model, control,
        p.n_substeps, p.dt_s / p.n_substeps, travelled.numpy(), *flow_rows.numpy(),
    )  # fmt: skip
    out = rows.T.to(device, dtype)
    return (
        out[:, :3].contiguous(),
        out[:, 3:].contiguous(),
        t.to(device, dtype),
        travelled.to(device, dtype),
    )

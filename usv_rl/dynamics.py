"""Boat motion: the paper's kinematic grid step and the Fossen 3-DOF model (section 2.2, Table 3).

Kinematic step (section 3.3, eq. 17), positions in cells, headings in radians from +x (CCW):
    dpsi = steer * max_turn,   psi' = wrap(psi + dpsi),   p' = p + d * (cos psi', sin psi')
    d = step_cells, or with a speed command step_cells * (f_min + (1 - f_min) * (speed + 1) / 2)

Fossen 3-DOF model, eta = (x, y, psi) in metres/radians (world), nu = (u, v, r) relative to water:
    (9)  eta_dot = R(psi) nu + V_c          (the current V_c advects the boat; nu is relative)
    (10) M nu_dot = tau + tau_w + tau_wind - C(nu) nu - D nu,   tau = (tau_u, 0, tau_r)
    (11) R(psi) = [[cos, -sin, 0], [sin, cos, 0], [0, 0, 1]]
    (12) M = [[m11, 0, 0], [0, m22, m23], [0, m32, m33]]
    (13) C(nu) = [[0, 0, C13], [0, 0, C23], [-C13, -C23, 0]],  C13 = -(m22 v + m23 r),  C23 = m11 u
    (15) D = [[d11, 0, 0], [0, d22, d23], [0, d32, d33]]
Eq. 13 prints C13 = -m22 v - m23 v and eq. 14 prints -(m22 + m23) v; both are typos for the
standard Fossen term -(m22 v + m23 r) used here (identical while m23 = 0, as in Table 3).
Disturbances (section 3, Table 3), each switchable:
    waves    tau_w = gain * (sin(0.001 t + 0.3 pi), cos(0.001 t + 0.1 pi), sin(0.001 t + 0.2 pi))
    current  V_c = 0.5 m/s flowing east -> west, i.e. toward -x
    wind     8 m/s from the north (toward -y); quadratic drag on the apparent wind
             V_r = V_wind - eta_dot_xy, resolved in the body frame (b):
             X = c_x |V_r| V_r,x^b,  Y = c_y |V_r| V_r,y^b,  N = c_n |V_r| V_r,y^b
(Hydrodynamics act on the water-relative nu; for a constant, irrotational current this is the
usual relative-velocity form of Fossen's model.)
Controller (re-evaluated at the start of each of the n_substeps RK4 sub-steps of one dt_s env
step and held within it, i.e. zero-order hold):
    tau_u = clip(d11 u_ref + m11 kp_surge (u_ref - u), +-tau_u_max)
    tau_r = clip(m33 (kp_heading e - kd_heading r), +-tau_r_max),   e = wrap(psi_ref - psi)
With ``yaw_compensation`` (default) tau_r instead makes r_dot = kp_heading e - kd_heading r
exactly under the undisturbed model, cancelling the yaw-unstable Munk moment (m22 - m11) u v.
The action maps to references: psi_ref = psi_0 + steer * max_turn, u_ref = u_max * fraction.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import torch

from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged

# ----------------------------------------------------------------------------- helpers


def wrap_angle(x: torch.Tensor) -> torch.Tensor:
    """Wrap angles (radians) to the interval (-pi, pi]."""
    two_pi = 2.0 * math.pi
    return x - two_pi * torch.ceil((x - math.pi) / two_pi)


def speed_fraction(speed: torch.Tensor, min_speed_fraction: float) -> torch.Tensor:
    """Map a speed command in [-1, 1] (clipped) to a fraction of full speed in [f_min, 1]."""
    speed = speed.clamp(-1.0, 1.0)
    return min_speed_fraction + (1.0 - min_speed_fraction) * (speed + 1.0) / 2.0


# ----------------------------------------------------------------------------- kinematic model


@dataclass
class KinematicParams:
    """The paper's grid step: turn by steer * max_turn, then advance a fixed distance."""

    max_turn_deg: float = ranged(30.0, gt=0, le=180)  # steering authority per step (+-30 deg)
    step_cells: float = ranged(5.0, gt=0)  # distance per step: 5 cells = 25 m at 5 m/cell
    min_speed_fraction: float = ranged(0.2, ge=0, le=1)  # distance fraction at speed = -1

    def __post_init__(self) -> None:
        check_fields(self, "env.kinematic")


def kinematic_step(
    position: torch.Tensor,
    heading: torch.Tensor,
    steer: torch.Tensor,
    speed: torch.Tensor | None,
    p: KinematicParams,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Turn then advance along the new heading; returns (position [N,2], heading [N], dpsi [N]).

    ``speed`` None: every step at full length (the paper's fixed step)."""
    dpsi = steer.clamp(-1.0, 1.0) * math.radians(p.max_turn_deg)
    new_heading = wrap_angle(heading + dpsi)
    if speed is None:
        distance = torch.full_like(heading, p.step_cells)
    else:
        distance = p.step_cells * speed_fraction(speed, p.min_speed_fraction)
    direction = torch.stack((torch.cos(new_heading), torch.sin(new_heading)), dim=-1)
    return position + distance.unsqueeze(-1) * direction, new_heading, dpsi


# ----------------------------------------------------------------------------- Fossen 3-DOF model


class Integrator(StrEnum):
    """How the RK4 sub-steps of one env step are run (the same equations and sub-steps)."""

    compiled = "compiled"  # machine code (numba) on the CPU, usv_rl.fossen_compiled; an env on
    # another device runs the tensor loop
    torch = "torch"  # tensor operations, any device: fossen_step_to_refs


@dataclass
class Fossen3DOFParams:
    """Table 3 vessel, step timing, heading/surge controller and the section-3 disturbances."""

    # Table 3 (kg, kg m^2, N s/m, N m s); the coupling terms are zero in the paper.
    m11: float = ranged(19.0, gt=0)
    m22: float = ranged(35.2, gt=0)
    m33: float = ranged(4.2, gt=0)
    m23: float = ranged(0.0)
    m32: float = ranged(0.0)
    d11: float = ranged(4.0, ge=0)
    d22: float = ranged(4.0, ge=0)
    d33: float = ranged(1.0, ge=0)
    d23: float = ranged(0.0)
    d32: float = ranged(0.0)
    # Timing: one env step = dt_s seconds; 2.5 m/s * 10 s = 25 m = the kinematic 5-cell step.
    dt_s: float = ranged(10.0, gt=0)
    # RK4 sub-steps per env step; the controller runs once per sub-step (0.25 s: a 4 Hz autopilot).
    n_substeps: int = ranged(40, ge=1)
    integrator: Integrator = Integrator.compiled
    # Controller. Surge: tau_u = d11 u_ref + m11 kp_surge (u_ref - u). Heading:
    # tau_r = m33 (kp_heading e - kd_heading r) [+ cancellation of the C/D yaw terms], e wrapped.
    u_max_mps: float = ranged(2.5, gt=0)  # surge reference at full speed
    min_speed_fraction: float = ranged(0.2, ge=0, le=1)  # surge reference at speed = -1
    max_turn_deg: float = ranged(30.0, gt=0, le=180)  # heading ref = heading + steer * max_turn
    kp_surge: float = ranged(0.5, ge=0)  # 1/s
    kp_heading: float = ranged(6.0, ge=0)  # 1/s^2; the P-only loop leaves ~1.3 deg against tau_wr
    kd_heading: float = ranged(5.0, ge=0)  # 1/s; ZOH needs kd_heading * dt_s / n_substeps < 2
    # With Table 3's tiny yaw inertia (m33 = 4.2) the Munk moment (m22 - m11) u v makes the hull
    # strongly yaw-unstable at 2.5 m/s (open-loop pole ~ +3.6 1/s), so by default the heading
    # loop also cancels the model's yaw coupling and damping terms (feedback linearisation).
    yaw_compensation: bool = True
    tau_u_max: float = ranged(20.0, gt=0)  # N (2x the 10 N needed to hold 2.5 m/s)
    tau_r_max: float = ranged(50.0, gt=0)  # N m (holds the ~25 N m Munk moment of a 3 deg/s turn)
    # Disturbances (section 3): `disturbances` is the master switch (off: the calm model of
    # env=fossen3dof; +experiment=dynamic_disturbed turns it on); each one can be switched off.
    disturbances: bool = False
    wave: bool = True  # tau_w of Table 3, t in seconds
    wave_gain: float = ranged(1.0, ge=0)
    current: bool = True
    current_speed_mps: float = ranged(0.5, ge=0)
    current_toward_deg: float = ranged(180.0)  # flows east -> west (toward -x); CCW from +x
    wind: bool = True
    wind_speed_mps: float = ranged(8.0, ge=0)
    wind_from_deg: float = ranged(90.0)  # from the north, so it blows toward -y
    # Drawn per episode: a [low, high] range replaces the fixed value above; every reset draws
    # each boat's value uniformly from it (the env's seeded generator). None: the fixed value.
    current_speed_mps_range: list[float] | None = ranged(None, ge=0)
    current_toward_deg_range: list[float] | None = ranged(None)
    wind_speed_mps_range: list[float] | None = ranged(None, ge=0)
    wind_from_deg_range: list[float] | None = ranged(None)
    # Wind drag, N per (m/s)^2 (N m per (m/s)^2 for yaw), ~0.5 rho_air C_d A for a ~1 m model
    # boat: 8 m/s abeam gives ~1 N sideways (0.25 m/s sway drift with d22 = 4), the same order as
    # the wave forces; c_n = c_y * 0.13 m (centre of pressure slightly forward of the centre).
    wind_drag_x: float = ranged(0.005, ge=0)
    wind_drag_y: float = ranged(0.015, ge=0)
    wind_drag_n: float = ranged(0.002)

    def __post_init__(self) -> None:
        where = "env.fossen"
        check_fields(self, where)
        for name in RANGE_FIELDS:
            bounds = getattr(self, name)
            if bounds is None:
                continue
            if not isinstance(bounds, list | tuple) or len(bounds) != 2:
                raise UsvConfigError(f"{where}.{name}: {bounds!r} must be [low, high]")
            if bounds[0] > bounds[1]:
                raise UsvConfigError(f"{where}.{name}: {list(bounds)} must have low <= high")
        det = self.m22 * self.m33 - self.m23 * self.m32
        if not det > 0.0:
            raise UsvConfigError(f"{where}.m22*m33-m23*m32: {det!r} must be > 0 (singular M)")
        # Necessary conditions for the zero-order-hold loops to be stable at sub-step h.
        h = self.dt_s / self.n_substeps
        if not self.kd_heading * h < 2.0:
            raise UsvConfigError(
                f"{where}.kd_heading: {self.kd_heading!r} times the sub-step {h:g} s must be < 2"
                " (raise n_substeps)"
            )
        if not (self.kp_surge + self.d11 / self.m11) * h < 2.0:
            raise UsvConfigError(
                f"{where}.kp_surge: {self.kp_surge!r} (+ d11/m11) times the sub-step {h:g} s must"
                " be < 2 (raise n_substeps)"
            )


RANGE_FIELDS = (
    "current_speed_mps_range",
    "current_toward_deg_range",
    "wind_speed_mps_range",
    "wind_from_deg_range",
)


@functools.lru_cache(maxsize=16)
def _inverse_mass_entries(m11: float, m22: float, m23: float, m32: float, m33: float) -> tuple:
    """M^-1 as nested Python floats, computed once per distinct set of mass entries."""
    m = torch.tensor([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m32, m33]], dtype=torch.float64)
    return tuple(tuple(row) for row in torch.linalg.inv(m).tolist())


def inverse_mass(p: Fossen3DOFParams) -> tuple[tuple[float, float, float], ...]:
    """M^-1 of eq. 12 as nested Python floats (cached, so device- and dtype-free)."""
    return _inverse_mass_entries(p.m11, p.m22, p.m23, p.m32, p.m33)


def draws_flows(p: Fossen3DOFParams) -> bool:
    """Whether the current or the wind is drawn per episode."""
    return p.disturbances and any(getattr(p, name) is not None for name in RANGE_FIELDS)


def flow_velocities(
    p: Fossen3DOFParams,
    n: int,
    generator: torch.Generator | None = None,
    device: str | torch.device = "cpu",
    *,
    drawn: bool = True,
) -> tuple[torch.Tensor, torch.Tensor]:
    """World-frame current and wind velocities [n, 2] (m/s, float64) for n boats: the fixed
    values, or (``drawn``) uniform draws from the ``*_range`` fields that are set; zero where
    switched off. The current flows toward ``current_toward_deg``, the wind blows away from
    ``wind_from_deg`` (degrees counter-clockwise from east)."""

    def value(name: str) -> torch.Tensor:
        bounds = getattr(p, f"{name}_range") if drawn else None
        if bounds is None:
            return torch.full((n,), float(getattr(p, name)), dtype=torch.float64, device=device)
        low, high = (float(b) for b in bounds)
        draw = torch.rand(n, generator=generator, dtype=torch.float64, device=device)
        return low + (high - low) * draw

    def polar(speed: torch.Tensor, toward_deg: torch.Tensor, on: bool) -> torch.Tensor:
        toward = torch.deg2rad(toward_deg)
        return torch.stack((speed * toward.cos(), speed * toward.sin()), -1) * float(on)

    current = polar(
        value("current_speed_mps"), value("current_toward_deg"), p.disturbances and p.current
    )
    wind = polar(value("wind_speed_mps"), value("wind_from_deg") + 180.0, p.disturbances and p.wind)
    return current, wind


Flows = tuple[torch.Tensor, torch.Tensor]  # per-boat current and wind [N, 2], m/s


def fixed_flows(p: Fossen3DOFParams, like: torch.Tensor) -> Flows:
    """The fixed current and wind of ``p`` (the ranges ignored) as [N, 2] rows in the dtype and
    device of ``like`` [N, ...]."""
    flows = flow_velocities(p, like.shape[0], device=like.device, drawn=False)
    return tuple(f.to(like.dtype) for f in flows)


def wave_force(t_s: torch.Tensor, p: Fossen3DOFParams) -> torch.Tensor:
    """Table 3 ocean disturbance tau_w [N, 3] at times t_s [N] (seconds); zero when off."""
    if not (p.disturbances and p.wave):
        return torch.zeros(t_s.shape + (3,), dtype=t_s.dtype, device=t_s.device)
    w = 0.001 * t_s
    return p.wave_gain * torch.stack(
        (torch.sin(w + 0.3 * math.pi), torch.cos(w + 0.1 * math.pi), torch.sin(w + 0.2 * math.pi)),
        dim=-1,
    )


def _coriolis_damping(
    u: torch.Tensor, v: torch.Tensor, r: torch.Tensor, p: Fossen3DOFParams
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The three components of C(nu) nu + D nu (eqs. 13 and 15)."""
    c13 = -(p.m22 * v + p.m23 * r)
    c23 = p.m11 * u
    return (
        c13 * r + p.d11 * u,
        c23 * r + p.d22 * v + p.d23 * r,
        -c13 * u - c23 * v + p.d32 * v + p.d33 * r,
    )


def _rhs(
    eta: torch.Tensor,
    nu: torch.Tensor,
    tau: torch.Tensor,
    t_s: torch.Tensor,
    p: Fossen3DOFParams,
    flows: Flows,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Eqs. 9-10 with disturbances; see fossen_rhs."""
    psi = eta[..., 2]
    u, v, r = nu.unbind(-1)
    cos, sin = torch.cos(psi), torch.sin(psi)
    # Eq. 9 plus the current: the water moves the boat, nu is the velocity relative to the water.
    (current_x, current_y), (wind_x, wind_y) = flows[0].unbind(-1), flows[1].unbind(-1)
    x_dot = cos * u - sin * v + current_x
    y_dot = sin * u + cos * v + current_y
    # Right-hand side of eq. 10: tau + tau_w + tau_wind - C(nu) nu - D nu.
    cd_u, cd_v, cd_r = _coriolis_damping(u, v, r, p)
    tau_u, tau_v, tau_r = tau.unbind(-1)
    f_u, f_v, f_r = tau_u - cd_u, tau_v - cd_v, tau_r - cd_r
    if p.disturbances and p.wave:
        wave_u, wave_v, wave_r = wave_force(t_s, p).unbind(-1)
        f_u, f_v, f_r = f_u + wave_u, f_v + wave_v, f_r + wave_r
    if p.disturbances and p.wind:
        rel_x, rel_y = wind_x - x_dot, wind_y - y_dot  # apparent wind, world frame
        rel_speed = torch.hypot(rel_x, rel_y)
        rel_bx = cos * rel_x + sin * rel_y  # R(psi)^T: the apparent wind in the body frame
        rel_by = cos * rel_y - sin * rel_x
        f_u = f_u + p.wind_drag_x * rel_speed * rel_bx
        f_v = f_v + p.wind_drag_y * rel_speed * rel_by
        f_r = f_r + p.wind_drag_n * rel_speed * rel_by
    # nu_dot = M^-1 f; M is block diagonal (surge | sway-yaw), eq. 12.
    a = inverse_mass(p)
    nu_dot = torch.stack(
        (a[0][0] * f_u, a[1][1] * f_v + a[1][2] * f_r, a[2][1] * f_v + a[2][2] * f_r), dim=-1
    )
    return torch.stack((x_dot, y_dot, r), dim=-1), nu_dot


def _time_like(t_s: torch.Tensor | float, eta: torch.Tensor) -> torch.Tensor:
    """Times as a [N] tensor in the dtype/device of ``eta``."""
    return torch.as_tensor(t_s, dtype=eta.dtype, device=eta.device).expand(eta.shape[:-1])


def fossen_rhs(
    eta: torch.Tensor,
    nu: torch.Tensor,
    tau: torch.Tensor,
    t_s: torch.Tensor | float,
    p: Fossen3DOFParams,
    flows: Flows | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Time derivatives (eta_dot, nu_dot), each [N, 3], of eqs. 9-10 with disturbances;
    ``flows``: per-boat current and wind (default: the fixed ones of ``p``)."""
    flows = fixed_flows(p, eta) if flows is None else _flows_like(flows, eta)
    return _rhs(eta, nu, tau, _time_like(t_s, eta), p, flows)


def _flows_like(flows: Flows, like: torch.Tensor) -> Flows:
    """``flows`` in the dtype and device of ``like``."""
    return tuple(f.to(like.device, like.dtype).expand(like.shape[0], 2) for f in flows)


def heading_surge_controller(
    nu: torch.Tensor,
    psi: torch.Tensor,
    heading_ref: torch.Tensor,
    surge_ref_mps: torch.Tensor,
    p: Fossen3DOFParams,
) -> torch.Tensor:
    """Surge P + feed-forward and heading PD controller; returns tau [N, 3] with tau_v = 0."""
    u, v, r = nu.unbind(-1)
    tau_u = p.d11 * surge_ref_mps + p.m11 * p.kp_surge * (surge_ref_mps - u)
    error = wrap_angle(heading_ref - psi)
    r_dot_wanted = p.kp_heading * error - p.kd_heading * r
    if p.yaw_compensation:
        # tau_r such that r_dot = r_dot_wanted under the undisturbed model with tau_v = 0:
        # r_dot = a21 f_v + a22 (tau_r + f_r), where f = -(C(nu) nu + D nu).
        a = inverse_mass(p)
        _, cd_v, cd_r = _coriolis_damping(u, v, r, p)
        tau_r = (r_dot_wanted + a[2][1] * cd_v) / a[2][2] + cd_r
    else:
        tau_r = p.m33 * r_dot_wanted
    tau_u = tau_u.clamp(-p.tau_u_max, p.tau_u_max)
    tau_r = tau_r.clamp(-p.tau_r_max, p.tau_r_max)
    return torch.stack((tau_u, torch.zeros_like(tau_u), tau_r), dim=-1)


def fossen_step_to_refs(
    eta: torch.Tensor,
    nu: torch.Tensor,
    t_s: torch.Tensor | float,
    heading_ref: torch.Tensor,
    surge_ref_mps: torch.Tensor,
    p: Fossen3DOFParams,
    flows: Flows | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Track fixed references for dt_s seconds; returns (eta, nu, t_s [N], travelled_m [N]).
    ``flows``: per-boat current and wind (default: the fixed ones of ``p``)."""
    h = p.dt_s / p.n_substeps
    t = _time_like(t_s, eta)
    travelled = torch.zeros_like(t)
    f = fixed_flows(p, eta) if flows is None else _flows_like(flows, eta)
    for _ in range(p.n_substeps):
        tau = heading_surge_controller(nu, eta[..., 2], heading_ref, surge_ref_mps, p)  # ZOH
        k1e, k1n = _rhs(eta, nu, tau, t, p, f)
        k2e, k2n = _rhs(eta + 0.5 * h * k1e, nu + 0.5 * h * k1n, tau, t + 0.5 * h, p, f)
        k3e, k3n = _rhs(eta + 0.5 * h * k2e, nu + 0.5 * h * k2n, tau, t + 0.5 * h, p, f)
        k4e, k4n = _rhs(eta + h * k3e, nu + h * k3n, tau, t + h, p, f)
        new_eta = eta + h / 6.0 * (k1e + 2.0 * k2e + 2.0 * k3e + k4e)
        nu = nu + h / 6.0 * (k1n + 2.0 * k2n + 2.0 * k3n + k4n)
        travelled = travelled + torch.linalg.vector_norm(new_eta[..., :2] - eta[..., :2], dim=-1)
        eta = torch.cat((new_eta[..., :2], wrap_angle(new_eta[..., 2:])), dim=-1)
        t = t + h
    return eta, nu, t, travelled


StepToRefs = Callable[..., tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]]


def fossen_step(
    eta: torch.Tensor,
    nu: torch.Tensor,
    t_s: torch.Tensor | float,
    steer: torch.Tensor,
    speed: torch.Tensor | None,
    p: Fossen3DOFParams,
    integrate: StepToRefs = fossen_step_to_refs,
    flows: Flows | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """One env step from a (steer, speed) action in [-1, 1]; returns (eta, nu, t_s, travelled_m).
    ``integrate``: this module's tensor loop, or ``fossen_compiled``'s machine-code one;
    ``flows``: per-boat current and wind (default: the fixed ones of ``p``)."""
    heading_ref = eta[..., 2] + steer.clamp(-1.0, 1.0) * math.radians(p.max_turn_deg)
    if speed is None:
        surge_ref = torch.full_like(heading_ref, p.u_max_mps)
    else:
        surge_ref = p.u_max_mps * speed_fraction(speed, p.min_speed_fraction)
    return integrate(eta, nu, t_s, heading_ref, surge_ref, p, flows)

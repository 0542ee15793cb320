"""The batched USV environment: N boats, each on its own map, stepped with tensor ops only.

The env keeps the state and writes raw keys (positions in cells, headings in radians, ranges in
cells, counters); one step is the pure functions of :mod:`usv_rl.step`. The observation (the
paper's 19-D and, by default, the previous step's turn sign) is built from the raw keys by
:class:`usv_rl.transforms.USVObservation`, and :func:`make_env` wraps both, with TorchRL's step
counter (truncation after ``max_steps``), init tracker and reward sum, into the env the learners
and the evaluation use. One concept, the TorchRL env (state, specs, resets, the step's
bookkeeping): about 400 lines.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import (
    Compose,
    EnvBase,
    InitTracker,
    RewardSum,
    StepCounter,
    Transform,
    TransformedEnv,
)

from usv_rl.colreg import in_domain
from usv_rl.dynamics import (
    Fossen3DOFParams,
    Integrator,
    KinematicParams,
    draws_flows,
    fixed_flows,
    flow_velocities,
    fossen_step,
    fossen_step_to_refs,
    wrap_angle,
)
from usv_rl.errors import UsvConfigError
from usv_rl.fields import as_schema, check_fields, ranged
from usv_rl.fossen_compiled import fossen_step_to_refs_compiled
from usv_rl.geometry import (
    beam_lines,
    beam_minima,
    beam_offset_rad,
    points_in_rects,
    rects_by_side,
)
from usv_rl.map_config import Resample, map_pool
from usv_rl.maps import Map, stack_obstacles
from usv_rl.rewards import REWARD_TERMS, DistanceMeasure, RewardConfig, YawReference
from usv_rl.routes import route_tables
from usv_rl.shield import shielded_steer
from usv_rl.staggered_start import StaggeredStart
from usv_rl.step import make_step_functions
from usv_rl.traffic import (
    Ships,
    TrafficConfig,
    TrafficMode,
    advance,
    beam_radial_speeds,
    beam_ship_hits,
    follow_routes,
    give_way_turns,
    imazu_ships,
    nearest_ships,
    random_ships,
    route_waypoints,
)
from usv_rl.transforms import ObservationComponent, USVObservation

# Steering commands of the paper's discrete action set (section 3.1), as fractions of 30 deg.
DISCRETE5_STEER = (-1.0, -0.5, 0.0, 0.5, 1.0)


class Dynamics(StrEnum):
    """The motion model."""

    kinematic = "kinematic"  # the paper's step: turn by steer * 30 deg, advance 5 cells
    fossen3dof = "fossen3dof"  # eqs. (9)-(15), Table 3, with the heading/surge controller


class ActionSpace(StrEnum):
    """What an action is."""

    continuous = "continuous"  # (steer, speed) in [-1, 1]^2
    discrete5 = "discrete5"  # the paper's 5 steering commands, an index


class Collision(StrEnum):
    """What a collision does."""

    block = "block"  # the paper: the move is undone and penalised, the episode goes on
    terminate = "terminate"  # the episode ends


@dataclass
class EnvConfig:
    """Motion model, sensor, episode and metric settings (``conf/env/*.yaml``)."""

    dynamics: Dynamics = Dynamics.kinematic
    kinematic: KinematicParams = field(default_factory=KinematicParams)
    fossen: Fossen3DOFParams = field(default_factory=Fossen3DOFParams)
    action_space: ActionSpace = ActionSpace.continuous
    speed_control: bool = False  # false: the speed command is ignored, every step at full speed
    n_rays: int = ranged(16, ge=1)
    # 1: each beam is one ray (the paper). k > 1: each beam reads the least range of k rays
    # spread evenly across its 360/n_rays degrees, so an obstacle between two beams is seen.
    rays_per_beam: int = ranged(1, ge=1)
    max_range_cells: float = ranged(60.0, gt=0)
    goal_radius_cells: float = ranged(5.0, ge=0)
    max_steps: int = ranged(500, ge=1)
    collision: Collision = Collision.block
    turn_threshold_deg: float = ranged(10.0, ge=0, le=180)
    start_jitter_cells: float = ranged(0.0, ge=0)  # uniform start offset in [-j, j] per axis
    start_heading_jitter_deg: float = ranged(0.0, ge=0, le=180)  # uniform heading offset
    # Exploring starts (training only; evaluations and planners start at the map's start, see
    # at_map_starts): this fraction of episodes starts anywhere free, at least
    # start_clearance_cells from obstacles, the border and the goal, with a uniform heading.
    start_anywhere_fraction: float = ranged(0.0, ge=0, le=1)
    start_clearance_cells: float = ranged(5.0, ge=0)
    # A safety shield (not in the paper; 0: off; usv_rl.shield): before each kinematic step the
    # steering becomes, where the policy's is less safe, the closest of shield_candidates evenly
    # spaced commands (the discrete action set's five with discrete5) that keeps the boat off the
    # rectangles and the border longest over a lookahead of shield_steps moves.
    shield_steps: int = ranged(0, ge=0)
    shield_candidates: int = ranged(9, ge=2)
    compiled_sensor: bool = False  # torch.compile the ray caster (~3x faster, compiles per batch)
    compiled_step: bool = False  # torch.compile collision, goal, reward and sensing of each step
    # The paper's 19-D observation and the previous step's turn sign (20-D), on which the
    # default reward's turn-start cost depends: without it that cost is not Markov for the agent
    # (README, "The reward"); [position, yaw_to_goal, ranges] is the paper's 19-D
    # (+experiment=paper_observation). Components: usv_rl.transforms.
    observation: list[ObservationComponent] = field(
        default_factory=lambda: [
            ObservationComponent.position,
            ObservationComponent.yaw_to_goal,
            ObservationComponent.ranges,
            ObservationComponent.turn_direction,
        ]
    )

    def __post_init__(self) -> None:
        check_fields(self, "env")
        if not self.observation:
            raise UsvConfigError("env.observation: [] needs at least one component")
        if self.shield_steps > 0 and self.dynamics != Dynamics.kinematic:
            raise UsvConfigError(
                f"env.shield_steps: {self.shield_steps} needs env.dynamics=kinematic (its"
                f" lookahead moves by the paper's step), got {self.dynamics.value}"
            )


def cfg_draws_flows(env_cfg: EnvConfig) -> bool:
    """Whether the env draws each episode's current and wind (3-DOF model, ranges set)."""
    return env_cfg.dynamics == Dynamics.fossen3dof and draws_flows(env_cfg.fossen)


class USVEnv(EnvBase):
    """N boats stepping at once; one map per boat drawn from a pool of maps.

    Args:
        maps: the pool of maps (all of one size and cell size). Boat i starts on map
            ``i % len(maps)``; with ``resample=per_episode`` every reset draws a map
            uniformly from the pool.
        env_cfg, reward_cfg: :class:`EnvConfig` and :class:`RewardConfig`.
        batch_size: number of boats N.
    """

    batch_locked = True

    def __init__(
        self,
        maps: Sequence[Map],
        env_cfg: EnvConfig,
        reward_cfg: RewardConfig,
        *,
        batch_size: int = 1,
        resample: Resample = Resample.fixed,
        device: str | torch.device = "cpu",
        seed: int | None = None,
        traffic_cfg: TrafficConfig | None = None,
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([batch_size]))
        if not maps:
            raise UsvConfigError("map: the map pool is empty")
        sizes = {(tuple(m.size), float(m.cell_size_m)) for m in maps}
        if len(sizes) != 1:
            raise UsvConfigError(
                f"map: all maps of one env need one size and cell size, got {sizes}"
            )

        self.maps = list(maps)
        self.env_cfg = env_cfg
        self.reward_cfg = reward_cfg
        self.traffic_cfg = TrafficConfig() if traffic_cfg is None else traffic_cfg
        self.resample = resample
        self.n_boats = batch_size
        (width, height), self.cell_size_m = next(iter(sizes))
        self.map_size_cells = (int(width), int(height))
        self.fossen_params = env_cfg.fossen
        self.fossen_integrate = (
            fossen_step_to_refs_compiled
            if env_cfg.fossen.integrator == Integrator.compiled and self.device.type == "cpu"
            else fossen_step_to_refs
        )

        f32 = dict(dtype=torch.float32, device=self.device)
        rects, mask = stack_obstacles(self.maps)
        self._pool_rects = rects.to(self.device)
        self._pool_mask = mask.to(self.device)
        self._pool_start = torch.tensor([m.start for m in self.maps], **f32)
        self._pool_goal = torch.tensor([m.goal for m in self.maps], **f32)
        self._pool_heading = torch.tensor([m.start_heading_rad() for m in self.maps], **f32)
        self._discrete_steer = torch.tensor(DISCRETE5_STEER, **f32)
        self._pool_route: tuple[torch.Tensor, torch.Tensor] | None = None  # nodes, costs
        if (
            reward_cfg.distance_measure == DistanceMeasure.shortest_route
            or reward_cfg.yaw_reference == YawReference.route
        ):
            nodes, cost = route_tables(self.maps)
            self._pool_route = (nodes.to(self.device), cost.to(self.device))

        n = batch_size
        self.map_index = torch.arange(n, device=self.device) % len(self.maps)
        self._sides, self._padding = self._sides_of(self.map_index)
        self._goal = self._pool_goal[self.map_index]
        # Positions are kept as x and y rows [N] (contiguous): the kernels vectorise over boats.
        self._xy = tuple(self._pool_start[self.map_index].T.contiguous())
        self._ranges_now: torch.Tensor | None = None  # the last ranges returned
        self._heading = self._pool_heading[self.map_index].clone()
        self._nu = torch.zeros(n, 3, **f32)
        self._time_s = torch.zeros(n, **f32)
        # Each boat's current and wind [N, 2] (world frame, m/s): fixed, or drawn at each reset.
        zeros = torch.zeros(n, 2, **f32)
        if self.env_cfg.dynamics == Dynamics.kinematic:
            self._current_mps, self._wind_mps = zeros, zeros.clone()
        else:
            self._current_mps, self._wind_mps = fixed_flows(self.fossen_params, zeros)
        self._path_length_m = torch.zeros(n, **f32)
        self._turns = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._collisions = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._reached = torch.zeros(n, dtype=torch.bool, device=self.device)
        self._invalid_actions = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._shield_interventions = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._shield_candidates = (
            self._discrete_steer
            if env_cfg.action_space == ActionSpace.discrete5
            else torch.linspace(-1.0, 1.0, env_cfg.shield_candidates, **f32)
        )
        self._turn_direction = torch.zeros(n, **f32)  # sign of the last step's turn, 0 if none
        # Target ships (traffic.mode != none): drawn at each reset, see _reset_ships.
        self.own_speed_cells = (  # the own ship's full speed, cells per step
            env_cfg.kinematic.step_cells
            if env_cfg.dynamics == Dynamics.kinematic
            else env_cfg.fossen.u_max_mps * env_cfg.fossen.dt_s / self.cell_size_m
        )
        s_ships = self.traffic_cfg.n_ships if self.traffic_cfg.enabled else 0
        self._ships = Ships(
            torch.zeros(n, s_ships, 2, **f32),
            torch.zeros(n, s_ships, **f32),
            torch.zeros(n, s_ships, **f32),
            torch.zeros(n, s_ships, dtype=torch.bool, device=self.device),
        )
        self._ship_turned = torch.zeros(n, s_ships, dtype=torch.bool, device=self.device)
        route = self.traffic_cfg.route.legs
        legs = route if self.traffic_cfg.enabled and route > 1 else 0
        self._waypoints = torch.zeros(n, s_ships, legs, 2, **f32)  # traffic.route
        self._leg = torch.zeros(n, s_ships, dtype=torch.int64, device=self.device)
        self._separation_min = torch.full((n, s_ships), torch.inf, **f32)
        self._domain_steps = torch.zeros(n, s_ships, dtype=torch.int64, device=self.device)
        self._vessel_collisions = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._beam_speed = torch.zeros(n, env_cfg.n_rays, **f32)

        self._outcome, self._kinematic_outcome, self._sense = make_step_functions(
            reward_cfg=reward_cfg,
            kinematic_params=env_cfg.kinematic,
            block_on_collision=env_cfg.collision == Collision.block,
            turn_threshold_deg=env_cfg.turn_threshold_deg,
            goal_radius_cells=env_cfg.goal_radius_cells,
            n_rays=env_cfg.n_rays,
            rays_per_beam=env_cfg.rays_per_beam,
            max_range_cells=env_cfg.max_range_cells,
            size_cells=self.map_size_cells,
            cell_size_m=self.cell_size_m,
            ship_radius_cells=self.traffic_cfg.radius_cells,
        )
        if env_cfg.compiled_step:
            self._outcome = torch.compile(self._outcome, dynamic=False)
            self._kinematic_outcome = torch.compile(self._kinematic_outcome, dynamic=False)
        self._make_specs()
        self.rng = torch.Generator(device=self.device)
        self.set_seed(0 if seed is None else seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        n, n_rays = self.n_boats, self.env_cfg.n_rays
        f32 = dict(dtype=torch.float32, device=self.device)
        i64 = dict(dtype=torch.int64, device=self.device)
        self.observation_spec = Composite(
            position=Unbounded(shape=(n, 2), **f32),
            heading=Unbounded(shape=(n,), **f32),
            goal=Unbounded(shape=(n, 2), **f32),
            ranges=Bounded(low=0.0, high=self.env_cfg.max_range_cells, shape=(n, n_rays), **f32),
            nu=Unbounded(shape=(n, 3), **f32),
            course=Unbounded(shape=(n,), **f32),
            current_mps=Unbounded(shape=(n, 2), **f32),
            wind_mps=Unbounded(shape=(n, 2), **f32),
            map_index=Unbounded(shape=(n,), **i64),
            path_length_m=Unbounded(shape=(n,), **f32),
            turns=Unbounded(shape=(n,), **i64),
            collisions=Unbounded(shape=(n,), **i64),
            invalid_actions=Unbounded(shape=(n,), **i64),
            shield_interventions=Unbounded(shape=(n,), **i64),
            reached=Unbounded(shape=(n,), dtype=torch.bool, device=self.device),
            success=Unbounded(shape=(n,), dtype=torch.bool, device=self.device),
            turn_direction=Bounded(low=-1.0, high=1.0, shape=(n,), **f32),
            reward_terms=Composite(
                {term: Unbounded(shape=(n,), **f32) for term in REWARD_TERMS}, shape=(n,)
            ),
            shape=(n,),
            device=self.device,
        )
        s, k = self.traffic_cfg.n_ships, self.traffic_cfg.nearest_ships
        if self.traffic_cfg.enabled:
            self.observation_spec.update(
                {
                    "ship_position": Unbounded(shape=(n, s, 2), **f32),
                    "ship_course": Unbounded(shape=(n, s), **f32),
                    "ship_speed": Unbounded(shape=(n, s), **f32),
                    "ship_mask": Binary(n=s, shape=(n, s), dtype=torch.bool, device=self.device),
                    "separation_min": Unbounded(shape=(n, s), **f32),
                    "domain_steps": Unbounded(shape=(n, s), **i64),
                    "vessel_collisions": Unbounded(shape=(n,), **i64),
                }
            )
        if self._observes(ObservationComponent.beam_speed):
            self.observation_spec["beam_speed"] = Unbounded(shape=(n, n_rays), **f32)
        if self._observes(ObservationComponent.nearest_ships):
            self.observation_spec["nearest_ships"] = Unbounded(shape=(n, k, 6), **f32)
            self.observation_spec["nearest_mask"] = Binary(
                n=k, shape=(n, k), dtype=torch.bool, device=self.device
            )
        if self.env_cfg.action_space == ActionSpace.discrete5:
            self.action_spec = Categorical(
                n=len(DISCRETE5_STEER), shape=(n,), dtype=torch.int64, device=self.device
            )
        else:
            self.action_spec = Bounded(low=-1.0, high=1.0, shape=(n, 2), **f32)
        self.reward_spec = Unbounded(shape=(n, 1), **f32)
        done = dict(n=1, shape=(n, 1), dtype=torch.bool, device=self.device)
        self.full_done_spec = Composite(
            done=Binary(**done),
            terminated=Binary(**done),
            truncated=Binary(**done),
            shape=(n,),
            device=self.device,
        )

    # --------------------------------------------------------------- helpers
    @property
    def _position(self) -> torch.Tensor:
        """Positions [N, 2] in cells, from the x and y rows."""
        return torch.stack(self._xy, -1)

    def _sides_of(self, map_index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Each boat's rectangles side-major [4, K, N] and padding [K, N] (see geometry)."""
        return rects_by_side(self._pool_rects[map_index], self._pool_mask[map_index])

    def _beam_lines(self, heading: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The ray lines of every beam's rays (``env.rays_per_beam``) at ``heading`` [N]."""
        return beam_lines(heading, self.env_cfg.n_rays, self.env_cfg.rays_per_beam)

    def _ranges(self, x: torch.Tensor, y: torch.Tensor, lines: tuple) -> torch.Tensor:
        """Ranges [N, n_rays] from positions as x, y rows [N] and the heading's ray lines."""
        compiled = self.env_cfg.compiled_sensor or self.env_cfg.compiled_step
        return self._sense(x, y, lines, self._sides, compiled=compiled)

    def _observation(
        self, terms: dict[str, torch.Tensor], ranges: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        return {
            "position": self._position,
            "heading": self._heading.clone(),
            "goal": self._goal.clone(),
            "ranges": ranges,
            "nu": self._nu.clone(),
            "course": self._course(),
            "current_mps": self._current_mps.clone(),
            "wind_mps": self._wind_mps.clone(),
            "map_index": self.map_index.clone(),
            "path_length_m": self._path_length_m.clone(),
            "turns": self._turns.clone(),
            "collisions": self._collisions.clone(),
            "reached": self._reached.clone(),
            "success": self._reached & (self._collisions == 0),
            "invalid_actions": self._invalid_actions.clone(),
            "shield_interventions": self._shield_interventions.clone(),
            "turn_direction": self._turn_direction.clone(),
            "reward_terms": terms,
            **(self._traffic_observation() if self.traffic_cfg.enabled else {}),
        }

    def _observes(self, component: ObservationComponent) -> bool:
        """Whether the observation has a component (the traffic ones are only computed then)."""
        return self.traffic_cfg.enabled and component in self.env_cfg.observation

    def _traffic_observation(self) -> dict[str, torch.Tensor]:
        ships = self._ships
        out = {
            "ship_position": ships.position.clone(),
            "ship_course": ships.course_rad.clone(),
            "ship_speed": ships.speed.clone(),
            "ship_mask": ships.mask.clone(),
            "separation_min": self._separation_min.clone(),
            "domain_steps": self._domain_steps.clone(),
            "vessel_collisions": self._vessel_collisions.clone(),
        }
        if self._observes(ObservationComponent.beam_speed):
            out["beam_speed"] = self._beam_speed.clone()
        if self._observes(ObservationComponent.nearest_ships):
            out["nearest_ships"], out["nearest_mask"] = nearest_ships(
                self._position,
                self._heading,
                self._own_velocity(),
                ships,
                self.traffic_cfg.nearest_ships,
                self.traffic_cfg.risk_horizon_steps,
            )
        return out

    def _own_velocity(self) -> torch.Tensor:
        """The own ship's velocity [N, 2] (cells per step) as the target ships' rules read it:
        full speed along the course over ground."""
        course = self._course()
        return self.own_speed_cells * torch.stack([course.cos(), course.sin()], dim=-1)

    def _course(self) -> torch.Tensor:
        """Course over ground [N] (radians): the direction of the ground velocity R(psi) (u, v)
        + current of the 3-DOF model; the heading where the boat is (nearly) still, and always
        in the kinematic model, which moves along its heading."""
        if self.env_cfg.dynamics == Dynamics.kinematic:
            return self._heading.clone()
        cos, sin = self._heading.cos(), self._heading.sin()
        u, v = self._nu[:, 0], self._nu[:, 1]
        ground_x = cos * u - sin * v + self._current_mps[:, 0]
        ground_y = sin * u + cos * v + self._current_mps[:, 1]
        moving = torch.hypot(ground_x, ground_y) > 1e-6
        return torch.where(moving, torch.atan2(ground_y, ground_x), self._heading)

    def _steer_speed(
        self, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """Steering [N] and speed [N] commands (speed None: full speed, no speed control), and
        which actions were invalid [N]. A non-finite action is the zero command (straight on;
        with speed control, half way between the slowest and the full speed); a discrete index
        outside 0..4 is an error."""
        if self.env_cfg.action_space == ActionSpace.discrete5:
            action = action.reshape(-1)
            if action.is_floating_point():
                invalid = ~torch.isfinite(action)
                action = torch.where(invalid, DISCRETE5_STEER.index(0.0), action)
            else:
                invalid = torch.zeros_like(action, dtype=torch.bool)
            index = action.long()
            outside = (index < 0) | (index >= len(DISCRETE5_STEER)) | (index != action)
            if bool(outside.any()):
                raise ValueError(
                    f"action: {action[outside].tolist()} not in 0..{len(DISCRETE5_STEER) - 1}"
                    " (env.action_space=discrete5 takes the index of a steering command)"
                )
            return self._discrete_steer[index], None, invalid
        action = action.to(torch.float32)
        invalid = ~torch.isfinite(action).all(dim=-1)
        action = torch.where(invalid[:, None], 0.0, action).clamp(-1.0, 1.0)
        return action[..., 0], action[..., 1] if self.env_cfg.speed_control else None, invalid

    # ----------------------------------------------------------------- reset
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.n_boats
        if tensordict is not None and "_reset" in tensordict.keys():  # noqa: SIM118
            reset = tensordict["_reset"].reshape(n)
        else:
            reset = torch.ones(n, dtype=torch.bool, device=self.device)

        # A partial reset recomputes the rectangles and ranges of the reset boats only.
        partial = self._ranges_now is not None and not bool(reset.all())
        index = reset.nonzero().squeeze(-1) if partial else None
        if self.resample == Resample.per_episode:
            drawn = torch.randint(len(self.maps), (n,), generator=self.rng, device=self.device)
            self.map_index = torch.where(reset, drawn, self.map_index)
            if partial:
                sides, padding = self._sides_of(self.map_index[index])
                self._sides = self._sides.index_copy(-1, index, sides)
                self._padding = self._padding.index_copy(-1, index, padding)
            else:
                self._sides, self._padding = self._sides_of(self.map_index)
            self._goal = self._pool_goal[self.map_index]

        def merge(fresh: torch.Tensor, current: torch.Tensor) -> torch.Tensor:
            mask = reset.reshape(n, *([1] * (current.ndim - 1)))
            return torch.where(mask, fresh, current)

        start = self._pool_start[self.map_index]
        heading = self._pool_heading[self.map_index]
        if self.env_cfg.start_jitter_cells > 0:
            noise = torch.rand(n, 2, generator=self.rng, device=self.device) * 2 - 1
            start = start + noise * self.env_cfg.start_jitter_cells
        if self.env_cfg.start_heading_jitter_deg > 0:
            noise = torch.rand(n, generator=self.rng, device=self.device) * 2 - 1
            heading = heading + noise * math.radians(self.env_cfg.start_heading_jitter_deg)
        if self.env_cfg.start_anywhere_fraction > 0:
            start, heading = self._anywhere_starts(start, heading)
        self._xy = tuple(merge(start, self._position).T.contiguous())
        self._heading = merge(wrap_angle(heading), self._heading)
        self._nu = merge(torch.zeros_like(self._nu), self._nu)
        self._time_s = merge(torch.zeros_like(self._time_s), self._time_s)
        if cfg_draws_flows(self.env_cfg):
            current, wind = flow_velocities(self.fossen_params, n, self.rng, self.device)
            self._current_mps = merge(current.to(torch.float32), self._current_mps)
            self._wind_mps = merge(wind.to(torch.float32), self._wind_mps)
        self._path_length_m = merge(torch.zeros_like(self._path_length_m), self._path_length_m)
        self._turns = merge(torch.zeros_like(self._turns), self._turns)
        self._collisions = merge(torch.zeros_like(self._collisions), self._collisions)
        self._reached = merge(torch.zeros_like(self._reached), self._reached)
        self._invalid_actions = merge(
            torch.zeros_like(self._invalid_actions), self._invalid_actions
        )
        self._turn_direction = merge(torch.zeros_like(self._turn_direction), self._turn_direction)
        self._shield_interventions = merge(
            torch.zeros_like(self._shield_interventions), self._shield_interventions
        )

        zeros = torch.zeros(n, dtype=torch.float32, device=self.device)
        terms = TensorDict({term: zeros.clone() for term in REWARD_TERMS}, batch_size=[n])
        if partial:
            x, y = self._xy[0][index], self._xy[1][index]
            lines = self._beam_lines(self._heading[index])
            fresh = self._sense(x, y, lines, self._sides[..., index])
            ranges = self._ranges_now.index_copy(0, index, fresh)
        else:
            ranges = self._ranges(*self._xy, self._beam_lines(self._heading))
        self._ranges_now = ranges  # the rectangles' ranges: the ships' are added on each call
        if self.traffic_cfg.enabled:
            self._reset_ships(reset)
            ranges = self._with_ships(ranges)
        out = TensorDict(self._observation(terms, ranges), batch_size=[n], device=self.device)
        done = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        out.update({"done": done, "terminated": done.clone(), "truncated": done.clone()})
        return out

    def _anywhere_starts(
        self, start: torch.Tensor, heading: torch.Tensor, candidates: int = 32
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``env.start_anywhere_fraction`` of the boats [N] moved to a uniform free position
        (the first of ``candidates`` draws clear of obstacles, border and goal by
        ``env.start_clearance_cells``; none clear: the map's start) with a uniform heading."""
        n, c = start.shape[0], self.env_cfg.start_clearance_cells
        width, height = self.map_size_cells
        gen, dev = self.rng, self.device
        low = torch.tensor([c, c], device=dev)
        span = torch.tensor([width - 2 * c, height - 2 * c], device=dev).clamp(min=0)
        points = low + torch.rand(n, candidates, 2, generator=gen, device=dev) * span
        rects = self._pool_rects[self.map_index][:, None]  # [N, 1, R, 4]: for every candidate
        mask = self._pool_mask[self.map_index][:, None]
        inside = points_in_rects(points, rects, mask, inflate=c)  # [N, K]
        near_goal = (points - self._goal[:, None]).norm(dim=-1) < c + self.env_cfg.goal_radius_cells
        free = ~(inside | near_goal)
        first = free.to(torch.int8).argmax(-1)  # the first free candidate (0 if none)
        chosen = points[torch.arange(n, device=dev), first]
        moved = free.any(-1) & (
            torch.rand(n, generator=gen, device=dev) < self.env_cfg.start_anywhere_fraction
        )
        drawn_heading = (torch.rand(n, generator=gen, device=dev) * 2 - 1) * math.pi
        return (
            torch.where(moved[:, None], chosen, start),
            torch.where(moved, drawn_heading, heading),
        )

    def _reset_ships(self, reset: torch.Tensor) -> None:
        """Fresh target ships for the boats of ``reset`` [N], laid out from their starts along
        the bearing to their goals (the course the own ship means to steer; a jittered start
        heading does not turn the encounter away from its track)."""
        cfg = self.traffic_cfg
        to_goal = self._goal - self._position
        course = torch.atan2(to_goal[:, 1], to_goal[:, 0])
        rng = self.rng  # per_episode maps: a new encounter too; fixed ones: each boat its own
        if self.resample == Resample.fixed:
            rng = torch.Generator(device=self.device).manual_seed(self._encounter_seed)
        if cfg.mode == TrafficMode.imazu:
            fresh = imazu_ships(
                cfg.case,
                self._position,
                course,
                self.own_speed_cells,
                cfg.n_ships,
                cfg.own_distance_cells,
            )
        elif self.resample == Resample.fixed:  # every boat's draw, the same at every reset
            fresh, _ = random_ships(cfg, self._position, course, self.own_speed_cells, rng)
        else:  # draws for the boats that reset only
            rows = reset.nonzero().squeeze(-1)
            some, _ = random_ships(
                cfg, self._position[rows], course[rows], self.own_speed_cells, rng
            )
            fresh = self._ships.index_copy(rows, some)
        row = reset[:, None]
        if cfg.route.legs > 1:
            points = route_waypoints(fresh, cfg.route, rng).to(torch.float32)
            self._waypoints = torch.where(row[..., None, None], points, self._waypoints)
            self._leg = torch.where(row, 0, self._leg)
        self._ships = self._ships.where(reset, fresh)
        self._ship_turned = self._ship_turned & ~row
        self._separation_min = torch.where(row, torch.inf, self._separation_min)
        self._domain_steps = torch.where(row, 0, self._domain_steps)
        self._vessel_collisions = torch.where(reset, 0, self._vessel_collisions)
        distance = torch.linalg.vector_norm(self._ships.position - self._position[:, None], dim=-1)
        self._separation_min = torch.where(
            self._ships.mask, torch.minimum(self._separation_min, distance), torch.inf
        )

    def _with_ships(self, ranges: torch.Tensor) -> torch.Tensor:
        """The rectangles' ``ranges`` [N, R] with the target ships in them; sets the radial
        speed of what each beam hit."""
        ships = self._ships
        n_rays, per_beam = self.env_cfg.n_rays, self.env_cfg.rays_per_beam
        to_ships, index = beam_ship_hits(
            self._position,
            self._heading - beam_offset_rad(n_rays, per_beam),  # as beam_lines
            ships.position,
            self.traffic_cfg.radius_cells,
            ships.mask,
            n_rays * per_beam,
            self.env_cfg.max_range_cells,
        )
        to_ships, index = beam_minima(to_ships, per_beam, index)
        if self._observes(ObservationComponent.beam_speed):
            index = torch.where(to_ships < ranges, index, -1)
            self._beam_speed = beam_radial_speeds(
                self._heading, ships.velocity(), index, self.env_cfg.n_rays
            )
        return torch.minimum(ranges, to_ships)

    def _move_ships(self) -> tuple[torch.Tensor, torch.Tensor] | tuple[None, None]:
        """Advance the target ships one step (turning first those that give way); their
        positions before and after, or (None, None) without traffic."""
        if not self.traffic_cfg.enabled:
            return None, None
        ships = self._ships
        if self.traffic_cfg.give_way.enabled:
            ships.course_rad, self._ship_turned = give_way_turns(
                ships, self._ship_turned, self._position, self._own_velocity(), self.traffic_cfg
            )
        before = ships.position
        if self.traffic_cfg.route.legs > 1:
            moved, ships.course_rad, self._leg = follow_routes(ships, self._waypoints, self._leg)
        else:
            moved = advance(before, ships.course_rad, ships.speed)
        after = torch.where(ships.mask[..., None], moved, before)
        ships.position = after
        return before, after

    def _score_ships(self, separation: torch.Tensor, ship_hit: torch.Tensor) -> None:
        """Episode counters of the traffic: least separation, ship-domain steps, vessel
        collisions."""
        self._separation_min = torch.minimum(self._separation_min, separation)
        n, s = self._ships.mask.shape
        inside = in_domain(
            self._position[:, None, :].expand(n, s, 2).reshape(-1, 2),
            self._heading[:, None].expand(n, s).reshape(-1),
            self._ships.position.reshape(-1, 2),
            self.traffic_cfg.domain,
        ).reshape(n, s)
        self._domain_steps = self._domain_steps + (inside & self._ships.mask).long()
        self._vessel_collisions = self._vessel_collisions + ship_hit.long()

    # ------------------------------------------------------------------ step
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg = self.env_cfg
        steer, speed, invalid = self._steer_speed(tensordict["action"])
        self._invalid_actions = self._invalid_actions + invalid.long()
        x0, y0 = self._xy
        ship0, ship1 = self._move_ships()
        rest = (
            self._goal, self._sides, self._padding, self._turn_direction,
            self._path_length_m, self._turns, self._collisions, self._reached,
        )  # fmt: skip
        if ship0 is not None:
            rest = (*rest, ship0, ship1, self._ships.mask)
        route = None
        if self._pool_route is not None:
            route = tuple(table[self.map_index] for table in self._pool_route)
        if cfg.dynamics == Dynamics.kinematic:
            overridden = None
            if cfg.shield_steps > 0:
                steer, overridden = self._shielded(steer, speed)
            new = self._kinematic_outcome(
                x0, y0, self._heading, steer, speed, *rest,
                route=route, shield_override=overridden,
            )  # fmt: skip
        else:
            eta = torch.cat([self._position * self.cell_size_m, self._heading[:, None]], dim=-1)
            new_eta, nu, self._time_s, travelled_m = fossen_step(
                eta, self._nu, self._time_s, steer, speed, self.fossen_params,
                self.fossen_integrate, (self._current_mps, self._wind_mps),
            )  # fmt: skip
            x1, y1 = (new_eta[:, :2] / self.cell_size_m).T.contiguous()
            new_heading = wrap_angle(new_eta[:, 2])
            heading_change = wrap_angle(new_heading - self._heading)
            new = self._outcome(
                x0, y0, x1, y1, new_heading, heading_change, travelled_m, *rest, route=route
            )
            if cfg.collision == Collision.block:
                nu = torch.where(new["collided"][:, None], torch.zeros_like(nu), nu)
            self._nu = nu
        self._xy = (new["x"], new["y"])
        self._heading = new["heading"]
        self._turn_direction = new["turn_direction"]
        self._path_length_m, self._turns = new["path_length_m"], new["turns"]
        self._collisions, self._reached = new["collisions"], new["reached_goal"]
        ranges = self._ranges_now = self._ranges(new["x"], new["y"], new["lines"])
        if ship0 is not None:
            self._score_ships(new["separation"], new["ship_hit"])
            ranges = self._with_ships(ranges)

        n = self.n_boats
        out = TensorDict(
            self._observation(TensorDict(new["terms"], batch_size=[n]), ranges),
            batch_size=[n],
            device=self.device,
        )
        terminated = new["terminated"][:, None]
        out.update(
            {
                "reward": new["reward"][:, None],
                "done": terminated.clone(),
                "terminated": terminated,
                "truncated": torch.zeros_like(terminated),
            }
        )
        return out

    def _shielded(
        self, steer: torch.Tensor, speed: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The steering the shield lets each boat sail (``env.shield_steps``), and where it
        changed the policy's, counted."""
        steer, intervened = shielded_steer(
            self._position, self._heading, steer, speed,
            params=self.env_cfg.kinematic, candidates=self._shield_candidates, goal=self._goal,
            goal_radius_cells=self.env_cfg.goal_radius_cells, sides=self._sides,
            padding=self._padding, size_cells=self.map_size_cells,
            horizon_steps=self.env_cfg.shield_steps,
        )  # fmt: skip
        self._shield_interventions = self._shield_interventions + intervened.long()
        return steer, intervened

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.rng.manual_seed(int(seed))
            self._encounter_seed = int(seed)  # the random encounters of map.resample=fixed


def at_map_starts(cfg: Any) -> Any:
    """``cfg`` for sailing maps as they are: every episode at its map's start, on a fixed map
    (no exploring starts, no per-episode map draw): evaluations and planners sail this way."""
    fixed = {"env": {"start_anywhere_fraction": 0.0}, "map": {"resample": "fixed"}}
    return OmegaConf.merge(cfg, fixed)


def make_env(
    cfg: Any,
    batch_size: int = 1,
    device: str | torch.device | None = None,
    seed: int | None = None,
    maps: Sequence[Map] | None = None,
    staggered_start: bool = False,
) -> TransformedEnv:
    """The batched USV env of a composed config, with its observation, step-counter, init and
    reward-sum transforms, on ``device`` (default ``cfg.device``).

    ``maps`` overrides the map pool built from ``cfg.map`` (for evaluation on held-out maps);
    ``seed`` (default ``cfg.seed``) seeds the env's generator (resets, jitter, map draws);
    ``staggered_start`` draws each boat's first truncation step (training envs of
    ``algo.staggered_start``; :mod:`usv_rl.staggered_start`).
    """
    env_cfg = as_schema(cfg.env, EnvConfig, "env")
    reward_cfg = as_schema(cfg.reward, RewardConfig, "reward")
    seed = cfg.seed if seed is None else seed
    # a config saved before traffic existed has none
    traffic_cfg = as_schema(cfg.traffic, TrafficConfig, "traffic") if "traffic" in cfg else None
    ship_parts = {"beam_speed", "nearest_ships"} & set(env_cfg.observation)
    if ship_parts and (traffic_cfg is None or not traffic_cfg.enabled):
        raise UsvConfigError(
            f"env.observation: {sorted(ship_parts)} need target ships (traffic=random or"
            " +scenario=imazu_NN), but traffic.mode is none"
        )
    if maps is None:
        maps = map_pool(cfg.map, cfg.map.pool_size, cfg.map.seed)
    base = USVEnv(
        maps,
        env_cfg,
        reward_cfg,
        batch_size=batch_size,
        resample=cfg.map.resample,
        device=cfg.device if device is None else device,
        seed=seed,
        traffic_cfg=traffic_cfg,
    )
    observation = USVObservation(
        base.map_size_cells,
        env_cfg.max_range_cells,
        env_cfg.n_rays,
        components=env_cfg.observation,
        velocity_scale_mps=env_cfg.fossen.u_max_mps,
        compiled=env_cfg.compiled_step,
        ship_speed_scale_cells=base.own_speed_cells,
        nearest_ships=base.traffic_cfg.nearest_ships,
    )
    counting: list[Transform] = [StepCounter(max_steps=env_cfg.max_steps)]
    if staggered_start:  # after the counter, whose first count it overwrites
        counting.append(StaggeredStart(env_cfg.max_steps, seed=seed))
    return TransformedEnv(base, Compose(observation, *counting, InitTracker(), RewardSum()))


def worker_env_factories(
    cfg: Any,
    batch_size: int,
    workers: int,
    seed: int | None = None,
    staggered_start: bool = False,
) -> list[Callable[[], TransformedEnv]]:
    """``workers`` picklable factories of ``batch_size / workers`` boats each, for collector
    processes: together they start as one env of ``batch_size`` boats does (worker ``k``'s
    boat ``j`` sails boat ``k * batch_size / workers + j``'s map), worker ``k`` seeded
    ``seed * workers + k`` (default seed ``cfg.seed``), so that the runs of a seed sweep never
    share a worker's random stream."""
    if batch_size % workers:
        raise UsvConfigError(f"algo.collector_workers: {workers} does not divide {batch_size}")
    boats = batch_size // workers
    maps = map_pool(cfg.map, cfg.map.pool_size, cfg.map.seed)
    plain = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True, enum_to_str=True))
    first = cfg.seed if seed is None else seed
    factories = []
    for k in range(workers):
        shift = (k * boats) % len(maps)
        rotated = maps[shift:] + maps[:shift]
        factories.append(
            functools.partial(
                make_env,
                plain,
                batch_size=boats,
                seed=first * workers + k,
                maps=rotated,
                staggered_start=staggered_start,
            )
        )
    return factories

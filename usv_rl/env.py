"""The batched USV environment: N boats, each on its own map, stepped with tensor ops only.

The env writes raw keys (positions in cells, headings in radians, ranges in cells, counters);
the 19-D observation of the paper is built from them by :class:`usv_rl.transforms.USVObservation`.
Truncation after ``max_steps`` comes from TorchRL's ``StepCounter`` in :func:`usv_rl.make_env`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from usv_rl.dynamics import (
    Fossen3DOFParams,
    KinematicParams,
    fossen_step,
    kinematic_step,
    wrap_angle,
)
from usv_rl.errors import UsvConfigError
from usv_rl.geometry import (
    ranges_from_lines,
    ranges_from_lines_compiled,
    ray_lines,
    rects_by_side,
    segment_hits_sides,
    segment_point_distance,
)
from usv_rl.maps import Map, stack_obstacles
from usv_rl.rewards import REWARD_TERMS, RewardConfig, reward_terms

# Steering commands of the paper's discrete action set (section 3.1), as fractions of 30 deg.
DISCRETE5_STEER = (-1.0, -0.5, 0.0, 0.5, 1.0)


@dataclass
class EnvConfig:
    """Motion model, sensor, episode and metric settings (``conf/env/*.yaml``)."""

    dynamics: str = "kinematic"  # kinematic | fossen3dof
    kinematic: KinematicParams = field(default_factory=KinematicParams)
    fossen: Fossen3DOFParams = field(default_factory=Fossen3DOFParams)
    action_space: str = "continuous"  # continuous (steer, speed in [-1, 1]) | discrete5
    speed_control: bool = False  # false: the speed command is ignored, every step at full speed
    n_rays: int = 16
    max_range_cells: float = 60.0
    goal_radius_cells: float = 5.0
    max_steps: int = 500
    collision: str = "block"  # block (paper: the move is undone and penalised) | terminate
    turn_threshold_deg: float = 10.0
    start_jitter_cells: float = 0.0  # uniform start offset in [-j, j] per axis at each reset
    start_heading_jitter_deg: float = 0.0  # uniform start heading offset in [-j, j]
    compiled_sensor: bool = False  # torch.compile the ray caster (~3x faster, compiles per batch)
    compiled_step: bool = False  # torch.compile collision, goal, reward and sensing of each step
    observation: list[str] = field(default_factory=lambda: ["position", "yaw_to_goal", "ranges"])


def _check_choice(where: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise UsvConfigError(f"{where}: {value!r} is not one of {', '.join(choices)}")


def make_step_functions(
    env_cfg: EnvConfig,
    reward_cfg: RewardConfig,
    kinematic_params: KinematicParams,
    cell_size_m: float,
    size_cells: Sequence[int],
) -> tuple[Callable, Callable, Callable]:
    """The pure-tensor parts of a step, as closures over the configs.

    ``outcome`` takes a move already made (the 3-DOF model) and finds collision, goal, reward
    terms, turns, the updated episode counters and the new heading's ray lines;
    ``kinematic_outcome`` makes the paper's kinematic move first, then does the same; ``sense``
    casts the rays from the final positions (the eager blocked kernel, or compiled with a
    fallback to it). Positions come as separate x and y rows [N] (contiguous), rectangles as
    :func:`usv_rl.geometry.rects_by_side` sides, so that they compile (``env.compiled_step``)
    to loops that vectorise over boats. Moving and sensing are two graphs on purpose: the ray
    kernel must read the lines and positions as finished buffers; fused into one graph,
    inductor would recompute them inside its loop over rectangles.
    """
    block = env_cfg.collision == "block"
    terminate_on_collision = env_cfg.collision == "terminate"
    turn_threshold_rad = math.radians(env_cfg.turn_threshold_deg)
    width, height = float(size_cells[0]), float(size_cells[1])
    n_rays, max_range = env_cfg.n_rays, float(env_cfg.max_range_cells)
    step_cells = float(kinematic_params.step_cells)

    def outcome(x0, y0, x1, y1, new_heading, heading_change, travelled_m, goal, sides, padding,
                last_turn_direction, path_length_m, turns, collisions, success):  # fmt: skip
        outside = (x1 < 0) | (y1 < 0) | (x1 > width) | (y1 > height)
        collided = outside | segment_hits_sides(x0, y0, x1, y1, sides, padding)
        if block:  # the move is undone; the heading change stays
            x1, y1 = torch.where(collided, x0, x1), torch.where(collided, y0, y1)
            travelled_m = torch.where(collided, torch.zeros_like(travelled_m), travelled_m)
        position, new_position = torch.stack((x0, y0), -1), torch.stack((x1, y1), -1)
        reached = (
            segment_point_distance(position, new_position, goal) <= env_cfg.goal_radius_cells
        ) & ~collided
        # Turns: consecutive turning steps in one direction count as one turn.
        turning = heading_change.abs() >= turn_threshold_rad
        direction = torch.where(turning, torch.sign(heading_change), torch.zeros_like(x1))
        new_turn = turning & (direction != last_turn_direction)
        to_goal = goal - new_position
        yaw_to_goal = wrap_angle(torch.atan2(to_goal[:, 1], to_goal[:, 0]) - new_heading)
        terms = reward_terms(
            reward_cfg,
            reached=reached,
            collided=collided,
            distance_before=(goal - position).norm(dim=-1),
            distance_after=to_goal.norm(dim=-1),
            yaw_to_goal=yaw_to_goal,
            heading_change=heading_change,
            turning=turning,
            new_turn=new_turn,
            step_cells=step_cells,
        )
        terminated = reached | collided if terminate_on_collision else reached
        return {
            "x": x1,
            "y": y1,
            "heading": new_heading,
            "collided": collided,
            "terminated": terminated,
            "terms": terms,
            "reward": torch.stack(list(terms.values()), dim=0).sum(0),
            "turn_direction": direction,
            "path_length_m": path_length_m + travelled_m,
            "turns": turns + new_turn.long(),
            "collisions": collisions + collided.long(),
            "success": success | reached,
            "lines": ray_lines(new_heading, n_rays),
        }

    def kinematic_outcome(x0, y0, heading, steer, speed, *rest):
        position = torch.stack((x0, y0), -1)
        new_position, new_heading, heading_change = kinematic_step(
            position, heading, steer, speed, kinematic_params
        )
        travelled_m = (new_position - position).norm(dim=-1) * cell_size_m
        x1, y1 = new_position[:, 0], new_position[:, 1]
        return outcome(x0, y0, x1, y1, new_heading, heading_change, travelled_m, *rest)

    def sense(x, y, lines, sides, compiled: bool = False):
        args = (x, y, *lines, sides, width, height, n_rays % 2 == 0, max_range)
        if compiled:
            ranges = ranges_from_lines_compiled(*args)
            if ranges is not None:  # None: compiling failed, use the eager kernel
                return ranges
        return ranges_from_lines(*args, blocked=True)

    return outcome, kinematic_outcome, sense


class USVEnv(EnvBase):
    """N boats stepping at once; one map per boat drawn from a pool of maps.

    Args:
        maps: the pool of maps (all of one size and cell size). Boat i starts on map
            ``i % len(maps)``; with ``resample="per_episode"`` every reset draws a map
            uniformly from the pool.
        env_cfg, reward_cfg: :class:`EnvConfig` and :class:`RewardConfig` (or DictConfigs).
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
        resample: str = "fixed",
        device: str | torch.device = "cpu",
        seed: int | None = None,
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([batch_size]))
        _check_choice("env.dynamics", env_cfg.dynamics, ("kinematic", "fossen3dof"))
        _check_choice("env.action_space", env_cfg.action_space, ("continuous", "discrete5"))
        _check_choice("env.collision", env_cfg.collision, ("block", "terminate"))
        _check_choice("map.resample", resample, ("fixed", "per_episode"))
        _check_choice("reward.distance_mode", reward_cfg.distance_mode, ("sign", "potential"))
        if env_cfg.n_rays < 1:
            raise UsvConfigError(f"env.n_rays: {env_cfg.n_rays} must be at least 1")
        if env_cfg.max_range_cells <= 0:
            raise UsvConfigError(f"env.max_range_cells: {env_cfg.max_range_cells} must be > 0")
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
        self.resample = resample
        self.n_boats = batch_size
        (width, height), self.cell_size_m = next(iter(sizes))
        self.map_size_cells = (int(width), int(height))
        self.kinematic_params = dataclasses.replace(
            env_cfg.kinematic, speed_control=env_cfg.speed_control
        )
        self.fossen_params = env_cfg.fossen
        self.step_cells = float(env_cfg.kinematic.step_cells)

        f32 = dict(dtype=torch.float32, device=self.device)
        rects, mask = stack_obstacles(self.maps)
        self._pool_rects = rects.to(self.device)
        self._pool_mask = mask.to(self.device)
        self._pool_start = torch.tensor([m.start for m in self.maps], **f32)
        self._pool_goal = torch.tensor([m.goal for m in self.maps], **f32)
        self._pool_heading = torch.tensor([m.start_heading_rad() for m in self.maps], **f32)
        self._discrete_steer = torch.tensor(DISCRETE5_STEER, **f32)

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
        self._path_length_m = torch.zeros(n, **f32)
        self._turns = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._collisions = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._success = torch.zeros(n, dtype=torch.bool, device=self.device)
        self._turn_direction = torch.zeros(n, **f32)  # sign of the last step's turn, 0 if none

        self._outcome, self._kinematic_outcome, self._sense = make_step_functions(
            env_cfg, reward_cfg, self.kinematic_params, self.cell_size_m, self.map_size_cells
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
            map_index=Unbounded(shape=(n,), **i64),
            path_length_m=Unbounded(shape=(n,), **f32),
            turns=Unbounded(shape=(n,), **i64),
            collisions=Unbounded(shape=(n,), **i64),
            success=Unbounded(shape=(n,), dtype=torch.bool, device=self.device),
            turn_direction=Bounded(low=-1.0, high=1.0, shape=(n,), **f32),
            reward_terms=Composite(
                {term: Unbounded(shape=(n,), **f32) for term in REWARD_TERMS}, shape=(n,)
            ),
            shape=(n,),
            device=self.device,
        )
        if self.env_cfg.action_space == "discrete5":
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
            "map_index": self.map_index.clone(),
            "path_length_m": self._path_length_m.clone(),
            "turns": self._turns.clone(),
            "collisions": self._collisions.clone(),
            "success": self._success.clone(),
            "turn_direction": self._turn_direction.clone(),
            "reward_terms": terms,
        }

    def _steer_speed(self, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self.env_cfg.action_space == "discrete5":
            steer = self._discrete_steer[action.long().reshape(-1)]
            return steer, torch.ones_like(steer)
        action = action.to(torch.float32).clamp(-1.0, 1.0)
        return action[..., 0], action[..., 1]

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
        if self.resample == "per_episode":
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
        self._xy = tuple(merge(start, self._position).T.contiguous())
        self._heading = merge(wrap_angle(heading), self._heading)
        self._nu = merge(torch.zeros_like(self._nu), self._nu)
        self._time_s = merge(torch.zeros_like(self._time_s), self._time_s)
        self._path_length_m = merge(torch.zeros_like(self._path_length_m), self._path_length_m)
        self._turns = merge(torch.zeros_like(self._turns), self._turns)
        self._collisions = merge(torch.zeros_like(self._collisions), self._collisions)
        self._success = merge(torch.zeros_like(self._success), self._success)
        self._turn_direction = merge(torch.zeros_like(self._turn_direction), self._turn_direction)

        zeros = torch.zeros(n, dtype=torch.float32, device=self.device)
        terms = TensorDict({term: zeros.clone() for term in REWARD_TERMS}, batch_size=[n])
        if partial:
            x, y = self._xy[0][index], self._xy[1][index]
            lines = ray_lines(self._heading[index], self.env_cfg.n_rays)
            fresh = self._sense(x, y, lines, self._sides[..., index])
            ranges = self._ranges_now.index_copy(0, index, fresh)
        else:
            ranges = self._ranges(*self._xy, ray_lines(self._heading, self.env_cfg.n_rays))
        self._ranges_now = ranges
        out = TensorDict(self._observation(terms, ranges), batch_size=[n], device=self.device)
        done = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        out.update({"done": done, "terminated": done.clone(), "truncated": done.clone()})
        return out

    # ------------------------------------------------------------------ step
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg = self.env_cfg
        steer, speed = self._steer_speed(tensordict["action"])
        x0, y0 = self._xy
        rest = (
            self._goal, self._sides, self._padding, self._turn_direction,
            self._path_length_m, self._turns, self._collisions, self._success,
        )  # fmt: skip
        if cfg.dynamics == "kinematic":
            new = self._kinematic_outcome(x0, y0, self._heading, steer, speed, *rest)
        else:
            eta = torch.cat([self._position * self.cell_size_m, self._heading[:, None]], dim=-1)
            speed_cmd = speed if cfg.speed_control else None
            new_eta, nu, self._time_s, travelled_m = fossen_step(
                eta, self._nu, self._time_s, steer, speed_cmd, self.fossen_params
            )
            x1, y1 = (new_eta[:, :2] / self.cell_size_m).T.contiguous()
            new_heading = wrap_angle(new_eta[:, 2])
            heading_change = wrap_angle(new_heading - self._heading)
            new = self._outcome(x0, y0, x1, y1, new_heading, heading_change, travelled_m, *rest)
            if cfg.collision == "block":
                nu = torch.where(new["collided"][:, None], torch.zeros_like(nu), nu)
            self._nu = nu
        self._xy = (new["x"], new["y"])
        self._heading = new["heading"]
        self._turn_direction = new["turn_direction"]
        self._path_length_m, self._turns = new["path_length_m"], new["turns"]
        self._collisions, self._success = new["collisions"], new["success"]
        ranges = self._ranges_now = self._ranges(new["x"], new["y"], new["lines"])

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

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.rng.manual_seed(int(seed))

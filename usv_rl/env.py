"""The batched USV environment: N boats, each on its own map, stepped with tensor ops only.

The env writes raw keys (positions in cells, headings in radians, ranges in cells, counters);
the 19-D observation of the paper is built from them by :class:`usv_rl.transforms.USVObservation`.
Truncation after ``max_steps`` comes from TorchRL's ``StepCounter`` in :func:`usv_rl.make_env`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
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
from usv_rl.geometry import cast_rays, points_outside, segment_hits_rects, segment_point_distance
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


def make_step_outcome(env_cfg: EnvConfig, reward_cfg: RewardConfig, step_cells: float):
    """The pure-tensor part of a step after the boat moved: collision, goal, reward, turns, ranges.

    Returned as a closure over the configs so that ``torch.compile`` sees tensors only.
    """
    block = env_cfg.collision == "block"
    turn_threshold_rad = math.radians(env_cfg.turn_threshold_deg)

    def outcome(position, new_position, new_heading, heading_change, travelled_m, goal, rects,
                mask, size, turn_direction):  # fmt: skip
        collided = points_outside(new_position, size) | segment_hits_rects(
            position, new_position, rects, mask
        )
        if block:  # the move is undone; the heading change stays
            new_position = torch.where(collided[:, None], position, new_position)
            travelled_m = torch.where(collided, torch.zeros_like(travelled_m), travelled_m)
        reached = (
            segment_point_distance(position, new_position, goal) <= env_cfg.goal_radius_cells
        ) & ~collided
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
            step_cells=step_cells,
        )
        reward = torch.stack(list(terms.values()), dim=0).sum(0)
        # Turns: consecutive turning steps in one direction count as one turn.
        turning = heading_change.abs() >= turn_threshold_rad
        direction = torch.where(turning, torch.sign(heading_change), torch.zeros_like(reward))
        new_turn = turning & (direction != turn_direction)
        ranges = cast_rays(
            new_position,
            new_heading,
            rects,
            mask,
            size,
            env_cfg.n_rays,
            env_cfg.max_range_cells,
            compiled=env_cfg.compiled_sensor and not env_cfg.compiled_step,
        )
        return (new_position, travelled_m, collided, reached, terms, reward, new_turn, direction,
                ranges)  # fmt: skip

    return outcome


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
        self._size = torch.tensor(self.map_size_cells, **f32)
        self._discrete_steer = torch.tensor(DISCRETE5_STEER, **f32)

        n = batch_size
        self.map_index = torch.arange(n, device=self.device) % len(self.maps)
        self._rects = self._pool_rects[self.map_index]
        self._mask = self._pool_mask[self.map_index]
        self._goal = self._pool_goal[self.map_index]
        self._position = self._pool_start[self.map_index].clone()
        self._heading = self._pool_heading[self.map_index].clone()
        self._nu = torch.zeros(n, 3, **f32)
        self._time_s = torch.zeros(n, **f32)
        self._path_length_m = torch.zeros(n, **f32)
        self._turns = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._collisions = torch.zeros(n, dtype=torch.int64, device=self.device)
        self._success = torch.zeros(n, dtype=torch.bool, device=self.device)
        self._turn_direction = torch.zeros(n, **f32)  # sign of the last step's turn, 0 if none

        self._outcome = make_step_outcome(env_cfg, reward_cfg, self.step_cells)
        if env_cfg.compiled_step:
            self._outcome = torch.compile(self._outcome, dynamic=False)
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
    def _ranges(self) -> torch.Tensor:
        return cast_rays(
            self._position,
            self._heading,
            self._rects,
            self._mask,
            self._size,
            self.env_cfg.n_rays,
            self.env_cfg.max_range_cells,
            compiled=self.env_cfg.compiled_sensor,
        )

    def _observation(
        self, terms: dict[str, torch.Tensor], ranges: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        return {
            "position": self._position.clone(),
            "heading": self._heading.clone(),
            "goal": self._goal.clone(),
            "ranges": self._ranges() if ranges is None else ranges,
            "nu": self._nu.clone(),
            "map_index": self.map_index.clone(),
            "path_length_m": self._path_length_m.clone(),
            "turns": self._turns.clone(),
            "collisions": self._collisions.clone(),
            "success": self._success.clone(),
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

        if self.resample == "per_episode":
            drawn = torch.randint(len(self.maps), (n,), generator=self.rng, device=self.device)
            self.map_index = torch.where(reset, drawn, self.map_index)
            self._rects = self._pool_rects[self.map_index]
            self._mask = self._pool_mask[self.map_index]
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
        self._position = merge(start, self._position)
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
        out = TensorDict(self._observation(terms), batch_size=[n], device=self.device)
        done = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        out.update({"done": done, "terminated": done.clone(), "truncated": done.clone()})
        return out

    # ------------------------------------------------------------------ step
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cfg = self.env_cfg
        steer, speed = self._steer_speed(tensordict["action"])
        position, heading = self._position, self._heading

        if cfg.dynamics == "kinematic":
            new_position, new_heading, heading_change = kinematic_step(
                position, heading, steer, speed, self.kinematic_params
            )
            travelled_m = (new_position - position).norm(dim=-1) * self.cell_size_m
            new_nu, new_time_s = self._nu, self._time_s
        else:
            eta = torch.cat([position * self.cell_size_m, heading[:, None]], dim=-1)
            speed_cmd = speed if cfg.speed_control else None
            new_eta, new_nu, new_time_s, travelled_m = fossen_step(
                eta, self._nu, self._time_s, steer, speed_cmd, self.fossen_params
            )
            new_position = new_eta[:, :2] / self.cell_size_m
            new_heading = wrap_angle(new_eta[:, 2])
            heading_change = wrap_angle(new_heading - heading)

        outcome = self._outcome(
            position,
            new_position,
            new_heading,
            heading_change,
            travelled_m,
            self._goal,
            self._rects,
            self._mask,
            self._size,
            self._turn_direction,
        )
        new_position, travelled_m, collided, reached, terms, reward = outcome[:6]
        new_turn, direction, ranges = outcome[6:]
        if cfg.collision == "block":
            new_nu = torch.where(collided[:, None], torch.zeros_like(new_nu), new_nu)
        self._turn_direction = direction
        self._position, self._heading = new_position, new_heading
        self._nu, self._time_s = new_nu, new_time_s
        self._path_length_m = self._path_length_m + travelled_m
        self._turns = self._turns + new_turn.long()
        self._collisions = self._collisions + collided.long()
        self._success = self._success | reached

        terminated = reached | (collided & (cfg.collision == "terminate"))
        n = self.n_boats
        out = TensorDict(
            self._observation(TensorDict(terms, batch_size=[n]), ranges),
            batch_size=[n],
            device=self.device,
        )
        out.update(
            {
                "reward": reward[:, None],
                "done": terminated[:, None].clone(),
                "terminated": terminated[:, None],
                "truncated": torch.zeros_like(terminated[:, None]),
            }
        )
        return out

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.rng.manual_seed(int(seed))

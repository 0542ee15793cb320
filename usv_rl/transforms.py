"""TorchRL transforms that turn the env's raw keys into the agent's observation vector.

The paper's 19-D observation (section 3.2.3) is the layout
``["position", "yaw_to_goal", "ranges"]``; the default adds ``turn_direction`` (20-D), so that the
default reward's turn-start cost depends only on what the agent observes:

===============  ====  ==============================================================
component        size  value
===============  ====  ==============================================================
position         2     x / W, y / H: the boat's position over the map size (cells)
yaw_to_goal      1     alpha / pi, alpha = beta - psi wrapped to (-pi, pi] (eqs. 16-18):
                       beta the bearing from the boat to the goal, psi the heading
ranges           16    each beam's range / max_range, beam j at psi + 2 pi j / 16
turn_direction   1     (default, not the paper's) the sign of the last step's heading
                       change if it was a turning step, else 0: what the ``turn_start``
                       reward term depends on
===============  ====  ==============================================================

Config-only variants may add ``distance_to_goal`` (1: distance / map diagonal),
``heading`` (2: cos psi, sin psi), ``velocity`` (3: u, v over ``velocity_scale_mps``, r: the
3-DOF model's velocities relative to the water; zero in the kinematic model), ``course_error``
(1: (beta - chi) / pi wrapped, chi the course over ground: how far the drift sets the boat off
the bearing to the goal; the heading's error in the kinematic model).

With target ships (``traffic.mode`` not ``none``) two more: ``beam_speed`` (n_rays: per beam,
the speed along the beam of the ship it hit, positive moving away, over the own ship's full
speed; 0 for a rectangle or nothing, as gym-auv does) and ``nearest_ships`` (7 per listed ship,
``traffic.nearest_ships`` of them sorted by collision risk: present flag, distance / max_range,
cos and sin of its bearing from the bow, cos and sin of its course relative to our heading,
its speed over ours; all 0 for an empty row).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import StrEnum

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs.transforms import Transform
from torchrl.envs.transforms.utils import _set_missing_tolerance

RAW_KEYS = ("position", "heading", "goal", "ranges", "nu", "course", "turn_direction")
NEAREST_SHIP_SIZE = 7  # features per listed ship in the observation


class ObservationComponent(StrEnum):
    """One part of the observation vector (the table above)."""

    position = "position"
    yaw_to_goal = "yaw_to_goal"
    ranges = "ranges"
    distance_to_goal = "distance_to_goal"
    heading = "heading"
    velocity = "velocity"
    course_error = "course_error"
    turn_direction = "turn_direction"
    beam_speed = "beam_speed"
    nearest_ships = "nearest_ships"


def observation_size(
    components: Sequence[ObservationComponent], n_rays: int, nearest_ships: int = 0
) -> int:
    """Length of the observation vector for a component layout."""
    sizes = {
        "position": 2,
        "ranges": n_rays,
        "heading": 2,
        "velocity": 3,
        "beam_speed": n_rays,
        "nearest_ships": NEAREST_SHIP_SIZE * nearest_ships,
    }
    return sum(sizes.get(ObservationComponent(name), 1) for name in components)


def _off_bearing(to_goal: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """(beta - angle) / pi [..., 1], wrapped to [-1, 1): beta the bearing along ``to_goal``."""
    error = torch.atan2(to_goal[..., 1], to_goal[..., 0]) - angle
    return ((torch.remainder(error + math.pi, 2 * math.pi) - math.pi) / math.pi)[..., None]


class USVObservation(Transform):
    """Writes ``observation`` (float32 [N, D]) from the raw USV keys."""

    def __init__(
        self,
        map_size_cells: tuple[int, int],
        max_range_cells: float,
        n_rays: int,
        components: Sequence[ObservationComponent],
        velocity_scale_mps: float,
        out_key: str = "observation",
        compiled: bool = False,
        ship_speed_scale_cells: float = 1.0,
        nearest_ships: int = 0,
    ) -> None:
        components = [ObservationComponent(name) for name in components]
        in_keys = list(RAW_KEYS)
        if ObservationComponent.beam_speed in components:
            in_keys.append("beam_speed")
        if ObservationComponent.nearest_ships in components:
            in_keys += ["nearest_ships", "nearest_mask"]
        super().__init__(in_keys=in_keys, out_keys=[out_key])
        self.components = components
        self.n_rays = n_rays
        self.nearest_ships = nearest_ships
        self.ship_speed_scale_cells = float(ship_speed_scale_cells)
        self.size = observation_size(self.components, n_rays, nearest_ships)
        width, height = map_size_cells
        self.register_buffer("map_size", torch.tensor([width, height], dtype=torch.float32))
        self.diagonal_cells = math.hypot(width, height)
        self.max_range_cells = float(max_range_cells)
        self.velocity_scale_mps = float(velocity_scale_mps)
        # torch.compile fuses the ~10 small ops into one loop (the env's `compiled_step`).
        self._compute = torch.compile(self._vector, dynamic=False) if compiled else self._vector

    def _features(self, td: TensorDictBase) -> torch.Tensor:
        nu = td["nu"] if "velocity" in self.components else None
        turn = td["turn_direction"] if "turn_direction" in self.components else None
        course = td["course"] if "course_error" in self.components else None
        beam_speed = td["beam_speed"] if "beam_speed" in self.components else None
        listed = mask = None
        if "nearest_ships" in self.components:
            listed, mask = td["nearest_ships"], td["nearest_mask"]
        return self._compute(
            td["position"],
            td["heading"],
            td["goal"],
            td["ranges"],
            nu,
            turn,
            course,
            beam_speed,
            listed,
            mask,
        )

    def _vector(
        self,
        position: torch.Tensor,
        heading: torch.Tensor,
        goal: torch.Tensor,
        ranges: torch.Tensor,
        nu: torch.Tensor | None,
        turn_direction: torch.Tensor | None = None,
        course: torch.Tensor | None = None,
        beam_speed: torch.Tensor | None = None,
        listed: torch.Tensor | None = None,
        listed_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The observation [..., D] from the raw keys, as a pure function of tensors."""
        to_goal = goal - position
        parts = []
        for name in self.components:
            if name == "position":
                parts.append(position / self.map_size)
            elif name == "yaw_to_goal":
                parts.append(_off_bearing(to_goal, heading))
            elif name == "ranges":
                parts.append(ranges / self.max_range_cells)
            elif name == "distance_to_goal":
                parts.append(to_goal.norm(dim=-1, keepdim=True) / self.diagonal_cells)
            elif name == "heading":
                parts.append(torch.stack([heading.cos(), heading.sin()], dim=-1))
            elif name == "velocity":
                scale = nu.new_tensor([self.velocity_scale_mps, self.velocity_scale_mps, 1.0])
                parts.append(nu / scale)
            elif name == "course_error":
                parts.append(_off_bearing(to_goal, course))
            elif name == "turn_direction":
                parts.append(turn_direction[..., None])
            elif name == "beam_speed":
                parts.append(beam_speed / self.ship_speed_scale_cells)
            elif name == "nearest_ships":
                parts.append(self._ship_rows(listed, listed_mask))
        return torch.cat(parts, dim=-1).to(torch.float32)

    def _ship_rows(self, listed: torch.Tensor, present: torch.Tensor) -> torch.Tensor:
        """The ``nearest_ships`` part [..., 7 K] from the env's rows [..., K, 6] (distance,
        bearing, relative course, speed, DCPA, TCPA) and their mask [..., K]."""
        distance, bearing, course, speed = (
            listed[..., 0],
            listed[..., 1],
            listed[..., 2],
            listed[..., 3],
        )
        rows = torch.stack(
            [
                present.to(listed.dtype),
                (distance / self.max_range_cells).clamp_max(1.0),
                bearing.cos(),
                bearing.sin(),
                course.cos(),
                course.sin(),
                speed / self.ship_speed_scale_cells,
            ],
            dim=-1,
        )
        rows = torch.where(present[..., None], rows, 0.0)
        return rows.flatten(-2)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict.set(self.out_keys[0], self._features(next_tensordict))
        return next_tensordict

    forward = _call

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        with _set_missing_tolerance(self, True):
            return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        batch = observation_spec.shape
        observation_spec[self.out_keys[0]] = Unbounded(
            shape=(*batch, self.size), dtype=torch.float32, device=observation_spec.device
        )
        return observation_spec

"""TorchRL transforms that turn the env's raw keys into the agent's observation vector.

The paper's 19-D observation (section 3.2.3) is the default layout
``["position", "yaw_to_goal", "ranges"]``:

===============  ====  ==============================================================
component        size  value
===============  ====  ==============================================================
position         2     x / W, y / H: the boat's position over the map size (cells)
yaw_to_goal      1     alpha / pi, alpha = beta - psi wrapped to (-pi, pi] (eqs. 16-18):
                       beta the bearing from the boat to the goal, psi the heading
ranges           16    each beam's range / max_range, beam j at psi + 2 pi j / 16
===============  ====  ==============================================================

Config-only variants may add ``distance_to_goal`` (1: distance / map diagonal),
``heading`` (2: cos psi, sin psi), ``velocity`` (3: u, v over ``velocity_scale_mps``, r: the
3-DOF model's velocities relative to the water; zero in the kinematic model), ``course_error``
(1: (beta - chi) / pi wrapped, chi the course over ground: how far the drift sets the boat off
the bearing to the goal; the heading's error in the kinematic model) and ``turn_direction``
(1: the sign of the last step's heading change if it was a turning step, else 0; what the
``turn_start`` reward term depends on).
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


def observation_size(components: Sequence[ObservationComponent], n_rays: int) -> int:
    """Length of the observation vector for a component layout."""
    sizes = {"position": 2, "ranges": n_rays, "heading": 2, "velocity": 3}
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
    ) -> None:
        super().__init__(in_keys=list(RAW_KEYS), out_keys=[out_key])
        self.components = [ObservationComponent(name) for name in components]
        self.n_rays = n_rays
        self.size = observation_size(self.components, n_rays)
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
        return self._compute(
            td["position"], td["heading"], td["goal"], td["ranges"], nu, turn, course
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
        return torch.cat(parts, dim=-1).to(torch.float32)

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

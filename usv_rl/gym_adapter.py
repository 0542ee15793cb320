"""A single-boat gymnasium view of the same TorchRL env (``usv_rl/USV-v0``), for SB3 and friends.

It runs exactly :func:`usv_rl.env.make_env` with batch size 1; there is no second implementation.
Importing this module registers the id, so after ``import usv_rl.gym_adapter``,
``gymnasium.make("usv_rl/USV-v0", overrides=["map=file", "map.path=..."])`` takes the same
Hydra overrides as the apps (``gymnasium.make("usv_rl.gym_adapter:usv_rl/USV-v0")`` imports it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from usv_rl.config import compose
from usv_rl.env import ActionSpace, make_env
from usv_rl.plots import figure_to_rgb, plot_paths

ENV_ID = "usv_rl/USV-v0"
INFO_KEYS = ("path_length_m", "turns", "collisions", "success", "reached", "invalid_actions")


class USVGymEnv(gym.Env):
    """gymnasium ``Env`` over a batch-1 :class:`usv_rl.env.USVEnv`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        overrides: Sequence[str] = (),
        cfg: Any = None,
        render_mode: str | None = None,
    ) -> None:
        self.cfg = compose(list(overrides)) if cfg is None else cfg
        torch.set_num_threads(1)
        self.env = make_env(self.cfg, batch_size=1, device="cpu")  # gymnasium speaks numpy
        self.render_mode = render_mode
        obs_size = self.env.observation_spec["observation"].shape[-1]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_size,), np.float32)
        if self.cfg.env.action_space == ActionSpace.discrete5:
            self.action_space = gym.spaces.Discrete(5)
        else:
            self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._td = None
        self._trajectory: list[np.ndarray] = []

    def _obs(self) -> np.ndarray:
        return self._td["observation"][0].numpy().astype(np.float32)

    def _info(self) -> dict[str, Any]:
        return {key: self._td[key][0].item() for key in INFO_KEYS}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(seed)
        self._td = self.env.reset()
        self._trajectory = [self._td["position"][0].numpy().copy()]
        return self._obs(), self._info()

    def step(self, action):
        if self.cfg.env.action_space == ActionSpace.discrete5:
            action_t = torch.as_tensor(np.asarray(action).reshape(1))  # NaN stays a float
        else:
            action_t = torch.as_tensor(np.asarray(action, np.float32).reshape(1, 2))
        self._td["action"] = action_t
        out = self.env.step(self._td)["next"]
        reward = float(out["reward"][0, 0])
        terminated = bool(out["terminated"][0, 0])
        truncated = bool(out["truncated"][0, 0])
        self._td = out
        self._trajectory.append(out["position"][0].numpy().copy())
        return self._obs(), reward, terminated, truncated, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        base = self.env.base_env
        fig = plot_paths(
            base.maps[int(self._td["map_index"][0])], {"boat": np.stack(self._trajectory)}
        )
        return figure_to_rgb(fig)


def register() -> None:
    """Register ``usv_rl/USV-v0`` with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="usv_rl.gym_adapter:USVGymEnv")


register()

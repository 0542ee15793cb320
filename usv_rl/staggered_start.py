"""Desynchronised first episodes for batched on-policy training.

All boats of a batched env start together and, while none reaches the goal, all time out
together, so every ``[num_envs, T]`` batch holds one phase of an episode only (steps 0-7 of
all boats, then 8-15, ...) and each gradient step sees the states of that phase alone. A2C,
which takes one step per batch, was pulled into a full-rudder circle by such runs of batches.

:class:`StaggeredStart` sets each boat's step count at the env's first reset to a uniform draw
in ``[0, max_steps)``: the first episode of a boat is truncated after ``max_steps - draw``
steps, later ones run the full ``max_steps``, and from then on the batches mix all phases (as
rsl_rl's ``init_at_random_ep_len``). The boats' starts, maps and dynamics are unchanged; only
the first truncation moves. It goes after TorchRL's ``StepCounter``, whose count it overwrites.

Only the env's first reset is staggered (the collectors reset once, at their start). The
training logs take an episode's length from its final step count, so each boat's first
episode is logged as ``draw`` steps longer than it was.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import Transform


class StaggeredStart(Transform):
    """At the first reset, each boat's ``step_count`` is a uniform draw in ``[0, max_steps)``
    from a generator seeded with ``seed``; at every later reset it is left as it is (0)."""

    def __init__(self, max_steps: int, seed: int) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.max_steps = max_steps  # env.max_steps, checked by its schema
        self.generator = torch.Generator().manual_seed(seed)
        self.staggered = False

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        if self.staggered:
            return tensordict_reset
        count = tensordict_reset.get("step_count")
        draw = torch.randint(0, self.max_steps, count.shape, generator=self.generator)
        tensordict_reset.set("step_count", draw.to(count.device, count.dtype))
        self.staggered = True
        return tensordict_reset

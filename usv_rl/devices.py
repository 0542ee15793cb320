"""Where tensors live: the one check of a ``device`` setting, and mixed precision on it.

``device=cpu|cuda|cuda:N|mps`` is checked here once; everything else follows the env: the agent
builds its networks, replay storage and collector on ``env.device`` (``usv_rl.algos``).
"""

from __future__ import annotations

import contextlib
import re

import torch

from usv_rl.errors import UsvConfigError

DEVICE_PATTERN = re.compile(r"cpu|cuda(:\d+)?|mps")


def resolve_device(name: str, field: str = "device") -> torch.device:
    """``name`` as a ``torch.device`` that this machine has; anything else is one line naming
    ``field`` and the value."""
    if not isinstance(name, str) or not DEVICE_PATTERN.fullmatch(name):
        raise UsvConfigError(f"{field}: {name!r} is not one of cpu, cuda, cuda:N, mps")
    device = torch.device(name)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise UsvConfigError(
                f"{field}: {name!r} but torch.cuda.is_available() is False on this machine"
            )
        count = torch.cuda.device_count()
        if device.index is not None and device.index >= count:
            raise UsvConfigError(f"{field}: {name!r} but this machine has {count} CUDA device(s)")
    if device.type == "mps" and not torch.backends.mps.is_available():
        raise UsvConfigError(
            f"{field}: {name!r} but torch.backends.mps.is_available() is False on this machine"
        )
    return device


def autocast(device: torch.device, enabled: bool) -> contextlib.AbstractContextManager:
    """Mixed precision on ``device``: bfloat16 autocast (no loss scaling needed), or nothing."""
    if not enabled:
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16)

"""Checkpoints: written atomically (a crash mid-write never corrupts the last good one)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from usv_rl.errors import UsvConfigError

CHECKPOINT_NAME = "checkpoint.pt"
TRAINING_KEYS = ("agent", "counters", "history", "config")  # what every training writes


def save_checkpoint(path: str | Path, **state: Any) -> Path:
    """Save ``state`` (plus torch's RNG state) to ``path`` via a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({**state, "torch_rng": torch.get_rng_state()}, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a training checkpoint written by :func:`save_checkpoint`."""
    path = Path(path)
    if not path.is_file():
        raise UsvConfigError(f"checkpoint: {str(path)!r} does not exist")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # a truncated or foreign file
        raise UsvConfigError(
            f"checkpoint: {str(path)!r} is not a usv-rl checkpoint ({err})"
        ) from None
    missing = [key for key in TRAINING_KEYS if not isinstance(state, dict) or key not in state]
    if missing:
        raise UsvConfigError(
            f"checkpoint: {str(path)!r} is not a usv-rl training checkpoint (no {missing[0]!r})"
        )
    return state

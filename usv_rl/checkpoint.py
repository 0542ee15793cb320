"""Checkpoints: written atomically (a crash mid-write never corrupts the last good one)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from usv_rl.errors import UsvConfigError

CHECKPOINT_NAME = "checkpoint.pt"
CHECKPOINT_TAG = "usv_rl.checkpoint"


def save_checkpoint(path: str | Path, **state: Any) -> Path:
    """Save ``state`` (plus torch's RNG state) to ``path`` via a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({**state, "torch_rng": torch.get_rng_state()}, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint`."""
    path = Path(path)
    if not path.is_file():
        raise UsvConfigError(f"checkpoint: {str(path)!r} does not exist")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # a truncated or foreign file
        raise UsvConfigError(
            f"checkpoint: {str(path)!r} is not a usv-rl checkpoint ({err})"
        ) from None


def find_checkpoint(resume: str, logger_cfg: Any) -> Path:
    """``resume`` is a checkpoint file, a run folder holding one, or an MLflow run id."""
    candidate = Path(str(resume))
    if candidate.is_dir():
        candidate = candidate / CHECKPOINT_NAME
    if candidate.is_file():
        return candidate
    if candidate.suffix or os.sep in str(resume):
        raise UsvConfigError(f"resume: {str(resume)!r} is not a checkpoint file or run folder")
    from usv_rl.tracking import checkpoint_path_of_run

    path = checkpoint_path_of_run(logger_cfg, str(resume))
    if path is None or not Path(path).is_file():
        raise UsvConfigError(f"resume: no checkpoint found for MLflow run {str(resume)!r}")
    return Path(path)

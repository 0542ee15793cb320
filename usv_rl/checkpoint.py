"""Checkpoints: written atomically (a crash mid-write never corrupts the last good one), and the
lock that keeps two processes from training one run folder."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import Any

import torch

from usv_rl.errors import UsvConfigError

CHECKPOINT_NAME = "checkpoint.pt"
LOCK_NAME = "run.lock"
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


class RunFolderLock:
    """An exclusive lock on a run folder, held while a process trains in it or resumes from it.

    The lock is ``run.lock`` in the folder (an ``fcntl`` lock, so the system frees it when the
    process dies, even by ``kill -9``); the file names the holder's process id.
    """

    def __init__(self, folder: str | Path) -> None:
        self.path = Path(folder) / LOCK_NAME
        self._file: Any = None

    def acquire(self, where: str) -> None:
        """Take the lock, or raise one line naming ``where`` (the setting that chose the folder)
        and the process that holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(self.path, "a+")  # noqa: SIM115 (held until release)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            handle.close()
            raise UsvConfigError(
                f"{where}: {str(self.path.parent)!r} is in use by a training that is still"
                f" running ({holder}); stop it first"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"process {os.getpid()}")
        handle.flush()
        self._file = handle

    def release(self) -> None:
        """Let go of the lock (idempotent)."""
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None

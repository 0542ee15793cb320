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


class RunLock:
    """An exclusive lock, held while a process trains a run or resumes it: one file per run
    folder (``run.lock`` in it) and one per MLflow run of a local store.

    An ``fcntl`` lock, so the system frees it when the process dies, even by ``kill -9``; the
    file names the holder's process id.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: Any = None

    @classmethod
    def of_folder(cls, folder: str | Path) -> RunLock:
        """The lock of a run folder."""
        return cls(Path(folder) / LOCK_NAME)

    def acquire(self, where: str, what: str | None = None) -> None:
        """Take the lock, or raise one line naming ``where`` (the setting that chose it),
        ``what`` is locked (default: the folder) and the process that holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(self.path, "a+")  # noqa: SIM115 (held until release)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            handle.close()
            raise UsvConfigError(
                f"{where}: {what or repr(str(self.path.parent))} is in use by a training that is"
                f" still running ({holder}); stop it first"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"process {os.getpid()}")
        handle.flush()
        self._file = handle

    def held_elsewhere(self) -> bool:
        """True when another process holds the lock now."""
        if self._file is not None or not self.path.is_file():
            return False
        with open(self.path) as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(handle, fcntl.LOCK_UN)
        return False

    def release(self) -> None:
        """Let go of the lock (idempotent)."""
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None

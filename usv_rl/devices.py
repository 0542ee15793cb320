"""Where tensors live: the one check of a ``device`` setting, mixed precision on it, and what
machine a run ran on.

``device=cpu|cuda|cuda:N|mps`` is checked here once; everything else follows the env: the agent
builds its networks, replay storage and collector on ``env.device`` (``usv_rl.algos``). Runs
repeat to the digit on one machine only (another CPU's kernels round otherwise), so every run
records :func:`machine` (``machine.json``; docs/results/log.md, "Peer on seeds 1 and 2").
"""

from __future__ import annotations

import contextlib
import platform
import re
from pathlib import Path
from typing import Any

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


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` where there is one, else ``platform``)."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text(errors="replace").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def machine() -> dict[str, Any]:
    """What a run's numbers depend on beyond its code and config: the CPU and the kernels torch
    picks for it, the thread count, the library versions, and the GPU if one is used."""
    return {
        "cpu": cpu_model(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "torch_threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "gpu": torch.cuda.get_device_name() if torch.cuda.is_available() else None,
    }

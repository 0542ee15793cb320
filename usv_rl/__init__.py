"""usv-rl: a TorchRL experiment framework for USV path planning.

``usv_rl.compose(overrides)`` is the config the apps see, ``usv_rl.make_env(cfg, batch_size)``
the batched env. Both load on first use, so importing a submodule (``usv_rl.geometry``, ...)
pulls in nothing else. The gymnasium view registers itself with ``import usv_rl.gym_adapter``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["compose", "make_env"]


def __getattr__(name: str) -> Any:
    if name == "compose":
        from usv_rl.config import compose

        return compose
    if name == "make_env":
        from usv_rl.env import make_env

        return make_env
    raise AttributeError(f"module 'usv_rl' has no attribute {name!r}")

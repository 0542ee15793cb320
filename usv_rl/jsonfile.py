"""JSON files of results: plain builtins only, strict JSON (NaN and infinities as null)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def plain(value: Any) -> Any:
    """JSON-ready builtins: numpy/torch scalars and arrays unwrapped, tuples as lists, enums as
    their values, NaN and infinities as None."""
    if isinstance(value, Mapping):
        return {str(key): plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [plain(item) for item in value]
    if hasattr(value, "tolist"):  # numpy / torch scalars and arrays
        return plain(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, str):  # a StrEnum member becomes its plain string
        return str(value)
    return value


def write_json(value: Any, path: str | Path) -> Path:
    """Write ``plain(value)`` as indented strict JSON, creating folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(plain(value), indent=2, allow_nan=False))
    return path

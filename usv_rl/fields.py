"""Config-schema fields with a stated range, and the one check that enforces ranges and choices.

Every numeric field of a schema is declared with :func:`ranged`, every choice field is typed with
a ``StrEnum``; the schema's ``__post_init__`` calls :func:`check_fields`. So a value out of range,
a non-finite number or an unknown choice fails with one line naming the field, the value and
what is allowed, whether the dataclass is built in Python or by Hydra (``OmegaConf.to_object``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import dataclass
from enum import Enum
from typing import Any

from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from usv_rl.errors import UsvConfigError


@dataclass(frozen=True)
class Range:
    """Bounds of a number: ``gt`` / ``ge`` below, ``lt`` / ``le`` above (None: unbounded)."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def holds(self, value: float) -> bool:
        """True when ``value`` is finite and within the bounds."""
        return (
            math.isfinite(value)
            and (self.gt is None or value > self.gt)
            and (self.ge is None or value >= self.ge)
            and (self.lt is None or value < self.lt)
            and (self.le is None or value <= self.le)
        )

    def __str__(self) -> str:
        if (self.gt, self.ge) != (None, None) and (self.lt, self.le) != (None, None):
            left = f"({_fmt(self.gt)}" if self.gt is not None else f"[{_fmt(self.ge)}"
            right = f"{_fmt(self.lt)})" if self.lt is not None else f"{_fmt(self.le)}]"
            return f"in {left}, {right}"
        for symbol, bound in ((">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le)):
            if bound is not None:
                return f"{symbol} {_fmt(bound)}"
        return "finite"


def _fmt(bound: float) -> str:
    """A bound as written: integers without a decimal point."""
    return str(int(bound)) if float(bound).is_integer() else f"{bound:g}"


def ranged(
    default: Any = dataclasses.MISSING,
    *,
    factory: Any = dataclasses.MISSING,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Any:
    """A dataclass field whose value (each element, for a list) must lie in the given range."""
    metadata = {"range": Range(gt=gt, ge=ge, lt=lt, le=le)}
    if factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


@functools.cache
def _enum_types(cls: type) -> dict[str, type[Enum]]:
    """Fields annotated with an Enum (plain, Optional or a list of them) and their Enum; a dict
    keyed by an Enum is typed by OmegaConf alone."""
    found = {}
    for name, hint in typing.get_type_hints(cls).items():
        if typing.get_origin(hint) is dict:
            continue
        for arg in (hint, *typing.get_args(hint)):
            for inner in (arg, *typing.get_args(arg)):
                if isinstance(inner, type) and issubclass(inner, Enum):
                    found[name] = inner
    return found


def _join(where: str, name: str) -> str:
    return f"{where}.{name}" if where else name


def _choice(enum: type[Enum], value: Any, where: str) -> Enum:
    try:
        return enum(value)
    except ValueError:
        allowed = ", ".join(member.value for member in enum)
        raise UsvConfigError(f"{where}: {value!r} is not one of {allowed}") from None


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def check_fields(obj: Any, where: str) -> None:
    """Coerce choice fields to their Enum and check every ranged field of a schema instance."""
    for name, enum in _enum_types(type(obj)).items():
        value = getattr(obj, name)
        if isinstance(value, list | tuple):
            label = _join(where, name)
            setattr(obj, name, [_choice(enum, v, f"{label}[{i}]") for i, v in enumerate(value)])
        elif value is not None:
            setattr(obj, name, _choice(enum, value, _join(where, name)))
    for f in dataclasses.fields(obj):
        bounds = f.metadata.get("range")
        value = getattr(obj, f.name)
        if bounds is None or value is None:
            continue
        items = enumerate(value) if isinstance(value, list | tuple) else [(None, value)]
        for i, item in items:
            label = _join(where, f.name) + ("" if i is None else f"[{i}]")
            if not _is_number(item):
                raise UsvConfigError(f"{label}: {item!r} is not a number")
            if not bounds.holds(item):
                raise UsvConfigError(f"{label}: {item!r} must be {bounds}")


def as_schema(node: Any, schema: type, where: str) -> Any:
    """A config node (DictConfig, dict or already the dataclass) at ``where`` as its schema
    dataclass, so that the schema's checks run; an unknown key or a wrong type is one
    UsvConfigError line."""
    if isinstance(node, schema):
        return node
    try:
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), node))
    except OmegaConfBaseException as err:
        raise user_error(err, where) from None


def user_error(err: BaseException, where: str = "") -> UsvConfigError:
    """One line for an OmegaConf or Hydra error: ``full.key: what is wrong``, with the
    override it came from; ``where`` prefixes keys relative to a node. Hydra's "Config search
    path" listing is left out."""
    cause = err if err.__cause__ is None else err.__cause__
    key = getattr(cause, "full_key", None) or getattr(err, "full_key", None)
    if where and not (key or "").startswith(where):
        key = _join(where, key) if key else where
    line = _first_line(cause)
    if key:
        line = f"{key}: {line}"
    if cause is not err:
        line = f"{line} ({_first_line(err)})"
    return UsvConfigError(line)


def _first_line(err: BaseException) -> str:
    """The message of an error as one line, up to its debugging details."""
    text = str(err).split("Config search path")[0]
    kept = []
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith(("full_key:", "object_type=", "reference_type=", "Set the env")):
            continue
        if stripped:
            kept.append(stripped)
    return " ".join(kept) or type(err).__name__

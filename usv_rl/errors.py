"""User-facing errors: one clear line naming the field and the value (exit status 2 at the CLI)."""

from __future__ import annotations


class UsvConfigError(ValueError):
    """A bad config value, malformed map, unreachable goal or missing file: the user's to fix."""

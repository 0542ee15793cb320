"""User-facing errors: one clear line naming the field and the value, exit status 2 at the CLI."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any


class UsvConfigError(ValueError):
    """A bad config value, malformed map, unreachable goal or missing file: the user's to fix."""


def run_cli(main: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a console entry point so user errors print one line and exit with status 2."""

    @functools.wraps(main)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return main(*args, **kwargs)
        except UsvConfigError as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return wrapper

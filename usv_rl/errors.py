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


def check_overrides(argv: list[str]) -> None:
    """Compose the app config from command-line overrides once, so a bad value fails early.

    Hydra itself reports composition errors with exit status 1; this turns them into one line
    and exit status 2. Multirun sweeps are left to Hydra (their values are sweep expressions).
    """
    if any(arg in ("-m", "--multirun") for arg in argv):
        return
    overrides = [
        arg
        for arg in argv
        if not arg.startswith("-") and not arg.lstrip("+~").startswith(("hydra.", "hydra/"))
    ]
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from usv_rl.config import compose

    try:
        compose(overrides)
    except (HydraException, OmegaConfBaseException) as err:
        text = str(err)
        if err.__cause__ is not None:
            text += f": {str(err.__cause__).splitlines()[0]}"
        lines = [line.strip() for line in text.splitlines() if line.strip()]
        raise UsvConfigError(" ".join(lines)) from None


def exit_on_user_error(fn: Callable[..., Any]) -> Callable[..., Any]:
    """For Hydra task functions: a user error inside the job prints one line and exits 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except UsvConfigError as err:
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return wrapper


def split_app_args(argv: list[str], app_keys: tuple[str, ...]) -> tuple[dict[str, str], list[str]]:
    """Split ``key=value`` arguments into a non-Hydra app's own options and Hydra overrides."""
    options, overrides = {}, []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if key in app_keys and sep:
            options[key] = value
        else:
            overrides.append(arg)
    return options, overrides

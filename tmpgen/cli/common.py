"""What every subcommand shares: the error edge and common options."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import click

from ..errors import TmpgenError


def tmpgen_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    """Turn tmpgen's own errors into ``click.ClickException`` (exit code 1, message on stderr)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except TmpgenError as exc:
            raise click.ClickException(str(exc)) from exc

    return wrapper

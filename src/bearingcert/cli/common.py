"""Shared pieces of the command line: error handling, JSON output, options."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import typer

from bearingcert.errors import BearingCertError, exit_code_for
from bearingcert.jsonutil import dumps

__all__ = ["handle_errors", "emit_json", "fail", "SPEC_HELP", "err_console"]

F = TypeVar("F", bound=Callable[..., Any])

SPEC_HELP = "Spec file (.yaml/.yml/.toml/.json) or shipped formation name; default paper-case1."


def err_console():
    """Return a rich console on stderr (imported lazily)."""
    from rich.console import Console

    return Console(stderr=True)


def fail(message: str, code: int) -> None:
    """Print one line on stderr and exit with ``code``.

    Parameters
    ----------
    message : str
        The message.
    code : int
        The exit code.
    """
    print(f"bearingcert: error: {message}", file=sys.stderr)
    raise typer.Exit(code)


def handle_errors(func: F) -> F:
    """Decorate a command so bearingcert errors become one line and an exit code.

    Parameters
    ----------
    func : callable
        The command.

    Returns
    -------
    callable
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except BearingCertError as err:
            fail(str(err), exit_code_for(err))
        except KeyboardInterrupt:
            fail("interrupted", 130)

    return wrapper  # type: ignore[return-value]


def emit_json(obj: Any) -> None:
    """Print exactly one JSON document on stdout.

    Parameters
    ----------
    obj : Any
        Anything :func:`bearingcert.jsonutil.to_jsonable` accepts.
    """
    sys.stdout.write(dumps(obj) + "\n")
    sys.stdout.flush()

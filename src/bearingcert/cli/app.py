"""The ``bearingcert`` command: a thin shell over the library.

Exit codes of every command: 0 the property holds, 1 it does not,
2 bad input or usage, 3 numerically inconclusive.
"""

from __future__ import annotations

import gc
import importlib
from typing import Annotated

import typer

__all__ = ["app", "main", "package_version", "COMMAND_MODULES"]

app = typer.Typer(
    name="bearingcert",
    help="Design and certify bearing-only formation controllers "
    "(exit codes: 0 holds, 1 does not, 2 bad input, 3 inconclusive).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)



def package_version() -> str:
    """The installed package's version (its metadata), else ``bearingcert.__version__``.

    Returns
    -------
    str
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("bearingcert")
    except PackageNotFoundError:  # a source tree that is not installed
        from bearingcert import __version__

        return __version__


def _print_version(value: bool) -> None:
    if value:
        print(f"bearingcert {package_version()}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", callback=_print_version, is_eager=True,
        help="Print the package's version and exit.")] = False,
) -> None:
    """Design and certify bearing-only formation controllers.

    Parameters
    ----------
    version : bool
        Print the version and exit (handled eagerly by ``_print_version``).
    """


#: Modules of :mod:`bearingcert.cli` that each define ``register(app)``.
COMMAND_MODULES: tuple[str, ...] = ("spec_cmds", "rigidity_cmds", "certify_cmds", "gains_cmds", "design_cmds", "simulate_cmds", "campaign_cmds", "animate_cmds", "cache_cmds")

for _name in COMMAND_MODULES:
    importlib.import_module(f"bearingcert.cli.{_name}").register(app)


def main() -> None:
    """Run the command line (the ``bearingcert`` console script).

    When the command is done the process exits: :func:`gc.freeze` first keeps
    the interpreter's final collection from walking every object the command
    made (0.5 s after analysing a 100,000-robot spec). Reference counting still
    frees them, and the ``atexit`` handlers still run.
    """
    try:
        app()
    finally:
        gc.freeze()

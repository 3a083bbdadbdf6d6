"""``bearingcert validate`` and ``bearingcert schema``."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from bearingcert.cli.common import SPEC_HELP, emit_json, handle_errors

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add the spec commands to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    @handle_errors
    def validate(
        spec: Annotated[Optional[str], typer.Argument(help=SPEC_HELP, show_default=False)] = None,
        json_: Annotated[bool, typer.Option("--json", help="Print a JSON summary.")] = False,
    ) -> None:
        """Check a formation spec; exit 0 when valid, 2 otherwise."""
        from bearingcert.model import load_formation

        f = load_formation(spec)
        summary = {
            "name": f.name, "file": f.source, "valid": True, "sha256": f.sha256,
            "n": f.n, "m": f.m, "dimension": f.dimension,
            "leaders": list(f.leader_ids), "followers": list(f.follower_ids),
            "moving_leaders": f.moving_leaders,
        }
        if json_:
            emit_json(summary)
        else:
            kind = "moving" if f.moving_leaders else "fixed"
            print(f"{f.source}: valid — '{f.name}', n = {f.n} ({f.n_leaders} leaders, {kind}), "
                  f"m = {f.m}, p = {f.dimension}")

    @app.command()
    @handle_errors
    def schema() -> None:
        """Print the JSON Schema of the formation spec."""
        from bearingcert.model import spec_json_schema

        emit_json(spec_json_schema())

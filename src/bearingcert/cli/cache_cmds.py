"""``bearingcert cache``: the folder of compiled right-hand sides (:mod:`bearingcert.simulation.jit`)."""

from __future__ import annotations

from typing import Annotated

import typer

from bearingcert.cli.common import emit_json, handle_errors

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``cache`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    @handle_errors
    def cache(
        clear: Annotated[bool, typer.Option(
            "--clear", help="Delete the compiled right-hand sides of this CasADi version.")]
        = False,
        all_versions: Annotated[bool, typer.Option(
            "--all-versions", help="With --clear: also other CasADi versions' folders.")]
        = False,
        json_: Annotated[bool, typer.Option("--json", help="Print a JSON summary.")] = False,
    ) -> None:
        """Show (or --clear) the cache of compiled right-hand sides and whether it is trusted."""
        from bearingcert.simulation import jit

        removed = jit.clear_cache(all_versions=all_versions) if clear else None
        info = {**jit.cache_info(), "removed": removed, "compiler": jit.c_compiler()}
        if json_:
            emit_json(info)
            return
        if removed is not None:
            print(f"removed {removed} file(s)")
        print(f"{info['folder']}: {info['libraries']} compiled right-hand side(s), "
              f"{info['bytes'] / 1024:.0f} KiB; C compiler: {info['compiler'] or 'none found'}")
        if not info["trusted"]:
            print(f"  NOT USED: {info['problem']} (compiled code is loaded only from a folder "
                  "private to this user; fix its owner/mode or set $BEARINGCERT_CACHE_DIR)")
        elif info["mode"] is not None:
            print(f"  folder mode {info['mode']}, owner uid {info['owner']}: trusted (libraries "
                  "are loaded only when owned by this user, not group/other-writable, and "
                  "matching their SHA-256)")
        for other in info["other_versions"]:
            print(f"  also (other CasADi version or machine, not read): {other}")

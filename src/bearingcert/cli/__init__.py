"""The command-line interface (see :mod:`bearingcert.cli.app`)."""

from __future__ import annotations

__all__: list[str] = []

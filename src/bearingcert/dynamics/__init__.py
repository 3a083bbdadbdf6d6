"""Dynamics: the control laws (one object each, one registry)."""

from __future__ import annotations

from bearingcert.dynamics.laws import (
    LAWS,
    CompensatedLaw,
    ControlLaw,
    PlainLaw,
    get_law,
    law_names,
    register_law,
)

__all__ = [
    "LAWS",
    "CompensatedLaw",
    "ControlLaw",
    "PlainLaw",
    "get_law",
    "law_names",
    "register_law",
]

"""Numbers in words: the one formatter of reports, messages and the command line.

Every sentence, table cell, figure label and CLI line formats its numbers here, in
one of a few styles chosen by keyword (what a missing value reads as, whether very
large and very small values go to scientific notation, how ``inf``/``nan`` read).

Examples
--------
>>> number(0.000123456, scientific=True), number(23.6389), number(None)
('1.235e-04', '23.64', 'n/a')
>>> number(float("-inf")), number(float("nan"), nonfinite="signed"), number(None, missing="—")
('-inf', 'n/a', '—')
>>> number(True, yes_no=True), number(12345678, floats_only=True), number(0.5, 6)
('yes', '12345678', '0.5')
"""

from __future__ import annotations

import math
from typing import Any, Literal

__all__ = ["number", "seconds"]

#: Below / from these magnitudes, ``scientific=True`` writes ``d.ddde±xx``.
_SCIENTIFIC_BELOW = 1e-3
_SCIENTIFIC_FROM = 1e5


def number(x: Any, digits: int = 4, *, missing: str = "n/a", scientific: bool = False,
           nonfinite: Literal["name", "signed", "missing"] = "name", yes_no: bool = False,
           floats_only: bool = False, unconvertible: Literal["str", "missing"] = "str") -> str:
    """A number for a sentence, a table cell, a label or a command-line line.

    Parameters
    ----------
    x : Any
        A number, None, a bool or anything printable.
    digits : int
        Significant digits (``g`` format; ``digits - 1`` after the point in
        scientific notation).
    missing : str
        What None (and, with ``nonfinite="missing"``, ``inf``/``nan``) reads as.
    scientific : bool
        Scientific notation below ``1e-3`` and from ``1e5`` in magnitude (0 is ``"0"``).
    nonfinite : {"name", "signed", "missing"}
        ``inf``, ``-inf`` and ``nan`` by name; ``inf``/``-inf`` by name and ``nan`` as
        ``missing``; or all three as ``missing``.
    yes_no : bool
        A bool reads ``yes``/``no`` (else it is a number, or with ``floats_only`` its name).
    floats_only : bool
        Format only ``float`` values; anything else (an int, a string) as ``str(x)``.
    unconvertible : {"str", "missing"}
        What a value that is not a number reads as.

    Returns
    -------
    str
    """
    if x is None:
        return missing
    if yes_no and isinstance(x, bool):
        return "yes" if x else "no"
    if floats_only and not isinstance(x, float):
        return str(x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x) if unconvertible == "str" else missing
    if not math.isfinite(v):
        if nonfinite == "missing" or (nonfinite == "signed" and math.isnan(v)):
            return missing
        return str(v)
    if scientific:
        if v == 0:
            return "0"
        if abs(v) >= _SCIENTIFIC_FROM or abs(v) < _SCIENTIFIC_BELOW:
            return f"{v:.{digits - 1}e}"
    return f"{v:.{digits}g}"


def seconds(s: float) -> str:
    """A duration in seconds, three significant digits (``"0.5 s"``).

    Parameters
    ----------
    s : float

    Returns
    -------
    str
    """
    return f"{s:.3g} s"

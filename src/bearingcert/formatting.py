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
import re
from collections.abc import Callable
from typing import Any, Literal

__all__ = ["number", "seconds", "key_values", "SYMBOLS", "math_text"]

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


def key_values(data: Any, indent: str = "  ") -> str:
    """Options as readable lines, one ``key = value`` a line (nested keys dotted).

    Parameters
    ----------
    data : Mapping
        The options (e.g. a pydantic model's ``model_dump()``).
    indent : str
        Put before every line.

    Returns
    -------
    str

    Examples
    --------
    >>> print(key_values({"samples": 20, "radii": [0.1, 0.2], "gains": {"a": [1, 2]},
    ...                   "horizon": None, "sampling": "sphere"}))
      samples = 20
      radii = 0.1, 0.2
      gains.a = 1, 2
      horizon = none (the default)
      sampling = sphere
    """
    lines: list[str] = []

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict) and value:
            for key, item in value.items():
                walk(f"{prefix}.{key}" if prefix else str(key), item)
            return
        if value is None:
            text = "none (the default)"
        elif isinstance(value, (list, tuple)):
            text = ", ".join(number(v, 6, floats_only=True) for v in value) or "none"
        else:
            text = number(value, 6, floats_only=True, yes_no=True)
        lines.append(f"{indent}{prefix} = {text}")

    walk("", data)
    return "\n".join(lines)


#: Each symbol's plain spelling (tables, messages, the command line) and its mathematics:
#: matplotlib mathtext, which is also LaTeX. The one table of the figures' labels and legends
#: (:func:`bearingcert.reports.plots.style.plot_math`) and of ``Certificate.to_latex``.
SYMBOLS: dict[str, str] = {
    "lambda_min(B_ff)": r"\lambda_{\min}(B_{ff})",
    "max_i ||u_i(t)||": r"\max_i \|u_i(t)\|",
    "||e_i(t)||": r"\|e_i(t)\|",
    "||e(t)||": r"\|e(t)\|",
    "||e(0)||": r"\|e(0)\|",
    "||e(T)||": r"\|e(T)\|",
    "||e||": r"\|e\|",
    "||xi_k(t)||": r"\|\xi_k(t)\|",
    "||xi_k||": r"\|\xi_k\|",
    "||xi||": r"\|\xi\|",
    "||u_i(t)||": r"\|u_i(t)\|",
    "||u_i||": r"\|u_i\|",
    "psitilde": r"\tilde\psi",
    "vtilde": r"\tilde v",
    "kappa1": r"\kappa_1",
    "kappa2": r"\kappa_2",
    "kappa": r"\kappa",
    "sigma": r"\sigma",
    "sqrt(eps)": r"\sqrt{\varepsilon}",
    "eps": r"\varepsilon",
    "beta": r"\beta",
    "xi": r"\xi",
    "S0": r"S_0",
    "S(t)": r"S(t)",
    "u_max": r"u_{\max}",
    "a b": r"a\,b",
    "t >= 0": r"t \geq 0",
    ">=": r"\geq",
    "<=": r"\leq",
}
_WORD = "A-Za-z0-9_"
_SYMBOL = re.compile("|".join(
    (f"(?<![{_WORD}])" if k[0].isalnum() else "") + re.escape(k)
    + (f"(?![{_WORD}])" if k[-1].isalnum() else "")
    for k in sorted(SYMBOLS, key=len, reverse=True)))


def math_text(text: str, escape: Callable[[str], str] = str) -> str:
    """Text with the plain spellings of :data:`SYMBOLS` written as mathematics (``$...$``).

    Symbols separated only by spaces share one ``$...$``; the text between them
    goes through ``escape`` (a figure's or LaTeX's escaping of spec text).

    Parameters
    ----------
    text : str
        Plain text (``"lambda_min(B_ff) >= 0.29"``).
    escape : callable
        Applied to the text that is not a symbol.

    Returns
    -------
    str

    Examples
    --------
    >>> print(math_text("lambda_min(B_ff) >= 0.2926, sigma_source"))
    $\\lambda_{\\min}(B_{ff}) \\geq$ 0.2926, sigma_source
    >>> print(math_text("||e(0)||, geometric limit"))
    $\\|e(0)\\|$, geometric limit
    """
    out: list[str] = []
    pending: list[str] = []  # symbols and the spaces between them, not yet closed

    def close() -> None:
        if pending:
            body = "".join(pending)
            out.append("$" + body.rstrip() + "$" + body[len(body.rstrip()):])
            pending.clear()

    pos = 0
    for match in _SYMBOL.finditer(text):
        gap = text[pos:match.start()]
        if pending and gap.strip() == "":
            pending.append(gap)
        else:
            close()
            out.append(escape(gap))
        pending.append(SYMBOLS[match.group(0)])
        pos = match.end()
    close()
    out.append(escape(text[pos:]))
    return "".join(out)

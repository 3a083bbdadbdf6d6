"""The values of a spec's coordinates: floats for the simulation, exact values and enclosures for the proofs.

A plain number is its own nearest double and, exactly, the decimal it is
written as; an expression goes through the whitelisting parser
(:mod:`bearingcert.symbolic.expressions`) and, when irrational, is enclosed by
outward-rounded interval arithmetic.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import sympy as sp

from bearingcert.errors import ExpressionError, SpecError
from bearingcert.symbolic.expressions import parse_expression, parse_number
from bearingcert.symbolic.intervals import interval_of
from bearingcert.types import FloatArray

__all__: list[str] = []


def _vector(values: list, p: int, where: str, symbols=(), numeric: bool = False):
    if len(values) != p:
        raise SpecError(
            f"expected {p} components for dimension {p}, got {len(values)}", field=where
        )
    out = []
    for k, v in enumerate(values):
        try:
            out.append(parse_number(v) if numeric else parse_expression(v, symbols))
        except ExpressionError as err:
            raise err.with_context(field=f"{where}[{k}]") from None
    return out


#: Integers up to this size are exact doubles (the fast path of :func:`_numbers`).
_EXACT_INT = 2**53


def _numbers(values: list, p: int, where: str) -> list[float]:
    """A numeric vector of a spec as floats: plain numbers directly, expressions parsed.

    A plain int or float is its own nearest double (what :func:`parse_number`
    returns for it); anything else goes through the expression parser.
    """
    if len(values) == p and all(
        (type(v) is float and math.isfinite(v)) or (type(v) is int and abs(v) < _EXACT_INT)
        for v in values
    ):
        return [float(v) for v in values]
    return [v for _, v in _vector(values, p, where, numeric=True)]


def _exact_number(value: object) -> sp.Expr:
    """The exact value of a spec coordinate (``parse_number(value)[0]``, plain numbers directly)."""
    if type(value) is int:
        return sp.Integer(value)
    if type(value) is float and math.isfinite(value):
        return sp.Rational(repr(value))  # the shortest decimal, as the expression parser reads it
    return parse_expression(value, ())  # validated by parse_number when the spec was built


def _plain(rows: list, p: int) -> FloatArray | None:
    """``rows`` as an (len, p) float array when every entry is a plain number, else None.

    The vectorised form of :func:`_numbers`' fast path (same test, same values):
    a finite float or an int below 2^53 is its own nearest double.
    """
    if any(len(r) != p for r in rows):
        return None
    flat = [v for r in rows for v in r]
    if not all(type(v) is float or (type(v) is int and abs(v) < _EXACT_INT) for v in flat):
        return None
    out = np.array(flat, dtype=float).reshape(len(rows), p)
    return out if np.isfinite(out).all() else None


def _enclosure(value: object) -> tuple[Fraction, Fraction]:
    """A rational enclosure ``[lo, hi]`` of a spec coordinate, exact when it is rational.

    Numbers are taken as written (a float by its shortest decimal, as the
    expression parser does); expressions are parsed and, when irrational,
    enclosed by outward-rounded interval arithmetic (200 bits, raised to
    1200 when the enclosure is wider than ``2^-100`` relative: cancellation,
    as in ``10**50*log(1 + 1/10**50)``).
    """
    if isinstance(value, bool):  # pragma: no cover - rejected by the model
        raise SpecError("a coordinate must be a number")
    if isinstance(value, int):
        q = Fraction(value)
        return q, q
    if isinstance(value, float):
        q = Fraction(repr(value))
        return q, q
    expr, _ = parse_number(value)
    if expr.is_Rational:
        q = Fraction(int(expr.p), int(expr.q))
        return q, q
    lo, hi = interval_of(expr)
    if hi - lo > Fraction(1, 2**100) * max(abs(lo), abs(hi), Fraction(1, 2**900)):
        lo, hi = interval_of(expr, 1200)
    return lo, hi


def _square(iv: tuple[Fraction, Fraction]) -> tuple[Fraction, Fraction]:
    lo, hi = iv
    if lo >= 0:
        return lo * lo, hi * hi
    if hi <= 0:
        return hi * hi, lo * lo
    return Fraction(0), max(lo * lo, hi * hi)

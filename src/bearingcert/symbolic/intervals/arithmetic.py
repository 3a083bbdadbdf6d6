"""Interval arithmetic for spec expressions: the interval table of the one walker.

The parsed sympy expressions of a spec (:mod:`bearingcert.symbolic.expressions`)
are compiled by the walker of :mod:`bearingcert.symbolic.backends` into
closures over :mod:`mpmath.iv` intervals, whose endpoints are rounded
outward, so the value of an expression on a box is *contained* in the
computed interval (:func:`compile_interval`, :func:`enclose`); a constant's
rigorous rational enclosure (:func:`interval_of`).

Supported nodes: ``Add``, ``Mul``, ``Pow`` (integer, rational and symbolic
exponents), ``sin``, ``cos``, ``tan``, ``asin``, ``acos``, ``atan``,
``atan2``, ``sinh``, ``cosh``, ``tanh``, ``exp``, ``log``, ``Abs``,
``sign``, ``Min``, ``Max``, integers, rationals, floats, ``pi``, ``E`` and
symbols — everything :func:`~bearingcert.symbolic.expressions.parse_expression`
can produce. Anything else raises :class:`IntervalUnsupported`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from typing import Any

import sympy as sp
from mpmath import iv, mp

from bearingcert.errors import ExpressionError
from bearingcert.rounding import float_down, float_up
from bearingcert.symbolic.backends import compile_expression

__all__ = [
    "INTERVAL_OPS",
    "IntervalUnsupported",
    "compile_interval",
    "enclose",
    "interval_of",
]

_Interval = Any  # an mpmath.iv.mpf
_Evaluator = Callable[[Sequence[_Interval]], _Interval]


class IntervalUnsupported(ValueError):
    """An expression uses a node the interval evaluator cannot enclose."""


class _DomainError(ArithmeticError):
    """The expression is not real-valued on (part of) the box."""


# ---------------------------------------------------------------------------
# interval helpers (raw mpmath endpoints, no float rounding)


def _lo(x: _Interval):
    return mp.make_mpf(x._mpi_[0])


def _hi(x: _Interval):
    return mp.make_mpf(x._mpi_[1])


def _make(lo, hi) -> _Interval:
    return iv.make_mpf((lo._mpf_, hi._mpf_))


def _hull(*xs: _Interval) -> _Interval:
    return _make(min(_lo(x) for x in xs), max(_hi(x) for x in xs))


def _point(value: float) -> _Interval:
    return iv.mpf(float(value))


_ENTIRE = None  # built lazily: iv.mpf(['-inf', 'inf'])


def _entire() -> _Interval:
    global _ENTIRE
    if _ENTIRE is None:
        _ENTIRE = iv.mpf(["-inf", "inf"])
    return _ENTIRE


def _monotone(point_fn: Callable[[_Interval], _Interval], increasing: bool) -> Callable:
    """Enclosure of a monotone function from rigorous point enclosures at the endpoints."""

    def fn(x: _Interval) -> _Interval:
        a, b = point_fn(_make(_lo(x), _lo(x))), point_fn(_make(_hi(x), _hi(x)))
        return _hull(a, b) if increasing else _hull(b, a)

    return fn


def _check_unit(x: _Interval) -> None:
    if _lo(x) < -1 or _hi(x) > 1:
        raise _DomainError("argument outside [-1, 1]")


def _sqrt_point(x: _Interval) -> _Interval:
    if _lo(x) < 0:
        raise _DomainError("square root of a negative number")
    return iv.sqrt(x)


def _asin_point(x: _Interval) -> _Interval:
    return iv.atan2(x, _sqrt_point(1 - x * x))


def _acos_point(x: _Interval) -> _Interval:
    return iv.atan2(_sqrt_point(1 - x * x), x)


def _asin(x: _Interval) -> _Interval:
    _check_unit(x)
    return _monotone(_asin_point, True)(x)


def _acos(x: _Interval) -> _Interval:
    _check_unit(x)
    return _monotone(_acos_point, False)(x)


_atan = _monotone(lambda x: iv.atan2(x, iv.mpf(1)), True)
#: Beyond this magnitude exp is not evaluated: exp(cosh(2^53)) has an exponent of some
#: 10^16 bits (a MemoryError). Above it, exp is enclosed by [exp(lower end), +inf]; below
#: its negative, by [0, exp(upper end)] (exp is increasing; exp(+-2^40) is cheap).
_EXP_MAX_ARGUMENT = mp.mpf(2) ** 40


def _exp(x: _Interval) -> _Interval:
    lo, hi = _lo(x), _hi(x)
    if -_EXP_MAX_ARGUMENT <= lo and hi <= _EXP_MAX_ARGUMENT:
        return iv.exp(x)
    cap = _EXP_MAX_ARGUMENT
    bottom = mp.mpf(0) if lo < -cap else _lo(iv.exp(_make(min(lo, cap), min(lo, cap))))
    top = mp.inf if hi > cap else _hi(iv.exp(_make(max(hi, -cap), max(hi, -cap))))
    return _make(bottom, top)


_sinh = _monotone(lambda x: (_exp(x) - _exp(-x)) / 2, True)
_tanh = _monotone(lambda x: 1 - 2 / (_exp(2 * x) + 1), True)


#: Beyond this magnitude a trigonometric argument is not reduced: the reduction needs pi
#: to about as many bits as the argument's exponent (sin(cosh(2^53)) would compute pi to
#: 10^16 bits), so sin and cos are enclosed by [-1, 1] and tan by the whole line.
_TRIG_MAX_MAGNITUDE = mp.mpf(2) ** 4096


def _huge(x: _Interval) -> bool:
    return not (abs(_lo(x)) < _TRIG_MAX_MAGNITUDE and abs(_hi(x)) < _TRIG_MAX_MAGNITUDE)


def _sin(x: _Interval) -> _Interval:
    return _make(mp.mpf(-1), mp.mpf(1)) if _huge(x) else iv.sin(x)


def _cos(x: _Interval) -> _Interval:
    return _make(mp.mpf(-1), mp.mpf(1)) if _huge(x) else iv.cos(x)


def _tan(x: _Interval) -> _Interval:
    return _entire() if _huge(x) else iv.tan(x)


def _cosh(x: _Interval) -> _Interval:
    lo, hi = _lo(x), _hi(x)
    point = lambda v: (_exp(_make(v, v)) + _exp(-_make(v, v))) / 2  # noqa: E731
    top = _hull(point(lo), point(hi))
    if lo <= 0 <= hi:
        return _make(mp.mpf(1), _hi(top))
    return top


def _log(x: _Interval) -> _Interval:
    if _lo(x) <= 0:
        raise _DomainError("logarithm of a non-positive number")
    return iv.log(x)


def _atan2(y: _Interval, x: _Interval) -> _Interval:
    full = _make(-_hi(iv.pi), _hi(iv.pi))
    # the branch cut (x < 0, y = 0) or the origin inside the box: the whole range
    if _lo(x) < 0 and _lo(y) < 0 <= _hi(y):
        return full
    if _lo(x) <= 0 <= _hi(x) and _lo(y) <= 0 <= _hi(y):
        return full
    out = iv.atan2(y, x)
    return out if _lo(out) <= _hi(out) else full


def _sign(x: _Interval) -> _Interval:
    lo, hi = _lo(x), _hi(x)
    a = -1 if lo < 0 else (0 if lo == 0 else 1)
    b = 1 if hi > 0 else (0 if hi == 0 else -1)
    return iv.mpf([a, b])


def _min(*xs: _Interval) -> _Interval:
    return _make(min(_lo(x) for x in xs), min(_hi(x) for x in xs))


def _max(*xs: _Interval) -> _Interval:
    return _make(max(_lo(x) for x in xs), max(_hi(x) for x in xs))


def _pow_rational(base: _Interval, p: int, q: int) -> _Interval:
    """``base**(p/q)`` with q > 1 (sympy's principal branch: real only for base >= 0)."""
    lo, hi = _lo(base), _hi(base)
    if lo < 0:
        raise _DomainError("fractional power of a negative number")
    r = mp.mpf(p) / q

    def point(v):
        if v == 0:
            if p < 0:
                return _entire()
            return iv.mpf(0)
        pv = _make(v, v)
        if q == 2:
            return iv.sqrt(pv) ** p
        return _exp(iv.mpf(p) / q * iv.log(pv))

    a, b = point(lo), point(hi)
    return _hull(a, b) if r > 0 else _hull(b, a)


def _pow_general(base: _Interval, expo: _Interval) -> _Interval:
    if _lo(base) <= 0:
        raise _DomainError("real power of a non-positive number")
    return _exp(expo * iv.log(base))


_UNARY: Mapping[type, Callable[[_Interval], _Interval]] = {
    sp.sin: _sin,
    sp.cos: _cos,
    sp.tan: _tan,
    sp.exp: _exp,
    sp.log: _log,
    sp.asin: _asin,
    sp.acos: _acos,
    sp.atan: _atan,
    sp.sinh: _sinh,
    sp.cosh: _cosh,
    sp.tanh: _tanh,
    sp.Abs: abs,
    sp.sign: _sign,
}


def _constant(expr: sp.Expr) -> _Interval:
    if expr.is_Integer:
        return iv.mpf(int(expr))
    if expr.is_Rational:
        return iv.mpf(int(expr.p)) / iv.mpf(int(expr.q))
    if expr.is_Float:
        value = mp.mpf(expr._mpf_)
        one_ulp = iv.mpf([1 - mp.mpf(2) ** -52, 1 + mp.mpf(2) ** -52])
        return iv.mpf([value, value]) * one_ulp
    if expr is sp.pi:
        return iv.pi
    if expr is sp.E:
        return iv.e
    raise IntervalUnsupported(f"constant {expr} is not supported by the interval evaluator")


#: The interval back end's table for the one walker
#: (:func:`bearingcert.symbolic.backends.compile_expression`): outward-rounded
#: enclosures, domain errors where an expression is not real-valued.
INTERVAL_OPS: Mapping[Any, Callable[..., Any]] = {
    **_UNARY,
    sp.atan2: _atan2,
    sp.Min: _min,
    sp.Max: _max,
    "const": _constant,
    "pow": lambda b, n: b**n,
    "inv": lambda b: b**-1,
    "sqrt": lambda b: _pow_rational(b, 1, 2),
    "pow_rational": _pow_rational,
    "pow_real": _pow_general,
}


def compile_interval(expr: sp.Expr, symbols: Sequence[sp.Symbol]) -> _Evaluator:
    """Compile a sympy expression into an interval evaluator.

    The sympy tree is walked once; the returned closure takes one
    :class:`mpmath.iv.mpf` per symbol (in the order of ``symbols``) and
    returns an interval that contains every value of the expression on the
    box. It raises ``ArithmeticError`` where the expression is not
    real-valued on (part of) the box.

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    symbols : sequence of sympy.Symbol
        The symbols, in the order the evaluator takes their intervals.

    Returns
    -------
    callable
        ``f(intervals) -> mpmath.iv.mpf``.

    Raises
    ------
    IntervalUnsupported
        If the expression uses a node without an interval enclosure.
    ExpressionError
        If the expression uses a symbol not in ``symbols``.

    Examples
    --------
    >>> from mpmath import iv
    >>> t = sp.Symbol("t", real=True)
    >>> f = compile_interval(sp.sin(t) ** 2 + 1, [t])
    >>> f([iv.mpf([0, 4])])
    mpi('1.0', '2.0')
    """
    index = {s: k for k, s in enumerate(symbols)}
    extra = sorted(str(s) for s in sp.sympify(expr).free_symbols if s not in index)
    if extra:
        raise ExpressionError(f"unexpected symbol(s) {', '.join(extra)} (allowed: "
                              f"{', '.join(str(s) for s in symbols)})")
    fn = compile_expression(expr, tuple(symbols), INTERVAL_OPS, unsupported=IntervalUnsupported)
    return lambda env: fn(*env)


def _safe_eval(f: _Evaluator, env: Sequence[_Interval]) -> _Interval:
    try:
        return f(env)
    except (ArithmeticError, ValueError):
        # not real-valued on (part of) the box, or an mpmath domain error
        return _entire()


def enclose(expr: sp.Expr, box: Mapping[sp.Symbol, tuple[float, float]]) -> tuple[float, float]:
    """Return a rigorous enclosure ``[lo, hi]`` of an expression over a box.

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    box : mapping of sympy.Symbol to (float, float)
        The interval of every symbol of the expression.

    Returns
    -------
    (float, float)
        Floats rounded outward from the interval endpoints: every value of
        the expression on the box lies between them (``(-inf, inf)`` where
        the expression is not real-valued or not bounded on the box).

    Raises
    ------
    IntervalUnsupported
        If the expression uses a node without an interval enclosure.

    Examples
    --------
    >>> t = sp.Symbol("t", real=True)
    >>> enclose(1 / (t + 1), {t: (0.0, 3.0)})
    (0.25, 1.0)
    """
    symbols = list(box)
    f = compile_interval(expr, symbols)
    out = _safe_eval(f, [iv.mpf([float(a), float(b)]) for a, b in box.values()])
    return float_down(_lo(out)), float_up(_hi(out))


#: Working precision (bits) of :func:`interval_of`'s enclosure of an irrational constant.
_IV_PREC = 200
#: Constant enclosures :func:`interval_of` keeps (least recently used dropped first).
_ENCLOSURES_KEPT = 4096


def _raw_to_fraction(raw: tuple) -> Fraction:
    sign, man, exp, _ = raw
    value = Fraction(man) * (Fraction(2) ** exp)
    return -value if sign else value


def interval_of(expr: sp.Expr, prec: int = _IV_PREC) -> tuple[Fraction, Fraction]:
    """Return a rigorous rational enclosure ``[lo, hi]`` of a constant expression.

    Rational numbers are returned exactly (``lo == hi``); anything else is
    evaluated in :mod:`mpmath` interval arithmetic by the shared walker
    :func:`compile_interval`.

    Parameters
    ----------
    expr : sympy.Expr
        A real constant (as produced by the spec parser,
        :func:`bearingcert.symbolic.expressions.parse_expression`).
    prec : int
        Working precision in bits.

    Returns
    -------
    tuple of fractions.Fraction

    Examples
    --------
    >>> lo, hi = interval_of(sp.sqrt(2))
    >>> lo <= Fraction(14142135623730951, 10**16) and lo * lo <= 2 <= hi * hi
    True
    >>> interval_of(sp.Rational(1, 3))
    (Fraction(1, 3), Fraction(1, 3))
    """
    expr = sp.sympify(expr)
    if expr.is_Rational:
        q = Fraction(int(expr.p), int(expr.q))
        return q, q
    if expr.is_Float:
        num, den = sp.Rational(expr).as_numer_denom()
        q = Fraction(int(num), int(den))
        return q, q
    return _enclosure(expr, int(prec))


@functools.lru_cache(maxsize=_ENCLOSURES_KEPT)
def _enclosure(expr: sp.Expr, prec: int) -> tuple[Fraction, Fraction]:
    """:func:`interval_of` of a constant that is not a number: compiled and evaluated once
    per expression and precision (a campaign asks for the same targets' enclosures at every
    start near its certified radius; the enclosure depends on nothing else)."""
    old = iv.prec
    iv.prec = prec
    try:
        x = compile_interval(expr, [])([])
    finally:
        iv.prec = old
    lo, hi = (_raw_to_fraction(r) for r in x._mpi_)
    return lo, hi

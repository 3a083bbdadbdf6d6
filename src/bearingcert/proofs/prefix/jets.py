"""Ball arithmetic (python-flint ``arb``) for spec expressions: first derivatives, Taylor series.

The validated transient (:mod:`bearingcert.proofs.prefix`) needs rigorous enclosures of
``psi_i(x_i, t)``, ``psitilde(t)`` and their first partial derivatives over boxes. Both come
from the one sympy walker (:func:`bearingcert.symbolic.backends.compile_expression`) with the
table below: :data:`JET_OPS` evaluates on ``arb`` balls (outward-rounded by construction) and
on :class:`Jet` (a ball value with a gradient of balls: forward-mode automatic
differentiation, so no derivative is taken by computer algebra). A node the table does not know
raises :class:`~bearingcert.symbolic.intervals.IntervalUnsupported` ("not enclosable"), and a
ball on which a function is not real-analytic (``log`` of a ball containing 0, ``Abs`` across 0)
raises :class:`NotEnclosable`: the proof then stops, it never guesses.

:data:`SERIES_OPS` is the same table for truncated Taylor series in one variable
(``flint.arb_series``, Taylor-mode differentiation): the series of a function along a
polynomial curve, whose coefficients at a ball of expansion points enclose the Taylor
coefficients at every point of the ball (what a Lagrange remainder needs, docs/theory.md 16.6).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import sympy as sp
from flint import arb, arb_series, fmpq

from bearingcert.symbolic.backends import compile_expression
from bearingcert.symbolic.intervals import IntervalUnsupported

__all__ = ["JET_OPS", "SERIES_OPS", "Jet", "NotEnclosable", "arb_constant", "compile_jet",
           "compile_series", "arb_hull"]


class NotEnclosable(ArithmeticError):
    """A function is evaluated on a ball where it is not smooth or not real (the proof stops)."""


def arb_constant(node: sp.Basic) -> arb:
    """A rigorous ball around a numeric sympy leaf.

    Parameters
    ----------
    node : sympy.Basic
        An integer, rational, float (its decimal text is what the spec meant: the ball
        covers one unit in the last place around the float), ``pi`` or ``E``.

    Returns
    -------
    flint.arb

    Examples
    --------
    >>> arb_constant(sp.Rational(1, 3)).contains(fmpq(1, 3))
    True
    >>> arb_constant(sp.pi).contains(arb("3.14159265358979323"))
    True
    """
    if node.is_Integer:
        return arb(int(node))
    if node.is_Rational:
        return arb(fmpq(int(node.p), int(node.q)))
    if node.is_Float:
        v = float(node)
        return arb(v, abs(v) * 2.0**-52)
    if node is sp.pi:
        return arb.pi()
    if node is sp.E:
        return arb(1).exp()
    raise IntervalUnsupported(f"constant {node} is not supported by the ball evaluator")


def arb_hull(lo: float, hi: float) -> arb:
    """The ball containing the float interval ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : float
        The ends (``lo <= hi``).

    Returns
    -------
    flint.arb

    Examples
    --------
    >>> b = arb_hull(1.0, 3.0)
    >>> b.contains(1), b.contains(3), b.contains(3.5)
    (True, True, False)
    """
    return arb(lo).union(arb(hi))


def _excludes_zero(x: arb) -> bool:
    return x > 0 or x < 0


def _log(x: arb) -> arb:
    if not x > 0:
        raise NotEnclosable("log of a ball that is not positive")
    return x.log()


def _sqrt(x: arb) -> arb:
    if not x >= 0:
        raise NotEnclosable("sqrt of a ball that is not non-negative")
    return x.sqrt()


def _inv(x: arb) -> arb:
    if not _excludes_zero(x):
        raise NotEnclosable("division by a ball containing 0")
    return 1 / x


def _abs(x: arb) -> arb:
    if not _excludes_zero(x):
        raise NotEnclosable("Abs of a ball containing 0 (not differentiable there)")
    return x if x > 0 else -x


def _sign(x: arb) -> arb:
    if not _excludes_zero(x):
        raise NotEnclosable("sign of a ball containing 0")
    return arb(1) if x > 0 else arb(-1)


def _unit(x: arb) -> arb:
    if not (x > -1 and x < 1):
        raise NotEnclosable("asin/acos outside (-1, 1)")
    return x


def _arb_pow(b: arb, k: int) -> arb:
    return b**k if k >= 0 else _inv(b) ** (-k)


class Jet:
    """A ball value with its gradient (forward-mode differentiation in ball arithmetic).

    Parameters
    ----------
    value : flint.arb
        The value's enclosure.
    grad : tuple of flint.arb
        The enclosures of the partial derivatives.

    Examples
    --------
    >>> x = Jet.variable(arb(2), 0, 2)
    >>> y = Jet.variable(arb(3), 1, 2)
    >>> f = x * y + x ** 2
    >>> f.value.contains(10), f.grad[0].contains(7), f.grad[1].contains(2)
    (True, True, True)
    """

    __slots__ = ("value", "grad")

    def __init__(self, value: arb, grad: tuple[arb, ...]) -> None:
        self.value = value
        self.grad = grad

    @classmethod
    def variable(cls, value: arb, index: int, size: int) -> "Jet":
        """The jet of the ``index``-th of ``size`` variables.

        Parameters
        ----------
        value : flint.arb
            Its ball.
        index, size : int
            Which variable, of how many.

        Returns
        -------
        Jet
        """
        return cls(value, tuple(arb(1) if k == index else arb(0) for k in range(size)))

    def _lift(self, other: Any) -> "Jet":
        if isinstance(other, Jet):
            return other
        return Jet(other if isinstance(other, arb) else arb(other), (arb(0),) * len(self.grad))

    def _chain(self, value: arb, slope: arb) -> "Jet":
        return Jet(value, tuple(slope * g for g in self.grad))

    def __add__(self, other: Any) -> "Jet":
        o = self._lift(other)
        return Jet(self.value + o.value, tuple(a + b for a, b in zip(self.grad, o.grad)))

    __radd__ = __add__

    def __neg__(self) -> "Jet":
        return Jet(-self.value, tuple(-g for g in self.grad))

    def __sub__(self, other: Any) -> "Jet":
        return self + (-self._lift(other))

    def __rsub__(self, other: Any) -> "Jet":
        return self._lift(other) - self

    def __mul__(self, other: Any) -> "Jet":
        o = self._lift(other)
        return Jet(self.value * o.value,
                   tuple(a * o.value + self.value * b for a, b in zip(self.grad, o.grad)))

    __rmul__ = __mul__

    def reciprocal(self) -> "Jet":
        """``1 / self``.

        Returns
        -------
        Jet
        """
        r = _inv(self.value)
        return self._chain(r, -r * r)

    def __truediv__(self, other: Any) -> "Jet":
        return self * self._lift(other).reciprocal()

    def __rtruediv__(self, other: Any) -> "Jet":
        return self._lift(other) * self.reciprocal()

    def __pow__(self, k: int) -> "Jet":
        if k < 0:
            return self.reciprocal() ** (-k)
        if k == 0:
            return self._lift(arb(1))
        return self._chain(self.value**k, k * self.value ** (k - 1))


def _jet_fn(value: Callable[[arb], arb], slope: Callable[[arb, arb], arb]) -> Callable:
    def fn(x: Any) -> Any:
        if not isinstance(x, Jet):
            return value(x if isinstance(x, arb) else arb(x))
        v = value(x.value)
        return x._chain(v, slope(x.value, v))
    return fn


def _jet_pick(better: Callable[[arb, arb], bool],
              value: Callable[[Any], arb] | None = None) -> Callable[..., Any]:
    def pick(*xs: Any) -> Any:
        vals = [value(x) if value is not None else x.value if isinstance(x, Jet) else x
                for x in xs]
        chosen = 0
        for k in range(1, len(xs)):
            if better(vals[k], vals[chosen]):
                chosen = k
            elif not better(vals[chosen], vals[k]):
                raise NotEnclosable("Min/Max of overlapping balls (not differentiable there)")
        return xs[chosen]
    return pick


def _rpow(base: Any, expo: Any) -> Any:
    log_b = JET_OPS[sp.log](base)
    return JET_OPS[sp.exp](log_b * expo)


#: The walker's table for :class:`Jet` (values and first derivatives).
JET_OPS: Mapping[Any, Callable[..., Any]] = {
    sp.sin: _jet_fn(arb.sin, lambda x, v: x.cos()),
    sp.cos: _jet_fn(arb.cos, lambda x, v: -x.sin()),
    sp.tan: _jet_fn(arb.tan, lambda x, v: 1 + v * v),
    sp.atan: _jet_fn(arb.atan, lambda x, v: 1 / (1 + x * x)),
    sp.asin: _jet_fn(lambda x: _unit(x).asin(), lambda x, v: 1 / (1 - x * x).sqrt()),
    sp.acos: _jet_fn(lambda x: _unit(x).acos(), lambda x, v: -1 / (1 - x * x).sqrt()),
    sp.sinh: _jet_fn(arb.sinh, lambda x, v: x.cosh()),
    sp.cosh: _jet_fn(arb.cosh, lambda x, v: x.sinh()),
    sp.tanh: _jet_fn(arb.tanh, lambda x, v: 1 - v * v),
    sp.exp: _jet_fn(arb.exp, lambda x, v: v),
    sp.log: _jet_fn(_log, lambda x, v: 1 / x),
    sp.Abs: _jet_fn(_abs, lambda x, v: _sign(x)),
    sp.sign: _jet_fn(_sign, lambda x, v: arb(0)),
    sp.Min: _jet_pick(lambda x, y: x < y), sp.Max: _jet_pick(lambda x, y: x > y),
    "const": arb_constant,
    "pow": lambda b, k: b**k if isinstance(b, Jet) else _arb_pow(b, k),
    "inv": lambda b: b.reciprocal() if isinstance(b, Jet) else _inv(b),
    "sqrt": _jet_fn(_sqrt, lambda x, v: 1 / (2 * v) if v > 0 else _inv(arb(0))),
    "pow_rational": lambda b, p, q: _rpow(b, arb(fmpq(p, q))),
    "pow_real": _rpow,
}


def compile_jet(expr: sp.Expr, symbols: Sequence[sp.Symbol],
                ops: Mapping[Any, Callable[..., Any]] | None = None) -> Callable[..., Any]:
    """Compile an expression into a function of :class:`Jet` (value and gradient).

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    symbols : sequence of sympy.Symbol
        Its arguments, in order.
    ops : mapping, optional
        The walker's table; default :data:`JET_OPS` (:func:`compile_series` passes
        :data:`SERIES_OPS`).

    Returns
    -------
    callable
        ``fn(*jets) -> Jet or arb`` (a constant expression gives a ball).

    Examples
    --------
    >>> x, t = sp.symbols("x t")
    >>> f = compile_jet(x * sp.sin(t), [x, t])
    >>> out = f(Jet.variable(arb(2), 0, 2), Jet.variable(arb(0), 1, 2))
    >>> out.grad[0].contains(0), out.grad[1].contains(2)
    (True, True)
    """
    return compile_expression(sp.sympify(expr), tuple(symbols),
                              JET_OPS if ops is None else ops, unsupported=IntervalUnsupported)


def _head(x: Any) -> arb:
    """The constant term of a series (the values over the ball of expansion points)."""
    return x.coeffs()[0] if isinstance(x, arb_series) and len(x) else (
        x if isinstance(x, arb) else arb(0) if isinstance(x, arb_series) else arb(x))


def _series_fn(value: Callable[[arb], arb], on_series: Callable[[arb_series], arb_series],
               check: Callable[[arb], None] | None = None) -> Callable:
    def fn(x: Any) -> Any:
        if check is not None:
            check(_head(x))
        if not isinstance(x, arb_series):
            return value(x if isinstance(x, arb) else arb(x))
        return on_series(x)
    return fn


def _positive(x: arb) -> None:
    if not x > 0:
        raise NotEnclosable("log or sqrt of a ball that is not positive")


def _nonzero(x: arb) -> None:
    if not _excludes_zero(x):
        raise NotEnclosable("division, Abs or sign of a ball containing 0")


def _open_unit(x: arb) -> None:
    _unit(x)


def _series_pow(b: Any, k: int) -> Any:
    if k < 0:
        _nonzero(_head(b))
    if not isinstance(b, arb_series):
        return _arb_pow(b if isinstance(b, arb) else arb(b), k)
    return b**k


def _series_exp(x: Any) -> Any:
    return x.exp() if isinstance(x, arb_series) else (x if isinstance(x, arb) else arb(x)).exp()


def _series_rpow(base: Any, expo: Any) -> Any:
    return _series_exp(SERIES_OPS[sp.log](base) * expo)


def _sinh(x: arb_series) -> arb_series:
    e = x.exp()
    return (e - 1 / e) / 2


def _cosh(x: arb_series) -> arb_series:
    e = x.exp()
    return (e + 1 / e) / 2


def _tanh(x: arb_series) -> arb_series:
    e = (-2 * x).exp()  # bounded for x >= 0; the sign flip keeps it bounded for x < 0
    if _head(x) < 0:
        e = (2 * x).exp()
        return (e - 1) / (e + 1)
    return (1 - e) / (1 + e)


def _sign_series(x: arb_series) -> arb_series:
    return x * 0 + (1 if _head(x) > 0 else -1)


#: The walker's table for truncated Taylor series (``flint.arb_series``) in one variable.
SERIES_OPS: Mapping[Any, Callable[..., Any]] = {
    sp.sin: _series_fn(arb.sin, arb_series.sin),
    sp.cos: _series_fn(arb.cos, arb_series.cos),
    sp.tan: _series_fn(arb.tan, arb_series.tan, lambda x: _nonzero(x.cos())),
    sp.atan: _series_fn(arb.atan, arb_series.atan),
    sp.asin: _series_fn(lambda x: _unit(x).asin(), arb_series.asin, _open_unit),
    sp.acos: _series_fn(lambda x: _unit(x).acos(), arb_series.acos, _open_unit),
    sp.sinh: _series_fn(arb.sinh, _sinh),
    sp.cosh: _series_fn(arb.cosh, _cosh),
    sp.tanh: _series_fn(arb.tanh, _tanh),
    sp.exp: _series_fn(arb.exp, arb_series.exp),
    sp.log: _series_fn(arb.log, arb_series.log, _positive),
    sp.Abs: _series_fn(_abs, lambda x: x if _head(x) > 0 else -x, _nonzero),
    sp.sign: _series_fn(_sign, _sign_series, _nonzero),
    sp.Min: _jet_pick(lambda x, y: x < y, _head),
    sp.Max: _jet_pick(lambda x, y: x > y, _head),
    "const": arb_constant,
    "pow": _series_pow,
    "inv": lambda b: _series_pow(b, -1),
    "sqrt": _series_fn(arb.sqrt, arb_series.sqrt, _positive),
    "pow_rational": lambda b, p, q: _series_rpow(b, arb(fmpq(p, q))),
    "pow_real": _series_rpow,
}


def compile_series(expr: sp.Expr, symbols: Sequence[sp.Symbol]) -> Callable[..., Any]:
    """:func:`compile_jet` with the :data:`SERIES_OPS` table: a function of ``arb_series``.

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    symbols : sequence of sympy.Symbol
        Its arguments, in order (their values: series of one length, or balls).

    Returns
    -------
    callable
        ``fn(*series) -> arb_series or arb`` (a constant expression gives a ball).

    Examples
    --------
    >>> t = sp.Symbol("t")
    >>> out = compile_series(sp.sin(t) * t, [t])(arb_series([arb(0), arb(1)], prec=4))
    >>> [c.contains(v) for c, v in zip(out.coeffs(), (0, 0, 1))]
    [True, True, True]
    """
    return compile_jet(expr, symbols, SERIES_OPS)

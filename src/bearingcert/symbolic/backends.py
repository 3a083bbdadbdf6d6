"""Sympy expressions as NumPy, CasADi or interval code: ONE walker, one table per back end.

:func:`compile_expression` walks a sympy tree once and returns a Python
function of the symbols' values; a back end is a table of operations
(:data:`NUMPY_OPS`, :data:`CASADI_OPS`, and ``INTERVAL_OPS`` in
:mod:`bearingcert.symbolic.intervals`). :func:`sympy_to_backend` is the same
walker applied once to given values. Only the node types the spec parser
produces are accepted; nothing is evaluated as text. A sub-expression that
occurs more than once is evaluated once per call (a CasADi graph keeps its
shared nodes).

The table's keys: sympy function classes (``sp.sin`` ...), and
``"const"`` (a numeric leaf), ``"pow"`` (``b ** k`` for an integer ``k``),
``"inv"`` (``1 / b``), ``"sqrt"``, ``"pow_rational"`` (``b ** (p/q)``),
``"pow_real"`` (``b ** e``, ``e`` an expression).

``floor`` and ``ceiling`` are not in the spec grammar, but sympy produces them
(``integrate(atan(tan(t)))``); the NumPy and CasADi tables evaluate them (both
exact on floats). A node a table lacks raises ``unsupported``: for the interval
table that is :class:`~bearingcert.symbolic.intervals.IntervalUnsupported`, which
the proofs report as "not enclosable" (not proven), never as bad input.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from bearingcert.errors import ExpressionError

__all__ = ["CASADI_OPS", "NUMPY_OPS", "sympy_to_backend", "compile_expression", "float_constant"]


def _fold(func: Callable[[Any, Any], Any]) -> Callable[..., Any]:
    def folded(*args: Any) -> Any:
        out = args[0]
        for arg in args[1:]:
            out = func(out, arg)
        return out

    return folded


def float_constant(node: sp.Basic) -> float:
    """A numeric leaf (integer, rational, float, ``pi``, ``E``) as a finite float.

    Parameters
    ----------
    node : sympy.Basic
        The leaf.

    Returns
    -------
    float

    Raises
    ------
    ExpressionError
        If it is not a finite real number.

    Examples
    --------
    >>> float_constant(sp.Rational(1, 4)), float_constant(sp.pi) == math.pi
    (0.25, True)
    """
    value = complex(node)
    if value.imag != 0.0 or not math.isfinite(value.real):
        raise ExpressionError(f"constant {node} is not a finite real number")
    return value.real


#: Elementary functions of the CasADi backend, by sympy class.
CASADI_OPS: Mapping[Any, Callable[..., Any]] = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan,
    sp.asin: ca.asin, sp.acos: ca.acos, sp.atan: ca.atan, sp.atan2: ca.atan2,
    sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh,
    sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign,
    sp.Min: _fold(ca.fmin), sp.Max: _fold(ca.fmax),
    sp.floor: ca.floor, sp.ceiling: ca.ceil,
    "sqrt": ca.sqrt, "pow": lambda base, k: base**k, "const": float_constant,
}

#: Elementary functions of the NumPy backend, by sympy class.
NUMPY_OPS: Mapping[Any, Callable[..., Any]] = {
    sp.sin: np.sin, sp.cos: np.cos, sp.tan: np.tan,
    sp.asin: np.arcsin, sp.acos: np.arccos, sp.atan: np.arctan, sp.atan2: np.arctan2,
    sp.sinh: np.sinh, sp.cosh: np.cosh, sp.tanh: np.tanh,
    sp.exp: np.exp, sp.log: np.log, sp.Abs: np.abs, sp.sign: np.sign,
    sp.Min: _fold(np.minimum), sp.Max: _fold(np.maximum),
    sp.floor: np.floor, sp.ceiling: np.ceil,
    "sqrt": np.sqrt, "pow": lambda base, k: np.power(np.asarray(base, dtype=float), k),
    "const": float_constant,
}


def sympy_to_backend(
    expr: sp.Expr,
    values: Mapping[sp.Symbol, Any],
    ops: Mapping[Any, Callable[..., Any]] = CASADI_OPS,
) -> Any:
    """Convert a sympy expression with values for its symbols (the walker applied once).

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    values : mapping of sympy.Symbol to object
        What each free symbol stands for: CasADi symbols or matrices, NumPy
        arrays or floats. Operations are elementwise, so matrix values give
        a vectorised result.
    ops : mapping
        The back end's table (:data:`CASADI_OPS` or :data:`NUMPY_OPS`).

    Returns
    -------
    object
        The converted expression (a float for a constant).

    Raises
    ------
    ExpressionError
        For a node type or a symbol without a value.

    Examples
    --------
    >>> x = sp.Symbol("x")
    >>> sympy_to_backend(sp.sin(x) / 2 + x**2, {x: np.array([0.0, 2.0])}, NUMPY_OPS)
    array([0.        , 4.45464871])
    >>> str(sympy_to_backend(sp.Max(x, 1), {x: ca.SX.sym("y")}))
    'fmax(1,y)'
    """
    symbols = tuple(values)
    return compile_expression(expr, symbols, ops)(*(values[s] for s in symbols))


def compile_expression(
    expr: sp.Expr,
    symbols: tuple[sp.Symbol, ...],
    ops: Mapping[Any, Callable[..., Any]] = NUMPY_OPS,
    unsupported: type[Exception] = ExpressionError,
) -> Callable[..., Any]:
    """Walk a sympy tree once and return a Python function of the symbols' values.

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    symbols : tuple of sympy.Symbol
        The arguments of the returned function, in order.
    ops : mapping
        The back end's table (:data:`NUMPY_OPS`, :data:`CASADI_OPS` or
        :data:`bearingcert.symbolic.intervals.INTERVAL_OPS`).
    unsupported : type of Exception
        Raised for a node the table has no operation for.

    Returns
    -------
    callable
        ``fn(*values)``.

    Raises
    ------
    ExpressionError
        For a symbol not in ``symbols``.

    Examples
    --------
    >>> x, t = sp.symbols("x t")
    >>> fn = compile_expression(sp.sin(x) / (t + 1), (x, t))
    >>> float(fn(np.pi / 2, 1.0))
    0.5
    """
    index = {sym: k for k, sym in enumerate(symbols)}
    root = sp.sympify(expr)
    counts: dict[sp.Basic, int] = {}
    for node in sp.preorder_traversal(root):
        counts[node] = counts.get(node, 0) + 1
    memo: dict[sp.Basic, Callable[[tuple, dict], Any]] = {}
    const = ops.get("const", float_constant)
    power = ops.get("pow")

    def leaf_or_op(node: sp.Basic) -> Callable[[tuple, dict], Any]:
        if node.is_Symbol:
            if node not in index:
                raise ExpressionError(f"symbol '{node}' has no value here")
            k = index[node]
            return lambda env, cache: env[k]
        if node.is_Number or isinstance(node, sp.NumberSymbol):
            value = const(node)
            return lambda env, cache: value
        if isinstance(node, (sp.Add, sp.Mul)):
            parts = [build(a) for a in node.args]
            if isinstance(node, sp.Add):
                def add(env: tuple, cache: dict) -> Any:
                    out = parts[0](env, cache)
                    for part in parts[1:]:
                        out = out + part(env, cache)
                    return out
                return add

            def mul(env: tuple, cache: dict) -> Any:
                out = parts[0](env, cache)
                for part in parts[1:]:
                    out = out * part(env, cache)
                return out
            return mul
        if isinstance(node, sp.Pow):
            base_expr, expo = node.args
            if base_expr == sp.E:
                exp_, fe = ops[sp.exp], build(expo)
                return lambda env, cache: exp_(fe(env, cache))
            fb = build(base_expr)
            if expo.is_Integer:
                k = int(expo)
                if k == -1:
                    inv = ops.get("inv", lambda b: 1.0 / b)
                    return lambda env, cache: inv(fb(env, cache))
                return lambda env, cache: power(fb(env, cache), k)
            if expo == sp.Rational(1, 2):
                root_ = ops["sqrt"]
                return lambda env, cache: root_(fb(env, cache))
            if expo.is_Rational:
                p, q = int(expo.p), int(expo.q)
                rat = ops.get("pow_rational", lambda b, p_, q_: power(b, p_ / q_))
                return lambda env, cache: rat(fb(env, cache), p, q)
            real = ops.get("pow_real", power)
            fe = build(expo)
            return lambda env, cache: real(fb(env, cache), fe(env, cache))
        func = ops.get(type(node))
        if func is None:
            raise unsupported(f"'{type(node).__name__}' cannot be converted by this back end")
        args = [build(a) for a in node.args]
        return lambda env, cache: func(*[a(env, cache) for a in args])

    def build(node: sp.Basic) -> Callable[[tuple, dict], Any]:
        if node in memo:
            return memo[node]
        fn = leaf_or_op(node)
        if counts.get(node, 0) > 1 and not (node.is_Symbol or node.is_Number):
            inner = fn

            def fn(env: tuple, cache: dict, _inner=inner, _key=node) -> Any:
                if _key not in cache:
                    cache[_key] = _inner(env, cache)
                return cache[_key]
        memo[node] = fn
        return fn

    root_fn = build(root)
    return lambda *values: root_fn(values, {})

"""Sympy expressions as NumPy, CasADi or Python code, by one explicit walk of the tree.

:func:`sympy_to_backend` converts an expression once, with values for its
symbols (CasADi symbols, NumPy arrays); :func:`compile_expression` walks the
tree once and returns a Python function (for right-hand sides evaluated many
times). Only the node types the spec parser produces are accepted; nothing is
evaluated as text. The interval back end is :mod:`bearingcert.symbolic.intervals`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from bearingcert.errors import ExpressionError

__all__ = ["CASADI_OPS", "NUMPY_OPS", "sympy_to_backend", "compile_expression"]


def _fold(func: Callable[[Any, Any], Any]) -> Callable[..., Any]:
    def folded(*args: Any) -> Any:
        out = args[0]
        for arg in args[1:]:
            out = func(out, arg)
        return out

    return folded


#: Elementary functions of the CasADi backend, by sympy class.
CASADI_OPS: Mapping[Any, Callable[..., Any]] = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan,
    sp.asin: ca.asin, sp.acos: ca.acos, sp.atan: ca.atan, sp.atan2: ca.atan2,
    sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh,
    sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign,
    sp.Min: _fold(ca.fmin), sp.Max: _fold(ca.fmax),
    "sqrt": ca.sqrt, "pow": lambda base, k: base**k,
}

#: Elementary functions of the NumPy backend, by sympy class.
NUMPY_OPS: Mapping[Any, Callable[..., Any]] = {
    sp.sin: np.sin, sp.cos: np.cos, sp.tan: np.tan,
    sp.asin: np.arcsin, sp.acos: np.arccos, sp.atan: np.arctan, sp.atan2: np.arctan2,
    sp.sinh: np.sinh, sp.cosh: np.cosh, sp.tanh: np.tanh,
    sp.exp: np.exp, sp.log: np.log, sp.Abs: np.abs, sp.sign: np.sign,
    sp.Min: _fold(np.minimum), sp.Max: _fold(np.maximum),
    "sqrt": np.sqrt, "pow": lambda base, k: np.power(np.asarray(base, dtype=float), k),
}


def sympy_to_backend(
    expr: sp.Expr,
    values: Mapping[sp.Symbol, Any],
    ops: Mapping[Any, Callable[..., Any]] = CASADI_OPS,
) -> Any:
    """Convert a sympy expression by walking its expression tree.

    Only the node types the spec parser can produce are accepted: numbers
    (integers, rationals, floats, ``pi``, ``E``), symbols, ``Add``, ``Mul``,
    ``Pow`` and the functions in ``ops``. Nothing is evaluated as text.

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    values : mapping of sympy.Symbol to object
        What each free symbol stands for: CasADi symbols or matrices, NumPy
        arrays or floats. Operations are elementwise, so matrix values give
        a vectorised result.
    ops : mapping of sympy function class to callable
        The backend's elementary functions (:data:`CASADI_OPS` or
        :data:`NUMPY_OPS`).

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
    memo: dict[sp.Basic, Any] = {}

    def walk(node: sp.Basic) -> Any:
        if node in memo:
            return memo[node]
        out = convert(node)
        memo[node] = out
        return out

    def convert(node: sp.Basic) -> Any:
        if node.is_Number or isinstance(node, sp.NumberSymbol):
            value = complex(node)
            if value.imag != 0.0 or not math.isfinite(value.real):
                raise ExpressionError(f"constant {node} is not a finite real number")
            return value.real
        if node.is_Symbol:
            if node not in values:
                raise ExpressionError(f"symbol '{node}' has no value here")
            return values[node]
        if isinstance(node, sp.Add):
            args = [walk(a) for a in node.args]
            out = args[0]
            for arg in args[1:]:
                out = out + arg
            return out
        if isinstance(node, sp.Mul):
            args = [walk(a) for a in node.args]
            out = args[0]
            for arg in args[1:]:
                out = out * arg
            return out
        if isinstance(node, sp.Pow):
            base, expo = node.args
            if base == sp.E:
                return ops[sp.exp](walk(expo))
            b = walk(base)
            if expo == sp.Rational(1, 2):
                return ops["sqrt"](b)
            if expo.is_Integer:
                k = int(expo)
                return 1.0 / b if k == -1 else ops["pow"](b, k)
            return ops["pow"](b, walk(expo))
        func = ops.get(type(node))
        if func is None:
            raise ExpressionError(f"'{type(node).__name__}' cannot be converted for simulation")
        return func(*[walk(a) for a in node.args])

    return walk(sp.sympify(expr))


def compile_expression(
    expr: sp.Expr,
    symbols: tuple[sp.Symbol, ...],
    ops: Mapping[Any, Callable[..., Any]] = NUMPY_OPS,
) -> Callable[..., Any]:
    """Walk a sympy tree once and return a Python function of the symbols' values.

    The result evaluates the same operations as :func:`sympy_to_backend`,
    without touching sympy again (for right-hand sides called many times).

    Parameters
    ----------
    expr : sympy.Expr
        The expression.
    symbols : tuple of sympy.Symbol
        The arguments of the returned function, in order.
    ops : mapping
        The backend's functions (:data:`NUMPY_OPS` or :data:`CASADI_OPS`).

    Returns
    -------
    callable
        ``fn(*values)``.

    Examples
    --------
    >>> x, t = sp.symbols("x t")
    >>> fn = compile_expression(sp.sin(x) / (t + 1), (x, t))
    >>> float(fn(np.pi / 2, 1.0))
    0.5
    """
    index = {sym: k for k, sym in enumerate(symbols)}
    memo: dict[sp.Basic, Callable[[tuple], Any]] = {}

    def build(node: sp.Basic) -> Callable[[tuple], Any]:
        if node in memo:
            return memo[node]
        if node.is_Symbol:
            if node not in index:
                raise ExpressionError(f"symbol '{node}' has no value here")
            k = index[node]
            fn: Callable[[tuple], Any] = lambda env: env[k]  # noqa: E731
        elif not node.free_symbols:
            value = sympy_to_backend(node, {}, ops)
            fn = lambda env: value  # noqa: E731
        elif isinstance(node, (sp.Add, sp.Mul)):
            parts = [build(a) for a in node.args]
            if isinstance(node, sp.Add):
                def fn(env: tuple) -> Any:
                    out = parts[0](env)
                    for part in parts[1:]:
                        out = out + part(env)
                    return out
            else:
                def fn(env: tuple) -> Any:
                    out = parts[0](env)
                    for part in parts[1:]:
                        out = out * part(env)
                    return out
        elif isinstance(node, sp.Pow) and node.args[1].is_Integer:
            base, k = build(node.args[0]), int(node.args[1])
            power = ops["pow"]
            fn = (lambda env: 1.0 / base(env)) if k == -1 else (lambda env: power(base(env), k))
        elif isinstance(node, sp.Pow) and node.args[1] == sp.Rational(1, 2):
            base, root = build(node.args[0]), ops["sqrt"]
            fn = lambda env: root(base(env))  # noqa: E731
        elif isinstance(node, sp.Pow):
            base, expo, power = build(node.args[0]), build(node.args[1]), ops["pow"]
            if node.args[0] == sp.E:
                exp_ = ops[sp.exp]
                fn = lambda env: exp_(expo(env))  # noqa: E731
            else:
                fn = lambda env: power(base(env), expo(env))  # noqa: E731
        else:
            func = ops.get(type(node))
            if func is None:
                raise ExpressionError(f"'{type(node).__name__}' cannot be converted for simulation")
            args = [build(a) for a in node.args]
            fn = lambda env: func(*[a(env) for a in args])  # noqa: E731
        memo[node] = fn
        return fn

    root_fn = build(sp.sympify(expr))
    return lambda *values: root_fn(values)

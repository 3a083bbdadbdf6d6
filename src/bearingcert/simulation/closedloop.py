"""The closed loop (11) as a vectorised CasADi expression.

The right-hand side is built once per formation from whole-matrix
operations: the positions are a ``p x n`` matrix ``X``; the edge vectors
are gathered by column indexing (``Y = X[:, heads] - X[:, tails]``); the
bearing errors ``xi`` and the term ``a xi + b Psi(xi)`` are ``p x m``
matrices; the scatter to the robots is one product with the sparse
(constant) incidence matrix, ``U = -(a xi + b Psi) H`` — so the tail ``i``
of edge ``(i, j)`` gets ``+(a xi_ij + b Psi)`` and the head gets the
opposite, as in THEORY.md. No dense ``pn x pn`` matrix is formed and
the expression graph grows linearly with ``m``.

The followers' ``psi_i`` are converted from the parsed sympy expressions by
an explicit walk of sympy's expression tree (:func:`sympy_to_backend`); the
followers that share the spec's ``dynamics.default`` are converted in one
walk with the robot id ``i`` as a row vector, so the paper's
``0.5*sin(i*x1)/(t+1)`` costs one conversion for any number of robots.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sps
import sympy as sp

from bearingcert.analysis.graph import edge_lengths, incidence_matrix
from bearingcert.datatypes import FloatArray, IntArray, Law
from bearingcert.errors import ExpressionError, SpecError
from bearingcert.spec.expressions import ROBOT_ID, TIME, parse_expression, position_symbols
from bearingcert.spec.formation import Formation

__all__ = [
    "ClosedLoop",
    "build_closed_loop",
    "sympy_to_backend",
    "compile_expression",
    "CASADI_OPS",
    "NUMPY_OPS",
    "target_bearings",
    "leader_displacement",
    "follower_dynamics_groups",
    "check_initial_positions",
]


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


def target_bearings(formation: Formation) -> FloatArray:
    """Return the target bearings ``z*_k`` of every edge.

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    ndarray, shape (m, p)

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> target_bearings(load_formation("paper-case1"))[0]
    array([1., 0.])
    """
    edges = formation.edges
    y = formation.targets[edges[:, 1]] - formation.targets[edges[:, 0]]
    return y / np.linalg.norm(y, axis=1, keepdims=True)


def leader_displacement(formation: Formation) -> tuple[sp.Expr, ...] | None:
    """Return ``d(t) = integral_0^t v(s) ds`` of the moving leaders, symbolically.

    The targets move with the leaders: ``x*(t) = x*(0) + d(t)``.

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    tuple of sympy.Expr or None
        One expression in ``t`` per coordinate; ``()`` for fixed leaders;
        None when sympy finds no closed form (the caller then uses the
        integrated leader positions instead).

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> leader_displacement(load_formation("paper-case2"))[0]
    t/10
    """
    if formation.leader_velocity is None:
        return ()
    out = []
    s = sp.Symbol("s_", real=True)
    for v in formation.leader_velocity:
        try:
            d = sp.integrate(v.subs(TIME, s), (s, 0, TIME))
        except (ValueError, TypeError, NotImplementedError, RecursionError):
            return None
        if d.has(sp.Integral) or d.has(sp.Piecewise):
            return None
        out.append(sp.sympify(d))
    return tuple(out)


def follower_dynamics_groups(
    formation: Formation,
) -> tuple[tuple[sp.Expr, ...] | None, IntArray, FloatArray, IntArray]:
    """Split the followers into those on ``dynamics.default`` and those with overrides.

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    default : tuple of sympy.Expr or None
        The default ``psi`` with the robot id ``i`` still symbolic, or None.
    default_followers : ndarray of int
        Follower positions (0 .. n_f-1) that use the default.
    default_ids : ndarray of float
        The value of ``i`` for each of them (the integer id, or the
        1-based position in the spec for named robots, as in the spec).
    override_followers : ndarray of int
        Follower positions with their own expressions (or no dynamics).

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> d, cols, ids, rest = follower_dynamics_groups(load_formation("paper-case1"))
    >>> d[0], ids.tolist(), rest.tolist()
    (sin(i*x1)/(2*(t + 1)), [3.0, 4.0, 5.0, 6.0, 7.0, 8.0], [])
    """
    spec = formation.spec
    p = formation.dimension
    dyn = dict(spec.dynamics or {})
    default_text = dyn.pop("default", None)
    override_keys = {str(k) for k in dyn}
    follower_rows = [k for k, r in enumerate(spec.robots) if r.role == "follower"]
    default = None
    if default_text is not None:
        syms = (TIME, ROBOT_ID, *position_symbols(p))
        default = tuple(parse_expression(v, syms) for v in default_text)
    cols, ids, rest = [], [], []
    for pos, k in enumerate(follower_rows):
        robot = spec.robots[k]
        if default is not None and str(robot.id) not in override_keys:
            cols.append(pos)
            ids.append(float(robot.id) if isinstance(robot.id, int) else float(k + 1))
        else:
            rest.append(pos)
    return (
        default,
        np.asarray(cols, dtype=np.int64),
        np.asarray(ids, dtype=float),
        np.asarray(rest, dtype=np.int64),
    )


def check_initial_positions(formation: Formation, initial: FloatArray | None = None) -> None:
    """Refuse initial positions where two neighbours coincide (bearing undefined).

    Parameters
    ----------
    formation : Formation
        The formation.
    initial : ndarray, shape (n, p), optional
        Initial positions; default ``formation.initial``.

    Raises
    ------
    SpecError
        Naming the robots and the field of the second robot's initial position.
    """
    x0 = formation.initial if initial is None else np.asarray(initial, dtype=float)
    if formation.m == 0:
        return
    lengths = edge_lengths(x0, formation.edges)
    scale = max(1.0, float(np.abs(x0).max()))
    bad = np.flatnonzero(lengths <= 1e-12 * scale)
    if bad.size:
        i, j = formation.edges[int(bad[0])]
        ids = formation.ids
        row = next(k for k, r in enumerate(formation.spec.robots) if r.id == ids[j])
        raise SpecError(
            f"robots {ids[i]!r} and {ids[j]!r} start at the same position: bearing undefined",
            field=f"robots[{row}].initial",
            file=formation.source,
        )


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The closed loop (11) of a formation as CasADi functions.

    The state is the positions of all robots, robot after robot:
    ``x = (x_1, ..., x_n)`` with ``x_i`` in R^p (leaders first).

    Attributes
    ----------
    formation : Formation
        The formation.
    law : str
        ``"compensated"`` (law (3)) or ``"plain"`` (b = 0).
    a, b : float
        The gains used (``b = 0`` for the plain law).
    regularization : float
        ``eps`` in ``xi / (||xi||^2 + eps)``; 0 is the paper's exact law.
    t, x : casadi.SX
        The time and state symbols.
    ode : casadi.SX
        The right-hand side in ``t`` and ``x``.
    rhs : casadi.Function
        ``(t, x) -> dx/dt``.
    control : casadi.Function
        ``(t, x) -> U`` (p x n): the control ``u_i`` of every robot (zero for leaders).
    psi : casadi.Function
        ``(t, x) -> Psi`` (p x n_f): the followers' ``psi_i(x_i, t)``.
    bound : casadi.Function
        ``t -> psitilde(t)``.
    build_time_s : float
        Wall time of the construction.
    """

    formation: Formation
    law: Law
    a: float
    b: float
    regularization: float
    t: Any
    x: Any
    ode: Any
    rhs: Any
    control: Any
    psi: Any
    bound: Any
    build_time_s: float

    @property
    def n_states(self) -> int:
        """Number of states ``n p``."""
        return self.formation.n * self.formation.dimension


def _psi_matrix(formation: Formation, t: Any, X: Any) -> Any:
    """The followers' psi as a p x n_f SX matrix (vectorised over the default group)."""
    p, nl, nf = formation.dimension, formation.n_leaders, formation.n_followers
    xs = position_symbols(p)
    if formation.psi_is_zero:
        return ca.SX.zeros(p, nf)
    default, cols, ids, rest = follower_dynamics_groups(formation)
    blocks: list[Any] = []
    if cols.size:
        Xd = X[:, (nl + cols).tolist()]
        values = {TIME: t, ROBOT_ID: ca.DM(ids).T}
        values.update({xs[k]: Xd[k, :] for k in range(p)})
        rows = []
        for k in range(p):
            r = sympy_to_backend(default[k], values, CASADI_OPS)
            r = ca.SX(r)
            if r.shape != (1, cols.size):
                r = ca.repmat(r, 1, cols.size)
            rows.append(r)
        blocks.append(ca.vertcat(*rows))
    for pos in rest.tolist():  # followers with their own expressions: one walk each
        values = {TIME: t}
        values.update({xs[k]: X[k, nl + pos] for k in range(p)})
        blocks.append(ca.vertcat(
            *[ca.SX(sympy_to_backend(e, values, CASADI_OPS)) for e in formation.dynamics[pos]]
        ))
    order = np.concatenate([cols, rest])
    psi = ca.horzcat(*blocks)
    if np.array_equal(order, np.arange(nf)):
        return psi
    return psi[:, np.argsort(order).tolist()]


def build_closed_loop(
    formation: Formation,
    *,
    law: Law | None = None,
    regularization: float | None = None,
) -> ClosedLoop:
    """Build the closed loop (11) of a formation as CasADi functions.

    Parameters
    ----------
    formation : Formation
        The formation.
    law : {"compensated", "plain"}, optional
        The control law; default ``formation.simulation.law``. ``"plain"``
        sets ``b = 0`` (the bearing-only law without compensation).
    regularization : float, optional
        ``eps >= 0`` of the compensation term; default
        ``formation.simulation.regularization``.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    SpecError
        For a negative regularisation or an unknown law.
    ExpressionError
        If an expression cannot be converted.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> loop = build_closed_loop(load_formation("paper-case1"))
    >>> dx = loop.rhs(0.0, loop.formation.initial.ravel())
    >>> dx.shape, float(dx[0]), float(dx[1])   # the fixed leader does not move
    ((16, 1), 0.0, 0.0)
    """
    start = time.perf_counter()
    sim = formation.simulation
    law = sim.law if law is None else law
    if law not in ("compensated", "plain"):
        raise SpecError(f"unknown law {law!r} (use 'compensated' or 'plain')", field="simulation.law")
    eps = float(sim.regularization if regularization is None else regularization)
    if not (eps >= 0.0 and math.isfinite(eps)):
        raise SpecError(f"must be a finite number >= 0, got {eps}", field="simulation.regularization")
    n, p, nl = formation.n, formation.dimension, formation.n_leaders
    a, b = formation.gains
    if law == "plain":
        b = 0.0
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", n * p)
    X = ca.reshape(x, p, n)  # column i is robot i
    bound_sx = ca.SX(sympy_to_backend(formation.bound, {TIME: t}, CASADI_OPS))

    if formation.m:
        edges = formation.edges
        Y = X[:, edges[:, 1].tolist()] - X[:, edges[:, 0].tolist()]
        length = ca.sqrt(ca.sum1(Y * Y))
        xi = Y / ca.repmat(length, p, 1) - ca.DM(target_bearings(formation).T)
        term = a * xi
        if b != 0.0:
            nxi2 = ca.repmat(ca.sum1(xi * xi), p, 1)
            if eps > 0.0:
                comp = xi / (nxi2 + eps)
            else:  # the paper's law: Psi(0) = 0
                comp = ca.if_else(nxi2 > 0, xi / ca.if_else(nxi2 > 0, nxi2, 1), 0)
            term = term + (b * bound_sx**2) * comp
        minus_h = ca.DM(sps.csc_matrix(-incidence_matrix(edges, n)))
        U = ca.mtimes(term, minus_h)
    else:
        U = ca.SX.zeros(p, n)
    Uf = U[:, nl:]
    psi = _psi_matrix(formation, t, X)
    if formation.leader_velocity is not None:
        v = ca.vertcat(
            *[ca.SX(sympy_to_backend(e, {TIME: t}, CASADI_OPS)) for e in formation.leader_velocity]
        )
        lead = ca.repmat(v, 1, nl)
    else:
        lead = ca.SX.zeros(p, nl)
    dX = ca.horzcat(lead, Uf + psi)
    ode = ca.reshape(dX, n * p, 1)
    control = ca.horzcat(ca.SX.zeros(p, nl), Uf)
    return ClosedLoop(
        formation=formation,
        law=law,
        a=float(a),
        b=float(b),
        regularization=eps,
        t=t,
        x=x,
        ode=ode,
        rhs=ca.Function("rhs", [t, x], [ode], ["t", "x"], ["dx"]),
        control=ca.Function("control", [t, x], [control], ["t", "x"], ["u"]),
        psi=ca.Function("psi", [t, x], [psi], ["t", "x"], ["psi"]),
        bound=ca.Function("bound", [t], [bound_sx], ["t"], ["psitilde"]),
        build_time_s=time.perf_counter() - start,
    )

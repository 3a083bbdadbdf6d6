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
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sps
import sympy as sp

from bearingcert.errors import SpecError
from bearingcert.rigidity.graph import edge_lengths, incidence_matrix
from bearingcert.spec.expressions import (
    ROBOT_ID,
    TIME,
    position_symbols,
)
from bearingcert.spec.formation import Formation
from bearingcert.symbolic.backends import CASADI_OPS, sympy_to_backend
from bearingcert.types import FloatArray, Law

__all__ = [
    "ClosedLoop",
    "build_closed_loop",
    "target_bearings",
    "leader_displacement",
    "check_initial_positions",
]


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
    groups = formation.dynamics_groups
    default, cols, ids, rest = (groups.default, groups.default_followers,
                                 groups.default_ids, groups.override_followers)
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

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

The gains ``a`` and ``b`` of a law with
:attr:`~bearingcert.dynamics.laws.ControlLaw.runtime_gains` (the built-in ones) are
CasADi symbols, :attr:`ClosedLoop.gains`, that the integrator takes as parameters: one
build, one integrator and one compiled right-hand side serve every gain point of a
formation (:meth:`Simulator.run(x0, gains=...) <bearingcert.simulation.Simulator.run>`).
Only whether ``b`` is 0 shapes the expressions (``b = 0`` drops the compensation
term). A symbol evaluates the same IEEE-754 operations as the constant it replaces,
so the trajectories are the same bits (``tests/test_simulation.py`` compares them).

Built with ``runtime_parameters=True``, the declared dynamics parameters (the spec's
``parameters:``) are CasADi symbols too, :attr:`ClosedLoop.parameters`: the followers'
``psi`` is converted from the expressions with the parameters kept symbolic
(:attr:`~bearingcert.model.formation.Formation.dynamics_class`), and a formation that
differs only in the parameters' values runs on the same loop
(:meth:`ClosedLoop.parameter_values`) when its own expressions, converted with its values,
are the parametric ones with the values put in (CasADi's structural equality, checked once
per formation): then the operations are the same and so are the bits. Where they are not
(sympy folds a parameter into a sum or into other numbers, e.g. ``2*k*(x1 + 1)`` becomes
``0.6*x1 + 0.6``), or a value is 0 (CasADi drops ``0*x``), the formation needs its own loop.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sps

from bearingcert.dynamics.laws import ControlLaw, get_law
from bearingcert.errors import ArgumentError, SpecError
from bearingcert.graph import coincident_edges, incidence_matrix
from bearingcert.symbolic.expressions import (
    ROBOT_ID,
    TIME,
    parameter_symbols,
    position_symbols,
)
from bearingcert.model.formation import Formation
from bearingcert.symbolic.backends import CASADI_OPS, sympy_to_backend
from bearingcert.types import FloatArray, Law

__all__ = [
    "ClosedLoop",
    "build_closed_loop",
    "target_bearings",
    "initial_state",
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
    >>> from bearingcert.model import load_formation
    >>> target_bearings(load_formation("paper-case1"))[0]
    array([1., 0.])
    """
    edges = formation.edges
    y = formation.targets[edges[:, 1]] - formation.targets[edges[:, 0]]
    return y / np.linalg.norm(y, axis=1, keepdims=True)


def initial_state(formation: Formation, x0: FloatArray | None = None) -> FloatArray:
    """Return the initial positions, from the spec or from ``x0``, checked.

    Parameters
    ----------
    formation : Formation
        The formation.
    x0 : array_like, shape (n, p) or (n_f, p), optional
        Initial positions replacing the spec's: of every robot (the leaders'
        rows must equal the spec's), or of the followers only. Default: the
        spec's ``initial`` positions.

    Returns
    -------
    ndarray, shape (n, p)

    Raises
    ------
    ArgumentError
        For a wrong shape, non-finite values, leaders moved away from the
        spec's, or two neighbours at the same position.
    SpecError
        When the spec's own initial positions put two neighbours together.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("square")
    >>> initial_state(f, f.targets[f.n_leaders:] + 0.1).shape
    (4, 2)
    """
    n, p, nl = formation.n, formation.dimension, formation.n_leaders
    if x0 is None:
        x = formation.initial.copy()
    else:
        arr = np.asarray(x0, dtype=float)
        if arr.shape == (n, p):
            x = arr.copy()
            if not np.array_equal(x[:nl], formation.initial[:nl]):
                raise ArgumentError("x0: the leaders' rows differ from the spec's leader positions "
                                    "(give the followers' rows only, shape (n_f, p))")
        elif arr.shape == (n - nl, p):
            x = formation.initial.copy()
            x[nl:] = arr
        else:
            raise ArgumentError(f"x0 must have shape ({n}, {p}) or ({n - nl}, {p}), "
                                f"got {arr.shape}")
        if not np.all(np.isfinite(x)):
            raise ArgumentError("x0 must be finite (no NaN or infinity)")
    bad = coincident_edges(x, formation.edges)
    if bad.size:
        i, j = formation.edges[int(bad[0])]
        ids = formation.ids
        message = f"robots {ids[i]!r} and {ids[j]!r} start at the same position: bearing undefined"
        if x0 is not None:
            raise ArgumentError(f"x0: {message}")
        row = next(k for k, r in enumerate(formation.spec.robots) if r.id == ids[j])
        box = formation.start_enclosure()
        lo, hi = box.exact_lo, box.exact_hi
        if box.exact and lo and any(hi[i][c] < lo[j][c] or hi[j][c] < lo[i][c] for c in range(p)):
            message = (f"robots {ids[i]!r} and {ids[j]!r} start at distinct positions (exactly) "
                       "that round to the same doubles: the simulated start puts them together "
                       "and the bearing between them is undefined in floating point")
        raise SpecError(message, field=f"robots[{row}].initial", file=formation.source)
    return x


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
        The registered name of the control law (:mod:`bearingcert.dynamics.laws`).
    a, b : float
        The gains the law uses (``b = 0`` for a law without compensation).
    regularization : float
        ``eps`` in ``xi / (||xi||^2 + eps)``; 0 is the paper's exact law.
    t, x : casadi.SX
        The time and state symbols.
    ode : casadi.SX
        The right-hand side in ``t`` and ``x`` (the formation's gains).
    rhs : casadi.Function
        ``(t, x) -> dx/dt`` (the formation's gains).
    control : casadi.Function
        ``(t, x) -> U`` (p x n): the control ``u_i`` of every robot (zero for leaders),
        with the formation's gains.
    gains : casadi.SX
        The runtime parameters ``(a, b)`` (2 x 1) when the law takes its gains at run
        time (:attr:`~bearingcert.dynamics.laws.ControlLaw.runtime_gains`), else 0 x 1
        (the gains are constants of the expressions).
    parametric_ode : casadi.SX
        The right-hand side in ``t``, ``x`` and :attr:`gains` (what is integrated).
    parametric_control : casadi.Function
        ``(t, x, gains) -> U``.
    psi : casadi.Function
        ``(t, x) -> Psi`` (p x n_f): the followers' ``psi_i(x_i, t)``.
    bound : casadi.Function
        ``t -> psitilde(t)``.
    build_time_s : float
        Wall time of the construction.
    parameters : casadi.SX
        The runtime dynamics parameters (K x 1, in :attr:`parameter_names`' order), 0 x 1
        without (module docstring).
    parameter_names : tuple of str
        Their names.
    parametric_psi : casadi.SX
        ``Psi`` in ``t``, ``x`` and :attr:`parameters` (p x n_f).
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
    gains: Any = None
    parametric_ode: Any = None
    parametric_control: Any = None
    parameters: Any = None
    parameter_names: tuple[str, ...] = ()
    parametric_psi: Any = None
    _accepted: dict[int, tuple[Formation, FloatArray]] = field(default_factory=dict,
                                                               repr=False)

    @property
    def n_states(self) -> int:
        """Number of states ``n p``."""
        return self.formation.n * self.formation.dimension

    def gain_values(self, gains: tuple[float, float] | None = None) -> FloatArray:
        """The values of :attr:`gains` for the spec's gains ``(a, b)``.

        Parameters
        ----------
        gains : tuple of float, optional
            The spec's ``(a, b)``; default the formation's. The law's effective gains
            are used (``b = 0`` for a law that ignores it).

        Returns
        -------
        ndarray, shape (2,) or (0,)

        Raises
        ------
        ArgumentError
            For gains this closed loop cannot take at run time: another ``(a, b)`` when
            the law has no runtime gains, or ``b = 0`` against a loop built with
            ``b != 0`` (or the reverse: ``b = 0`` drops the compensation term from
            the expressions).

        Examples
        --------
        >>> from bearingcert.model import load_formation
        >>> loop = build_closed_loop(load_formation("paper-case1"))
        >>> loop.gain_values().tolist(), loop.gain_values((3.0, 0.5)).tolist()
        ([10.0, 2.0], [3.0, 0.5])
        """
        spec = self.formation.gains if gains is None else gains
        a, b = get_law(self.law).effective_gains(*spec)
        if self.gains.numel() == 0:
            if (a, b) != (self.a, self.b):
                raise ArgumentError(f"gains: law {self.law!r} takes no runtime gains; this "
                                    f"closed loop was built for a = {self.a:g}, b = {self.b:g}")
            return np.zeros(0)
        if (b == 0.0) != (self.b == 0.0):
            raise ArgumentError(f"gains: b = {b:g} against a closed loop built with "
                                f"b = {self.b:g} (b = 0 drops the compensation term: "
                                "build one for each)")
        return np.array([a, b], dtype=float)

    def parameter_values(self, formation: Formation | None = None) -> FloatArray:
        """The values of :attr:`parameters` for a formation's dynamics parameters.

        Parameters
        ----------
        formation : Formation, optional
            A formation that differs from the loop's only in its parameters' values (a
            campaign's parameter point); default the loop's own.

        Returns
        -------
        ndarray, shape (K,)

        Raises
        ------
        ArgumentError
            When this loop cannot run ``formation``'s dynamics: it has no runtime
            parameters, declares other ones, a value is 0 or not finite, or its
            expressions with its values are not the parametric ones with the values put
            in (module docstring); checked once per formation.

        Examples
        --------
        >>> from bearingcert.model import load_formation
        >>> loop = build_closed_loop(load_formation("square-class"), runtime_parameters=True)
        >>> loop.parameter_names, loop.parameter_values().tolist()
        (('k',), [0.05])
        """
        f = self.formation if formation is None else formation
        if f is self.formation and not self.parameter_names:
            return np.zeros(0)
        hit = self._accepted.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        if tuple(f.parameters) != self.parameter_names:
            raise ArgumentError(f"dynamics: parameters {tuple(f.parameters)} against the "
                                f"closed loop's runtime parameters {self.parameter_names} "
                                "(build_closed_loop(..., runtime_parameters=True))")
        values = np.array([float(f.parameters[k]) for k in self.parameter_names], dtype=float)
        if not np.all(np.isfinite(values) & (values != 0.0)):
            raise ArgumentError("dynamics: a parameter value of 0 (or not finite) is folded "
                                "into the expressions: build a closed loop for it")
        if f is not self.formation:
            if _beside_dynamics(f) != _beside_dynamics(self.formation):
                raise ArgumentError("dynamics: the formation differs from the closed loop's "
                                    "in more than its parameters' values and gains")
        if f is not self.formation and self.parameter_names:
            X = ca.reshape(self.x, f.dimension, f.n)
            own = _psi_matrix(f, self.t, X)
            put = ca.substitute(self.parametric_psi, self.parameters, ca.DM(values))
            if own.shape != put.shape or not all(
                    ca.is_equal(own[i], put[i], _EQUAL_DEPTH) for i in range(own.numel())):
                raise ArgumentError("dynamics: the formation's expressions with its parameter "
                                    "values are not the parametric ones with the values put "
                                    "in: build a closed loop for it")
        self._accepted[id(f)] = (f, values)
        return values


def _beside_dynamics(formation: Formation) -> dict[str, Any]:
    """The formation's spec but its parameters' values and its gains."""
    data = formation.spec.model_dump()
    data["gains"] = None
    data["parameters"] = {k: v.get("range") for k, v in (data.get("parameters") or {}).items()}
    return data


#: How deep :meth:`ClosedLoop.parameter_values` compares two expression graphs.
_EQUAL_DEPTH = 1_000_000


def _psi_matrix(formation: Formation, t: Any, X: Any, parameters: dict | None = None) -> Any:
    """The followers' psi as a p x n_f SX matrix (vectorised over the default group); with
    ``parameters`` (sympy symbol -> SX) from the expressions with the parameters symbolic."""
    p, nl, nf = formation.dimension, formation.n_leaders, formation.n_followers
    xs = position_symbols(p)
    if formation.psi_is_zero:
        return ca.SX.zeros(p, nf)
    groups = formation.dynamics_groups
    default, cols, ids, rest = (groups.default, groups.default_followers,
                                 groups.default_ids, groups.override_followers)
    exprs = formation.dynamics
    if parameters:
        default, exprs = formation.dynamics_class.default, formation.dynamics_class.rows
    blocks: list[Any] = []
    if cols.size:
        Xd = X[:, (nl + cols).tolist()]
        values = {TIME: t, ROBOT_ID: ca.DM(ids).T, **(parameters or {})}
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
        values = {TIME: t, **(parameters or {})}
        values.update({xs[k]: X[k, nl + pos] for k in range(p)})
        blocks.append(ca.vertcat(
            *[ca.SX(sympy_to_backend(e, values, CASADI_OPS)) for e in exprs[pos]]
        ))
    order = np.concatenate([cols, rest])
    psi = ca.horzcat(*blocks)
    if np.array_equal(order, np.arange(nf)):
        return psi
    return psi[:, np.argsort(order).tolist()]


def build_closed_loop(
    formation: Formation,
    *,
    law: str | ControlLaw | None = None,
    regularization: float | None = None,
    runtime_parameters: bool = False,
) -> ClosedLoop:
    """Build the closed loop (11) of a formation as CasADi functions.

    Parameters
    ----------
    formation : Formation
        The formation.
    law : str or ControlLaw, optional
        A registered control law (:mod:`bearingcert.dynamics.laws`); default
        ``formation.simulation.law``.
    regularization : float, optional
        ``eps >= 0`` of the compensation term; default
        ``formation.simulation.regularization``.
    runtime_parameters : bool
        Take the declared dynamics parameters as runtime parameters
        (:attr:`ClosedLoop.parameters`; module docstring) when the formation's own
        expressions are the parametric ones with its values put in; else (or without
        declared ranges) the loop has none.

    Returns
    -------
    ClosedLoop

    Raises
    ------
    ArgumentError
        For a negative regularisation or an unknown law.
    ExpressionError
        If an expression cannot be converted.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> loop = build_closed_loop(load_formation("paper-case1"))
    >>> dx = loop.rhs(0.0, loop.formation.initial.ravel())
    >>> dx.shape, float(dx[0]), float(dx[1])   # the fixed leader does not move
    ((16, 1), 0.0, 0.0)
    """
    start = time.perf_counter()
    sim = formation.simulation
    control_law = get_law(sim.law if law is None else law)
    eps = float(sim.regularization if regularization is None else regularization)
    if not (eps >= 0.0 and math.isfinite(eps)):
        raise ArgumentError(f"regularization must be a finite number >= 0, got {eps}")
    n, p, nl = formation.n, formation.dimension, formation.n_leaders
    a, b = control_law.effective_gains(*formation.gains)
    if control_law.runtime_gains:
        gains = ca.SX.sym("gains", 2)
        ga, gb = gains[0], (gains[1] if b != 0.0 else 0.0)
    else:
        gains, ga, gb = ca.SX(0, 1), a, b
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", n * p)
    X = ca.reshape(x, p, n)  # column i is robot i
    bound_sx = ca.SX(sympy_to_backend(formation.bound, {TIME: t}, CASADI_OPS))

    if formation.m:
        edges = formation.edges
        Y = X[:, edges[:, 1].tolist()] - X[:, edges[:, 0].tolist()]
        length = ca.sqrt(ca.sum1(Y * Y))
        xi = Y / ca.repmat(length, p, 1) - ca.DM(target_bearings(formation).T)
        term = control_law.casadi_term(xi, a=ga, b=gb, psitilde=bound_sx, eps=eps)
        minus_h = ca.DM(sps.csc_matrix(-incidence_matrix(edges, n)))
        U = ca.mtimes(term, minus_h)
    else:
        U = ca.SX.zeros(p, n)
    Uf = U[:, nl:]
    psi = _psi_matrix(formation, t, X)
    names, P, psi_p = _parametric_psi(formation, t, X, psi) if runtime_parameters else \
        ((), ca.SX(0, 1), psi)
    if formation.leader_velocity is not None:
        v = ca.vertcat(
            *[ca.SX(sympy_to_backend(e, {TIME: t}, CASADI_OPS)) for e in formation.leader_velocity]
        )
        lead = ca.repmat(v, 1, nl)
    else:
        lead = ca.SX.zeros(p, nl)
    dX = ca.horzcat(lead, Uf + psi_p)
    parametric_ode = ca.reshape(dX, n * p, 1)
    parametric_control = ca.horzcat(ca.SX.zeros(p, nl), Uf)
    ode, control = parametric_ode, parametric_control
    if gains.numel():  # the formation's gains, for the (t, x) functions
        ode, control = ca.substitute([ode, control], [gains], [ca.DM([a, b])])
    if names:  # and its parameters' values
        nominal = ca.DM([float(formation.parameters[k]) for k in names])
        ode = ca.substitute([ode], [P], [nominal])[0]
    return ClosedLoop(
        formation=formation,
        law=control_law.name,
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
        gains=gains,
        parametric_ode=parametric_ode,
        parametric_control=ca.Function("control", [t, x, gains], [parametric_control],
                                       ["t", "x", "gains"], ["u"]),
        parameters=P,
        parameter_names=names,
        parametric_psi=psi_p,
    )


def _parametric_psi(formation: Formation, t: Any, X: Any, psi: Any
                    ) -> tuple[tuple[str, ...], Any, Any]:
    """The declared parameters' names, their SX symbols and ``Psi`` in them, when the
    formation's own ``psi`` is the parametric one with its values put in (else none)."""
    names = tuple(formation.parameters)
    none = ((), ca.SX(0, 1), psi)
    if not names or formation.dynamics_class is None or formation.psi_is_zero:
        return none
    P = ca.SX.sym("parameters", len(names))
    symbols = dict(zip(parameter_symbols(names), (P[k] for k in range(len(names)))))
    psi_p = _psi_matrix(formation, t, X, symbols)
    values = [float(formation.parameters[k]) for k in names]
    if not all(math.isfinite(v) and v != 0.0 for v in values):
        return none
    put = ca.substitute(psi_p, P, ca.DM(values))
    if not all(ca.is_equal(psi[i], put[i], _EQUAL_DEPTH) for i in range(psi.numel())):
        return none
    return names, P, psi_p

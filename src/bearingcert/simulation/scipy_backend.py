"""The same closed loop in vectorised NumPy, integrated by SciPy's ``solve_ivp``.

An independent cross-check of the CasADi path: the right-hand side is
written again here from the formulas (gather by edge index, scatter with
``np.add.at``), ``psi`` is evaluated by the NumPy backend of the tree walk,
and the implicit methods get the Jacobian's sparsity pattern (follower rows
depend on the robot's own and its neighbours' coordinates) so SciPy's
finite-difference Jacobian stays sparse. The step times of ``solve_ivp``
are the integrator's own steps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sps
from scipy.integrate import solve_ivp

from bearingcert.dynamics.laws import ControlLaw, get_law
from bearingcert.errors import ArgumentError, IntegrationError
from bearingcert.graph import edge_lengths, formation_scale
from bearingcert.simulation.closedloop import (
    build_closed_loop,
    initial_state,
    target_bearings,
)
from bearingcert.simulation.assemble import assemble_trajectory
from bearingcert.simulation.settings import SimulationSettings, resolve_settings
from bearingcert.simulation.trajectory import SolverStats, Trajectory
from bearingcert.symbolic.expressions import ROBOT_ID, TIME, position_symbols
from bearingcert.model.formation import Formation
from bearingcert.symbolic.backends import compile_expression
from bearingcert.types import FloatArray

__all__ = ["SCIPY_METHODS", "numpy_rhs", "jacobian_sparsity", "simulate_scipy"]

#: ``solve_ivp`` methods accepted.
SCIPY_METHODS: tuple[str, ...] = ("LSODA", "BDF", "Radau", "RK45", "DOP853")


def numpy_rhs(
    formation: Formation, *, law: str | ControlLaw = "compensated", regularization: float = 1e-6
) -> Callable[[float, FloatArray], FloatArray]:
    """Return ``f(t, x)`` of the closed loop (11) in NumPy.

    Parameters
    ----------
    formation : Formation
        The formation.
    law : str or ControlLaw
        A registered control law (its NumPy term is used).
    regularization : float
        ``eps`` in ``xi / (||xi||^2 + eps)``; 0 is the exact law.

    Returns
    -------
    callable
        ``f(t, x)`` with ``x`` of shape ``(n p,)``, robot after robot.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("paper-case1")
    >>> dx = numpy_rhs(f)(0.0, f.initial.ravel())
    >>> dx.shape, dx[:4].tolist()
    ((16,), [0.0, 0.0, 0.0, 0.0])
    """
    n, p, nl = formation.n, formation.dimension, formation.n_leaders
    control_law = get_law(law)
    a, b = control_law.effective_gains(*formation.gains)
    eps = float(regularization)
    tails, heads = formation.edges[:, 0], formation.edges[:, 1]
    zstar = target_bearings(formation)
    xs = position_symbols(p)
    g = formation.dynamics_groups
    default, cols, ids, rest = g.default, g.default_followers, g.default_ids, g.override_followers
    psi_zero = formation.psi_is_zero
    args = (TIME, ROBOT_ID, *xs)
    psi_default = [compile_expression(e, args) for e in default] if cols.size else []
    psi_rest = {pos: [compile_expression(e, args) for e in formation.dynamics[pos]]
                for pos in rest.tolist()}
    bound = compile_expression(formation.bound, (TIME,))
    velocity = (None if formation.leader_velocity is None else
                [compile_expression(v, (TIME,)) for v in formation.leader_velocity])

    def psitilde(t: float) -> float:
        return float(bound(t))

    def rhs(t: float, x: FloatArray) -> FloatArray:
        X = x.reshape(n, p)
        y = X[heads] - X[tails]
        xi = y / np.linalg.norm(y, axis=1, keepdims=True) - zstar
        term = control_law.numpy_term(xi, a=a, b=b, psitilde=psitilde(t), eps=eps)
        U = np.zeros((n, p))
        np.add.at(U, tails, term)
        np.add.at(U, heads, -term)
        U[:nl] = 0.0
        if not psi_zero:
            Xf = X[nl:]
            if cols.size:
                coords = [Xf[cols, k] for k in range(p)]
                for k, fn in enumerate(psi_default):
                    U[nl + cols, k] += fn(t, ids, *coords)
            for pos, fns in psi_rest.items():
                coords = [Xf[pos, k] for k in range(p)]
                for k, fn in enumerate(fns):
                    U[nl + pos, k] += float(fn(t, 0.0, *coords))
        if velocity is not None:
            U[:nl] = [float(v(t)) for v in velocity]
        return U.ravel()

    return rhs


def jacobian_sparsity(formation: Formation) -> sps.csr_matrix:
    """Return the sparsity pattern of the closed loop's Jacobian ``df/dx``.

    Follower ``i``'s rows depend on its own coordinates and on those of its
    neighbours; the leaders' rows are empty (fixed, or moving with ``v(t)``).

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    scipy.sparse.csr_matrix
        ``(n p, n p)`` with ones at the structural nonzeros.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> jacobian_sparsity(load_formation("paper-case1")).nnz  # 6 followers, 18 neighbours
    96
    """
    n, p, nl = formation.n, formation.dimension, formation.n_leaders
    e = formation.edges
    rows = np.concatenate([np.arange(n), e[:, 0], e[:, 1]])
    cols = np.concatenate([np.arange(n), e[:, 1], e[:, 0]])
    adj = sps.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)).tocsr()
    adj.data[:] = 1.0
    keep = sps.diags((np.arange(n) >= nl).astype(float))
    pattern = sps.kron(keep @ adj, np.ones((p, p)), format="csr")
    pattern.eliminate_zeros()
    pattern.data[:] = 1.0
    return pattern


def simulate_scipy(
    formation: Formation,
    method: str = "LSODA",
    *,
    x0: FloatArray | None = None,
    law: str | ControlLaw | None = None,
    settings: SimulationSettings | None = None,
    **overrides: Any,
) -> Trajectory:
    """Integrate the closed loop with ``scipy.integrate.solve_ivp``.

    Parameters
    ----------
    formation : Formation
        The formation.
    method : str
        A ``solve_ivp`` method (:data:`SCIPY_METHODS`); BDF and Radau get
        the Jacobian's sparsity pattern (LSODA's interface has no use for it).
    x0 : array_like, shape (n, p) or (n_f, p), optional
        Initial positions replacing the spec's.
    law : str or ControlLaw, optional
        A registered control law; default ``simulation.law``.
    settings : SimulationSettings, optional
        Replaces the spec's ``simulation`` section.
    **overrides
        Simulation settings as in :func:`bearingcert.simulation.simulate`
        (``horizon``, ``points``, ``rtol``, ``atol``, ``regularization``,
        ``max_steps``: the step limit is enforced by counting right-hand-side
        calls, ``20 max_steps`` at most).

    Returns
    -------
    Trajectory
        With ``stats.integrator == "scipy-<method>"`` and ``step_times`` the
        solver's own steps.

    Raises
    ------
    IntegrationError
        When ``solve_ivp`` fails or the step limit is reached.
    SpecError
        For an unknown method or bad settings.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> tr = simulate_scipy(load_formation("paper-case1"), "LSODA", horizon=2, points=21)
    >>> tr.stats.integrator, tr.x.shape
    ('scipy-LSODA', (21, 8, 2))
    """
    if method not in SCIPY_METHODS:
        raise ArgumentError(f"unknown solve_ivp method {method!r} (use {', '.join(SCIPY_METHODS)})")
    if law is not None:
        overrides["law"] = get_law(law).name
    s = resolve_settings(formation, settings, **overrides)
    x_init = initial_state(formation, x0)
    build = time.perf_counter()
    f = numpy_rhs(formation, law=s.law, regularization=s.regularization)
    loop = build_closed_loop(formation, law=s.law, regularization=s.regularization)
    calls = {"n": 0}
    budget = 20 * s.max_steps

    class _Budget(Exception):
        pass

    def counted(t: float, x: FloatArray) -> FloatArray:
        calls["n"] += 1
        if calls["n"] > budget:
            raise _Budget(t)
        return f(t, x)

    kwargs: dict[str, Any] = {}
    if method in ("BDF", "Radau"):
        kwargs["jac_sparsity"] = jacobian_sparsity(formation)
    build_time = time.perf_counter() - build
    start = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            sol = solve_ivp(counted, (0.0, s.horizon), x_init.ravel().astype(float),
                            method=method, rtol=s.rtol, atol=s.atol, dense_output=True, **kwargs)
    except _Budget as exc:
        raise IntegrationError(f"too much work: more than {budget} right-hand-side "
                               f"evaluations (20 x max_steps)", float(exc.args[0])) from None
    wall = time.perf_counter() - start
    if sol.status != 0:
        raise IntegrationError(f"solve_ivp ({method}): {sol.message}", float(sol.t[-1]))
    t_out = np.linspace(0.0, s.horizon, s.points)
    x_out = sol.sol(t_out).T.reshape(s.points, formation.n, formation.dimension)
    steps_x = sol.y.T.reshape(-1, formation.n, formation.dimension)
    if formation.m:
        step_min = edge_lengths(steps_x, formation.edges).min(axis=1)
    else:
        step_min = np.full(sol.t.size, math.inf)
    h = np.diff(sol.t)
    stats = SolverStats(
        integrator=f"scipy-{method}", steps=int(sol.t.size - 1), rejected_steps=None,
        rhs_evaluations=int(sol.nfev), jacobian_evaluations=int(sol.njev),
        min_step=float(h.min()) if h.size else None, min_step_source="solve_ivp step times",
        wall_time_s=wall, build_time_s=build_time, rtol=s.rtol, atol=s.atol,
        regularization=s.regularization, law=s.law, status="success", horizon=s.horizon,
        nonlinear_failures=None, max_steps=s.max_steps, messages=str(sol.message),
        evaluation="NumPy (CasADi-free right-hand side)")
    return assemble_trajectory(loop, t_out, x_out, sol.t,
                               np.atleast_1d(formation_scale(steps_x)), step_min,
                               "integrator steps (solve_ivp)", stats)

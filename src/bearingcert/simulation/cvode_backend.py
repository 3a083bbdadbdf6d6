"""The ``cvode`` back end: SUNDIALS CVODE (scikit-sundae) on compiled kernels, for large formations.

The same closed loop (11), the same BDF method with the same ``rtol``,
``atol`` and ``eps`` as CasADi's CVODES, organised for formations of
hundreds to thousands of robots:

- the right-hand side and the exact Jacobian are numba kernels
  (:mod:`bearingcert.simulation.kernels`); the Jacobian is written into a
  CSR pattern fixed once (``p x p`` blocks along the sensing graph);
  ``psi_i`` and its ``p x p`` derivative are NumPy code of the spec's
  expressions, vectorised over the followers that share ``dynamics.default``;
- the Newton systems ``(I - gamma J) d = r`` are solved by GMRES (SUNDIALS
  SPGMR) with ``J v`` from the stored Jacobian (so the Newton iteration is
  CVODE's modified Newton, exactly as with a direct solver) and a
  preconditioner that is an *exact* factorisation when it matters and a
  cheap one when it suffices: the ILU(0) factors of ``I - gamma J`` while
  ``gamma max_i |J_ii|`` is below :data:`ILU_GAMMA_LIMIT` (small steps, the
  Newton matrix is close to the identity except along the few stiff edges),
  else a SuperLU factorisation in nested-dissection order. A factorisation is
  reused while ``gamma`` stays within a factor :data:`REFACTOR_RATIO` of the
  ``gamma`` it was made for (GMRES absorbs the difference); the Jacobian is
  re-evaluated when CVODE asks for it.

Why: the stiffness of this loop lives on the edges whose bearing error is
inside the regularisation layer ``||xi||^2 ~ eps``; each edge's entry into
that layer costs a few steps of size ``~eps / c``, so the step count grows
with the number of edges (12-15k steps for grid-1000, almost all within
the first 0.1 s, with steps below 1e-5). With a factorisation per Newton
setup (CasADi's CVODES), a 2,000-state sparse LU and its triangular solves
are the bulk of the time; on those tiny steps ILU(0) of the same matrix
factors and solves an order of magnitude faster, and GMRES needs little more
than one iteration per Newton iteration (``benchmarks/simulate.py``).

Steps are taken one at a time (CVODE's one-step mode), so the step count,
the smallest step and a progress report are exact; the fine check grid is
the solver's dense output (its interpolant), as for CVODES. Everything is
sequential (no threads): results are identical run to run on one machine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
import sympy as sp

from bearingcert.dynamics.laws import CompensatedLaw, ControlLaw, PlainLaw
from bearingcert.errors import ArgumentError, IntegrationError
from bearingcert.rigidity.graph import formation_scale
from bearingcert.rigidity.laplacian import nested_dissection_order
from bearingcert.simulation.assemble import (
    REASONS,
    collision_message,
    finish_trajectory,
    step_summary,
)
from bearingcert.simulation.closedloop import target_bearings
from bearingcert.spec.expressions import ROBOT_ID, TIME, position_symbols
from bearingcert.spec.formation import Formation
from bearingcert.symbolic.backends import compile_expression
from bearingcert.types import FloatArray, IntArray

__all__ = [
    "available",
    "missing_reason",
    "CompiledClosedLoop",
    "integrate_cvode",
    "ILU_GAMMA_LIMIT",
    "REFACTOR_RATIO",
    "KRYLOV_DIM",
]

# scikit-sundae and numba are imported on first use (importing numba costs a few tenths
# of a second, which small formations on CasADi's CVODES should not pay)
_sun: Any = None
_k: Any = None
_MISSING: str | None = None


def _load() -> str:
    """Import scikit-sundae and the compiled kernels once; '' or why they are missing."""
    global _sun, _k, _MISSING
    if _MISSING is None:
        try:
            import sksundae

            from bearingcert.simulation import kernels

            _sun, _k, _MISSING = sksundae, kernels, ""
        except ImportError as exc:  # pragma: no cover - only without the packages
            _MISSING = str(exc) or "scikit-sundae or numba is not installed"
    return _MISSING

#: ILU(0) preconditions the Newton matrix while ``gamma * max_i |J_ii|`` is below this;
#: above it (large steps: the Newton matrix is far from the identity), a sparse LU.
ILU_GAMMA_LIMIT = 30.0
#: A factorisation made for ``gamma0`` is reused while ``gamma / gamma0`` is within
#: ``[1 / REFACTOR_RATIO, REFACTOR_RATIO]``.
REFACTOR_RATIO = 1.3
#: Krylov dimension of GMRES (SPGMR's ``maxl``).
KRYLOV_DIM = 10
#: When GMRES needed more than this many ``J v`` products per Newton iteration since the
#: last factorisation, the next factorisation is the full LU whatever ``gamma``.
ILU_MAX_ITERATIONS = 4.0
#: BDF order cap (measured: 3 takes the fewest steps here, 12.4k on grid-1000 against
#: 16.8k at 5, 15.9k at 4 and 12.6k at 2; 7.3k against 7.7k on grid-250).
MAX_ORDER = 3
#: SuperLU's diagonal pivot threshold for the full LU (1.0 is partial pivoting; a small
#: value keeps the nested-dissection order and its fill).
LU_PIVOT_THRESHOLD = 0.01
#: A right-hand side within this relative distance of a multiple of the last one reuses
#: its preconditioner solve (rounding-level differences only).
PROPORTIONAL_RTOL = 1e-13

#: Within an output interval, progress is reported (at most every 0.25 s) every this many steps.
PROGRESS_EVERY_STEPS = 200

_FLAGS = {
    -1: "TOO_MUCH_WORK", -2: "TOO_MUCH_ACC", -3: "ERR_FAILURE", -4: "CONV_FAILURE",
    -5: "LINIT_FAIL", -6: "LSETUP_FAIL", -7: "LSOLVE_FAIL", -8: "RHSFUNC_FAIL",
    -9: "FIRST_RHSFUNC_ERR", -10: "REPTD_RHSFUNC_ERR", -11: "UNREC_RHSFUNC_ERR",
}


def available() -> bool:
    """True when scikit-sundae and numba can be imported (imports them).

    Returns
    -------
    bool
    """
    return _load() == ""


def missing_reason() -> str:
    """Why the back end is unavailable ('' when it is available).

    Returns
    -------
    str
    """
    return _load()


def _law_kind(law: ControlLaw) -> int:
    if type(law) is CompensatedLaw:
        return _k.LAW_COMPENSATED
    if type(law) is PlainLaw:
        return _k.LAW_PLAIN
    return _k.LAW_GENERIC


class CompiledClosedLoop:
    """The closed loop (11) as compiled kernels: ``f(t, x)`` and its sparse Jacobian.

    Parameters
    ----------
    formation : Formation
        The formation.
    law : ControlLaw
        A registered law (the built-in ones run fully compiled; any other law's
        NumPy term and CasADi Jacobian are used per edge).
    regularization : float
        ``eps``.

    Attributes
    ----------
    n_states : int
        ``n p``.
    indptr, indices : ndarray of int
        The CSR pattern of the Jacobian, with the full diagonal.
    diag : ndarray of int
        Data index of every diagonal entry.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> from bearingcert.dynamics.laws import get_law
    >>> f = load_formation("paper-case1")
    >>> cl = CompiledClosedLoop(f, get_law("compensated"), 1e-6)
    >>> dx = cl.rhs(0.0, f.initial.ravel(), np.zeros(cl.n_states))
    >>> dx.shape, dx[:4].tolist()
    ((16,), [0.0, 0.0, 0.0, 0.0])
    """

    def __init__(self, formation: Formation, law: ControlLaw, regularization: float) -> None:
        if _load():
            raise ArgumentError(f"the cvode back end needs scikit-sundae and numba ({_MISSING})")
        f = formation
        self.formation, self.law = f, law
        n, p, nl = f.n, f.dimension, f.n_leaders
        self.n, self.p, self.nl = n, p, nl
        self.n_states = n * p
        self.a, self.b = law.effective_gains(*f.gains)
        self.eps = float(regularization)
        self.kind = _law_kind(law)
        self.tails = np.ascontiguousarray(f.edges[:, 0], dtype=np.int64)
        self.heads = np.ascontiguousarray(f.edges[:, 1], dtype=np.int64)
        m = self.tails.size
        self.zstar = np.ascontiguousarray(target_bearings(f)) if m else np.zeros((0, p))
        self._xi = np.empty((m, p))
        self._z = np.empty((m, p))
        self._inv_len = np.empty(m)
        self._G = np.empty((m, p, p))
        self.edge_blocks = np.zeros((m, p, p))  # A_k = G_k P_k at the last Jacobian
        self.psi_blocks = np.zeros((n, p, p))  # d psi_i / d x_i at the last Jacobian
        self._bound = compile_expression(f.bound, (TIME,))
        self._velocity = (None if f.leader_velocity is None else
                          [compile_expression(v, (TIME,)) for v in f.leader_velocity])
        self._generic = None
        if self.kind == _k.LAW_GENERIC:
            self._generic = _generic_jacobian(law, p, self.a, self.b, self.eps)
        self._build_pattern()
        self._build_psi()
        self.jdata = np.zeros(self.indices.size)

    # -- structure -------------------------------------------------------------------
    def _build_pattern(self) -> None:
        n, p, nl, N = self.n, self.p, self.nl, self.n_states
        t, h = self.tails, self.heads
        rows = np.concatenate([t, h])
        cols = np.concatenate([h, t])
        adj = sps.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)).tocsr()
        adj = adj + sps.identity(n, format="csr")
        keep = sps.diags((np.arange(n) >= nl).astype(float))
        pat = sps.kron(keep @ adj, np.ones((p, p)), format="csr") + sps.identity(N, format="csr")
        pat = sps.csr_matrix(pat)
        pat.sum_duplicates()
        pat.sort_indices()
        self.indptr = pat.indptr.astype(np.int64)
        self.indices = pat.indices.astype(np.int64)
        row_of = np.repeat(np.arange(N, dtype=np.int64), np.diff(self.indptr))
        self._keys = row_of * N + self.indices  # sorted (CSR order)
        self.diag = self._lookup(np.arange(N), np.arange(N))
        m = t.size
        pos = -np.ones((m, 4, p, p), dtype=np.int64)
        d = np.arange(p)
        for s, (R, C) in enumerate(((t, t), (t, h), (h, t), (h, h))):
            ok = R >= nl
            if not ok.any():
                continue
            rr = np.broadcast_to(R[ok, None, None] * p + d[None, :, None], (ok.sum(), p, p))
            cc = np.broadcast_to(C[ok, None, None] * p + d[None, None, :], (ok.sum(), p, p))
            pos[ok, s] = self._lookup(rr.ravel(), cc.ravel()).reshape(-1, p, p)
        self._pos = pos

    def _lookup(self, rows: IntArray, cols: IntArray) -> IntArray:
        key = np.asarray(rows, dtype=np.int64) * self.n_states + np.asarray(cols, dtype=np.int64)
        q = np.searchsorted(self._keys, key)
        if not np.array_equal(self._keys[np.minimum(q, self._keys.size - 1)], key):
            raise AssertionError("entry outside the Jacobian pattern")  # pragma: no cover
        return q

    def _build_psi(self) -> None:
        f, n, p, nl = self.formation, self.n, self.p, self.nl
        xs = position_symbols(p)
        args = (TIME, ROBOT_ID, *xs)
        self._psi_zero = f.psi_is_zero
        self._psi_groups: list[tuple[Any, ...]] = []
        if self._psi_zero:
            return
        g = f.dynamics_groups
        nf = f.n_followers
        groups: list[tuple[IntArray, FloatArray, tuple[sp.Expr, ...]]] = []
        if g.default_followers.size:
            groups.append((g.default_followers, g.default_ids, g.default))
        for pos in g.override_followers.tolist():
            groups.append((np.array([pos]), np.zeros(1), tuple(f.dynamics[pos])))
        for cols, ids, exprs in groups:
            rows = nl + np.asarray(cols, dtype=np.int64)
            contiguous = rows.size == nf and np.array_equal(rows, np.arange(nl, n))
            fns = [compile_expression(e, args) for e in exprs]
            derivs = []
            for dd in range(p):
                for ee in range(p):
                    de = sp.diff(exprs[dd], xs[ee])
                    if de != 0:
                        idx = self._lookup(rows * p + dd, rows * p + ee)
                        derivs.append((idx, dd, ee, compile_expression(de, args)))
            self._psi_groups.append((rows, np.asarray(ids, dtype=float), fns, derivs, contiguous))

    # -- evaluation ------------------------------------------------------------------
    def _coords(self, X: FloatArray, rows: IntArray, contiguous: bool) -> list[FloatArray]:
        if contiguous:
            return [X[self.nl:, k] for k in range(self.p)]
        return [X[rows, k] for k in range(self.p)]

    def psitilde(self, t: float) -> float:
        """``psitilde(t)``.

        Parameters
        ----------
        t : float
            Time.

        Returns
        -------
        float
        """
        return float(self._bound(t))

    def rhs(self, t: float, x: FloatArray, out: FloatArray) -> FloatArray:
        """Write ``f(t, x)`` into ``out`` and return it.

        Parameters
        ----------
        t : float
        x : ndarray, shape (n p,)
        out : ndarray, shape (n p,)

        Returns
        -------
        ndarray
            ``out``.
        """
        p, nl = self.p, self.nl
        self.control(t, x, out)
        if not self._psi_zero:
            X = x.reshape(self.n, p)
            O = out.reshape(self.n, p)
            for rows, ids, fns, _, contiguous in self._psi_groups:
                coords = self._coords(X, rows, contiguous)
                for k, fn in enumerate(fns):
                    if contiguous:
                        O[nl:, k] += fn(t, ids, *coords)
                    else:
                        O[rows, k] += fn(t, ids, *coords)
        if self._velocity is not None:
            O = out.reshape(self.n, p)
            O[:nl] = [float(v(t)) for v in self._velocity]
        return out

    def control(self, t: float, x: FloatArray, out: FloatArray) -> FloatArray:
        """Write the controls ``u_i`` (zero for leaders), robot after robot, into ``out``.

        Parameters
        ----------
        t : float
        x : ndarray, shape (n p,)
        out : ndarray, shape (n p,)

        Returns
        -------
        ndarray
            ``out``.
        """
        p, nl = self.p, self.nl
        if self.kind == _k.LAW_GENERIC:
            _k.edge_geometry(x, self.tails, self.heads, self.zstar, p, self._xi, self._z,
                             self._inv_len)
            term = np.ascontiguousarray(self.law.numpy_term(
                self._xi, a=self.a, b=self.b, psitilde=self.psitilde(t), eps=self.eps), float)
            _k.scatter_terms(term, self.tails, self.heads, p, nl, out)
        elif p == 2:
            _k.rhs_edges_2d(x, self.tails, self.heads, self.zstar, nl, self.kind, self.a,
                            self.b * self.psitilde(t) ** 2, self.eps, out)
        else:
            _k.rhs_edges(x, self.tails, self.heads, self.zstar, p, nl, self.kind, self.a,
                         self.b * self.psitilde(t) ** 2, self.eps, out)
        return out

    def control_series(self, t: FloatArray, x: FloatArray) -> FloatArray:
        """The controls along a trajectory.

        Parameters
        ----------
        t : ndarray, shape (T,)
        x : ndarray, shape (T, n, p)

        Returns
        -------
        ndarray, shape (T, n, p)
        """
        out = np.zeros((len(t), self.n_states))
        flat = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(len(t), -1))
        for k, tk in enumerate(np.asarray(t, dtype=float)):
            self.control(float(tk), flat[k], out[k])
        return out.reshape(len(t), self.n, self.p)

    def jacobian(self, t: float, x: FloatArray) -> FloatArray:
        """Evaluate ``df/dx`` at ``(t, x)`` into :attr:`jdata` (CSR data) and return it.

        Parameters
        ----------
        t : float
        x : ndarray, shape (n p,)

        Returns
        -------
        ndarray
            The CSR data on (:attr:`indptr`, :attr:`indices`).
        """
        p = self.p
        _k.edge_geometry(x, self.tails, self.heads, self.zstar, p, self._xi, self._z,
                         self._inv_len)
        if self.kind == _k.LAW_GENERIC:
            self._G[...] = self._generic(self._xi, self.psitilde(t))
        else:
            _k.law_term_jacobian(self._xi, self.kind, self.a, self.b * self.psitilde(t) ** 2,
                                 self.eps, self._G)
        _k.jacobian_edges(self._G, self._z, self._inv_len, self._pos, p, self.jdata,
                          self.edge_blocks)
        if not self._psi_zero:
            X = x.reshape(self.n, p)
            for rows, ids, _, derivs, contiguous in self._psi_groups:
                coords = self._coords(X, rows, contiguous)
                for idx, dd, ee, fn in derivs:
                    value = fn(t, ids, *coords)
                    self.jdata[idx] += value
                    self.psi_blocks[rows, dd, ee] = value
        return self.jdata

    def jacobian_times(self, v: FloatArray, out: FloatArray) -> FloatArray:
        """``out = J v`` with the Jacobian of the last :meth:`jacobian` call.

        Parameters
        ----------
        v, out : ndarray, shape (n p,)

        Returns
        -------
        ndarray
            ``out``.
        """
        if self.p == 2:
            _k.edge_matvec_2d(self.edge_blocks, self.psi_blocks, self.tails, self.heads, self.nl,
                              v, out)
        else:
            _k.edge_matvec(self.edge_blocks, self.psi_blocks, self.tails, self.heads, self.p,
                           self.nl, v, out)
        return out

    def jacobian_matrix(self, t: float, x: FloatArray) -> sps.csr_matrix:
        """``df/dx`` as a SciPy CSR matrix (a copy).

        Parameters
        ----------
        t : float
        x : ndarray, shape (n p,)

        Returns
        -------
        scipy.sparse.csr_matrix
        """
        data = self.jacobian(t, x).copy()
        return sps.csr_matrix((data, self.indices, self.indptr),
                              shape=(self.n_states, self.n_states))


def _generic_jacobian(law: ControlLaw, p: int, a: float, b: float,
                      eps: float) -> Callable[[FloatArray, float], FloatArray]:
    """``d term / d xi`` of any law from its CasADi term, one edge mapped over all."""
    import casadi as ca

    xi = ca.SX.sym("xi", p, 1)
    ps = ca.SX.sym("psitilde")
    term = law.casadi_term(xi, a=a, b=b, psitilde=ps, eps=eps)
    fn = ca.Function("law_jacobian", [xi, ps], [ca.jacobian(term, xi)])
    cache: dict[int, Any] = {}

    def evaluate(xis: FloatArray, psit: float) -> FloatArray:
        m = xis.shape[0]
        if m not in cache:
            cache[m] = fn.map(m)
        out = np.asarray(cache[m](xis.T, psit))  # p x (p m), block k = columns k p .. k p + p
        return out.reshape(p, m, p).transpose(1, 0, 2)

    return evaluate


class _Newton:
    """CVODE's Newton linear algebra: stored Jacobian, ILU(0) or SuperLU preconditioner."""

    def __init__(self, cl: CompiledClosedLoop) -> None:
        self.cl = cl
        N = cl.n_states
        self.m_data = np.zeros(cl.indices.size)
        self.ilu_data = np.zeros(cl.indices.size)
        self.kind = ""
        self.gamma = math.nan
        self.dmax = 0.0
        self.have_jacobian = False
        self.lu: Any = None
        self.counts = {"jacobians": 0, "ilu": 0, "lu": 0, "psolve": 0, "jtimes": 0, "rhs": 0,
                       "reused": 0}
        self._last_in = np.zeros(N)
        self._last_out = np.zeros(N)
        self._have_last = False
        self._since = (0, 0)  # (jtimes, rhs) at the last factorisation
        self.force_lu = False
        f = cl.formation
        p = cl.p
        robots = nested_dissection_order(f.targets, f.edges, leaf=8) if f.m else np.arange(f.n)
        self.perm = (robots[:, None] * p + np.arange(p)[None, :]).ravel().astype(np.int64)
        # the permuted Newton matrix in CSC: data = m_data[self.pmap] on a fixed pattern
        marker = sps.csr_matrix((np.arange(1, cl.indices.size + 1, dtype=float), cl.indices,
                                 cl.indptr), shape=(N, N))
        permuted = sps.csc_matrix(marker[self.perm][:, self.perm])
        permuted.sort_indices()
        self.pmap = (permuted.data - 1).astype(np.int64)
        self.lu_indices, self.lu_indptr = permuted.indices, permuted.indptr

    def rhs_called(self) -> None:
        self.counts["rhs"] += 1

    def setup(self, t: float, y: FloatArray, yp: FloatArray, jok: int, jnew: list,
              gamma: float) -> None:
        cl = self.cl
        if not jok or not self.have_jacobian:
            with np.errstate(all="ignore"):
                cl.jacobian(t, y)
            self._have_last = False
            self.counts["jacobians"] += 1
            self.have_jacobian = True
            self.dmax = float(np.abs(cl.jdata[cl.diag]).max()) if cl.n_states else 0.0
            jnew[0] = 1
            self._factor(gamma)
            return
        jnew[0] = 0
        ratio = gamma / self.gamma
        if not (1.0 / REFACTOR_RATIO <= ratio <= REFACTOR_RATIO):
            self._factor(gamma)

    def _factor(self, gamma: float) -> None:
        cl, c = self.cl, self.counts
        jt, nr = c["jtimes"] - self._since[0], c["rhs"] - self._since[1]
        if self.kind == "ilu" and nr > 0 and jt / nr > ILU_MAX_ITERATIONS:
            self.force_lu = True  # ILU(0) was too weak at this gamma: exact factors next
        elif self.kind == "lu":
            self.force_lu = self.force_lu and gamma * self.dmax >= ILU_GAMMA_LIMIT / 10
        self._since = (c["jtimes"], c["rhs"])
        _k.newton_matrix(cl.jdata, gamma, cl.diag, self.m_data)
        self.gamma = gamma
        self._have_last = False
        if gamma * self.dmax < ILU_GAMMA_LIMIT and not self.force_lu:
            self.ilu_data[:] = self.m_data
            if _k.ilu0(cl.indptr, cl.indices, cl.diag, self.ilu_data):
                self.kind = "ilu"
                c["ilu"] += 1
                return
        A = sps.csc_matrix((self.m_data[self.pmap], self.lu_indices, self.lu_indptr),
                           shape=(cl.n_states, cl.n_states))
        try:
            self.lu = spla.splu(A, permc_spec="NATURAL", diag_pivot_thresh=LU_PIVOT_THRESHOLD,
                                options={"SymmetricMode": True})
        except RuntimeError:  # exactly singular in this order: let SuperLU pivot and order
            self.lu = spla.splu(A, permc_spec="COLAMD")
        self.kind = "lu"
        c["lu"] += 1

    def solve(self, t: float, y: FloatArray, yp: FloatArray, rv: FloatArray, zv: FloatArray,
              gamma: float, delta: float, lr: int) -> None:
        self.counts["psolve"] += 1
        cl = self.cl
        if self._have_last:
            # GMRES with right preconditioning ends with P^-1 of a multiple of the vector
            # it preconditioned first: after one iteration, reuse that solve
            alpha = _k.proportional(rv, self._last_in, PROPORTIONAL_RTOL)
            if alpha == alpha:
                np.multiply(self._last_out, alpha, out=zv)
                self.counts["reused"] += 1
                return
        if self.kind == "ilu":
            _k.ilu_solve(cl.indptr, cl.indices, cl.diag, self.ilu_data, rv, zv)
        else:
            zv[self.perm] = self.lu.solve(rv[self.perm])
        self._last_in[:] = rv
        self._last_out[:] = zv
        self._have_last = True

    def jtimes(self, t: float, y: FloatArray, yp: FloatArray, v: FloatArray,
               Jv: FloatArray) -> None:
        self.counts["jtimes"] += 1
        self.cl.jacobian_times(v, Jv)

    @property
    def description(self) -> str:
        return (f"GMRES (SUNDIALS SPGMR, Krylov dimension {KRYLOV_DIM}) on the stored exact "
                f"Jacobian, preconditioned by ILU(0) of I - gamma J while gamma max|J_ii| < "
                f"{ILU_GAMMA_LIMIT:g}, else by SuperLU in nested-dissection order; factors reused "
                f"within a factor {REFACTOR_RATIO:g} of gamma")


def integrate_cvode(sim: Any, x_init: FloatArray, chunks: int,
                    progress: Callable[[float, float], None] | None) -> Any:
    """Integrate a :class:`~bearingcert.simulation.integrate.Simulator`'s loop with CVODE.

    Parameters
    ----------
    sim : Simulator
        Its settings, CasADi loop (for the derived series) and compiled loop.
    x_init : ndarray, shape (n, p)
        Initial positions.
    chunks : int
        Progress is reported at least at these many equal pieces of the horizon
        (the integration itself is one run: no restarts).
    progress : callable, optional
        ``progress(t_reached, horizon)``; ``sim.live`` holds the steps so far.

    Returns
    -------
    Trajectory

    Raises
    ------
    IntegrationError
        With ``partial`` the trajectory up to the last whole output interval.
    """
    from bearingcert.rigidity.graph import collision_distance
    from bearingcert.simulation.trajectory import SolverStats

    formation, s = sim.formation, sim.settings
    cl: CompiledClosedLoop = sim.compiled
    n, p = formation.n, formation.dimension
    n_int, r, dt = sim._n_int, sim._per, sim._dt
    T = float(s.horizon)
    t_out = np.linspace(0.0, T, s.points)
    chunks = max(1, min(int(chunks), n_int))
    q = math.ceil(n_int / chunks)
    report_at = set(range(q, n_int, q)) | {n_int}
    collide = collision_distance(formation.targets, formation.edges)
    newton = _Newton(cl)
    build_start = time.perf_counter()

    def rhsfn(t: float, y: FloatArray, yp: FloatArray) -> None:
        newton.counts["rhs"] += 1
        with np.errstate(all="ignore"):
            cl.rhs(t, y, yp)
        if not np.isfinite(yp).all():
            raise _NotFinite(t)

    solver = _sun.cvode.CVODE(
        rhsfn, method="BDF", rtol=s.rtol, atol=s.atol, linsolver="gmres",
        krylov_dim=KRYLOV_DIM, max_order=MAX_ORDER, max_num_steps=max(10, s.max_steps),
        precond=_sun.cvode.CVODEPrecond(newton.setup, newton.solve, side="right"),
        jactimes=_sun.cvode.CVODEJacTimes(None, newton.jtimes),
    )
    x0 = x_init.ravel().astype(float)
    solver.init_step(0.0, x0)
    build_time = time.perf_counter() - build_start

    out_t, out_x = [0.0], [x_init.copy()]
    sc0, me0 = step_summary(x_init[None], formation.edges)
    fine_t, fine_s, fine_e = [np.zeros(1)], [sc0], [me0]
    block = np.empty((r, n * p))
    steps, since_fine, hmin = 0, 0, math.inf
    t_now = 0.0
    last: Any = None
    wall = 0.0
    last_report = time.perf_counter()
    messages: list[str] = []

    def stats(status: str) -> SolverStats:
        c = newton.counts
        return SolverStats(
            integrator="cvode", steps=steps, rejected_steps=None, rhs_evaluations=c["rhs"],
            jacobian_evaluations=c["jacobians"], min_step=None if math.isinf(hmin) else hmin,
            min_step_source="smallest accepted step (CVODE one-step mode)", wall_time_s=wall,
            build_time_s=sim.compile_time_s + build_time, rtol=s.rtol,
            atol=s.atol, regularization=s.regularization, law=s.law, status=status, horizon=T,
            nonlinear_failures=None, max_steps=s.max_steps, messages="".join(messages)[-2000:],
            linear_solver=newton.description, factorizations=c["ilu"] + c["lu"],
            factorization_kinds={"ilu0": c["ilu"], "superlu": c["lu"], "psolve": c["psolve"], "psolve_reused": c["reused"]},
            linear_iterations=c["jtimes"], evaluation="numba-compiled kernels")

    def partial(reason: str) -> Any:
        return finish_trajectory(cl, list(out_t), list(out_x), list(fine_t), list(fine_s),
                                 list(fine_e), stats(reason), _STEP_SOURCE.format(r=r))

    def fail(reason: str, t_fail: float) -> IntegrationError:
        return IntegrationError(reason, t_fail, partial(reason))

    start = time.perf_counter()
    for j in range(n_int):  # output interval j: fine points j r + 1 .. (j + 1) r
        for i in range(r):
            tf = float(t_out[j] + dt * (i + 1)) if i < r - 1 else float(t_out[j + 1])
            while t_now < tf:
                try:
                    last = res = solver.step(T, method="onestep", tstop=T)
                except _NotFinite as exc:
                    wall += time.perf_counter() - start
                    raise fail(f"the right-hand side is NaN or infinite at t = {exc.t:.6g} "
                               "(CVODE)", exc.t) from None
                except Exception as exc:  # another callback failure
                    wall += time.perf_counter() - start
                    raise fail(f"the right-hand side or the linear solver failed: "
                               f"{type(exc).__name__}: {exc}", t_now) from None
                if not res.success:
                    wall += time.perf_counter() - start
                    key = _FLAGS.get(int(res.status), str(res.status))
                    messages.append(str(res.message))
                    template = REASONS.get(key, key.lower().replace("_", " "))
                    raise fail(f"{template.format(max_steps=s.max_steps)} (CVODE: {key})",
                               float(res.t))
                h = float(res.t) - t_now
                if h > 0:
                    hmin = min(hmin, h)
                t_now = float(res.t)
                steps += 1
                since_fine += 1
                if not np.isfinite(res.y).all():
                    wall += time.perf_counter() - start
                    raise fail("the state became NaN or infinite", t_now)
                if since_fine > s.max_steps:
                    wall += time.perf_counter() - start
                    raise fail(REASONS["TOO_MUCH_WORK"].format(max_steps=s.max_steps)
                               + " (CVODE: TOO_MUCH_WORK)", t_now)
                if progress is not None and not steps % PROGRESS_EVERY_STEPS:
                    now = time.perf_counter()
                    if now - last_report > 0.25:  # inside a long output interval (the transient)
                        last_report = now
                        sim.live.update(t=t_now, steps=steps, wall=wall + now - start)
                        progress(t_now, T)
            block[i] = solver.step(tf, method="normal").y if t_now > tf else last.y
            since_fine = 0
        # the output interval is complete: its fine checks, its output row
        pos = block.reshape(r, n, p)
        times = t_out[j] + dt * np.arange(1, r + 1)
        times[-1] = t_out[j + 1]
        scale = np.atleast_1d(formation_scale(pos))
        mind = np.full(r, math.inf)
        if formation.m:
            _k.min_edge_lengths(block, cl.tails, cl.heads, p, mind)
        hit = mind <= collide
        if hit.any():
            wall += time.perf_counter() - start
            k = int(np.argmax(hit))
            fine_t.append(times[:k])
            fine_s.append(scale[:k])
            fine_e.append(mind[:k])
            raise fail(collision_message(formation, pos[k], mind[k]), float(times[k]))
        fine_t.append(times)
        fine_s.append(scale)
        fine_e.append(mind)
        out_t.append(float(t_out[j + 1]))
        out_x.append(pos[-1].copy())
        sim.live.update(t=float(t_out[j + 1]), steps=steps,
                        wall=wall + time.perf_counter() - start)
        now = time.perf_counter()
        if progress is not None and ((j + 1) in report_at or now - last_report > 0.25):
            last_report = now
            progress(float(t_out[j + 1]), T)
        if chunks > 1 and (j + 1) in report_at and j + 1 < n_int and steps > s.max_steps:
            wall += time.perf_counter() - start
            raise fail(f"too much work: {steps} steps exceed the step limit "
                       f"max_steps = {s.max_steps}", float(t_out[j + 1]))
    wall += time.perf_counter() - start
    return finish_trajectory(cl, out_t, out_x, fine_t, fine_s, fine_e, stats("success"),
                             _STEP_SOURCE.format(r=r))


class _NotFinite(ArithmeticError):
    """The right-hand side was NaN or infinite (raised through the solver's callback)."""

    def __init__(self, t: float) -> None:
        super().__init__(f"not finite at t = {t}")
        self.t = float(t)


_STEP_SOURCE = ("dense output of CVODE on a grid {r}x finer than the output grid (the "
                "solver's interpolant; the step count and smallest step are exact)")

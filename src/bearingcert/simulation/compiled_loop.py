"""The closed loop (11) as compiled kernels: ``f(t, x)`` and its exact block-sparse Jacobian.

The model the ``cvode`` back end (:mod:`bearingcert.simulation.cvode_backend`)
integrates: the right-hand side and the exact Jacobian are numba kernels
(:mod:`bearingcert.simulation.kernels`); the Jacobian is written into a CSR
pattern fixed once (``p x p`` blocks along the sensing graph); ``psi_i`` and
its ``p x p`` derivative are NumPy code of the spec's expressions, vectorised
over the followers that share ``dynamics.default``. scikit-sundae and numba
are imported on first use (:func:`available`, :func:`backend_modules`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sps
import sympy as sp

from bearingcert.dynamics.laws import CompensatedLaw, ControlLaw, PlainLaw
from bearingcert.errors import ArgumentError
from bearingcert.simulation.closedloop import target_bearings
from bearingcert.symbolic.expressions import ROBOT_ID, TIME, position_symbols
from bearingcert.model.formation import Formation
from bearingcert.symbolic.backends import compile_expression
from bearingcert.types import FloatArray, IntArray

__all__ = [
    "available",
    "missing_reason",
    "backend_modules",
    "CompiledClosedLoop",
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


def backend_modules() -> tuple[Any, Any]:
    """scikit-sundae and the compiled kernels (:mod:`bearingcert.simulation.kernels`).

    Imported once, on first use.

    Returns
    -------
    tuple
        ``(sksundae, kernels)``.

    Raises
    ------
    ArgumentError
        When scikit-sundae or numba is missing.
    """
    if _load():
        raise ArgumentError(f"the cvode back end needs scikit-sundae and numba ({_MISSING})")
    return _sun, _k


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
    >>> from bearingcert.model import load_formation
    >>> from bearingcert.dynamics.laws import get_law
    >>> f = load_formation("paper-case1")
    >>> cl = CompiledClosedLoop(f, get_law("compensated"), 1e-6)
    >>> dx = cl.rhs(0.0, f.initial.ravel(), np.zeros(cl.n_states))
    >>> dx.shape, dx[:4].tolist()
    ((16,), [0.0, 0.0, 0.0, 0.0])
    """

    def __init__(self, formation: Formation, law: ControlLaw, regularization: float) -> None:
        backend_modules()  # an ArgumentError without scikit-sundae and numba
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

    def set_gains(self, gains: tuple[float, float]) -> None:
        """Integrate the next runs with the spec gains ``(a, b)`` (runtime parameters).

        Parameters
        ----------
        gains : tuple of float
            The spec's ``(a, b)``; the law's effective gains are used.

        Raises
        ------
        ArgumentError
            For other gains than the built ones under a law whose Jacobian is built
            with its gains (a registered law without
            :attr:`~bearingcert.dynamics.laws.ControlLaw.runtime_gains`).
        """
        a, b = self.law.effective_gains(*gains)
        if (a, b) != (self.a, self.b) and self.kind == _k.LAW_GENERIC:
            raise ArgumentError(f"gains: law {self.law.name!r} takes no runtime gains; this "
                                f"closed loop was built for a = {self.a:g}, b = {self.b:g}")
        self.a, self.b = a, b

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

"""The closed loop of the regularised law as a vector field, in floats and in balls.

``dx_i/dt = psi_i(x_i, t) + sum_{j in N_i} (a xi_ij + c(t) xi_ij / (||xi_ij||^2 + eps))`` with
``c = b psitilde(t)^2``, ``xi_ij = (x_j - x_i)/||x_j - x_i|| - z*_ij`` (docs/theory.md section 2),
for the followers; fixed leaders sit at their exact targets. :class:`ClosedLoopField` gives the
field and its Jacobian in floats (for the numerical centre and the choice of coordinates: no
proof rests on them) and, over boxes, rigorous ball enclosures of the field, its Jacobian in ``x``
and its partial derivative in ``t`` (what the validated transient rests on). The edge term's
derivative is written out (docs/theory.md section 16.2); ``psi`` and ``psitilde`` are
differentiated by forward-mode jets (:mod:`bearingcert.proofs.prefix.jets`), never by computer
algebra.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from flint import arb, arb_series, fmpq

from bearingcert.proofs.prefix.jets import Jet, NotEnclosable, compile_jet, compile_series
from bearingcert.rigidity.verified import target_enclosure
from bearingcert.symbolic.expressions import TIME, position_symbols
from bearingcert.model.formation import Formation
from bearingcert.symbolic.backends import NUMPY_OPS, compile_expression
from bearingcert.types import FloatArray

__all__ = ["ClosedLoopField", "closed_loop_field"]


def _ball(mid, rad) -> arb:
    b = arb(fmpq(mid.numerator, mid.denominator))
    if rad:
        b = b + arb(0, float(rad) * (1 + 2.0**-50))
    return b


def _norm(v: Sequence[arb]) -> arb:
    s = arb(0)
    for c in v:
        s += c * c
    if not s > 0:
        raise NotEnclosable("an edge of the tube may have length 0 (a collision is not excluded)")
    return s.sqrt()


@dataclass
class ClosedLoopField:
    """The followers' closed loop under the regularised law (fixed leaders).

    Attributes
    ----------
    n_f, p : int
        Followers and dimension; the state is the followers' positions, ``n_f p`` numbers
        (internal order).
    a, b, eps : float
        Gains and regularisation.
    neighbours : list of list of tuple
        Per follower, ``(j, zstar, zstar_float)``: ``j`` a follower index (``>= 0``) or a
        leader (``-1 - leader``), ``zstar`` the target bearing as balls.
    leaders : list of list of flint.arb
        The leaders' exact positions (balls).
    leaders_float : ndarray
        The same as floats.
    edges : ndarray, shape (m_f, 2)
        The edges with a follower end (internal robot indices).
    """

    n_f: int
    p: int
    a: float
    b: float
    eps: float
    neighbours: list
    leaders: list
    leaders_float: FloatArray
    edges: np.ndarray
    _psi_jet: list
    _psi_np: list
    _bound_jet: object
    _bound_np: object
    n_leaders: int
    _pair_cache: tuple | None = None
    _psi_series: list | None = None
    _bound_series: object = None

    # ------------------------------------------------------------------ floats
    def _positions(self, x: FloatArray) -> FloatArray:
        return np.asarray(x, dtype=float).reshape(self.n_f, self.p)

    def _pairs(self):
        if self._pair_cache is None:
            rows = [(i, j, zs) for i in range(self.n_f) for j, _, zs in self.neighbours[i]]
            I = np.array([r[0] for r in rows], dtype=int)
            J = np.array([r[1] for r in rows], dtype=int)
            Z = np.array([r[2] for r in rows], dtype=float).reshape(-1, self.p)
            lead = np.zeros((len(rows), self.p))
            for k, (_, j, _) in enumerate(rows):
                if j < 0:
                    lead[k] = self.leaders_float[-1 - j]
            self._pair_cache = (I, J, Z, lead, J >= 0, np.maximum(J, 0))
        return self._pair_cache

    def _edge_terms(self, X: FloatArray, c: float):
        I, J, Z, lead, is_f, Jc = self._pairs()
        y = np.where(is_f[:, None], X[Jc], lead) - X[I]
        r = np.linalg.norm(y, axis=1)
        z = y / r[:, None]
        xi = z - Z
        den = np.einsum("kd,kd->k", xi, xi) + self.eps
        return I, J, is_f, Jc, r, z, xi, den

    def _psi(self, X: FloatArray, t: float) -> FloatArray:
        return np.array([[float(g(*X[i], t)) for g in self._psi_np[i]]
                         for i in range(self.n_f)]).reshape(self.n_f, self.p)

    def f(self, t: float, x: FloatArray) -> FloatArray:
        """The field in floats.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (n_f p,)
            The followers' positions.

        Returns
        -------
        ndarray, shape (n_f p,)
        """
        X = self._positions(x)
        c = self.b * float(self._bound_np(t)) ** 2
        I, _, _, _, _, _, xi, den = self._edge_terms(X, c)
        out = self._psi(X, t)
        np.add.at(out, I, self.a * xi + c * xi / den[:, None])
        return out.ravel()

    def jacobian(self, t: float, x: FloatArray) -> FloatArray:
        """The Jacobian in ``x`` in floats (edge terms exact, ``psi`` by central differences).

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (n_f p,)
            The followers' positions.

        Returns
        -------
        ndarray, shape (n_f p, n_f p)
        """
        X = self._positions(x)
        p, N = self.p, self.n_f * self.p
        J = np.zeros((N, N))
        c = self.b * float(self._bound_np(t)) ** 2
        for i in range(self.n_f):
            for d in range(p):
                h = 1e-7 * max(1.0, abs(X[i, d]))
                up, dn = X[i].copy(), X[i].copy()
                up[d] += h
                dn[d] -= h
                J[i * p:(i + 1) * p, i * p + d] += [
                    (float(g(*up, t)) - float(g(*dn, t))) / (2 * h) for g in self._psi_np[i]]
        I, Jn, is_f, Jc, r, z, xi, den = self._edge_terms(X, c)
        eye = np.eye(p)
        K = ((self.a + c / den)[:, None, None] * eye
             - 2 * c * np.einsum("kd,ke->kde", xi, xi) / (den**2)[:, None, None])
        P = eye - np.einsum("kd,ke->kde", z, z)
        G = np.einsum("kdm,kme->kde", K, P) / r[:, None, None]
        for k in range(len(I)):
            i = I[k]
            J[i * p:(i + 1) * p, i * p:(i + 1) * p] -= G[k]
            if is_f[k]:
                j = Jc[k]
                J[i * p:(i + 1) * p, j * p:(j + 1) * p] += G[k]
        return J

    # ------------------------------------------------------------------ balls
    def _bound_ball(self, T: arb) -> tuple[arb, arb]:
        jet = self._bound_jet(Jet.variable(T, 0, 1))
        if isinstance(jet, Jet):
            return jet.value, jet.grad[0]
        return jet, arb(0)

    def gain_ball(self, T: arb) -> arb:
        """A ball containing ``c(t) = b psitilde(t)^2`` for every ``t`` in ``T``.

        Parameters
        ----------
        T : flint.arb
            The time interval.

        Returns
        -------
        flint.arb
        """
        psit, _ = self._bound_ball(T)
        return self.b * psit * psit

    def f_ball(self, X: Sequence[arb], T: arb, skip: frozenset = frozenset()) -> list[arb]:
        """A rigorous enclosure of the field over a box.

        Parameters
        ----------
        X : sequence of flint.arb
            The box (``n_f p`` balls).
        T : flint.arb
            The time interval.
        skip : frozenset of tuple, optional
            Directed edge terms ``(i, j)`` (follower ``i``, neighbour reference ``j`` as in
            :attr:`neighbours`) left out: the sliding-aware step bounds them itself.

        Returns
        -------
        list of flint.arb

        Raises
        ------
        NotEnclosable
            Where the box may contain a collision or ``psi`` cannot be enclosed.
        """
        return self._balls(X, T, jac=False, skip=skip)[0]

    def jacobian_ball(self, X: Sequence[arb], T: arb, skip: frozenset = frozenset()
                      ) -> tuple[list[list[arb]], list[arb]]:
        """Rigorous enclosures of the Jacobian in ``x`` and the partial derivative in ``t``.

        Parameters
        ----------
        X : sequence of flint.arb
            The box.
        T : flint.arb
            The time interval.
        skip : frozenset of tuple, optional
            Directed edge terms left out (as in :meth:`f_ball`).

        Returns
        -------
        J : list of list of flint.arb
            ``J[r][s]`` encloses ``d f_r / d x_s`` over the box.
        ft : list of flint.arb
            ``d f_r / d t`` over the box.

        Raises
        ------
        NotEnclosable
            Where the box may contain a collision or ``psi`` cannot be enclosed.
        """
        _, J, ft = self._balls(X, T, jac=True, skip=skip)
        return J, ft

    def f_series(self, X: Sequence[arb_series], T: arb_series, skip: frozenset = frozenset()
                 ) -> list:
        """The field along a curve as truncated Taylor series in one variable.

        With ``X`` the Taylor series of a curve ``x(sigma)`` and ``T`` that of ``t(sigma)`` at a
        ball of expansion points, the coefficients returned enclose the Taylor coefficients of
        ``f(x(sigma), t(sigma))`` at every point of that ball (docs/theory.md 16.6).

        Parameters
        ----------
        X : sequence of flint.arb_series
            The followers' positions along the curve (``n_f p`` series, one length).
        T : flint.arb_series
            The time along the curve.
        skip : frozenset of tuple, optional
            Directed edge terms left out (as in :meth:`f_ball`).

        Returns
        -------
        list of flint.arb_series or flint.arb
            One per component (a constant component may come back as a ball).

        Raises
        ------
        NotEnclosable
            Where the curve's ball may hold a collision or ``psi`` is not smooth.
        """
        p = self.p
        psit = self._bound_series(T)
        c = self.b * psit * psit
        a, eps = arb(self.a), arb(self.eps)
        out = []
        for i in range(self.n_f):
            xi_ = [X[i * p + d] for d in range(p)]
            f = [g(*xi_, T) for g in self._psi_series[i]]
            for j, zs, _ in self.neighbours[i]:
                if (i, j) in skip:
                    continue
                other = ([X[j * p + d] for d in range(p)] if j >= 0 else self.leaders[-1 - j])
                y = [other[d] - xi_[d] for d in range(p)]
                r2 = y[0] * y[0]
                for d in range(1, p):
                    r2 = r2 + y[d] * y[d]
                head = r2.coeffs()[0] if isinstance(r2, arb_series) else r2
                if not head > 0:
                    raise NotEnclosable("an edge along the curve may have length 0")
                r = r2.sqrt()
                xi = [y[d] / r - zs[d] for d in range(p)]
                q = xi[0] * xi[0]
                for d in range(1, p):
                    q = q + xi[d] * xi[d]
                k = a + c / (q + eps)
                for d in range(p):
                    f[d] = f[d] + k * xi[d]
            out.extend(f)
        return out

    def _balls(self, X: Sequence[arb], T: arb, jac: bool, skip: frozenset = frozenset()):
        p, N = self.p, self.n_f * self.p
        psit, dpsit = self._bound_ball(T)
        c = self.b * psit * psit
        dc = 2 * self.b * psit * dpsit
        eps = arb(self.eps)
        a = arb(self.a)
        f = [arb(0)] * N
        J = [[arb(0)] * N for _ in range(N)] if jac else None
        ft = [arb(0)] * N
        for i in range(self.n_f):
            xi_ = [X[i * p + d] for d in range(p)]
            if jac:
                jets = [Jet.variable(v, d, p + 1) for d, v in enumerate(xi_)]
                jets.append(Jet.variable(T, p, p + 1))
            else:
                jets = list(xi_) + [T]
            for d, g in enumerate(self._psi_jet[i]):
                val = g(*jets)
                if isinstance(val, Jet):
                    f[i * p + d] += val.value
                    if jac:
                        for s in range(p):
                            J[i * p + d][i * p + s] += val.grad[s]
                        ft[i * p + d] += val.grad[p]
                else:
                    f[i * p + d] += val if isinstance(val, arb) else arb(val)
            for j, zs, _ in self.neighbours[i]:
                if (i, j) in skip:
                    continue
                other = ([X[j * p + d] for d in range(p)] if j >= 0 else self.leaders[-1 - j])
                y = [other[d] - xi_[d] for d in range(p)]
                r = _norm(y)
                z = [v / r for v in y]
                xi = [z[d] - zs[d] for d in range(p)]
                q = arb(0)
                for v in xi:
                    q += v * v
                den = q + eps
                inv = 1 / den
                for d in range(p):
                    f[i * p + d] += a * xi[d] + c * xi[d] * inv
                    ft[i * p + d] += dc * xi[d] * inv
                if not jac:
                    continue
                kdiag = a + c * inv
                k2 = 2 * c * inv * inv
                P = [[(1 if d == e else 0) - z[d] * z[e] for e in range(p)] for d in range(p)]
                K = [[(kdiag if d == e else 0) - k2 * xi[d] * xi[e] for e in range(p)]
                     for d in range(p)]
                for d in range(p):
                    for e in range(p):
                        s = arb(0)
                        for m in range(p):
                            s += K[d][m] * P[m][e]
                        g_de = s / r
                        J[i * p + d][i * p + e] -= g_de
                        if j >= 0:
                            J[i * p + d][j * p + e] += g_de
        return f, J, ft


def closed_loop_field(formation: Formation, *, a: float | None = None, b: float | None = None,
                      eps: float | None = None) -> ClosedLoopField:
    """The closed loop of a formation with fixed leaders under the regularised law (3).

    Parameters
    ----------
    formation : Formation
        The formation (fixed leaders).
    a, b : float, optional
        Gains; default the spec's.
    eps : float, optional
        Regularisation; default the spec's.

    Returns
    -------
    ClosedLoopField

    Raises
    ------
    ValueError
        For moving leaders (not covered yet).

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> fld = closed_loop_field(load_formation("triangle-constant"))
    >>> fld.n_f, fld.p, float(np.linalg.norm(fld.f(0.0, [1.0, 1.5])) < 0.5)
    (1, 2, 1.0)
    """
    if formation.moving_leaders:
        raise ValueError("the validated transient covers fixed leaders only")
    ag, bg = formation.gains
    ag = float(ag if a is None else a)
    bg = float(bg if b is None else b)
    e = float(formation.simulation.regularization if eps is None else eps)
    n, nl, p = formation.n, formation.n_leaders, formation.dimension
    mid, rad = target_enclosure(formation.targets_exact, formation.targets.shape)
    balls = [[_ball(mid[i][d], rad[i]) for d in range(p)] for i in range(n)]
    ref = lambda i: i - nl if i >= nl else -1 - i  # noqa: E731
    neighbours: list[list] = [[] for _ in range(n - nl)]
    kept = []
    for k, (i, j) in enumerate(formation.edges.tolist()):
        if i < nl and j < nl:
            continue
        kept.append((i, j))
        for u, v in ((i, j), (j, i)):
            if u < nl:
                continue
            y = [balls[v][d] - balls[u][d] for d in range(p)]
            r = _norm(y)
            zs = [c / r for c in y]
            zf = np.array([float(c.mid()) for c in zs])
            neighbours[u - nl].append((ref(v), zs, zf))
    syms = tuple(position_symbols(p)) + (TIME,)
    psi_jet = [[compile_jet(expr, syms) for expr in row] for row in formation.dynamics]
    psi_np = [[compile_expression(expr, syms, NUMPY_OPS) for expr in row]
              for row in formation.dynamics]
    return ClosedLoopField(
        n_f=n - nl, p=p, a=ag, b=bg, eps=e, neighbours=neighbours,
        leaders=[balls[i] for i in range(nl)],
        leaders_float=np.array([[float(c.mid()) for c in balls[i]] for i in range(nl)]),
        edges=np.array(kept, dtype=int).reshape(-1, 2),
        _psi_jet=psi_jet, _psi_np=psi_np,
        _bound_jet=compile_jet(formation.bound, (TIME,)),
        _bound_np=compile_expression(formation.bound, (TIME,), NUMPY_OPS),
        n_leaders=nl,
        _psi_series=[[compile_series(expr, syms) for expr in row] for row in formation.dynamics],
        _bound_series=compile_series(formation.bound, (TIME,)))

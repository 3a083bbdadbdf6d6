"""The sliding-aware step: what passes a sliding onset (docs/theory.md section 16.5).

On a step where some follower edges ``k`` are near sliding (their bearing error small along the
centre), the state is carried in affine coordinates ``zeta = A x + a0``:

* per such edge (planar formations) the **normal coordinate** ``nu_k = n*_k . y_k``, with
  ``y_k = x_j - x_i`` and ``n*_k`` the exact target bearing turned by 90 degrees. Its equation
  is exactly ``nu_k' = -m_k k(w_k) nu_k / u_k + G_k`` (``u_k = ||y_k||``,
  ``k(w) = a + c/(w + eps)``, ``w_k = 2 s^2/(1 + sqrt(1 - s^2))`` with ``s = nu_k/u_k`` where
  ``z*_k . y_k > 0``, ``m_k`` 1 for a leader end and 2 for two followers, ``G_k`` the normal part
  of every other force on the edge). Each ``nu_k`` is bounded from above and below by a
  **scalar nonlinear comparison** (:func:`normal_upper`): piecewise linear functions whose
  slope is proven above (below) the right side over the segment they cover, with ``G_k`` and
  ``u_k`` enclosed over the step's tube. No Jacobian of the stiff edge term is taken, so the
  boundary layer costs nothing and its near-cancelling entries are never enclosed;
* the **reduced coordinates** ``eta = R x`` (rows ``R`` close to orthogonal to the normals'
  rows, so the stiff normal force ``k(w) n*_k nu_k/u_k`` enters only through the tiny ball
  ``R (E_i - E_j)^T n*_k``): the comparison system of section 16.2 for ``e_eta = eta - R c(t)``
  with the Jacobian of the field without the sliding edges' terms, the normal coordinates'
  spread and the edges' exact tangential force ``-h(w) R (E_i - E_j)^T z*_k``
  (``h = k w / 2``) as inputs.

Everything is ball arithmetic (python-flint); floats are guesses (the centre, ``R``, the
comparison's end values) whose consequences are checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from flint import arb, arb_mat

from bearingcert.proofs.prefix.comparison import (normal_lower, normal_upper, tangential_gain,
                                                  w_of_sine)
from bearingcert.proofs.prefix.field import ClosedLoopField
from bearingcert.proofs.prefix.jets import NotEnclosable, arb_hull
from bearingcert.proofs.prefix.steps import (centre_defect, edge_lower, eigenbasis,
                                             supersolution, upper)
from bearingcert.tolerances import PREFIX_NORMAL_SPREAD
from bearingcert.types import FloatArray

__all__ = ["SlidingEdge", "MixedFrame", "sliding_edges", "mixed_step", "to_mixed", "mixed_error",
           "sliding_try"]

@dataclass(frozen=True)
class SlidingEdge:
    """A follower edge carried by its normal coordinate.

    Attributes
    ----------
    i : int
        The follower end.
    j : int
        The other end (a follower index, or a leader ``-1 - l``).
    zs : tuple of flint.arb
        The target bearing ``z*_k`` from ``i`` to ``j`` (balls around the exact one).
    n : tuple of flint.arb
        ``z*_k`` turned by +90 degrees (exactly orthogonal to the exact ``z*_k``).
    m : int
        1 for a leader end, 2 for two followers.
    """

    i: int
    j: int
    zs: tuple
    n: tuple
    m: int


def sliding_edges(fld: ClosedLoopField, x: FloatArray, threshold: float) -> list[SlidingEdge]:
    """The edges whose float bearing error at ``x`` is below ``threshold`` (planar only).

    Parameters
    ----------
    fld : ClosedLoopField
        The closed loop.
    x : ndarray
        A float state (the centre).
    threshold : float
        The bearing-error norm under which an edge is carried by its normal coordinate.

    Returns
    -------
    list of SlidingEdge
        Empty outside the plane (the normal coordinate is a scalar there only).
    """
    if fld.p != 2:
        return []
    X = np.asarray(x, dtype=float).reshape(fld.n_f, 2)
    out = []
    for i in range(fld.n_f):
        for j, zs, zf in fld.neighbours[i]:
            if 0 <= j < i:
                continue  # a follower-follower edge once, from its smaller end
            other = X[j] if j >= 0 else fld.leaders_float[-1 - j]
            y = other - X[i]
            r = float(np.linalg.norm(y))
            if r > 0 and np.linalg.norm(y / r - zf) < threshold:
                out.append(SlidingEdge(i=i, j=j, zs=tuple(zs), n=(-zs[1], zs[0]),
                                       m=2 if j >= 0 else 1))
    return out


class MixedFrame:
    """The coordinates ``(eta, nu) = A x + a0`` of a sliding-aware step.

    Parameters
    ----------
    fld : ClosedLoopField
        The closed loop.
    edges : list of SlidingEdge
        The edges carried by their normal coordinates.
    R : ndarray, shape (N - len(edges), N)
        Float rows of the reduced coordinates (any rows completing the normals' rows to an
        invertible ``A``; near-orthogonal to them makes the step tight).
    """

    def __init__(self, fld: ClosedLoopField, edges: list[SlidingEdge], R: FloatArray) -> None:
        p, N = fld.p, fld.n_f * fld.p
        self.fld, self.edges, self.p, self.N = fld, edges, p, N
        self.r = N - len(edges)
        self.Rf = np.asarray(R, dtype=float)
        rows = [[arb(float(v)) for v in row] for row in self.Rf]
        self.offset = []
        for e in edges:
            row = [arb(0)] * N
            for d in range(p):
                row[e.i * p + d] -= e.n[d]
                if e.j >= 0:
                    row[e.j * p + d] += e.n[d]
            rows.append(row)
            off = arb(0)
            if e.j < 0:
                for d in range(p):
                    off += e.n[d] * fld.leaders[-1 - e.j][d]
            self.offset.append(off)
        self.A = arb_mat(rows)
        self.Ainv = self.A.inv()  # encloses the exact inverse of the exact A
        self.Rb = arb_mat(rows[:self.r])
        self.skip = frozenset(q for e in edges for q in ((e.i, e.j), (e.j, e.i)) if q[0] >= 0)
        # R (E_i - E_j)^T n*_k (tiny: R nearly orthogonal to the normals) and R (E_i - E_j)^T z*_k
        self.tiny, self.tang = [], []
        for e in edges:
            for vec, out in ((e.n, self.tiny), (e.zs, self.tang)):
                col = []
                for a_ in range(self.r):
                    acc = arb(0)
                    for d in range(p):
                        acc += self.Rb[a_, e.i * p + d] * vec[d]
                        if e.j >= 0:
                            acc -= self.Rb[a_, e.j * p + d] * vec[d]
                    col.append(acc)
                out.append(col)

    @classmethod
    def build(cls, fld: ClosedLoopField, edges: list[SlidingEdge], J: FloatArray
              ) -> "MixedFrame | None":
        """The frame with ``R = V_eta^{-1} Q^T`` (``Q`` the normals' orthogonal complement,
        ``V_eta`` an eigenbasis of ``Q^T J Q``).

        Parameters
        ----------
        fld : ClosedLoopField
            The closed loop.
        edges : list of SlidingEdge
            The sliding edges.
        J : ndarray
            A float Jacobian at the step (a choice of coordinates only).

        Returns
        -------
        MixedFrame or None
            None when the normals are dependent or ``A`` is not invertible in balls.
        """
        p, N = fld.p, fld.n_f * fld.p
        Nrows = np.zeros((len(edges), N))
        for k, e in enumerate(edges):
            nf = np.array([float(v.mid()) for v in e.n])
            Nrows[k, e.i * p:(e.i + 1) * p] -= nf
            if e.j >= 0:
                Nrows[k, e.j * p:(e.j + 1) * p] += nf
        _, sv, vt = np.linalg.svd(Nrows)
        if len(edges) and sv.min() < 1e-6:
            return None
        Q = vt[len(edges):].T  # orthonormal basis of the normals' complement
        if Q.shape[1] == 0:
            return None
        R = Q.T
        if Q.shape[1] > 1 and np.isfinite(J).all():
            Vq = eigenbasis(Q.T @ J @ Q)
            if Vq is not None:
                R = np.linalg.solve(Vq, Q.T)
        try:
            return cls(fld, edges, R)
        except (ZeroDivisionError, ValueError):
            return None

    def _y(self, e: SlidingEdge, X: list[arb]) -> list[arb]:
        other = [X[e.j * self.p + d] for d in range(self.p)] if e.j >= 0 else \
            self.fld.leaders[-1 - e.j]
        return [other[d] - X[e.i * self.p + d] for d in range(self.p)]

    def nu(self, X: list[arb]) -> list[arb]:
        """The normal coordinates ``n*_k . y_k`` over a box (or at a point), as balls.

        Parameters
        ----------
        X : list of flint.arb
            The followers' positions.

        Returns
        -------
        list of flint.arb
        """
        return [sum((e.n[d] * v for d, v in enumerate(self._y(e, X))), arb(0))
                for e in self.edges]

    def nu_rate(self, V: list[arb]) -> list[arb]:
        """``n*_k . (v_j - v_i)`` for a velocity-like vector ``V`` (leaders contribute 0).

        Parameters
        ----------
        V : list of flint.arb
            A vector in the followers' coordinates (a derivative of the state).

        Returns
        -------
        list of flint.arb
        """
        out = []
        for e in self.edges:
            acc = arb(0)
            for d in range(self.p):
                if e.j >= 0:
                    acc += e.n[d] * V[e.j * self.p + d]
                acc -= e.n[d] * V[e.i * self.p + d]
            out.append(acc)
        return out

    def lengths(self, X: list[arb]) -> list[arb]:
        """``u_k = ||y_k||`` over a box, with ``z*_k . y_k > 0`` proven (else NotEnclosable).

        Parameters
        ----------
        X : list of flint.arb
            The box of the step's tube.

        Returns
        -------
        list of flint.arb
            One length per sliding edge.
        """
        out = []
        for e in self.edges:
            y = self._y(e, X)
            if not sum((e.zs[d] * y[d] for d in range(self.p)), arb(0)) > 0:
                raise NotEnclosable("a sliding edge's bearing may turn away from its target")
            out.append(sum((v * v for v in y), arb(0)).sqrt())
        return out

    def tube(self, rng: list[arb], G: FloatArray, nu_lo: FloatArray, nu_hi: FloatArray,
             nu_c: list[arb]) -> list[arb]:
        """Balls containing ``c(t) + A^{-1} [+-G ; nu - nu_c(t)]`` over the step.

        Parameters
        ----------
        rng : list of flint.arb
            The centre's curve over the step.
        G : ndarray
            The reduced error's bound.
        nu_lo, nu_hi : ndarray
            The normal coordinates' bounds.
        nu_c : list of flint.arb
            The centre's normal coordinates over the step.

        Returns
        -------
        list of flint.arb
        """
        cols = [arb(0, float(g)) for g in G]
        cols += [arb_hull(float(lo), float(hi)) - c for lo, hi, c in zip(nu_lo, nu_hi, nu_c)]
        return [rng[i] + sum((self.Ainv[i, a] * cols[a] for a in range(self.N)), arb(0))
                for i in range(self.N)]

    def force(self, k: int, v: arb, u: arb, c: arb) -> list[arb]:
        """The edge's own force on its end ``i``: ``k(w) (n* v/u - (w/2) z*)`` (balls).

        Parameters
        ----------
        k : int
            The edge (index into :attr:`edges`).
        v : flint.arb
            Its normal coordinate.
        u : flint.arb
            Its length.
        c : flint.arb
            ``b psitilde^2``.

        Returns
        -------
        list of flint.arb
        """
        e = self.edges[k]
        s = v / u
        w = w_of_sine(s)
        a, eps = arb(self.fld.a), arb(self.fld.eps)
        ks = (a + c / (w + eps)) * s
        hw = tangential_gain(w, c, a, eps)
        return [ks * e.n[d] - hw * e.zs[d] for d in range(self.p)]


def _metzler(A: arb_mat) -> FloatArray:
    n = A.nrows()
    M = np.empty((n, A.ncols()))
    for i in range(n):
        for j in range(A.ncols()):
            M[i, j] = upper(A[i, j]) if i == j else float(A[i, j].abs_upper())
    return M


def mixed_step(fld: ClosedLoopField, mf: MixedFrame, E0: FloatArray, lo0: FloatArray,
               hi0: FloatArray, t0: float, t1: float, x0: FloatArray, x1: FloatArray):
    """One sliding-aware step (docs/theory.md section 16.5), or None when not proven.

    Parameters
    ----------
    fld : ClosedLoopField
        The closed loop.
    mf : MixedFrame
        The coordinates.
    E0 : ndarray
        ``|eta - R c(t0)| <= E0`` componentwise.
    lo0, hi0 : ndarray
        Bounds of the normal coordinates at ``t0``.
    t0, t1 : float
        The step.
    x0, x1 : ndarray
        The centre's nodes.

    Returns
    -------
    tuple or None
        ``(E1, lo1, hi1, tube, min edge, node box, control)``; ``control`` is ``(0, 0)``
        (the step size follows the enclosure's growth, not a defect here).
    """
    dfc = centre_defect(fld, t0, t1, x0, x1, mf.skip)
    if dfc is None:
        return None
    T, hb, p = dfc.T, dfc.hb, fld.p
    c = fld.gain_ball(T)
    a, eps = arb(fld.a), arb(fld.eps)
    try:
        nu_c = mf.nu(dfc.rng)
        nu_c1 = mf.nu([arb(float(v)) for v in x1])
    except ZeroDivisionError:
        return None
    K = len(mf.edges)
    spread = np.maximum(hi0 - lo0, 1e-12)
    alo = np.minimum(lo0, [float(v.lower()) for v in nu_c]) - spread
    ahi = np.maximum(hi0, [float(v.upper()) for v in nu_c]) + spread
    Gr = np.maximum(2.0 * E0, 1e-15) + 1e-12
    for _ in range(5):
        try:
            X = mf.tube(dfc.rng, Gr, alo, ahi, nu_c)
            u = mf.lengths(X)
            fr = fld.f_ball(X, T, mf.skip)
            Jr, _ = fld.jacobian_ball(X, T, mf.skip)
            forces = [mf.force(k, arb_hull(alo[k], ahi[k]), u[k], c) for k in range(K)]
        except (NotEnclosable, ZeroDivisionError):
            return None
        lo1, hi1, vmin, vmax = np.empty(K), np.empty(K), np.empty(K), np.empty(K)
        nodes_lo, nodes_hi = [None] * K, [None] * K
        ok = True
        for k, e in enumerate(mf.edges):
            acc = [-fr[e.i * p + d] + (fr[e.j * p + d] if e.j >= 0 else 0) for d in range(p)]
            for q, o in enumerate(mf.edges):  # the other sliding edges' forces on i and j
                if q == k:
                    continue
                for end, sign in ((o.i, 1), (o.j, -1)):
                    if end < 0:
                        continue
                    coef = (1 if end == e.j else 0) - (1 if end == e.i else 0)
                    if coef:
                        for d in range(p):
                            acc[d] += coef * sign * forces[q][d]
            Gk = sum((e.n[d] * acc[d] for d in range(p)), arb(0))
            try:
                # each bound may lose a fraction of the bounds' spread to its pieces' slopes
                tol = PREFIX_NORMAL_SPREAD * float(spread[k])
                up = normal_upper(float(hi0[k]), Gk, u[k], c, a, eps, e.m, hb, tol)
                dn = normal_lower(float(lo0[k]), Gk, u[k], c, a, eps, e.m, hb, tol)
            except (NotEnclosable, ZeroDivisionError):
                return None
            if up is None or dn is None:
                return None
            hi1[k], vmax[k], _, nodes_hi[k] = up
            lo1[k], _, vmin[k], nodes_lo[k] = dn
            if not (alo[k] < vmin[k] and vmax[k] < ahi[k]):
                ok = False
        if not ok:
            w_ = np.maximum(vmax - vmin, 1e-12)
            alo = np.minimum(alo, vmin - w_)
            ahi = np.maximum(ahi, vmax + w_)
            continue
        r = mf.r
        B = mf.Rb * arb_mat(Jr)
        A_ = B * mf.Ainv
        M = _metzler(arb_mat([[A_[i, j] for j in range(r)] for i in range(r)]))
        # the inputs piece by piece: the projected defect and the sliding edges' own forces
        # at the normal coordinates' range on the same piece of the step (docs/theory.md 16.6)
        coeffs = dfc.projected_coeffs(mf.Rb)
        g = np.zeros(r)
        try:
            for q in range(_PIECES):
                sq = -hb / 2 + hb * (q + _UNIT) / _PIECES
                inp = [k_[0] + sq * (k_[1] + sq * (k_[2] + sq * k_[3])) for k_ in coeffs]
                for k in range(K):
                    v = _pl_range(nodes_lo[k], q).union(_pl_range(nodes_hi[k], q))
                    s = v / u[k]
                    w = w_of_sine(s)
                    kk = a + c / (w + eps)
                    hw = tangential_gain(w, c, a, eps)
                    for i in range(r):
                        inp[i] += kk * s * mf.tiny[k][i] - hw * mf.tang[k][i]
                g = np.maximum(g, [float(v.abs_upper()) for v in inp])
        except (NotEnclosable, ZeroDivisionError):
            return None
        # |nu - nu_c| at equal times: the bounds against the centre's own normal coordinate
        e_c = [mf.nu(dfc.curve[0])] + [mf.nu_rate(d) for d in dfc.curve[1:]]
        dnu = [max(_tracking(nodes_hi[k], [e_[k] for e_ in e_c], hb, 1),
                   _tracking(nodes_lo[k], [e_[k] for e_ in e_c], hb, -1), 0.0)
               for k in range(K)]
        for i in range(r):
            acc = arb(g[i])
            for k in range(K):
                acc += arb(A_[i, r + k].abs_upper()) * arb(dnu[k])
            g[i] = upper(acc)
        E1 = supersolution(M, g, E0, t1 - t0, hb)
        if E1 is None:
            return None
        need = np.maximum(E0, E1)
        if not (need < Gr).all():
            Gr = 2.0 * need + 1e-15
            continue
        node = mf.tube([arb(float(v)) for v in x1], E1, lo1, hi1, nu_c1)
        # the projected defect holds the centre's own tangential force (O(1)): it cannot steer
        # the step size; the enclosure's growth does (enclosure.py)
        return E1, lo1, hi1, X, edge_lower(fld, X), node, (0.0, 0.0)
    return None


#: Pieces a sliding-aware step is cut into for its inputs' ranges (a choice of tightness).
_PIECES = 8
#: The ball [0, 1].
_UNIT = arb(0.5, 0.5)


def _pl_value(V: list, frac: tuple[int, int]) -> arb:
    """The piecewise linear function with values ``V`` at ``j/n`` (``n = len(V) - 1``) at the
    exact fraction ``frac = (num, den)`` of the step."""
    n = len(V) - 1
    num, den = frac[0] * n, frac[1]
    j = min(num // den, n - 1)
    return arb(V[j]) + (arb(V[j + 1]) - arb(V[j])) * (arb(num - j * den) / den)


def _pl_range(V: list, q: int) -> arb:
    """A ball containing the piecewise linear ``V`` on piece ``q`` of :data:`_PIECES`."""
    n = len(V) - 1
    out = _pl_value(V, (q, _PIECES)).union(_pl_value(V, (q + 1, _PIECES)))
    for j in range(n + 1):
        if q * n < j * _PIECES < (q + 1) * n:
            out = out.union(arb(V[j]))
    return out


def _tracking(V: list, e: list, hb: arb, sign: int) -> float:
    """An upper bound of ``sign (V(t) - nu_c(t))`` over the step.

    ``V`` piecewise linear on ``n`` equal substeps, ``nu_c(t_m + s) = e0 + e1 s + e2 s^2 +
    e3 s^3``. On a substep starting at ``s_a`` of length ``D``: ``V - nu_c = (V_a - nu_c(s_a))
    + theta (Delta V - D nu_c'(xi))`` with ``theta`` in ``[0, 1]`` and ``xi`` on the substep
    (the mean value theorem), so the bound follows the centre instead of spanning its motion.
    """
    n = len(V) - 1
    D = hb / n
    best = -math.inf
    for j in range(n):
        sa = -hb / 2 + D * j
        S = sa + D * _UNIT
        nuc = e[0] + sa * (e[1] + sa * (e[2] + sa * e[3]))
        slope = e[1] + S * (2 * e[2] + 3 * e[3] * S)
        diff = (arb(V[j]) - nuc) + _UNIT * ((arb(V[j + 1]) - arb(V[j])) - D * slope)
        best = max(best, upper(sign * diff))
    return best if math.isfinite(best) else math.inf


def _abs_apply(C: arb_mat, mags: FloatArray, rows: range) -> FloatArray:
    out = np.empty(len(rows))
    for n_, i in enumerate(rows):
        acc = arb(0)
        for j in range(C.ncols()):
            if mags[j] > 0:
                acc += arb(C[i, j].abs_upper()) * arb(float(mags[j]))
        out[n_] = upper(acc)
    return out


def to_mixed(mf: MixedFrame, B: arb_mat, mags: FloatArray, x: FloatArray
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The state ``x - c in B [-mags, mags]`` in the coordinates of ``mf``.

    Parameters
    ----------
    mf : MixedFrame
        The target coordinates.
    B : flint.arb_mat
        The error's frame (columns).
    mags : ndarray
        The error's componentwise bounds in that frame.
    x : ndarray
        The centre at that time.

    Returns
    -------
    E, lo, hi : ndarray
        ``|eta - R c| <= E`` and ``lo <= nu <= hi``.
    """
    C = mf.A * B
    E = _abs_apply(C, mags, range(mf.r))
    rad = _abs_apply(C, mags, range(mf.r, mf.N))
    nu = mf.nu([arb(float(v)) for v in x])
    lo = np.array([float((v - arb(r_)).lower()) for v, r_ in zip(nu, rad)])
    hi = np.array([float((v + arb(r_)).upper()) for v, r_ in zip(nu, rad)])
    return E, lo, hi


def mixed_error(mf: MixedFrame, E: FloatArray, lo: FloatArray, hi: FloatArray, x: FloatArray
                ) -> tuple[arb_mat, FloatArray]:
    """``x - c in A^{-1} [-mags, mags]`` from the coordinates of ``mf``.

    Parameters
    ----------
    mf : MixedFrame
        The coordinates.
    E, lo, hi : ndarray
        The reduced error's bound and the normal coordinates' bounds.
    x : ndarray
        The centre at that time.

    Returns
    -------
    B : flint.arb_mat
        ``A^{-1}``.
    mags : ndarray
    """
    nu = mf.nu([arb(float(v)) for v in x])
    dn = [max(upper(arb(float(h_)) - v), upper(v - arb(float(l_))))
          for v, l_, h_ in zip(nu, lo, hi)]
    return mf.Ainv, np.concatenate([np.asarray(E, dtype=float), np.array(dn, dtype=float)])


def sliding_try(fld: ClosedLoopField, edges: list[SlidingEdge], state: tuple | None,
                B: arb_mat, mags: FloatArray, t0: float, t1: float, x0: FloatArray,
                x1: FloatArray) -> tuple | None:
    """A sliding-aware step in the current coordinates, else in fresh ones.

    Parameters
    ----------
    fld : ClosedLoopField
        The closed loop.
    edges : list of SlidingEdge
        The edges to carry by their normal coordinates.
    state : tuple or None
        ``(mf, E, lo, hi)`` when the enclosure is in sliding coordinates already.
    B, mags : flint.arb_mat, ndarray
        The same error as ``x - c(t0) in B [-mags, mags]``.
    t0, t1 : float
        The step's ends.
    x0, x1 : ndarray
        The centre at ``t0`` and ``t1``.

    Returns
    -------
    tuple or None
        ``(mf, (E1, lo1, hi1, tube, min edge, node box, control))``.
    """
    key = [(e.i, e.j) for e in edges]
    tried = []
    if state is not None and [(e.i, e.j) for e in state[0].edges] == key:
        tried.append((state[0], state[1:]))
    J = fld.jacobian(0.5 * (t0 + t1), 0.5 * (x0 + x1))
    fresh = MixedFrame.build(fld, edges, J)
    if fresh is not None:
        tried.append((fresh, None))
    for mf, start in tried:
        if start is None:
            start = to_mixed(mf, B, mags, x0)
        got = mixed_step(fld, mf, *start, t0, t1, x0, x1)
        if got is not None:
            return mf, got
    return None

"""Compiled (numba) kernels of the ``cvode`` back end: the closed loop's edge terms and its Newton algebra.

One pass over the edges computes the bearings ``z_k``, the bearing errors
``xi_k = z_k - z*_k`` and the law's term, and scatters it to the robots (the
tail of edge ``k`` gets ``+term``, the head ``-term``, leaders nothing), as
:mod:`bearingcert.simulation.closedloop` does in CasADi. The Jacobian is
block-sparse along the sensing graph: edge ``k = (i, j)`` contributes the
``p x p`` block ``A_k = G_k P_k`` (``G_k = d term / d xi``, ``P_k = (I - z z^T)
/ ||y_k||``) at ``(i, j)`` and ``(j, i)`` with ``+``, and ``-A_k`` at ``(i, i)``
and ``(j, j)`` (rows of followers only), written straight into the CSR data
of a pattern fixed once.

Built-in law kinds (``LAW_*``): the compensated law (3) ``a xi + c xi /
(||xi||^2 + eps)`` with ``c = b psitilde(t)^2`` (``eps = 0``: ``Psi(0) = 0``),
and the plain law ``a xi``; any other registered law goes through
:data:`LAW_GENERIC` (its NumPy term and its CasADi Jacobian evaluated by the
back end, the geometry and the scatter here).

The Newton matrix ``I - gamma J`` is preconditioned by its ILU(0)
factorisation (:func:`ilu0`, same pattern, no fill) or factorised by SuperLU
(in :mod:`bearingcert.simulation.cvode_backend`). Every kernel is
sequential, so results are identical run to run; ``error_model="numpy"``
makes a division by zero produce ``inf``/``nan`` (caught by the integrator)
instead of raising inside the solver's callback.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = [
    "LAW_GENERIC",
    "LAW_COMPENSATED",
    "LAW_PLAIN",
    "edge_geometry",
    "rhs_edges",
    "scatter_terms",
    "jacobian_edges",
    "edge_matvec",
    "edge_matvec_2d",
    "rhs_edges_2d",
    "proportional",
    "law_term_jacobian",
    "ilu0",
    "ilu_solve",
    "newton_matrix",
    "min_edge_lengths",
]

#: Law kinds of the kernels.
LAW_GENERIC, LAW_COMPENSATED, LAW_PLAIN = 0, 1, 2

_JIT = {"cache": True, "nogil": True, "error_model": "numpy", "boundscheck": False}


def _jit(fn):
    """``numba.njit`` with an on-disk cache when one can be written (else compiled per process)."""
    try:
        return nb.njit(**_JIT)(fn)
    except RuntimeError:  # pragma: no cover - no writable cache location (read-only install)
        return nb.njit(**{**_JIT, "cache": False})(fn)


@_jit
def edge_geometry(x, tails, heads, zstar, p, xi, z, inv_len):  # pragma: no cover - compiled
    """Bearings ``z`` (m, p), bearing errors ``xi`` (m, p) and ``1 / ||y||`` (m,) at ``x``."""
    m = tails.size
    for k in range(m):
        s = 0.0
        ti = tails[k] * p
        hi = heads[k] * p
        for d in range(p):
            yd = x[hi + d] - x[ti + d]
            z[k, d] = yd
            s += yd * yd
        il = 1.0 / np.sqrt(s)
        inv_len[k] = il
        for d in range(p):
            zd = z[k, d] * il
            z[k, d] = zd
            xi[k, d] = zd - zstar[k, d]


@_jit
def rhs_edges(x, tails, heads, zstar, p, nl, kind, a, c, eps, out):  # pragma: no cover
    """``out = U(x)`` (control of every robot, zero for leaders) for a built-in law kind."""
    out[:] = 0.0
    m = tails.size
    xi = np.empty(p)
    for k in range(m):
        s = 0.0
        ti = tails[k] * p
        hi = heads[k] * p
        for d in range(p):
            yd = x[hi + d] - x[ti + d]
            xi[d] = yd
            s += yd * yd
        il = 1.0 / np.sqrt(s)
        n2 = 0.0
        for d in range(p):
            v = xi[d] * il - zstar[k, d]
            xi[d] = v
            n2 += v * v
        f = a
        if kind == LAW_COMPENSATED:
            if eps > 0.0:
                f += c / (n2 + eps)
            elif n2 > 0.0:
                f += c / n2
        for d in range(p):
            v = f * xi[d]
            out[ti + d] += v
            out[hi + d] -= v
    for q in range(nl * p):
        out[q] = 0.0


@_jit
def rhs_edges_2d(x, tails, heads, zstar, nl, kind, a, c, eps, out):  # pragma: no cover
    """:func:`rhs_edges` for ``p = 2``, unrolled (the same arithmetic, bit for bit)."""
    out[:] = 0.0
    for k in range(tails.size):
        ti = tails[k] * 2
        hi = heads[k] * 2
        y0 = x[hi] - x[ti]
        y1 = x[hi + 1] - x[ti + 1]
        il = 1.0 / np.sqrt(y0 * y0 + y1 * y1)
        e0 = y0 * il - zstar[k, 0]
        e1 = y1 * il - zstar[k, 1]
        n2 = e0 * e0 + e1 * e1
        f = a
        if kind == LAW_COMPENSATED:
            if eps > 0.0:
                f += c / (n2 + eps)
            elif n2 > 0.0:
                f += c / n2
        v0 = f * e0
        v1 = f * e1
        out[ti] += v0
        out[hi] -= v0
        out[ti + 1] += v1
        out[hi + 1] -= v1
    for q in range(nl * 2):
        out[q] = 0.0


@_jit
def scatter_terms(term, tails, heads, p, nl, out):  # pragma: no cover
    """``out = U`` from per-edge terms (m, p) of a generic law."""
    out[:] = 0.0
    for k in range(tails.size):
        ti = tails[k] * p
        hi = heads[k] * p
        for d in range(p):
            out[ti + d] += term[k, d]
            out[hi + d] -= term[k, d]
    for q in range(nl * p):
        out[q] = 0.0


@_jit
def law_term_jacobian(xi, kind, a, c, eps, G):  # pragma: no cover
    """``G[k] = d term / d xi`` (p x p) of a built-in law at every edge."""
    m, p = xi.shape
    for k in range(m):
        n2 = 0.0
        for d in range(p):
            n2 += xi[k, d] * xi[k, d]
        den = 0.0
        if kind == LAW_COMPENSATED:
            if eps > 0.0:
                den = n2 + eps
            elif n2 > 0.0:
                den = n2
        for d in range(p):
            for e in range(p):
                v = a if d == e else 0.0
                if den > 0.0:
                    v += c * ((1.0 / den if d == e else 0.0) - 2.0 * xi[k, d] * xi[k, e] / (den * den))
                G[k, d, e] = v


@_jit
def jacobian_edges(G, z, inv_len, pos, p, data, A):  # pragma: no cover
    """Write the edge blocks of ``dU/dx`` into the CSR data ``data`` (zeroed first).

    ``pos[k, s, d, e]`` is the data index of entry ``(d, e)`` of block ``s`` of
    edge ``k`` (``s``: 0 = (tail, tail), 1 = (tail, head), 2 = (head, tail),
    3 = (head, head)), ``-1`` for a leader's row. The blocks ``A_k`` are also
    kept in ``A`` (m, p, p) for :func:`edge_matvec`.
    """
    data[:] = 0.0
    m = G.shape[0]
    for k in range(m):
        il = inv_len[k]
        for d in range(p):
            for e in range(p):
                s = 0.0
                for q in range(p):
                    P = ((1.0 if q == e else 0.0) - z[k, q] * z[k, e]) * il
                    s += G[k, d, q] * P
                A[k, d, e] = s
        for d in range(p):
            for e in range(p):
                v = A[k, d, e]
                i0 = pos[k, 0, d, e]
                if i0 >= 0:
                    data[i0] -= v
                    data[pos[k, 1, d, e]] += v
                i2 = pos[k, 2, d, e]
                if i2 >= 0:
                    data[i2] += v
                    data[pos[k, 3, d, e]] -= v


@_jit
def edge_matvec(A, D, tails, heads, p, nl, v, out):  # pragma: no cover
    """``out = J v`` from the edge blocks ``A`` (m, p, p) and the followers' ``psi`` blocks ``D``.

    ``D`` (n, p, p) holds ``d psi_i / d x_i`` (zero for leaders and where ``psi`` is
    constant in ``x``). The same product as the CSR matrix, with each ``A_k``
    read once instead of four times.
    """
    n = D.shape[0]
    for i in range(n * p):
        out[i] = 0.0
    for i in range(nl, n):
        ip = i * p
        for d in range(p):
            s = 0.0
            for e in range(p):
                s += D[i, d, e] * v[ip + e]
            out[ip + d] = s
    w = np.empty(p)
    for k in range(tails.size):
        ti = tails[k] * p
        hi = heads[k] * p
        for d in range(p):
            s = 0.0
            for e in range(p):
                s += A[k, d, e] * (v[hi + e] - v[ti + e])
            w[d] = s
        if tails[k] >= nl:
            for d in range(p):
                out[ti + d] += w[d]
        if heads[k] >= nl:
            for d in range(p):
                out[hi + d] -= w[d]


@_jit
def edge_matvec_2d(A, D, tails, heads, nl, v, out):  # pragma: no cover
    """:func:`edge_matvec` for ``p = 2``, unrolled (the same arithmetic, bit for bit)."""
    n = D.shape[0]
    for i in range(2 * nl):
        out[i] = 0.0
    for i in range(nl, n):
        a = v[2 * i]
        b = v[2 * i + 1]
        out[2 * i] = D[i, 0, 0] * a + D[i, 0, 1] * b
        out[2 * i + 1] = D[i, 1, 0] * a + D[i, 1, 1] * b
    for k in range(tails.size):
        t = tails[k]
        h = heads[k]
        d0 = v[2 * h] - v[2 * t]
        d1 = v[2 * h + 1] - v[2 * t + 1]
        w0 = A[k, 0, 0] * d0 + A[k, 0, 1] * d1
        w1 = A[k, 1, 0] * d0 + A[k, 1, 1] * d1
        if t >= nl:
            out[2 * t] += w0
            out[2 * t + 1] += w1
        if h >= nl:
            out[2 * h] -= w0
            out[2 * h + 1] -= w1


@_jit
def proportional(u, v, rtol):  # pragma: no cover
    """``alpha`` with ``u = alpha v`` to within ``rtol max|u|`` in every entry, or NaN."""
    n = u.size
    best = -1
    big = 0.0
    for i in range(n):
        a = abs(v[i])
        if a > big:
            big = a
            best = i
    if best < 0 or big == 0.0:
        return np.nan
    alpha = u[best] / v[best]
    umax = 0.0
    for i in range(n):
        a = abs(u[i])
        if a > umax:
            umax = a
    tol = rtol * umax
    for i in range(n):
        if abs(u[i] - alpha * v[i]) > tol:
            return np.nan
    return alpha


@_jit
def newton_matrix(jdata, gamma, diag, out):  # pragma: no cover
    """CSR data of ``I - gamma J`` (``diag``: the data index of every diagonal entry)."""
    for q in range(jdata.size):
        out[q] = -gamma * jdata[q]
    for i in range(diag.size):
        out[diag[i]] += 1.0


@_jit
def ilu0(indptr, indices, diag, a):  # pragma: no cover
    """In-place ILU(0) of a CSR matrix with sorted indices (unit lower factor); False on a zero pivot."""
    n = indptr.size - 1
    for i in range(n):
        end = indptr[i + 1]
        for kk in range(indptr[i], diag[i]):
            k = indices[kk]
            piv = a[diag[k]]
            if piv == 0.0:
                return False
            lik = a[kk] / piv
            a[kk] = lik
            p1 = kk + 1
            for q in range(diag[k] + 1, indptr[k + 1]):
                j = indices[q]
                while p1 < end and indices[p1] < j:
                    p1 += 1
                if p1 == end:
                    break
                if indices[p1] == j:
                    a[p1] -= lik * a[q]
        if a[diag[i]] == 0.0:
            return False
    return True


@_jit
def ilu_solve(indptr, indices, diag, a, b, x):  # pragma: no cover
    """Solve ``L U x = b`` with the factors of :func:`ilu0`."""
    n = indptr.size - 1
    for i in range(n):
        s = b[i]
        for q in range(indptr[i], diag[i]):
            s -= a[q] * x[indices[q]]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for q in range(diag[i] + 1, indptr[i + 1]):
            s -= a[q] * x[indices[q]]
        x[i] = s / a[diag[i]]


@_jit
def min_edge_lengths(xs, tails, heads, p, out):  # pragma: no cover
    """Smallest edge length ``min_k ||y_k||`` of every row of ``xs`` (K, n p).

    The same arithmetic as ``numpy.linalg.norm(y, axis=-1)`` (the squares summed
    in coordinate order, then the square root), so the values agree bit for bit.
    """
    for r in range(xs.shape[0]):
        best = np.inf
        for k in range(tails.size):
            q = 0.0
            ti = tails[k] * p
            hi = heads[k] * p
            for d in range(p):
                v = xs[r, hi + d] - xs[r, ti + d]
                q += v * v
            q = np.sqrt(q)
            if q < best:
                best = q
        out[r] = best

"""The sampled-data loop's per-edge kernels, compiled with numba when it is installed.

Four operations cost ``O(m)`` per sample and dominate the loop at
``n = 10,000``: the edge vectors and bearings, the measurement (the model
of :mod:`bearingcert.implementation.model`: bias, noise, the bearing error
seen by each measuring follower), the scatter of the edge terms to the
robots, and the shortest edge between samples; two ``O(n)`` passes (the
error and scale at a point, the RK4 stiffness estimate) are fused too. Each is written twice, as a
numba loop (one pass over the edges, no temporaries) and as vectorised
NumPy (the reference, used when numba is missing); a test holds them
against each other and against the model. The control law's edge term is
not here: it is the law's own ``numpy_term`` (any registered law).

Examples
--------
>>> import numpy as np
>>> k = get_kernels("numpy")
>>> Z, L = k.bearings(np.array([[0.0, 0.0], [3.0, 4.0]]), np.array([0]), np.array([1]))
>>> Z.tolist(), L.tolist()
([[0.6, 0.8]], [5.0])
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from bearingcert.implementation.model import POLAR_SWITCH, perturb_bearings
from bearingcert.types import FloatArray, IntArray, KernelBackend

__all__ = ["Kernels", "get_kernels", "numba_available"]


@lru_cache(maxsize=1)
def _numba_module() -> Any:
    """numba, imported on first use (its import is not free), or None when missing."""
    try:  # numba is optional: the NumPy kernels compute the same quantities
        import numba
    except ImportError:  # pragma: no cover - depends on the environment
        return None
    return numba


def numba_available() -> bool:
    """True when numba can be imported (imports it).

    Returns
    -------
    bool
    """
    return _numba_module() is not None


@dataclass(frozen=True)
class Kernels:
    """One back end's kernels.

    Attributes
    ----------
    backend : {'numba', 'numpy'}
        Which implementation.
    bearings : callable
        ``bearings(X, tails, heads) -> (Z, L)``: unit bearings ``(m, p)`` and
        lengths ``(m,)``.
    measure : callable
        ``measure(Z, edge, sign, zstar, noise, bias, angles, directions) -> xi``:
        the bearing error ``(K, p)`` each measurement gives, in its edge's
        orientation (``sign`` +1 for the tail's measurement, -1 for the head's).
    scatter : callable
        ``scatter(T, robot, sign, n) -> U``: ``U[robot[r]] += sign[r] T[r]``.
    min_length : callable
        ``min_length(X, tails, heads) -> float``: the shortest edge.
    point_stats : callable
        ``point_stats(X, targets, offset) -> (||e||, S, finite)``: the error
        ``||X - targets - 1 (x) offset||``, the scale ``S(X)`` and whether every
        coordinate is finite, in one pass.
    stiffness : callable
        ``stiffness(P1, P2, P3, half) -> float``: ``max_i ||P3_i - P2_i|| /
        ||half (P2_i - P1_i)||`` over the rows where the denominator is above
        ``1e-12`` of ``half (|P1_i|_1 + |P2_i|_1)`` (0 when there is none).
    """

    backend: KernelBackend
    bearings: Any
    measure: Any
    scatter: Any
    min_length: Any
    point_stats: Any
    stiffness: Any


# --------------------------------------------------------------------------- NumPy


def _bearings_np(X: FloatArray, tails: IntArray, heads: IntArray) -> tuple[FloatArray, FloatArray]:
    Y = X[heads] - X[tails]
    L = np.sqrt((Y * Y).sum(axis=1))
    return Y / L[:, None], L


def _measure_np(Z: FloatArray, edge: IntArray, sign: FloatArray, zstar: FloatArray, noise: float,
                bias: float, angles: FloatArray | None,
                directions: FloatArray | None) -> FloatArray:
    s = sign[:, None]
    V = s * Z[edge]
    if noise != 0.0 or bias != 0.0:
        g = angles if angles is not None else np.zeros(edge.size)
        V = perturb_bearings(V, noise=noise, bias=bias, angles=g, directions=directions)
    return s * V - zstar[edge]


def _scatter_np(T: FloatArray, robot: IntArray, sign: FloatArray, n: int) -> FloatArray:
    W = sign[:, None] * T
    return np.stack([np.bincount(robot, weights=W[:, k], minlength=n)
                     for k in range(T.shape[1])], axis=1)


def _min_length_np(X: FloatArray, tails: IntArray, heads: IntArray) -> float:
    if not tails.size:
        return math.inf
    Y = X[heads] - X[tails]
    return float(np.sqrt((Y * Y).sum(axis=1).min()))


def _point_stats_np(X: FloatArray, targets: FloatArray,
                    offset: FloatArray) -> tuple[float, float, bool]:
    D = X - targets - offset
    C = X - X.mean(axis=0)
    return (float(np.sqrt((D * D).sum())), float(np.sqrt((C * C).sum() / X.shape[0])),
            bool(np.isfinite(X).all()))


def _stiffness_np(P1: FloatArray, P2: FloatArray, P3: FloatArray, half: float) -> float:
    num = np.sqrt(((P3 - P2) ** 2).sum(axis=1))
    den = half * np.sqrt(((P2 - P1) ** 2).sum(axis=1))
    scale = half * (np.abs(P1).sum(axis=1) + np.abs(P2).sum(axis=1))
    ok = den > 1e-12 * scale + 1e-300
    return float((num[ok] / den[ok]).max()) if ok.any() else 0.0


_NUMPY = Kernels("numpy", _bearings_np, _measure_np, _scatter_np, _min_length_np,
                 _point_stats_np, _stiffness_np)


# --------------------------------------------------------------------------- numba


def _build_numba() -> Kernels:  # pragma: no cover - exercised only with numba installed
    njit = _numba_module().njit(cache=True, nogil=True)

    @njit
    def bearings_nb(X, tails, heads, Z, L):
        m, p = Z.shape
        for k in range(m):
            s = 0.0
            for d in range(p):
                y = X[heads[k], d] - X[tails[k], d]
                Z[k, d] = y
                s += y * y
            r = math.sqrt(s)
            L[k] = r
            for d in range(p):
                Z[k, d] /= r

    @njit
    def min_length_nb(X, tails, heads):
        best = np.inf
        p = X.shape[1]
        for k in range(tails.size):
            s = 0.0
            for d in range(p):
                y = X[heads[k], d] - X[tails[k], d]
                s += y * y
            if s < best:
                best = s
        return math.sqrt(best)

    @njit
    def measure2_nb(Z, edge, sign, zstar, noise, bias, angles, perturb, xi):
        for r in range(edge.size):
            k = edge[r]
            sg = sign[r]
            v0 = sg * Z[k, 0]
            v1 = sg * Z[k, 1]
            if perturb:
                total = bias + noise * angles[r]
                c = math.cos(total)
                s = math.sin(total)
                w0 = c * v0 - s * v1
                w1 = s * v0 + c * v1
            else:
                w0 = v0
                w1 = v1
            xi[r, 0] = sg * w0 - zstar[k, 0]
            xi[r, 1] = sg * w1 - zstar[k, 1]

    @njit
    def measure3_nb(Z, edge, sign, zstar, noise, bias, angles, directions, use_noise, xi,
                    polar, cb, sb):
        for r in range(edge.size):
            k = edge[r]
            sg = sign[r]
            v0 = sg * Z[k, 0]
            v1 = sg * Z[k, 1]
            v2 = sg * Z[k, 2]
            if bias != 0.0:
                if abs(v2) > polar:
                    dot = v0
                    t0, t1, t2 = 1.0 - dot * v0, -dot * v1, -dot * v2
                else:
                    dot = v2
                    t0, t1, t2 = -dot * v0, -dot * v1, 1.0 - dot * v2
                tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
                v0 = cb * v0 + sb * (t0 / tn)
                v1 = cb * v1 + sb * (t1 / tn)
                v2 = cb * v2 + sb * (t2 / tn)
            if use_noise:
                theta = noise * angles[r]
                q0, q1, q2 = directions[r, 0], directions[r, 1], directions[r, 2]
                dot = q0 * v0 + q1 * v1 + q2 * v2
                d0, d1, d2 = q0 - dot * v0, q1 - dot * v1, q2 - dot * v2
                dn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                c = math.cos(theta)
                s = math.sin(theta)
                v0 = c * v0 + s * (d0 / dn)
                v1 = c * v1 + s * (d1 / dn)
                v2 = c * v2 + s * (d2 / dn)
            xi[r, 0] = sg * v0 - zstar[k, 0]
            xi[r, 1] = sg * v1 - zstar[k, 1]
            xi[r, 2] = sg * v2 - zstar[k, 2]

    @njit
    def scatter_nb(T, robot, sign, U):
        p = T.shape[1]
        for r in range(robot.size):
            i = robot[r]
            for d in range(p):
                U[i, d] += sign[r] * T[r, d]

    @njit
    def point_stats_nb(X, targets, offset):
        n, p = X.shape
        err = 0.0
        finite = True
        mean = np.zeros(p)
        for i in range(n):
            for d in range(p):
                x = X[i, d]
                if not math.isfinite(x):
                    finite = False
                mean[d] += x
                e = x - targets[i, d] - offset[d]
                err += e * e
        for d in range(p):
            mean[d] /= n
        sc = 0.0
        for i in range(n):
            for d in range(p):
                c = X[i, d] - mean[d]
                sc += c * c
        return math.sqrt(err), math.sqrt(sc / n), finite

    @njit
    def stiffness_nb(P1, P2, P3, half):
        n, p = P1.shape
        best = 0.0
        for i in range(n):
            num = 0.0
            den = 0.0
            scale = 0.0
            for d in range(p):
                a = P3[i, d] - P2[i, d]
                b = P2[i, d] - P1[i, d]
                num += a * a
                den += b * b
                scale += abs(P1[i, d]) + abs(P2[i, d])
            den = half * math.sqrt(den)
            if den > 1e-12 * half * scale + 1e-300:
                r = math.sqrt(num) / den
                if r > best:
                    best = r
        return best

    def point_stats(X, targets, offset):
        e, sc, ok = point_stats_nb(X, targets, np.ascontiguousarray(offset, dtype=float))
        return float(e), float(sc), bool(ok)

    def stiffness(P1, P2, P3, half):
        return float(stiffness_nb(np.ascontiguousarray(P1), np.ascontiguousarray(P2),
                                  np.ascontiguousarray(P3), float(half)))

    def bearings(X, tails, heads):
        Z = np.empty((tails.size, X.shape[1]))
        L = np.empty(tails.size)
        bearings_nb(X, tails, heads, Z, L)
        return Z, L

    def measure(Z, edge, sign, zstar, noise, bias, angles, directions):
        xi = np.empty((edge.size, Z.shape[1]))
        g = angles if angles is not None else np.zeros(edge.size)
        if Z.shape[1] == 2:
            measure2_nb(Z, edge, sign, zstar, float(noise), float(bias), g,
                        noise != 0.0 or bias != 0.0, xi)
        else:
            q = directions if directions is not None else np.zeros((edge.size, 3))
            measure3_nb(Z, edge, sign, zstar, float(noise), float(bias), g, q, noise != 0.0, xi,
                        POLAR_SWITCH, math.cos(bias), math.sin(bias))
        return xi

    def scatter(T, robot, sign, n):
        U = np.zeros((n, T.shape[1]))
        scatter_nb(np.ascontiguousarray(T), robot, sign, U)
        return U

    def min_length(X, tails, heads):
        if not tails.size:
            return math.inf
        return float(min_length_nb(X, tails, heads))

    kernels = Kernels("numba", bearings, measure, scatter, min_length, point_stats, stiffness)
    # compile now, for both dimensions (numba may warn about its cache: not an error here)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in (2, 3):
            X = np.eye(3)[:2, :p].copy() + np.arange(p)
            e = np.array([0], dtype=np.int64)
            Zs, _ = bearings(X, e, e + 1)
            sg = np.ones(1)
            measure(Zs, e, sg, Zs, 0.1, 0.1, np.zeros(1), np.zeros((1, 3)) + 1.0)
            measure(Zs, e, sg, Zs, 0.0, 0.0, None, None)
            scatter(Zs, e, sg, 2)
            min_length(X, e, e + 1)
            point_stats(X, X, np.zeros(p))
            stiffness(X, X + 1.0, X + 2.0, 0.5)
    return kernels


_CACHE: dict[str, Kernels] = {"numpy": _NUMPY}


def get_kernels(backend: KernelBackend | None = None) -> Kernels:
    """The kernels of a back end (default: numba when installed, else NumPy).

    Parameters
    ----------
    backend : {'numba', 'numpy'}, optional
        Which implementation; 'numba' without numba installed falls back to NumPy.

    Returns
    -------
    Kernels
    """
    want = backend or ("numba" if numba_available() else "numpy")
    if want == "numba" and not numba_available():  # pragma: no cover - depends on the environment
        want = "numpy"
    if want not in _CACHE:
        _CACHE[want] = _build_numba()
    return _CACHE[want]

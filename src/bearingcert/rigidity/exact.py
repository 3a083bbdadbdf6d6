"""The exact method of :mod:`bearingcert.rigidity.verified`: rational data and an exact LDLᵀ.

The targets are enclosed in rational intervals (exactly when they are
rational; otherwise by :mod:`mpmath` interval arithmetic on the exact sympy
values, 200 bits: :func:`bearingcert.symbolic.intervals.interval_of`),
:func:`target_enclosure`. From the
rational midpoints the follower block ``B^_ff`` is formed exactly
(:func:`exact_follower_block`; ``z z^T = y y^T / y^T y`` is rational for
rational ``y``), and its distance to the true ``B_ff`` is bounded rigorously
(:func:`enclosure_error`: ``||P(y) - P(y^)||_2 = sin(angle) <= 2 ||y - y^|| /
||y^||`` per edge, summed over each follower's block row, a block Schur bound
``||M||_2 <= max_i sum_j ||M_ij||_2``). Positive definiteness of the shifted
matrix is decided by an LDLᵀ in exact integer arithmetic
(:func:`is_positive_definite_exact`: fraction-free Bareiss elimination, the
pivots are the leading principal minors, all positive iff PD); when the
matrix is integerised by rounding to a dyadic grid, that rounding error
(``<= N 2^-(K+1)``) is added to the shift.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from bearingcert.symbolic.intervals import interval_of
from bearingcert.types import IntArray

__all__ = [
    "target_enclosure",
    "exact_follower_block",
    "enclosure_error",
    "is_positive_definite_exact",
]

_DYADIC_BITS = 64
_EXACT_LCM_BITS = 512


# --------------------------------------------------------------- enclosures


def target_enclosure(
    targets_exact: Any, shape: tuple[int, int] | None = None
) -> tuple[list[list[Fraction]], list[Fraction]]:
    """Rational midpoints and per-robot radii enclosing the exact targets.

    Parameters
    ----------
    targets_exact : sympy.Matrix or array_like
        Exact targets (sympy numbers/expressions), or floats (taken as exact).
    shape : tuple of int, optional
        ``(n, p)``; inferred when omitted.

    Returns
    -------
    mid : list of list of Fraction
        Midpoints, ``n x p``.
    radius : list of Fraction
        For each robot, the largest coordinate radius (0 when exact).

    Examples
    --------
    >>> mid, rad = target_enclosure(sp.Matrix([[0, sp.Rational(1, 2)]]))
    >>> mid, rad
    ([[Fraction(0, 1), Fraction(1, 2)]], [Fraction(0, 1)])
    """
    if isinstance(targets_exact, sp.MatrixBase):
        n, p = targets_exact.shape
        cells = [[targets_exact[i, j] for j in range(p)] for i in range(n)]
    else:
        arr = np.asarray(targets_exact, dtype=float)
        cells = [[Fraction(float(v)) for v in row] for row in arr.reshape(shape or arr.shape)]
    mid, rad = [], []
    for row in cells:
        mrow, r = [], Fraction(0)
        for c in row:
            if isinstance(c, Fraction):
                lo = hi = c
            else:
                lo, hi = interval_of(c)
            m = (lo + hi) / 2
            mrow.append(m)
            r = max(r, hi - m)
        mid.append(mrow)
        rad.append(r)
    return mid, rad


def _exact_blocks(mid: list[list[Fraction]], edges: IntArray) -> list[list[list[Fraction]]]:
    blocks = []
    for t, h in np.asarray(edges, dtype=np.int64).reshape(-1, 2):
        y = [mid[h][a] - mid[t][a] for a in range(len(mid[0]))]
        s = sum(v * v for v in y)
        p = len(y)
        blocks.append([[(1 if a == b else 0) - y[a] * y[b] / s for b in range(p)] for a in range(p)])
    return blocks


def exact_follower_block(
    mid: list[list[Fraction]], edges: IntArray, n_leaders: int
) -> list[list[Fraction]]:
    """Form ``B_ff`` exactly from rational positions (leaders first).

    Parameters
    ----------
    mid : list of list of Fraction
        Rational positions, ``n x p``.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.

    Returns
    -------
    list of list of Fraction
        The ``p n_f x p n_f`` follower block.

    Examples
    --------
    >>> F = Fraction
    >>> B = exact_follower_block([[F(0), F(0)], [F(1), F(1)]], np.array([[0, 1]]), 1)
    >>> [[str(v) for v in row] for row in B]
    [['1/2', '-1/2'], ['-1/2', '1/2']]
    """
    n, p = len(mid), len(mid[0])
    nf = n - n_leaders
    N = p * nf
    B = [[Fraction(0)] * N for _ in range(N)]
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    for (t, h), P in zip(edges, _exact_blocks(mid, edges)):
        ft, fh = int(t) - n_leaders, int(h) - n_leaders
        for i, j, sgn in ((ft, ft, 1), (fh, fh, 1), (ft, fh, -1), (fh, ft, -1)):
            if i < 0 or j < 0:
                continue
            for a in range(p):
                for b in range(p):
                    B[i * p + a][j * p + b] += sgn * P[a][b]
    return B


def _sqrt_up(q: Fraction) -> Fraction:
    """A rational upper bound on sqrt(q), q >= 0 (relative excess < 2^-60)."""
    if q == 0:
        return Fraction(0)
    a, b = q.numerator, q.denominator
    scale = 4**64
    root = math.isqrt(a * b * scale)
    return Fraction(root + 1, b * 2**64)


def enclosure_error(
    mid: list[list[Fraction]], radius: list[Fraction], edges: IntArray, n_leaders: int
) -> Fraction:
    """Bound ``||B_ff(x) - B_ff(mid)||_2`` over all ``x`` within ``radius`` of ``mid``.

    Per edge, ``||P(y) - P(y^)||_2 <= 2 ||y - y^|| / ||y^||`` with
    ``||y - y^|| <= sqrt(p) (r_i + r_j)``; the edge terms are summed over
    each follower's block row, doubled (diagonal plus off-diagonal block),
    and the largest row is returned.

    Parameters
    ----------
    mid : list of list of Fraction
        Rational midpoints, ``n x p``.
    radius : list of Fraction
        Per-robot coordinate radius.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.

    Returns
    -------
    fractions.Fraction
        An upper bound (0 when every radius is 0).

    Examples
    --------
    >>> F = Fraction
    >>> enclosure_error([[F(0), F(0)], [F(1), F(0)]], [F(0), F(0)], np.array([[0, 1]]), 1)
    Fraction(0, 1)
    """
    n, p = len(mid), len(mid[0])
    rows = [Fraction(0)] * n
    for t, h in np.asarray(edges, dtype=np.int64).reshape(-1, 2):
        t, h = int(t), int(h)
        r = radius[t] + radius[h]
        if r == 0:
            continue
        ylen2 = sum((mid[h][a] - mid[t][a]) ** 2 for a in range(p))
        eps = _sqrt_up(4 * p * r * r / ylen2)
        rows[t] += 2 * eps
        rows[h] += 2 * eps
    return max(rows[n_leaders:], default=Fraction(0))


# ----------------------------------------------------------- exact PD test


def _bareiss_is_pd(M: np.ndarray) -> bool:
    """PD test of a symmetric integer (object) matrix by fraction-free elimination."""
    N = M.shape[0]
    prev = 1
    for k in range(N):
        piv = M[k, k]
        if piv <= 0:
            return False
        if k + 1 < N:
            col = M[k + 1 :, k]
            M[k + 1 :, k + 1 :] = (piv * M[k + 1 :, k + 1 :] - np.outer(col, col)) // prev
        prev = piv
    return True


def is_positive_definite_exact(
    A: list[list[Fraction]] | np.ndarray, shift: Fraction | float | int = 0
) -> tuple[bool, dict[str, Any]]:
    """Decide exactly whether ``A - shift I`` is positive definite.

    The rational matrix is scaled to integers, exactly by the common
    denominator when it has at most 512 bits, otherwise by rounding to the
    grid ``2^-64`` with the rounding error (``<= N 2^-65`` in 2-norm) added
    to the shift (so a True answer is still a proof; False then means "not
    proven"). Then an exact LDL^T (Bareiss elimination) checks that every
    leading principal minor is positive.

    Parameters
    ----------
    A : list of list of Fraction or ndarray
        A symmetric rational matrix (floats are taken as exact).
    shift : Fraction or float or int
        The shift.

    Returns
    -------
    positive_definite : bool
        True when ``A - shift I`` is proven PD.
    info : dict
        ``scaling`` ('exact' or 'dyadic') and ``rounding_error``.

    Examples
    --------
    >>> F = Fraction
    >>> A = [[F(2), F(-1)], [F(-1), F(2)]]
    >>> is_positive_definite_exact(A, F(999, 1000))[0], is_positive_definite_exact(A, 1)[0]
    (True, False)
    """
    rows = [[v if isinstance(v, Fraction) else Fraction(v) for v in row] for row in A]
    N = len(rows)
    s = shift if isinstance(shift, Fraction) else Fraction(shift)
    if N == 0:
        return True, {"scaling": "exact", "rounding_error": 0.0}
    lcm = s.denominator
    for row in rows:
        for v in row:
            lcm = lcm * v.denominator // math.gcd(lcm, v.denominator)
            if lcm.bit_length() > _EXACT_LCM_BITS:
                break
        if lcm.bit_length() > _EXACT_LCM_BITS:
            break
    M = np.empty((N, N), dtype=object)
    if lcm.bit_length() <= _EXACT_LCM_BITS:
        for i, row in enumerate(rows):
            for j, v in enumerate(row):
                M[i, j] = v.numerator * (lcm // v.denominator)
        S = s * lcm  # integer by construction
        rounding = Fraction(0)
        scaling = "exact"
    else:
        K = _DYADIC_BITS
        scale = 2**K
        for i, row in enumerate(rows):
            for j, v in enumerate(row):
                M[i, j] = round(v * scale)
        rounding = Fraction(N, 2 ** (K + 1))
        S = (s + rounding) * scale
        scaling = f"dyadic 2^-{K}"
    S_int = -((-S.numerator) // S.denominator)  # ceil
    for i in range(N):
        M[i, i] -= S_int
    return _bareiss_is_pd(M), {"scaling": scaling, "rounding_error": float(rounding)}


"""Proven ``lambda_min(B_ff) > delta`` in multi-precision ball arithmetic (arb).

Where Rump's double-precision test (:mod:`bearingcert.rigidity.verified`)
cannot resolve a tiny ``lambda_min`` (its shift ``c ~ N u tr(B_ff)`` is of
the size of the eigenvalue) and the exact LDL^T is out of its size range,
``B_ff - delta I`` is proven positive definite in ball (midpoint-radius)
arithmetic: python-flint's ``arb`` (Arb, F. Johansson), in which every
operation returns a ball that contains the exact result for every choice of
the operands inside their balls.

1. Each exact target coordinate is enclosed at the working precision by the
   project's interval walker (:func:`bearingcert.symbolic.intervals.interval_of`:
   :mod:`mpmath` interval arithmetic on the sympy value, a few bits above the
   working precision) and turned into an ``arb`` ball containing that rational
   interval; rational (and float) targets are exact.
2. ``B_ff`` is assembled in ball arithmetic: per edge ``y = x_j - x_i`` and the
   projector ``P = I - y y^T / (y^T y)``, summed into the follower block. The
   ball matrix contains the true ``B_ff`` of the exact targets.
3. A Cholesky factorisation of ``B_ff - delta I`` (``delta`` an exact double)
   is run in ball arithmetic. If every pivot ball lies strictly above 0, the
   exact factorisation of the true matrix has positive pivots too, so it is
   positive definite and ``lambda_min(B_ff) > delta``. A pivot ball entirely
   ``<= 0`` proves that ``B_ff - delta I`` is *not* positive definite (a smaller
   ``delta`` is tried); a pivot ball containing 0 is unresolved, and the
   precision is doubled (64, 128, ... bits) up to
   :data:`bearingcert.tolerances.MULTIPRECISION_MAX_PREC` or until the time
   budget :data:`bearingcert.tolerances.MULTIPRECISION_TIME_BUDGET_S` is spent.

The factorisation works on the envelope (profile) of the matrix after a
reverse Cuthill-McKee ordering of the follower graph: the Cholesky factor of a
symmetric matrix has no nonzero left of the first nonzero of each row of the
matrix, so the entries left of it are exact zeros and are skipped (a symmetric
permutation does not change the eigenvalues).

Examples
--------
>>> import sympy as sp
>>> s, c = sp.sin(sp.pi / 7), sp.cos(sp.pi / 7)
>>> sq = sp.Matrix([[0, 0], [c, s], [c - s, s + c], [-s, c]])   # a rotated unit square
>>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]])
>>> lb = multiprecision_lower_bound(np.array(sq.evalf(), dtype=float), e, 2, 1 - 2**-0.5,
...                                 targets_exact=sq)
>>> lb.proven, lb.method, lb.value < 1 - 2**-0.5, lb.settings["precision_bits"]
(True, 'multiprecision', True, 64)
"""

from __future__ import annotations

import math
import time
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.sparse as sps
from scipy.sparse.csgraph import reverse_cuthill_mckee

from bearingcert.rigidity.verified import DELTA_FACTORS, MULTIPRECISION_MAX, LowerBound
from bearingcert.symbolic.intervals import interval_of
from bearingcert.tolerances import (
    MULTIPRECISION_MAX_PREC,
    MULTIPRECISION_MIN_PREC,
    MULTIPRECISION_TIME_BUDGET_S,
)
from bearingcert.types import FloatArray, IntArray

__all__ = [
    "MULTIPRECISION_MAX",
    "ENCLOSURE_EXTRA_BITS",
    "target_balls",
    "ball_follower_block",
    "envelope_order",
    "ball_cholesky_test",
    "multiprecision_lower_bound",
]

#: Bits above the working precision at which the exact targets are enclosed.
ENCLOSURE_EXTRA_BITS = 16


def _flint() -> Any:
    import flint  # python-flint: a dependency; imported where it is used

    return flint


def _ball(lo: Fraction, hi: Fraction) -> Any:
    """An arb ball containing the rational interval ``[lo, hi]`` (current precision)."""
    flint = _flint()
    a = flint.arb(flint.fmpq(lo.numerator, lo.denominator))
    if hi == lo:
        return a
    return a.union(flint.arb(flint.fmpq(hi.numerator, hi.denominator)))


def target_balls(targets: FloatArray, targets_exact: Any, prec: int) -> list[list[Any]]:
    """Enclose every exact target coordinate in an ``arb`` ball at ``prec`` bits.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Float targets (the data when ``targets_exact`` is None: taken as exact).
    targets_exact : sympy.Matrix or None
        Exact targets (sympy numbers or constant expressions).
    prec : int
        Working precision in bits; the enclosures are computed at
        ``prec + ENCLOSURE_EXTRA_BITS`` by :func:`~bearingcert.symbolic.intervals.interval_of`.

    Returns
    -------
    list of list of flint.arb
        ``n x p`` balls, rounded at ``prec`` bits (compute with them under
        ``flint.ctx.prec = prec``).

    Examples
    --------
    >>> import flint, sympy as sp
    >>> b = target_balls(np.zeros((1, 1)), sp.Matrix([[sp.sqrt(2)]]), 64)[0][0]
    >>> (b * b).contains(2), b.rad() < 2.0**-60
    (True, True)
    """
    flint = _flint()
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    if targets_exact is None:
        return [[flint.arb(float(x[i, a])) for a in range(p)] for i in range(n)]
    old = flint.ctx.prec
    try:
        flint.ctx.prec = prec
        return [[_ball(*interval_of(targets_exact[i, a], prec + ENCLOSURE_EXTRA_BITS))
                 for a in range(p)] for i in range(n)]
    finally:
        flint.ctx.prec = old


def ball_follower_block(balls: list[list[Any]], edges: IntArray, n_leaders: int) -> list[list[Any]]:
    """Assemble ``B_ff`` in ball arithmetic from target balls (leaders first).

    Each edge adds its bearing projector ``I - y y^T / (y^T y)``, ``y = x_h - x_t``,
    to the follower block; the ball matrix contains ``B_ff`` for every choice
    of the targets in their balls.

    Parameters
    ----------
    balls : list of list of flint.arb
        Target balls, ``n x p``.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.

    Returns
    -------
    list of list of flint.arb
        The ``p n_f x p n_f`` block (structural zeros are exact zeros).

    Examples
    --------
    >>> import flint
    >>> B = ball_follower_block([[flint.arb(0)] * 2, [flint.arb(1)] * 2], np.array([[0, 1]]), 1)
    >>> [[float(v.mid()) for v in row] for row in B]
    [[0.5, -0.5], [-0.5, 0.5]]
    """
    flint = _flint()
    n, p = len(balls), len(balls[0])
    N = p * (n - n_leaders)
    B = [[flint.arb(0) for _ in range(N)] for _ in range(N)]
    for t, h in np.asarray(edges, dtype=np.int64).reshape(-1, 2):
        t, h = int(t), int(h)
        y = [balls[h][a] - balls[t][a] for a in range(p)]
        s = y[0] * y[0]
        for a in range(1, p):
            s += y[a] * y[a]
        P = [[(1 if a == b else 0) - y[a] * y[b] / s for b in range(p)] for a in range(p)]
        ft, fh = t - n_leaders, h - n_leaders
        for i, j, sgn in ((ft, ft, 1), (fh, fh, 1), (ft, fh, -1), (fh, ft, -1)):
            if i < 0 or j < 0:
                continue
            for a in range(p):
                for b in range(p):
                    if sgn > 0:
                        B[i * p + a][j * p + b] += P[a][b]
                    else:
                        B[i * p + a][j * p + b] -= P[a][b]
    return B


def envelope_order(edges: IntArray, n_leaders: int, n: int, p: int) -> tuple[IntArray, IntArray]:
    """A bandwidth-reducing order of the follower unknowns and each row's first column.

    Parameters
    ----------
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.
    n : int
        Number of robots.
    p : int
        Dimension.

    Returns
    -------
    order : ndarray
        The unknowns in elimination order (reverse Cuthill-McKee on the follower
        graph, each follower's ``p`` coordinates together).
    first : ndarray
        For each row of the permuted matrix, the first column of its envelope.

    Examples
    --------
    >>> order, first = envelope_order(np.array([[0, 1], [1, 2]]), 1, 3, 1)
    >>> sorted(order.tolist()), first.tolist()
    ([0, 1], [0, 0])
    """
    nf = n - n_leaders
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2) - n_leaders
    e = e[(e[:, 0] >= 0) & (e[:, 1] >= 0)]
    G = sps.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(nf, nf)).tocsr()
    G = G + G.T + sps.identity(nf, format="csr")
    robots = np.asarray(reverse_cuthill_mckee(G.tocsr(), symmetric_mode=True), dtype=np.int64)
    position = np.empty(nf, dtype=np.int64)
    position[robots] = np.arange(nf)
    order = (robots[:, None] * p + np.arange(p)[None, :]).ravel()
    first_robot = position.copy()
    for a, b in e:
        pa, pb = position[a], position[b]
        first_robot[a] = min(first_robot[a], pb)
        first_robot[b] = min(first_robot[b], pa)
    first = np.repeat(first_robot[robots] * p, p)
    return order, first


def ball_cholesky_test(A: list[list[Any]], shift: float, order: IntArray | None = None,
                       first: IntArray | None = None) -> tuple[str, dict[str, Any]]:
    """Run a Cholesky factorisation of ``A - shift I`` in ball arithmetic.

    Parameters
    ----------
    A : list of list of flint.arb
        A symmetric ball matrix.
    shift : float
        The shift (an exact double).
    order : ndarray, optional
        Elimination order (a symmetric permutation); natural when omitted.
    first : ndarray, optional
        First envelope column of each row *in that order* (entries left of it
        are exact zeros of ``A``); 0 when omitted.

    Returns
    -------
    status : {'pd', 'not pd', 'unresolved'}
        'pd': every pivot ball is positive, so every matrix in ``A`` minus
        ``shift I`` is positive definite; 'not pd': a pivot ball is ``<= 0``
        after positive ones, so none is; 'unresolved': a pivot ball contains 0.
    info : dict
        ``pivot`` (index of the deciding pivot), ``min_pivot`` (smallest
        pivot midpoint), ``max_pivot_radius``.

    Examples
    --------
    >>> import flint
    >>> A = [[flint.arb(2), flint.arb(-1)], [flint.arb(-1), flint.arb(2)]]
    >>> ball_cholesky_test(A, 0.999)[0], ball_cholesky_test(A, 1.001)[0]
    ('pd', 'not pd')
    """
    flint = _flint()
    N = len(A)
    order = np.arange(N) if order is None else np.asarray(order)
    first = np.zeros(N, dtype=np.int64) if first is None else np.asarray(first)
    s = flint.arb(shift)
    L: list[list[Any]] = []  # L[i][j - first[i]]
    diag: list[Any] = []
    min_pivot, max_rad = math.inf, 0.0
    for i in range(N):
        oi, fi = int(order[i]), int(first[i])
        row: list[Any] = []
        for j in range(fi, i):
            oj, fj = int(order[j]), int(first[j])
            acc = A[oi][oj]
            Lj = L[j]
            for k in range(max(fi, fj), j):
                acc -= row[k - fi] * Lj[k - fj]
            row.append(acc / diag[j])
        d = A[oi][oi] - s
        for v in row:
            d -= v * v
        mid = float(d.mid())
        min_pivot = min(min_pivot, mid)
        max_rad = max(max_rad, float(d.rad()))
        info = {"pivot": i, "min_pivot": min_pivot, "max_pivot_radius": max_rad}
        if d > 0:
            diag.append(d.sqrt())
            L.append(row)
            continue
        return ("not pd" if d <= 0 else "unresolved"), info
    return "pd", {"pivot": N, "min_pivot": min_pivot, "max_pivot_radius": max_rad}


def _precisions(start: int, limit: int) -> list[int]:
    out, prec = [], max(2, int(start))
    while prec <= limit:
        out.append(prec)
        prec *= 2
    return out


def multiprecision_lower_bound(
    targets: FloatArray,
    edges: IntArray,
    n_leaders: int,
    lambda_float: float,
    *,
    targets_exact: Any = None,
    factors: tuple[float, ...] = DELTA_FACTORS,
    max_prec: int = MULTIPRECISION_MAX_PREC,
    min_prec: int = MULTIPRECISION_MIN_PREC,
    time_budget: float = MULTIPRECISION_TIME_BUDGET_S,
) -> LowerBound:
    """Prove ``lambda_min(B_ff) > delta`` by a ball Cholesky in arb, raising the precision.

    ``delta = f * lambda_float`` for ``f`` in ``factors`` (closest to 1 first).
    At each precision (``min_prec``, doubled up to ``max_prec``) the targets
    are enclosed, ``B_ff`` is assembled in balls and ``B_ff - delta I`` is
    factorised; an unresolved pivot moves to the next precision. When the
    closest factor is proven too high (``B_ff - delta I`` not positive
    definite), the smallest factor is tried next, and if that is proven too,
    the factors between (descending) only sharpen it; if the smallest one is
    proven too high as well, the attempt ends (the float estimate is wrong,
    or ``B_ff`` is singular). The time budget is checked before every
    factorisation.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Float targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.
    lambda_float : float
        A float estimate of ``lambda_min(B_ff)`` (positive).
    targets_exact : sympy.Matrix, optional
        Exact targets; when omitted the float targets are the exact data.
    factors : tuple of float
        Fractions of ``lambda_float`` tried as ``delta``.
    max_prec : int
        Highest precision tried, bits.
    min_prec : int
        First precision tried, bits.
    time_budget : float
        Seconds after which no further precision is started.

    Returns
    -------
    LowerBound
        ``method='multiprecision'``; ``settings`` has ``precision_bits``,
        ``delta_factor``, ``seconds``, ``attempts``.

    Examples
    --------
    >>> x = np.array([[0., 0.], [2., 0.], [1., 1e-9]])
    >>> lb = multiprecision_lower_bound(x, np.array([[0, 2], [1, 2]]), 2, 2e-18)
    >>> lb.proven, 1e-18 < lb.value < 2e-18
    (True, True)
    """
    lam = float(lambda_float)
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    N = p * (n - n_leaders)
    base = {"N": N, "max_prec": max_prec, "time_budget_s": time_budget}
    if not (lam > 0 and math.isfinite(lam)):
        return LowerBound(None, False, "multiprecision", f"ball Cholesky in arb not attempted: "
                          f"float lambda_min = {lam:.3g} is not positive", lam, None, base)
    try:
        flint = _flint()
    except ImportError:  # pragma: no cover - python-flint is a dependency
        return LowerBound(None, False, "multiprecision", "ball Cholesky in arb not attempted: "
                          "python-flint is not installed", lam, None, base)
    order, first = envelope_order(edges, n_leaders, n, p)
    start = time.perf_counter()
    attempts: list[dict[str, Any]] = []
    # the closest factor first; when it is proven too high, the smallest next (a float
    # estimate far off, or a singular B_ff, then costs two factorisations); when that one
    # is proven, the ones between (descending) only sharpen it
    queue = list(dict.fromkeys([factors[0], factors[-1], *factors[1:-1]]))
    k = 0
    best: tuple[int, float, float] | None = None  # (precision, factor, delta) proven
    old = flint.ctx.prec
    reason = f"the precision limit {max_prec} bits was reached"
    out_of_time = False

    def proven(prec: int, f: float, delta: float) -> LowerBound:
        seconds = time.perf_counter() - start
        return LowerBound(
            delta, True, "multiprecision",
            f"multi-precision: ball Cholesky in arb at {prec} bits (python-flint) of B_ff "
            f"assembled in ball arithmetic from enclosures of the exact targets "
            f"({prec + ENCLOSURE_EXTRA_BITS}-bit interval arithmetic) proves B_ff - "
            f"{delta:.6g} I positive definite (N = {N}, every pivot ball positive, "
            f"{seconds:.2g} s)", lam, (lam - delta) / lam,
            {**base, "precision_bits": prec, "delta_factor": f, "seconds": seconds,
             "attempts": attempts, "ordering": "reverse Cuthill-McKee envelope"})

    try:
        for prec in _precisions(min_prec, max_prec):
            flint.ctx.prec = prec
            reason = f"the precision limit {max_prec} bits was reached"
            A = None
            while k < len(queue):
                if time.perf_counter() - start > time_budget:
                    reason = f"the time budget of {time_budget:g} s ran out at {prec} bits"
                    out_of_time = True
                    break
                if A is None:
                    A = ball_follower_block(target_balls(x, targets_exact, prec), edges,
                                            n_leaders)
                f = queue[k]
                delta = float(f * lam)
                status, info = ball_cholesky_test(A, delta, order, first)
                attempts.append({"precision_bits": prec, "delta_factor": f,
                                 "status": status, **info})
                if status == "pd":
                    if best is None and k == 1 and len(queue) > 2:
                        best = (prec, f, delta)  # the smallest factor: try to sharpen it
                        k += 1
                        continue
                    return proven(prec, f, delta)
                if status == "unresolved":
                    if best is not None:
                        return proven(*best)
                    break
                # proven not positive definite at this shift
                reason = (f"B_ff - {f} * {lam:.6g} I is proven not positive definite (a "
                          f"pivot ball <= 0 at {prec} bits): the float estimate is too high")
                if k == 1 and best is None:
                    k = len(queue)
                    break
                k += 1
            else:
                if best is not None:
                    return proven(*best)
            if k >= len(queue) or out_of_time:
                if best is not None:
                    return proven(*best)
                break
    finally:
        flint.ctx.prec = old
    return LowerBound(None, False, "multiprecision",
                      f"ball Cholesky in arb could not prove B_ff - delta I positive definite "
                      f"for delta >= {factors[-1]} * {lam:.6g}: {reason}", lam, None,
                      {**base, "seconds": time.perf_counter() - start, "attempts": attempts})

"""Rigorous lower bounds on ``lambda_min(B_ff)``.

A float estimate ``lam`` of ``lambda_min(B_ff)`` is turned into a proven
bound by choosing ``delta`` just below ``lam`` and proving
``B_ff - delta I`` positive definite, in one of two ways:

``exact`` (small formations)
    The targets are enclosed in rational intervals (exactly when they are
    rational; otherwise by :mod:`mpmath` interval arithmetic on the exact
    sympy values, 200 bits). From the rational midpoints the follower block
    ``B^_ff`` is formed exactly (``z z^T = y y^T / y^T y`` is rational for
    rational ``y``). The distance to the true ``B_ff`` is bounded
    rigorously: ``||P(y) - P(y^)||_2 = sin(angle) <= 2 ||y - y^|| / ||y^||``
    per edge, summed over each follower's block row (a block Schur bound,
    ``||M||_2 <= max_i sum_j ||M_ij||_2``). If the matrix is integerised by
    rounding to a dyadic grid, that rounding error (``<= N 2^-(K+1)``) is added
    too. Positive definiteness of the shifted integer matrix is decided by an
    LDL^T in exact integer arithmetic (fraction-free Bareiss elimination: the
    pivots are the leading principal minors, all positive iff PD).

``verified`` (up to a few thousand unknowns)
    Rump's verified positive-definiteness test (S. M. Rump, "Verification of
    positive definiteness", BIT 46, 2006): if the floating-point Cholesky
    factorisation of ``fl(A - c I)`` succeeds with
    ``c >= gamma_{N+1}/(1 - gamma_{N+1}) tr(A) + u max a_ii + (underflow)``,
    ``gamma_k = k u / (1 - k u)``, ``u = 2^-53``, then ``A`` is positive
    definite (Demmel's backward error bound of Cholesky holds for any order
    of summation, so LAPACK's blocked ``dpotrf`` qualifies). The rounding
    errors in forming the float ``B_ff`` from the targets are bounded a
    priori (:func:`float_follower_block_error`) and added to ``delta``.

``multiprecision`` (up to a few hundred unknowns, when the verified test fails)
    Where Rump's shift (``~ N u tr(B_ff)``) is of the size of ``lambda_min``,
    a Cholesky factorisation of ``B_ff - delta I`` in arb ball arithmetic, on
    ``B_ff`` assembled in balls from enclosures of the exact targets, with the
    precision doubled from 64 bits until every pivot ball is positive (or a
    limit is reached): :mod:`bearingcert.rigidity.multiprecision`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import mpmath
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import sympy as sp

from bearingcert.rigidity.laplacian import bearing_laplacian, follower_block
from bearingcert.symbolic.intervals import compile_interval
from bearingcert.types import FloatArray, IntArray

__all__ = [
    "EXACT_MAX",
    "VERIFIED_MAX",
    "DELTA_FACTORS",
    "UNIT_ROUNDOFF",
    "LowerBound",
    "gamma",
    "interval_of",
    "target_enclosure",
    "exact_follower_block",
    "enclosure_error",
    "is_positive_definite_exact",
    "is_positive_definite_verified",
    "is_positive_definite_verified_sparse",
    "sparse_structure",
    "VERIFIED_SPARSE_MAX",
    "MULTIPRECISION_MAX",
    "float_follower_block_error",
    "lower_bound_lambda_min",
]

#: Largest ``p n_f`` for which the exact method is used by default.
EXACT_MAX = 60
#: Largest ``p n_f`` for which the verified floating-point method is used by default.
VERIFIED_MAX = 6000
#: Largest ``p n_f`` for the verified method with a sparse Cholesky (beyond ``VERIFIED_MAX``).
VERIFIED_SPARSE_MAX = 2_000_000
#: Largest ``p n_f`` for which the multi-precision ball Cholesky is tried when the verified
#: test fails (Python loops over the envelope: a few seconds per precision at this size).
MULTIPRECISION_MAX = 400
#: Unit roundoff of IEEE double precision.
UNIT_ROUNDOFF = 2.0**-53
_ETA = 2.0**-1074  # smallest positive subnormal
_IV_PREC = 200
_DYADIC_BITS = 64
_EXACT_LCM_BITS = 512
#: Fractions of the float value tried for ``delta``, closest first.
DELTA_FACTORS = (1 - 2**-10, 1 - 2**-8, 0.99, 0.9, 0.5)


@dataclass(frozen=True)
class LowerBound:
    """A proven lower bound on ``lambda_min(B_ff)``, or the record of a failed attempt.

    Attributes
    ----------
    value : float or None
        ``delta`` with ``lambda_min(B_ff) > delta`` proven, or None.
    proven : bool
        True when ``value`` is a proven bound.
    method : str
        ``"exact"``, ``"verified"``, ``"verified-sparse"``, ``"multiprecision"`` or ``"none"``.
    description : str
        One line naming the method and its settings.
    lambda_float : float
        The float estimate the bound was chosen under.
    relative_gap : float or None
        ``(lambda_float - value) / lambda_float``.
    settings : dict
        Error terms and parameters used.
    """

    value: float | None
    proven: bool
    method: str
    description: str
    lambda_float: float
    relative_gap: float | None
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Return the bound as JSON-ready data.

        Returns
        -------
        dict
        """
        return {
            "value": self.value, "proven": self.proven, "method": self.method,
            "description": self.description, "lambda_float": self.lambda_float,
            "relative_gap": self.relative_gap, "settings": dict(self.settings),
        }


def gamma(k: int, u: float = UNIT_ROUNDOFF) -> float:
    """Return Higham's ``gamma_k = k u / (1 - k u)``, rounded upwards.

    Parameters
    ----------
    k : int
        Number of rounding errors.
    u : float
        Unit roundoff.

    Returns
    -------
    float

    Examples
    --------
    >>> gamma(1) > 2.0**-53
    True
    """
    if k * u >= 1:
        raise ValueError("k u >= 1: gamma_k undefined")
    return float(np.nextafter(k * u / (1 - k * u), np.inf)) * (1 + 4 * u)


# --------------------------------------------------------------- enclosures


def _raw_to_fraction(raw: tuple) -> Fraction:
    sign, man, exp, _ = raw
    value = Fraction(man) * (Fraction(2) ** exp)
    return -value if sign else value


def interval_of(expr: sp.Expr, prec: int = _IV_PREC) -> tuple[Fraction, Fraction]:
    """Return a rigorous rational enclosure ``[lo, hi]`` of a constant expression.

    Rational numbers are returned exactly (``lo == hi``); anything else is
    evaluated in :mod:`mpmath` interval arithmetic by the shared walker
    :func:`bearingcert.symbolic.intervals.compile_interval`.

    Parameters
    ----------
    expr : sympy.Expr
        A real constant (as produced by the spec parser).
    prec : int
        Working precision in bits.

    Returns
    -------
    tuple of fractions.Fraction

    Examples
    --------
    >>> lo, hi = interval_of(sp.sqrt(2))
    >>> lo <= Fraction(14142135623730951, 10**16) and lo * lo <= 2 <= hi * hi
    True
    >>> interval_of(sp.Rational(1, 3))
    (Fraction(1, 3), Fraction(1, 3))
    """
    expr = sp.sympify(expr)
    if expr.is_Rational:
        q = Fraction(int(expr.p), int(expr.q))
        return q, q
    if expr.is_Float:
        num, den = sp.Rational(expr).as_numer_denom()
        q = Fraction(int(num), int(den))
        return q, q
    old = mpmath.iv.prec
    mpmath.iv.prec = prec
    try:
        x = compile_interval(expr, [])([])
    finally:
        mpmath.iv.prec = old
    lo, hi = (_raw_to_fraction(r) for r in x._mpi_)
    return lo, hi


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


# -------------------------------------------------------- verified float test


def is_positive_definite_verified(
    A: FloatArray | sps.spmatrix, shift: float = 0.0, error: float = 0.0
) -> tuple[bool, dict[str, Any]]:
    """Rump's verified test: is every ``A'`` with ``||A' - A||_2 <= error`` such that ``A' - shift I`` is PD?

    Computes ``c = alpha tr(A - shift I) + u max_i (a_ii - shift) + underflow``,
    ``alpha = gamma_{N+1} / (1 - gamma_{N+1})`` (times ``1 + 1e-6`` for the
    rounding of ``c`` itself), forms ``fl(A - (shift + error + c) I)`` and runs
    LAPACK's Cholesky on it. Success proves the claim (S. M. Rump, BIT 2006,
    from Demmel's bound ``|R^T R - A~| <= gamma_{N+1} |R^T||R|``).

    Parameters
    ----------
    A : ndarray or scipy.sparse matrix, shape (N, N)
        A symmetric float matrix (densified).
    shift : float
        The shift ``delta``.
    error : float
        A bound on ``||A' - A||_2`` for the true matrix ``A'``.

    Returns
    -------
    positive_definite : bool
        True when proven.
    info : dict
        The constants used (``c``, ``alpha``, ``total_shift``) and, on
        failure, why.

    Examples
    --------
    >>> A = np.array([[2.0, -1.0], [-1.0, 2.0]])
    >>> is_positive_definite_verified(A, 0.999)[0], is_positive_definite_verified(A, 1.0)[0]
    (True, False)
    """
    A = A.toarray() if sps.issparse(A) else np.array(A, dtype=float, copy=True)
    N = A.shape[0]
    info: dict[str, Any] = {"N": N, "shift": float(shift), "error": float(error)}
    if N == 0:
        return True, info
    total = _rump_total_shift(np.diag(A), N + 1, N, shift, error, info)
    if total is None:
        return False, info
    idx = np.arange(N)
    A[idx, idx] -= total
    if not np.all(A[idx, idx] > 0):
        info["reason"] = "a diagonal entry of the shifted matrix is not positive"
        return False, info
    try:
        sla.cholesky(A, lower=False, overwrite_a=True, check_finite=True)
    except np.linalg.LinAlgError:
        info["reason"] = "floating-point Cholesky of the shifted matrix failed"
        return False, info
    return True, info


def _rump_total_shift(diag: FloatArray, k: int, N: int, shift: float, error: float,
                      info: dict[str, Any]) -> float | None:
    """Rump's total shift ``shift + error + c`` for ``gamma_k`` (None, with a reason, when a
    diagonal entry of ``A - shift I`` is not positive)."""
    u = UNIT_ROUNDOFF
    g = gamma(k)
    alpha = g / (1 - g) * (1 + 4 * u)
    d = np.asarray(diag, dtype=float) - shift
    if not np.all(d > 0):
        info["reason"] = "a diagonal entry of A - shift I is not positive"
        return None
    maxd = float(d.max())
    uf = 4.0 * (N + 1) * (2.0 * (N + 2) + maxd) * _ETA
    c = (alpha * float(d.sum()) + u * maxd + uf) * (1 + 1e-6)
    total = float(np.nextafter((shift + error + c) * (1 + 4 * u), np.inf))
    info.update({"alpha": alpha, "gamma_index": int(k), "c": c, "total_shift": total})
    return total


def is_positive_definite_verified_sparse(
    A: sps.spmatrix, shift: float = 0.0, error: float = 0.0, *,
    ordering: IntArray | None = None, structure: Any = None,
) -> tuple[bool, dict[str, Any]]:
    """Rump's verified test with a sparse Cholesky (:mod:`bearingcert.rigidity.cholesky`).

    As :func:`is_positive_definite_verified`, with ``gamma_{N+1}`` replaced by
    ``gamma_{rho+2}``, ``rho`` the largest number of off-diagonal nonzeros in
    a row of the factor (from the structure alone, before any arithmetic):
    only products of structural nonzeros carry rounding errors.

    Parameters
    ----------
    A : scipy.sparse matrix, shape (N, N)
        Symmetric, with a full diagonal.
    shift : float
        The shift ``delta``.
    error : float
        A bound on ``||A' - A||_2`` for the true matrix ``A'``.
    ordering : ndarray, optional
        Fill-reducing symmetric permutation for the factorisation.
    structure : SparseCholesky, optional
        The analysed structure (:func:`sparse_structure`) to reuse across shifts.

    Returns
    -------
    positive_definite : bool
    info : dict
        ``c``, ``alpha``, ``gamma_index``, ``total_shift``, ``row_max``,
        ``nnz_L`` and, on failure, why.

    Examples
    --------
    >>> A = sps.csr_matrix(np.array([[2.0, -1.0], [-1.0, 2.0]]))
    >>> is_positive_definite_verified_sparse(A, 0.999)[0], is_positive_definite_verified_sparse(A, 1.0)[0]
    (True, False)
    """
    A = sps.csr_matrix(A, dtype=float)
    N = A.shape[0]
    info: dict[str, Any] = {"N": N, "shift": float(shift), "error": float(error)}
    if N == 0:
        return True, info
    A.sum_duplicates()
    A.eliminate_zeros()
    F = structure if structure is not None else sparse_structure(A, ordering)
    info.update({"row_max": F.row_max, "nnz_L": F.nnz})
    total = _rump_total_shift(A.diagonal(), F.row_max + 2, N, shift, error, info)
    if total is None:
        return False, info
    shifted = (A - total * sps.identity(N, format="csr")).tocsr()
    shifted.sum_duplicates()
    if not np.all(shifted.diagonal() > 0):
        info["reason"] = "a diagonal entry of the shifted matrix is not positive"
        return False, info
    if not F.factor(shifted):
        info["reason"] = (f"floating-point sparse Cholesky of the shifted matrix failed at "
                          f"pivot {F.failed_at}")
        return False, info
    return True, info


def sparse_structure(A: sps.spmatrix, ordering: IntArray | None = None) -> Any:
    """The sparse Cholesky structure of ``A - c I`` for any ``c`` leaving the diagonal positive.

    That is the structure of ``|A| + I`` (``A``'s nonzeros and the full
    diagonal; nothing cancels), analysed once.

    Parameters
    ----------
    A : scipy.sparse matrix
        Symmetric.
    ordering : ndarray, optional
        Fill-reducing symmetric permutation.

    Returns
    -------
    SparseCholesky

    Examples
    --------
    >>> sparse_structure(sps.identity(3, format="csr")).row_max
    0
    """
    from bearingcert.rigidity.cholesky import SparseCholesky

    A = sps.csr_matrix(A, dtype=float)
    A.eliminate_zeros()
    return SparseCholesky(abs(A) + sps.identity(A.shape[0], format="csr"), ordering)


def float_follower_block_error(
    targets: FloatArray,
    edges: IntArray,
    n_leaders: int,
    target_error: FloatArray | None = None,
) -> float:
    """Bound ``||B_ff(x*) - fl(B_ff)||_2`` for the float block assembled by
    :func:`bearingcert.rigidity.laplacian.bearing_laplacian`.

    Per edge: ``2 sqrt(p) (rho_i + rho_j) / ||y||`` for the targets' own error
    ``rho`` (distance of the float targets from the exact ones), ``2 u`` for
    the subtraction ``y = x_j - x_i``, and ``p gamma_{p+4}`` for forming
    ``I - y y^T / y^T y``; per follower block row, twice the sum over its
    edges plus ``p gamma_{d_i} d_i`` for summing the ``d_i`` diagonal terms
    (block Schur bound). Everything is inflated by ``1 + 1e-6``.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        The float targets used for assembly.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders (first robots).
    target_error : ndarray, shape (n,), optional
        ``rho_i``: bound on the distance of each float coordinate from the
        exact one; zero (the floats are the data) when omitted.

    Returns
    -------
    float

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [0., 1.]])
    >>> 0 < float_follower_block_error(x, np.array([[0, 2], [1, 2]]), 2) < 1e-14
    True
    """
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    u = UNIT_ROUNDOFF
    y = x[edges[:, 1]] - x[edges[:, 0]]
    ylen = np.linalg.norm(y, axis=1) * (1 - 8 * u)
    eps = np.full(edges.shape[0], 2 * u + p * gamma(p + 4))
    if target_error is not None:
        rho = np.asarray(target_error, dtype=float)
        eps = eps + 2 * math.sqrt(p) * (rho[edges[:, 0]] + rho[edges[:, 1]]) / ylen
    rows = np.bincount(edges.ravel(), weights=np.repeat(2 * eps, 2), minlength=n)
    deg = np.bincount(edges.ravel(), minlength=n).astype(float)
    gam_deg = deg * u / (1 - deg * u) * (1 + 4 * u)
    rows = rows + p * gam_deg * deg * (1 + 1e-12)
    if n_leaders >= n:
        return 0.0
    return float(rows[n_leaders:].max() * (1 + 1e-6))


# ----------------------------------------------------------- orchestration


def _target_radius_float(targets: FloatArray, mid: list[list[Fraction]], radius: list[Fraction]) -> FloatArray:
    """rho_i: distance of float targets from the exact enclosure, rounded up."""
    out = np.zeros(len(mid))
    for i, row in enumerate(mid):
        worst = Fraction(0)
        for a, m in enumerate(row):
            worst = max(worst, abs(Fraction(float(targets[i, a])) - m) + radius[i])
        out[i] = float(np.nextafter(float(worst), np.inf)) * (1 + 4 * UNIT_ROUNDOFF)
    return out


def lower_bound_lambda_min(
    targets: FloatArray,
    edges: IntArray,
    n_leaders: int,
    lambda_float: float,
    *,
    targets_exact: Any = None,
    method: str = "auto",
    B_ff: FloatArray | sps.spmatrix | None = None,
    exact_max: int = EXACT_MAX,
    verified_max: int = VERIFIED_MAX,
    verified_sparse_max: int = VERIFIED_SPARSE_MAX,
    ordering: IntArray | None = None,
    target_error: FloatArray | None = None,
    factors: tuple[float, ...] = DELTA_FACTORS,
    multiprecision_max: int = MULTIPRECISION_MAX,
) -> LowerBound:
    """Prove ``lambda_min(B_ff) > delta`` for ``delta`` just below a float estimate.

    ``delta = f * lambda_float`` is tried for ``f`` in ``factors`` (closest to 1
    first); the first proven value is returned.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Float targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.
    lambda_float : float
        A float estimate of ``lambda_min(B_ff)``.
    targets_exact : sympy.Matrix, optional
        Exact targets; when omitted the float targets are the exact data.
    method : {'auto', 'exact', 'verified', 'verified-sparse', 'multiprecision'}
        'auto' uses 'exact' when ``p n_f <= exact_max``, 'verified' (dense
        Cholesky) when ``p n_f <= verified_max``, 'verified-sparse' (sparse
        Cholesky, :mod:`bearingcert.rigidity.cholesky`) when ``p n_f <=
        verified_sparse_max``, and otherwise gives up (``proven=False``).
        When 'verified' does not prove the bound and ``p n_f <=
        multiprecision_max``, the ball Cholesky in arb
        (:mod:`bearingcert.rigidity.multiprecision`) is tried next;
        'multiprecision' runs only that.
    B_ff : ndarray or sparse matrix, optional
        The float follower block, if already assembled.
    exact_max : int
        Size limit of the exact method under 'auto'.
    verified_max : int
        Size limit of the verified method under 'auto'.
    verified_sparse_max : int
        Size limit of the sparse verified method under 'auto'.
    ordering : ndarray, optional
        Fill-reducing permutation of ``B_ff`` for the sparse method.
    target_error : ndarray, shape (n,), optional
        A proven bound per robot on the distance of its float target
        coordinates from the exact ones (e.g. half an ulp when the spec's
        targets are plain decimal numbers); when given, the verified methods
        use it instead of enclosing ``targets_exact``.
    factors : tuple of float
        Fractions of ``lambda_float`` tried as ``delta``.
    multiprecision_max : int
        Size limit of the multi-precision fallback of the verified method.

    Returns
    -------
    LowerBound

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]])
    >>> lb = lower_bound_lambda_min(x, e, 2, 1 - 2**-0.5)
    >>> lb.proven, lb.method, lb.value < 1 - 2**-0.5
    (True, 'exact', True)
    """
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    N = p * (n - n_leaders)
    lam = float(lambda_float)
    if method not in ("auto", "exact", "verified", "verified-sparse", "multiprecision"):
        raise ValueError(f"unknown method {method!r} (use auto, exact, verified, "
                         "verified-sparse or multiprecision)")
    if method == "auto":
        method = ("exact" if N <= exact_max else "verified" if N <= verified_max
                  else "verified-sparse" if N <= verified_sparse_max else "none")
    if method == "none":
        return LowerBound(None, False, "none",
                          f"no rigorous bound: p n_f = {N} exceeds the verified limit "
                          f"{max(verified_max, verified_sparse_max)}",
                          lam, None, {"N": N, "verified_max": verified_max,
                                      "verified_sparse_max": verified_sparse_max})
    if not (lam > 0 and math.isfinite(lam)):
        return LowerBound(None, False, "none",
                          f"no rigorous bound attempted: float lambda_min = {lam:.3g} is not positive",
                          lam, None, {"N": N})
    if method == "multiprecision":
        from bearingcert.rigidity.multiprecision import multiprecision_lower_bound

        return multiprecision_lower_bound(x, edges, n_leaders, lam, targets_exact=targets_exact,
                                          factors=factors)
    if method == "verified-sparse":
        return _verified_sparse_bound(x, edges, n_leaders, lam, B_ff, ordering, factors,
                                      target_error if target_error is not None else
                                      _target_error(x, targets_exact))
    if targets_exact is None:
        mid, radius = target_enclosure(x)
    else:
        mid, radius = target_enclosure(targets_exact)
    exact_data = all(r == 0 for r in radius)
    if method == "exact":
        Bhat = exact_follower_block(mid, edges, n_leaders)
        err = enclosure_error(mid, radius, edges, n_leaders)
        for f in factors:
            delta = float(f * lam)
            ok, info = is_positive_definite_exact(Bhat, Fraction(delta) + err)
            if ok:
                enc = ("of B_ff itself (rational targets)" if exact_data and info["scaling"] == "exact"
                       else f"of a rational enclosure of B_ff (target radius <= "
                       f"{float(max(radius)):.1e} by mpmath interval arithmetic at {_IV_PREC} bits; "
                       f"enclosure error {float(err):.1e}, scaling {info['scaling']} error "
                       f"{info['rounding_error']:.1e}, both added to delta)")
                return LowerBound(
                    delta, True, "exact",
                    f"exact: LDL^T in exact integer arithmetic (Bareiss) {enc} proves "
                    f"B_ff - {delta:.6g} I positive definite",
                    lam, (lam - delta) / lam,
                    {"N": N, "delta_factor": f, "enclosure_error": float(err),
                     "target_radius": float(max(radius)), **info},
                )
        return LowerBound(None, False, "exact",
                          f"exact LDL^T could not prove B_ff - delta I PD for delta >= "
                          f"{factors[-1]} * {lam:.6g}", lam, None, {"N": N})
    # verified floating point
    if B_ff is None:
        B_ff = follower_block(bearing_laplacian(x, edges, sparse=True), n_leaders, p)
    rho = _rho_from(x, mid, radius)
    data_err = float_follower_block_error(x, edges, n_leaders, rho)
    A = B_ff.toarray() if sps.issparse(B_ff) else np.asarray(B_ff, dtype=float)
    # Rump's test cannot resolve an eigenvalue below its own shift c (plus the data
    # error): skip the dense Cholesky factorisations when the float estimate is
    # there (a float lambda_min near zero). Declining to attempt is always sound.
    diag = np.diag(A)
    g = gamma(N + 1)
    resolution = (g / (1 - g) * float(diag.sum()) + UNIT_ROUNDOFF * float(diag.max(initial=0.0))
                  + data_err)
    if lam <= resolution:
        return _after_double(LowerBound(None, False, "verified",
                          f"verified Cholesky test not attempted: float lambda_min {lam:.3g} is "
                          f"below its resolution {resolution:.2e} (Rump's shift for N = {N} plus "
                          "the data error bound)", lam, None,
                          {"data_error": data_err, "resolution": resolution}),
            x, edges, n_leaders, targets_exact, factors, multiprecision_max)
    last: dict[str, Any] = {}
    for f in factors:
        delta = float(f * lam)
        ok, info = is_positive_definite_verified(A, delta, data_err)
        last = info
        if ok:
            return LowerBound(
                delta, True, "verified",
                f"verified floating point: Rump (2006) Cholesky test proves B_ff - {delta:.6g} I "
                f"positive definite (N = {N}, Cholesky shift c = {info['c']:.2e}, assembly and "
                f"target error bound {data_err:.2e} added)",
                lam, (lam - delta) / lam,
                {"delta_factor": f, "data_error": data_err,
                 "target_error_max": 0.0 if rho is None else float(rho.max()), **info},
            )
    return _after_double(LowerBound(None, False, "verified",
                                    f"verified Cholesky test failed for delta >= {factors[-1]} * "
                                    f"{lam:.6g}: {last.get('reason', '')}", lam, None,
                                    {"data_error": data_err, **last}),
                         x, edges, n_leaders, targets_exact, factors, multiprecision_max)


def _after_double(failed: LowerBound, x: FloatArray, edges: IntArray, n_leaders: int,
                  targets_exact: Any, factors: tuple[float, ...], limit: int) -> LowerBound:
    """The multi-precision ball Cholesky after the double-precision test did not prove."""
    N = x.shape[1] * (x.shape[0] - n_leaders)
    if N > limit:
        return failed
    from bearingcert.rigidity.multiprecision import multiprecision_lower_bound

    lb = multiprecision_lower_bound(x, edges, n_leaders, failed.lambda_float,
                                    targets_exact=targets_exact, factors=factors)
    settings = {**lb.settings, "double_precision": failed.description}
    if lb.proven:
        return LowerBound(lb.value, True, lb.method,
                          f"{lb.description}; the double-precision test first: "
                          f"{failed.description}", lb.lambda_float, lb.relative_gap, settings)
    return LowerBound(None, False, lb.method, f"{failed.description}; then {lb.description}",
                      lb.lambda_float, None, {**failed.settings, **settings})


def _rho_from(x: FloatArray, mid: list[list[Fraction]], radius: list[Fraction]
              ) -> FloatArray | None:
    """rho_i from an enclosure of the exact targets (None: the floats are the data)."""
    n, p = x.shape
    if all(r == 0 for r in radius) and all(
            Fraction(float(x[i, a])) == mid[i][a] for i in range(n) for a in range(p)):
        return None
    return _target_radius_float(x, mid, radius)


def _target_error(x: FloatArray, targets_exact: Any) -> FloatArray | None:
    """rho_i for the exact targets ``targets_exact`` (None: the floats are the data)."""
    return None if targets_exact is None else _rho_from(x, *target_enclosure(targets_exact))


def _verified_sparse_bound(x: FloatArray, edges: IntArray, n_leaders: int, lam: float,
                           B_ff: Any, ordering: IntArray | None, factors: tuple[float, ...],
                           rho: FloatArray | None) -> LowerBound:
    """The verified method with a sparse Cholesky: structure once, a factorisation per shift."""
    n, p = x.shape
    N = p * (n - n_leaders)
    if B_ff is None:
        B_ff = follower_block(bearing_laplacian(x, edges, sparse=True), n_leaders, p)
    A = sps.csr_matrix(B_ff, dtype=float)
    data_err = float_follower_block_error(x, edges, n_leaders, rho)
    F = sparse_structure(A, ordering)
    probe: dict[str, Any] = {}
    total0 = _rump_total_shift(A.diagonal(), F.row_max + 2, N, 0.0, 0.0, probe)
    common = {"data_error": data_err, "row_max": F.row_max, "nnz_L": F.nnz,
              "target_error_max": 0.0 if rho is None else float(np.max(rho))}
    if total0 is None:
        return LowerBound(None, False, "verified-sparse", f"sparse verified test not attempted: "
                          f"{probe['reason']}", lam, None, {**common, **probe})
    c = probe["c"]
    # a shift whose total reaches the float estimate cannot succeed: each attempt is a
    # full factorisation, so only those with room (5 % of the gap) are tried
    tried = [f for f in factors if (1 - f) * lam > 1.05 * (c + data_err)]
    if not tried:
        return LowerBound(None, False, "verified-sparse",
                          f"sparse verified Cholesky test not attempted: float lambda_min "
                          f"{lam:.3g} is below its resolution {c + data_err:.2e} (Rump's shift "
                          f"with gamma_{F.row_max + 2} plus the data error bound)", lam, None,
                          {**common, "resolution": c + data_err})
    last: dict[str, Any] = {}
    for f in tried:
        delta = float(f * lam)
        ok, info = is_positive_definite_verified_sparse(A, delta, data_err, structure=F)
        last = info
        if ok:
            return LowerBound(
                delta, True, "verified-sparse",
                f"verified floating point: Rump (2006) Cholesky test with a sparse factor "
                f"(up-looking, {'fill-reducing' if ordering is not None else 'natural'} "
                f"order, nnz(L) = {F.nnz}, at most "
                f"{F.row_max} products per entry: gamma_{F.row_max + 2}) proves B_ff - "
                f"{delta:.6g} I positive definite (N = {N}, Cholesky shift c = {info['c']:.2e}, "
                f"assembly and target error bound {data_err:.2e} added)",
                lam, (lam - delta) / lam, {"delta_factor": f, **common, **info})
    return LowerBound(None, False, "verified-sparse",
                      f"sparse verified Cholesky test failed for delta >= {tried[-1]} * "
                      f"{lam:.6g}: {last.get('reason', '')}", lam, None, {**common, **last})

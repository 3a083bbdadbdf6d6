"""Rump's verified positive-definiteness test in floating point, dense and sparse.

S. M. Rump, "Verification of positive definiteness", BIT 46, 2006: if the
floating-point Cholesky factorisation of ``fl(A - c I)`` succeeds with
``c >= gamma_{N+1}/(1 - gamma_{N+1}) tr(A) + u max a_ii + (underflow)``,
``gamma_k = k u / (1 - k u)``, ``u = 2^-53``, then ``A`` is positive definite
(Demmel's backward error bound of Cholesky holds for any order of summation,
so LAPACK's blocked ``dpotrf`` qualifies): :func:`is_positive_definite_verified`.
With a sparse factor (:mod:`bearingcert.rigidity.cholesky`) ``gamma_{N+1}``
becomes ``gamma_{rho+2}``, ``rho`` the largest number of off-diagonal
nonzeros in a row of the factor: :func:`is_positive_definite_verified_sparse`.
The rounding errors in forming the float ``B_ff`` from the targets are
bounded a priori (:func:`float_follower_block_error`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from bearingcert.types import FloatArray, IntArray

__all__ = [
    "UNIT_ROUNDOFF",
    "gamma",
    "is_positive_definite_verified",
    "is_positive_definite_verified_sparse",
    "sparse_structure",
    "float_follower_block_error",
]

#: Unit roundoff of IEEE double precision.
UNIT_ROUNDOFF = 2.0**-53
_ETA = 2.0**-1074  # smallest positive subnormal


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

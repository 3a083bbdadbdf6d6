"""Smallest eigenpairs of ``B_ff``, its null space, and the bearing-rigidity rank test.

Float computations (dense ``eigh`` for small matrices, shift-invert ``eigsh``
in a nested-dissection order for large ones); the rigorous bounds are in
:mod:`bearingcert.rigidity.verified`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from bearingcert.rigidity.laplacian import (
    DENSE_MAX,
    bearing_laplacian,
    bearing_rigidity_matrix,
    laplacian_row_bound,
    nested_dissection_order,
)
from bearingcert.tolerances import LEADER_BATCH_BYTES, NULL_RTOL
from bearingcert.types import FloatArray, IntArray

__all__ = ['NULL_RTOL', 'RANK_SVD_MAX', 'EigenResult', 'ShiftInvertFactor', 'smallest_eigenpairs',
           'lambda_min', 'null_space', 'rigidity_rank', 'schur_rank', 'leader_set_spectra']




#: Largest ``p n`` for which the rank of ``R_B`` is computed by a dense SVD.
RANK_SVD_MAX = 600


_SHIFT_RTOL = 1e-9  # shift-invert uses sigma = -_SHIFT_RTOL * ||A||


MAX_NULL_VECTORS = 64


class ShiftInvertFactor:
    """A sparse LU factorisation of ``A - sigma I`` (SuperLU), solving in ``A``'s own order.

    Built by :func:`smallest_eigenpairs` for its shift-invert iteration and
    kept on the result, so later solves with the same matrix (the Schur
    complement of :func:`schur_rank`) reuse it instead of factorising again.

    Parameters
    ----------
    A : scipy.sparse matrix, shape (N, N)
        Symmetric positive semidefinite.
    sigma : float
        The shift (negative, so ``A - sigma I`` is positive definite).
    ordering : ndarray, optional
        A symmetric pre-ordering applied before SuperLU's own minimum-degree ordering.

    Examples
    --------
    >>> A = sps.csr_matrix(np.array([[2.0, -1.0], [-1.0, 2.0]]))
    >>> F = ShiftInvertFactor(A, -0.5)
    >>> (np.round(F.solve(np.array([2.5, -1.0])), 12) + 0.0).tolist()
    [1.0, 0.0]
    """

    def __init__(self, A: sps.spmatrix, sigma: float, ordering: IntArray | None = None) -> None:
        N = A.shape[0]
        A = sps.csr_matrix(A)
        Ap = A if ordering is None else A[ordering][:, ordering].tocsr()
        shifted = (Ap - sigma * sps.identity(N, format="csr")).tocsc()
        self.permuted = Ap  # A in the pre-ordered basis (what the iteration works on)
        self.sigma = float(sigma)
        self.ordering = ordering
        self.shape = A.shape
        self._lu = spla.splu(shifted, permc_spec="MMD_AT_PLUS_A",
                             options={"SymmetricMode": True}, diag_pivot_thresh=0.0)

    def solve(self, b: FloatArray, *, permuted: bool = False) -> FloatArray:
        """Solve ``(A - sigma I) x = b``.

        Parameters
        ----------
        b : ndarray, shape (N,) or (N, k)
        permuted : bool
            ``b`` and the result are in the pre-ordered basis (as the
            shift-invert iteration works) rather than in ``A``'s own order.

        Returns
        -------
        ndarray
        """
        if self.ordering is None or permuted:
            return self._lu.solve(b)
        out = np.empty_like(np.asarray(b, dtype=float))
        out[self.ordering] = self._lu.solve(np.asarray(b, dtype=float)[self.ordering])
        return out

    @property
    def fill_ordering(self) -> IntArray:
        """The symmetric permutation ``q`` that was factorised: ``A[q][:, q]``.

        The pre-ordering followed by SuperLU's own column ordering; a good
        fill-reducing order for any factorisation of the same pattern.
        """
        perm = self._lu.perm_c
        inv = np.empty_like(perm)
        inv[perm] = np.arange(perm.size)
        return inv if self.ordering is None else self.ordering[inv]

    def __repr__(self) -> str:
        """One line: size and shift."""
        return f"ShiftInvertFactor(N={self.shape[0]}, sigma={self.sigma:.3g})"


@dataclass(frozen=True)
class EigenResult:
    """The smallest eigenpairs of a symmetric PSD matrix and how they were computed.

    Attributes
    ----------
    values : ndarray, shape (k,)
        Ascending eigenvalues.
    vectors : ndarray, shape (N, k)
        Orthonormal eigenvectors.
    method : str
        E.g. ``"dense eigh (LAPACK)"`` or ``"sparse shift-invert eigsh ..."``.
    residuals : ndarray, shape (k,)
        ``||A v - lambda v||`` per pair: some eigenvalue of ``A`` lies within it
        (an error estimate for the smallest one, not a bound on it).
    factor : ShiftInvertFactor or None
        The factorisation of ``A - sigma I`` used by the sparse method (None for dense).
    """

    values: FloatArray
    vectors: FloatArray
    method: str
    residuals: FloatArray
    factor: ShiftInvertFactor | None = field(default=None, repr=False, compare=False)

    @property
    def value(self) -> float:
        """The smallest eigenvalue."""
        return float(self.values[0])


def smallest_eigenpairs(
    A: FloatArray | sps.spmatrix,
    k: int = 1,
    *,
    dense_max: int = DENSE_MAX,
    ordering: IntArray | None = None,
) -> EigenResult:
    """Compute the ``k`` smallest eigenpairs of a symmetric PSD matrix.

    Dense LAPACK ``eigh`` when ``N <= dense_max`` (or when ``A`` is dense);
    otherwise ARPACK ``eigsh`` in shift-invert mode about
    ``sigma = -1e-9 ||A||`` (a negative shift keeps ``A - sigma I``
    nonsingular even when ``A`` is singular), with a sparse LU
    (SuperLU, minimum-degree ordering on ``A + A^T``).

    Parameters
    ----------
    A : ndarray or scipy.sparse matrix, shape (N, N)
        Symmetric positive semidefinite.
    k : int
        Number of pairs (clipped to ``N``).
    dense_max : int
        Size limit of the dense method for sparse input.
    ordering : ndarray, optional
        A symmetric permutation applied before the sparse factorisation
        (e.g. :func:`~bearingcert.rigidity.laplacian.follower_ordering`).

    Returns
    -------
    EigenResult

    Examples
    --------
    >>> r = smallest_eigenpairs(np.diag([3.0, 1.0, 2.0]))
    >>> float(r.value), r.method.split(" (")[0]
    (1.0, 'dense eigh')
    """
    N = A.shape[0]
    k = max(1, min(k, N))
    dense = not sps.issparse(A) or N <= dense_max
    factor = None
    if dense:
        M = A.toarray() if sps.issparse(A) else np.asarray(A, dtype=float)
        vals, vecs = sla.eigh(M, subset_by_index=[0, k - 1])
        method = f"dense eigh (LAPACK syevr), N = {N}"
    else:
        A = sps.csr_matrix(A)
        if k >= N - 1:
            return smallest_eigenpairs(A.toarray(), k)
        sigma = -_SHIFT_RTOL * laplacian_row_bound(A)
        factor = ShiftInvertFactor(A, sigma, ordering)
        Ap = factor.permuted
        OPinv = spla.LinearOperator(A.shape, matvec=lambda v: factor.solve(v, permuted=True), dtype=float)
        ncv = min(N - 1, max(2 * k + 2, 8))
        # a fixed, seeded start vector makes the result reproducible run to run
        v0 = np.random.default_rng(0).standard_normal(N)
        vals, vp = spla.eigsh(Ap, k=k, sigma=sigma, which="LM", OPinv=OPinv, tol=0, ncv=ncv,
                              v0=v0)
        if ordering is None:
            vecs = vp
        else:
            vecs = np.empty_like(vp)
            vecs[ordering] = vp
        order = np.argsort(vals)
        vals, vecs = vals[order], vecs[:, order]
        pre = "nested-dissection pre-ordering, " if ordering is not None else ""
        method = (f"sparse shift-invert eigsh (ARPACK, ncv = {ncv}, tol = machine precision, "
                  "seeded start vector, "
                  f"sigma = {sigma:.3g}, SuperLU with "
                  f"{pre}MMD ordering), N = {N}, nnz = {A.nnz}")
    res = np.linalg.norm(A @ vecs - vecs * vals[None, :], axis=0)
    return EigenResult(np.asarray(vals, dtype=float), np.asarray(vecs), method, res, factor)


def lambda_min(
    A: FloatArray | sps.spmatrix, *, dense_max: int = DENSE_MAX, ordering: IntArray | None = None
) -> tuple[float, str]:
    """Return ``lambda_min`` of a symmetric PSD matrix and the method used.

    Parameters
    ----------
    A : ndarray or scipy.sparse matrix
        Symmetric positive semidefinite, e.g. ``B_ff``.
    dense_max : int
        Dense ``eigh`` up to this size, sparse shift-invert beyond.
    ordering : ndarray, optional
        Symmetric pre-ordering for the sparse factorisation.

    Returns
    -------
    value : float
    method : str

    Examples
    --------
    >>> lambda_min(np.array([[2.0, -1.0], [-1.0, 2.0]]))[0]
    1.0
    """
    r = smallest_eigenpairs(A, 1, dense_max=dense_max, ordering=ordering)
    return r.value, r.method


def null_space(
    A: FloatArray | sps.spmatrix,
    tol: float,
    *,
    dense_max: int = DENSE_MAX,
    ordering: IntArray | None = None,
) -> tuple[FloatArray, str]:
    """Eigenvectors of ``A`` with eigenvalue ``<= tol`` (a numerical null space).

    Parameters
    ----------
    A : ndarray or scipy.sparse matrix
        Symmetric positive semidefinite.
    tol : float
        Eigenvalue threshold.
    dense_max : int
        Dense up to this size.
    ordering : ndarray, optional
        Symmetric pre-ordering for the sparse factorisation.

    Returns
    -------
    basis : ndarray, shape (N, d)
        Orthonormal basis (``d`` may be 0); at most 64 columns for sparse input.
    method : str

    Examples
    --------
    >>> V, _ = null_space(np.diag([0.0, 1.0]), 1e-9)
    >>> V.ravel().tolist()
    [1.0, 0.0]
    """
    N = A.shape[0]
    if not sps.issparse(A) or N <= dense_max:
        M = A.toarray() if sps.issparse(A) else np.asarray(A, dtype=float)
        vals, vecs = np.linalg.eigh(M)
        return vecs[:, vals <= tol], f"dense eigh, eigenvalues <= {tol:.3g}"
    k = 8
    while True:
        r = smallest_eigenpairs(A, k, dense_max=dense_max, ordering=ordering)
        d = int(np.sum(r.values <= tol))
        if d < k or k >= min(MAX_NULL_VECTORS, N - 2):
            note = "" if d < k else f" (truncated at {k})"
            return r.vectors[:, :d], f"{r.method}, eigenvalues <= {tol:.3g}{note}"
        k = min(2 * k, MAX_NULL_VECTORS, N - 2)


def leader_set_spectra(B: FloatArray, leader_sets: IntArray, p: int) -> FloatArray:
    """Spectra of ``B_ff`` for many leader sets: ``B`` without the leaders' blocks.

    For a leader set ``L`` the follower block ``B_ff(L)`` is the principal
    submatrix of the bearing Laplacian ``B`` that keeps the rows and columns of
    the robots outside ``L`` (its eigenvalues do not depend on the followers'
    order). The submatrices are stacked and handed to LAPACK's batched
    ``eigvalsh`` a few at a time (at most ``LEADER_BATCH_BYTES`` each batch).

    Parameters
    ----------
    B : ndarray, shape (p n, p n)
        A dense bearing Laplacian.
    leader_sets : ndarray of int, shape (s, K)
        Robot indices of each leader set (distinct within a row).
    p : int
        Dimension.

    Returns
    -------
    ndarray, shape (s, p (n - K))
        The ascending eigenvalues of each ``B_ff(L)`` (float ``eigvalsh``).

    Examples
    --------
    >>> B = np.diag(np.arange(6.0))  # three "robots" in p = 2
    >>> leader_set_spectra(B, np.array([[0], [2]]), 2).tolist()
    [[2.0, 3.0, 4.0, 5.0], [0.0, 1.0, 2.0, 3.0]]
    """
    B = np.asarray(B, dtype=float)
    n = B.shape[0] // p
    sets = np.asarray(leader_sets, dtype=np.int64).reshape(len(leader_sets), -1)
    s, K = sets.shape
    d = p * (n - K)
    if s == 0 or d == 0:
        return np.zeros((s, d))
    keep = np.ones((s, n), dtype=bool)
    keep[np.arange(s)[:, None], sets] = False
    robots = np.nonzero(keep)[1].reshape(s, n - K)
    rows = (robots[:, :, None] * p + np.arange(p)[None, None, :]).reshape(s, d)
    chunk = max(1, int(LEADER_BATCH_BYTES // (8 * d * d)))
    out = np.empty((s, d))
    for a in range(0, s, chunk):
        r = rows[a:a + chunk]
        out[a:a + chunk] = np.linalg.eigvalsh(B[r[:, :, None], r[:, None, :]])
    return out


def rigidity_rank(positions: FloatArray, edges: IntArray, *, svd_max: int = RANK_SVD_MAX) -> tuple[int, str]:
    """Numerical rank of the bearing rigidity matrix ``R_B``.

    Dense SVD of ``R_B`` for ``p n <= svd_max`` (numpy's ``matrix_rank``
    tolerance ``s_max max(rows, cols) eps``). Beyond, ``rank R_B = rank B`` (the
    bearing Laplacian, ``B = H~^T blkdiag(P_k) H~`` while ``R_B = diag(1/||y_k||)
    blkdiag(P_k) H~``): the ``p + 2`` smallest eigenvalues of ``B`` by shift-invert,
    counting those ``<= NULL_RTOL ||B||`` as zero; if all ``p + 2`` are zero the
    returned rank ``p n - p - 2`` is an upper bound.

    Parameters
    ----------
    positions : ndarray, shape (n, p)
        Positions.
    edges : ndarray, shape (m, 2)
        Edges.
    svd_max : int
        Size limit of the dense SVD.

    Returns
    -------
    rank : int
    method : str

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [0., 1.]])
    >>> rigidity_rank(x, np.array([[0, 1], [1, 2], [2, 0]]))[0]
    3
    """
    x = np.asarray(positions, dtype=float)
    n, p = x.shape
    if p * n <= svd_max:
        R = bearing_rigidity_matrix(x, edges)
        if R.shape[0] == 0:
            return 0, "no edges"
        s = np.linalg.svd(R.toarray(), compute_uv=False)
        tol = float(s.max()) * max(R.shape) * np.finfo(float).eps
        return int(np.sum(s > tol)), f"dense SVD of R_B, tolerance {tol:.2e}"
    # rank R_B = rank B (R_B = diag(1/||y_k||) blkdiag(P_k) H~ and B = H~^T blkdiag(P_k) H~):
    # the unweighted B is better scaled than R_B^T R_B when edge lengths vary
    L = bearing_laplacian(x, edges, sparse=True)
    tol = NULL_RTOL * laplacian_row_bound(L)
    k = p + 2
    nodes = nested_dissection_order(x, edges)
    r = smallest_eigenpairs(L, k, ordering=(nodes[:, None] * p + np.arange(p)).ravel())
    zeros = int(np.sum(r.values <= tol))
    note = " (upper bound: all computed eigenvalues are zero)" if zeros == k else ""
    return p * n - zeros, (f"{k} smallest eigenvalues of B (rank B = rank R_B; {r.method}), "
                           f"zero if <= {tol:.2e}{note}")


#: Iterative refinement of the Schur complement's solves: the relative residual
#: at which it stops, and the most refinement steps tried.
_SCHUR_RESIDUAL = 1e-12
_SCHUR_STEPS = 25


def schur_rank(
    laplacian: sps.spmatrix,
    n_leaders: int,
    dimension: int,
    factor: ShiftInvertFactor,
    *,
    leader_positions: FloatArray | None = None,
    null_rtol: float = NULL_RTOL,
) -> tuple[int, str] | None:
    """Rank of the bearing Laplacian ``B`` from a factorisation of its follower block.

    With ``B_ff`` nonsingular, ``B`` is congruent to ``diag(S, B_ff)``, ``S = B_ll -
    B_lf B_ff^-1 B_fl`` (block elimination; Haynsworth's inertia additivity), so
    ``nullity B = nullity S``: a ``p n_l x p n_l`` eigenvalue problem instead of
    a second sparse factorisation of the whole ``B``. The solves with ``B_ff``
    reuse ``factor`` (of ``B_ff - sigma I``) with iterative refinement to a
    relative residual of ``1e-12``; eigenvalues at or below ``null_rtol ||B||``
    count as zero (a numerical test, like the others).

    With ``leader_positions`` (the leaders' rows of the targets ``B`` was built
    from), the ``p + 1`` trivial motions (translations and scaling, ``B x = 0``
    by construction) are in the null space of ``S`` exactly, so only ``S``
    restricted to their orthogonal complement in leader space is formed:
    ``p n_l - p - 1`` solves instead of ``p n_l``.

    Parameters
    ----------
    laplacian : scipy.sparse matrix, shape (p n, p n)
        The bearing Laplacian ``B``, leaders first.
    n_leaders : int
        Number of leaders.
    dimension : int
        p.
    factor : ShiftInvertFactor
        Factorisation of ``B_ff - sigma I`` (from :func:`smallest_eigenpairs`).
    leader_positions : ndarray, shape (n_l, p), optional
        The leaders' target positions (deflates the trivial motions).
    null_rtol : float
        Relative zero tolerance.

    Returns
    -------
    (rank, method) or None
        None when the refinement does not converge (``B_ff`` too close to
        singular for the shifted factorisation): use :func:`rigidity_rank`.

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.], [0.5, 0.4]])
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3], [4, 0], [4, 2]])
    >>> B = bearing_laplacian(x, e, sparse=True)
    >>> F = smallest_eigenpairs(B[4:, 4:], 1, dense_max=0).factor
    >>> schur_rank(B, 2, 2, F)[0], schur_rank(B, 2, 2, F, leader_positions=x[:2])[0]
    (7, 7)
    >>> rigidity_rank(x, e)[0]
    7
    """
    B = sps.csr_matrix(laplacian)
    k = dimension * n_leaders
    Bff = B[k:, k:]
    Bfl = B[k:, :k].toarray()
    Bll = B[:k, :k].toarray()
    Q, trivial = np.eye(k), 0
    if leader_positions is not None:
        xl = np.asarray(leader_positions, dtype=float).reshape(n_leaders, dimension)
        T = np.column_stack([np.kron(np.ones(n_leaders), np.eye(dimension)[a])
                             for a in range(dimension)] + [xl.ravel()])
        U, sv, _ = np.linalg.svd(T)
        if sv.size == dimension + 1 and sv[-1] > 1e-8 * sv[0]:
            Q, trivial = U[:, dimension + 1:], dimension + 1
    C = Bfl @ Q
    scale = max(float(np.linalg.norm(C)), np.finfo(float).tiny)
    X = factor.solve(C) if C.shape[1] else C
    residual = float(np.linalg.norm(C - Bff @ X)) / scale
    steps = 0
    while residual > _SCHUR_RESIDUAL and steps < _SCHUR_STEPS:
        X = X + factor.solve(C - Bff @ X)
        new = float(np.linalg.norm(C - Bff @ X)) / scale
        steps += 1
        if new > 0.5 * residual and new > _SCHUR_RESIDUAL:
            residual = new
            break
        residual = new
    if not residual <= _SCHUR_RESIDUAL:
        return None
    S = Q.T @ Bll @ Q - C.T @ X
    vals = np.linalg.eigvalsh(0.5 * (S + S.T))
    tol = null_rtol * laplacian_row_bound(B)
    zeros = trivial + int(np.sum(vals <= tol))
    deflated = (f"; the {trivial} trivial motions deflated exactly, S formed on their "
                f"{k - trivial}-dimensional complement" if trivial else "")
    return B.shape[0] - zeros, (
        f"nullity of the {k} x {k} Schur complement S = B_ll - B_lf B_ff^-1 B_fl (rank B = "
        f"rank R_B{deflated}; B_ff solves by the shift-invert factorisation with {steps} "
        f"refinement steps, residual {residual:.1e}), eigenvalues zero if <= {tol:.2e}")

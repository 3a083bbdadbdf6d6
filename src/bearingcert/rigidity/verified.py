"""Rigorous lower bounds on ``lambda_min(B_ff)``.

A float estimate ``lam`` of ``lambda_min(B_ff)`` is turned into a proven
bound by choosing ``delta`` just below ``lam`` and proving
``B_ff - delta I`` positive definite, in one of three ways:

``exact`` (small formations)
    The targets are enclosed in rational intervals, ``B^_ff`` is formed
    exactly from the rational midpoints, its distance to the true ``B_ff`` is
    bounded rigorously and added to ``delta``, and positive definiteness of
    the shifted matrix is decided by an LDL^T in exact integer arithmetic
    (Bareiss): :mod:`bearingcert.rigidity.exact`.

``verified`` (up to a few thousand unknowns; beyond, ``verified-sparse``)
    Rump's verified positive-definiteness test (S. M. Rump, "Verification of
    positive definiteness", BIT 46, 2006): a floating-point Cholesky
    factorisation of ``fl(A - c I)`` with Rump's shift ``c``, dense (LAPACK) or
    sparse; the rounding errors in forming the float ``B_ff`` from the targets
    are bounded a priori and added to ``delta``: :mod:`bearingcert.rigidity.rump`.

``multiprecision`` (up to a few hundred unknowns, when the verified test fails)
    Where Rump's shift (``~ N u tr(B_ff)``) is of the size of ``lambda_min``,
    a Cholesky factorisation of ``B_ff - delta I`` in arb ball arithmetic, on
    ``B_ff`` assembled in balls from enclosures of the exact targets, with the
    precision doubled from 64 bits until every pivot ball is positive (or a
    limit is reached): :mod:`bearingcert.rigidity.multiprecision`.

When the exact rank (:mod:`bearingcert.rigidity.singular`) has proven ``B_ff``
nonsingular but the float estimate is at or below the rounding level,
:func:`exact_bound_search` finds a positive shift ``scale 2^-k`` by the exact
LDL^T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.sparse as sps

from bearingcert.rigidity.exact import (
    enclosure_error,
    exact_follower_block,
    is_positive_definite_exact,
    target_enclosure,
)
from bearingcert.rigidity.laplacian import bearing_laplacian, follower_block
from bearingcert.rigidity.rump import (
    UNIT_ROUNDOFF,
    _rump_total_shift,
    float_follower_block_error,
    gamma,
    is_positive_definite_verified,
    is_positive_definite_verified_sparse,
    sparse_structure,
)
from bearingcert.symbolic.intervals.arithmetic import _IV_PREC
from bearingcert.types import FloatArray, IntArray

__all__ = [
    "EXACT_MAX",
    "VERIFIED_MAX",
    "DELTA_FACTORS",
    "UNIT_ROUNDOFF",
    "LowerBound",
    "gamma",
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
    "SEARCH_EXPONENTS",
    "exact_bound_search",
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
#: Fractions of the float value tried for ``delta``, closest first.
DELTA_FACTORS = (1 - 2**-10, 1 - 2**-8, 0.99, 0.9, 0.5)
#: Shifts ``||B_ff|| 2^-k`` tried (then bisected in ``k``) for a positive lower
#: bound once the exact rank has proven ``B_ff`` nonsingular.
SEARCH_EXPONENTS = (8, 16, 32, 64, 128, 256, 512, 1000)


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


# ------------------------------------------ B_ff proven nonsingular, float useless


def exact_bound_search(
    targets: FloatArray,
    edges: IntArray,
    n_leaders: int,
    scale: float,
    lambda_float: float,
    *,
    targets_exact: Any = None,
    exponents: tuple[int, ...] = SEARCH_EXPONENTS,
) -> LowerBound:
    """A positive lower bound ``scale 2^-k`` by exact LDL^T, for a ``B_ff`` known nonsingular.

    Used when the float estimate is useless (at or below the rounding level)
    but the exact rank has proven nonsingularity: ``k`` is doubled through
    ``exponents`` until the exact test succeeds, then bisected.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Float targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges.
    n_leaders : int
        Number of leaders.
    scale : float
        A positive scale, e.g. the row-sum bound of ``||B_ff||``.
    lambda_float : float
        The float estimate (reported only).
    targets_exact : sympy.Matrix, optional
        Exact targets.
    exponents : tuple of int
        Increasing ``k`` tried.

    Returns
    -------
    LowerBound

    Examples
    --------
    >>> x = np.array([[0., 0.], [2., 0.], [1., 1e-9]])
    >>> lb = exact_bound_search(x, np.array([[0, 2], [1, 2]]), 2, 2.0, 0.0)
    >>> lb.proven and 1e-18 < lb.value < 2e-18
    True
    """
    def attempt(k: int) -> LowerBound:
        return lower_bound_lambda_min(targets, edges, n_leaders, scale, targets_exact=targets_exact,
                                      method="exact", factors=(2.0**-k,))

    last_fail, best, k_best = 0, None, None
    for k in exponents:
        lb = attempt(k)
        if lb.proven:
            best, k_best = lb, k
            break
        last_fail = k
    if best is None:
        return LowerBound(None, False, "exact",
                          f"exact LDL^T could not prove B_ff - {scale:.3g} 2^-k I PD for k up to "
                          f"{exponents[-1]}", lambda_float, None, {})
    lo, hi = last_fail, k_best  # lo fails (or 0), hi succeeds
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lb = attempt(mid)
        if lb.proven:
            best, hi = lb, mid
        else:
            lo = mid
    gap = None
    if lambda_float > 0 and math.isfinite(lambda_float):
        gap = (lambda_float - best.value) / lambda_float
    return LowerBound(
        best.value, True, "exact",
        f"{best.description} (shift {scale:.3g} 2^-{hi}, found by an exact search after the exact "
        "rank proved B_ff nonsingular; the float estimate is below its rounding level)",
        lambda_float, gap, {**best.settings, "search_exponent": hi})

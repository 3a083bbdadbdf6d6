"""Proofs about the null space of ``B_ff``: singular (not unique) or, exactly, not.

A floating-point eigenvalue near zero proves nothing either way: a matrix
with ``lambda_min = 2e-12`` is nonsingular, and a singular matrix cannot be
shown singular by a perturbation argument (every neighbourhood of it holds
nonsingular matrices). "Not unique" is therefore reported only with a null
vector ``v != 0`` for which ``B_ff v = 0`` holds **exactly**:

``exact-rank`` (``p n_f <= EXACT_NULL_MAX``)
    ``B_ff`` is formed exactly from the exact targets — over the rationals
    when they are rational (``z z^T = y y^T / y^T y``), otherwise over the
    algebraic number field they generate (sympy ``DomainMatrix``, e.g.
    ``QQ<sqrt(3)>``). Its null space is computed by exact elimination in
    that field and ``B_ff v = 0`` is re-checked exactly for every basis
    vector. This decides both ways: a trivial null space proves ``B_ff``
    nonsingular (then a positive lower bound is found by the exact LDL^T of
    :mod:`bearingcert.rigidity.verified`). Targets that are not algebraic
    (e.g. ``exp(1)``) give no exact field: undecided.

``exact-vector`` (larger formations, rational targets)
    Candidate vectors are verified by an exact sparse product ``B_ff v``
    over the rationals (``O(m)`` fraction operations per vector):
    *structural* ones — a follower without edges (``e_i (x) e_a``), or whose
    edges all have collinear target bearings (``e_i (x) y``: every incident
    ``P_k y = 0``) — and the float null basis brought to reduced form
    (identity on pivot rows, so the candidates are independent) and rounded
    to nearby rationals. Only verified vectors count; their number is a
    lower bound on the nullity. Nothing verified, or irrational targets:
    undecided (the caller reports "inconclusive").

Every sympy step here (forming the exact field, the exact elimination, reading the
exact targets as fractions) runs under the computer-algebra budget
(:func:`bearingcert.symbolic.cas.cas_call`): a timeout or an exception of sympy's
(e.g. ``NotInvertible`` from an algebraic field that does not see that
``cos(pi/7) - cos(2 pi/7) + cos(3 pi/7) - 1/2`` is 0) leaves the question
undecided ("not proven: <reason>"), never raises.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.linalg as sla
import sympy as sp
from sympy.polys.matrices import DomainMatrix

from bearingcert.errors import CasFailure
from bearingcert.rigidity.exact import exact_follower_block
from bearingcert.rigidity.null_vectors import (
    NULL_DENOMINATOR_MAX,
    _edge_data,
    _to_dense,
    rational_null_candidates,
    structural_null_vectors,
    verify_null_vector,
)
from bearingcert.rigidity.verified import SEARCH_EXPONENTS, exact_bound_search
from bearingcert.symbolic.cas import cas_call
from bearingcert.types import FloatArray, IntArray

__all__ = [
    "EXACT_NULL_MAX",
    "NULL_DENOMINATOR_MAX",
    "SEARCH_EXPONENTS",
    "SingularityProof",
    "rational_targets",
    "exact_follower_matrix",
    "exact_null_space",
    "verify_null_vector",
    "structural_null_vectors",
    "rational_null_candidates",
    "prove_singular",
    "exact_bound_search",
]

#: Largest ``p n_f`` for which the null space of ``B_ff`` is computed exactly
#: (the same size as the exact LDL^T bound: dense exact elimination).
EXACT_NULL_MAX = 60


@dataclass(frozen=True)
class SingularityProof:
    """The outcome of an attempt to decide the null space of ``B_ff`` exactly.

    Attributes
    ----------
    singular : bool or None
        True: proven singular (``vectors`` are exact null vectors); False:
        proven nonsingular (exact rank); None: undecided.
    method : str
        ``"exact-rank"``, ``"exact-vector"`` or ``"none"``.
    description : str
        One line: what was computed, in which exact arithmetic.
    dimension : int or None
        The nullity (``"exact-rank"``) or the number of independent verified
        null vectors, a lower bound on it (``"exact-vector"``).
    dimension_exact : bool
        True when ``dimension`` is the nullity itself.
    vectors : ndarray, shape (p n_f, d)
        An orthonormal float basis of the span of the verified vectors.
    settings : dict
        Field, sizes, timings of the parts.
    """

    singular: bool | None
    method: str
    description: str
    dimension: int | None = None
    dimension_exact: bool = False
    vectors: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def proven(self) -> bool:
        """True when the proof decided (singular or nonsingular)."""
        return self.singular is not None

    def to_dict(self) -> dict[str, Any]:
        """Return the proof as JSON-ready data (without the vectors).

        Returns
        -------
        dict
        """
        return {"singular": self.singular, "method": self.method,
                "description": self.description, "dimension": self.dimension,
                "dimension_exact": self.dimension_exact, "settings": dict(self.settings)}


# ------------------------------------------------------------------ exact data


def _fraction(value: Any) -> Fraction | None:
    if isinstance(value, Fraction):
        return value
    if isinstance(value, (int, np.integer)):
        return Fraction(int(value))
    if isinstance(value, (float, np.floating)):
        return Fraction(float(value))
    v = sp.sympify(value)
    if v.is_Rational:
        return Fraction(int(v.p), int(v.q))
    if v.is_Float:
        num, den = sp.Rational(v).as_numer_denom()
        return Fraction(int(num), int(den))
    return None


def rational_targets(targets: FloatArray, targets_exact: Any = None) -> list[list[Fraction]] | None:
    """The exact targets as fractions, or None when one of them is irrational.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Float targets (the exact data when ``targets_exact`` is None).
    targets_exact : sympy.Matrix, optional
        Exact targets.

    Returns
    -------
    list of list of Fraction or None
        None also when reading a coordinate failed or ran out of the computer-algebra
        budget (the coordinate is then treated as not known to be rational).

    Examples
    --------
    >>> rational_targets(np.zeros((1, 2)), sp.Matrix([[sp.Rational(1, 3), 0]]))
    [[Fraction(1, 3), Fraction(0, 1)]]
    >>> rational_targets(np.zeros((1, 2)), sp.Matrix([[sp.sqrt(2), 0]])) is None
    True
    """
    if targets_exact is None:
        x = np.asarray(targets, dtype=float)
        return [[Fraction(float(v)) for v in row] for row in x]
    try:
        return cas_call(_rational_rows, targets_exact, what="reading the exact targets (sympy)")
    except CasFailure:
        return None


def _rational_rows(targets_exact: Any) -> list[list[Fraction]] | None:
    n, p = targets_exact.shape
    out = []
    for i in range(n):
        row = []
        for a in range(p):
            q = _fraction(targets_exact[i, a])
            if q is None:
                return None
            row.append(q)
        out.append(row)
    return out


def exact_follower_matrix(
    targets: FloatArray, edges: IntArray, n_leaders: int, targets_exact: Any = None
) -> tuple[DomainMatrix | None, str]:
    """Form ``B_ff`` exactly, over ``QQ`` or the algebraic field of the targets.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Float targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.
    targets_exact : sympy.Matrix, optional
        Exact targets; the floats are the exact data when omitted.

    Returns
    -------
    matrix : sympy DomainMatrix or None
        ``B_ff`` in exact arithmetic; None when the targets generate no exact
        field (a transcendental coordinate).
    field : str
        The field (``"QQ"``, ``"QQ<sqrt(3)>"``), or why there is none.

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.]])
    >>> M, k = exact_follower_matrix(x, np.array([[0, 2], [1, 2]]), 2)
    >>> k, M.to_Matrix()
    ('QQ', Matrix([
    [ 3/2, -1/2],
    [-1/2,  1/2]]))
    """
    from sympy import QQ

    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    N = p * (n - n_leaders)
    rat = rational_targets(x, targets_exact)
    if rat is not None:
        B = exact_follower_block(rat, edges, n_leaders)
        rows = [[QQ(v.numerator, v.denominator) for v in row] for row in B]
        return DomainMatrix(rows, (N, N), QQ), "QQ"
    T = targets_exact
    S = sp.zeros(N, N)
    for t, h in edges:
        t, h = int(t), int(h)
        y = [T[h, a] - T[t, a] for a in range(p)]
        s = sp.expand(sum(c * c for c in y))
        P = [[(1 if a == b else 0) - y[a] * y[b] / s for b in range(p)] for a in range(p)]
        for i, j, sgn in ((t, t, 1), (h, h, 1), (t, h, -1), (h, t, -1)):
            fi, fj = i - n_leaders, j - n_leaders
            if fi < 0 or fj < 0:
                continue
            for a in range(p):
                for b in range(p):
                    S[fi * p + a, fj * p + b] += sgn * P[a][b]
    try:
        M = cas_call(functools.partial(DomainMatrix.from_Matrix, extension=True), S,
                     what="sympy DomainMatrix.from_Matrix (the exact field of the targets)")
    except CasFailure as err:
        return None, f"no exact field for the targets: {err.reason}"
    K = M.domain
    if not (K.is_QQ or K.is_ZZ or K.is_AlgebraicField):
        return None, f"the targets are not algebraic numbers (sympy domain {K})"
    if K.is_ZZ:
        M = M.convert_to(QQ)
        K = QQ
    return M, str(K)


def _orthonormal(V: FloatArray) -> FloatArray:
    if V.size == 0:
        return V.reshape(V.shape[0], 0)
    return sla.orth(V)


def _element_float(K, el) -> float:
    return float(sp.N(K.to_sympy(el), 30))


def exact_null_space(
    targets: FloatArray, edges: IntArray, n_leaders: int, targets_exact: Any = None
) -> SingularityProof:
    """Decide exactly whether ``B_ff`` is singular, with its exact null space.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Float targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.
    targets_exact : sympy.Matrix, optional
        Exact targets; the floats are the exact data when omitted.

    Returns
    -------
    SingularityProof
        ``singular`` True with an exact basis (re-verified ``B_ff v = 0``),
        False when the exact null space is trivial, None when there is no
        exact field or a sympy step failed or ran out of its budget
        (:func:`bearingcert.symbolic.cas.cas_call`; the description then says
        "not proven: <reason>").

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    >>> cycle = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    >>> r = exact_null_space(x, cycle, 2)
    >>> r.singular, r.dimension, r.method
    (True, 1, 'exact-rank')
    >>> exact_null_space(x, np.vstack([cycle, [[0, 2]]]), 2).singular
    False
    """
    try:
        return cas_call(_exact_null_space, targets, edges, n_leaders, targets_exact,
                        what="the exact null space (sympy DomainMatrix)")
    except CasFailure as err:
        return SingularityProof(None, "none", f"exact null space not proven: {err.reason}",
                                settings={"field": None, "failure": err.reason})


def _exact_null_space(
    targets: FloatArray, edges: IntArray, n_leaders: int, targets_exact: Any
) -> SingularityProof:
    import time

    t0 = time.perf_counter()
    M, K = exact_follower_matrix(targets, edges, n_leaders, targets_exact)
    N = M.shape[0] if M is not None else 0
    if M is None:
        return SingularityProof(None, "none", f"exact null space not proven: {K}",
                                settings={"field": None})
    t1 = time.perf_counter()
    if N == 0:
        return SingularityProof(False, "exact-rank", "B_ff is empty", 0, True,
                                np.zeros((0, 0)), {"field": K, "N": 0})
    ns = M.nullspace()
    d = ns.shape[0]
    t2 = time.perf_counter()
    settings = {"field": K, "N": N, "rank": N - d, "seconds_assembly": t1 - t0,
                "seconds_nullspace": t2 - t1}
    if d == 0:
        settings["seconds_total"] = time.perf_counter() - t0
        return SingularityProof(
            False, "exact-rank",
            f"exact: B_ff has full rank {N} over {K} (exact elimination on the exact targets, "
            "sympy DomainMatrix): nonsingular",
            0, True, np.zeros((N, 0)), settings)
    residual = M * ns.transpose()
    verified = bool(residual.is_zero_matrix)
    t3 = time.perf_counter()
    settings.update(seconds_verify=t3 - t2, seconds_total=t3 - t0)
    if not verified:  # pragma: no cover - exact elimination cannot produce a non-null vector
        return SingularityProof(None, "none", f"exact null space over {K} failed its check",
                                settings=settings)
    rows = ns.to_list()
    Kd = ns.domain
    V = np.array([[_element_float(Kd, el) for el in row] for row in rows]).T
    return SingularityProof(
        True, "exact-rank",
        f"exact: B_ff has rank {N - d} < {N} over {K} (exact elimination on the exact targets, "
        f"sympy DomainMatrix); B_ff v = 0 verified exactly for all {d} basis vectors of the "
        "null space",
        d, True, _orthonormal(V), settings)


# ----------------------------------------------------- the proof, at any size


def prove_singular(
    targets: FloatArray,
    edges: IntArray,
    n_leaders: int,
    *,
    targets_exact: Any = None,
    float_basis: FloatArray | None = None,
    exact_max: int = EXACT_NULL_MAX,
    ids: tuple | None = None,
) -> SingularityProof:
    """Prove ``B_ff`` singular with exactly verified null vectors (or decide it is not).

    ``p n_f <= exact_max``: the exact null space (:func:`exact_null_space`),
    deciding both ways. Beyond: structural candidates and the rounded float
    null basis, each verified exactly (rational targets only).

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Float targets, leaders first.
    edges : ndarray, shape (m, 2)
        Edges as (tail, head).
    n_leaders : int
        Number of leaders.
    targets_exact : sympy.Matrix, optional
        Exact targets; the floats are the exact data when omitted.
    float_basis : ndarray, shape (p n_f, d), optional
        A numerical null basis (its rounded vectors are candidates).
    exact_max : int
        Size limit of the exact null space.
    ids : tuple, optional
        Robot ids (leaders first) used in the description.

    Returns
    -------
    SingularityProof

    Examples
    --------
    >>> x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.], [3., 3.]])
    >>> e = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3], [0, 4]])
    >>> r = prove_singular(x, e, 2, exact_max=0)
    >>> r.singular, r.method, r.dimension
    (True, 'exact-vector', 1)
    """
    import time

    x = np.asarray(targets, dtype=float)
    n, p = x.shape
    N = p * (n - n_leaders)
    if N <= exact_max:
        return exact_null_space(x, edges, n_leaders, targets_exact)
    t0 = time.perf_counter()
    rat = rational_targets(x, targets_exact)
    if rat is None:
        return SingularityProof(
            None, "none",
            f"no exact null vector: p n_f = {N} exceeds the exact limit {exact_max} and the "
            "targets are irrational (exact verification beyond the limit needs rational targets)",
            settings={"N": N, "exact_max": exact_max})
    cache = _edge_data(rat, edges)
    found: list[tuple[dict[int, list[Fraction]], str]] = []
    tried = 0
    for i, vec, why in structural_null_vectors(rat, edges, n_leaders):
        tried += 1
        if verify_null_vector(rat, edges, n_leaders, vec, edge_data=cache):
            found.append((vec, f"follower {i if ids is None else ids[i]!r}: {why}"))
    n_struct = len(found)
    if float_basis is not None and float_basis.size:
        for vec in rational_null_candidates(float_basis, p):
            tried += 1
            if verify_null_vector(rat, edges, n_leaders, vec, edge_data=cache):
                found.append((vec, "rounded float null vector"))
    seconds = time.perf_counter() - t0
    settings = {"N": N, "exact_max": exact_max, "candidates": tried, "verified": len(found),
                "structural": n_struct, "seconds_total": seconds,
                "max_denominator": NULL_DENOMINATOR_MAX}
    if not found:
        return SingularityProof(
            None, "none",
            f"no exact null vector: p n_f = {N} exceeds the exact limit {exact_max}, and none of "
            f"{tried} candidate vectors (structural, rounded float null basis) satisfies "
            "B_ff v = 0 exactly", settings=settings)
    V = np.column_stack([_to_dense(v, N, p) for v, _ in found])
    Q = _orthonormal(V)
    d = Q.shape[1]
    kinds = []
    if n_struct:
        kinds.append(f"{n_struct} structural ({'; '.join(w for _, w in found[:n_struct][:3])}"
                     f"{'; ...' if n_struct > 3 else ''})")
    if len(found) > n_struct:
        kinds.append(f"{len(found) - n_struct} rounded from the float null basis")
    return SingularityProof(
        True, "exact-vector",
        f"exact: B_ff v = 0 verified in rational arithmetic (sparse exact product on the exact "
        f"targets) for {len(found)} candidate null vector(s), {' and '.join(kinds)}; they span "
        f"dimension {d}, so the nullity is at least {d}",
        d, False, Q, settings)

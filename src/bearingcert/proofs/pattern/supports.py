"""Exact supports ``n_Z`` of the sliding patterns (part of :mod:`bearingcert.proofs.pattern`).

``n_Z`` (the followers that move in ``N(Z)``) is a rank question: it is answered exactly,
over QQ by python-flint's ``fmpq_mat.rref`` for rational targets, in the targets' algebraic
field by sympy's ``DomainMatrix.rref`` under the computer-algebra budget otherwise. Every
pattern whose support is not computed keeps the bound ``n_Z <= n_f``.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from bearingcert.errors import CasFailure
from bearingcert.rigidity.singular import rational_targets
from bearingcert.model.formation import Formation
from bearingcert.symbolic.cas import cas_call

if TYPE_CHECKING:
    from bearingcert.proofs.pattern.search import PatternData

__all__ = ["constraint_rows", "field_constraint_rows", "field_supports", "moving_followers"]


def field_supports(data: PatternData, patterns: list[int]) -> list[int]:
    """Exact ``n_Z`` of ``patterns`` in the targets' algebraic field, under the budget.

    Parameters
    ----------
    data : PatternData
        The patterns (with their field rows).
    patterns : list of int
        The patterns to compute.

    Returns
    -------
    list of int

    Raises
    ------
    CasFailure
        When the budget runs out or sympy fails (the caller keeps ``n_Z <= n_f``).
    """
    return cas_call(_field_supports, data, patterns,
                    what="exact supports of the sliding patterns (sympy DomainMatrix.rref)")


def _field_supports(data: PatternData, patterns: list[int]) -> list[int]:
    """Exact ``n_Z`` in the targets' algebraic field, one per pattern (run under ``cas_call``,
    possibly in a forked child: the answer is returned, nothing is changed in place)."""
    from sympy.polys.matrices import DomainMatrix

    N, p = data.n_f * data.dimension, data.dimension
    rows_of, K = data._field_rows
    out = []
    for q in patterns:
        rows = [row for k in np.flatnonzero(data.masks[q]) for row in rows_of[k]]
        if not rows:
            out.append(data.n_f)
            continue
        R, pivots = DomainMatrix(rows, (len(rows), N), K).rref()
        out.append(moving_followers(R.to_dense().rep.to_ddm(), pivots, data.n_f, p, K.zero))
    return out


def moving_followers(rref: Any, pivots: Any, n_f: int, p: int, zero: Any) -> int:
    """The followers that move in the kernel of a matrix, from its exact row-reduced form.

    A coordinate is fixed (zero in every kernel vector) exactly when it is a pivot whose row is
    zero in every free column; a follower moves when one of its ``p`` coordinates is not fixed.

    Parameters
    ----------
    rref : sequence of sequences
        The nonzero rows of the reduced row echelon form (exact elements).
    pivots : sequence of int
        The pivot column of each row.
    n_f, p : int
        Followers and dimension (``n_f p`` columns).
    zero : object
        The field's zero.

    Returns
    -------
    int

    Examples
    --------
    >>> moving_followers([[1, 0, 0, 0], [0, 1, 0, 0]], [0, 1], 2, 2, 0)
    1
    """
    N = n_f * p
    pivot_set = set(pivots)
    free = [c for c in range(N) if c not in pivot_set]
    moves = [False] * N
    for c in free:
        moves[c] = True
    for i, j in enumerate(pivots):
        if any(rref[i][c] != zero for c in free):
            moves[j] = True
    return sum(1 for f in range(n_f) if any(moves[f * p:(f + 1) * p]))


def constraint_rows(formation: Formation, index: np.ndarray) -> list[list[list[Any]]] | None:
    """Each follower edge's exact constraint rows ``P_k (E_j - E_i)`` over QQ (python-flint
    ``fmpq``), or None when the targets are not rational.

    Parameters
    ----------
    formation : Formation
        The formation (its exact targets).
    index : ndarray of int
        The follower edges.

    Returns
    -------
    list or None
        Per edge, its nonzero rows.
    """
    import flint

    rat = rational_targets(formation.targets, formation.targets_exact)
    if rat is None:
        return None
    nl, p, nf = formation.n_leaders, formation.dimension, formation.n_followers
    N = p * nf
    rows_of: list[list[list[Any]]] = []
    for k in index.tolist():
        t, h = (int(v) for v in formation.edges[k])
        y = [rat[h][a] - rat[t][a] for a in range(p)]
        rows = _projector_rows(t, h, y, sum(v * v for v in y), nl, N, Fraction(0))
        rows_of.append([[flint.fmpq(v.numerator, v.denominator) for v in row]
                        for row in rows if any(row)])
    return rows_of


def _projector_rows(t: int, h: int, y: list[Any], s: Any, nl: int, N: int,
                    zero: Any) -> list[list[Any]]:
    """The ``p`` rows ``P_k (E_h - E_t)`` of the edge ``(t, h)`` in the caller's exact arithmetic.

    ``y`` is ``target_h - target_t`` (``p`` entries), ``s`` its squared norm, ``zero`` the
    arithmetic's 0; ``P_k = I - y y^T / s`` acts on the ``N = p n_f`` follower coordinates
    (leaders, below index ``nl``, have no columns).
    """
    p = len(y)
    P = [[(1 if a == b else 0) - y[a] * y[b] / s for b in range(p)] for a in range(p)]
    rows = []
    for a in range(p):
        row = [zero] * N
        for b in range(p):
            if h >= nl:
                row[(h - nl) * p + b] += P[a][b]
            if t >= nl:
                row[(t - nl) * p + b] -= P[a][b]
        rows.append(row)
    return rows


def _field_matrix(formation: Formation, index: np.ndarray) -> Any:
    """The stacked constraint rows ``P_k (E_j - E_i)`` as a sympy ``DomainMatrix`` over the
    targets' field (run under ``cas_call``)."""
    import sympy as sp
    from sympy.polys.matrices import DomainMatrix

    T = formation.targets_exact
    nl, p, nf = formation.n_leaders, formation.dimension, formation.n_followers
    N = p * nf
    stacked = []
    for k in index.tolist():
        t, h = (int(v) for v in formation.edges[k])
        y = [T[h, a] - T[t, a] for a in range(p)]
        stacked.extend(_projector_rows(t, h, y, sp.expand(sum(c * c for c in y)), nl, N,
                                       sp.Integer(0)))
    return DomainMatrix.from_Matrix(sp.Matrix(stacked), extension=True)


def field_constraint_rows(formation: Formation, index: np.ndarray) -> tuple[list, Any] | None:
    """The constraint rows over the targets' algebraic field (sympy ``DomainMatrix`` elements,
    one field for all edges), or None when there is none within the budget.

    Parameters
    ----------
    formation : Formation
        The formation (its exact targets).
    index : ndarray of int
        The follower edges.

    Returns
    -------
    tuple or None
        ``(rows per edge, field)``.
    """
    if formation.targets_exact is None:
        return None
    try:
        M = cas_call(_field_matrix, formation, index,
                     what="sympy DomainMatrix.from_Matrix (the targets' field, pattern supports)")
    except CasFailure:
        return None
    K = M.domain
    if not (K.is_QQ or K.is_ZZ or K.is_AlgebraicField):
        return None
    dense = M.to_dense().rep.to_ddm()
    p = formation.dimension
    out = []
    for i in range(0, len(dense), p):
        # the zero rows of a leader-follower edge's projection carry nothing: drop them
        out.append([list(dense[i + a]) for a in range(p)
                    if any(v != K.zero for v in dense[i + a])])
    return out, K

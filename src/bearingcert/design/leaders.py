"""Leader selection: choose ``K`` leaders that maximise ``lambda_min(B_ff)``.

The sensing graph and the targets stay; only the roles change. For a leader
set ``L`` the follower block ``B_ff(L)`` is the principal submatrix of the
bearing Laplacian ``B`` without the leaders' ``p x p`` blocks
(:func:`bearingcert.rigidity.eigen.leader_set_spectra`), so every candidate
set costs one dense ``eigvalsh`` of order ``p (n - K)``.

* **exact**: when there are at most ``LEADER_ENUMERATION_MAX`` sets
  (:mod:`bearingcert.tolerances`), every ``K``-subset is evaluated and the
  best is optimal (up to the float ``eigvalsh`` of each set);
* **greedy**: beyond, leaders are added one at a time (the fewest null
  directions of ``B_ff`` first, then the largest next eigenvalue, so the
  first leader, whose ``B_ff`` is always singular, is still chosen well),
  then improved by single swaps; the result reports an upper bound that holds
  for *every* leader set, and the gap to it.

The upper bounds (docs/theory.md, section "Leader selection"): Cauchy
interlacing gives ``lambda_min(B_ff(L)) <= lambda_{pK+1}(B)`` for every
``L`` with ``|L| = K``; and since every diagonal block ``B_ii = sum_{k ~ i}
P_k`` of ``B`` is a principal submatrix of ``B_ff(L)`` for each follower
``i``, ``lambda_min(B_ff(L)) <= min_{i not in L} lambda_min(B_ii)``, at most
the ``(K+1)``-th smallest ``lambda_min(B_ii)``. The smaller of the two is
reported. Both are theorems; their values are float eigenvalues raised by
``LEADER_BOUND_RTOL ||B||`` (LAPACK's backward error), not verified. The
chosen set's own ``lambda_min`` is bounded *below* rigorously by the
rigidity analysis (:func:`bearingcert.rigidity.analyze_targets`), so its
uniqueness (Lemma 1) is proven, not read from a float.

The objective is ``lambda_min(B_ff)``, not the certified radius. The
compensation-free ball (:mod:`bearingcert.proofs.ball`) certifies starts
with ``||e(0)|| < r_sigma = min_{E_f} ||y*_k|| / c_k``, a geometric limit
that does not depend on ``lambda`` at all (``c_k`` is 1 for a
leader–follower edge and ``sqrt 2`` for a follower–follower one, so it
depends on the roles); ``lambda`` decides only whether that ball is
invariant, through the minimal gain ``a > 2 d Y(r_sigma) / (lambda
r_sigma)`` (:func:`bearingcert.proofs.ball.minimal_gain`), which for fixed
roles falls as ``1 / lambda``. Maximising the radius would need the proven
sups of the spec's disturbance and a re-roled spec per candidate set; the
chosen set is then certified by ``bearingcert certify`` as any spec is.

Bearing-only formations need at least two leaders at distinct targets: the
null space of ``B`` contains the translations ``1 (x) c`` and the scaling
``x*``; one leader ``l`` removes the translations but not the scaling about
it, ``v_i = x*_i - x*_l``, so ``lambda_min(B_ff) = 0`` for every graph.
Hence ``K >= 2`` here.

Examples
--------
>>> from bearingcert.model import load_formation
>>> s = select_leaders(load_formation("square"), 2)
>>> s.leaders, round(s.lambda_min, 6), round(s.baseline_lambda_min, 6), s.optimal, s.status
([1, 3], 1.0, 0.292893, True, 'unique')
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearingcert.design.topology import _score  # (nullity, next eigenvalue): the swaps' key
from bearingcert.errors import ArgumentError, SpecError
from bearingcert.rigidity.eigen import leader_set_spectra
from bearingcert.rigidity.laplacian import formation_laplacian, laplacian_row_bound
from bearingcert.rigidity.suggestions import TWO_LEADERS_WHY
from bearingcert.model.formation import Formation
from bearingcert.model.loader import FormationLike, as_formation
from bearingcert.tolerances import (
    LEADER_BOUND_RTOL,
    LEADER_DENSE_MAX,
    LEADER_ENUMERATION_MAX,
    NULL_RTOL,
)
from bearingcert.types import LEADER_METHODS, FloatArray, IntArray, LeaderMethod, RobotId

__all__ = ["LeaderSelection", "leader_upper_bounds", "select_leaders"]

@dataclass(frozen=True)
class LeaderSelection:
    """A chosen leader set and how good it is.

    Attributes
    ----------
    leaders : list of id
        The chosen leaders (spec ids, ordered as the formation's robots: its leaders first).
    k : int
        Number of leaders.
    lambda_min : float
        Float ``lambda_min(B_ff)`` with these leaders (dense ``eigvalsh``).
    lambda_min_lower_bound : float or None
        A proven lower bound of it (the rigidity analysis), or None.
    status : str
        Uniqueness with these leaders (Lemma 1), proven either way:
        ``unique``, ``not unique`` or ``inconclusive``.
    status_reason : str
        The proof, in one sentence.
    upper_bound : float
        No leader set of size ``k`` (keeping ``keep``) has a larger ``lambda_min``:
        the smaller of ``bounds``.
    bounds : dict
        ``{"interlacing": ..., "diagonal": ...}``, each valid for every set.
    optimal : bool
        True when every set was evaluated (``method == "enumeration"``).
    method : str
        ``"enumeration"`` or ``"greedy"``.
    description : str
        How the set was found, in words.
    sets : int
        Number of candidate sets, ``C(n - |keep|, k - |keep|)``.
    evaluated : int
        Number of sets whose ``B_ff`` was decomposed.
    keep : list of id
        Leaders required in every set.
    baseline_leaders : list of id
        The spec's own leaders.
    baseline_lambda_min : float
        Float ``lambda_min(B_ff)`` with the spec's leaders.
    settings : dict
        Limits and counts (enumeration limit, swaps).
    rigidity : RigidityReport or None
        The full analysis of the chosen set.
    """

    leaders: list[RobotId]
    k: int
    lambda_min: float
    lambda_min_lower_bound: float | None
    status: str
    status_reason: str
    upper_bound: float
    bounds: dict[str, float]
    optimal: bool
    method: str
    description: str
    sets: int
    evaluated: int
    keep: list[RobotId] = field(default_factory=list)
    baseline_leaders: list[RobotId] = field(default_factory=list)
    baseline_lambda_min: float = math.nan
    settings: dict[str, Any] = field(default_factory=dict)
    rigidity: Any = field(default=None, repr=False, compare=False)

    @property
    def optimality_gap(self) -> float:
        """0 when optimal (enumerated), else ``upper_bound - lambda_min``."""
        return 0.0 if self.optimal else max(self.upper_bound - self.lambda_min, 0.0)

    @property
    def unique(self) -> bool | None:
        """True proven unique, False proven singular, None undecided."""
        return {"unique": True, "not unique": False}.get(self.status)

    @property
    def exit_code(self) -> int:
        """0 unique, 1 not unique, 3 inconclusive (the chosen set)."""
        return {True: 0, False: 1, None: 3}[self.unique]

    def to_dict(self) -> dict[str, Any]:
        """Return the selection as JSON-ready data (``bearingcert design --leaders K --json``).

        Returns
        -------
        dict
        """
        return {
            "leaders": list(self.leaders), "k": self.k, "lambda_min": self.lambda_min,
            "lambda_min_lower_bound": self.lambda_min_lower_bound,
            "status": self.status, "status_reason": self.status_reason,
            "upper_bound": self.upper_bound, "bounds": dict(self.bounds),
            "optimal": self.optimal, "optimality_gap": self.optimality_gap,
            "method": self.method, "description": self.description,
            "sets": self.sets, "evaluated": self.evaluated, "keep": list(self.keep),
            "baseline_leaders": list(self.baseline_leaders),
            "baseline_lambda_min": self.baseline_lambda_min,
            "exit_code": self.exit_code, "settings": dict(self.settings),
        }


def leader_upper_bounds(B: FloatArray, p: int, k: int, keep: Iterable[int] = ()) -> dict[str, float]:
    """Upper bounds on ``lambda_min(B_ff(L))`` valid for every ``L`` with ``|L| = k``, ``L ⊇ keep``.

    ``interlacing``: with ``B_S`` the principal submatrix of ``B`` without the
    kept robots' blocks, ``B_ff(L)`` is a principal submatrix of ``B_S`` of
    order ``p (n - k)``, so ``lambda_min(B_ff(L)) <= lambda_{m+1}(B_S)`` with
    ``m = p (k - |keep|)`` (Cauchy interlacing, eigenvalues ascending).
    ``diagonal``: each follower's diagonal block ``B_ii`` is a principal
    submatrix of ``B_ff(L)``, so ``lambda_min(B_ff(L)) <= min_{i not in L}
    lambda_min(B_ii)``; the best ``L`` removes the ``k - |keep|`` smallest,
    leaving the next one. Each float value is raised by ``LEADER_BOUND_RTOL
    ||B||_inf``.

    Parameters
    ----------
    B : ndarray, shape (p n, p n)
        The dense bearing Laplacian.
    p : int
        Dimension.
    k : int
        Number of leaders.
    keep : iterable of int
        Robot indices in every leader set.

    Returns
    -------
    dict
        ``{"interlacing": float, "diagonal": float}``.

    Examples
    --------
    >>> B = np.diag([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    >>> {k: round(v, 9) for k, v in leader_upper_bounds(B, 2, 1).items()}
    {'interlacing': 2.0, 'diagonal': 2.0}
    """
    B = np.asarray(B, dtype=float)
    n = B.shape[0] // p
    kept = sorted(set(int(i) for i in keep))
    r = k - len(kept)
    margin = LEADER_BOUND_RTOL * laplacian_row_bound(B)
    spectrum = leader_set_spectra(B, np.array([kept], dtype=np.int64), p)[0]
    interlacing = float(spectrum[p * r]) + margin
    rest = [i for i in range(n) if i not in set(kept)]
    blocks = np.stack([B[i * p:(i + 1) * p, i * p:(i + 1) * p] for i in rest])
    diag = np.sort(np.linalg.eigvalsh(blocks)[:, 0])
    return {"interlacing": interlacing, "diagonal": float(diag[r]) + margin}


def _best(B: FloatArray, p: int, sets: IntArray, tol: float) -> tuple[int, int, float]:
    """The index of the best set by (fewest null directions, largest next eigenvalue)."""
    null, nxt = _score(leader_set_spectra(B, sets, p), tol)
    j = int(np.lexsort((-nxt, null))[0])
    return j, int(null[j]), float(nxt[j])


def _enumerate(B: FloatArray, p: int, pool: list[int], kept: list[int],
               r: int) -> tuple[list[int], float, int]:
    best, best_set, count = -math.inf, kept, 0
    combos = itertools.combinations(pool, r)
    while True:
        chunk = list(itertools.islice(combos, 4096))
        if not chunk:
            break
        sets = np.array([kept + list(c) for c in chunk], dtype=np.int64)
        values = leader_set_spectra(B, sets, p)[:, 0]
        count += len(chunk)
        j = int(np.argmax(values))
        if values[j] > best:
            best, best_set = float(values[j]), sorted(sets[j].tolist())
    return best_set, best, count


def _greedy(B: FloatArray, p: int, n: int, kept: list[int], r: int, tol: float,
            max_swaps: int) -> tuple[list[int], int, int]:
    chosen = list(kept)
    count = 0
    for _ in range(r):
        outside = [i for i in range(n) if i not in chosen]
        sets = np.array([chosen + [c] for c in outside], dtype=np.int64)
        j, _, _ = _best(B, p, sets, tol)
        count += len(outside)
        chosen.append(outside[j])
    null, value = _score(leader_set_spectra(B, np.array([chosen]), p), tol)
    current = (int(null[0]), float(value[0]))
    swaps = 0
    improved = True
    while improved and swaps < max_swaps:
        improved = False
        for leader in [c for c in chosen if c not in kept]:
            base = [c for c in chosen if c != leader]
            outside = [i for i in range(n) if i not in chosen]
            if not outside:
                break
            sets = np.array([base + [c] for c in outside], dtype=np.int64)
            j, nj, vj = _best(B, p, sets, tol)
            count += len(outside)
            if nj < current[0] or (nj == current[0] and vj > current[1] * (1 + 1e-9) + 1e-14):
                chosen, current = base + [outside[j]], (nj, vj)
                swaps += 1
                improved = True
                break
    return sorted(chosen), count, swaps


def _ids_to_indices(formation: Formation, ids: Iterable[RobotId], what: str) -> list[int]:
    index = {str(v): k for k, v in enumerate(formation.ids)}
    out = []
    for v in ids:
        if str(v) not in index:
            raise ArgumentError(f"{what}: unknown robot id {v!r} (the robots are "
                                f"{', '.join(str(i) for i in formation.ids)})")
        out.append(index[str(v)])
    return sorted(set(out))


def _analyse(formation: Formation, leaders: list[int]):
    """The rigidity analysis (proven verdict) of the formation with ``leaders`` leading."""
    from bearingcert.rigidity.analyze import analyze_targets

    order = leaders + [i for i in range(formation.n) if i not in set(leaders)]

    def error() -> FloatArray | None:
        err = formation.float_target_error()
        return None if err is None else np.asarray(err)[order]

    return analyze_targets(
        formation.targets[order], _reindex(formation.edges, order), len(leaders),
        ids=[formation.ids[i] for i in order], name=formation.name,
        targets_exact=lambda: formation.targets_exact.extract(order, list(range(
            formation.dimension))),
        target_error=error, suggest=False)


def _reindex(edges: IntArray, order: list[int]) -> IntArray:
    new = np.empty(len(order), dtype=np.int64)
    new[np.asarray(order)] = np.arange(len(order))
    return new[np.asarray(edges, dtype=np.int64)]


def select_leaders(
    formation: FormationLike,
    k: int,
    *,
    method: LeaderMethod = "auto",
    keep: Iterable[RobotId] = (),
    max_swaps: int = 200,
    enumeration_max: int = LEADER_ENUMERATION_MAX,
) -> LeaderSelection:
    """Choose ``k`` leaders among the robots that maximise ``lambda_min(B_ff)``.

    Parameters
    ----------
    formation : Formation or str or pathlib.Path
        The formation (or a shipped name or a spec path); its graph and targets are kept.
    k : int
        Number of leaders, ``2 <= k <= n - 1``.
    method : {"auto", "exact", "greedy"}
        ``exact`` enumerates every set (refused beyond ``enumeration_max`` sets),
        ``greedy`` adds leaders one at a time and swaps, ``auto`` enumerates when
        there are at most ``enumeration_max`` sets.
    keep : iterable of id
        Robots (spec ids) that must be leaders.
    max_swaps : int
        Limit of improving single swaps after the greedy additions.
    enumeration_max : int
        The largest number of sets enumerated.

    Returns
    -------
    LeaderSelection

    Raises
    ------
    ArgumentError
        For ``k`` out of range (with why one leader never suffices), an unknown
        method or robot id, or ``method="exact"`` beyond ``enumeration_max``.
    SpecError
        When ``p n`` exceeds ``LEADER_DENSE_MAX`` (the method is dense).

    Examples
    --------
    >>> s = select_leaders("paper-case1", 2)
    >>> s.method, s.sets, s.lambda_min >= s.baseline_lambda_min
    ('enumeration', 28, True)
    """
    formation = as_formation(formation)
    if method not in LEADER_METHODS:
        raise ArgumentError(f"method: unknown leader-selection method {method!r} (use "
                            f"{', '.join(LEADER_METHODS)})")
    n, p = formation.n, formation.dimension
    if not isinstance(k, (int, np.integer)) or k < 2 or k > n - 1:
        why = f"; {TWO_LEADERS_WHY}" if isinstance(k, (int, np.integer)) and k < 2 else ""
        raise ArgumentError(f"k: the number of leaders must be between 2 and n - 1 = {n - 1}, "
                            f"got {k!r}{why}")
    if max_swaps < 0 or enumeration_max < 1:
        raise ArgumentError("max_swaps must be >= 0 and enumeration_max >= 1")
    if p * n > LEADER_DENSE_MAX:
        raise SpecError(f"leader selection is dense: p*n = {p * n} exceeds {LEADER_DENSE_MAX}",
                        field="robots", file=formation.source)
    kept = _ids_to_indices(formation, keep, "keep")
    if len(kept) > k:
        raise ArgumentError(f"keep: {len(kept)} robots to keep exceed k = {k}")
    r = k - len(kept)
    pool = [i for i in range(n) if i not in set(kept)]
    sets = math.comb(len(pool), r)
    exact = method == "exact" or (method == "auto" and sets <= enumeration_max)
    if exact and sets > enumeration_max:
        raise ArgumentError(f"method='exact': {sets} leader sets exceed enumeration_max = "
                            f"{enumeration_max} (use 'greedy' or 'auto')")
    B = np.asarray(formation_laplacian(formation, sparse=False))
    bounds = leader_upper_bounds(B, p, k, kept)
    swaps = 0
    if exact:
        chosen, _, evaluated = _enumerate(B, p, pool, kept, r)
        description = (f"enumeration of all {sets} leader sets (float eigvalsh of each B_ff, "
                       "batched)")
    else:
        tol = NULL_RTOL * laplacian_row_bound(B)
        chosen, evaluated, swaps = _greedy(B, p, n, kept, r, tol, max_swaps)
        description = (f"greedy: {r} leaders added one at a time (fewest null directions of "
                       f"B_ff, then the largest next eigenvalue), then {swaps} improving single "
                       f"swaps; {sets} sets exceed the enumeration limit {enumeration_max}")
    lam = float(leader_set_spectra(B, np.array([chosen]), p)[0, 0])
    base = list(range(formation.n_leaders))
    base_lam = float(leader_set_spectra(B, np.array([base]), p)[0, 0])
    report = _analyse(formation, chosen)
    return LeaderSelection(
        leaders=[formation.ids[i] for i in chosen], k=k, lambda_min=lam,
        lambda_min_lower_bound=report.lambda_min_lower_bound, status=report.status,
        status_reason=report.reason, upper_bound=min(bounds.values()), bounds=bounds,
        optimal=exact, method="enumeration" if exact else "greedy",
        description=description + "; upper bounds by Cauchy interlacing (docs/theory.md); "
                    "uniqueness of the chosen set proven by the rigidity analysis",
        sets=sets, evaluated=evaluated, keep=[formation.ids[i] for i in kept],
        baseline_leaders=list(formation.leader_ids), baseline_lambda_min=base_lam,
        settings={"enumeration_max": enumeration_max, "max_swaps": max_swaps, "swaps": swaps,
                  "requested_method": method},
        rigidity=report,
    )

"""The sliding-pattern certificate: exponential convergence under law (3) while bearing errors slide.

Law (3) drives a bearing error ``xi_k`` to zero in finite time and then slides there
(docs/theory.md section 9a); the edge's compensation is lost while it slides. Inside the
ball ``||e|| <= r < r_sigma`` the sliding set ``Z`` is exactly the set of follower edges with
``P_k (e_j - e_i) = 0`` (section 15.1), so while ``Z`` slides the error lies in
``N(Z) = ker B_ff(Z)``. On that subspace the a-term is at least ``mu_Z = lambda_min(B_ff|N(Z))
>= lambda`` and only the followers that move in ``N(Z)`` see the disturbance, so (section 15.2)

    dV/dt <= -alpha_Z(r) V,    alpha_Z(r) = a mu_Z / Yhat(r) - n_Z / (b Sigma_{E_f \\ Z}(r)),

and the certificate needs ``a b > kappa_P(r) = max_Z n_Z Yhat(r) / (mu_Z Sigma_{E_f \\ Z}(r))``.
It does not use ``psitilde`` at all (a constant or growing bound is fine), only Assumption 1
on the ball.

What is proven and how (no float is taken as exact):

- ``mu_Z >= m`` by a verified Cholesky (Rump) of ``B_ff + t B_ff(Z) - m I`` for a power of two
  ``t``, with a rigorous bound of the distance of the float matrix from the exact one
  (targets enclosed, every rounding of the assembly bounded): for ``e`` in ``N(Z)`` the
  penalty vanishes, so ``e^T B_ff e >= m ||e||^2``. No kernel, rank or eigenvector is
  decided in floats; where the check fails ``mu_Z >= lambda`` (proven) is used.
- ``n_Z`` exactly over ``QQ`` when the targets are rational (``python-flint`` ``fmpq_mat``
  row reduction of the edges' constraint rows); otherwise the bound ``n_Z <= n_f``.
- ``Yhat`` and ``Sigma`` from proven enclosures of ``||y*_k||``; every float operation of the
  final comparisons is widened by its rounding-error bound.

Every subset ``Z`` of ``E_f`` other than ``E_f`` itself is examined (``E_f`` slides only at
``e = 0``: ``B_ff`` is proven nonsingular); with more than
:data:`~bearingcert.tolerances.PATTERN_MAX_EDGES` follower edges the search is not attempted
and says so.

The regularised law (what is simulated, ``eps > 0``) gets the practical version (section
15.3): on the annulus ``R <= ||e|| <= r`` let ``Z`` be the edges with ``||xi_k||^2 < K eps``;
then ``e^T B_ff(Z) e < K eps W_Z`` and the same verified penalty gives
``e^T B_ff e >= (m_t - t K eps W_Z / R^2) ||e||^2``, the other edges keep the fraction
``K / (K + 1)`` of their compensation, and ``||e(t)|| <= max(R, ||e(0)|| exp(-alpha t / 2))``
for all ``t >= 0``.

Examples
--------
>>> from bearingcert.spec import load_formation
>>> from bearingcert.rigidity import analyze_rigidity
>>> f = load_formation("square")
>>> data = pattern_data(f, analyze_rigidity(f).lambda_min_lower_bound)
>>> data.attempted, data.patterns, round(data.kappa(0.0), 3)
(True, 31, 0.707)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from bearingcert.proofs.ball import edge_length_bounds, follower_edges, start_error_bounds
from bearingcert.rigidity.laplacian import bearing_laplacian
from bearingcert.rigidity.singular import rational_targets
from bearingcert.rigidity.verified import (
    UNIT_ROUNDOFF,
    _target_error,
    float_follower_block_error,
    gamma,
)
from bearingcert.rounding import float_down, float_up, sqrt_down, sqrt_up
from bearingcert.spec.formation import Formation
from bearingcert.tolerances import (
    PATTERN_MAX_EDGES,
    PATTERN_PENALTIES,
    PATTERN_PRACTICAL_K,
)

__all__ = [
    "PATTERN_METHOD",
    "PatternData",
    "PatternCertificate",
    "pattern_data",
    "pattern_certificate",
]

#: How the certificate is decided, in words (quoted by every report).
PATTERN_METHOD = (
    "sliding-pattern certificate (docs/theory.md section 15): every sliding set Z of follower "
    "edges, mu_Z proven by verified Cholesky of B_ff + t B_ff(Z) - mu I, n_Z exact over QQ "
    "(else n_f), rounding errors of every float comparison bounded")

_U = UNIT_ROUNDOFF

#: Patterns whose exact ``n_Z`` is computed at a time when a figure needs it, and at most
#: how many one figure may ask for (beyond, its bound keeps ``n_f`` for the rest: sound).
_SUPPORT_BATCH = 32
_SUPPORT_BUDGET = 2048


def _dn(x: np.ndarray | float, k: int = 4) -> Any:
    """``x`` lowered by the error bound of ``k`` correctly rounded float operations."""
    return x - (k * 1.01 * _U) * np.abs(x) - 1e-300


def _up(x: np.ndarray | float, k: int = 4) -> Any:
    """``x`` raised by the error bound of ``k`` correctly rounded float operations."""
    return x + (k * 1.01 * _U) * np.abs(x) + 1e-300


@dataclass
class PatternData:
    """The formation's sliding patterns with their proven constants (gains not involved).

    Attributes
    ----------
    attempted : bool
        False when the search was not run (``reason`` says why).
    reason : str
        Why not attempted, or a summary.
    patterns : int
        Sliding sets examined (every ``Z`` in ``E_f`` but ``E_f``).
    masks : ndarray of bool, shape (patterns, m_f)
        The sliding sets.
    mu_lower : ndarray, shape (patterns,)
        Proven lower bounds of ``mu_Z`` (at least ``lambda``).
    penalty : ndarray, shape (patterns, len(PATTERN_PENALTIES))
        Proven ``m_t`` with ``B_ff + t B_ff(Z) >= m_t I`` for each penalty ``t``.
    n_upper : ndarray of int, shape (patterns,)
        Upper bounds of ``n_Z``: ``n_f`` until a figure needs the pattern's exact ``n_Z``
        (rational targets), which is then computed (``n_known``).
    supports_exact : bool
        ``n_Z`` computed exactly (rational targets) rather than bounded by ``n_f``.
    exact_ranks : bool
        Every rank or kernel decision the certificate uses is proven. The search makes none in
        floats (the penalty test needs no kernel), so this is True whenever it was attempted.
    mu_verified : int
        Patterns whose ``mu_Z`` bound came from its own verified test (the others use
        ``lambda``).
    lambda_lower : float
        The proven ``lambda_min(B_ff)`` lower bound.
    s_lo, s_hi : ndarray
        Proven bounds of ``||y*_k||`` over ``E_f`` (floats rounded outward).
    c_hi : ndarray
        ``c_k`` rounded up (``sqrt 2`` or 1).
    r_sigma : float
        ``min_k s_k / c_k`` rounded down.
    n_f, m_f : int
        Followers and follower edges.
    edge_labels : list of str
        ``"i-j"`` by robot id for each follower edge.
    search_seconds : float
        Time of the search.
    dimension : int
        ``p``.
    n_known : ndarray of bool
        Patterns whose ``n_upper`` is final (exact, or ``n_f`` for algebraic targets).
    """

    attempted: bool
    reason: str
    patterns: int = 0
    masks: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    mu_lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    penalty: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    n_upper: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    supports_exact: bool = False
    exact_ranks: bool = False
    mu_verified: int = 0
    lambda_lower: float = math.nan
    s_lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    s_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    c_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    r_sigma: float = math.nan
    n_f: int = 0
    m_f: int = 0
    edge_labels: list[str] = field(default_factory=list)
    search_seconds: float = 0.0
    dimension: int = 2
    n_known: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    _rows: list[list[list[Any]]] = field(default_factory=list, repr=False)

    # ------------------------------------------------------------ proven figures at r
    def yhat(self, r: float) -> float:
        """Upper bound of ``Yhat(r) = max_k (s_k + c_k r)^2 / (2 s_k + c_k r)``.

        Parameters
        ----------
        r : float
            The ball radius.

        Returns
        -------
        float
        """
        # (s + c r)^2 / (2 s + c r) grows with s and with c r: the upper ends of both
        num = _up(_up(self.s_hi + _up(self.c_hi * r, 1), 1) ** 2, 1)
        den = _dn(2 * self.s_hi + self.c_hi * r, 2)
        return float(_up(np.max(num / den), 1))

    def sigma_sums(self, r: float, masks: np.ndarray | None = None) -> np.ndarray:
        """Lower bounds of ``Sigma_{E_f \\ Z}(r) = sum_{k not in Z} (2 s_k - c_k r)``.

        Parameters
        ----------
        r : float
            The ball radius (``< r_sigma``: every term is positive).
        masks : ndarray of bool, optional
            Sliding sets; default all patterns.

        Returns
        -------
        ndarray
        """
        m = self.masks if masks is None else masks
        terms = _dn(2 * self.s_lo - _up(self.c_hi * r, 1), 2)
        keep = (~m).astype(float)
        total = keep @ terms
        # a sum of m_f positive terms: relative error at most gamma_{m_f}
        return total * (1 - gamma(max(self.m_f, 1))) - 1e-300

    def kappa_all(self, r: float) -> np.ndarray:
        """Upper bounds of ``kappa_Z(r) = n_Z Yhat(r) / (mu_Z Sigma_{E_f \\ Z}(r))`` per pattern.

        Parameters
        ----------
        r : float
            The ball radius.

        Returns
        -------
        ndarray
        """
        sig = self.sigma_sums(r)
        yh = self.yhat(r)

        def values() -> np.ndarray:
            with np.errstate(divide="ignore"):
                return _up(self.n_upper * yh / (self.mu_lower * sig), 4)

        return self._refine(values, np.argmax)

    def kappa(self, r: float) -> float:
        """Upper bound of ``kappa_P(r)``.

        Parameters
        ----------
        r : float
            The ball radius.

        Returns
        -------
        float
        """
        return float(np.max(self.kappa_all(r))) if self.patterns else math.inf

    def rate(self, r: float, a: float, b: float) -> float:
        """Lower bound of ``alpha(r) = min_Z [a mu_Z / Yhat(r) - n_Z / (b Sigma_{E_f \\ Z}(r))]``.

        Parameters
        ----------
        r : float
            The ball radius.
        a, b : float
            The gains.

        Returns
        -------
        float
        """
        sig = self.sigma_sums(r)
        drift = _dn(a * self.mu_lower / self.yhat(r), 3)

        def values() -> np.ndarray:
            return _dn(drift - _up(self.n_upper / (b * sig), 3), 1)

        return float(np.min(self._refine(values, np.argmin)))

    def _refine(self, values: Any, pick: Any) -> np.ndarray:
        """``values()`` once the pattern ``pick`` selects has its exact ``n_Z``.

        Every ``n_upper`` is an upper bound (``n_f`` until computed), so each value is a bound
        of the right side; the extreme one is exact once its own ``n_Z`` is. Supports are
        computed lazily, the most extreme unknown ones first, in batches, at most
        ``_SUPPORT_BUDGET`` per call (then the bound stands as it is).
        """
        done = 0
        while True:
            v = values()
            k = int(pick(v))
            # a cap on the effort, not on rigour: every value is a bound whatever is computed
            if self.n_known[k] or done >= _SUPPORT_BUDGET:
                return v
            order = np.argsort(-v if pick is np.argmax else v, kind="stable")
            todo = [int(q) for q in order[:4 * _SUPPORT_BATCH] if not self.n_known[q]]
            self._supports(todo[:_SUPPORT_BATCH])
            done += len(todo[:_SUPPORT_BATCH])

    def _supports(self, patterns: list[int]) -> None:
        """Exact ``n_Z`` over QQ for the given patterns (python-flint row reduction)."""
        import flint

        N, p = self.n_f * self.dimension, self.dimension
        for q in patterns:
            rows = [row for k in np.flatnonzero(self.masks[q]) for row in self._rows[k]]
            if not rows:
                self.n_upper[q], self.n_known[q] = self.n_f, True
                continue
            M = flint.fmpq_mat(len(rows), N, [v for row in rows for v in row])
            R, rank = M.rref()
            entries = R.entries()
            pivots = []
            for i in range(rank):
                pivots.append(next(c for c in range(N) if entries[i * N + c] != 0))
            pivot_set = set(pivots)
            free = [c for c in range(N) if c not in pivot_set]
            moves = [False] * N
            for c in free:
                moves[c] = True
            for i, j in enumerate(pivots):
                if any(entries[i * N + c] != 0 for c in free):
                    moves[j] = True
            self.n_upper[q] = sum(1 for f in range(self.n_f) if any(moves[f * p:(f + 1) * p]))
            self.n_known[q] = True

    def rate_coefficients(self, r: float) -> tuple[float, float]:
        """``(c1, c2)`` with ``alpha(r) >= c1 a - c2 / b`` for every ``a, b > 0`` (for gain design).

        ``c1 = min_Z mu_Z / Yhat(r)`` and ``c2 = max_Z n_Z / Sigma_{E_f \\ Z}(r)``, rounded
        outward: each pattern's rate is at least this pair's.

        Parameters
        ----------
        r : float
            The ball radius.

        Returns
        -------
        tuple of float
        """
        c1 = float(_dn(np.min(self.mu_lower) / self.yhat(r), 2))
        sig = self.sigma_sums(r)
        c2 = float(_up(np.max(self._refine(lambda: self.n_upper / sig, np.argmax)), 2))
        return c1, c2

    def worst(self, r: float) -> list[str]:
        """The edges of the pattern that attains ``kappa_P(r)``.

        Parameters
        ----------
        r : float
            The ball radius.

        Returns
        -------
        list of str
        """
        k = int(np.argmax(self.kappa_all(r)))
        return [lab for lab, z in zip(self.edge_labels, self.masks[k]) if z]

    def practical_rate(self, r: float, R: float, a: float, b: float, eps: float,
                       K: float) -> float:
        """Lower bound of the regularised law's decay rate on the annulus ``R <= ||e|| <= r``.

        Parameters
        ----------
        r, R : float
            The outer and inner radii.
        a, b : float
            The gains.
        eps : float
            The regularisation.
        K : float
            The threshold ``||xi_k||^2 < K eps`` that defines the near-sliding set.

        Returns
        -------
        float
            ``-inf`` when the pattern ``Z = E_f`` is not excluded on the annulus.
        """
        return self.practical_rate_function(r, a, b, eps, K)(R)

    def practical_rate_function(self, r: float, a: float, b: float, eps: float,
                                K: float) -> Any:
        """:meth:`practical_rate` as a function of ``R`` (what does not depend on ``R`` is
        formed once: a bisection over ``R`` then costs one vector operation per step).

        Parameters
        ----------
        r : float
            The outer radius.
        a, b : float
            The gains.
        eps : float
            The regularisation.
        K : float
            The near-sliding threshold.

        Returns
        -------
        callable
            ``R -> rate`` (a lower bound; ``-inf`` where ``Z = E_f`` is not excluded).
        """
        delta = _up(K * eps, 1)
        lam = self.lambda_lower
        w_edge = _up(_up(self.s_hi + _up(self.c_hi * r, 1), 1) ** 2, 1)
        W_all = _up(float(np.sum(w_edge)) * (1 + gamma(self.m_f)), 1)
        W = _up((self.masks.astype(float) @ w_edge) * (1 + gamma(self.m_f)), 1)
        ts = np.asarray(PATTERN_PENALTIES, dtype=float)
        loss_num = _up(ts[None, :] * delta * W[:, None], 2)
        sig = self.sigma_sums(r)
        scale = _dn(a / self.yhat(r), 1)
        # the disturbance: sum_i ||e_i|| <= sqrt(n_f) ||e|| (supports are not used off N(Z))
        noise = _up(self.n_f * (K + 1) / (b * K * sig), 5)
        excluded_at = _up(delta * W_all / lam, 2)

        def rate(R: float) -> float:
            R2 = _dn(R * R, 1)
            # Z = E_f (every edge near sliding): e^T B_ff e < delta W_all, so
            # ||e||^2 < delta W_all / lambda: impossible on the annulus when that is <= R^2
            if not excluded_at < R2:
                return -math.inf
            a_coef = np.maximum(lam, np.max(_dn(self.penalty - _up(loss_num / R2, 1), 1),
                                            axis=1))
            drift = _dn(scale * a_coef, 2)
            return float(np.min(_dn(drift - noise, 1)))

        return rate


def _edge_blocks(formation: Formation, index: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Per follower edge its float follower block, and rigorous assembly error bounds."""
    x = formation.targets
    nl, p = formation.n_leaders, formation.dimension
    rho = _target_error(x, formation.targets_exact)
    blocks, errs = [], []
    for k in index.tolist():
        e = formation.edges[[k]]
        B = np.asarray(bearing_laplacian(x, e, sparse=False))[nl * p:, nl * p:]
        blocks.append(B.ravel())
        errs.append(float_follower_block_error(x, e, nl, rho))
    return np.asarray(blocks), np.asarray(errs), float(np.max(np.abs(blocks))) if blocks else 0.0


def _verified_shifts(M: np.ndarray, err: np.ndarray) -> np.ndarray:
    """Proven ``m_p`` with ``M'_p >= m_p I`` for every exact ``M'_p`` within ``err_p`` (2-norm).

    A float estimate lowered by Rump's shift, checked by Cholesky (batched; NaN where the
    check fails, the caller then uses a weaker bound).
    """
    P, N, _ = M.shape
    eig = np.linalg.eigvalsh(M)[:, 0]
    g = gamma(N + 1)
    alpha = g / (1 - g) * (1 + 4 * _U)
    diag = np.einsum("pii->pi", M)
    slack = 64 * _U * np.abs(M).sum(axis=(1, 2)) + 1e-14

    def total_shift(m: np.ndarray) -> np.ndarray:
        d = diag - m[:, None]
        maxd = d.max(axis=1)
        uf = 4.0 * (N + 1) * (2.0 * (N + 2) + maxd) * 2.0**-1074
        c = (alpha * d.sum(axis=1) + _U * maxd + uf) * (1 + 1e-6)
        return np.nextafter((m + err + c) * (1 + 4 * _U), np.inf)

    c0 = total_shift(eig) - eig - err
    m = eig - 2 * (err + np.abs(c0)) - slack
    shift = total_shift(m)
    ok = np.ones(P, dtype=bool)
    A = M - shift[:, None, None] * np.eye(N)[None]
    ok &= np.all(np.einsum("pii->pi", A) > 0, axis=1)

    def chol(ix: np.ndarray) -> None:
        if ix.size == 0:
            return
        try:
            np.linalg.cholesky(A[ix])
        except np.linalg.LinAlgError:
            if ix.size == 1:
                ok[ix] = False
                return
            h = ix.size // 2
            chol(ix[:h])
            chol(ix[h:])

    chol(np.flatnonzero(ok))
    return np.where(ok, m, np.nan)


def _constraint_rows(formation: Formation, index: np.ndarray) -> list[list[list[Any]]] | None:
    """Each follower edge's exact constraint rows ``P_k (E_j - E_i)`` over QQ (python-flint
    ``fmpq``), or None when the targets are not rational."""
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
        s = sum(v * v for v in y)
        P = [[(1 if a == b else 0) - y[a] * y[b] / s for b in range(p)] for a in range(p)]
        rows = []
        for a in range(p):
            row = [Fraction(0)] * N
            for b in range(p):
                if h >= nl:
                    row[(h - nl) * p + b] += P[a][b]
                if t >= nl:
                    row[(t - nl) * p + b] -= P[a][b]
            if any(row):
                rows.append([flint.fmpq(v.numerator, v.denominator) for v in row])
        rows_of.append(rows)
    return rows_of


def pattern_data(formation: Formation, lambda_lower: float | None) -> PatternData:
    """Examine every sliding pattern of the formation and prove its constants.

    Parameters
    ----------
    formation : Formation
        The formation (its exact targets are used).
    lambda_lower : float or None
        A proven lower bound of ``lambda_min(B_ff)`` (None or <= 0: nothing is attempted).

    Returns
    -------
    PatternData
    """
    t0 = time.perf_counter()
    index, both = follower_edges(formation)
    mf, nf = int(index.size), formation.n_followers
    ids = formation.ids
    labels = [f"{ids[int(i)]}-{ids[int(j)]}" for i, j in formation.edges[index]]
    if lambda_lower is None or not lambda_lower > 0:
        return PatternData(False, "no proven lambda_min(B_ff) > 0", n_f=nf, m_f=mf,
                           edge_labels=labels)
    if mf == 0:
        return PatternData(False, "no sensing edge has a follower", n_f=nf, m_f=mf)
    if mf > PATTERN_MAX_EDGES:
        return PatternData(False, f"not attempted: m_f = {mf} follower edges (2^{mf} sliding "
                           f"sets; the exhaustive search stops at m_f = {PATTERN_MAX_EDGES})",
                           n_f=nf, m_f=mf, edge_labels=labels, lambda_lower=float(lambda_lower))
    lengths = edge_length_bounds(formation, index)
    sqrt2 = float_up(sqrt_up(Fraction(2)))
    c_hi = np.where(both, sqrt2, 1.0)
    s_lo = np.array([float_down(lo) for lo, _ in lengths])
    s_hi = np.array([float_up(hi) for _, hi in lengths])
    sqrt2_lo = sqrt_down(Fraction(2))
    r_sigma = float_down(min(lo / (sqrt2_lo if bb else 1) for (lo, _), bb
                             in zip(lengths, both.tolist())) * (1 - Fraction(1, 2**50)))
    # every subset but E_f: bit k of the pattern number is edge k
    P = 2**mf - 1
    masks = ((np.arange(P)[:, None] >> np.arange(mf)[None, :]) & 1).astype(bool)
    blocks, errs, _ = _edge_blocks(formation, index)
    N = formation.dimension * nf
    lam = float(lambda_lower)
    penalty = np.empty((P, len(PATTERN_PENALTIES)))
    absblocks = np.abs(blocks)
    for col, t in enumerate(PATTERN_PENALTIES):
        w = 1.0 + t * masks.astype(float)                   # exact: t is a power of two
        M = (w @ blocks).reshape(P, N, N)
        # exact targets vs floats per edge, plus the float sum of m_f weighted blocks (entrywise
        # gamma_{m_f} sum |w_k b_k|, in 2-norm at most N times the largest entry)
        err = (w @ errs) + N * gamma(mf + 1) * (w @ absblocks).max(axis=1)
        err = err * (1 + 1e-6)
        M = 0.5 * (M + np.transpose(M, (0, 2, 1)))           # exact: the sum is symmetric already
        m = _verified_shifts(M, err)
        penalty[:, col] = np.where(np.isfinite(m), np.maximum(m, lam), lam)
    mu = penalty[:, -1]
    verified = int(np.sum(mu > lam))
    rows = _constraint_rows(formation, index)
    supports = rows is not None
    n_upper = np.full(P, nf, dtype=np.int64)     # refined lazily where a figure needs it
    n_known = np.full(P, not supports, dtype=bool)
    return PatternData(
        attempted=True,
        reason=(f"{P} sliding sets examined ({verified} with their own verified mu_Z); n_Z "
                + ("exact over QQ" if supports else f"bounded by n_f = {nf} (targets not rational)")),
        patterns=P, masks=masks, mu_lower=mu, penalty=penalty, n_upper=n_upper,
        supports_exact=supports, exact_ranks=True, mu_verified=verified, lambda_lower=lam,
        s_lo=s_lo, s_hi=s_hi, c_hi=c_hi, r_sigma=r_sigma, n_f=nf, m_f=mf, edge_labels=labels,
        search_seconds=time.perf_counter() - t0, dimension=formation.dimension,
        n_known=n_known, _rows=rows or [])


@dataclass
class PatternCertificate:
    """The sliding-pattern certificate of one formation, gains and start.

    Attributes
    ----------
    holds : bool
        The start is certified for the law simulated (the regularised law's practical
        envelope when ``eps > 0``). Assumption 1 on the ball is a separate proof.
    reason : str
        One sentence with the numbers.
    attempted : bool
        The pattern search ran.
    patterns : int
        Sliding sets examined.
    exact_ranks : bool
        Every rank decision used is proven.
    supports_exact : bool
        ``n_Z`` exact (else bounded by ``n_f``).
    ab : float
        ``a b``.
    kappa0 : float or None
        Proven upper bound of ``kappa_P(0)``.
    kappa_limit : float or None
        Proven upper bound of ``kappa_P`` at the geometric limit ``r_sigma``.
    radius : float
        Largest certified radius (a lower bound; 0 when none): every start with
        ``||e(0)|| < radius`` converges exponentially under law (3).
    r_sigma : float
        The geometric limit.
    r : float or None
        The ball used for the start.
    rate : float or None
        Proven ``alpha`` at ``r`` (``||e(t)|| <= ||e(0)|| exp(-alpha t / 2)`` for law (3)).
    practical_radius : float or None
        ``R`` for the spec's ``eps`` (the regularised law's envelope
        ``max(R, ||e(0)|| exp(-practical_rate t / 2))``); None for ``eps = 0`` or not proven.
    practical_rate : float or None
        The regularised law's rate on the annulus.
    practical_K : float or None
        The near-sliding threshold ``||xi||^2 < K eps`` used.
    eps : float
        The regularisation.
    worst_pattern : list of str
        The sliding set attaining ``kappa_P`` at the ball.
    e0_upper : float
        Proven upper bound of ``||e(0)||``.
    radius_rate : float or None
        Proven rate on the whole certified ball (every start inside ``radius``).
    radius_practical : float or None
        The regularised law's ``R`` on the whole certified ball (None for ``eps = 0``).
    mu_verified : int
        Patterns with their own verified ``mu_Z``.
    search_seconds : float
        Time of the search.
    method : str
        How it was decided.
    """

    holds: bool
    reason: str
    attempted: bool
    patterns: int
    exact_ranks: bool
    supports_exact: bool
    ab: float
    kappa0: float | None
    kappa_limit: float | None
    radius: float
    r_sigma: float
    r: float | None
    rate: float | None
    practical_radius: float | None
    practical_rate: float | None
    practical_K: float | None
    eps: float
    worst_pattern: list[str]
    e0_upper: float
    radius_rate: float | None = None
    radius_practical: float | None = None
    mu_verified: int = 0
    search_seconds: float = 0.0
    method: str = PATTERN_METHOD
    data: PatternData | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """Return the certificate as JSON-ready data (without the pattern tables).

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "data"}

    def envelope(self, t: np.ndarray, e0: float) -> np.ndarray:
        """The proven envelope of ``||e(t)||`` for the law simulated.

        Parameters
        ----------
        t : ndarray
            Times.
        e0 : float
            ``||e(0)||``.

        Returns
        -------
        ndarray
            ``max(R, e0 exp(-rate t / 2))`` (``R = 0`` for law (3)).
        """
        t = np.asarray(t, dtype=float)
        if not self.holds:
            return np.full_like(t, np.nan)
        rate = self.practical_rate if self.practical_radius is not None else self.rate
        R = self.practical_radius or 0.0
        return np.maximum(R, e0 * np.exp(-float(rate) * t / 2))


def _largest_radius(data: PatternData, ab: float) -> float:
    """Largest ``r <= r_sigma`` with ``kappa_P(r) < a b`` (bisection; kappa grows with r)."""
    if data.kappa(data.r_sigma) < ab:
        return data.r_sigma
    if not data.kappa(0.0) < ab:
        return 0.0
    lo, hi = 0.0, data.r_sigma
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if data.kappa(mid) < ab:
            lo = mid
        else:
            hi = mid
    return lo


def _practical(data: PatternData, r: float, a: float, b: float, eps: float,
               target: float) -> tuple[float, float, float] | None:
    """Smallest ``R`` (with its K) whose annulus rate is at least ``target``; None if none."""
    best = None
    for K in PATTERN_PRACTICAL_K:
        rate = data.practical_rate_function(r, a, b, eps, K)
        if not rate(r) >= target:
            continue
        lo, hi = 0.0, r
        for _ in range(48):  # relative width 2^-48 of r
            mid = 0.5 * (lo + hi)
            if mid > 0 and rate(mid) >= target:
                hi = mid
            else:
                lo = mid
        if best is None or hi < best[0]:
            best = (hi, rate(hi), float(K))
    return best


def pattern_certificate(
    formation: Formation,
    lambda_lower: float | None,
    *,
    a: float | None = None,
    b: float | None = None,
    eps: float | None = None,
    data: PatternData | None = None,
    x0: np.ndarray | None = None,
) -> PatternCertificate:
    """Decide the sliding-pattern certificate for the spec's start (fixed leaders).

    Parameters
    ----------
    formation : Formation
        The formation.
    lambda_lower : float or None
        A proven lower bound of ``lambda_min(B_ff)``.
    a, b : float, optional
        The gains; default the spec's.
    eps : float, optional
        The regularisation of the simulated law; default the spec's.
    data : PatternData, optional
        A pattern search already done for this formation.
    x0 : ndarray, shape (n, p), optional
        A start given as floats (taken exactly as given); default the spec's.

    Returns
    -------
    PatternCertificate

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> f = load_formation("square")
    >>> c = pattern_certificate(f, 1 - 2 ** -0.5 - 1e-12)
    >>> c.holds, round(c.kappa0, 3), round(c.radius, 4)
    (True, 0.707, 0.7071)
    """
    ag = float(formation.gains[0] if a is None else a)
    bg = float(formation.gains[1] if b is None else b)
    eps_v = float(formation.simulation.regularization if eps is None else eps)
    ab = ag * bg
    e0_lo, e0_hi, problem = start_error_bounds(formation, x0)
    e0_up = math.nan if e0_hi is None else float_up(e0_hi)
    base = dict(ab=ab, eps=eps_v, e0_upper=e0_up)

    def no(reason: str, d: PatternData | None, **kw: Any) -> PatternCertificate:
        fields = dict(kappa0=None, kappa_limit=None, radius=0.0, r=None, rate=None,
                      practical_radius=None, practical_rate=None, practical_K=None,
                      worst_pattern=[], r_sigma=math.nan)
        fields.update(kw)
        return PatternCertificate(
            holds=False, reason=reason, attempted=bool(d is not None and d.attempted),
            patterns=0 if d is None else d.patterns,
            exact_ranks=bool(d is not None and d.exact_ranks),
            supports_exact=bool(d is not None and d.supports_exact),
            mu_verified=0 if d is None else d.mu_verified,
            search_seconds=0.0 if d is None else d.search_seconds, data=d, **base, **fields)

    if formation.moving_leaders:
        return no("not attempted: moving leaders (the pattern certificate covers fixed leaders)",
                  None)
    if not (bg > 0 and ag > 0):
        return no("not applicable: the certificate needs the compensation term (a, b > 0)", None)
    if data is None:
        data = pattern_data(formation, lambda_lower)
    if not data.attempted:
        return no(data.reason, data)
    rs = data.r_sigma
    k0, klim = data.kappa(0.0), data.kappa(rs)
    radius = _largest_radius(data, ab)
    common: dict[str, Any] = dict(kappa0=k0, kappa_limit=klim, radius=radius, r_sigma=rs)
    if radius > 0:
        # every start inside the certified ball: the rate and practical radius at its edge
        r_in = radius * (1 - 2.0**-30)
        rr = data.rate(r_in, ag, bg)
        if rr > 0:
            common["radius_rate"] = rr
            if eps_v > 0:
                got_in = _practical(data, r_in, ag, bg, eps_v, rr / 2)
                common["radius_practical"] = None if got_in is None else got_in[0]
    if problem is not None or e0_hi is None:
        return no(f"||e(0)|| is not proven: {problem}", data, **common)
    if not k0 < ab:
        return no(f"a b = {ab:.6g} does not exceed kappa_P(0) = {k0:.6g} (pattern "
                  f"{{{', '.join(data.worst(0.0))}}})", data, **common,
                  worst_pattern=data.worst(0.0))
    r = e0_up
    if not r < radius:
        whole = ""
        if common.get("radius_rate") is not None:
            whole = (f"law (3) is certified for every start with ||e(0)|| < {radius:.6g}, "
                     f"exponentially at rate >= {common['radius_rate']:.4g}")
            if eps_v > 0:
                Rin = common.get("radius_practical")
                whole += (f"; the regularised law (eps = {eps_v:.3g}) too, up to {Rin:.4g}"
                          if Rin is not None else
                          f"; for the regularised law (eps = {eps_v:.3g}) no practical radius "
                          "is proven on that ball")
            whole = "; " + whole
        return no(f"the start is outside the pattern-certified ball: ||e(0)|| <= {e0_up:.6g} "
                  f">= {radius:.6g} (r_sigma = {rs:.6g}){whole}", data, **common,
                  worst_pattern=data.worst(min(r, rs)))
    rate = data.rate(r, ag, bg)
    if not rate > 0:
        return no(f"the rate at r = {r:.6g} is not proven positive ({rate:.4g})", data,
                  **common)
    R = R_rate = K = None
    if eps_v > 0:
        got = _practical(data, r, ag, bg, eps_v, rate / 2)
        if got is None:
            return no(f"law (3) is certified on the ball r = {r:.6g} (rate {rate:.4g}), but no "
                      f"practical radius is proven for the regularised law at eps = {eps_v:.3g}",
                      data, **common, r=r, rate=rate, worst_pattern=data.worst(r))
        R, R_rate, K = got
    law = (f"law (3) (eps -> 0): ||e(t)|| <= ||e(0)|| exp(-{rate:.4g} t/2)" if R is None else
           f"regularised law (eps = {eps_v:.3g}): ||e(t)|| <= max({R:.4g}, ||e(0)|| "
           f"exp(-{R_rate:.4g} t/2)); law (3) as eps -> 0: rate {rate:.4g}")
    return PatternCertificate(
        holds=True,
        reason=(f"||e(0)|| <= {e0_up:.6g} lies in the pattern-certified ball of radius "
                f"{radius:.6g} (a b = {ab:.6g} > kappa_P = {data.kappa(r):.4g} at r, kappa_P(0) "
                f"= {k0:.4g}, {data.patterns} sliding sets); {law}"),
        attempted=True, patterns=data.patterns, exact_ranks=data.exact_ranks,
        supports_exact=data.supports_exact, r=r, rate=rate, practical_radius=R,
        practical_rate=R_rate, practical_K=K, worst_pattern=data.worst(r),
        mu_verified=data.mu_verified, search_seconds=data.search_seconds, data=data, **base, **common)

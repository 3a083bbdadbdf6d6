"""The sliding-pattern search: every sliding set, its proven constants, and the figures of r.

Part of :mod:`bearingcert.proofs.pattern` (docs/theory.md section 15): :class:`PatternData`
holds the formation's patterns with ``mu_Z`` proven by a verified Cholesky, ``n_Z`` exact
where a figure needs it, and gives ``kappa_P(r)``, ``alpha(r)``, the practical rate of the
regularised law and the leaders' ultimate radius, each a proven bound.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from bearingcert.errors import CasFailure
from bearingcert.proofs.ball import edge_length_bounds, follower_edges
from bearingcert.proofs.pattern.supports import (
    constraint_rows,
    field_constraint_rows,
    field_supports,
    moving_followers,
)
from bearingcert.rigidity.laplacian import bearing_laplacian
from bearingcert.rigidity.verified import (
    UNIT_ROUNDOFF,
    _target_error,
    float_follower_block_error,
    gamma,
)
from bearingcert.rounding import float_down, float_up, sqrt_down, sqrt_up
from bearingcert.model.formation import Formation
from bearingcert.tolerances import PATTERN_MAX_EDGES, PATTERN_PENALTIES

__all__ = ["PATTERN_METHOD", "PatternData", "pattern_data"]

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
    _field_rows: Any = field(default=None, repr=False)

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
        """Exact ``n_Z`` for the given patterns: python-flint row reduction over QQ, or sympy's
        over the targets' algebraic field (under the computer-algebra budget; a failure keeps
        the bound ``n_f`` for those patterns)."""
        if self._field_rows is not None:
            try:
                n = field_supports(self, patterns)
                self.n_upper[patterns] = n
            except CasFailure:
                pass  # the bound n_f stands for them
            self.n_known[patterns] = True
            return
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
            dense = [entries[i * N:(i + 1) * N] for i in range(rank)]
            pivots = [next(c for c in range(N) if dense[i][c] != 0) for i in range(rank)]
            self.n_upper[q] = moving_followers(dense, pivots, self.n_f, p, 0)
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

    def ultimate_radius(self, r: float, a: float, b: float, vtilde: float) -> float:
        """Upper bound of ``rho*(r) = max_Z 2 sqrt(n_Z) vtilde / alpha_Z(r)`` (moving leaders).

        With all leaders moving at ``v``, ``||v|| <= vtilde``, on pattern ``Z``:
        ``D+||e|| <= -(alpha_Z / 2) ||e|| + sqrt(n_Z) vtilde`` (only the followers that move
        in ``N(Z)`` see ``1 (x) v``), so every ball of radius ``>= rho*`` is invariant.

        Parameters
        ----------
        r : float
            The ball radius.
        a, b : float
            The gains.
        vtilde : float
            A proven bound of ``||v||`` on ``[0, inf)``.

        Returns
        -------
        float
            ``inf`` when some ``alpha_Z(r)`` is not proven positive.
        """
        sig = self.sigma_sums(r)
        drift = _dn(a * self.mu_lower / self.yhat(r), 3)

        def values() -> np.ndarray:
            alpha = _dn(drift - _up(self.n_upper / (b * sig), 3), 1)
            with np.errstate(divide="ignore", invalid="ignore"):
                out = _up(2 * np.sqrt(self.n_upper) * (1 + 2 * _U) * vtilde / alpha, 3)
            return np.where(alpha > 0, out, np.inf)

        v = self._refine(values, np.argmax)
        return float(np.max(v))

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
    rows = constraint_rows(formation, index)
    field_rows = None if rows is not None else field_constraint_rows(formation, index)
    supports = rows is not None or field_rows is not None
    n_upper = np.full(P, nf, dtype=np.int64)     # refined lazily where a figure needs it
    n_known = np.full(P, not supports, dtype=bool)
    how = ("exact over QQ" if rows is not None else
           f"exact over {field_rows[1]}" if field_rows is not None else
           f"bounded by n_f = {nf} (no exact field for the targets)")
    return PatternData(
        attempted=True,
        reason=(f"{P} sliding sets examined ({verified} with their own verified mu_Z); n_Z "
                + how),
        patterns=P, masks=masks, mu_lower=mu, penalty=penalty, n_upper=n_upper,
        supports_exact=supports, exact_ranks=True, mu_verified=verified, lambda_lower=lam,
        s_lo=s_lo, s_hi=s_hi, c_hi=c_hi, r_sigma=r_sigma, n_f=nf, m_f=mf, edge_labels=labels,
        search_seconds=time.perf_counter() - t0, dimension=formation.dimension,
        n_known=n_known, _rows=rows or [], _field_rows=field_rows)

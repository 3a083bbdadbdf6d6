"""The regularised law's practical rate with the near-sliding edges' linear gain kept.

Part of :mod:`bearingcert.proofs.pattern` (docs/theory.md section 15.5). The practical version
of section 15.3 drops the compensation of the near-sliding edges ``Z = {k : ||xi_k||^2 < K
eps}``; but near ``xi = 0`` the regularised compensation ``b psitilde^2 xi / (||xi||^2 + eps)``
is a large linear gain. Kept, it is at least ``(b psitilde^2 / (2 (K+1) eps Yhat)) e^T B_ff(Z)
e``, and maximised over ``psitilde`` against the disturbance ``psitilde sqrt(n_f) ||e||`` it
gives, on pattern ``Z`` and with ``h = e^T B_ff(Z) e / ||e||^2 <= K eps W_Z / R^2``,

    rate_Z >= (a / Yhat) env_Z(h) - n_f (K+1) / (b (K Sigma_L + h R^2 / (eps Yhat))),
    env_Z(h) = max(lambda, h, max_t (m_t - t h)),

minimised over ``h``. The function is concave on each affine piece of the envelope, so the
minimum is at the pieces' ends. No value of ``psitilde`` is used.

Examples
--------
>>> from bearingcert.model import load_formation
>>> from bearingcert.proofs.pattern import pattern_data
>>> f = load_formation("square")
>>> d = pattern_data(f, 1 - 2 ** -0.5 - 1e-12)
>>> rate = linear_rate_function(d, 0.7, 10.0, 4.0, 1e-6, 1.0)
>>> round(rate(0.01), 3), round(d.practical_rate(0.7, 0.01, 10.0, 4.0, 1e-6, 1.0), 3)
(1.859, 1.442)
>>> d.practical_rate(0.7, 0.002, 10.0, 4.0, 1e-6, 1.0), round(rate(0.002), 3)
(-inf, 1.081)
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from bearingcert.errors import ArgumentError
from bearingcert.proofs.pattern.search import PatternData, _dn, _up
from bearingcert.rigidity.verified import gamma
from bearingcert.tolerances import PATTERN_PENALTIES

__all__ = ["LinearRate", "linear_rate_function"]


class LinearRate:
    """``R -> `` a proven lower bound of the section 15.5 rate on the annulus ``[R, r]``.

    :meth:`prune` lets a bisection over ``R`` drop the patterns already proven at a radius: a
    pattern whose bound at ``R0`` reaches the target reaches it on every annulus ``[R, r]``
    with ``R >= R0`` (it is a bound on ``[R0, r]``), so later calls evaluate only the others
    and keep the smallest dropped value as a floor. Calls below the last pruning radius are
    refused.

    Parameters
    ----------
    per_pattern : callable
        ``(R, index) -> `` the bounds of the patterns ``index`` at ``R``.
    full : callable
        ``R -> `` the bound of the pattern ``Z = E_f`` (``inf`` where it is excluded).
    patterns : int
        How many patterns ``per_pattern`` knows.
    """

    def __init__(self, per_pattern: Callable[[float, np.ndarray], np.ndarray],
                 full: Callable[[float], float], patterns: int) -> None:
        self._per_pattern, self._full = per_pattern, full
        self._index = np.arange(patterns)
        self._floor = math.inf
        self._pruned_at = 0.0
        self._last: tuple[float, np.ndarray] | None = None

    def __call__(self, R: float) -> float:
        """The bound at ``R``.

        Parameters
        ----------
        R : float
            The inner radius (``> 0``, at least the last pruning radius).

        Returns
        -------
        float
        """
        if R < self._pruned_at:
            raise ArgumentError(f"R = {R} is below the pruning radius {self._pruned_at}")
        v = self._per_pattern(R, self._index)
        self._last = (R, v)
        return min(float(np.min(v)) if v.size else math.inf, self._floor, self._full(R))

    def prune(self, R: float, target: float) -> None:
        """Drop the patterns whose bound at ``R`` is at least ``target``.

        Parameters
        ----------
        R : float
            The radius (later calls must not go below it).
        target : float
            The rate a bisection asks for.
        """
        if self._last is None or self._last[0] != R:
            self(R)
        assert self._last is not None
        v = self._last[1]
        done = v >= target
        if np.any(done):
            self._floor = min(self._floor, float(np.min(v[done])))
        self._index = self._index[~done]
        self._pruned_at = max(self._pruned_at, R)
        self._last = None


def _envelope_pieces(penalty: np.ndarray, lam: float,
                     ts: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pattern, affine pieces ``p - q h`` of ``max(lambda, h, max_t (m_t - t h))`` over
    ``h >= 0``: each piece's start (the first 0; the last piece runs to infinity) and its line.
    Chosen in floats: every line is a valid lower bound everywhere, so any choice is sound (a
    poor one is only weaker)."""
    P = penalty.shape[0]
    p = np.concatenate([penalty, np.full((P, 1), lam), np.zeros((P, 1))], axis=1)
    q = np.concatenate([np.tile(np.asarray(ts, dtype=float), (P, 1)), np.zeros((P, 1)),
                        -np.ones((P, 1))], axis=1)
    J = p.shape[1]
    cuts = [np.zeros(P)]
    for i in range(J):
        for j in range(i + 1, J):
            with np.errstate(divide="ignore", invalid="ignore"):
                h = (p[:, i] - p[:, j]) / (q[:, i] - q[:, j])
            cuts.append(np.where(np.isfinite(h) & (h > 0), h, 0.0))
    pts = np.sort(np.stack(cuts, axis=1), axis=1)
    ends = np.concatenate([pts[:, 1:], 2 * pts[:, -1:] + 1], axis=1)
    mid = 0.5 * (pts + ends)
    best = np.argmax(p[:, :, None] - q[:, :, None] * mid[:, None, :], axis=1)   # (P, pieces)
    # merge neighbours on the same line (one affine piece): at most J pieces remain
    new = np.concatenate([np.ones((P, 1), bool), best[:, 1:] != best[:, :-1]], axis=1)
    width = int(new.sum(axis=1).max())
    order = np.argsort(~new, axis=1, kind="stable")[:, :width]
    keep = np.take_along_axis(new, order, axis=1)
    starts = np.where(keep, np.take_along_axis(pts, order, axis=1), np.inf)
    line = np.take_along_axis(best, order, axis=1)
    line = np.where(keep, line, np.take_along_axis(line, (keep.sum(axis=1) - 1)[:, None], 1))
    return starts, np.take_along_axis(p, line, axis=1), np.take_along_axis(q, line, axis=1)


def linear_rate_function(data: PatternData, r: float, a: float, b: float, eps: float,
                         K: float) -> LinearRate:
    """The section 15.5 rate on the annulus ``R <= ||e|| <= r`` as a function of ``R``.

    Parameters
    ----------
    data : PatternData
        The formation's patterns (their verified penalties ``m_t``).
    r : float
        The outer radius (``<= r_sigma``).
    a, b : float
        The gains (``> 0``).
    eps : float
        The regularisation (``> 0``).
    K : float
        The near-sliding threshold ``||xi_k||^2 < K eps``.

    Returns
    -------
    LinearRate
        ``R -> `` a proven lower bound of the rate (of ``V = ||e||^2 / 2``).
    """
    if not (eps > 0 and a > 0 and b > 0 and K > 0):
        raise ArgumentError(f"the linear-gain bound needs eps, a, b, K > 0 (got {eps}, {a}, "
                            f"{b}, {K})")
    lam, nf = data.lambda_lower, data.n_f
    yh = data.yhat(r)
    scale_dn, scale_up = _dn(a / yh, 1), _up(a / yh, 1)
    w_edge = _up(_up(data.s_hi + _up(data.c_hi * r, 1), 1) ** 2, 1)
    W = _up((data.masks.astype(float) @ w_edge) * (1 + gamma(data.m_f)), 1)
    W_all = _up(float(np.sum(w_edge)) * (1 + gamma(data.m_f)), 1)
    delta = _up(K * eps, 1)
    Ksig = _dn(K * data.sigma_sums(r), 1)
    gain = _dn(1.0 / _up(eps * yh, 1), 1)          # 1 / (eps Yhat), rounded down
    num = _up(nf * (K + 1) / b, 2)
    starts, p0, q0 = _envelope_pieces(data.penalty, lam, PATTERN_PENALTIES)
    ends = np.concatenate([starts[:, 1:], np.full((len(W), 1), np.inf)], axis=1)

    def values(h: np.ndarray, p: np.ndarray, q: np.ndarray, ks: np.ndarray,
               R2: float) -> np.ndarray:
        # (a / Yhat) (p - q h) - n_f (K+1) / (b (K Sigma_L + h R^2 / (eps Yhat))), per end
        line = _dn(p - q * h, 1)                    # q h is exact: q is 0, -1 or 2^k
        drift = _dn(np.where(line >= 0, scale_dn, scale_up) * line, 1)
        den = _dn(ks[:, None] + _dn(_dn(h * R2, 1) * gain, 1), 1)
        with np.errstate(divide="ignore"):
            noise = np.where(den > 0, _up(num / den, 1), np.inf)
        return _dn(drift - noise, 1)

    def per_pattern(R: float, ix: np.ndarray) -> np.ndarray:
        R2 = _dn(R * R, 1)
        hmax = _up(_up(delta * W[ix], 1) / R2, 1)[:, None]
        st, p, q, ks = starts[ix], p0[ix], q0[ix], Ksig[ix]
        lo, hi = np.minimum(st, hmax), np.minimum(ends[ix], hmax)
        piece = np.minimum(values(lo, p, q, ks, R2), values(hi, p, q, ks, R2))
        # a piece that starts beyond the domain [0, hmax] is no part of it
        piece[:, 1:] = np.where(st[:, 1:] < hmax, piece[:, 1:], np.inf)
        return np.min(piece, axis=1)

    def full(R: float) -> float:
        # Z = E_f: e^T B_ff e = e^T B_ff(Z) e >= lambda ||e||^2 and Sigma_L = 0; the bound
        # (a / Yhat) h - n_f (K+1) eps Yhat / (b h R^2) grows with h >= lambda. Or the pattern
        # is excluded on the annulus (15.3 (v)) when delta W_all / lambda < R^2.
        R2 = _dn(R * R, 1)
        if _up(delta * W_all / lam, 2) < R2:
            return math.inf
        return float(_dn(_dn(scale_dn * lam, 1) - _up(num / _dn(_dn(lam * R2, 1) * gain, 1),
                                                      1), 1))

    return LinearRate(per_pattern, full, len(W))

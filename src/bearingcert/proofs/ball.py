"""The compensation-free invariant-ball certificate: a proof for all t >= 0.

Why another certificate. The exponential certificates of the paper's
Theorem 1 (and their corrected and sharpened forms,
:mod:`bearingcert.gains.apriori`) cancel the disturbance with the
compensation term of *every* follower edge. Near ``xi_k = 0`` law (3) drives
``xi_k`` to zero in finite time and it then slides there (seen on the shipped
``square``); on that edge the compensation is lost (it is 0 for law (3), and
``||xi||^2 / (||xi||^2 + eps) ~ 0`` for the regularised law), so the
cancellation is not proven. Those certificates hold on time intervals without
sliding, not for all t, and not for the regularised law that is simulated.

This certificate does not use the compensation at all. For law (3) and for
the regularised law alike, the b-term of edge ``k`` is ``phi_k xi_k`` with
``phi_k >= 0``, and ``(y_k - y*_k)^T xi_k = (||y_k|| + ||y*_k||) ||xi_k||^2 / 2
>= 0``, so it never increases ``V = ||e||^2 / 2``. With
``e^T H~^T xi >= lambda ||e||^2 / (2 Y)`` (``lambda = lambda_min(B_ff)``) and
``||psi_f|| <= sqrt(n_f) psitilde``, on the ball ``||e|| <= r``:

    D+ ||e|| <= -beta(r) ||e|| + sqrt(n_f) (psitilde(t) + vtilde),
    beta(r) = a lambda / (2 Y(r)),   Y(r) = max_{E_f} (||y*_k|| + c_k r).

The ball is invariant when ``||e(0)|| <= r``, ``sigma(r) = min_{E_f}
(||y*_k|| - c_k r) > 0`` (no collision, bearings defined) and
``sqrt(n_f) (sup psitilde + vtilde) < beta(r) r``; Assumption 1 is needed on
the ball for every t. Then for all t >= 0

    ||e(t)|| <= exp(-beta t) ||e(0)|| + sqrt(n_f) int_0^t exp(-beta (t - s)) (psitilde(s) + vtilde) ds,

which tends to 0 when ``psitilde -> 0`` and the leaders are fixed. Every
comparison is made in exact rational arithmetic on proven enclosures (target
edge lengths, ``lambda``, the sups), so the certified figures are themselves
proven. See ``docs/theory.md``, section 9 (b).

Examples
--------
>>> from bearingcert.model import load_formation
>>> from bearingcert.rigidity import analyze_rigidity
>>> f = load_formation("square")
>>> lam = analyze_rigidity(f).lambda_min_lower_bound
>>> c = compensation_free_certificate(f, lam, psitilde_sup=0.1)
>>> c.holds, round(c.radius, 6), round(c.r_min, 3)
(True, 0.707107, 0.072)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from bearingcert.rigidity.verified import target_enclosure
from bearingcert.rounding import FLOAT_MAX_VALUE, float_down, float_up, sqrt_down, sqrt_up
from bearingcert.model.formation import Formation
from bearingcert.types import FloatArray

__all__ = [
    "BallCertificate",
    "BALL_METHOD",
    "follower_edges",
    "edge_length_bounds",
    "start_error_bounds",
    "compensation_free_certificate",
    "minimal_gain",
    "ball_envelope",
]

#: How the certificate is decided, in words (quoted by every report).
BALL_METHOD = ("compensation-free invariant ball, all t >= 0: D+||e|| <= -beta(r) ||e|| + "
               "sqrt(n_f)(psitilde + vtilde) with beta(r) = a lambda / (2 Y(r)); exact rational "
               "arithmetic on proven enclosures of ||y*_k||, lambda_min(B_ff) and the sups")

#: Relative margin by which the radius used exceeds the smallest invariant radius.
_R_MIN_MARGIN = Fraction(1, 10**6)


_SQRT2_LO, _SQRT2_HI = sqrt_down(Fraction(2)), sqrt_up(Fraction(2))


def follower_edges(formation: Formation) -> tuple[np.ndarray, np.ndarray]:
    """The edges with at least one follower (``E_f``) and whether both ends are followers.

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    index : ndarray of int
        Indices of the ``E_f`` edges in ``formation.edges``.
    both : ndarray of bool
        True where both ends are followers (``c_k = sqrt(2)``), False where one
        end is a leader (``c_k = 1``).

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> k, both = follower_edges(load_formation("square"))
    >>> k.tolist(), both.tolist()
    ([1, 2, 3, 4, 5], [False, True, False, False, False])
    """
    e = formation.edges
    nl = formation.n_leaders
    follower_end = e >= nl
    keep = follower_end.any(axis=1)
    return np.flatnonzero(keep), follower_end.all(axis=1)[keep]


def start_error_bounds(formation: Formation, x0: FloatArray | None = None
                       ) -> tuple[Fraction, Fraction | None, str | None]:
    """Proven bounds ``lo <= ||e_f(0)|| <= hi`` of the followers' start error.

    The start is enclosed rigorously (:meth:`Formation.start_enclosure`: the
    spec's exact start, which the simulated float start must match up to one
    rounding; floats given as ``x0`` exactly as given), the targets too
    (:func:`bearingcert.rigidity.verified.target_enclosure`); the bounds are
    exact rational arithmetic on those boxes, square roots rounded outward.

    Parameters
    ----------
    formation : Formation
        The formation.
    x0 : ndarray, shape (n, p), optional
        A start given as floats; default the spec's.

    Returns
    -------
    lo : Fraction
        A lower bound (0 when not proven).
    hi : Fraction or None
        An upper bound, None when the start is not proven.
    problem : str or None
        Why the start may not be used by a proof (then ``hi`` is None).

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> lo, hi, why = start_error_bounds(load_formation("square"))
    >>> float(lo) <= 0.38 ** 0.5 <= float(hi), why
    (True, None)
    """
    start = formation.start_enclosure(x0)
    if start.problem is not None:
        return Fraction(0), None, start.problem
    mid, rad = target_enclosure(formation.targets_exact, formation.targets.shape)
    lo2 = hi2 = Fraction(0)
    for i in range(formation.n_leaders, formation.n):
        for c in range(formation.dimension):
            t_lo, t_hi = mid[i][c] - rad[i], mid[i][c] + rad[i]
            x_lo, x_hi = start.lo[i][c], start.hi[i][c]
            hi2 += max(x_hi - t_lo, t_hi - x_lo) ** 2           # >= |x - x*| on the boxes
            lo2 += max(Fraction(0), x_lo - t_hi, t_lo - x_hi) ** 2  # <= |x - x*|
    return sqrt_down(lo2), sqrt_up(hi2), None


def edge_length_bounds(formation: Formation, index: np.ndarray) -> list[tuple[Fraction, Fraction]]:
    """Proven rational bounds ``lo <= ||y*_k|| <= hi`` of target edge lengths.

    Parameters
    ----------
    formation : Formation
        The formation (its exact targets are enclosed rigorously).
    index : ndarray of int
        The edges.

    Returns
    -------
    list of tuple of Fraction
    """
    mid, rad = target_enclosure(formation.targets_exact, formation.targets.shape)
    out = []
    for k in np.asarray(index).tolist():
        i, j = (int(v) for v in formation.edges[k])
        rho = rad[i] + rad[j]
        lo2 = hi2 = Fraction(0)
        for c in range(formation.dimension):
            d = abs(mid[j][c] - mid[i][c])
            lo2 += max(Fraction(0), d - rho) ** 2
            hi2 += (d + rho) ** 2
        out.append((sqrt_down(lo2), sqrt_up(hi2)))
    return out


@dataclass(frozen=True)
class BallCertificate:
    """The compensation-free invariant-ball certificate of one formation and start.

    Attributes
    ----------
    holds : bool
        True when the proof covers the start: ``||e(0)|| <= r < radius`` with
        the invariance condition at ``r`` (Assumption 1 and ``vtilde`` are
        separate proofs the verdict also needs).
    reason : str
        One sentence with the numbers.
    e0_norm : float
        ``||e(0)||``.
    radius : float
        The geometric limit ``r_sigma = min_{E_f} ||y*_k|| / c_k`` (a proven
        lower bound): no larger start can be certified this way.
    r_min : float or None
        The smallest invariant radius (the disturbance's ball), or None when
        no radius below ``radius`` is invariant.
    r : float or None
        The radius of the ball used (``max(||e(0)||, r_min)``), when it holds.
    beta : float or None
        The proven decay rate ``a lambda / (2 Y(r))`` (lower bound).
    sigma, Y : float or None
        ``sigma(r)`` (lower bound) and ``Y(r)`` (upper bound).
    disturbance : float
        ``sqrt(n_f) (sup psitilde + vtilde)`` (upper bound).
    psitilde_sup : float
        Proven upper bound of ``psitilde`` on ``[0, inf)``.
    vtilde : float
        Proven upper bound of ``||v||`` on ``[0, inf)`` (0 for fixed leaders).
    n_f, m_f : int
        Followers and edges with a follower.
    method : str
        How it was decided.
    e0_lower, e0_upper : float
        Proven bounds of ``||e(0)||`` over the followers, from rigorous
        enclosures of the exact start and targets (:func:`start_error_bounds`);
        ``e0_upper`` is nan when the start is not proven.
    """

    holds: bool
    reason: str
    e0_norm: float
    radius: float
    r_min: float | None
    r: float | None
    beta: float | None
    sigma: float | None
    Y: float | None
    disturbance: float
    psitilde_sup: float
    vtilde: float
    n_f: int
    m_f: int
    method: str = BALL_METHOD
    e0_lower: float = 0.0
    e0_upper: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """Return the certificate as JSON-ready data.

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def compensation_free_certificate(
    formation: Formation,
    lambda_lower: float | None,
    *,
    psitilde_sup: float | None,
    vtilde: float | None = 0.0,
    a: float | None = None,
    x0: FloatArray | None = None,
) -> BallCertificate:
    """Decide the compensation-free invariant-ball certificate.

    Parameters
    ----------
    formation : Formation
        The formation.
    lambda_lower : float or None
        A *proven* lower bound of ``lambda_min(B_ff)`` (None or <= 0: no proof).
    psitilde_sup : float or None
        A proven upper bound of ``psitilde`` on ``[0, inf)`` (None: not proven).
    vtilde : float or None
        A proven upper bound of ``||v(t)||`` on ``[0, inf)``; 0 for fixed
        leaders; None: not proven.
    a : float, optional
        The gain ``a``; default the spec's.
    x0 : ndarray, shape (n, p), optional
        Initial positions; default the spec's.

    Returns
    -------
    BallCertificate
    """
    a_gain = float(formation.gains[0] if a is None else a)
    x_init = formation.initial if x0 is None else np.asarray(x0, dtype=float)
    nf = formation.n_followers
    e0 = float(np.linalg.norm(x_init - formation.targets))
    index, both = follower_edges(formation)
    mf = int(index.size)
    # ||e(0)|| from rigorous enclosures of the start and of the targets (never from floats
    # taken as the exact start): the start the proof covers is the spec's exact one
    e0_lo, e0_hi, start_problem = start_error_bounds(formation, x0)
    base = dict(e0_norm=e0, n_f=nf, m_f=mf, psitilde_sup=math.nan if psitilde_sup is None
                else float(psitilde_sup), vtilde=math.nan if vtilde is None else float(vtilde),
                e0_lower=float_down(e0_lo), e0_upper=math.nan if e0_hi is None else float_up(e0_hi))

    def no(reason: str, radius: float = math.nan, **extra: Any) -> BallCertificate:
        fields = dict(r_min=None, r=None, beta=None, sigma=None, Y=None,
                      disturbance=math.nan)
        fields.update(extra)
        return BallCertificate(holds=False, reason=reason, radius=radius, **base, **fields)

    if mf == 0:
        return no("no sensing edge has a follower: the followers are not controlled")
    lengths = edge_length_bounds(formation, index)
    c_hi = [(_SQRT2_HI if b else Fraction(1)) for b in both.tolist()]
    # largest r with sigma(r) > 0, rounded down: min lo_k / c_hi_k
    r_sigma = min(lo / c for (lo, _), c in zip(lengths, c_hi))
    radius = float_down(r_sigma)
    if start_problem is not None or e0_hi is None:
        return no(f"||e(0)|| is not proven: {start_problem}", radius)
    if lambda_lower is None or not (lambda_lower > 0):
        return no("no proven lower bound of lambda_min(B_ff) > 0", radius)
    if psitilde_sup is None or not math.isfinite(psitilde_sup):
        return no("sup psitilde(t) over [0, inf) is not proven", radius)
    if vtilde is None or not math.isfinite(vtilde):
        return no("sup ||v(t)|| over [0, inf) is not proven", radius)
    lam = Fraction(float(lambda_lower))
    dist = sqrt_up(Fraction(nf)) * (Fraction(float(psitilde_sup)) + Fraction(float(vtilde)))
    ag = Fraction(a_gain)

    def Y(r: Fraction) -> Fraction:
        return max(hi + c * r for (_, hi), c in zip(lengths, c_hi))

    def sigma(r: Fraction) -> Fraction:
        return min(lo - c * r for (lo, _), c in zip(lengths, c_hi))

    def margin(r: Fraction) -> Fraction:  # beta(r) r - disturbance, a lower bound
        return ag * lam * r / (2 * Y(r)) - dist

    # beta(r) r is increasing in r: find the smallest invariant radius by bisection
    if margin(r_sigma) <= 0:
        return no(f"no invariant ball: even at the geometric limit r = {radius:.6g} the decay "
                  f"a lambda r / (2 Y(r)) = {float_down(margin(r_sigma) + dist):.4g} does not exceed "
                  f"the disturbance sqrt(n_f)(sup psitilde + vtilde) = {float_up(dist):.4g}",
                  radius, disturbance=float_up(dist))
    if dist == 0:  # no disturbance: every ball inside the geometric limit is invariant
        r_min = Fraction(0)
    else:
        lo, hi = Fraction(0), r_sigma
        for _ in range(60):
            mid = (lo + hi) / 2
            if margin(mid) > 0:
                hi = mid
            else:
                lo = mid
            if hi <= FLOAT_MAX_VALUE:  # keep the numbers small (outward: lo stays out, hi in)
                lo, hi = Fraction(float_down(lo)), Fraction(float_up(hi))
        r_min = hi
    r_min_f = float_up(r_min)
    if e0_hi >= r_sigma:
        return no(f"the start is too far for the invariant ball: ||e(0)|| = {e0:.6g} >= the "
                  f"geometric limit min ||y*_k|| / c_k = {radius:.6g}", radius, r_min=r_min_f,
                  disturbance=float_up(dist))
    r = max(e0_hi, r_min * (1 + _R_MIN_MARGIN))
    if r == 0:  # a start on the target with no disturbance: any ball inside the limit
        r = r_sigma / 2
    if not (r < r_sigma and sigma(r) > 0 and margin(r) > 0):
        return no(f"the smallest invariant ball, r = {float_up(r):.6g}, reaches the geometric "
                  f"limit {radius:.6g}", radius, r_min=r_min_f, disturbance=float_up(dist))
    beta = ag * lam / (2 * Y(r))
    return BallCertificate(
        holds=True,
        reason=(f"||e(0)|| = {e0:.6g} lies in the invariant ball of radius r = {float_up(r):.6g} "
                f"(geometric limit {radius:.6g}, smallest invariant radius {r_min_f:.4g}); "
                f"decay rate beta = {float_down(beta):.6g}"),
        radius=radius, r_min=r_min_f, r=float_up(r), beta=float_down(beta), sigma=float_down(sigma(r)),
        Y=float_up(Y(r)), disturbance=float_up(dist), **base)


def minimal_gain(formation: Formation, lambda_lower: float | None, *,
                 psitilde_sup: float | None, vtilde: float | None = 0.0) -> float:
    """The smallest gain ``a`` for which an invariant ball exists (any ``b >= 0``).

    The ball is invariant at ``r`` when ``a lambda r / (2 Y(r)) > d`` with
    ``d = sqrt(n_f)(sup psitilde + vtilde)``; ``r / Y(r)`` grows with ``r``, so
    the weakest requirement is at the geometric limit: every
    ``a > 2 d Y(r_sigma) / (lambda r_sigma)`` works (for a start with
    ``||e(0)|| < r_sigma``). Rounded up.

    Parameters
    ----------
    formation : Formation
        The formation.
    lambda_lower : float or None
        A proven lower bound of ``lambda_min(B_ff)``.
    psitilde_sup : float or None
        A proven bound of ``psitilde`` on ``[0, inf)``.
    vtilde : float or None
        A proven bound of ``||v||`` on ``[0, inf)`` (0 for fixed leaders).

    Returns
    -------
    float
        ``inf`` without the proven inputs or an edge with a follower.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> round(minimal_gain(load_formation("square"), 1 - 2**-0.5, psitilde_sup=0.1), 3)
    2.897
    """
    index, both = follower_edges(formation)
    if (index.size == 0 or lambda_lower is None or not lambda_lower > 0 or psitilde_sup is None
            or vtilde is None or not (math.isfinite(psitilde_sup) and math.isfinite(vtilde))):
        return math.inf
    lengths = edge_length_bounds(formation, index)
    c_hi = [(_SQRT2_HI if b else Fraction(1)) for b in both.tolist()]
    r_sigma = min(lo / c for (lo, _), c in zip(lengths, c_hi))
    Y = max(hi + c * r_sigma for (_, hi), c in zip(lengths, c_hi))
    dist = sqrt_up(Fraction(formation.n_followers)) * (Fraction(float(psitilde_sup))
                                                        + Fraction(float(vtilde)))
    return float_up(2 * dist * Y / (Fraction(float(lambda_lower)) * r_sigma))


def ball_envelope(t: FloatArray, e0: float, beta: float, disturbance: FloatArray | float,
                  ) -> FloatArray:
    """The certificate's bound ``exp(-beta t) e0 + int_0^t exp(-beta (t-s)) d(s) ds`` on a grid.

    ``d(s) = sqrt(n_f)(psitilde(s) + vtilde)`` given on the grid; the integral
    is evaluated interval by interval with the larger endpoint value of ``d``
    (an upper bound when ``d`` is monotone on each interval, which the
    callers' bounds are; used to corroborate, never to decide a proof).

    Parameters
    ----------
    t : ndarray, shape (T,)
        Increasing times, ``t[0] = 0``.
    e0 : float
        ``||e(0)||``.
    beta : float
        The decay rate.
    disturbance : ndarray, shape (T,), or float
        ``d(t)`` on the grid.

    Returns
    -------
    ndarray, shape (T,)

    Examples
    --------
    >>> t = np.linspace(0, 2, 5)
    >>> bool(np.allclose(ball_envelope(t, 1.0, 0.5, 0.0), np.exp(-0.5 * t)))
    True
    """
    t = np.asarray(t, dtype=float)
    d = np.broadcast_to(np.asarray(disturbance, dtype=float), t.shape)
    out = np.empty_like(t)
    out[0] = e0
    for k in range(1, t.size):
        h = t[k] - t[k - 1]
        decay = math.exp(-beta * h)
        gain = (1 - decay) / beta if beta > 0 else h
        out[k] = decay * out[k - 1] + max(d[k], d[k - 1]) * gain
    return out

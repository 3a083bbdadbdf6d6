"""The sliding-pattern certificate of one start (part of :mod:`bearingcert.proofs.pattern`).

:func:`pattern_certificate` decides the spec's start from the formation's patterns
(:mod:`bearingcert.proofs.pattern.search`): the certified radius, the rate, the regularised
law's practical radius, and for moving leaders the ultimate radius the ball must hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearingcert.proofs.ball import start_error_bounds
from bearingcert.proofs.pattern.linear import linear_rate_function
from bearingcert.proofs.pattern.search import _U, PATTERN_METHOD, PatternData, _up, pattern_data
from bearingcert.rounding import float_up
from bearingcert.model.formation import Formation
from bearingcert.tolerances import PATTERN_PRACTICAL_K
from bearingcert.types import PracticalBound

__all__ = ["PatternCertificate", "pattern_certificate"]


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
    practical_method : {"dropped", "linear"} or None
        The bound that proved ``practical_radius``: docs/theory.md 15.3 (the near-sliding
        edges' compensation dropped) or 15.5 (their linear gain ``b psitilde^2 / eps`` kept).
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
    radius_practical_method : {"dropped", "linear"} or None
        The bound that proved ``radius_practical``.
    vtilde : float
        Moving leaders: the proven ``sup ||v||`` used (0 for fixed leaders).
    ultimate_radius : float or None
        Moving leaders: the invariant, attracting radius ``rho*`` (the regularised law's when
        ``eps > 0``); the envelope is ``rho* + (||e(0)|| - rho*)_+ exp(-rate t / 2)``.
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
    radius_practical_method: PracticalBound | None = None
    practical_method: PracticalBound | None = None
    vtilde: float = 0.0
    ultimate_radius: float | None = None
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
            ``max(R, rho* + (e0 - rho*)_+ exp(-rate t / 2))`` (``R = 0`` for law (3),
            ``rho* = 0`` for fixed leaders).
        """
        t = np.asarray(t, dtype=float)
        if not self.holds:
            return np.full_like(t, np.nan)
        rate = self.practical_rate if self.practical_radius is not None else self.rate
        R = self.practical_radius or 0.0
        U = self.ultimate_radius or 0.0
        return np.maximum(R, U + max(e0 - U, 0.0) * np.exp(-float(rate) * t / 2))


#: How a reason names the bound that proved a practical radius.
_BOUND_NAMES = {"dropped": "bound 15.3", "linear": "bound 15.5, the linear gain near xi = 0"}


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
               target: float) -> tuple[float, float, float, PracticalBound] | None:
    """Smallest ``R`` (with its K and bound) whose annulus rate is at least ``target``.

    Both bounds of the regularised law are tried for every K (docs/theory.md 15.3, the
    near-sliding compensation dropped, and 15.5, its linear gain kept); each is sound, so the
    smallest ``R`` either proves wins. None when neither proves one.
    """
    best = None
    for K in PATTERN_PRACTICAL_K:
        for bound, rate in (("dropped", data.practical_rate_function(r, a, b, eps, K)),
                            ("linear", linear_rate_function(data, r, a, b, eps, K))):
            if not rate(r) >= target:
                continue
            lo, hi = 0.0, r
            prune = getattr(rate, "prune", None)
            for _ in range(48):  # relative width 2^-48 of r
                mid = 0.5 * (lo + hi)
                if mid > 0 and rate(mid) >= target:
                    hi = mid
                else:
                    lo = mid
                    if prune is not None and mid > 0:
                        prune(mid, target)  # every later R is above mid
            if best is None or hi < best[0]:
                best = (hi, rate(hi), float(K), bound)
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
    vtilde: float | None = 0.0,
    e0_upper: float | None = None,
) -> PatternCertificate:
    """Decide the sliding-pattern certificate for the spec's start.

    Moving leaders (all at one velocity ``v``): the ball must also hold the ultimate radius
    ``rho*(r)`` of :meth:`PatternData.ultimate_radius` (docs/theory.md section 15.4).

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
    vtilde : float or None
        Moving leaders: a proven bound of ``||v||`` on ``[0, inf)`` (None: not proven).
    e0_upper : float, optional
        A proven upper bound of the error at the certificate's initial time, used instead
        of the start's: the validated transient passes ``||e(T)||`` from its enclosure at
        ``T`` (the certificate is time-invariant: it uses no value of ``psitilde``).

    Returns
    -------
    PatternCertificate

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("square")
    >>> c = pattern_certificate(f, 1 - 2 ** -0.5 - 1e-12)
    >>> c.holds, round(c.kappa0, 3), round(c.radius, 4)
    (True, 0.707, 0.7071)
    """
    ag = float(formation.gains[0] if a is None else a)
    bg = float(formation.gains[1] if b is None else b)
    eps_v = float(formation.simulation.regularization if eps is None else eps)
    ab = ag * bg
    if e0_upper is not None:
        e0_hi, problem = e0_upper, (None if math.isfinite(e0_upper) and e0_upper >= 0
                                    else f"the bound {e0_upper} is not finite")
    else:
        _, e0_hi, problem = start_error_bounds(formation, x0)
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

    moving = formation.moving_leaders
    vt = 0.0
    if moving:
        if vtilde is None or not math.isfinite(vtilde):
            return no("not attempted: sup ||v(t)|| over [0, inf) is not proven", None)
        vt = float(vtilde)
        base["vtilde"] = vt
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
    if radius > 0 and not moving:
        # every start inside the certified ball: the rate and practical radius at its edge
        r_in = radius * (1 - 2.0**-30)
        rr = data.rate(r_in, ag, bg)
        if rr > 0:
            common["radius_rate"] = rr
            if eps_v > 0:
                got_in = _practical(data, r_in, ag, bg, eps_v, rr / 2)
                if got_in is not None:
                    common["radius_practical"] = got_in[0]
                    common["radius_practical_method"] = got_in[3]
    if problem is not None or e0_hi is None:
        return no(f"||e(0)|| is not proven: {problem}", data, **common)
    if not k0 < ab:
        return no(f"a b = {ab:.6g} does not exceed kappa_P(0) = {k0:.6g} (pattern "
                  f"{{{', '.join(data.worst(0.0))}}})", data, **common,
                  worst_pattern=data.worst(0.0))
    r = e0_up
    U = None
    if moving and r < radius:
        # the smallest ball r >= ||e(0)|| with r >= rho*(r) (rho* grows with r: iterate up)
        for _ in range(60):
            U = data.ultimate_radius(r, ag, bg, vt)
            if not U > r:
                break
            r = U * (1 + 2.0**-40)
            if not r < radius:
                break
        if U is None or not U <= r < radius:
            return no(f"moving leaders: no pattern-certified ball holds the leaders' ultimate "
                      f"radius (rho* = {U:.4g} at r = {min(r, radius):.4g}, sup ||v|| <= "
                      f"{vt:.4g}; certified radius {radius:.6g})", data,
                      **{**common, "radius_rate": None, "radius_practical": None,
                         "radius_practical_method": None})
    if not r < radius:
        whole = ""
        if common.get("radius_rate") is not None:
            whole = (f"law (3) is certified for every start with ||e(0)|| < {radius:.6g}, "
                     f"exponentially at rate >= {common['radius_rate']:.4g}")
            if eps_v > 0:
                Rin = common.get("radius_practical")
                whole += (f"; the regularised law (eps = {eps_v:.3g}) too, up to {Rin:.4g} "
                          f"({_BOUND_NAMES[common['radius_practical_method']]})"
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
    R = R_rate = K = how = None
    if eps_v > 0:
        got = _practical(data, r, ag, bg, eps_v, rate / 2)
        if got is None:
            return no(f"law (3) is certified on the ball r = {r:.6g} (rate {rate:.4g}), but no "
                      f"practical radius is proven for the regularised law at eps = {eps_v:.3g}",
                      data, **common, r=r, rate=rate, worst_pattern=data.worst(r))
        R, R_rate, K, how = got
        if moving:
            # the annulus: D+||e|| <= -(alpha_eps / 2) ||e|| + sqrt(n_f) vtilde
            U = float(_up(2 * math.sqrt(data.n_f) * (1 + 2 * _U) * vt / R_rate, 3))
            if not U <= r:
                return no(f"law (3) is certified on the ball r = {r:.6g} (rate {rate:.4g}), but "
                          f"for the regularised law the leaders' ultimate radius {U:.4g} "
                          f"exceeds the ball", data, **common, r=r, rate=rate,
                          worst_pattern=data.worst(r))
    law = (f"law (3) (eps -> 0): ||e(t)|| <= ||e(0)|| exp(-{rate:.4g} t/2)" if R is None else
           f"regularised law (eps = {eps_v:.3g}, {_BOUND_NAMES[how]}): ||e(t)|| <= max("
           f"{R:.4g}, ||e(0)|| exp(-{R_rate:.4g} t/2)); law (3) as eps -> 0: rate {rate:.4g}")
    if moving:
        law = (f"moving leaders (sup ||v|| <= {vt:.4g}): ||e(t)|| <= max({R or 0:.4g}, {U:.4g} + "
               f"(||e(0)|| - {U:.4g})_+ exp(-{(R_rate if R is not None else rate):.4g} t/2))")
        common["radius_rate"] = common["radius_practical"] = None
        common["radius_practical_method"] = None
    return PatternCertificate(
        holds=True,
        reason=(f"||e(0)|| <= {e0_up:.6g} lies in the pattern-certified ball of radius "
                f"{radius:.6g} (a b = {ab:.6g} > kappa_P = {data.kappa(r):.4g} at r, kappa_P(0) "
                f"= {k0:.4g}, {data.patterns} sliding sets); {law}"),
        attempted=True, patterns=data.patterns, exact_ranks=data.exact_ranks,
        supports_exact=data.supports_exact, r=r, rate=rate, practical_radius=R,
        practical_rate=R_rate, practical_K=K, practical_method=how, worst_pattern=data.worst(r),
        ultimate_radius=U, mu_verified=data.mu_verified, search_seconds=data.search_seconds,
        data=data, **base, **common)

"""The paper-style conditions at a radius, proven in exact rational arithmetic, and the certified radius."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any


from bearingcert.errors import ArgumentError
from bearingcert.rounding import float_down, float_up, sqrt_down
from bearingcert.types import AprioriCondition


from bearingcert.gains.apriori.edges import (
    B_ZERO_REASON,
    BallEdgeData,
    _check_condition_name,
    _check_theorem,
    _fmt,
    kappa_apriori,
)

__all__ = [
    "ConditionAtRadius",
    "CertifiedRadius",
    "check_condition",
    "certified_radius",
    "minimal_ball_radius",
]


# Bisection steps of the float root (a float interval halves 64 times from [0, r_sigma]:
# more steps than needed to reach adjacent floats).
_BISECTION_STEPS = 200
# Relative shrink factors tried when the float root does not verify (closest first).
_SHRINK = tuple(2.0**-k for k in (52, 48, 44, 40, 36, 32, 28, 24, 20, 16, 12, 8))


# --------------------------------------------------------------------------- proofs at a radius


@dataclass(frozen=True)
class ConditionAtRadius:
    """An a-priori condition decided at one radius, in exact rational arithmetic.

    Attributes
    ----------
    condition : str
        ``"paper"`` or ``"sharpened"``.
    theorem : int
        1 (fixed leaders) or 2 (moving leaders).
    r : float
        The ball radius (taken exactly).
    holds : bool
        True when proved: ``sigma(r) > 0``, ``kappa(r) < a b`` and, for
        Theorem 2, ``rho(r) <= r`` (the set fits in the ball).
    kappa_holds : bool
        True when ``sigma(r) > 0`` and ``kappa(r) < a b`` are proved.
    set_fits : bool or None
        Theorem 2: True when ``rho(r) <= r`` is proved (None for Theorem 1).
    kappa : float
        Upper bound of ``kappa(r)`` (``inf`` when ``sigma(r) <= 0``).
    ab : float
        ``a b``.
    sigma, Y, Sbar : float
        Lower bound of ``sigma(r)``, upper bounds of ``Y(r)`` and ``Sbar(r)``.
    rate : float
        Lower bound of the rate of ``V`` (``-inf`` when ``sigma(r) <= 0``).
    set_radius : float or None
        Upper bound of Theorem 2's set radius (None for Theorem 1).
    offset : float or None
        Theorem 2: upper bound of ``c = b m_f sigma vtilde^2`` in
        ``dV/dt <= -rate V + c`` (None for Theorem 1).
    reason : str
        One sentence with the numbers.
    """

    condition: str
    theorem: int
    r: float
    holds: bool
    kappa_holds: bool
    set_fits: bool | None
    kappa: float
    ab: float
    sigma: float
    Y: float
    Sbar: float
    rate: float
    set_radius: float | None
    offset: float | None
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """Return the check as JSON-ready data.

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def check_condition(
    data: BallEdgeData,
    r: float,
    a: float,
    b: float,
    lambda_min: float,
    *,
    condition: AprioriCondition = "sharpened",
    theorem: int = 1,
    vtilde: float = 0.0,
) -> ConditionAtRadius:
    """Decide an a-priori condition at radius ``r`` rigorously (exact rationals).

    Every quantity is bounded on the safe side: ``sigma(r)`` from below
    (target lengths' lower bounds, ``sqrt(2)`` from above), ``Y(r)`` and
    ``Sbar(r)`` from above, ``lambda`` is taken as given (pass a proven
    lower bound). The same lower bound of ``sigma`` is used as the Young
    weight, so the condition, the rate and Theorem 2's set radius are
    consistent.

    Parameters
    ----------
    data : BallEdgeData
        The invariant-ball data.
    r : float
        The ball radius (``>= 0``).
    a, b : float
        The gains.
    lambda_min : float
        A lower bound of ``lambda_min(B_ff)``.
    condition : {"paper", "sharpened"}
        Which condition.
    theorem : {1, 2}
        Fixed (1) or moving (2) leaders.
    vtilde : float
        Theorem 2: an upper bound of ``||v||`` on ``[0, inf)``.

    Returns
    -------
    ConditionAtRadius

    Examples
    --------
    >>> from bearingcert.gains.apriori.edges import ball_edge_data
    >>> import numpy as np
    >>> d = ball_edge_data(np.array([[0, 0], [1, 0], [0.5, 3 ** 0.5 / 2]]),
    ...                    np.array([[0, 1], [0, 2], [1, 2]]), 2)
    >>> c = check_condition(d, 0.5, 10.0, 2.0, 0.5)  # kappa = 1.5 / (2 * 0.5 * 0.5) = 3 < 20
    >>> c.holds, round(c.kappa, 9)
    (True, 3.0)
    """
    _check_condition_name(condition)
    _check_theorem(theorem)
    if not (r >= 0 and math.isfinite(r)):
        raise ArgumentError(f"r must be finite and >= 0, got {r}")
    R = Fraction(float(r))
    A, B = Fraction(float(a)), Fraction(float(b))
    lam = Fraction(float(lambda_min)) if lambda_min > 0 else Fraction(0)
    ab = A * B
    nf, mf, n = data.n_followers, data.m_f, data.n
    name = "sharpened" if condition == "sharpened" else "corrected paper"
    th = f"Theorem {theorem}"

    def out(holds, kappa, sig, Y, Sb, rate, rho, offset, reason, kappa_holds=False, fits=None):
        return ConditionAtRadius(condition, theorem, float(r), bool(holds), bool(kappa_holds),
                                 fits, kappa, float_down(ab), sig, Y, Sb, rate, rho, offset, reason)

    if mf == 0:
        return out(False, math.inf, -math.inf, math.inf, math.inf, -math.inf, None, None,
                   "no edge has a follower: the followers are not controlled")
    sig = data.sigma_lower(R)
    Y = data.Y_upper(R)
    Sb = data.Sbar_upper(R)
    sig_f, Y_f, Sb_f = float_down(sig), float_up(Y), float_up(Sb)
    if sig <= 0:
        return out(False, math.inf, sig_f, Y_f, Sb_f, -math.inf, None, None,
                   f"sigma(r) = min ||y*_k|| - c_k r <= 0 at r = {_fmt(float(r))}: the ball "
                   f"allows collisions")
    if lam <= 0:
        return out(False, math.inf, sig_f, Y_f, Sb_f, -math.inf, None, None,
                   "lambda_min(B_ff) <= 0: Assumption 3 fails")
    if B <= 0:
        return out(False, math.inf, sig_f, Y_f, Sb_f, -math.inf, None, None,
                   f"{th}, {name} condition at r = {_fmt(float(r), 6)}: {B_ZERO_REASON}")
    factor = 1 if theorem == 1 else 2
    if condition == "paper":
        kappa = factor * 2 * n * n * Sb / (mf * sig * lam)
        weight = Fraction(n) / (B * mf * sig)
        first = A * lam / (2 * n * Sb)
        root_lo = sqrt_down(Fraction(n))
    else:
        kappa = factor * nf * Y / (mf * sig * lam)
        weight = Fraction(nf) / (B * mf * sig)
        first = A * lam / Y
        root_lo = sqrt_down(Fraction(nf))
    rate = first - weight - (weight / 2 if theorem == 2 else 0)
    holds = kappa_holds = kappa < ab
    rho = offset = fits = None
    parts = [(f"{th}, {name} condition at r = {_fmt(float(r), 6)}: a·b = {_fmt(float(ab))} "
              f"{'>' if holds else '<='} kappa = {_fmt(float_up(kappa))} (sigma = {_fmt(sig_f)}, "
              f"Y = {_fmt(Y_f)}, Sbar = {_fmt(Sb_f)})")]
    if theorem == 2:
        V = Fraction(float(vtilde)) if math.isfinite(vtilde) else None
        if V is None or vtilde < 0:
            holds = fits = False
            parts.append("vtilde is not a proven finite bound")
        else:
            rho_q = 2 * B * mf * sig * V / root_lo
            rho, offset = float_up(rho_q), float_up(B * mf * sig * V * V)
            fits = rho_q <= R
            parts.append(f"set radius rho = {_fmt(rho)} {'<=' if fits else '>'} r")
            holds = holds and fits
    return out(holds, float_up(kappa), sig_f, Y_f, Sb_f, float_down(rate), rho, offset,
               "; ".join(parts), kappa_holds, fits)


# --------------------------------------------------------------------------- radii


@dataclass(frozen=True)
class CertifiedRadius:
    """The certified radius ``r*`` of one condition: every ``||e(0)|| < r*`` is certified.

    Attributes
    ----------
    condition : str
        ``"paper"`` or ``"sharpened"``.
    theorem : int
        1 or 2.
    radius : float
        The verified radius: the condition is proved at ``radius`` (0 when
        no ball is certified).
    radius_float : float
        The float root of ``kappa(r) = a b`` (0 when none).
    verified : bool
        True when ``radius`` was proved (exact rationals); False when no
        radius could be (then ``radius = 0``).
    kappa_at_zero : float
        ``kappa(0)`` (floats).
    min_radius : float
        Theorem 2: the smallest ball that holds the set (proved ``rho(r) <=
        r``); 0 for Theorem 1.
    reason : str
        One sentence.
    """

    condition: str
    theorem: int
    radius: float
    radius_float: float
    verified: bool
    kappa_at_zero: float
    min_radius: float
    reason: str

    def to_dict(self) -> dict[str, Any]:
        """Return the radius as JSON-ready data.

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _bisect(g, lo: float, hi: float) -> float:
    """The float where an increasing ``g`` changes sign, from ``g(lo) < 0 <= g(hi)``."""
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        if g(mid) < 0:
            lo = mid
        else:
            hi = mid
    return lo


def minimal_ball_radius(data: BallEdgeData, b: float, vtilde: float, *,
                        condition: AprioriCondition = "sharpened") -> float | None:
    """Return the smallest ``r`` with Theorem 2's set inside the ball, ``rho(r) <= r`` (proved).

    ``rho(r) = 2 b m_f sigma(r) vtilde / sqrt(n_f)`` decreases in ``r``, so the
    admissible radii are ``[r_v, r_sigma)`` with ``r_v`` the fixed point; the
    returned radius is a float just above it at which ``rho(r) <= r`` is
    proved in exact rationals.

    Parameters
    ----------
    data : BallEdgeData
        The invariant-ball data.
    b : float
        The compensation gain.
    vtilde : float
        A proven bound of ``||v||`` on ``[0, inf)``.
    condition : {"paper", "sharpened"}
        ``sqrt(n)`` (paper) or ``sqrt(n_f)`` (sharpened) in ``rho``.

    Returns
    -------
    float or None
        None when no radius below ``r_sigma`` works (not proved).

    Examples
    --------
    >>> from bearingcert.gains.apriori.edges import ball_edge_data
    >>> import numpy as np
    >>> d = ball_edge_data(np.array([[0, 0], [1, 0], [0.5, 3 ** 0.5 / 2]]),
    ...                    np.array([[0, 1], [0, 2], [1, 2]]), 2)
    >>> r = minimal_ball_radius(d, 1.0, 0.1)  # r = 0.4 (1 - r): r_v = 2/7
    >>> 2 / 7 <= r < 2 / 7 * (1 + 1e-12)
    True
    """
    _check_condition_name(condition)
    if not (vtilde >= 0 and math.isfinite(vtilde)) or data.m_f == 0:
        return None
    root = math.sqrt(data.n if condition == "paper" else data.n_followers)
    K = 2.0 * b * data.m_f * vtilde / root
    if K == 0:
        return 0.0
    rs = data.r_sigma
    r0 = _bisect(lambda r: r - K * data.sigma(r), 0.0, rs)
    root_lo = sqrt_down(Fraction(data.n if condition == "paper" else data.n_followers))
    B, V = Fraction(float(b)), Fraction(float(vtilde))
    for eps in (0.0, *_SHRINK):
        r = r0 * (1 + eps) if r0 > 0 else eps
        r = math.nextafter(r, math.inf)
        R = Fraction(r)
        sig = data.sigma_lower(R)
        if sig > 0 and 2 * B * data.m_f * sig * V / root_lo <= R:
            return r
    return None


def certified_radius(
    data: BallEdgeData,
    a: float,
    b: float,
    lambda_min: float,
    *,
    condition: AprioriCondition = "sharpened",
    theorem: int = 1,
    vtilde: float = 0.0,
) -> CertifiedRadius:
    """Return the certified radius ``r*`` of a condition: the largest verified ``r`` below the root.

    ``kappa(r)`` increases in ``r`` (``Y``, ``Sbar`` up, ``sigma`` down) and
    tends to infinity at ``r_sigma``; the float root of ``kappa(r) = a b`` is
    found by bisection and the condition is then proved at it (or, if the
    enclosures do not allow, at slightly smaller radii). A proof at ``r``
    covers every smaller radius (monotonicity), so every start with
    ``||e(0)|| < r*`` is certified. For Theorem 2 the set must fit in the
    ball: ``r*`` is reported only when ``rho(r*) <= r*`` is proved too.

    Parameters
    ----------
    data : BallEdgeData
        The invariant-ball data.
    a, b : float
        The gains.
    lambda_min : float
        A (proven) lower bound of ``lambda_min(B_ff)``.
    condition : {"paper", "sharpened"}
        Which condition.
    theorem : {1, 2}
        Fixed (1) or moving (2) leaders.
    vtilde : float
        Theorem 2: a proven bound of ``||v||`` on ``[0, inf)``.

    Returns
    -------
    CertifiedRadius

    Examples
    --------
    >>> from bearingcert.gains.apriori.edges import ball_edge_data
    >>> import numpy as np
    >>> d = ball_edge_data(np.array([[0, 0], [1, 0], [0.5, 3 ** 0.5 / 2]]),
    ...                    np.array([[0, 1], [0, 2], [1, 2]]), 2)
    >>> rad = certified_radius(d, 10.0, 2.0, 0.5)  # (1 + r) / (1 - r) = 20: r* = 19/21
    >>> rad.verified, abs(rad.radius - 19 / 21) < 1e-12
    (True, True)
    """
    _check_condition_name(condition)
    _check_theorem(theorem)
    ab = float(a) * float(b)
    k0 = kappa_apriori(data, 0.0, lambda_min, condition=condition, theorem=theorem)
    label = "sharpened" if condition == "sharpened" else "corrected paper"

    def none(reason: str, root: float = 0.0, rmin: float = 0.0) -> CertifiedRadius:
        return CertifiedRadius(condition, theorem, 0.0, root, False, k0, rmin, reason)

    if data.m_f == 0:
        return none("no edge has a follower")
    if not float(b) > 0:
        return none(f"the {label} condition is {B_ZERO_REASON}")
    if not lambda_min > 0:
        return none("lambda_min(B_ff) <= 0 (or no lower bound): no condition can hold")
    if theorem == 2 and not (math.isfinite(vtilde) and vtilde >= 0):
        return none("vtilde (sup ||v|| on [0, inf)) is not a proven finite bound")
    if not k0 < ab:
        return none(f"the {label} condition fails even at r = 0: kappa(0) = {_fmt(k0)} >= "
                    f"a·b = {_fmt(ab)}")
    rs = data.r_sigma
    root = _bisect(lambda r: kappa_apriori(data, r, lambda_min, condition=condition,
                                           theorem=theorem) - ab, 0.0, rs)
    rmin = 0.0
    if theorem == 2:
        found = minimal_ball_radius(data, b, vtilde, condition=condition)
        if found is None:
            return none(f"Theorem 2's set does not fit in any ball below r_sigma = {_fmt(rs)}",
                        root)
        rmin = found
    verified = None
    for eps in (0.0, *_SHRINK):
        r = root * (1 - eps)
        chk = check_condition(data, r, a, b, lambda_min, condition=condition, theorem=theorem,
                              vtilde=vtilde)
        if chk.kappa_holds:
            verified = r
            break
    if verified is None:
        return none(f"the {label} condition could not be proved near its float root "
                    f"r = {_fmt(root, 6)}", root, rmin)
    if theorem == 2 and not chk.holds:
        return none(f"Theorem 2: the condition holds up to r = {_fmt(verified, 6)}, but the "
                    f"set needs r >= {_fmt(rmin, 6)} (rho(r*) = {_fmt(chk.set_radius)} > r*)",
                    root, rmin)
    extra = (f"; the set fits from r = {_fmt(rmin, 6)} on" if theorem == 2 else "")
    return CertifiedRadius(condition, theorem, verified, root, True, k0, rmin,
                           f"{label} condition proved at r* = {_fmt(verified, 7)} (float root "
                           f"{_fmt(root, 10)}){extra}: every ||e(0)|| < r* meets it "
                           "(conditional: it assumes no bearing error is ever exactly 0; law "
                           "(3) slides, so not a proof)")

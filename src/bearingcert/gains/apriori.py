"""A-priori certificates: the paper-style invariant ball (docs/theory.md, sections 6-7).

Theorems 1 and 2 need Assumptions 2 and 4 along the whole trajectory. On the
ball ``||e(t)|| <= r`` they are implied by data alone (``E_f`` = edges with
a follower, ``c_k = sqrt(2)`` between two followers, ``1`` next to a leader):

* ``||y_k|| >= sigma(r) = min_{E_f} (||y*_k|| - c_k r)`` (must be ``> 0``);
* ``||y_k|| <= Y(r) = max_{E_f} (||y*_k|| + c_k r)``;
* ``S(t) <= Sbar(r) = S* + r / sqrt(n)``.

Redoing (13)-(16) on ``E_f`` (``m_f = |E_f|``, ``n_f`` followers) gives
``dV/dt <= -(a lambda / Y - n_f / (b m_f sigma)) V`` and two sufficient
conditions, both increasing in ``r``:

* paper, corrected: ``a b > kappa_P(r) = 2 n^2 Sbar(r) / (m_f sigma(r) lambda)``
  (Theorem 2: twice that; set radius ``2 b m_f sigma vtilde / sqrt(n)``);
* sharpened: ``a b > kappa_S(r) = n_f Y(r) / (m_f sigma(r) lambda)``, rate
  ``atilde(r) = a lambda / Y(r) - n_f / (b m_f sigma(r))`` (Theorem 2:
  ``a b > 2 kappa_S(r)``, rate ``atilde - n_f / (2 b m_f sigma)``, set
  radius ``rho(r) = 2 b m_f sigma(r) vtilde / sqrt(n_f)``).

First exit: if ``||e(0)|| <= r``, the condition holds at ``r`` (and, for
moving leaders, ``rho(r) <= r``) and Assumption 1 holds on the ball for all
``t``, the ball is invariant and ``||e(t)|| <= ||e(0)|| exp(-atilde t / 2)``
(fixed leaders). The **certified radius** ``r*`` solves ``kappa(r*) = a b``.
It is found by bisection in floats and then *verified*: ``kappa(r) < a b``
is proved in exact rational arithmetic on proven enclosures (target edge
lengths from the exact targets, ``S*``, rational bounds of ``sqrt(2)``,
``sqrt(n)``, ``sqrt(n_f)``, the rigorous lower bound of ``lambda``), and the
reported ``r*`` is the verified figure (slightly below the float root).

Scope (docs/theory.md, section 9a): the proof is for law (3), on time
intervals where no ``xi_k`` on ``E_f`` is exactly 0 (law (3) is
discontinuous there and can slide); it is not a proof for the regularised
law that is simulated.

Examples
--------
>>> import numpy as np
>>> data = ball_edge_data(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]),
...                       np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]]), 2)
>>> data.m_f, data.n_followers
(5, 2)
>>> rad = certified_radius(data, 20.0, 2.0, 1 - 2 ** -0.5, condition="sharpened")
>>> round(rad.radius, 6), rad.verified
(0.657101, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any
from weakref import WeakKeyDictionary

import numpy as np

from bearingcert.errors import ArgumentError, SpecError
from bearingcert.rigidity.verified import target_enclosure
from bearingcert.rounding import float_down, float_up, sqrt_down, sqrt_up
from bearingcert.types import APRIORI_CONDITIONS, AprioriCondition, FloatArray
from bearingcert.formatting import number

__all__ = [
    "APRIORI_METHOD",
    "LAW_COVERED",
    "B_ZERO_REASON",
    "BallEdgeData",
    "ConditionAtRadius",
    "CertifiedRadius",
    "AprioriCertificate",
    "ball_edge_data",
    "kappa_apriori",
    "rate_apriori",
    "set_radius",
    "check_condition",
    "certified_radius",
    "minimal_ball_radius",
    "apriori_certificate",
]

#: How the a-priori certificate is decided (quoted in reports).
APRIORI_METHOD = (
    "invariant ball (docs/theory.md sections 6-7): "
    "Assumptions 2 and 4 bounded by ||e|| <= r (sigma(r), Y(r), Sbar(r) on E_f); kappa(r) < a b "
    "proved in exact rational arithmetic on proven enclosures (exact targets, rational bounds of "
    "the square roots, the rigorous lower bound of lambda_min(B_ff)); r* by float bisection, "
    "then verified; Assumption 1 and vtilde proved for all t >= 0 on compactified time")
#: The law the a-priori certificate covers.
LAW_COVERED = ("law (3) exactly (eps = 0), on time intervals with no xi_k = 0 on E_f "
               "(docs/theory.md 9a); the simulated law is the regularised one")

# Bisection steps of the float root (a float interval halves 64 times from [0, r_sigma]:
# more steps than needed to reach adjacent floats).
_BISECTION_STEPS = 200
# Relative shrink factors tried when the float root does not verify (closest first).
_SHRINK = tuple(2.0**-k for k in (52, 48, 44, 40, 36, 32, 28, 24, 20, 16, 12, 8))

# per-formation caches of the all-time proofs (analyze_gains runs twice under certify)
_A1_CACHE: WeakKeyDictionary = WeakKeyDictionary()
_VT_CACHE: WeakKeyDictionary = WeakKeyDictionary()


# --------------------------------------------------------------------------- rational helpers



#: Why the paper-style conditions say nothing about ``b = 0`` (the plain law).
B_ZERO_REASON = ("not applicable: the paper's conditions (8)/(18) and the paper-style radii "
                 "need b > 0 (they cancel the disturbance with the b-term); with b = 0 only "
                 "the compensation-free invariant ball can certify the start")


def _fmt(v: float | None, digits: int = 4) -> str:
    return number(v, digits, missing="—")


def _check_condition_name(condition: str) -> None:
    if condition not in APRIORI_CONDITIONS:
        raise ArgumentError(f"condition must be one of {', '.join(APRIORI_CONDITIONS)}, "
                            f"got {condition!r}")


def _check_theorem(theorem: int) -> None:
    if theorem not in (1, 2):
        raise ArgumentError(f"theorem must be 1 or 2, got {theorem}")


# --------------------------------------------------------------------------- edge data


@dataclass(frozen=True)
class BallEdgeData:
    """The data of the invariant ball: follower edges, target lengths, ``S*``.

    Attributes
    ----------
    n, n_followers, m, m_f : int
        Robots, followers, edges, edges with at least one follower (``E_f``).
    edges : tuple of (int, int)
        The ``E_f`` edges (internal indices, leaders first).
    both_followers : tuple of bool
        Per ``E_f`` edge: both ends followers (``c_k = sqrt(2)``), else ``c_k = 1``.
    lengths : tuple of float
        ``||y*_k||`` on ``E_f`` (floats, for the bisection).
    length_bounds : tuple of (Fraction, Fraction)
        Proven rational bounds ``lo <= ||y*_k|| <= hi``.
    S_star : float
        The scale of ``x*`` (all robots, centroid).
    S_star_bounds : (Fraction, Fraction)
        Proven bounds of ``S*``.
    """

    n: int
    n_followers: int
    m: int
    m_f: int
    edges: tuple[tuple[int, int], ...]
    both_followers: tuple[bool, ...]
    lengths: tuple[float, ...]
    length_bounds: tuple[tuple[Fraction, Fraction], ...]
    S_star: float
    S_star_bounds: tuple[Fraction, Fraction]

    @property
    def c(self) -> FloatArray:
        """``c_k`` per ``E_f`` edge (``sqrt(2)`` or 1)."""
        return np.where(np.array(self.both_followers, dtype=bool), math.sqrt(2.0), 1.0)

    @property
    def r_sigma(self) -> float:
        """``min_{E_f} ||y*_k|| / c_k``: ``sigma(r) > 0`` exactly for ``r`` below it (float)."""
        if not self.m_f:
            return 0.0
        return float(np.min(np.asarray(self.lengths) / self.c))

    def sigma(self, r: float) -> float:
        """``sigma(r) = min_{E_f} (||y*_k|| - c_k r)`` in floats.

        Parameters
        ----------
        r : float
            The ball radius.

        Returns
        -------
        float
        """
        return float(np.min(np.asarray(self.lengths) - self.c * r)) if self.m_f else -math.inf

    def Y(self, r: float) -> float:
        """``Y(r) = max_{E_f} (||y*_k|| + c_k r)`` in floats.

        Parameters
        ----------
        r : float
            The ball radius.

        Returns
        -------
        float
        """
        return float(np.max(np.asarray(self.lengths) + self.c * r)) if self.m_f else math.inf

    def Sbar(self, r: float) -> float:
        """``Sbar(r) = S* + r / sqrt(n)`` in floats.

        Parameters
        ----------
        r : float
            The ball radius.

        Returns
        -------
        float
        """
        return self.S_star + r / math.sqrt(self.n)

    def sigma_lower(self, r: float | Fraction) -> Fraction:
        """A proven lower bound of ``sigma(r)`` (exact rational; ``r`` taken exactly).

        Parameters
        ----------
        r : float or Fraction
            The ball radius.

        Returns
        -------
        Fraction
        """
        R = Fraction(r)
        return min(lo - (_SQRT2[1] if both else 1) * R
                   for (lo, _), both in zip(self.length_bounds, self.both_followers))

    def Y_upper(self, r: float | Fraction) -> Fraction:
        """A proven upper bound of ``Y(r)`` (exact rational).

        Parameters
        ----------
        r : float or Fraction
            The ball radius.

        Returns
        -------
        Fraction
        """
        R = Fraction(r)
        return max(hi + (_SQRT2[1] if both else 1) * R
                   for (_, hi), both in zip(self.length_bounds, self.both_followers))

    def Sbar_upper(self, r: float | Fraction) -> Fraction:
        """A proven upper bound of ``Sbar(r)`` (exact rational).

        Parameters
        ----------
        r : float or Fraction
            The ball radius.

        Returns
        -------
        Fraction
        """
        return self.S_star_bounds[1] + Fraction(r) / sqrt_down(Fraction(self.n))

    def to_dict(self) -> dict[str, Any]:
        """Return the data as JSON-ready values (floats; bounds rounded outward).

        Returns
        -------
        dict
        """
        return {"n": self.n, "n_f": self.n_followers, "m": self.m, "m_f": self.m_f,
                "follower_follower_edges": int(sum(self.both_followers)),
                "min_length": min(self.lengths) if self.lengths else None,
                "max_length": max(self.lengths) if self.lengths else None,
                "S_star": self.S_star, "r_sigma": self.r_sigma}


_SQRT2 = (sqrt_down(Fraction(2)), sqrt_up(Fraction(2)))


def ball_edge_data(
    targets: FloatArray,
    edges: np.ndarray,
    n_leaders: int,
    *,
    targets_exact: Any = None,
) -> BallEdgeData:
    """Collect the invariant-ball data of a formation: ``E_f``, ``c_k``, ``||y*_k||``, ``S*``.

    Leader-leader edges are excluded (their ``xi`` is 0 for ever, so they
    add nothing to the compensation in (16)).

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        Target positions (leaders first).
    edges : ndarray, shape (m, 2)
        Edges as internal indices.
    n_leaders : int
        Number of leaders (robots ``0 .. n_leaders-1``).
    targets_exact : sympy.Matrix, optional
        The exact targets; enclosed rigorously. Default: the floats, taken as exact.

    Returns
    -------
    BallEdgeData

    Examples
    --------
    >>> import numpy as np
    >>> d = ball_edge_data(np.array([[0, 0], [1, 0], [0.5, 0.75]]),
    ...                    np.array([[0, 1], [0, 2], [1, 2]]), 2)
    >>> d.m, d.m_f, d.both_followers
    (3, 2, (False, False))
    """
    X = np.asarray(targets, dtype=float)
    E = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    n, p = X.shape
    nl = int(n_leaders)
    if targets_exact is None:
        mid, rad = target_enclosure(X, (n, p))
    else:
        mid, rad = target_enclosure(targets_exact, (n, p))
    keep, both, lengths, bounds = [], [], [], []
    for i, j in E.tolist():
        if i < nl and j < nl:
            continue
        keep.append((int(i), int(j)))
        both.append(bool(i >= nl and j >= nl))
        rho = rad[i] + rad[j]
        lo2 = hi2 = Fraction(0)
        for c in range(p):
            d = abs(mid[j][c] - mid[i][c])
            lo2 += max(Fraction(0), d - rho) ** 2
            hi2 += (d + rho) ** 2
        bounds.append((sqrt_down(lo2), sqrt_up(hi2)))
        lengths.append(float(np.linalg.norm(X[j] - X[i])))
    # S* = ||Pi x*|| / sqrt(n) is 1/sqrt(n)-Lipschitz in x*: S*(mid) +- ||x* - mid|| / sqrt(n)
    cen = [sum(mid[i][c] for i in range(n)) / n for c in range(p)]
    s2 = sum((mid[i][c] - cen[c]) ** 2 for i in range(n) for c in range(p)) / n
    dev2 = sum(p * rad[i] ** 2 for i in range(n)) / n
    s_lo = max(Fraction(0), sqrt_down(s2) - sqrt_up(dev2))
    s_hi = sqrt_up(s2) + sqrt_up(dev2)
    S = float(np.sqrt(((X - X.mean(axis=0)) ** 2).sum() / n))
    return BallEdgeData(n=n, n_followers=n - nl, m=int(E.shape[0]), m_f=len(keep),
                        edges=tuple(keep), both_followers=tuple(both), lengths=tuple(lengths),
                        length_bounds=tuple(bounds), S_star=S, S_star_bounds=(s_lo, s_hi))


# --------------------------------------------------------------------------- closed forms


def kappa_apriori(data: BallEdgeData, r: float, lambda_min: float, *,
                  condition: AprioriCondition = "sharpened", theorem: int = 1) -> float:
    """Return ``kappa(r)`` of the paper's corrected or the sharpened condition (floats).

    Theorem 1: ``2 n^2 Sbar(r) / (m_f sigma(r) lambda)`` (paper) or
    ``n_f Y(r) / (m_f sigma(r) lambda)`` (sharpened); Theorem 2: twice that.

    Parameters
    ----------
    data : BallEdgeData
        The invariant-ball data.
    r : float
        The ball radius.
    lambda_min : float
        ``lambda_min(B_ff)`` or a lower bound.
    condition : {"paper", "sharpened"}
        Which condition.
    theorem : {1, 2}
        Fixed (1) or moving (2) leaders.

    Returns
    -------
    float
        ``inf`` when ``sigma(r) <= 0`` or ``lambda_min <= 0``.

    Examples
    --------
    >>> import numpy as np
    >>> d = ball_edge_data(np.array([[0, 0], [1, 0], [0.5, 3 ** 0.5 / 2]]),
    ...                    np.array([[0, 1], [0, 2], [1, 2]]), 2)
    >>> round(kappa_apriori(d, 0.0, 0.5), 12)  # n_f Y / (m_f sigma lambda) = 1 / (2 * 0.5)
    1.0
    """
    _check_condition_name(condition)
    _check_theorem(theorem)
    sig = data.sigma(r)
    if not (sig > 0 and lambda_min > 0 and data.m_f > 0):
        return math.inf
    factor = 1.0 if theorem == 1 else 2.0
    if condition == "paper":
        # divided one factor at a time: a product of tiny numbers must not underflow to 0
        return factor * 2.0 * data.n**2 * data.Sbar(r) / data.m_f / sig / lambda_min
    return factor * data.n_followers * data.Y(r) / data.m_f / sig / lambda_min


def rate_apriori(data: BallEdgeData, r: float, a: float, b: float, lambda_min: float, *,
                 condition: AprioriCondition = "sharpened", theorem: int = 1) -> float:
    """Return the decay rate of ``V = ||e||^2 / 2`` on the ball of radius ``r`` (floats).

    Sharpened: ``atilde = a lambda / Y - n_f / (b m_f sigma)``; paper:
    ``a lambda / (2 n Sbar) - n / (b m_f sigma)``; Theorem 2 subtracts
    ``n_f / (2 b m_f sigma)`` (paper: ``n / (2 b m_f sigma)``) for the
    leaders' motion.

    Parameters
    ----------
    data : BallEdgeData
        The invariant-ball data.
    r : float
        The ball radius.
    a, b : float
        The gains.
    lambda_min : float
        ``lambda_min(B_ff)`` or a lower bound.
    condition : {"paper", "sharpened"}
        Which condition.
    theorem : {1, 2}
        Fixed (1) or moving (2) leaders.

    Returns
    -------
    float
        ``-inf`` when ``sigma(r) <= 0`` or ``b <= 0``.

    Examples
    --------
    >>> import numpy as np
    >>> d = ball_edge_data(np.array([[0, 0], [1, 0], [0.5, 3 ** 0.5 / 2]]),
    ...                    np.array([[0, 1], [0, 2], [1, 2]]), 2)
    >>> round(rate_apriori(d, 0.0, 10.0, 2.0, 0.5), 12)  # 10 * 0.5 / 1 - 1 / (2 * 2)
    4.75
    """
    _check_condition_name(condition)
    _check_theorem(theorem)
    sig = data.sigma(r)
    if not (sig > 0 and b > 0 and data.m_f > 0):
        return -math.inf
    w = (data.n if condition == "paper" else data.n_followers) / (b * data.m_f * sig)
    first = (a * lambda_min / (2 * data.n * data.Sbar(r)) if condition == "paper"
             else a * lambda_min / data.Y(r))
    return first - w - (w / 2 if theorem == 2 else 0.0)


def set_radius(data: BallEdgeData, r: float, b: float, vtilde: float, *,
               condition: AprioriCondition = "sharpened") -> float:
    """Return Theorem 2's set radius ``2 b m_f sigma(r) vtilde / sqrt(n_f)`` (paper: ``sqrt(n)``).

    Parameters
    ----------
    data : BallEdgeData
        The invariant-ball data.
    r : float
        The ball radius (``sigma = sigma(r)``).
    b : float
        The compensation gain.
    vtilde : float
        Bound of ``||v(t)||`` on ``[0, inf)``.
    condition : {"paper", "sharpened"}
        Which condition.

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> d = ball_edge_data(np.array([[0, 0], [1, 0], [0.5, 3 ** 0.5 / 2]]),
    ...                    np.array([[0, 1], [0, 2], [1, 2]]), 2)
    >>> round(set_radius(d, 0.0, 2.0, 0.1), 12)  # 2 * 2 * 2 * 1 * 0.1 / 1
    0.8
    """
    _check_condition_name(condition)
    root = math.sqrt(data.n if condition == "paper" else data.n_followers)
    return 2.0 * b * data.m_f * max(data.sigma(r), 0.0) * vtilde / root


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
                           f"{_fmt(root, 10)}){extra}: every ||e(0)|| < r* is certified")


# --------------------------------------------------------------------------- the certificate


@dataclass(frozen=True)
class AprioriCertificate:
    """The a-priori (invariant-ball) certificate of a formation's start and gains.

    Attributes
    ----------
    name : str
        Formation name.
    theorem : int
        1 (fixed leaders) or 2 (moving leaders).
    a, b : float
        The gains.
    lambda_min : float
        The ``lambda`` used (a proven lower bound when ``lambda_rigorous``).
    lambda_rigorous : bool
        True when ``lambda_min`` is proven.
    lambda_method : str
        Where ``lambda`` came from.
    data : BallEdgeData
        ``E_f``, ``m_f``, ``n_f``, target lengths, ``S*``.
    e0_norm : float
        ``||x(0) - x*(0)||`` over the followers (leaders have ``e = 0``).
    e0_upper : float
        A proven upper bound of it (the exact targets enclosed).
    leaders_at_targets : bool
        True when every leader starts at its target (``e_l = 0``).
    paper, sharpened : CertifiedRadius
        The certified radii.
    at_start_paper, at_start_sharpened : ConditionAtRadius
        The conditions at the radius the start needs (``||e(0)||``; for
        moving leaders at least the smallest ball that holds the set).
    certified_by : str or None
        ``"sharpened"`` (preferred) or ``"paper"`` when that condition is
        proved at the start's radius (with a proven ``lambda`` and, for moving
        leaders, a proven ``vtilde``); None otherwise.
    assumption1 : AllTimeBound or None
        Assumption 1 for all ``t >= 0`` on a ball of radius ``>= `` the
        start's (``assumption1.radius``; the largest certified radius when that
        is larger and the proof there succeeds).
    assumption1_certified_ball : AllTimeBound or None
        Assumption 1 on a ball containing the largest certified ball (None
        when not checked).
    vtilde : AllTimeSupNorm or None
        ``sup ||v||`` on ``[0, inf)`` (None for fixed leaders).
    reason : str
        One sentence: why certified or not.
    method : str
        How (:data:`APRIORI_METHOD`).
    law : str
        The law covered (:data:`LAW_COVERED`).
    """

    name: str
    theorem: int
    a: float
    b: float
    lambda_min: float
    lambda_rigorous: bool
    lambda_method: str
    data: BallEdgeData
    e0_norm: float
    e0_upper: float
    leaders_at_targets: bool
    paper: CertifiedRadius
    sharpened: CertifiedRadius
    at_start_paper: ConditionAtRadius
    at_start_sharpened: ConditionAtRadius
    certified_by: str | None
    assumption1: Any
    assumption1_certified_ball: Any
    vtilde: Any
    reason: str
    method: str = APRIORI_METHOD
    law: str = LAW_COVERED

    @property
    def at_start(self) -> ConditionAtRadius:
        """The condition that certifies the start (sharpened when none does)."""
        return self.at_start_paper if self.certified_by == "paper" else self.at_start_sharpened

    @property
    def assumption1_all_time(self) -> bool | None:
        """Assumption 1 on the start's ball for all ``t >= 0``: True, False or None."""
        return None if self.assumption1 is None else self.assumption1.holds

    @property
    def certified(self) -> bool:
        """True when a proof covers the start: a condition and Assumption 1 for all t."""
        return self.certified_by is not None and self.assumption1_all_time is True

    def envelope(self, t) -> FloatArray:
        """Return the proven bound of ``||e(t)||`` for the start (law (3); see ``law``).

        Fixed leaders: ``e0 exp(-rate t / 2)``; moving leaders:
        ``sqrt(e0^2 exp(-rate t) + (2 c / rate)(1 - exp(-rate t)))`` with ``c =
        b m_f sigma vtilde^2``. Only meaningful when ``certified_by`` is set.

        Parameters
        ----------
        t : float or ndarray
            Times ``>= 0``.

        Returns
        -------
        ndarray
        """
        t = np.asarray(t, dtype=float)
        at = self.at_start
        rate = at.rate
        if not (rate > 0):
            return np.full(t.shape, math.nan)
        if self.theorem == 1:
            return self.e0_upper * np.exp(-rate * t / 2)
        decay = np.exp(-rate * t)
        c = at.offset or 0.0
        return np.sqrt(self.e0_upper * self.e0_upper * decay + (2 * c / rate) * (1 - decay))

    def envelope_dict(self) -> dict[str, Any] | None:
        """Return the envelope's parameters (None when no condition certifies the start).

        Returns
        -------
        dict or None
        """
        if self.certified_by is None:
            return None
        at = self.at_start
        if self.theorem == 1:
            return {"formula": "||e(t)|| <= e0 exp(-rate t / 2)", "e0": self.e0_upper,
                    "rate": at.rate}
        c = at.offset or 0.0
        return {"formula": "||e(t)||^2 <= e0^2 exp(-rate t) + (2 c / rate) (1 - exp(-rate t))",
                "e0": self.e0_upper, "rate": at.rate, "c": c,
                "ultimate_radius": math.sqrt(2 * c / at.rate) if at.rate > 0 else math.inf,
                "set_radius": at.set_radius}

    def to_dict(self) -> dict[str, Any]:
        """Return the certificate as JSON-ready data.

        Returns
        -------
        dict
            At least ``e0_norm``, ``radius_paper``, ``radius_sharpened``,
            ``certified_by``, ``assumption1_all_time``, ``assumption1_reason``,
            ``sigma``, ``Y``, ``Sbar``, ``rate``, ``method``.
        """
        at = self.at_start
        a1 = self.assumption1
        a1b = self.assumption1_certified_ball
        vt = self.vtilde
        return {
            "theorem": self.theorem, "law": self.law, "method": self.method,
            "certified": self.certified, "certified_by": self.certified_by,
            "reason": self.reason,
            "e0_norm": self.e0_norm, "e0_upper": self.e0_upper,
            "leaders_at_targets": self.leaders_at_targets,
            "radius_paper": self.paper.radius, "radius_sharpened": self.sharpened.radius,
            "radius_used": at.r,
            "sigma": at.sigma, "Y": at.Y, "Sbar": at.Sbar, "rate": at.rate,
            "kappa": at.kappa, "ab": at.ab,
            "set_radius": at.set_radius,
            "envelope": self.envelope_dict(),
            "assumption1_all_time": self.assumption1_all_time,
            "assumption1_reason": None if a1 is None else a1.reason,
            "assumption1_radius": None if a1 is None else a1.radius,
            "assumption1": None if a1 is None else a1.to_dict(),
            "assumption1_certified_ball": None if a1b is None else a1b.to_dict(),
            "vtilde": None if vt is None else vt.value,
            "vtilde_proven": None if vt is None else vt.proven,
            "vtilde_reason": None if vt is None else vt.reason,
            "vtilde_record": None if vt is None else vt.to_dict(),
            "lambda_min": self.lambda_min, "lambda_rigorous": self.lambda_rigorous,
            "lambda_method": self.lambda_method,
            "n": self.data.n, "n_f": self.data.n_followers, "m": self.data.m,
            "m_f": self.data.m_f, "S_star": self.data.S_star, "r_sigma": self.data.r_sigma,
            "conditions": {
                "paper": {**self.paper.to_dict(), "at_start": self.at_start_paper.to_dict()},
                "sharpened": {**self.sharpened.to_dict(),
                              "at_start": self.at_start_sharpened.to_dict()},
            },
        }


def _assumption1(formation, radius: float):
    from bearingcert.proofs.start import follower_psi_rows, proof_budget_of, target_boxes
    from bearingcert.proofs.quadrature import leader_displacement_enclosure
    from bearingcert.spec.formation import leader_displacement
    from bearingcert.proofs.alltime import verify_psi_bound_all_time

    cache = _A1_CACHE.setdefault(formation, {})
    if radius in cache:
        return cache[radius]
    dyn, ids = follower_psi_rows(formation)
    disp = leader_displacement(formation) if formation.moving_leaders else ()
    enclose = leader_displacement_enclosure(formation) if disp is None else None
    res = verify_psi_bound_all_time(dyn, formation.bound, target_boxes(formation), radius,
                                    ids=ids, labels=list(formation.follower_ids),
                                    displacement=disp, enclose_displacement=enclose,
                                    max_evaluations=proof_budget_of(formation))
    cache[radius] = res
    return res


def _vtilde(formation):
    from bearingcert.proofs.sups import sup_norm_all_time

    if formation not in _VT_CACHE:
        _VT_CACHE[formation] = sup_norm_all_time(formation.leader_velocity)
    return _VT_CACHE[formation]


def _e0_bounds(formation) -> tuple[float, float, str | None]:
    """``||e(0)||`` over the followers (nearest float), a proven upper bound, and why not.

    The bound is taken from rigorous enclosures of the exact start and targets
    (:func:`bearingcert.proofs.ball.start_error_bounds`); when the start cannot be
    used by a proof, the float value stands in for the bound and the reason is
    returned (a blocker of the certificate).
    """
    from bearingcert.proofs.ball import start_error_bounds

    nl = formation.n_leaders
    x0 = formation.initial
    e0 = float(np.linalg.norm(x0[nl:] - formation.targets[nl:]))
    _, hi, problem = start_error_bounds(formation)
    if hi is None:
        return e0, e0, problem
    return e0, float_up(hi), None


def _leaders_at_targets(formation) -> bool:
    nl = formation.n_leaders
    return bool(np.array_equal(formation.initial[:nl], formation.targets[:nl]))


def apriori_certificate(
    formation,
    *,
    lambda_min: float,
    lambda_rigorous: bool = True,
    lambda_method: str = "given",
    assumption1: bool = True,
) -> AprioriCertificate:
    """Decide the a-priori certificate of a formation's start with the spec's gains.

    The certified radii of both conditions (verified), the conditions at the
    radius the start needs (``r = ||e(0)||``, an upper bound of it; for moving
    leaders ``max(||e(0)||, r_v)`` with ``r_v`` the smallest ball holding
    Theorem 2's set), Assumption 1 on that ball for every ``t >= 0`` and, for
    moving leaders, ``vtilde`` on ``[0, inf)``. ``certified_by`` prefers the
    sharpened condition.

    Parameters
    ----------
    formation : Formation
        A loaded formation.
    lambda_min : float
        ``lambda_min(B_ff)``: its rigorous lower bound for a proof.
    lambda_rigorous : bool
        Whether ``lambda_min`` is proven (else nothing is certified).
    lambda_method : str
        Where ``lambda_min`` came from (stated in the report).
    assumption1 : bool
        Prove Assumption 1 for all t (default); False skips it (``None``).

    Returns
    -------
    AprioriCertificate

    Raises
    ------
    SpecError
        If the spec's gains are not finite with ``a > 0`` and ``b >= 0``. With
        ``b = 0`` (the plain law) the paper-style conditions are reported as not
        applicable (:data:`B_ZERO_REASON`), never proven.

    Examples
    --------
    >>> from bearingcert.spec import load_formation
    >>> c = apriori_certificate(load_formation("square"), lambda_min=1 - 2 ** -0.5)
    >>> c.certified_by, round(c.sharpened.radius, 4), round(c.paper.radius, 4)
    ('sharpened', 0.6571, 0.3637)
    >>> c.assumption1_all_time, c.certified
    (True, True)
    """
    a, b = (float(v) for v in formation.gains)
    if not (a > 0 and b >= 0 and math.isfinite(a) and math.isfinite(b)):
        raise SpecError(f"the a-priori certificate needs finite gains a > 0 and b >= 0, got "
                        f"a = {a}, b = {b}", field="gains")
    lam = float(lambda_min)
    theorem = 2 if formation.moving_leaders else 1
    data = ball_edge_data(formation.targets, formation.edges, formation.n_leaders,
                          targets_exact=formation.targets_exact)
    e0, e0_hi, start_problem = _e0_bounds(formation)
    at_targets = _leaders_at_targets(formation)
    vt_rec = _vtilde(formation) if theorem == 2 else None
    vt = 0.0 if vt_rec is None else (vt_rec.value if vt_rec.proven else math.inf)

    radii, at_start = {}, {}
    for cond in APRIORI_CONDITIONS:
        radii[cond] = certified_radius(data, a, b, lam, condition=cond, theorem=theorem,
                                       vtilde=vt)
        r_use = e0_hi
        if theorem == 2 and math.isfinite(vt):
            rmin = minimal_ball_radius(data, b, vt, condition=cond)
            r_use = max(e0_hi, rmin if rmin is not None else data.r_sigma)
        at_start[cond] = check_condition(data, r_use, a, b, lam, condition=cond,
                                         theorem=theorem, vtilde=vt)

    blockers = []
    if not b > 0:
        blockers.append("b = 0 (the plain law): the paper-style conditions are "
                        + B_ZERO_REASON)
    if not lam > 0:
        blockers.append("lambda_min(B_ff) <= 0: the target formation is not unique "
                        "(Assumption 3 fails)")
    elif not lambda_rigorous:
        blockers.append(f"lambda_min(B_ff) = {_fmt(lam, 6)} is not a proven bound "
                        f"({lambda_method})")
    if not at_targets:
        blockers.append("a leader does not start at its target (e_l(0) != 0)")
    if start_problem is not None:
        blockers.append(f"||e(0)|| is not proven: {start_problem}")
    if theorem == 2 and not math.isfinite(vt):
        blockers.append("vtilde on [0, inf) is not proven: " + (vt_rec.reason if vt_rec
                                                                 else "no velocity"))
    certified_by = None
    if not blockers:
        for cond in ("sharpened", "paper"):
            if at_start[cond].holds:
                certified_by = cond
                break

    a1 = a1_ball = None
    if assumption1:
        r_start = (at_start[certified_by] if certified_by else at_start["sharpened"]).r
        r_ball = max(radii["paper"].radius, radii["sharpened"].radius)
        r_check = max(r_start, r_ball)
        first = _assumption1(formation, r_check)
        if first.holds is True or r_check == r_start:
            a1 = first
        else:
            a1 = _assumption1(formation, r_start)
        # the certified ball's check: ``first`` when it was run there, or when it proved a
        # larger ball
        a1_ball = first if (r_ball >= r_start or first.holds is True) else None

    sh, pa = radii["sharpened"], radii["paper"]
    radii_txt = (f"r* = {_fmt(sh.radius, 6)} (sharpened), {_fmt(pa.radius, 6)} "
                 f"(corrected paper)")
    if certified_by:
        at = at_start[certified_by]
        label = "sharpened" if certified_by == "sharpened" else "corrected paper"
        reason = (f"certified a priori by the {label} condition: ||e(0)|| = {_fmt(e0, 6)}, "
                  f"{radii_txt}; at r = {_fmt(at.r, 6)} a·b = {_fmt(at.ab)} > kappa = "
                  f"{_fmt(at.kappa)}, rate {_fmt(at.rate)}")
        if a1 is not None and a1.holds is not True:
            reason += (f"; but Assumption 1 for all t is "
                       f"{'refuted' if a1.holds is False else 'not proved'}: {a1.reason}")
    elif blockers:
        reason = "not certified a priori: " + "; ".join(blockers) + f" ({radii_txt})"
    elif e0_hi >= data.r_sigma:
        reason = (f"the start is too far for the invariant ball: ||e(0)|| = {_fmt(e0, 6)} >= "
                  f"min ||y*_k||/c_k = {_fmt(data.r_sigma, 6)} ({radii_txt})")
    else:
        reason = (f"not certified a priori: ||e(0)|| = {_fmt(e0, 6)} is outside the certified "
                  f"balls, {radii_txt}; {at_start['sharpened'].reason}")
    return AprioriCertificate(
        name=formation.name, theorem=theorem, a=a, b=b, lambda_min=lam,
        lambda_rigorous=bool(lambda_rigorous), lambda_method=lambda_method, data=data,
        e0_norm=e0, e0_upper=e0_hi, leaders_at_targets=at_targets, paper=pa, sharpened=sh,
        at_start_paper=at_start["paper"], at_start_sharpened=at_start["sharpened"],
        certified_by=certified_by, assumption1=a1, assumption1_certified_ball=a1_ball,
        vtilde=vt_rec, reason=reason)

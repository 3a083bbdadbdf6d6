"""The paper-style ball's data: edge lengths on E_f, kappa(r), the rate and the set radius in closed form."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from bearingcert.errors import ArgumentError
from bearingcert.rigidity.verified import target_enclosure
from bearingcert.rounding import sqrt_down, sqrt_up
from bearingcert.types import APRIORI_CONDITIONS, AprioriCondition, FloatArray
from bearingcert.formatting import number

__all__ = [
    "B_ZERO_REASON",
    "BallEdgeData",
    "ball_edge_data",
    "kappa_apriori",
    "rate_apriori",
    "set_radius",
]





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

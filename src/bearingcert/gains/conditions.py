"""Closed forms of the paper's conditions: ``kappa``, the rate ``atilde``, the
envelope of Theorem 1 and the ultimate-bound radius of Theorem 2.
"""

from __future__ import annotations

import math

import numpy as np

from bearingcert.errors import ArgumentError

__all__ = ['kappa_threshold', 'convergence_rate', 'envelope', 'ultimate_bound_radius']


def kappa_threshold(n: int, m: int, S0: float, sigma: float, lambda_min: float,
                    *, theorem: int = 1) -> float:
    """Return the threshold ``kappa`` of condition (8) (``theorem=1``) or (18) (``theorem=2``).

    Parameters
    ----------
    n : int
        Number of robots.
    m : int
        Number of edges.
    S0 : float
        Bound on the formation scale (Assumption 2).
    sigma : float
        Lower bound on the edge lengths (Assumption 4).
    lambda_min : float
        ``lambda_min(B_ff)`` (or a lower bound of it).
    theorem : {1, 2}
        Theorem 1: ``2 n^2 S0 / (m sigma lambda)``; Theorem 2: twice that.

    Returns
    -------
    float
        ``inf`` when ``lambda_min <= 0`` (Assumption 3 fails: no gains work).

    Raises
    ------
    ArgumentError
        When ``theorem`` is not 1 or 2.

    Examples
    --------
    >>> kappa_threshold(4, 6, 1.0, 1.0, 0.5)
    10.666666666666666
    >>> kappa_threshold(4, 6, 1.0, 1.0, 0.5, theorem=2)
    21.333333333333332
    """
    if theorem not in (1, 2):
        raise ArgumentError(f"theorem must be 1 or 2, got {theorem}")
    if lambda_min <= 0 or sigma <= 0 or m <= 0:
        return math.inf
    # one factor at a time: a product of tiny numbers must not underflow to 0 (floats:
    # beyond the largest float the threshold is inf, never an exception)
    return (2.0 if theorem == 1 else 4.0) * n * n * S0 / m / sigma / lambda_min


def convergence_rate(a, b, n: int, m: int, S0: float, sigma: float, lambda_min: float):
    """Return Theorem 1's rate ``atilde = a lambda / (2 n S0) - n / (b m sigma)``.

    ``dV/dt <= -atilde V`` with ``V = ||e||^2 / 2``; ``atilde > 0`` exactly
    when ``a b > kappa_1``.

    Parameters
    ----------
    a, b : float or ndarray
        The gains (``b = 0`` gives ``-inf``).
    n : int
        Number of robots.
    m : int
        Number of edges.
    S0 : float
        Formation-scale bound.
    sigma : float
        Edge-length lower bound.
    lambda_min : float
        ``lambda_min(B_ff)`` or a lower bound.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> convergence_rate(10.0, 2.0, 4, 6, 1.0, 1.0, 0.5)
    0.2916666666666667
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    with np.errstate(divide="ignore"):
        inv_b = np.where(b > 0, 1.0 / np.where(b > 0, b, 1.0), np.inf)
    out = a * lambda_min / (2 * n * S0) - n / (m * sigma) * inv_b
    return float(out) if out.ndim == 0 else out


def envelope(t, e0: float, rate: float):
    """Return Theorem 1's envelope ``e0 exp(-rate t / 2)``.

    Parameters
    ----------
    t : float or ndarray
        Times.
    e0 : float
        ``||e(0)||``.
    rate : float
        ``atilde``.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> envelope([0.0, 2.0], 3.0, 1.0)
    array([3.        , 1.10363832])
    """
    out = e0 * np.exp(-rate * np.asarray(t, dtype=float) / 2)
    return float(out) if np.ndim(out) == 0 else out


def ultimate_bound_radius(b, n: int, m: int, sigma: float, vtilde: float):
    """Return Theorem 2's radius ``sqrt(4 b^2 m^2 sigma^2 vtilde^2 / n) = 2 b m sigma vtilde / sqrt(n)``.

    Parameters
    ----------
    b : float or ndarray
        The compensation gain.
    n : int
        Number of robots.
    m : int
        Number of edges.
    sigma : float
        Edge-length lower bound.
    vtilde : float
        Bound on the leaders' speed.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> ultimate_bound_radius(1.0, 4, 6, 1.0, 0.5)
    3.0
    """
    out = 2.0 * np.asarray(b, dtype=float) * m * sigma * vtilde / math.sqrt(n)
    return float(out) if np.ndim(out) == 0 else out

"""The scalar nonlinear comparison of a sliding edge's normal coordinate (docs/theory.md 16.5).

For a planar follower edge ``k`` with ``y_k = x_j - x_i``, ``u_k = ||y_k||`` and
``nu_k = n*_k . y_k`` (``n*_k`` the exact target bearing turned by 90 degrees), the closed loop
gives exactly ``nu_k' = own_rate(nu_k) + G_k`` with ``own_rate(v) = -m k(w) v/u``,
``k(w) = a + c/(w + eps)``, ``w = ||xi_k||^2 = 2 s^2/(1 + sqrt(1 - s^2))``, ``s = v/u``
(where ``z*_k . y_k > 0``), and ``G_k`` the normal part of every other force on the edge.
:func:`normal_upper` and :func:`normal_lower` bound ``nu_k`` on one step by piecewise linear
functions checked against ball enclosures of the right side (:func:`slope_gap`): the edge's own
stiff term is evaluated at the bound itself, never linearised, so a boundary layer costs nothing.
"""

from __future__ import annotations

import math

import numpy as np
from flint import arb

from bearingcert.proofs.prefix.jets import NotEnclosable, arb_hull
from bearingcert.proofs.prefix.steps import upper

__all__ = ["w_of_sine", "tangential_gain", "own_rate", "slope_gap", "normal_upper",
           "normal_lower"]

#: Substep counts of the scalar comparison (a piecewise linear bound per step): each piece's
#: slope covers the rate over the whole piece, so a bound loses about the rate's change along a
#: piece times its length, an error of first order in the step, 1/n of it with n pieces; the
#: fewest of the first three within the caller's tolerance are tried first, then more (64 the
#: last resort), then fewer (docs/theory.md 16.9).
_SUBSTEPS = (1, 4, 16, 64)
#: Pieces the segment of one substep is cut into for the ball sup of the right side.
_PIECES = 6


def w_of_sine(s: arb) -> arb:
    """``w = ||xi||^2 = 2 s^2/(1 + sqrt(1 - s^2))`` over the ball ``s`` of sines.

    Increasing in ``s^2``, so evaluated at the ends of ``|s|`` (no dependency loss).

    Parameters
    ----------
    s : flint.arb
        ``nu/u``, the sine of the angle from ``z*`` to ``z`` (cosine positive).

    Returns
    -------
    flint.arb

    Raises
    ------
    NotEnclosable
        Where ``s^2 < 1`` is not proven.
    """
    ends = []
    for q in (s.abs_lower() ** 2, s.abs_upper() ** 2):
        if not q < 1:
            raise NotEnclosable("a sliding edge's bearing may be orthogonal to its target")
        ends.append(2 * q / (1 + (1 - q).sqrt()))
    return ends[0].union(ends[1])


def tangential_gain(w: arb, c: arb, a: arb, eps: arb) -> arb:
    """``h(w) = k(w) w/2 = a w/2 + c/2 - c eps/(2 (w + eps))`` (``w`` once in each term).

    The edge's own force is ``k(w) xi = k(w) s n* - h(w) z*``: ``h`` is its part along ``-z*``.

    Parameters
    ----------
    w : flint.arb
        ``||xi||^2``.
    c, a, eps : flint.arb
        ``b psitilde^2``, the gain ``a``, the regularisation.

    Returns
    -------
    flint.arb
    """
    return a * w / 2 + c / 2 - c * eps / (2 * (w + eps))


def own_rate(v: arb, u: arb, c: arb, a: arb, eps: arb, m: int) -> arb:
    """The edge's own term of ``nu'``: ``-m k(w) v/u`` (valid where ``z* . y > 0``).

    Parameters
    ----------
    v : flint.arb
        The normal coordinate.
    u : flint.arb
        The edge's length.
    c, a, eps : flint.arb
        ``b psitilde^2``, the gain ``a`` and the regularisation.
    m : int
        1 (leader end) or 2 (two followers).

    Returns
    -------
    flint.arb
        The own term over the balls (``|v| < u`` must be proven, else NotEnclosable).
    """
    s = v / u
    w = w_of_sine(s)
    return -m * (a + c / (w + eps)) * s


def _phi_float(v: float, u: float, c: float, a: float, eps: float, m: int, G: float) -> float:
    s = v / u
    s2 = s * s
    if not s2 < 1:
        return math.inf if v < 0 else -math.inf
    w = 2 * s2 / (1 + math.sqrt(1 - s2))
    return -m * (a + c / (w + eps)) * s + G


def _sup_on(v_lo: float, v_hi: float, rate) -> arb:
    """An upper ball bound of ``rate`` over ``[v_lo, v_hi]`` (cut into pieces)."""
    cuts = np.linspace(v_lo, v_hi, _PIECES + 1)
    if v_lo > 0 and v_hi / v_lo > 4:
        cuts = np.geomspace(v_lo, v_hi, _PIECES + 1)
    elif v_hi < 0 and v_lo / v_hi > 4:
        cuts = -np.geomspace(-v_lo, -v_hi, _PIECES + 1)
    cuts[0], cuts[-1] = v_lo, v_hi
    best = -math.inf
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        best = max(best, upper(rate(arb_hull(float(min(lo, hi)), float(max(lo, hi))))))
    return best


def slope_gap(V0: float, V1: float, hs: arb, rate) -> float:
    """The check of one linear piece of an upper function: negative when it is proven.

    The piece from ``V0`` to ``V1`` over a substep of length ``hs`` is an upper function when
    its slope is strictly above ``rate`` over the whole segment ``[min(V0, V1), max(V0, V1)]``
    (``rate`` a ball enclosure of the right side over the step). Returns ``sup rate - slope``
    (a float upper bound of it: ``< 0`` is the proof), ``inf`` when not finite.

    Parameters
    ----------
    V0, V1 : float
        The piece's ends.
    hs : flint.arb
        A ball around the substep's exact length.
    rate : callable
        ``rate(ball) -> ball``, an enclosure of the right side.

    Returns
    -------
    float
    """
    slope = (arb(V1) - arb(V0)) / hs
    top = _sup_on(min(V0, V1), max(V0, V1), rate)
    if not math.isfinite(top):
        return math.inf
    gap = upper(arb(top) - slope)
    return gap if math.isfinite(gap) else math.inf


def normal_upper(v0: float, G: arb, u: arb, c: arb, a: arb, eps: arb, m: int, hb: arb,
                 tol: float = 0.0) -> tuple | None:
    """A proven upper function of ``nu`` on one step: ``(end value, max, min, nodes)`` or None.

    ``V`` is piecewise linear on ``n`` equal substeps with ``V(t0) = v0 >= nu(t0)`` and on
    each a slope strictly above ``sup own_rate(v) + sup G`` over the segment ``V`` covers there
    (ball arithmetic over ``u``, ``c`` and ``G``'s balls): at a first time where ``nu``
    reached ``V`` from below, ``nu' = own_rate(nu) + G < V'`` would contradict it, so
    ``nu <= V`` (no Lipschitz condition needed).

    Parameters
    ----------
    v0 : float
        The bound at the step's start.
    G : flint.arb
        The other forces' normal part over the step's tube.
    u : flint.arb
        The edge's length over the tube.
    c, a, eps : flint.arb
        ``b psitilde^2`` over the step, the gain ``a``, the regularisation.
    m : int
        1 (leader end) or 2 (two followers).
    hb : flint.arb
        The exact step length.
    tol : float
        What the bound may lose on the step to its pieces' slopes (a choice, never a proof
        step): a piece's slope covers the rate over the whole piece, so it loses about the
        rate's change along it times its length, ``|d rate| h / n`` with ``n`` pieces. The
        fewest pieces whose float estimate is within ``tol`` are tried first (0: the most).

    Returns
    -------
    tuple or None
        The end value, the largest and least value, and the values at the ``n + 1`` equally
        spaced substep ends (the function is linear between them).
    """
    Gu = arb(upper(G))
    uf, cf, af, ef = (float(v.mid()) for v in (u, c, a, eps))
    Gf = upper(G)

    def rate(v: arb) -> arb:
        return own_rate(v, u, c, a, eps, m) + Gu

    phi = lambda v: _phi_float(v, uf, cf, af, ef, m, Gf)  # noqa: E731
    for n in _substep_order(v0, float(hb.mid()), phi, uf, tol):
        hs = hb / n
        hsf = float(hs.mid())
        V = [float(v0)]
        try:
            for _ in range(n):
                V0 = V[-1]
                V1 = _guess(V0, hsf, lambda v: _phi_float(v, uf, cf, af, ef, m, Gf), uf)
                if V1 is None:
                    raise NotEnclosable("no guess")
                for _ in range(6):
                    gap = slope_gap(V0, V1, hs, rate)
                    if gap < 0:
                        break
                    if not math.isfinite(gap):
                        raise NotEnclosable("not finite")
                    V1 = V1 + 2 * gap * hsf + 1e-12 * abs(V1) + 1e-300
                else:
                    raise NotEnclosable("not proven")
                V.append(V1)
        except NotEnclosable:
            continue
        return V[-1], max(V), min(V), V
    return None


def normal_lower(v0: float, G: arb, u: arb, c: arb, a: arb, eps: arb, m: int, hb: arb,
                 tol: float = 0.0) -> tuple | None:
    """A proven lower function: ``(end value, max, min, nodes)`` or None.

    The right side is odd in ``nu`` (``own_rate(-v) = -own_rate(v)``), so ``-nu`` solves the
    same equation with ``-G``: its upper function (:func:`normal_upper`) is minus a lower one.

    Parameters
    ----------
    v0 : float
        A lower bound at the step's start.
    G : flint.arb
        The other forces' normal part over the tube.
    u : flint.arb
        The edge's length over the tube.
    c, a, eps : flint.arb
        As in :func:`normal_upper`.
    m : int
        1 or 2.
    hb : flint.arb
        The exact step length.
    tol : float
        As in :func:`normal_upper`.

    Returns
    -------
    tuple or None
        As :func:`normal_upper`'s (nodes of the lower function).
    """
    got = normal_upper(-v0, -G, u, c, a, eps, m, hb, tol)
    if got is None:
        return None
    end, hi, lo, nodes = got
    return -end, -lo, -hi, [-v for v in nodes]


def _substep_order(v0: float, h: float, phi, u: float, tol: float) -> tuple[int, ...]:
    """The piece counts to try: the fewest (up to 16) whose estimated loss is within ``tol``
    first, then more, then fewer (16 first when the estimate fails)."""
    end = _guess(v0, h, phi, u)
    change = abs(phi(end) - phi(v0)) if end is not None else math.inf
    k = next((i for i, n in enumerate(_SUBSTEPS[:-1]) if change * h / n <= tol),
             len(_SUBSTEPS) - 2)
    return _SUBSTEPS[k:] + _SUBSTEPS[:k][::-1]


def _guess(V0: float, h: float, phi, u: float) -> float | None:
    """A float ``V1`` with ``V1 = V0 + h max(phi(V0), phi(V1))`` (bisection)."""
    def F(v: float) -> float:
        return v - V0 - h * max(phi(V0), phi(v))

    lo = -0.999999 * u
    hi = V0 + h * max(phi(V0), 0.0) + 1e-300
    k = 0
    while not F(hi) >= 0:
        hi = hi + max(abs(hi - V0), abs(V0), 1e-12)
        k += 1
        if k > 60 or hi >= u:
            return None
    if not F(lo) < 0:
        return lo
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if F(mid) >= 0:
            hi = mid
        else:
            lo = mid
    return hi

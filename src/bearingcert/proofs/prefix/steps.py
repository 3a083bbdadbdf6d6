"""The pieces every validated step of the transient shares (docs/theory.md sections 16.2, 16.5).

* :func:`centre_defect` — the cubic Hermite centre of a step and its defect
  ``f(c(t), t) - c'(t)`` in the mean value form around the step's middle (second order in
  the step), kept as polynomial coefficients so that a projection can be applied before the
  powers of ``t - t_m`` are enclosed (no cancellation lost to ball radii);
* :func:`supersolution` — the implicit-Euler guess of a comparison system's end value and
  its check in ball arithmetic (Kamke's comparison theorem);
* :func:`edge_lower` — a proven lower bound of every follower edge's length on a box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from flint import arb, arb_mat, arb_series

from bearingcert.proofs.prefix.field import ClosedLoopField
from bearingcert.proofs.prefix.jets import NotEnclosable, arb_hull
from bearingcert.types import FloatArray

__all__ = ["Defect", "centre_defect", "supersolution", "edge_lower", "upper", "eigenbasis"]


def upper(x: arb) -> float:
    """A float above every point of the ball ``x``.

    Parameters
    ----------
    x : flint.arb
        The ball.

    Returns
    -------
    float

    Examples
    --------
    >>> upper(arb(1, 0.5)) >= 1.5
    True
    """
    return float(x.upper())


@dataclass
class Defect:
    """The centre of one step and its defect, as coefficients in ``s = t - t_m``.

    ``f(c(t), t) - c'(t) = const + s (q1 + s (q2 + s q3))`` row by row, with ``s`` the ball
    ``[-h/2, h/2]``: ``const, q1, q2`` the Taylor coefficients of the defect at the step's
    middle and ``q3`` the third Taylor coefficient of ``f(c(t), t)`` over the whole step (the
    Lagrange remainder; docs/theory.md 16.6).

    Attributes
    ----------
    T : flint.arb
        The step's time interval.
    hb : flint.arb
        The exact step ``t1 - t0``.
    s : flint.arb
        A ball containing ``t - t_m`` on the step.
    rng : list of flint.arb
        The centre's curve over the step.
    lo_c, hi_c : ndarray
        The same as floats.
    const, q1, q2, q3 : list of flint.arb
        The coefficients above.
    curve : tuple of list of flint.arb
        The centre itself: ``c(t_m + s) = c0 + c1 s + c2 s^2 + c3 s^3`` (exact balls).
    """

    T: arb
    hb: arb
    s: arb
    rng: list
    lo_c: FloatArray
    hi_c: FloatArray
    const: list
    q1: list
    q2: list
    q3: list
    curve: tuple = ()

    def combined(self) -> list[arb]:
        """The defect's rows as balls.

        Returns
        -------
        list of flint.arb
        """
        s = self.s
        return [k0 + s * (k1 + s * (k2 + s * k3))
                for k0, k1, k2, k3 in zip(self.const, self.q1, self.q2, self.q3)]

    def projected(self, R: arb_mat) -> list[arb]:
        """``R (f(c, t) - c')`` with ``R`` applied to each coefficient before the powers of ``s``.

        Parameters
        ----------
        R : flint.arb_mat
            The projection (rows: the coordinates wanted).

        Returns
        -------
        list of flint.arb
        """
        s = self.s
        return [k[0] + s * (k[1] + s * (k[2] + s * k[3])) for k in self.projected_coeffs(R)]

    def projected_coeffs(self, R: arb_mat) -> list[list[arb]]:
        """The coefficients of ``R (f(c, t) - c')`` in powers of ``s``, one list per row of ``R``.

        Parameters
        ----------
        R : flint.arb_mat
            The projection.

        Returns
        -------
        list of list of flint.arb
            ``[k0, k1, k2, k3]`` per row (``k3`` the remainder's coefficient over the step).
        """
        N = len(self.const)
        out = []
        for a in range(R.nrows()):
            row = [R[a, r] for r in range(N)]
            out.append([sum((row[r] * part[r] for r in range(N)), arb(0))
                        for part in (self.const, self.q1, self.q2, self.q3)])
        return out


def _coeff(x, k: int) -> arb:
    """The ``k``-th coefficient of a series (0 beyond its stored length; a ball is order 0)."""
    if isinstance(x, arb_series):
        cs = x.coeffs()
        return cs[k] if k < len(cs) else arb(0)
    return (x if isinstance(x, arb) else arb(x)) if k == 0 else arb(0)


def centre_defect(fld: ClosedLoopField, t0: float, t1: float, x0: FloatArray, x1: FloatArray,
                  skip: frozenset = frozenset()) -> Defect | None:
    """The cubic Hermite centre of ``[t0, t1]`` and its defect (docs/theory.md 16.2, 16.6).

    The centre interpolates ``x0, x1`` with the float slopes ``f(t0, x0), f(t1, x1)`` (of the
    whole field); the defect is of the field without the ``skip`` terms. With ``s = t - t_m``
    the defect ``D(s) = f(c(t), t) - c'(t)`` is Taylor's formula of third order: its
    coefficients of order 0, 1, 2 at ``s = 0`` (Taylor series of the field along the centre's
    cubic), and the Lagrange remainder ``F_3(xi) s^3`` with ``F_3`` the third coefficient of
    the field's series over the whole step (``c'`` is a quadratic: it has none).

    Parameters
    ----------
    fld : ClosedLoopField
        The closed loop.
    t0, t1 : float
        The step.
    x0, x1 : ndarray
        The centre's nodes.
    skip : frozenset, optional
        Directed edge terms left out of the defect's field (bounded by the caller).

    Returns
    -------
    Defect or None
        None when the field cannot be enclosed on the centre.
    """
    h = t1 - t0
    if not h > 0:
        return None
    N = len(x0)
    T = arb_hull(t0, t1)
    hb = arb(t1) - arb(t0)  # the exact step (t1 - t0 in floats may round)
    try:
        f0 = fld.f(t0, x0)
        f1 = fld.f(t1, x1)
    except (FloatingPointError, ZeroDivisionError):
        return None
    if not (np.isfinite(f0).all() and np.isfinite(f1).all()):
        return None
    X0 = [arb(float(v)) for v in x0]
    X1 = [arb(float(v)) for v in x1]
    F0 = [arb(float(v)) * hb for v in f0]
    F1 = [arb(float(v)) * hb for v in f1]
    A1 = F0
    A2 = [3 * (X1[i] - X0[i]) - 2 * F0[i] - F1[i] for i in range(N)]
    A3 = [2 * (X0[i] - X1[i]) + F0[i] + F1[i] for i in range(N)]
    # c(t_m + s) = cm + d1 s + d2 s^2 + d3 s^3 exactly
    cm = [X0[i] + A1[i] / 2 + A2[i] / 4 + A3[i] / 8 for i in range(N)]
    d1 = [(A1[i] + A2[i] + A3[i] * arb(0.75)) / hb for i in range(N)]
    d2 = [(A2[i] + A3[i] * arb(1.5)) / (hb * hb) for i in range(N)]
    d3 = [A3[i] / (hb * hb * hb) for i in range(N)]
    tm = arb(t0) + hb / 2
    s = arb(0, float((hb / 2).upper()) * (1 + 2.0**-52))  # covers t - t_m on the step
    rng = [cm[i] + s * (d1[i] + s * (d2[i] + s * d3[i])) for i in range(N)]
    try:
        # the series at the middle (orders 0..2) and over the step (order 3)
        mid = fld.f_series([arb_series([cm[i], d1[i], d2[i], d3[i]], prec=3) for i in range(N)],
                           arb_series([tm, arb(1)], prec=3), skip)
        over = fld.f_series([arb_series([rng[i], d1[i] + s * (2 * d2[i] + 3 * d3[i] * s),
                                         d2[i] + 3 * d3[i] * s, d3[i]], prec=4)
                             for i in range(N)], arb_series([tm + s, arb(1)], prec=4), skip)
    except (NotEnclosable, ZeroDivisionError, ValueError):  # (a series divided by ~0)
        return None
    const = [_coeff(mid[r], 0) - d1[r] for r in range(N)]
    Q1 = [_coeff(mid[r], 1) - 2 * d2[r] for r in range(N)]
    Q2 = [_coeff(mid[r], 2) - 3 * d3[r] for r in range(N)]
    Q3 = [_coeff(over[r], 3) for r in range(N)]
    if not all(v.is_finite() for v in const + Q1 + Q2 + Q3):
        return None
    lo_c = np.array([float(b.lower()) for b in rng])
    hi_c = np.array([float(b.upper()) for b in rng])
    return Defect(T=T, hb=hb, s=s, rng=rng, lo_c=lo_c, hi_c=hi_c, const=const, q1=Q1, q2=Q2,
                  q3=Q3, curve=(cm, d1, d2, d3))


def eigenbasis(J: FloatArray) -> FloatArray | None:
    """A real eigenbasis of ``J`` (real and imaginary parts for complex pairs), or None.

    Floats only: a choice of coordinates, never a proof step.

    Parameters
    ----------
    J : ndarray, shape (N, N)
        The matrix.

    Returns
    -------
    ndarray or None
        Unit columns, None when not finite or worse conditioned than ``1e8``.
    """
    if not np.isfinite(J).all():
        return None
    try:
        w, V = np.linalg.eig(J)
    except (np.linalg.LinAlgError, ValueError):
        return None
    N = len(w)
    out = np.empty((N, N))
    k = 0
    done = np.zeros(N, dtype=bool)
    for i in range(N):
        if done[i]:
            continue
        if abs(w[i].imag) <= 1e-12 * max(1.0, abs(w[i])):
            out[:, k] = V[:, i].real
            done[i] = True
            k += 1
        else:
            out[:, k] = V[:, i].real
            out[:, k + 1] = V[:, i].imag
            done[i] = True
            partner = np.argmin(np.abs(w - np.conj(w[i])) + done * 1e300)
            done[partner] = True
            k += 2
        if k >= N:
            break
    if k != N:
        return None
    out /= np.linalg.norm(out, axis=0)
    if not np.isfinite(out).all() or np.linalg.cond(out) > 1e8:
        return None
    return out


def supersolution(M: FloatArray, g: FloatArray, E0: FloatArray, h: float, hb: arb
                  ) -> FloatArray | None:
    """``E1`` with ``(E1 - E0)/h >= M E0 + g`` and ``>= M E1 + g`` (proven), or None.

    Parameters
    ----------
    M : ndarray, shape (N, N)
        The Metzler majorant (floats that are the proven bounds themselves).
    g : ndarray, shape (N,)
        The input bound.
    E0 : ndarray, shape (N,)
        The bound at the step's start.
    h : float
        The step in floats (for the guess).
    hb : flint.arb
        A ball around the exact step.

    Returns
    -------
    ndarray or None
    """
    N = len(E0)
    if not (np.isfinite(M).all() and np.isfinite(g).all()):
        return None
    I = np.eye(N)
    boost = np.zeros(N)
    Eb, gb = [arb(float(v)) for v in E0], [arb(float(v)) for v in g]
    for _ in range(6):
        try:
            E1 = np.linalg.solve(I - h * M, E0 + h * g + boost)
        except np.linalg.LinAlgError:
            return None
        if not (np.isfinite(E1).all() and (E1 >= 0).all()):
            return None
        E1 = E1 * (1 + 1e-9) + 1e-300
        E1b = [arb(float(v)) for v in E1]
        ok, deficit = True, np.zeros(N)
        for i in range(N):
            slope = (E1b[i] - Eb[i]) / hb
            for E in (Eb, E1b):
                rhs = gb[i]
                for j in range(N):
                    rhs += arb(float(M[i, j])) * E[j]
                gap = upper(rhs - slope)
                if not gap <= 0:
                    ok = False
                    deficit[i] = max(deficit[i], h * gap if math.isfinite(gap) else math.inf)
        if ok:
            return E1
        if not np.isfinite(deficit).all():
            return None
        boost = boost + 2 * deficit + 1e-300
    return None


def edge_lower(fld: ClosedLoopField, X: list[arb]) -> float:
    """A proven lower bound of every follower edge's length over the box ``X``.

    Parameters
    ----------
    fld : ClosedLoopField
        The closed loop.
    X : list of flint.arb
        The box.

    Returns
    -------
    float
    """
    p, low = fld.p, math.inf
    for i in range(fld.n_f):
        for j, _, _ in fld.neighbours[i]:
            other = [X[j * p + d] for d in range(p)] if j >= 0 else fld.leaders[-1 - j]
            s = arb(0)
            for d in range(p):
                s += (other[d] - X[i * p + d]) ** 2
            low = min(low, float(s.lower()) ** 0.5 * (1 - 2.0**-50))
    return low

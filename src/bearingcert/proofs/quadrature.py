"""Validated quadrature: rigorous enclosures of ``d(t) = integral_0^t v`` without a closed form.

When sympy finds no checked closed form of a leader displacement
(:func:`bearingcert.model.formation.leader_displacement`), a proof that needs
the moving targets ``x*_i(t) = x*_i(0) + d(t)`` encloses ``d`` instead, in
interval arithmetic (:mod:`mpmath.iv`, outward rounding), from the interval
extension of ``v`` (:func:`bearingcert.symbolic.intervals.compile_interval`):

* on a grid ``g_j = j h`` (``h`` a power of two, so every ``g_j`` is exact),
  ``D_j = sum_{m < j} h V([g_m, g_{m+1}])`` encloses ``d(g_j)`` (an outward
  rounded interval Riemann sum: ``integral over a cell`` lies in ``h`` times
  the hull of ``v`` on it);
* for ``t`` in a cell, ``d(t) in D_j + [0, h] V(cell)`` (mean value), and on a
  box ``[t0, t1]`` the hull of its cells;
* beyond the grid ``G``: ``d(t) in D_G + [0, t1 - G] V([G, t1])``; a box
  reaching ``t = inf`` gets what that gives (unbounded, entire when ``v``
  changes sign): the proof there holds only if ``psi`` is bounded
  independently of position.

Examples
--------
>>> import sympy as sp
>>> from bearingcert.symbolic.expressions import TIME as t
>>> enc = displacement_enclosure([sp.cos(t)])
>>> (lo, hi), = enc(1.0, 1.0)
>>> lo <= math.sin(1.0) <= hi and hi - lo < 0.1
True
>>> enc(5.0, math.inf)[0][1]
inf
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import sympy as sp
from mpmath import iv, mp

from bearingcert.symbolic.expressions import TIME
from bearingcert.model.formation import Formation, checked_integrals
from bearingcert.symbolic.intervals.arithmetic import (
    IntervalUnsupported,
    _hi,
    _lo,
    compile_interval,
)

__all__ = ["QUADRATURE_STEP", "QUADRATURE_MAX_CELLS", "QUADRATURE_METHOD",
           "DisplacementEnclosure", "displacement_enclosure", "leader_displacement_enclosure",
           "verify_on_time_slabs"]

#: Grid step ``h`` of the interval Riemann sums (a power of two: grid points are exact floats).
QUADRATURE_STEP = 2.0**-4
#: Largest number of grid cells per coordinate (the grid reaches ``t = QUADRATURE_STEP *
#: QUADRATURE_MAX_CELLS``; beyond it the mean-value enclosure from the last grid point is used).
QUADRATURE_MAX_CELLS = 4096
#: How the displacement is enclosed, for reports.
QUADRATURE_METHOD = ("validated quadrature: outward-rounded interval Riemann sums of v on a grid "
                     f"of step {QUADRATURE_STEP:g} (mpmath.iv), mean-value enclosure inside a "
                     "cell and beyond the grid")

#: ``enclose(t_lo, t_hi)`` -> per coordinate ``(lo, hi)`` containing ``d(t)`` for every
#: ``t`` in ``[t_lo, t_hi]`` (``t_hi`` may be ``inf``).
DisplacementEnclosure = Callable[[float, float], list[tuple[float, float]]]


def _entire():
    return iv.mpf([-mp.inf, mp.inf])


def _bad(x) -> bool:
    return mp.isnan(_lo(x)) or mp.isnan(_hi(x))


class _Coordinate:
    """One coordinate: the closed form's interval extension, or the Riemann grid of ``v``."""

    def __init__(self, velocity: sp.Expr, closed_form: sp.Expr | None, step: float,
                 max_cells: int) -> None:
        self.step, self.max_cells = step, max_cells
        self.closed = None
        if closed_form is not None:
            try:
                self.closed = compile_interval(closed_form, (TIME,))
            except IntervalUnsupported:
                self.closed = None
        try:
            self.v = compile_interval(velocity, (TIME,))
        except IntervalUnsupported:
            self.v = None
        self.cum = [iv.mpf(0)]   # D_j, enclosing d(g_j)
        self.cells = []          # D_j + [0, h] V(cell j), enclosing d on cell j

    def _v(self, lo: float, hi: float):
        try:
            out = self.v([iv.mpf([lo, hi])])
        except (ArithmeticError, ValueError, TypeError, ZeroDivisionError):
            return _entire()
        return _entire() if _bad(out) else out

    def _grow(self, cells: int) -> None:
        h = iv.mpf(self.step)
        span = iv.mpf([0, self.step])
        while len(self.cells) < cells:
            j = len(self.cells)
            vj = self._v(j * self.step, (j + 1) * self.step)
            self.cells.append(self.cum[j] + span * vj)
            self.cum.append(self.cum[j] + h * vj)

    def enclose(self, t0: float, t1: float):
        if self.closed is not None:
            try:
                out = self.closed([iv.mpf([t0, t1])])
                if not _bad(out):
                    return out
            except (ArithmeticError, ValueError, TypeError, ZeroDivisionError):
                pass
        if self.v is None:
            return _entire()
        h, top = self.step, self.max_cells
        j0 = min(int(math.floor(t0 / h)), top)
        j1 = min(int(math.ceil(t1 / h)) if math.isfinite(t1) else top, top)
        self._grow(max(j1, j0))
        parts = self.cells[j0:j1] if j1 > j0 else []
        grid_end = top * h
        if t1 > grid_end or not parts:
            # the mean value from the last grid point below the box
            g = min(j0, top)
            base = self.cum[g]
            vt = self._v(g * h, t1)
            if _lo(vt) == 0 and _hi(vt) == 0:
                tail = base
            else:
                tail = base + iv.mpf([0, t1 - g * h]) * vt
                if _bad(tail):
                    tail = _entire()
            parts = [*parts, tail]
        return iv.mpf([min(_lo(p) for p in parts), max(_hi(p) for p in parts)])


def displacement_enclosure(
    velocity: Sequence[sp.Expr],
    closed_forms: Sequence[sp.Expr | None] | None = None,
    *,
    step: float = QUADRATURE_STEP,
    max_cells: int = QUADRATURE_MAX_CELLS,
) -> DisplacementEnclosure:
    """A rigorous enclosure of ``d(t) = integral_0^t v`` on time boxes, by validated quadrature.

    Parameters
    ----------
    velocity : sequence of sympy.Expr
        ``v(t)`` per coordinate.
    closed_forms : sequence of (sympy.Expr or None), optional
        A *checked* closed form ``d_k`` per coordinate (enclosed by interval evaluation
        instead of quadrature), None where there is none.
    step : float
        The grid step ``h`` (a power of two keeps the grid exact).
    max_cells : int
        Grid cells per coordinate.

    Returns
    -------
    callable
        ``enclose(t_lo, t_hi) -> [(lo, hi), ...]``: floats (outward) such that ``d_k(t)`` lies
        in ``[lo_k, hi_k]`` for every ``t`` in ``[t_lo, t_hi]``; ``t_hi`` may be ``inf``;
        ``(-inf, inf)`` where nothing better is known.
    """
    closed = list(closed_forms) if closed_forms is not None else [None] * len(velocity)
    coords = [_Coordinate(sp.sympify(v), c, float(step), int(max_cells))
              for v, c in zip(velocity, closed)]

    def enclose(t_lo: float, t_hi: float) -> list[tuple[float, float]]:
        t_lo, t_hi = max(0.0, float(t_lo)), float(t_hi)
        if not t_lo <= t_hi:
            raise ValueError(f"empty time box [{t_lo}, {t_hi}]")
        out = []
        for c in coords:
            x = c.enclose(t_lo, t_hi)
            # mpmath.iv endpoints are already outward-rounded; float() of an endpoint can round
            # inward, so step one ulp out
            a, b = _lo(x), _hi(x)
            lo = math.nextafter(float(a), -math.inf) if mp.isfinite(a) else -math.inf
            hi = math.nextafter(float(b), math.inf) if mp.isfinite(b) else math.inf
            out.append((lo, hi))
        return out

    return enclose


def leader_displacement_enclosure(formation: Formation) -> DisplacementEnclosure | None:
    """A rigorous enclosure of the leaders' displacement ``d`` on time boxes, or None.

    Coordinates with a checked closed form (:func:`leader_displacement`) are
    enclosed by interval evaluation of it, the others by validated quadrature
    (:func:`displacement_enclosure`).

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    callable or None
        ``enclose(t_lo, t_hi) -> [(lo, hi), ...]`` per coordinate (``t_hi`` may be
        ``inf``); None for fixed leaders.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> enc = leader_displacement_enclosure(load_formation("paper-case2"))
    >>> (lo, hi), _ = enc(10.0, 10.0)
    >>> lo <= 1.0 <= hi and hi - lo < 1e-12
    True
    """
    if formation.leader_velocity is None:
        return None
    velocity = tuple(formation.leader_velocity)
    return displacement_enclosure(velocity, checked_integrals(velocity))


def _add_down(a: float, b: float) -> float:
    s = a + b
    return s if math.isinf(s) else math.nextafter(s, -math.inf)


def _add_up(a: float, b: float) -> float:
    s = a + b
    return s if math.isinf(s) else math.nextafter(s, math.inf)


def verify_on_time_slabs(
    dynamics: Sequence[Sequence[sp.Expr]],
    bound: sp.Expr,
    centres,
    radius: float,
    enclose: DisplacementEnclosure,
    *,
    s_range: tuple[float, float] = (0.0, 1.0),
    slabs: int = 8,
    max_slabs: int = 16,
    max_total_evaluations: int = 100_000,
    ids: Sequence[int] | None = None,
    labels: Sequence[object] | None = None,
    parameters: Mapping[sp.Symbol, tuple[float, float]] | None = None,
    max_evaluations: int | None = None,
):
    """Assumption 1 on the moving ball with ``d(t)`` known only as an enclosure, slab by slab.

    Compactified time ``s in s_range`` is cut into ``slabs`` equal slabs (an undecided slab is
    halved, up to ``max_slabs`` in all). On a slab, ``d(t)`` lies in the box ``D`` that
    ``enclose`` gives for its time range, so every ``x*_i(t) = x*_i(0) + d(t)`` lies in the
    enclosure of ``x*_i(0)`` shifted by ``D``, and
    :func:`bearingcert.proofs.alltime.verify_psi_bound_all_time` is run with these fixed
    centres on that slab. A proof on every slab is a proof for all ``t`` in the range. A
    point violating the bound on a slab lies in the enlarged box, possibly outside the
    moving ball: it refutes nothing, and the result is then "not proved".

    Parameters
    ----------
    dynamics, bound, centres, radius
        As for :func:`~bearingcert.proofs.alltime.verify_psi_bound_all_time`
        (``centres`` of shape ``(n_f, p, 2)``).
    enclose : callable
        ``enclose(t_lo, t_hi) -> [(lo, hi), ...]`` (:func:`displacement_enclosure`).
    s_range : tuple of float
        The compactified-time range.
    slabs : int
        Initial number of slabs.
    max_slabs : int
        Most slabs checked.
    max_total_evaluations : int
        Interval evaluations over all slabs; beyond, the rest is "not proved".
    ids, labels, parameters, max_evaluations
        Passed on to :func:`~bearingcert.proofs.alltime.verify_psi_bound_all_time`.

    Returns
    -------
    AllTimeBound
    """
    import numpy as np

    from bearingcert.proofs.alltime import AllTimeBound, verify_psi_bound_all_time

    from bearingcert.proofs.forms import ASSUMPTION1_METHOD, time_interval

    arr = np.asarray(centres, dtype=float)
    s0, s1 = (float(v) for v in s_range)
    work = [(s0 + (s1 - s0) * k / slabs, s0 + (s1 - s0) * (k + 1) / slabs) for k in range(slabs)]
    work[-1] = (work[-1][0], s1)
    done: list[dict] = []
    evals = 0
    worst = 0.0
    method = f"{ASSUMPTION1_METHOD}; the leaders' displacement enclosed by {QUADRATURE_METHOD}"
    while work:
        a, b = work.pop(0)
        trange = time_interval(iv.mpf([a, b]))
        t_lo, t_hi = float(_lo(trange)), float(_hi(trange))
        t_lo = max(0.0, math.nextafter(t_lo, -math.inf))
        t_hi = t_hi if math.isinf(t_hi) else math.nextafter(t_hi, math.inf)
        box = enclose(t_lo, t_hi)
        moved = arr.copy()
        for k, (dlo, dhi) in enumerate(box):
            moved[:, k, 0] = [_add_down(c, dlo) for c in arr[:, k, 0]]
            moved[:, k, 1] = [_add_up(c, dhi) for c in arr[:, k, 1]]
        if evals >= max_total_evaluations:
            return AllTimeBound(None, f"not proved on t in [{t_lo:.6g}, {t_hi:.6g}] with the "
                                      "leaders' displacement enclosed by validated quadrature: "
                                      f"the evaluation budget ({max_total_evaluations}) ran out",
                                method, float(radius), evals,
                                settings={"slabs_proved": done, "max_slabs": max_slabs})
        res = verify_psi_bound_all_time(dynamics, bound, moved, radius, displacement=(),
                                        s_range=(a, b), ids=ids, labels=labels,
                                        parameters=parameters, max_evaluations=max_evaluations)
        evals += res.evaluations
        if res.holds is True:
            done.append({"t": [t_lo, t_hi], "displacement": [list(d) for d in box],
                         "evaluations": res.evaluations})
            rb = res.ratio_bound
            worst = rb if math.isnan(rb) or math.isnan(worst) else max(worst, rb)
            continue
        if (len(done) + len(work) + 2 <= max_slabs and b - a > 2.0**-30
                and evals < max_total_evaluations):
            m = 0.5 * (a + b)
            work[:0] = [(a, m), (m, b)]
            continue
        why = res.reason if res.holds is None else (
            f"on the enlarged box a point violates the bound ({res.reason}), which may lie "
            "outside the moving ball")
        return AllTimeBound(None, f"not proved on t in [{t_lo:.6g}, {t_hi:.6g}] with the "
                                  f"leaders' displacement enclosed by validated quadrature: {why}",
                            method, float(radius), evals,
                            settings={"slabs_proved": done, "max_slabs": max_slabs})
    n_f = arr.shape[0]
    return AllTimeBound(True, f"||psi_i|| <= psitilde proved for all {n_f} followers, all t >= 0 "
                              f"and ||x - x*_i(t)|| <= {radius:.6g} (the leaders' displacement "
                              f"enclosed by validated quadrature on {len(done)} time slabs)",
                        method, float(radius), evals, ratio_bound=float(worst),
                        settings={"slabs_proved": done, "max_slabs": max_slabs})

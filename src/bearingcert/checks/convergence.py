"""One meaning of "converged": the relative test and the regularisation floor.

With fixed leaders and the regularised law ``a xi + b psitilde^2 xi / (||xi||^2 + eps)``
the error does not go to 0: near the target the compensation is a finite gain
``a + b psitilde(t)^2 / eps`` against the disturbance ``psi``, and the run follows the
*frozen-time equilibrium* ``x_eq(t)``, the zero of the closed-loop field at the time ``t``
held fixed, next to the target (docs/theory.md section 18). Its distance
``floor(t) = ||x_eq(t) - x*||`` is the **regularisation floor**; it grows while
``psitilde`` decays as long as ``b psitilde^2 >> a eps`` (the gain falls faster than the
disturbance), and shrinks in proportion to ``eps``. paper-case1: 2.9e-5 at t = 2, 2.0e-3
at t = 300 with ``eps = 1e-6``; the simulation agrees to three digits.

A run **converged** (fixed leaders) when its error at the last output time is at most the
threshold

    ``threshold(T) = max(CONVERGENCE_RTOL ||e(0)||, FLOOR_FACTOR floor(T))``

(:data:`~bearingcert.tolerances.CONVERGENCE_RTOL`,
:data:`~bearingcert.tolerances.FLOOR_FACTOR`), the state is finite throughout, and it did
not collide or diverge (those are decided before, by whoever classifies the run). Its
**convergence time** is the first output time from which ``||e(t)|| <= threshold(t)``
holds to the end. :func:`convergence` is that test, used by ``simulate``
(:func:`bearingcert.checks.analyze_trajectory`), ``certify`` (the motion check) and the
campaigns (continuous and sampled-data samples alike). The floor is computed by Newton's
method on the float closed-loop field (:class:`bearingcert.proofs.prefix.ClosedLoopField`):
a numerical estimate, evidence, never part of a proof. It is known for the laws of the
form ``a xi + phi(||xi||) xi`` that field covers (law (3) regularised, the plain law),
fixed leaders, ``eps > 0`` or ``b = 0``, and formations of at most
:data:`~bearingcert.tolerances.FLOOR_MAX_STATES` follower coordinates; otherwise it is
None and the relative test alone decides (law (3) with ``eps = 0`` reaches the target
exactly: its floor is 0).

Examples
--------
>>> t = np.linspace(0.0, 10.0, 11)
>>> e = np.r_[1.0, 0.1, 0.01, np.full(8, 2e-3)]
>>> convergence(t, e).converged          # 2e-3 > 1e-3 ||e(0)||: no floor known
False
>>> floor = Floor(t, np.full(11, 1.5e-3), "given")
>>> c = convergence(t, e, floor)
>>> c.converged, c.threshold, c.convergence_time   # within twice the floor from t = 3
(True, 0.003, 3.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bearingcert.formatting import number
from bearingcert.model.formation import Formation
from bearingcert.tolerances import (
    CONVERGENCE_RTOL,
    FLOOR_FACTOR,
    FLOOR_MAX_FRACTION,
    FLOOR_MAX_STATES,
    FLOOR_NEWTON_ITERATIONS,
    FLOOR_SAMPLES,
)
from bearingcert.types import FloatArray

__all__ = ["Floor", "Convergence", "convergence", "end_test", "regularisation_floor",
           "equilibrium_error"]


@dataclass(frozen=True)
class Floor:
    """The regularisation floor ``||x_eq(t) - x*||`` sampled at some times.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Sample times, increasing.
    value : ndarray, shape (K,)
        The floor there (NaN where Newton's method found no equilibrium near the target).
    method : str
        How it was computed.
    """

    t: FloatArray
    value: FloatArray
    method: str

    def at(self, t: FloatArray) -> FloatArray:
        """The floor at times ``t``: interpolated linearly between samples (NaN outside them
        or next to a sample without an equilibrium).

        Parameters
        ----------
        t : array_like
            Times.

        Returns
        -------
        ndarray
        """
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if self.t.size == 1:
            return np.where(np.isclose(tt, self.t[0], rtol=0, atol=1e-12 * max(1.0, abs(self.t[0]))),
                            self.value[0], np.nan)
        out = np.interp(tt, self.t, self.value, left=np.nan, right=np.nan)
        return out

    def to_dict(self) -> dict:
        """JSON-ready: ``t``, ``value`` (None for NaN), ``method``.

        Returns
        -------
        dict
        """
        return {"t": [float(v) for v in self.t],
                "value": [None if not math.isfinite(v) else float(v) for v in self.value],
                "method": self.method}


@dataclass(frozen=True)
class Convergence:
    """The convergence test of one run (fixed leaders).

    Attributes
    ----------
    converged : bool
        ``||e(T)|| <= threshold`` and the error finite throughout.
    initial_error, final_error : float
        ``||e(0)||``, ``||e(T)||``.
    threshold : float
        ``max(CONVERGENCE_RTOL ||e(0)||, FLOOR_FACTOR floor(T))``.
    relative_threshold : float
        ``CONVERGENCE_RTOL ||e(0)||``.
    floor_at_end : float or None
        ``floor(T)`` (None when unknown).
    convergence_time : float or None
        First output time from which ``||e(t)|| <= threshold(t)`` holds to the end.
    message : str
        One sentence.
    method : str
        What was compared.
    """

    converged: bool
    initial_error: float
    final_error: float
    threshold: float
    relative_threshold: float
    floor_at_end: float | None
    convergence_time: float | None
    message: str
    method: str

    @property
    def floor_limited(self) -> bool:
        """True when the floor, not the relative test, set the threshold."""
        return self.floor_at_end is not None and self.threshold > self.relative_threshold


def _thresholds(t: FloatArray, rel: float, floor: Floor | None) -> FloatArray:
    """``max(rel, FLOOR_FACTOR floor(t))`` at the times ``t`` (``rel`` where the floor is
    unknown)."""
    thr = np.full(t.shape, rel)
    if floor is not None:
        thr = np.fmax(thr, FLOOR_FACTOR * np.nan_to_num(floor.at(t), nan=0.0))
    return thr


def end_test(t: FloatArray, error_norm: FloatArray, floor: Floor | None = None
             ) -> tuple[bool, float, float | None]:
    """The verdict of :func:`convergence` alone (no convergence time, no sentences): what a
    campaign sample records.

    Parameters
    ----------
    t, error_norm : ndarray, shape (T,)
        The output times and ``||e(t)||`` there, as for :func:`convergence`.
    floor : Floor, optional
        The regularisation floor (None: the relative test decides alone).

    Returns
    -------
    converged : bool
        As :attr:`Convergence.converged`.
    threshold : float
        As :attr:`Convergence.threshold`.
    floor_at_end : float or None
        As :attr:`Convergence.floor_at_end`.

    Examples
    --------
    >>> t = np.linspace(0.0, 10.0, 11)
    >>> end_test(t, np.r_[1.0, 0.1, 0.01, np.full(8, 2e-3)], Floor(t, np.full(11, 1.5e-3), "given"))
    (True, 0.003, 0.0015)
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(error_norm, dtype=float)
    rel = CONVERGENCE_RTOL * float(e[0])
    end = t[-1:]
    threshold = float(_thresholds(end, rel, floor)[-1])
    f_end = None
    if floor is not None:
        last = floor.at(end)[-1]
        f_end = float(last) if math.isfinite(last) else None
    ok = bool(np.all(np.isfinite(e))) and float(e[-1]) <= threshold
    return ok, threshold, f_end


def convergence(t: FloatArray, error_norm: FloatArray, floor: Floor | None = None) -> Convergence:
    """The convergence test (definition in the module docstring).

    Parameters
    ----------
    t : ndarray, shape (T,)
        Output times.
    error_norm : ndarray, shape (T,)
        ``||e(t)||``.
    floor : Floor, optional
        The regularisation floor; None: the relative test alone.

    Returns
    -------
    Convergence
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(error_norm, dtype=float)
    ok, threshold, f_end = end_test(t, e, floor)
    e0, final = float(e[0]), float(e[-1])
    rel = CONVERGENCE_RTOL * e0
    finite = bool(np.all(np.isfinite(e)))
    ctime = None
    if ok:
        thr_t = _thresholds(t, rel, floor)
        above = np.flatnonzero(~(e <= thr_t))
        ctime = float(t[0]) if not above.size else float(t[above[-1] + 1])
    what = (f"max({CONVERGENCE_RTOL:g} ||e(0)||, {FLOOR_FACTOR:g} x the regularisation floor "
            f"{number(f_end)})" if f_end is not None and FLOOR_FACTOR * f_end > rel
            else f"{CONVERGENCE_RTOL:g} ||e(0)||")
    if not finite:
        msg = "||e|| is not finite along the run."
    elif ok:
        msg = (f"||e|| fell from {number(e0)} to {number(final)} at t = {number(t[-1])} "
               f"(threshold {what} = {number(threshold)}).")
    else:
        msg = (f"Not converged within the horizon: ||e(T)|| = {number(final)} at t = {number(t[-1])} "
               f"exceeds {what} = {number(threshold)} (||e(0)|| = {number(e0)}).")
    method = ("simulated: ||e(T)|| against max(CONVERGENCE_RTOL ||e(0)||, FLOOR_FACTOR floor(T)), "
              f"CONVERGENCE_RTOL = {CONVERGENCE_RTOL:g}, FLOOR_FACTOR = {FLOOR_FACTOR:g}; floor: "
              + (floor.method if floor is not None else "not known (relative test alone)"))
    return Convergence(ok, e0, final, threshold, rel, f_end, ctime, msg, method)


def _field(formation: Formation, law, eps: float):
    """The float closed-loop field when the floor is defined for this law and formation."""
    from bearingcert.dynamics.laws import get_law
    from bearingcert.proofs.prefix.field import closed_loop_field

    if formation.moving_leaders or formation.psi_is_zero:
        return None
    n_states = (formation.n - formation.n_leaders) * formation.dimension
    if n_states > FLOOR_MAX_STATES:
        return None
    law = get_law(law)
    a, b = law.effective_gains(*formation.gains)
    if not (law.pattern_certifiable or b == 0.0) or (b > 0.0 and not eps > 0.0):
        return None
    return closed_loop_field(formation, a=a, b=b, eps=eps if b > 0.0 else 1.0)


def equilibrium_error(field, formation: Formation, t: float, x_start: FloatArray | None = None
                      ) -> tuple[float, FloatArray | None]:
    """``||x_eq(t) - x*||``: Newton's method on the frozen-time field from ``x_start``.

    Parameters
    ----------
    field : ClosedLoopField
        The float closed loop.
    formation : Formation
        The formation (its targets).
    t : float
        The frozen time.
    x_start : ndarray, optional
        The follower state to start from (default the target).

    Returns
    -------
    tuple
        The floor (NaN when Newton's method does not converge to an equilibrium within
        ``FLOOR_MAX_FRACTION`` of the shortest target edge) and the equilibrium (or None).
    """
    nl = formation.n_leaders
    target = np.asarray(formation.targets[nl:], dtype=float).ravel()
    x = target.copy() if x_start is None else np.array(x_start, dtype=float)
    lengths = np.linalg.norm(formation.targets[formation.edges[:, 1]]
                             - formation.targets[formation.edges[:, 0]], axis=1)
    reach = FLOOR_MAX_FRACTION * float(lengths.min())
    with np.errstate(all="ignore"):
        for _ in range(FLOOR_NEWTON_ITERATIONS):
            F = np.asarray(field.f(t, x), dtype=float)
            try:
                dx = np.linalg.solve(np.asarray(field.jacobian(t, x), dtype=float), -F)
            except np.linalg.LinAlgError:
                return math.nan, None
            if not np.all(np.isfinite(dx)):
                return math.nan, None
            x = x + dx
            if np.linalg.norm(x - target) > reach:
                return math.nan, None
            if np.linalg.norm(dx) <= 1e-13 * (1.0 + np.linalg.norm(x)):
                return float(np.linalg.norm(x - target)), x
    return math.nan, None


def regularisation_floor(formation: Formation, t: FloatArray | float, *, law="compensated",
                         eps: float | None = None, samples: int | None = None) -> Floor | None:
    """The regularisation floor of a formation under a law, sampled over ``t``.

    Parameters
    ----------
    formation : Formation
        The formation (its gains, ``psi`` and targets).
    t : float or array_like
        One time (the floor there) or the output times of a run (the floor at ``samples``
        times spread over them, denser towards the end, and at the last one).
    law : str or ControlLaw
        The simulated law.
    eps : float, optional
        Regularisation (default the spec's).
    samples : int, optional
        How many sample times (default :data:`~bearingcert.tolerances.FLOOR_SAMPLES`).

    Returns
    -------
    Floor or None
        None where the floor is not defined (module docstring).

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> fl = regularisation_floor(load_formation("paper-case1"), 300.0)
    >>> f"{fl.value[0]:.3g}"
    '0.00202'
    """
    eps = float(formation.simulation.regularization if eps is None else eps)
    fld = _field(formation, law, eps)
    if fld is None:
        return None
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    if tt.size > 1:
        k = int(samples or FLOOR_SAMPLES)
        t0, t1 = float(tt[0]), float(tt[-1])
        s = 1.0 - (1.0 - np.linspace(0.0, 1.0, k)) ** 2     # denser towards the end
        tt = np.unique(np.r_[t0 + (t1 - t0) * s, t1])
    values = np.empty(tt.size)
    x = None
    for i, ti in enumerate(tt):
        values[i], found = equilibrium_error(fld, formation, float(ti), x)
        if found is None and x is not None:   # the warm start failed: from the target
            values[i], found = equilibrium_error(fld, formation, float(ti))
        x = found
    method = ("numerical: Newton's method on the frozen-time closed-loop field from the target "
              f"(float, {tt.size} time{'s' if tt.size > 1 else ''}, linear in between); eps = "
              f"{eps:g}, gains a = {fld.a:g}, b = {fld.b:g}")
    return Floor(tt, values, method)

"""The simulation held against the proof: the proven bound, convergence, the ball's entry time.

The compensation-free certificate is a proof about the regularised law that
is simulated (for every ``eps >= 0``), so the simulated error must stay under
the proven bound ``exp(-beta t) ||e(0)|| + int_0^t exp(-beta (t - s))
sqrt(n_f)(psitilde(s) + vtilde) ds`` up to the integrator's tolerance alone:
no regularisation-floor allowance is needed, and none is made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bearingcert.certificate.checks import (
    FAIL,
    INCONCLUSIVE,
    NOT_APPLICABLE,
    PASS,
    Check,
    fmt,
)
from bearingcert.checks.convergence import Floor, convergence
from bearingcert.checks.trajectory import trajectory_floor
from bearingcert.proofs.ball import ball_envelope
from bearingcert.proofs.start import ProofReport
from bearingcert.graph import collision_distance
from bearingcert.simulation.settings import SimulationSettings
from bearingcert.symbolic.expressions import TIME
from bearingcert.model.formation import Formation
from bearingcert.symbolic.backends import NUMPY_OPS, sympy_to_backend
from bearingcert.tolerances import (
    CONVERGENCE_RTOL,
    CORROBORATION_MAX_RTOL,
    FLOOR_FACTOR,
    DIVERGENCE_FACTOR,
    ENVELOPE_SAFETY,
)
from bearingcert.types import FloatArray

#: ``motion_check``'s default: the floor is computed there (None means "not known").
_COMPUTE = object()

__all__ = ["Corroboration", "psitilde_on", "corroborate", "motion_check", "ball_entry_time",
           "law3_ball_entry_time"]


@dataclass(frozen=True)
class Corroboration:
    """The simulated error against the proven bound.

    Attributes
    ----------
    applicable : bool
        A proof covers the start (else the comparison is for reference only).
    status : str
        ``pass``, ``fail``, ``inconclusive`` or ``not-applicable``.
    message : str
        One sentence with the numbers.
    max_ratio : float or None
        ``max ||e(t)|| / bound(t)`` on the output grid.
    worst_time : float or None
        Where the ratio is largest.
    tolerance : str
        The numerical tolerance allowed, in words.
    method : str
        How it was compared.
    """

    applicable: bool
    status: str
    message: str
    max_ratio: float | None
    worst_time: float | None
    tolerance: str
    method: str

    def to_dict(self) -> dict[str, Any]:
        """Return the comparison as JSON-ready data.

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def check(self) -> Check:
        """The corroboration as a certificate check.

        Returns
        -------
        Check
        """
        return Check("corroboration", "The simulation under the proven bound", self.status,
                     self.message, self.method, self.tolerance,
                     {"max_ratio": self.max_ratio, "worst_time": self.worst_time,
                      "applicable": self.applicable}, role="corroboration")


def psitilde_on(formation: Formation, t: FloatArray) -> FloatArray:
    """``|psitilde(t)|`` on a grid.

    Parameters
    ----------
    formation : Formation
        The formation.
    t : ndarray
        Times.

    Returns
    -------
    ndarray
    """
    t = np.asarray(t, dtype=float)
    with np.errstate(all="ignore"):
        values = sympy_to_backend(formation.bound, {TIME: t}, NUMPY_OPS)
    return np.abs(np.broadcast_to(np.asarray(values, dtype=float), t.shape)).copy()


def proven_bound(formation: Formation, proof: ProofReport, t: FloatArray,
                 e0: float) -> FloatArray | None:
    """The certificate's bound on ``||e(t)||`` on a grid, or None without a ball.

    Parameters
    ----------
    formation : Formation
        The formation.
    proof : ProofReport
        The a-priori proof.
    t : ndarray
        Output times.
    e0 : float
        ``||e(0)||``.

    Returns
    -------
    ndarray or None
    """
    ball = proof.ball
    bounds = []
    if ball.beta is not None and (proof.ball_holds or not proof.holds):
        vt = ball.vtilde if math.isfinite(ball.vtilde) else 0.0
        dist = math.sqrt(formation.n_followers) * (psitilde_on(formation, t) + vt)
        bounds.append(ball_envelope(t, e0, ball.beta, dist))
    if proof.pattern is not None and proof.pattern.holds and (proof.pattern_holds
                                                             or not proof.holds):
        bounds.append(proof.pattern.envelope(t, e0))
    q = proof.prefix
    if q is not None and q.holds and (proof.prefix_holds or not proof.holds):
        # the enclosure on [0, T] (its boxes' ||e||), the pattern envelope from T
        bounds.append(q.envelope(t))
    # each bound is proven where its route holds: the simulation must stay under both
    return np.minimum.reduce(bounds) if bounds else None


def corroborate(formation: Formation, proof: ProofReport, traj: Any,
                settings: SimulationSettings) -> tuple[Corroboration, dict[str, FloatArray]]:
    """Hold the simulated error against the proven bound.

    Parameters
    ----------
    formation : Formation
        The formation.
    proof : ProofReport
        The a-priori proof.
    traj : Trajectory
        The simulation.
    settings : SimulationSettings
        Its settings (the tolerances allowed come from ``rtol`` and ``atol``).

    Returns
    -------
    Corroboration
    dict of str to ndarray
        Series for the reports: ``bound`` and ``tolerance`` (when available).
    """
    t = np.asarray(traj.t, dtype=float)
    enorm = np.asarray(traj.error_norm, dtype=float)
    tol = ENVELOPE_SAFETY * (settings.rtol * enorm
                             + settings.atol * math.sqrt(formation.n * formation.dimension))
    tol_text = (f"{ENVELOPE_SAFETY:g} (rtol ||e|| + atol sqrt(n p)) with rtol = "
                f"{settings.rtol:g}, atol = {settings.atol:g}: the integrator's error only")
    method = "simulated, compared at every output time (corroboration, not proof)"
    bound = proven_bound(formation, proof, t, float(enorm[0]))
    if bound is None:
        return Corroboration(False, NOT_APPLICABLE, "No proven bound to compare with: the start "
                             "is not in a certified invariant ball.", None, None, tol_text,
                             method), {}
    series = {"bound": bound, "tolerance": tol}
    ratio = enorm / np.maximum(bound, np.finfo(float).tiny)
    excess = enorm - bound - tol
    k = int(np.argmax(excess))
    worst = int(np.argmax(ratio))
    over = bool(excess[k] > 0)
    applicable = proof.holds
    if not applicable:
        status = NOT_APPLICABLE
        msg = (f"The proof does not cover the start, so there is no promise; for reference "
               f"||e(t)|| {'exceeds' if over else 'stays below'} the ball's bound "
               f"(largest ratio {fmt(ratio[worst])} at t = {fmt(t[worst])}).")
    elif settings.rtol > CORROBORATION_MAX_RTOL:
        status = INCONCLUSIVE
        msg = (f"rtol = {settings.rtol:g} is too loose to corroborate a proof (at most "
               f"{CORROBORATION_MAX_RTOL:g}): the simulation cannot tell.")
    elif getattr(traj.stats, "accuracy_warning", ""):
        status = INCONCLUSIVE
        msg = (f"The run is not accurate ({traj.stats.accuracy_warning}): it cannot "
               "corroborate the proof, nor contradict it.")
    elif over:
        status = FAIL
        msg = (f"||e(t)|| = {fmt(enorm[k])} at t = {fmt(t[k])} exceeds the proven bound "
               f"{fmt(bound[k])} beyond the integrator's tolerance ({fmt(tol[k])}).")
    else:
        status = PASS
        msg = (f"||e(t)|| stays under the proven bound at every output time (largest ratio "
               f"{fmt(ratio[worst])} at t = {fmt(t[worst])}).")
    return Corroboration(applicable, status, msg, float(ratio[worst]), float(t[worst]),
                         tol_text, method), series


def motion_check(formation: Formation, traj: Any, proof_holds: bool,
                 floor: Floor | None | object = _COMPUTE) -> Check:
    """Convergence (fixed leaders) or boundedness (moving leaders) of the simulated run.

    Parameters
    ----------
    formation : Formation
        The formation.
    traj : Trajectory
        The simulation.
    proof_holds : bool
        When a proof covers the start, a run that has not settled within the
        horizon is not a failure (the proof says where it goes); the check
        is then evidence.
    floor : Floor, optional
        The run's regularisation floor, None when it is not known
        (:func:`bearingcert.checks.trajectory_floor`; computed here when not given).
        Convergence is :func:`bearingcert.checks.convergence.convergence`.

    Returns
    -------
    Check
    """
    t = np.asarray(traj.t, dtype=float)
    enorm = np.asarray(traj.error_norm, dtype=float)
    e0, final = float(enorm[0]), float(enorm[-1])
    finite = bool(np.all(np.isfinite(enorm)))
    peak = float(np.nanmax(enorm))
    diverge_at = DIVERGENCE_FACTOR * max(e0, 1.0)
    min_len = float(np.min(traj.min_edge_length))
    collide = collision_distance(formation.targets, formation.edges)
    values = {"e0": e0, "final_error": final, "max_error": peak,
              "divergence_threshold": diverge_at, "min_edge_length": min_len,
              "collision_distance": collide}
    role = "evidence" if proof_holds else "motion"
    if formation.moving_leaders:
        key, title = "boundedness", "Boundedness in simulation (moving leaders)"
        method = "simulated: largest ||e|| over the last half against the first half"
        late = float(np.nanmax(enorm[t >= 0.5 * t[-1]]))
        early = float(np.nanmax(enorm[t <= 0.5 * t[-1]]))
        values.update({"max_error_last_half": late, "max_error_first_half": early})
        tol_text = "max over t >= T/2 of ||e|| <= max(||e(0)||, max over t <= T/2 of ||e||)"
    else:
        key, title = "convergence", "Convergence in simulation (fixed leaders)"
        test = convergence(t, enorm, trajectory_floor(traj, formation) if floor is _COMPUTE
                           else floor)
        method = test.method
        values.update({"threshold": test.threshold, "relative_threshold": test.relative_threshold,
                       "floor": test.floor_at_end, "convergence_time": test.convergence_time})
        tol_text = (f"||e(T)|| <= max({CONVERGENCE_RTOL:g} ||e(0)||, {FLOOR_FACTOR:g} x the "
                    "regularisation floor at T)")
    if min_len <= collide:
        return Check(key, title, FAIL, f"Collision: an edge length fell to {fmt(min_len)}.",
                     method, tol_text, values, "motion")
    if not finite or peak > diverge_at:
        return Check(key, title, FAIL, f"The error diverged: max ||e|| = {fmt(peak)} > "
                     f"{fmt(diverge_at)}.", method, tol_text, values, "motion")
    if formation.moving_leaders:
        ok = late <= max(e0, early)
        msg = (f"max ||e|| over the last half of the run = {fmt(late)} "
               f"{'<=' if ok else '>'} {fmt(max(e0, early))} (||e(0)|| = {fmt(e0)}).")
    else:
        ok, msg = test.converged, test.message
    status = PASS if ok else (INCONCLUSIVE if proof_holds else FAIL)
    return Check(key, title, status, msg, method, tol_text, values, role)


def ball_entry_time(traj: Any, proof: ProofReport) -> float | None:
    """The first output time from which the proof covers the simulated state.

    The ball certificate holds for a start ``x(t0)`` when ``||e(t0)||`` is below
    the geometric limit and an invariant ball exists (the disturbance's sup over
    ``[t0, inf)`` is at most the one over ``[0, inf)`` that was used); the other
    parts of the proof must hold (they do not depend on the start). The sliding-pattern
    certificate holds for every start inside its radius (it needs nothing of psitilde).

    Parameters
    ----------
    traj : Trajectory
        The simulation.
    proof : ProofReport
        The a-priori proof.

    Returns
    -------
    float or None
        None when the proof's other parts fail or the run never enters the ball.
    """
    sr = proof.start_radius
    return None if sr is None else _first_inside(traj, sr.radius)


def law3_ball_entry_time(traj: Any, proof: ProofReport) -> float | None:
    """The first output time from which the simulated state lies in the ball the sliding-pattern
    certificate proves for law (3) (``eps -> 0``) when no practical radius of the simulated
    law is proven on it (evidence: the simulated trajectory, a law-(3) ball).

    Parameters
    ----------
    traj : Trajectory
        The simulation.
    proof : ProofReport
        The a-priori proof.

    Returns
    -------
    float or None
        None without such a ball (or when :func:`ball_entry_time` already covers it).
    """
    p, a1 = proof.pattern, proof.assumption1
    if (p is None or p.radius_rate is None or a1 is None or a1.holds is not True
            or (p.eps > 0 and p.radius_practical is not None) or p.eps == 0):
        return None
    return _first_inside(traj, min(p.radius, a1.radius))


def _first_inside(traj: Any, radius: float) -> float | None:
    """The first output time with ``||e|| < radius`` (None when the run never gets there)."""
    inside = np.asarray(traj.error_norm, dtype=float) < radius
    return float(np.asarray(traj.t)[int(np.argmax(inside))]) if inside.any() else None


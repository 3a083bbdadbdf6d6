"""The certificate: one verdict with its evidence, decided on typed results.

:func:`certify` runs the rigidity analysis, the a-priori proof
(:mod:`bearingcert.proofs.start`), the paper's gain conditions, the
simulation and the trajectory checks on one formation, and decides:

``certified``
    A proof covers the spec's start, for all t >= 0: ``B_ff`` proven
    nonsingular; the law's b-term dissipative (law (3), the regularised law
    for every ``eps >= 0``, the plain law); ``||e(0)||`` inside a proven
    invariant ball (the compensation-free certificate); ``psitilde`` (and
    ``||v||``) bounded on ``[0, inf)``, and for fixed leaders ``psitilde -> 0``;
    Assumption 1 proven on the ball for every t; the gains inside
    ``gain_limits``; with ``u_max``, the a-priori input bound below it. And the
    simulation corroborates it: it stays under the proven bound up to the
    integrator's tolerance.
``empirical``
    No proof covers the start, but the simulation converges (fixed leaders)
    or stays bounded (moving leaders); when it enters the certified ball the
    certificate says when.
``failed``
    Not unique (proven), diverged, not converged within the horizon, a
    collision; or, loudly, a proof holds and the simulation leaves its bound.
``inconclusive``
    A numerical failure (integrator, solver) or a question no method could
    decide (uniqueness, a proof's corroboration).

Nothing sampled along a trajectory decides ``certified``: Assumptions 1, 2
and 4 along the run, and the paper's own conditions (8)/(18) evaluated with
the sigma and S0 they use, are shown as evidence.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from bearingcert.certificate.checks import (
    FAIL,
    INCONCLUSIVE,
    PASS,
    Check,
    fmt,
)
from bearingcert.certificate.promise import (
    ball_entry_time,
    corroborate,
    law3_ball_entry_time,
    motion_check,
    psitilde_on,
)
from bearingcert.certificate.next_steps import next_steps
from bearingcert.certificate.verdict import decide_verdict, headline
from bearingcert.dynamics.laws import get_law
from bearingcert.errors import (
    ArgumentError,
    BearingCertError,
    IntegrationError,
    SolverError,
)
from bearingcert.proofs.start import prove_start
from bearingcert.simulation.settings import (
    SETTING_NAMES,
    SimulationSettings,
    resolve_settings,
    split_overrides,
)
from bearingcert.model.loader import FormationLike, as_formation
from bearingcert.symbolic.cas import certificate_time_budget, search_time_budget
from bearingcert.types import FloatArray, Objective
from bearingcert.tolerances import CONVERGENCE_RTOL, FLOOR_FACTOR

from bearingcert.certificate.builders import (
    _figure_runs,
    _paper_condition_check,
    _proof_checks,
    _trajectory_checks,
    _uniqueness_check,
)
from bearingcert.certificate.model import (
    FIGURE_RUNS_MAX_ROBOTS,
    Certificate,
    CertifySettings,
    SimulationRecord,
    environment_versions,
    spec_summary,
)

__all__ = [
    "certify",
]

# --------------------------------------------------------------------------- certify


class _Stages:
    """The one timer of :func:`certify`: ``with stage(key, message):`` says the message
    (progress) and records the block's wall time in ``timings[key]`` (even when it raises)."""

    def __init__(self, timings: dict[str, float], say: Callable[[str], None]) -> None:
        self.timings, self.say = timings, say

    @contextlib.contextmanager
    def __call__(self, key: str, message: str | None = None) -> Iterator[None]:
        if message is not None:
            self.say(message)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[key] = time.perf_counter() - t0


def certify(
    formation: FormationLike,
    *,
    settings: CertifySettings | None = None,
    simulation: SimulationSettings | None = None,
    objective: Objective | None = None,
    margin: float | None = None,
    progress: Callable[[str], None] | None = None,
    **overrides: Any,
) -> Certificate:
    """Certify a formation: rigidity, the a-priori proof, gains, simulation, one verdict.

    Parameters
    ----------
    formation : Formation or str or path-like
        The formation (see :func:`bearingcert.model.load_formation`).
        A shipped formation's name or a spec file's path is loaded
        (:func:`bearingcert.model.as_formation`).
    settings : CertifySettings, optional
        The gain-design objective and margin.
    simulation : SimulationSettings, optional
        Replaces the spec's ``simulation`` section.
    objective : str, optional
        Overrides ``settings.objective``.
    margin : float, optional
        Overrides ``settings.margin``.
    progress : callable, optional
        Called with a short description at the start of each step.
    **overrides
        Simulation settings (``horizon``, ``rtol``, ``regularization`` ...),
        combined with ``simulation`` (keywords win). An unknown keyword is an
        ``ArgumentError``.

    Returns
    -------
    Certificate

    Raises
    ------
    SpecError
        If the spec is unusable.
    ArgumentError
        For an unknown or bad setting.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> cert = certify(load_formation("square"))
    >>> cert.verdict, cert.check("ball").status
    ('certified', 'pass')
    """
    formation = as_formation(formation)
    from bearingcert.checks.trajectory import analyze_trajectory
    from bearingcert.gains import analyze_gains
    from bearingcert.rigidity import analyze_rigidity
    from bearingcert.simulation import Simulator

    base = settings or CertifySettings()
    settings = CertifySettings(objective=base.objective if objective is None else objective,
                               margin=base.margin if margin is None else float(margin))
    split_overrides(overrides, SETTING_NAMES)
    say = progress or (lambda _msg: None)
    timings: dict[str, float] = {}
    stage = _Stages(timings, say)
    checks: list[Check] = []

    # the simulation's settings and law first: bad overrides fail before any work
    sim_settings = resolve_settings(formation, simulation, **overrides)
    law = get_law(sim_settings.law)
    eps = sim_settings.regularization

    # 1. rigidity ----------------------------------------------------------------
    rig = rig_error = None
    with stage("rigidity_s", "rigidity: lambda_min(B_ff) and its proof"):
        try:
            rig = analyze_rigidity(formation, rigorous=True)
        except (BearingCertError, ArithmeticError) as err:
            if isinstance(err, ArgumentError):
                raise
            rig_error = err
    checks.append(_uniqueness_check(rig, rig_error))
    lam_lower = None if rig is None or rig.status != "unique" else rig.lambda_min_lower_bound

    # 2-3. every rigorous search of the proof and the gain analysis together within
    # PROOF_TIME_BUDGET_S (a limit of effort: what runs out is "not proven")
    with search_time_budget(certificate_time_budget()):
        # 2. the a-priori proof -------------------------------------------------------
        with stage("proof_s", "proof: invariant ball, Assumption 1 for all t, sups on [0, inf)"):
            proof = prove_start(formation, lam_lower, law, eps)
        checks.extend(_proof_checks(formation, proof))

        # 3. the paper's conditions and the gain design -------------------------------
        gains = gain_error = None
        with stage("gains_s", "gains: the paper's conditions, admissible region (cvxpy + Clarabel)"):
            try:
                gains = analyze_gains(formation, rigidity=rig, objective=settings.objective,
                                      margin=settings.margin, proof=proof)
            except (SolverError, ArithmeticError) as err:
                gain_error = err

    # 4. simulation -----------------------------------------------------------------
    traj = partial = None
    failure = failure_time = None
    with stage("simulation_s",
               f"simulation: {sim_settings.integrator} over [0, {sim_settings.horizon:g}]"):
        try:
            traj = Simulator(formation, sim_settings).run()
        except IntegrationError as err:
            failure, failure_time, partial = err.reason, err.time, err.partial
    record = SimulationRecord(sim_settings, law.describe(eps),
                              traj.stats if traj is not None else
                              (partial.stats if partial is not None else None),
                              failure, failure_time)
    tol_text = f"rtol = {sim_settings.rtol:g}, atol = {sim_settings.atol:g}"
    if failure is not None:
        collision = "collision" in failure.lower()
        checks.append(Check(
            "integration", "Integration of the closed loop", FAIL if collision else INCONCLUSIVE,
            f"The integrator stopped{'' if failure_time is None else f' at t = {fmt(failure_time)}'}"
            f": {failure}.", f"{sim_settings.integrator} (simulated)", tol_text,
            {"reason": failure, "time": failure_time}, "corroboration"))
    elif traj.stats.accuracy_warning:
        # a run whose own error estimate exceeds its tolerance is not evidence either way
        checks.append(Check(
            "integration", "Integration of the closed loop", INCONCLUSIVE,
            f"{traj.stats.integrator} reached t = {fmt(sim_settings.horizon)} in "
            f"{traj.stats.steps} steps, but it is not accurate: {traj.stats.accuracy_warning}; "
            "the run can neither corroborate nor contradict anything.",
            f"{sim_settings.integrator} (simulated)", tol_text,
            {"steps": traj.stats.steps, "error_estimate": traj.stats.error_estimate,
             "error_tolerance": traj.stats.error_tolerance}, "corroboration"))
    else:
        checks.append(Check(
            "integration", "Integration of the closed loop", PASS,
            f"{traj.stats.integrator} reached t = {fmt(sim_settings.horizon)} in "
            f"{traj.stats.steps} steps ({law.describe(eps)}).",
            f"{sim_settings.integrator} (simulated)", tol_text,
            {"steps": traj.stats.steps}, "corroboration"))

    # 5. the simulation against the proof, and the evidence along it ----------------
    trep = corroboration = entry = law3_entry = None
    series: dict[str, FloatArray] = {}
    if traj is not None:
        with stage("trajectory_checks_s", "checks along the trajectory (evidence)"):
            trep = analyze_trajectory(traj, formation)
        corroboration, series = corroborate(formation, proof, traj, sim_settings)
        series["proven"] = np.array([proof.holds])
        checks.append(corroboration.check())
        checks.append(motion_check(formation, traj, proof.holds, trep.floor))
        if not proof.holds:
            entry = ball_entry_time(traj, proof)
            law3_entry = law3_ball_entry_time(traj, proof) if entry is None else None
        checks.extend(_trajectory_checks(trep))
        series["psitilde"] = psitilde_on(formation, np.asarray(traj.t, dtype=float))
    figure_runs = None
    if traj is not None and formation.n <= FIGURE_RUNS_MAX_ROBOTS:
        with stage("figure_runs_s",
                   "figures: the run on a finer grid, and the other law from the same start"):
            figure_runs = _figure_runs(formation, sim_settings, law)
    if gains is not None:
        post = trep.min_edge_length if trep is not None and formation.spec.sigma == "auto" \
            else None
        checks.append(_paper_condition_check(gains, post, law.paper_conditions))
    elif gain_error is not None:
        checks.append(Check("paper_condition", "Paper's condition (as published)", INCONCLUSIVE,
                            f"The gain analysis did not finish: {gain_error}.",
                            "gain analysis (cvxpy/Clarabel)"))

    verdict = decide_verdict(checks)
    reasons = [headline(verdict, checks, formation.moving_leaders, entry, law3_entry)]
    for c in checks:
        if c.role != "evidence" and c.status in (FAIL, INCONCLUSIVE) \
                and c.message.rstrip(".") not in reasons[0]:
            reasons.append(c.message)
    notes = [f"The proof is about {law.title} for every eps >= 0 (classical solutions); the "
             f"simulation integrates {law.describe(eps)}, which the same proof covers, so no "
             "regularisation allowance is made when they are compared."]
    if gains is not None and getattr(gains, "apriori", None) is not None:
        notes.append("The paper-style radii (corrected paper and sharpened conditions) assume no "
                     "follower edge's bearing error is exactly 0 at any time; law (3) slides on "
                     "xi = 0 in finite time, so they are reported, not used as a proof.")
    if trep is not None and trep.regularisation_floor is not None:
        notes.append(f"With eps = {eps:g} the simulated error does not go to 0: it follows the "
                     "frozen-time equilibrium next to the target, at the regularisation floor "
                     f"{fmt(trep.regularisation_floor)} at t = {fmt(sim_settings.horizon)} "
                     "(it grows as psitilde decays, and shrinks with eps; docs/theory.md section "
                     f"18); the run converged when ||e(T)|| <= max({CONVERGENCE_RTOL:g} ||e(0)||, "
                     f"{FLOOR_FACTOR:g} x the floor).")
    if entry is not None:
        sr = proof.start_radius
        notes.append(f"From t = {fmt(entry)} s on the simulated state lies in the certified ball: "
                     f"from then on convergence{'' if sr is None else sr.within()} is proven, "
                     "if the simulation is accurate.")
    # the implemented controller (the spec's implementation: section): evidence, not the verdict
    from bearingcert.implementation.compare import compare_implementation

    with stage("implementation_s"):
        implementation = compare_implementation(
            formation, traj if traj is not None else partial, sim_settings)
    if implementation is None:
        timings.pop("implementation_s")  # no implementation section: nothing was timed
    else:
        notes.append(implementation.note)
    steps = next_steps(verdict, formation, proof, checks, rig, entry, law3_entry)
    return Certificate(
        name=formation.name, verdict=verdict, reasons=tuple(reasons), notes=tuple(notes),
        next_steps=tuple(steps),
        checks=tuple(checks), spec=spec_summary(formation), rigidity=rig, gains=gains,
        proof=proof, simulation=record, trajectory_report=trep, corroboration=corroboration,
        entry_time=entry, settings=settings, versions=environment_versions(), timings=timings,
        formation=formation, trajectory=traj if traj is not None else partial,
        trajectory_complete=traj is not None, series=series, figure_runs=figure_runs,
        implementation=implementation)

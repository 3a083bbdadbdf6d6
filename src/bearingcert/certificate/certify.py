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
import platform
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np

from bearingcert.certificate.checks import (
    FAIL,
    INCONCLUSIVE,
    NOT_APPLICABLE,
    PASS,
    Check,
    fmt,
    status_of,
)
from bearingcert.certificate.promise import (
    Corroboration,
    ball_entry_time,
    corroborate,
    law3_ball_entry_time,
    motion_check,
    psitilde_on,
)
from bearingcert.certificate.verdict import decide_verdict, headline
from bearingcert.dynamics.laws import get_law
from bearingcert.errors import (
    ArgumentError,
    BearingCertError,
    IntegrationError,
    SolverError,
)
from bearingcert.proofs.start import ProofReport, apriori_section, prove_start
from bearingcert.jsonutil import to_jsonable
from bearingcert.simulation.settings import (
    SETTING_NAMES,
    SimulationSettings,
    resolve_settings,
    split_overrides,
)
from bearingcert.spec.formation import Formation
from bearingcert.symbolic.cas import certificate_time_budget, search_time_budget
from bearingcert.types import FloatArray, Objective, Verdict

__all__ = [
    "CERTIFICATE_SCHEMA_VERSION",
    "TIMING_KEYS",
    "CertifySettings",
    "SimulationRecord",
    "Certificate",
    "FigureRuns",
    "FIGURE_RUNS_MAX_ROBOTS",
    "certify",
    "environment_versions",
    "strip_timings",
    "is_timing_key",
    "spec_summary",
]

#: Version of the certificate's JSON layout (``schema/certificate.schema.json``).
CERTIFICATE_SCHEMA_VERSION = 4
#: Keys holding wall-clock durations, and the evaluation engine of a simulation (which
#: depends on this machine's compiler and cache, not on the numbers); dropped from
#: deterministic outputs.
TIMING_KEYS = frozenset({"wall_time_s", "time_s", "elapsed_s", "solve_time_s", "solve_time",
                         "setup_time_s", "build_time_s", "timings", "evaluation"})
#: Packages whose versions a certificate records.
_VERSIONED = ("bearingcert", "casadi", "cvxpy", "clarabel", "numpy", "scipy", "sympy",
              "matplotlib", "jinja2", "scikit-sundae", "numba")


@dataclass(frozen=True)
class CertifySettings:
    """Settings of a certification run beyond the simulation's.

    Attributes
    ----------
    objective : str
        Gain-design objective for the recommended gains.
    margin : float
        Relative margin required of the recommended gains.
    """

    objective: Objective = "max-rate"
    margin: float = 0.1

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"objective": self.objective, "margin": self.margin}


@dataclass(frozen=True)
class SimulationRecord:
    """What was simulated and how it went.

    Attributes
    ----------
    settings : SimulationSettings
        The resolved settings.
    law : str
        The simulated law, in words (with ``eps``).
    stats : SolverStats or None
        The integrator's statistics (None when it failed without a partial run).
    failure : str or None
        The failure's reason.
    failure_time : float or None
        When it failed.
    """

    settings: SimulationSettings
    law: str
    stats: Any = None
    failure: str | None = None
    failure_time: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Return the record as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"settings": self.settings.model_dump(), "law": self.law,
                "stats": None if self.stats is None else to_jsonable(self.stats),
                "error": None if self.failure is None else
                {"reason": self.failure, "time": self.failure_time}}


#: Formations with at most this many robots get the figure runs (:class:`FigureRuns`).
FIGURE_RUNS_MAX_ROBOTS = 60
#: The figure runs' output grid is this many times finer than the spec's.
FIGURE_RUNS_REFINE = 10
#: ... with at most this many output points.
FIGURE_RUNS_MAX_POINTS = 6001


@dataclass(frozen=True, eq=False)
class FigureRuns:
    """Two extra runs for the figures of a small formation (never part of the verdict).

    Attributes
    ----------
    dense : Trajectory or None
        The certified run again on an output grid :data:`FIGURE_RUNS_REFINE`
        times finer (same law, integrator and tolerances): a fast transient
        drawn as a curve.
    other : Trajectory or None
        The other law from the same start on the same grid: the plain bearing
        law against law (3) (law (3) when the plain law was certified); the
        part before a failure when it failed.
    other_law : str
        Its registered name.
    other_text : str
        Its description.
    other_failure : str or None
        Why the other run stopped early, if it did.
    other_failure_time : float or None
        When.
    """

    dense: Any
    other: Any
    other_law: str
    other_text: str
    other_failure: str | None = None
    other_failure_time: float | None = None

    def to_dict(self, certified: Any = None) -> dict[str, Any]:
        """Return a summary of the comparison run as JSON-ready data.

        Parameters
        ----------
        certified : Trajectory, optional
            The certified run, for its figures beside the other law's.

        Returns
        -------
        dict
        """
        def figures(traj: Any) -> dict[str, Any]:
            if traj is None:
                return {"final_error": None, "peak_input": None, "horizon": None}
            u = np.asarray(traj.control, dtype=float)[:, traj.n_leaders:]
            return {"final_error": float(traj.error_norm[-1]),
                    "peak_input": float(np.nanmax(u)) if u.size else 0.0,
                    "horizon": float(traj.t[-1])}

        return to_jsonable({
            "law": self.other_law, "description": self.other_text,
            "points": None if self.other is None else int(np.asarray(self.other.t).size),
            "other": figures(self.other), "certified": figures(certified),
            "failure": None if self.other_failure is None
            else {"reason": self.other_failure, "time": self.other_failure_time},
            "note": "for the figures only (the same start under the other law); not part of "
                    "the verdict"})


@dataclass(frozen=True, eq=False)
class Certificate:
    """The outcome of :func:`certify`: one verdict with all its evidence.

    Attributes
    ----------
    name : str
        The spec's name.
    verdict : {'certified', 'empirical', 'failed', 'inconclusive'}
        The verdict.
    reasons : tuple of str
        One sentence each, with numbers; the first is the headline.
    notes : tuple of str
        What the verdict covers and caveats that do not change it.
    checks : tuple of Check
        Every item of evidence, with its role.
    spec : Mapping
        Summary of the spec as the user wrote it (:func:`spec_summary`).
    rigidity : RigidityReport or None
        Uniqueness (Lemma 1).
    gains : GainReport or None
        The paper's conditions (8)/(18) with the sigma and S0 they use, the
        admissible region and the recommended gains.
    proof : ProofReport or None
        The a-priori proof for all t (None when rigidity could not run).
    simulation : SimulationRecord
        What was simulated.
    trajectory_report : TrajectoryReport or None
        The checks along the simulated trajectory (evidence).
    corroboration : Corroboration or None
        The simulation against the proven bound.
    entry_time : float or None
        For an unproven start: the first time the simulated state lies in the
        certified ball (from then on convergence is proven, if the simulation
        is accurate).
    settings : CertifySettings
        The certification settings.
    versions : Mapping of str to str
        Versions of Python and the numerical packages.
    timings : Mapping of str to float
        Wall-clock durations of the steps (excluded from deterministic outputs).
    formation : Formation
        The formation (not serialised).
    trajectory : Trajectory or None
        The simulated trajectory, or the part before a failure (not serialised).
    trajectory_complete : bool
        False when ``trajectory`` is partial.
    series : Mapping of str to ndarray
        Time series for the figures (the proven bound, the tolerance; not serialised).
    figure_runs : FigureRuns or None
        Small formations: the dense re-run and the other law's run for the
        figures (``comparison`` in the JSON; never part of the verdict).
    implementation : ImplementationComparison or None
        With an ``implementation:`` section: the continuous law against the
        implemented controller (``implementation`` in the JSON; evidence, never
        part of the verdict).
    """

    name: str
    verdict: Verdict
    reasons: tuple[str, ...]
    notes: tuple[str, ...]
    checks: tuple[Check, ...]
    spec: Mapping[str, Any]
    rigidity: Any
    gains: Any
    proof: ProofReport | None
    simulation: SimulationRecord
    trajectory_report: Any
    corroboration: Corroboration | None
    entry_time: float | None
    settings: CertifySettings
    versions: Mapping[str, str]
    timings: Mapping[str, float] = field(default_factory=dict)
    formation: Formation | None = field(default=None, repr=False)
    trajectory: Any = field(default=None, repr=False)
    trajectory_complete: bool = True
    series: Mapping[str, FloatArray] = field(default_factory=dict, repr=False)
    figure_runs: FigureRuns | None = field(default=None, repr=False)
    implementation: Any = field(default=None, repr=False)

    @property
    def exit_code(self) -> int:
        """The CLI exit code: 0 certified, 1 empirical or failed, 3 inconclusive."""
        return {"certified": 0, "empirical": 1, "failed": 1, "inconclusive": 3}[self.verdict]

    @property
    def headline(self) -> str:
        """The one-sentence reason shown in the verdict box."""
        return self.reasons[0] if self.reasons else ""

    @property
    def gain_report(self) -> Any:
        """The gain analysis (an alias of :attr:`gains` kept for the figures)."""
        return self.gains

    def check(self, key: str) -> Check | None:
        """Return the check with this key, or None.

        Parameters
        ----------
        key : str
            The check's key.

        Returns
        -------
        Check or None
        """
        return next((c for c in self.checks if c.key == key), None)

    def apriori(self) -> dict[str, Any]:
        """The a-priori figures in one flat section (``certificate.json``'s ``apriori``).

        Returns
        -------
        dict
        """
        return apriori_section(self.formation, self.proof,
                               getattr(self.gains, "apriori", None))

    def _key_rows(self) -> list[tuple[str, str]]:
        """The certificate's key numbers, labelled (for the notebook and LaTeX views)."""
        rows = [("verdict", self.verdict)]
        rig = self.rigidity
        if rig is not None:
            rows.append(("lambda_min(B_ff)", f"{fmt(rig.lambda_min)} (proven >= "
                                             f"{fmt(rig.lambda_min_lower_bound)})"
                         if rig.lambda_min_lower_bound is not None else
                         f"{fmt(rig.lambda_min)} ({rig.status})"))
        a, b = (self.formation.gains if self.formation is not None
                else (self.spec.get("gains", {}).get("a"), self.spec.get("gains", {}).get("b")))
        rows.append(("gains a, b", f"{fmt(a)}, {fmt(b)}"))
        g = self.gains
        if g is not None:
            rows.append(("kappa1 (8), kappa2 (18)", f"{fmt(g.kappa1)}, {fmt(g.kappa2)} "
                                                    f"(a b = {fmt(g.ab)})"))
            rec = g.recommended
            if rec.a is not None:
                rows.append(("recommended a, b", f"{fmt(rec.a)}, {fmt(rec.b)} ({rec.objective})"))
        proof = self.proof
        if proof is not None:
            ball = proof.ball
            rows.append(("||e(0)||, geometric limit", f"{fmt(ball.e0_norm)}, {fmt(ball.radius)}"))
            rows.append(("invariant ball r, rate beta",
                         f"{fmt(ball.r)}, {fmt(ball.beta)}" if ball.beta is not None else "none"))
        ap = getattr(g, "apriori", None) if g is not None else None
        if ap is not None:
            rows.append(("paper-style radii (conditional)",
                         f"{fmt(ap.paper.radius)} (corrected paper), {fmt(ap.sharpened.radius)} "
                         "(sharpened)"))
        if self.trajectory is not None:
            rows.append(("||e(T)||", f"{fmt(float(self.trajectory.error_norm[-1]))} at t = "
                                     f"{fmt(float(self.trajectory.t[-1]))}"))
        return rows

    def __repr__(self) -> str:
        """One line: name, verdict and the headline (shortened)."""
        head = self.headline if len(self.headline) <= 300 else self.headline[:297] + "..."
        return f"Certificate({self.name!r}, verdict={self.verdict!r}, headline={head!r})"

    def _repr_html_(self) -> str:
        """The verdict box and the key numbers, for notebooks."""
        import html

        colours = {"certified": ("#dafbe1", "#1a7f37"), "empirical": ("#fff8c5", "#9a6700"),
                   "failed": ("#ffebe9", "#cf222e"), "inconclusive": ("#eaeef2", "#57606a")}
        fill, edge = colours.get(self.verdict, ("#ffffff", "#000000"))
        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>"
                       for k, v in self._key_rows()[1:])
        checks = "".join(
            f"<tr><td style='text-align:left'>{html.escape(c.title)}</td>"
            f"<td style='text-align:left'>{html.escape(c.role)}</td>"
            f"<td style='text-align:left;font-weight:600;color:"
            f"{ {'pass': '#1a7f37', 'fail': '#cf222e'}.get(c.status, '#57606a') }'>"
            f"{html.escape(c.status)}</td></tr>" for c in self.checks)
        return (f"<div class='bearingcert-certificate'><div style='border:3px solid {edge};"
                f"background:{fill};border-radius:8px;padding:0.5em 0.9em;margin:0.3em 0'>"
                f"<div style='font-weight:700;font-size:1.3em;color:{edge}'>"
                f"{html.escape(self.verdict.upper())}: {html.escape(self.name)}</div>"
                f"<div>{html.escape(self.headline)}</div></div>"
                f"<table>{rows}</table><details><summary>{len(self.checks)} checks</summary>"
                f"<table><tr><th>check</th><th>role</th><th>status</th></tr>{checks}</table>"
                "</details></div>")

    def to_latex(self) -> str:
        """A LaTeX table of the key numbers: lambda, kappas, radii, gains, verdict.

        Returns
        -------
        str
            A ``table`` environment (``booktabs`` rules).

        Examples
        --------
        >>> from bearingcert.spec import load_formation
        >>> tex = certify(load_formation("square")).to_latex()
        >>> print(tex.splitlines()[0])
        \\begin{table}[ht]
        >>> "certified" in tex
        True
        """
        special = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                   "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\^{}"}

        def esc(text: str) -> str:
            out = "".join(special.get(ch, ch) for ch in str(text))
            for a, b in (("||", r"$\|$"), (">=", r"$\geq$"), ("<=", r"$\leq$")):
                out = out.replace(a, b)
            return out

        lines = [r"\begin{table}[ht]", r"\centering", r"\begin{tabular}{ll}", r"\toprule",
                 r"quantity & value \\", r"\midrule"]
        lines += [f"{esc(k)} & {esc(v)} \\\\" for k, v in self._key_rows()]
        lines += [r"\bottomrule", r"\end{tabular}",
                  f"\\caption{{bearingcert certificate of {esc(self.name)}: "
                  f"{esc(self.verdict)}.}}", r"\end{table}"]
        return "\n".join(lines) + "\n"

    def to_dict(self, timings: bool = True) -> dict[str, Any]:
        """Return the certificate as JSON-ready data.

        Parameters
        ----------
        timings : bool
            Include wall-clock durations. The report files leave them out, so
            the same spec and version give byte-identical files.

        Returns
        -------
        dict
        """
        out = {
            "schema_version": CERTIFICATE_SCHEMA_VERSION,
            "name": self.name,
            "verdict": self.verdict,
            "reasons": list(self.reasons),
            "notes": list(self.notes),
            "exit_code": self.exit_code,
            "spec": dict(self.spec),
            "checks": [c.to_dict() for c in self.checks],
            "apriori": self.apriori(),
            "rigidity": None if self.rigidity is None else self.rigidity.to_dict(),
            "gains": None if self.gains is None else self.gains.to_dict(),
            "proof": None if self.proof is None else self.proof.to_dict(),
            "simulation": self.simulation.to_dict(),
            "trajectory": None if self.trajectory_report is None
            else self.trajectory_report.to_dict(),
            "corroboration": None if self.corroboration is None
            else self.corroboration.to_dict(),
            "entry_time": self.entry_time,
            "settings": {"certify": self.settings.to_dict(),
                         "simulation": self.simulation.settings.model_dump()},
            "versions": dict(self.versions),
            "comparison": None if self.figure_runs is None
            else self.figure_runs.to_dict(self.trajectory),
            "implementation": None if self.implementation is None
            else self.implementation.to_dict(),
        }
        data = to_jsonable(out)
        if timings:
            data["timings"] = to_jsonable(dict(self.timings))
            return data
        return strip_timings(data)


def is_timing_key(key: str) -> bool:
    """True for a key that holds a wall-clock duration (left out of deterministic files).

    Parameters
    ----------
    key : str
        A JSON key.

    Returns
    -------
    bool

    Examples
    --------
    >>> is_timing_key("wall_time_s"), is_timing_key("seconds_total"), is_timing_key("steps")
    (True, True, False)
    """
    return key in TIMING_KEYS or key.startswith("seconds_") or key.endswith("_seconds")


def strip_timings(data: Any) -> Any:
    """Drop wall-clock durations (keys in :data:`TIMING_KEYS`) from nested data.

    Parameters
    ----------
    data : Any
        JSON-ready data.

    Returns
    -------
    Any
        A copy without those keys.

    Examples
    --------
    >>> strip_timings({"a": 1, "stats": {"wall_time_s": 0.1, "steps": 5}})
    {'a': 1, 'stats': {'steps': 5}}
    """
    if isinstance(data, dict):
        return {k: strip_timings(v) for k, v in data.items() if not is_timing_key(k)}
    if isinstance(data, list):
        return [strip_timings(v) for v in data]
    return data


def environment_versions() -> dict[str, str]:
    """Return the versions of Python and of the packages a result depends on.

    Returns
    -------
    dict of str to str
        ``python`` and one entry per package; ``"not installed"`` when absent.

    Examples
    --------
    >>> sorted(environment_versions())[:3]
    ['bearingcert', 'casadi', 'clarabel']
    """
    out = {}
    for name in _VERSIONED:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = platform.python_version()
    return out


def spec_summary(formation: Formation) -> dict[str, Any]:
    """The spec as the user wrote it, for the report (ids as in the spec).

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    dict
    """
    s = formation.spec
    a, b = formation.gains
    dyn = {str(k): [str(v) for v in vals] for k, vals in (s.dynamics or {}).items()}
    return {
        "name": formation.name, "description": s.description, "notes": s.notes,
        "source": formation.source, "sha256": formation.sha256,
        "dimension": formation.dimension, "n": formation.n, "m": formation.m,
        "leaders": list(formation.leader_ids), "followers": list(formation.follower_ids),
        "moving_leaders": formation.moving_leaders,
        "leader_velocity": None if formation.leader_velocity is None
        else [str(v) for v in formation.leader_velocity],
        "dynamics": dyn, "bound": str(formation.bound), "psi_is_zero": formation.psi_is_zero,
        "gains": {"a": a, "b": b},
        "gain_limits": None if s.gain_limits is None else s.gain_limits.model_dump(),
        "u_max": s.u_max, "sigma": s.sigma, "S0": s.S0,
        "simulation": s.simulation.model_dump(),
    }


# --------------------------------------------------------------------------- checks


def _uniqueness_check(rig: Any, error: BaseException | None) -> Check:
    title = "Uniqueness (Lemma 1): B_ff nonsingular"
    if rig is None:
        return Check("uniqueness", title, INCONCLUSIVE,
                     f"The rigidity analysis did not finish: {error}.", "rigidity analysis",
                     role="proof")
    values = {"lambda_min": rig.lambda_min, "lambda_min_lower_bound": rig.lambda_min_lower_bound,
              "status": rig.status}
    if rig.status == "unique":
        return Check("uniqueness", title, PASS,
                     f"lambda_min(B_ff) >= {fmt(rig.lambda_min_lower_bound)} > 0, proven; float "
                     f"value {fmt(rig.lambda_min)}.", rig.method, "none (rigorous)", values,
                     "proof")
    if rig.status == "not unique":
        return Check("uniqueness", title, FAIL,
                     f"B_ff is singular, proven: {rig.reason}.".replace("..", "."), rig.method,
                     "none (exact)", values, "proof")
    return Check("uniqueness", title, INCONCLUSIVE, f"Uniqueness undecided: {rig.reason}."
                 .replace("..", "."), rig.method, values=values, role="proof")


def _proof_checks(f: Formation, proof: ProofReport) -> list[Check]:
    out = []
    law = get_law(proof.law)
    out.append(Check(
        "law", "The law is covered by the proof", PASS if proof.law_covered else FAIL,
        (f"{law.title}: its b-term is phi xi with phi >= 0, so the compensation-free "
         f"certificate covers it for every eps >= 0 (simulated: eps = {proof.eps:g}).")
        if proof.law_covered else
        f"{law.title}: not covered by the invariant-ball certificate.",
        "structure of the law (declared by its ControlLaw)", role="proof",
        values={"law": proof.law, "eps": proof.eps}))
    ball = proof.ball
    out.append(Check(
        "ball", "Start inside a proven invariant ball", PASS if ball.holds else FAIL,
        ball.reason[0].upper() + ball.reason[1:] + ".", ball.method, "none (exact rational)",
        {k: getattr(ball, k) for k in ("e0_norm", "radius", "r_min", "r", "beta", "sigma", "Y",
                                       "disturbance", "psitilde_sup", "vtilde")}, "proof"))
    ps = proof.psitilde_sup
    out.append(Check("psitilde_sup", "psitilde bounded on [0, inf)", status_of(ps.proven or None),
                     f"sup psitilde(t) over t >= 0 <= {fmt(ps.value)}, proven."
                     if ps.proven else f"No proven bound of psitilde on [0, inf): {ps.reason}",
                     ps.method, role="proof", values={"value": ps.value}))
    if proof.vtilde is not None:
        vt = proof.vtilde
        out.append(Check("leader_speed", "Leader speed bounded on [0, inf)",
                         status_of(vt.proven or None),
                         f"sup ||v(t)|| over t >= 0 <= {fmt(vt.value)}." if vt.proven
                         else f"No proven bound of ||v|| on [0, inf): {vt.reason}",
                         vt.method, role="proof", values={"vtilde": vt.value}))
    if proof.limit is not None:
        lim = proof.limit
        out.append(Check("psitilde_limit", "psitilde(t) -> 0 (fixed leaders converge)",
                         status_of(lim.vanishes),
                         "psitilde(t) -> 0 as t -> inf: the proven bound tends to 0."
                         if lim.vanishes else
                         (f"psitilde(t) tends to {lim.limit}, not 0: the proof gives an ultimate "
                          "bound, not convergence." if lim.vanishes is False else
                          f"psitilde(t) -> 0 is not proven ({lim.method}): the proof gives an "
                          "ultimate bound, not convergence."), lim.method, role="proof",
                         values={"limit": lim.limit}))
    a1 = proof.assumption1
    if a1 is None:
        out.append(Check("assumption1_all_time", "Assumption 1 for all t >= 0 on the ball",
                         INCONCLUSIVE, "Not attempted: no ball radius.", "none", role="proof"))
    else:
        out.append(Check("assumption1_all_time", "Assumption 1 for all t >= 0 on the ball",
                         status_of(a1.holds), a1.reason[0].upper() + a1.reason[1:] + ".",
                         a1.method, "none (interval arithmetic, outward rounding)",
                         {"radius": a1.radius, "holds": a1.holds,
                          "counterexample": a1.counterexample}, "proof"))
    out.append(Check("gain_limits", "Gains inside the spec's gain_limits",
                     PASS if proof.gain_limits_ok else FAIL,
                     proof.gain_limits_reason[0].upper() + proof.gain_limits_reason[1:] + ".",
                     "exact comparison", role="proof"))
    free = {name: tuple(par.range) for name, par in (f.spec.parameters or {}).items()
            if par.range[0] < par.range[1]}
    if free:
        ranges = ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in free.items())
        values = {"ranges": {k: list(v) for k, v in free.items()}}
        cls = proof.parameter_class
        if cls is None:
            out.append(Check(
                "parameter_class", "The declared class of dynamics is covered", INCONCLUSIVE,
                f"Not attempted: no ball radius to prove Assumption 1 on for the declared class "
                f"({ranges}).", "none", role="proof", values=values))
        else:
            out.append(Check(
                "parameter_class", "The declared class of dynamics is covered",
                status_of(cls.holds),
                f"Assumption 1 for the declared class ({ranges}), the parameters as interval "
                f"coordinates: {cls.reason}.", cls.method,
                "none (interval arithmetic, outward rounding)",
                {**values, "holds": cls.holds, "counterexample": cls.counterexample}, "proof"))
    inp = proof.inputs
    if inp.u_max is not None:
        out.append(Check("input_bound", "A-priori input bound below u_max", status_of(inp.holds),
                         f"||u_i|| <= {fmt(inp.bound)} a priori (max degree {inp.max_degree}) "
                         f"{'<=' if inp.holds else '>'} u_max = {fmt(inp.u_max)}.",
                         "closed form: max_i deg_i (2 a + b sup psitilde^2 / (2 sqrt(eps)))",
                         role="proof", values=inp.to_dict()))
    return _route_checks(out, proof)


#: Checks only the compensation-free ball needs (the sliding-pattern certificate does not
#: use psitilde's sup or its limit).
_BALL_ONLY = ("ball", "psitilde_sup", "psitilde_limit")


def _route_check(key: str, title: str, cert: Any, holds: bool, rigor: str,
                 fields: tuple[str, ...], unproven: str) -> Check:
    """The check of one certificate route (a proof step when it proves the start)."""
    status = PASS if holds else (FAIL if cert.attempted else NOT_APPLICABLE)
    msg = cert.reason[0].upper() + cert.reason[1:] + "."
    if cert.holds and not holds:
        msg += f" Assumption 1 on {unproven} is not proven."
    return Check(key, title, status, msg, cert.method, rigor,
                 {k: getattr(cert, k) for k in fields}, "proof" if holds else "evidence")


def _as_evidence(out: list[Check], keys: tuple[str, ...], why: str) -> list[Check]:
    return [replace(c, role="evidence", message=f"{c.message} Not needed: {why}.")
            if c.key in keys else c for c in out]


def _route_checks(out: list[Check], proof: ProofReport) -> list[Check]:
    """Add the sliding-pattern and transient checks; keep as proof steps only the route that proves.

    The verdict requires every proof check to pass: when the pattern certificate (or the
    validated transient) proves the start and the ball does not, the ball's own hypotheses are
    reported as evidence (not needed), never dropped.
    """
    p = proof.pattern
    if p is None:
        return out
    check = _route_check("pattern", "Start inside the sliding-pattern certified ball", p,
                         proof.pattern_holds, "none (verified Cholesky, outward-rounded "
                         "comparisons)", ("kappa0", "kappa_limit", "radius", "r", "rate",
                                          "practical_radius", "practical_rate", "patterns",
                                          "exact_ranks"), "its ball")
    if proof.pattern_holds and not proof.ball_holds:
        out = _as_evidence(out, _BALL_ONLY, "the sliding-pattern certificate proves the start")
    out = out + [check]
    q = proof.prefix
    if q is None:
        return out
    prefix = _route_check("prefix", "Validated transient on [0, T], then the pattern ball", q,
                          proof.prefix_holds, "none (ball arithmetic, python-flint arb)",
                          ("T", "steps", "width_at_T", "stopped_at", "e_T_upper", "min_edge"),
                          "the suffix's ball")
    if proof.prefix_holds and not (proof.ball_holds or proof.pattern_holds):
        # the start is outside both balls: their start checks are evidence, not proof steps
        out = _as_evidence(out, _BALL_ONLY + ("pattern",),
                           "the validated transient reaches the pattern ball")
    return out + [prefix]


def _paper_condition_check(gains: Any, posterior_sigma: float | None, law_paper: bool) -> Check:
    moving = gains.moving_leaders
    eq, kname = ("(18)", "kappa2") if moving else ("(8)", "kappa1")
    kappa = gains.kappa2 if moving else gains.kappa1
    ab = gains.ab
    values = {"ab": ab, kname: kappa, "S0": gains.S0, "sigma": gains.sigma,
              "sigma_source": gains.sigma_source, "lambda_min_used": gains.lambda_min_used}
    text = (f"The paper's condition {eq} with sigma = {fmt(gains.sigma)} "
            f"({gains.sigma_source}) and S0 = {fmt(gains.S0)}: a·b = {fmt(ab)} "
            f"{'>' if ab > kappa else '<='} {kname} = {fmt(kappa)}")
    if posterior_sigma is not None and posterior_sigma > 0:
        post = kappa * gains.sigma / posterior_sigma
        values.update({"sigma_posterior": posterior_sigma, f"{kname}_posterior": post})
        text += (f"; with the sigma the trajectory attains, {fmt(posterior_sigma)}, "
                 f"{kname} = {fmt(post)}")
    text += ". Its hypotheses (Assumptions 2 and 4 for all t) are not proven by it."
    if not law_paper:
        text = "The simulated law is not law (3): the paper's conditions are not about it. " + text
    return Check("paper_condition", f"Paper's condition {eq} (as published)",
                 PASS if ab > kappa and law_paper else FAIL, text,
                 "closed form with the rigorous lambda bound, the spec's S0 and a-priori sigma",
                 "strict inequality", values, "evidence")


def _trajectory_checks(trep: Any) -> list[Check]:
    out = []
    out.append(Check("assumption1", "Assumption 1 along the trajectory (sampled region)",
                     status_of(trep.assumption1_holds),
                     "||psi_i|| <= psitilde(t) on the region the trajectory visits, up to the "
                     "horizon." if trep.assumption1_holds else
                     "||psi_i|| exceeds psitilde(t) on the region the trajectory visits."
                     if trep.assumption1_holds is False else "Undecided on the visited region.",
                     trep.assumption1_method, values={"holds": trep.assumption1_holds}))
    first = trep.assumption2_first_violation
    out.append(Check("assumption2", "Assumption 2 along the trajectory: S(t) <= S0",
                     status_of(trep.assumption2_holds),
                     f"max S(t) = {fmt(trep.max_scale)} <= S0 = {fmt(trep.S0)}."
                     if trep.assumption2_holds else
                     f"S(t) reaches {fmt(trep.max_scale)} > S0 = {fmt(trep.S0)}"
                     + (f" (first at t = {fmt(first)})." if first is not None else "."),
                     trep.assumption2_method, "none (exact comparison of sampled values)",
                     {"S0": trep.S0, "max_scale": trep.max_scale}))
    out.append(Check("assumption4", "Assumption 4 along the trajectory: ||y_k(t)|| > sigma",
                     status_of(trep.assumption4_holds),
                     f"min ||y_k(t)|| = {fmt(trep.min_edge_length)} over the output and the dense "
                     f"check grid (sigma = {fmt(trep.sigma)}, {trep.sigma_source}).",
                     "simulated: output grid and the dense check grid (sampled)",
                     values={"min_edge_length": trep.min_edge_length, "sigma": trep.sigma}))
    return out


def _figure_runs(formation: Formation, settings: SimulationSettings, law: Any) -> FigureRuns:
    """The certified run on a finer grid and the other law from the same start (figures only)."""
    from bearingcert.simulation import Simulator

    points = min((settings.points - 1) * FIGURE_RUNS_REFINE + 1, FIGURE_RUNS_MAX_POINTS)
    fine = {"points": max(points, settings.points), "check_refine": 1}
    other = get_law(law.compared_with)
    dense = run = failure = failure_time = None
    try:
        dense = Simulator(formation, settings, **fine).run()
    except IntegrationError:
        dense = None
    try:
        run = Simulator(formation, settings, law=other.name, **fine).run()
    except IntegrationError as err:
        failure, failure_time, run = err.reason, err.time, err.partial
    return FigureRuns(dense, run, other.name, other.describe(settings.regularization), failure,
                      failure_time)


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
    formation: Formation,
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
    formation : Formation
        The formation (see :func:`bearingcert.spec.load_formation`).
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
    >>> from bearingcert.spec import load_formation
    >>> cert = certify(load_formation("square"))
    >>> cert.verdict, cert.check("ball").status
    ('certified', 'pass')
    """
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
        checks.append(motion_check(formation, traj, proof.holds))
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
    if entry is not None:
        notes.append(f"From t = {fmt(entry)} s on the simulated state lies in the certified ball: "
                     "from then on convergence is proven, if the simulation is accurate.")
    # the implemented controller (the spec's implementation: section): evidence, not the verdict
    from bearingcert.implementation.compare import compare_implementation

    with stage("implementation_s"):
        implementation = compare_implementation(
            formation, traj if traj is not None else partial, sim_settings)
    if implementation is None:
        timings.pop("implementation_s")  # no implementation section: nothing was timed
    else:
        notes.append(implementation.note)
    return Certificate(
        name=formation.name, verdict=verdict, reasons=tuple(reasons), notes=tuple(notes),
        checks=tuple(checks), spec=spec_summary(formation), rigidity=rig, gains=gains,
        proof=proof, simulation=record, trajectory_report=trep, corroboration=corroboration,
        entry_time=entry, settings=settings, versions=environment_versions(), timings=timings,
        formation=formation, trajectory=traj if traj is not None else partial,
        trajectory_complete=traj is not None, series=series, figure_runs=figure_runs,
        implementation=implementation)

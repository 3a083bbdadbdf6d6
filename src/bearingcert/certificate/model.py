"""The certificate's model: the typed result of :func:`~bearingcert.certificate.certify.certify`
(settings, the simulation's record, the figure runs, the certificate and its JSON), and the
helpers that keep wall times out of persisted files."""

from __future__ import annotations

import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

import numpy as np

from bearingcert.certificate.checks import (
    Check,
    fmt,
)
from bearingcert.certificate.promise import (
    Corroboration,
)
from bearingcert.certificate.next_steps import NextStep
from bearingcert.proofs.start import ProofReport
from bearingcert.proofs.summary import AprioriSummary, apriori_summary
from bearingcert.formatting import math_text
from bearingcert.jsonutil import to_jsonable
from bearingcert.simulation.settings import (
    SimulationSettings,
)
from bearingcert.model.formation import Formation
from bearingcert.types import FloatArray, Objective, Verdict

if TYPE_CHECKING:  # annotations only: the certificate's parts, imported where they are made
    from bearingcert.checks.trajectory import TrajectoryReport
    from bearingcert.gains.analyze import GainReport
    from bearingcert.implementation.compare import ImplementationComparison
    from bearingcert.rigidity.analyze import RigidityReport
    from bearingcert.simulation.trajectory import SolverStats, Trajectory

__all__ = [
    "CERTIFICATE_SCHEMA_VERSION",
    "TIMING_KEYS",
    "CertifySettings",
    "SimulationRecord",
    "Certificate",
    "FigureRuns",
    "FIGURE_RUNS_MAX_ROBOTS",
    "environment_versions",
    "strip_timings",
    "is_timing_key",
    "spec_summary",
    "SpecSummary",
]

#: Version of the certificate's JSON layout (``schema/certificate.schema.json``).
CERTIFICATE_SCHEMA_VERSION = 5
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
    stats: SolverStats | None = None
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

    dense: Trajectory | None
    other: Trajectory | None
    other_law: str
    other_text: str
    other_failure: str | None = None
    other_failure_time: float | None = None

    def to_dict(self, certified: Trajectory | None = None) -> dict[str, Any]:
        """Return a summary of the comparison run as JSON-ready data.

        Parameters
        ----------
        certified : Trajectory, optional
            The certified run, for its figures beside the other law's.

        Returns
        -------
        dict
        """
        def figures(traj: Trajectory | None) -> dict[str, Any]:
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
        Versions of Python and the numerical packages (in ``versions.json`` beside the
        report, not in the report files: :func:`bearingcert.reports.writer.write_report`).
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
    next_steps : tuple of NextStep
        The nearest ways to a certificate, computed (empty when certified;
        :mod:`bearingcert.certificate.next_steps`).
    """

    name: str
    verdict: Verdict
    reasons: tuple[str, ...]
    notes: tuple[str, ...]
    checks: tuple[Check, ...]
    spec: SpecSummary
    rigidity: RigidityReport | None
    gains: GainReport | None
    proof: ProofReport | None
    simulation: SimulationRecord
    trajectory_report: TrajectoryReport | None
    corroboration: Corroboration | None
    entry_time: float | None
    settings: CertifySettings
    versions: Mapping[str, str]
    timings: Mapping[str, float] = field(default_factory=dict)
    formation: Formation | None = field(default=None, repr=False)
    trajectory: Trajectory | None = field(default=None, repr=False)
    trajectory_complete: bool = True
    series: Mapping[str, FloatArray] = field(default_factory=dict, repr=False)
    figure_runs: FigureRuns | None = field(default=None, repr=False)
    implementation: ImplementationComparison | None = field(default=None, repr=False)
    next_steps: tuple[NextStep, ...] = ()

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

    def apriori(self) -> AprioriSummary:
        """The a-priori figures in one typed section (``certificate.json``'s ``apriori``).

        Returns
        -------
        AprioriSummary
        """
        return apriori_summary(self.formation, self.proof, getattr(self.gains, "apriori", None))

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
                else (self.spec.a, self.spec.b))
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
                                     f"{fmt(float(self.trajectory.t[-1]))} s"))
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
        >>> from bearingcert.model import load_formation
        >>> from bearingcert.certificate import certify
        >>> tex = certify(load_formation("square")).to_latex()
        >>> print(tex.splitlines()[0])
        \\begin{table}[ht]
        >>> "certified" in tex
        True
        """
        special = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                   "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\^{}"}

        def plain(text: str) -> str:
            return "".join(special.get(ch, ch) for ch in text).replace("||", r"$\|$")

        def esc(text: str) -> str:  # the figures' symbols (formatting.SYMBOLS) as mathematics
            return math_text(str(text), escape=plain)

        lines = [r"\begin{table}[ht]", r"\centering", r"\begin{tabular}{ll}", r"\toprule",
                 r"quantity & value \\", r"\midrule"]
        lines += [f"{esc(k)} & {esc(v)} \\\\" for k, v in self._key_rows()]
        lines += [r"\bottomrule", r"\end{tabular}",
                  f"\\caption{{bearingcert certificate of {esc(self.name)}: "
                  f"{esc(self.verdict)}.}}", r"\end{table}"]
        return "\n".join(lines) + "\n"

    def to_dict(self, timings: bool = True, versions: bool = True) -> dict[str, Any]:
        """Return the certificate as JSON-ready data.

        Parameters
        ----------
        timings : bool
            Include wall-clock durations. The report files leave them out, so
            the same spec and version give byte-identical files.
        versions : bool
            Include the versions of Python and the dependencies (``versions``).
            ``certificate.json`` leaves them out (they are in ``versions.json``
            beside it), so a dependency bump alone does not change it;
            ``bearingcert_version`` is always there.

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
            "next_steps": [s.to_dict() for s in self.next_steps],
            "exit_code": self.exit_code,
            "spec": self.spec.to_dict(),
            "checks": [c.to_dict() for c in self.checks],
            "apriori": self.apriori().to_dict(),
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
            "bearingcert_version": self.versions.get("bearingcert", "?"),
            "versions": dict(self.versions),
            "comparison": None if self.figure_runs is None
            else self.figure_runs.to_dict(self.trajectory),
            "implementation": None if self.implementation is None
            else self.implementation.to_dict(),
        }
        if not versions:
            del out["versions"]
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


@dataclass(frozen=True)
class SpecSummary:
    """The spec as the user wrote it, for the report (ids as in the spec).

    Attributes
    ----------
    name, description, notes, source, sha256 : str or None
        Identity and provenance.
    dimension, n, m : int
        Sizes.
    leaders, followers : tuple
        Spec ids.
    moving_leaders : bool
        The leaders move.
    leader_velocity : tuple of str or None
        The leaders' velocity expressions.
    dynamics : mapping of str to tuple of str
        ``psi`` rows by key (``default`` or a robot id).
    bound : str
        ``psitilde(t)``.
    psi_is_zero : bool
        No disturbance.
    a, b : float
        Gains.
    gain_limits : mapping or None
        ``{"a": [lo, hi], "b": [lo, hi]}`` as written.
    u_max : float or None
        Input limit.
    sigma, S0 : object
        As written (``auto``, a number or an interval).
    simulation : mapping
        The spec's simulation section.
    """

    name: str
    description: str | None
    notes: str | None
    source: str | None
    sha256: str | None
    dimension: int
    n: int
    m: int
    leaders: tuple[Any, ...]
    followers: tuple[Any, ...]
    moving_leaders: bool
    leader_velocity: tuple[str, ...] | None
    dynamics: Mapping[str, tuple[str, ...]]
    bound: str
    psi_is_zero: bool
    a: float
    b: float
    gain_limits: Mapping[str, Any] | None
    u_max: float | None
    sigma: Any
    S0: Any
    simulation: Mapping[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """``certificate.json``'s ``spec`` section.

        Returns
        -------
        dict
        """
        return {
            "name": self.name, "description": self.description, "notes": self.notes,
            "source": self.source, "sha256": self.sha256,
            "dimension": self.dimension, "n": self.n, "m": self.m,
            "leaders": list(self.leaders), "followers": list(self.followers),
            "moving_leaders": self.moving_leaders,
            "leader_velocity": None if self.leader_velocity is None
            else list(self.leader_velocity),
            "dynamics": {k: list(v) for k, v in self.dynamics.items()}, "bound": self.bound,
            "psi_is_zero": self.psi_is_zero, "gains": {"a": self.a, "b": self.b},
            "gain_limits": None if self.gain_limits is None else dict(self.gain_limits),
            "u_max": self.u_max, "sigma": self.sigma, "S0": self.S0,
            "simulation": dict(self.simulation),
        }


def spec_summary(formation: Formation) -> SpecSummary:
    """The spec as the user wrote it, for the report (ids as in the spec).

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    SpecSummary
    """
    s = formation.spec
    a, b = formation.gains
    dyn = {str(k): tuple(str(v) for v in vals) for k, vals in (s.dynamics or {}).items()}
    return SpecSummary(
        name=formation.name, description=s.description, notes=s.notes,
        source=formation.source, sha256=formation.sha256,
        dimension=formation.dimension, n=formation.n, m=formation.m,
        leaders=tuple(formation.leader_ids), followers=tuple(formation.follower_ids),
        moving_leaders=formation.moving_leaders,
        leader_velocity=None if formation.leader_velocity is None
        else tuple(str(v) for v in formation.leader_velocity),
        dynamics=dyn, bound=str(formation.bound), psi_is_zero=formation.psi_is_zero,
        a=a, b=b, gain_limits=None if s.gain_limits is None else s.gain_limits.model_dump(),
        u_max=s.u_max, sigma=s.sigma, S0=s.S0, simulation=s.simulation.model_dump())

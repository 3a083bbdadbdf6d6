"""The certificate: rigidity, gains, simulation and assumption checks, one verdict.

:func:`certify` runs every analysis of bearingcert on one formation and
decides one verdict:

``certified``
    ``B_ff`` is nonsingular by a rigorous bound; the applicable gain
    condition ((8) for fixed leaders, (18) for moving leaders) holds with the
    ``S_0`` and ``sigma`` it used (with ``sigma: auto`` the trajectory's
    smallest edge length); Assumptions 1, 2 and 4 hold along the simulated
    trajectory; and the simulation keeps the theorem's promise (below the
    envelope ``||e(0)|| exp(-atilde t / 2)`` for fixed leaders, inside
    Theorem 2's set at the end for moving leaders).
``empirical``
    Unique and convergent (fixed) or bounded (moving) in simulation, but a
    condition or an assumption check fails.
``failed``
    Not unique, diverged, not converged within the horizon, a collision; or
    the theorem's conditions hold and the simulation breaks its promise.
``inconclusive``
    A numerical failure (integrator, solver) or an unverifiable bound left
    the question open.

Every check records its method, tolerance and settings.

The regularised law. With ``eps = simulation.regularization > 0`` the
simulated compensation ``xi / (||xi||^2 + eps) psitilde^2`` is linear, not
singular, for ``||xi|| << sqrt(eps)``, so the error settles at a floor
instead of reaching zero. Linearising the closed loop about the target
(``xi_ij ~ P(z*_ij)(e_j - e_i) / d_ij``) and balancing the disturbance
(``||psi|| <= sqrt(n_f) psitilde``) against the linear gain
``a + b psitilde^2 / eps`` gives the quasi-static estimate
``floor(t) = sqrt(n_f) psitilde(t) d_max / ((a + b psitilde(t)^2 / eps) lambda)``
with ``d_max`` the longest target edge and ``lambda`` the ``lambda_min(B_ff)``
used. It is an estimate, not a bound; the comparison with the theorem's
promise allows for it and the certificate says so.
"""

from __future__ import annotations

import math
import platform
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np
import sympy as sp

from bearingcert.errors import (
    BearingCertError,
    InconclusiveError,
    IntegrationError,
    SolverError,
    SpecError,
)
from bearingcert.jsonutil import to_jsonable
from bearingcert.spec import Formation
from bearingcert.spec.expressions import TIME
from bearingcert.types import FloatArray, Verdict

__all__ = [
    "CERTIFICATE_SCHEMA_VERSION",
    "TIMING_KEYS",
    "Check",
    "CertifySettings",
    "Certificate",
    "certify",
    "decide_verdict",
    "regularization_floor",
    "environment_versions",
    "strip_timings",
]

#: Version of the certificate's JSON layout.
CERTIFICATE_SCHEMA_VERSION = 1
#: Keys holding wall-clock durations; dropped from deterministic outputs.
TIMING_KEYS = frozenset({"wall_time_s", "time_s", "elapsed_s", "solve_time_s", "solve_time",
                         "setup_time_s", "build_time_s", "timings"})

#: Packages whose versions a certificate records.
_VERSIONED = ("bearingcert", "casadi", "cvxpy", "clarabel", "numpy", "scipy", "sympy",
              "matplotlib", "jinja2")

#: Check statuses.
PASS, FAIL, INCONCLUSIVE, NOT_APPLICABLE = "pass", "fail", "inconclusive", "not-applicable"
#: Checks whose failure makes the verdict ``failed``.
_FAILURE_CLASS = ("uniqueness", "integration", "convergence", "boundedness", "promise")
#: Checks that must all pass for ``certified``.
_CERTIFICATION_CLASS = ("uniqueness", "integration", "condition", "assumption1", "assumption2",
                        "assumption4", "promise")


@dataclass(frozen=True)
class Check:
    """One item of evidence: what was checked, how, and what came out.

    Attributes
    ----------
    key : str
        Identifier (``uniqueness``, ``condition``, ``assumption1`` ...).
    title : str
        Human-readable name.
    status : {'pass', 'fail', 'inconclusive', 'not-applicable'}
        The outcome.
    message : str
        One sentence with the numbers.
    method : str
        How it was decided (exact, rigorous, numerical, sampled, simulated).
    tolerance : str
        The tolerance applied, in words ("none" when exact).
    values : dict
        The numbers behind the message.
    """

    key: str
    title: str
    status: str
    message: str
    method: str
    tolerance: str = "none"
    values: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Return the check as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"key": self.key, "title": self.title, "status": self.status,
                "message": self.message, "method": self.method, "tolerance": self.tolerance,
                "values": to_jsonable(dict(self.values))}


@dataclass(frozen=True)
class CertifySettings:
    """Settings of a certification run (the simulation's come from the spec unless overridden).

    Attributes
    ----------
    horizon, integrator, law, rtol, atol, regularization, points, max_steps : optional
        Overrides of the spec's ``simulation`` settings (None keeps the spec's).
    objective : str
        Gain-design objective for the recommended gains.
    margin : float
        Relative margin required of the recommended gains (``a b >= kappa (1 + margin)``).
    convergence_rtol : float
        Fixed leaders converge when the final ``||e||`` is at most
        ``convergence_rtol * ||e(0)||`` plus twice the regularisation floor
        (the floor's share capped at ``0.1 ||e(0)||``).
    divergence_factor : float
        Diverged when ``||e||`` exceeds ``divergence_factor * max(||e(0)||, 1)``.
    envelope_safety : float
        Factor on the integrator's tolerances allowed in the envelope comparison.
    collision_length : float
        An edge shorter than this (relative to the longest target edge) is a collision.
    """

    horizon: float | None = None
    integrator: str | None = None
    law: str | None = None
    rtol: float | None = None
    atol: float | None = None
    regularization: float | None = None
    points: int | None = None
    max_steps: int | None = None
    objective: str = "max-rate"
    margin: float = 0.1
    convergence_rtol: float = 1e-3
    divergence_factor: float = 10.0
    envelope_safety: float = 10.0
    collision_length: float = 1e-6

    def to_dict(self) -> dict[str, Any]:
        """Return the settings as JSON-ready data.

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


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
        Caveats that do not change the verdict (the regularisation floor).
    checks : tuple of Check
        Every item of evidence.
    spec : dict
        Summary of the spec (source, sha256, n, m, leaders, gains...).
    rigidity, gains, gains_posterior, simulation, trajectory_report : dict or None
        The rigidity, gain, simulation and trajectory analyses (``to_dict()``
        of their results); None when that step could not run.
        ``gains_posterior`` is the gain analysis re-run with the trajectory's
        smallest edge length as sigma.
    promise : dict
        The comparison of the simulation with the theorem's promise,
        including the regularisation floor used.
    settings : dict
        All settings of the run (certification and simulation).
    versions : dict
        Versions of Python and the numerical packages.
    timings : dict
        Wall-clock durations of the steps (excluded from deterministic outputs).
    formation : Formation
        The formation (not serialised; used by the reports).
    trajectory : object or None
        The simulated trajectory, or the part before an integration failure
        (not serialised; used by the reports).
    trajectory_complete : bool
        False when ``trajectory`` is the partial trajectory of a failed run.
    gain_report : object or None
        The gain analysis object with its admissible region (not serialised).
    series : dict
        Time series derived for the reports: ``envelope``, ``floor`` (not serialised).
    """

    name: str
    verdict: Verdict
    reasons: tuple[str, ...]
    notes: tuple[str, ...]
    checks: tuple[Check, ...]
    spec: Mapping[str, Any]
    rigidity: Mapping[str, Any] | None
    gains: Mapping[str, Any] | None
    gains_posterior: Mapping[str, Any] | None
    simulation: Mapping[str, Any] | None
    trajectory_report: Mapping[str, Any] | None
    promise: Mapping[str, Any]
    settings: Mapping[str, Any]
    versions: Mapping[str, str]
    timings: Mapping[str, float] = field(default_factory=dict)
    formation: Formation | None = field(default=None, repr=False)
    trajectory: Any = field(default=None, repr=False)
    trajectory_complete: bool = True
    gain_report: Any = field(default=None, repr=False)
    series: Mapping[str, FloatArray] = field(default_factory=dict, repr=False)

    @property
    def exit_code(self) -> int:
        """The CLI exit code: 0 certified, 1 empirical or failed, 3 inconclusive."""
        return {"certified": 0, "empirical": 1, "failed": 1, "inconclusive": 3}[self.verdict]

    @property
    def headline(self) -> str:
        """The one-sentence reason shown in the verdict box."""
        return self.reasons[0] if self.reasons else ""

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
            "rigidity": self.rigidity,
            "gains": self.gains,
            "gains_posterior": self.gains_posterior,
            "simulation": self.simulation,
            "trajectory": self.trajectory_report,
            "promise": dict(self.promise),
            "settings": dict(self.settings),
            "versions": dict(self.versions),
        }
        data = to_jsonable(out)
        if timings:
            data["timings"] = to_jsonable(dict(self.timings))
            return data
        return strip_timings(data)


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
        return {k: strip_timings(v) for k, v in data.items() if k not in TIMING_KEYS}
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


def regularization_floor(
    t: FloatArray,
    psitilde: FloatArray,
    *,
    a: float,
    b: float,
    eps: float,
    lambda_min: float,
    d_max: float,
    n_followers: int,
) -> FloatArray:
    """Quasi-static estimate of the error floor that regularisation (or b = 0) leaves.

    ``floor(t) = sqrt(n_f) psitilde(t) d_max / ((a + b psitilde(t)^2 / eps) lambda)``:
    the linearised closed loop's gain ``(a + b psitilde^2 / eps) lambda / d_max``
    balancing a disturbance of norm ``sqrt(n_f) psitilde``. Zero for the exact
    law (``eps = 0`` with ``b > 0``). An estimate, not a bound.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Times (only the shape is used; kept for clarity of the call).
    psitilde : ndarray, shape (T,)
        Assumption 1's bound on the grid.
    a, b : float
        The gains.
    eps : float
        The regularisation ``eps`` of the compensation term.
    lambda_min : float
        ``lambda_min(B_ff)`` used.
    d_max : float
        Longest edge of the target formation.
    n_followers : int
        Number of followers.

    Returns
    -------
    ndarray, shape (T,)

    Examples
    --------
    >>> f = regularization_floor(np.array([0.0]), np.array([1.0]), a=1.0, b=1.0, eps=1.0,
    ...                          lambda_min=1.0, d_max=1.0, n_followers=4)
    >>> float(f[0])
    1.0
    """
    psi = np.abs(np.asarray(psitilde, dtype=float)) * np.ones_like(np.asarray(t, dtype=float))
    if lambda_min <= 0 or not math.isfinite(lambda_min):
        return np.full_like(psi, np.inf)
    if b > 0 and eps == 0:
        return np.zeros_like(psi)
    gain = a + (b * psi**2 / eps if b > 0 else 0.0)
    return math.sqrt(n_followers) * psi * d_max / (gain * lambda_min)


# --------------------------------------------------------------------------- helpers


def _get(obj: Any, name: str, default: Any = None) -> Any:
    if obj is None:
        return default
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _num(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _fmt(x: Any, digits: int = 4) -> str:
    v = _num(x)
    if v is None:
        return "n/a" if x is None else str(x)
    if v == 0:
        return "0"
    if abs(v) >= 1e5 or abs(v) < 1e-3:
        return f"{v:.{digits - 1}e}"
    return f"{v:.{digits}g}"


def _psitilde_on(formation: Formation, t: FloatArray) -> FloatArray:
    expr = formation.bound
    if not expr.free_symbols:
        return np.full(t.shape, abs(float(expr)))
    fn = sp.lambdify(TIME, expr, "numpy")
    with np.errstate(all="ignore"):
        return np.abs(np.asarray(fn(t), dtype=float) * np.ones_like(t))


def _spec_summary(formation: Formation) -> dict[str, Any]:
    s = formation.spec
    a, b = formation.gains
    return {
        "name": formation.name,
        "description": s.description,
        "notes": s.notes,
        "source": formation.source,
        "sha256": formation.sha256,
        "dimension": formation.dimension,
        "n": formation.n,
        "m": formation.m,
        "leaders": list(formation.leader_ids),
        "followers": list(formation.follower_ids),
        "moving_leaders": formation.moving_leaders,
        "leader_velocity": None if formation.leader_velocity is None
        else [str(v) for v in formation.leader_velocity],
        "bound": str(formation.bound),
        "psi_is_zero": formation.psi_is_zero,
        "gains": {"a": a, "b": b},
        "gain_limits": None if s.gain_limits is None else s.gain_limits.model_dump(),
        "u_max": s.u_max,
        "sigma": s.sigma,
        "S0": s.S0,
        "simulation": s.simulation.model_dump(),
    }


def _report_dict(obj: Any) -> dict[str, Any] | None:
    if obj is None:
        return None
    data = obj.to_dict() if hasattr(obj, "to_dict") else obj
    return to_jsonable(data)


# --------------------------------------------------------------------------- checks


def _check_uniqueness(rig: Any, error: BaseException | None) -> Check:
    title = "Uniqueness (Lemma 1 / Assumption 3): B_ff nonsingular"
    if rig is None:
        return Check("uniqueness", title, INCONCLUSIVE,
                     f"The rigidity analysis did not finish: {error}.", "rigidity analysis")
    lam = _num(_get(rig, "lambda_min"))
    lb = _num(_get(rig, "lambda_min_lower_bound"))
    unique = _get(rig, "unique")
    lam_method = _get(rig, "lambda_min_method", "?")
    bound_method = _get(rig, "bound_method", None)
    values = {"lambda_min": lam, "lambda_min_lower_bound": lb, "unique": unique,
              "lambda_min_method": lam_method, "bound_method": bound_method}
    method = f"lambda_min by {lam_method}; lower bound by {bound_method or 'none'}"
    if unique is False:
        free = _get(rig, "free_followers") or []
        return Check("uniqueness", title, FAIL,
                     f"B_ff is singular (lambda_min = {_fmt(lam)}): the leaders and bearings do "
                     f"not fix the formation ({len(free)} follower(s) free).", method,
                     values=values)
    if unique is True and lb is not None and lb > 0:
        return Check("uniqueness", title, PASS,
                     f"lambda_min(B_ff) >= {_fmt(lb)} > 0 rigorously ({bound_method}); float "
                     f"value {_fmt(lam)}.", method, "rigorous (no tolerance)", values)
    numerically = _get(rig, "unique_numerical")
    values["unique_numerical"] = numerically
    if unique is True or numerically:
        return Check("uniqueness", title, INCONCLUSIVE,
                     f"lambda_min(B_ff) = {_fmt(lam)} (residual "
                     f"{_fmt(_get(rig, 'lambda_min_residual'))}) is a float estimate, not a "
                     f"rigorous bound ({bound_method or lam_method}).", method,
                     "float estimate with a residual-based error estimate", values)
    return Check("uniqueness", title, INCONCLUSIVE,
                 f"Uniqueness undecided: lambda_min = {_fmt(lam)}, no rigorous bound "
                 f"({bound_method}).", method, values=values)


def _theorem_section(gains: Mapping[str, Any], moving: bool) -> tuple[str, str, Mapping[str, Any]]:
    if moving:
        return "Theorem 2", "kappa2", gains.get("theorem2") or {}
    return "Theorem 1", "kappa1", gains.get("theorem1") or {}


def _check_condition(gains: Mapping[str, Any] | None, used: str, moving: bool,
                     error: BaseException | None, law: str) -> Check:
    eq = "(18)" if moving else "(8)"
    title = f"Gain condition {eq}: a b > {'kappa2' if moving else 'kappa1'}"
    if gains is None:
        return Check("condition", title, INCONCLUSIVE,
                     f"The gain analysis did not finish: {error}.", "gain analysis (cvxpy/Clarabel)")
    thm, kname, section = _theorem_section(gains, moving)
    kappa = _num(gains.get(kname))
    ab = _num(gains.get("ab"))
    sat = section.get("satisfied")
    values = {"ab": ab, kname: kappa, "S0": gains.get("S0"), "sigma": gains.get("sigma"),
              "sigma_source": gains.get("sigma_source"), "lambda_min_used": gains.get("lambda_min_used"),
              "margin": section.get("margin"), "evaluated_with": used}
    inputs = (f"S0 = {_fmt(gains.get('S0'))}, sigma = {_fmt(gains.get('sigma'))} "
              f"({used}), lambda_min = {_fmt(gains.get('lambda_min_used'))}")
    method = "closed form kappa from the rigidity bound, S0 and sigma"
    if law == "plain":
        return Check("condition", title, FAIL,
                     f"The simulated law is the plain bearing law (b = 0), which {thm} does not "
                     "cover.", method, values=values)
    if sat is True:
        return Check("condition", title, PASS,
                     f"a·b = {_fmt(ab)} > {kname} = {_fmt(kappa)} ({inputs}); margin "
                     f"a·b/{kname} = {_fmt(section.get('margin'))}.", method, "strict inequality",
                     values)
    if sat is False:
        return Check("condition", title, FAIL,
                     f"Not certified by {thm}: a·b = {_fmt(ab)} is below {kname} = {_fmt(kappa)} "
                     f"({inputs}).", method, "strict inequality", values)
    return Check("condition", title, INCONCLUSIVE,
                 f"Condition {eq} undecided ({kname} = {_fmt(kappa)}).", method, values=values)


def _check_assumption(key: str, title: str, holds: Any, method: str, message_ok: str,
                      message_bad: str, values: Mapping[str, Any], tolerance: str = "none") -> Check:
    if holds is True:
        return Check(key, title, PASS, message_ok, method, tolerance, values)
    if holds is False:
        return Check(key, title, FAIL, message_bad, method, tolerance, values)
    return Check(key, title, INCONCLUSIVE, f"{title}: undecided ({method}).", method, tolerance,
                 values)


# --------------------------------------------------------------------------- verdict


def decide_verdict(checks: tuple[Check, ...] | list[Check]) -> Verdict:
    """Decide the verdict from the checks.

    ``failed`` when a failure-class check (uniqueness, integration,
    convergence or boundedness, promise) failed; else ``inconclusive`` when
    the integration was inconclusive; else ``certified`` when every
    certification-class check passed; else ``empirical`` when one of them
    failed; else (some undecided, none failed) ``inconclusive``.

    Parameters
    ----------
    checks : sequence of Check
        The evidence.

    Returns
    -------
    str
        The verdict.

    Examples
    --------
    >>> ok = [Check(k, k, "pass", "", "m") for k in ("uniqueness", "integration", "condition",
    ...       "assumption1", "assumption2", "assumption4", "promise", "convergence")]
    >>> decide_verdict(ok)
    'certified'
    >>> decide_verdict(ok[:2] + [Check("condition", "c", "fail", "", "m")] + ok[3:])
    'empirical'
    """
    by_key = {c.key: c.status for c in checks}
    if any(by_key.get(k) == FAIL for k in _FAILURE_CLASS):
        return "failed"
    if by_key.get("integration") == INCONCLUSIVE:
        return "inconclusive"
    if by_key.get("convergence") == INCONCLUSIVE or by_key.get("boundedness") == INCONCLUSIVE:
        return "inconclusive"
    statuses = [by_key.get(k, INCONCLUSIVE) for k in _CERTIFICATION_CLASS]
    if all(s == PASS for s in statuses):
        return "certified"
    if any(s == FAIL for s in statuses):
        return "empirical"
    return "inconclusive"


def _clause(message: str) -> str:
    """A check's sentence as a clause: first letter lowered (unless a symbol), no final stop."""
    text = message.rstrip(".")
    if len(text) > 1 and text[0].isupper() and text[1].islower():
        text = text[0].lower() + text[1:]
    return text


def _headline(verdict: Verdict, checks: list[Check], moving: bool) -> str:
    by_key = {c.key: c for c in checks}
    motion = by_key.get("boundedness" if moving else "convergence")
    thm = "Theorem 2" if moving else "Theorem 1"
    if verdict == "certified":
        return (f"Certified by {thm}: {_clause(by_key['condition'].message)}, and the "
                "simulation keeps the promise.")
    if verdict == "failed":
        loud = by_key.get("promise")
        if loud is not None and loud.status == FAIL:
            return ("FAILED LOUDLY: the theorem's conditions hold but the simulation breaks its "
                    f"promise — {_clause(loud.message)}.")
        for key in _FAILURE_CLASS:
            c = by_key.get(key)
            if c is not None and c.status == FAIL:
                return f"Failed: {_clause(c.message)}."
    if verdict == "empirical":
        failing = [c for k in _CERTIFICATION_CLASS if (c := by_key.get(k)) and c.status == FAIL]
        word = "stayed bounded" if moving else "converged"
        tail = f" ({_clause(motion.message)})" if motion is not None else ""
        first = failing[0].message.rstrip(".")
        return f"{first}; the simulation {word} empirically{tail}."
    for c in checks:
        if c.status == INCONCLUSIVE:
            return f"Inconclusive: {_clause(c.message)}."
    return f"Verdict: {verdict}."


# --------------------------------------------------------------------------- certify


def certify(
    formation: Formation,
    *,
    horizon: float | None = None,
    integrator: str | None = None,
    law: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    regularization: float | None = None,
    points: int | None = None,
    max_steps: int | None = None,
    objective: str = "max-rate",
    margin: float = 0.1,
    settings: CertifySettings | None = None,
    progress: Callable[[str], None] | None = None,
) -> Certificate:
    """Certify a formation: rigidity, gains, simulation, assumptions, one verdict.

    Parameters
    ----------
    formation : Formation
        The formation (see :func:`bearingcert.spec.load_formation`).
    horizon, integrator, law, rtol, atol, regularization, points, max_steps : optional
        Overrides of the spec's simulation settings.
    objective : str
        Gain-design objective for the recommended gains (``max-rate`` ...).
    margin : float
        Relative margin of the recommended gains.
    settings : CertifySettings, optional
        All settings at once (the keyword overrides above are ignored when given).
    progress : callable, optional
        Called with a short description at the start of each step.

    Returns
    -------
    Certificate

    Raises
    ------
    SpecError
        If the spec is unusable (bad input).
    """
    import time

    from bearingcert.gains import analyze_gains
    from bearingcert.rigidity import analyze_rigidity
    from bearingcert.simulation import simulate

    if settings is None:
        settings = CertifySettings(horizon=horizon, integrator=integrator, law=law, rtol=rtol,
                                   atol=atol, regularization=regularization, points=points,
                                   max_steps=max_steps, objective=objective, margin=margin)
    say = progress or (lambda _msg: None)
    sim_spec = formation.simulation
    sim_settings = {
        "horizon": settings.horizon if settings.horizon is not None else sim_spec.horizon,
        "integrator": settings.integrator or sim_spec.integrator,
        "law": settings.law or sim_spec.law,
        "rtol": settings.rtol if settings.rtol is not None else sim_spec.rtol,
        "atol": settings.atol if settings.atol is not None else sim_spec.atol,
        "regularization": settings.regularization if settings.regularization is not None
        else sim_spec.regularization,
        "points": settings.points if settings.points is not None else sim_spec.points,
        "max_steps": settings.max_steps if settings.max_steps is not None
        else sim_spec.max_steps,
    }
    moving = formation.moving_leaders
    timings: dict[str, float] = {}
    checks: list[Check] = []

    # 1. rigidity -------------------------------------------------------------
    say("rigidity: lambda_min(B_ff) and its rigorous bound")
    t0 = time.perf_counter()
    rig = rig_error = None
    try:
        rig = analyze_rigidity(formation, rigorous=True)
    except SpecError:
        raise
    except (InconclusiveError, BearingCertError, ArithmeticError) as err:
        rig_error = err
    timings["rigidity_s"] = time.perf_counter() - t0
    checks.append(_check_uniqueness(rig, rig_error))
    rig_dict = _report_dict(rig)

    # 2. gains (a priori sigma) -------------------------------------------------
    say("gains: kappa1, kappa2, admissible region (cvxpy + Clarabel)")
    t0 = time.perf_counter()
    gain_obj = gain_error = None
    try:
        gain_obj = analyze_gains(formation, rigidity=rig, objective=settings.objective,
                                 margin=settings.margin)
    except SpecError:
        raise
    except (SolverError, InconclusiveError, BearingCertError, ArithmeticError) as err:
        gain_error = err
    timings["gains_s"] = time.perf_counter() - t0
    gains_prior = _report_dict(gain_obj)

    # 3. simulation -------------------------------------------------------------
    say(f"simulation: {sim_settings['integrator']} over [0, {sim_settings['horizon']:g}]")
    t0 = time.perf_counter()
    traj = sim_error = partial = None
    try:
        traj = simulate(formation, horizon=sim_settings["horizon"],
                        integrator=sim_settings["integrator"], law=sim_settings["law"],
                        rtol=sim_settings["rtol"], atol=sim_settings["atol"],
                        regularization=sim_settings["regularization"],
                        points=sim_settings["points"], max_steps=sim_settings["max_steps"])
    except IntegrationError as err:
        sim_error = err
        partial = getattr(err, "partial", None)
    timings["simulation_s"] = time.perf_counter() - t0

    # 4. trajectory analysis -----------------------------------------------------
    trep = None
    if traj is not None:
        from bearingcert.checks.trajectory import analyze_trajectory

        say("assumptions 1, 2, 4 along the trajectory")
        t0 = time.perf_counter()
        trep = analyze_trajectory(traj, formation)
        timings["assumptions_s"] = time.perf_counter() - t0
    trep_dict = _report_dict(trep)
    sim_dict = None
    if traj is not None:
        sim_dict = {"settings": sim_settings, "stats": _report_dict(traj.stats)}
    elif sim_error is not None:
        sim_dict = {"settings": sim_settings, "stats": None,
                    "error": {"reason": sim_error.reason, "time": sim_error.time}}

    # 5. posterior gains (sigma: auto -> the trajectory's smallest edge length) ----
    gains_post = None
    gain_post_obj = None
    sigma_auto = formation.spec.sigma == "auto"
    used = "as given in the spec" if not sigma_auto else "a priori: min over x* and x(0)"
    if sigma_auto and trep is not None and gains_prior is not None:
        sigma_post = _num(_get(trep, "min_edge_length"))
        if sigma_post is not None and sigma_post > 0:
            say("gains: re-evaluated with the posterior sigma")
            try:
                gain_post_obj = analyze_gains(
                    formation, rigidity=rig, objective=settings.objective, margin=settings.margin,
                    sigma=sigma_post,
                    sigma_source="posterior (smallest edge length along the simulated trajectory)")
                gains_post = _report_dict(gain_post_obj)
                used = "posterior: smallest edge length along the trajectory"
            except (SolverError, InconclusiveError) as err:
                gain_error = err
    decisive = gains_post if gains_post is not None else gains_prior
    if sigma_auto and traj is None:
        used += " (not confirmed: no trajectory)"
    checks.append(_check_condition(decisive, used, moving, gain_error, sim_settings["law"]))

    # 6. integration ------------------------------------------------------------
    stats = _report_dict(traj.stats) if traj is not None else None
    if sim_error is not None:
        reason = str(sim_error.reason)
        collision = "collision" in reason.lower()
        checks.append(Check(
            "integration", "Integration of the closed loop", FAIL if collision else INCONCLUSIVE,
            f"The integrator stopped{'' if sim_error.time is None else f' at t = {_fmt(sim_error.time)}'}:"
            f" {reason}.", f"{sim_settings['integrator']} (simulated)",
            f"rtol = {sim_settings['rtol']:g}, atol = {sim_settings['atol']:g}",
            {"reason": reason, "time": sim_error.time, **sim_settings}))
    else:
        checks.append(Check(
            "integration", "Integration of the closed loop", PASS,
            f"{_get(stats, 'integrator', sim_settings['integrator'])} reached t = "
            f"{_fmt(sim_settings['horizon'])} in {_get(stats, 'steps')} steps "
            f"(eps = {sim_settings['regularization']:g}).",
            f"{sim_settings['integrator']} (simulated)",
            f"rtol = {sim_settings['rtol']:g}, atol = {sim_settings['atol']:g}",
            {k: v for k, v in (stats or {}).items() if k not in TIMING_KEYS}))

    series: dict[str, FloatArray] = {}
    promise: dict[str, Any] = {"applicable": False}
    if traj is not None and trep is not None:
        checks.extend(_trajectory_checks(formation, trep, decisive, sigma_auto))
        motion, prom, series = _motion_and_promise(formation, traj, trep, decisive, rig, checks,
                                                   sim_settings, settings)
        checks.append(motion)
        promise = prom
        checks.append(Check("promise", promise["title"], promise["status"], promise["message"],
                            promise["method"], promise["tolerance"], promise["values"]))
    else:
        for key, title in (("assumption1", "Assumption 1"), ("assumption2", "Assumption 2"),
                           ("assumption4", "Assumption 4"),
                           ("boundedness" if moving else "convergence",
                            "Boundedness" if moving else "Convergence"),
                           ("promise", "Theorem's promise")):
            checks.append(Check(key, title, INCONCLUSIVE,
                                "Not checked: the simulation did not finish.", "simulated"))

    verdict = decide_verdict(checks)
    reasons = [_headline(verdict, checks, moving)]
    for c in checks:
        if c.status in (FAIL, INCONCLUSIVE) and c.message.rstrip(".") not in reasons[0]:
            reasons.append(c.message)
    notes = [promise["floor_note"]] if promise.get("floor_note") else []

    all_settings = {"certify": settings.to_dict(), "simulation": sim_settings,
                    "rigidity": {"rigorous": True},
                    "trajectory_analysis": "bearingcert.checks.trajectory.analyze_trajectory"
                    if traj is not None else None}
    return Certificate(
        name=formation.name,
        verdict=verdict,
        reasons=tuple(reasons),
        notes=tuple(notes),
        checks=tuple(checks),
        spec=_spec_summary(formation),
        rigidity=rig_dict,
        gains=gains_prior,
        gains_posterior=gains_post,
        simulation=sim_dict,
        trajectory_report=trep_dict,
        promise=promise,
        settings=all_settings,
        versions=environment_versions(),
        timings=timings,
        formation=formation,
        trajectory=traj if traj is not None else partial,
        trajectory_complete=traj is not None,
        gain_report=gain_post_obj if gain_post_obj is not None else gain_obj,
        series=series,
    )


def _trajectory_checks(formation: Formation, trep: Any, gains: Mapping[str, Any] | None,
                       sigma_auto: bool) -> list[Check]:
    out = []
    a1_method = str(_get(trep, "assumption1_method", "sampled on the output grid"))
    out.append(_check_assumption(
        "assumption1", "Assumption 1: ||psi_i(x_i, t)|| <= psitilde(t)",
        _get(trep, "assumption1_holds"), a1_method,
        f"||psi_i|| <= psitilde(t) on the region the trajectory visits ({a1_method}).",
        f"||psi_i|| exceeds psitilde(t) on the visited region ({a1_method}).",
        {"holds": _get(trep, "assumption1_holds"), "method": a1_method}))
    s0 = _num(_get(trep, "S0"))
    smax = _num(_get(trep, "max_scale"))
    out.append(_check_assumption(
        "assumption2", "Assumption 2: S(t) <= S0",
        _get(trep, "assumption2_holds"),
        str(_get(trep, "assumption2_method", "simulated (output grid)")),
        f"max S(t) = {_fmt(smax)} <= S0 = {_fmt(s0)}.",
        f"S(t) reaches {_fmt(smax)} > S0 = {_fmt(s0)}"
        + (f" (first at t = {_fmt(_get(trep, 'assumption2_first_violation'))})."
           if _get(trep, "assumption2_first_violation") is not None else "."),
        {"S0": s0, "max_scale": smax}))
    dmin = _num(_get(trep, "min_edge_length"))
    sigma = _num(_get(trep, "sigma"))
    if sigma_auto:
        ok_msg = (f"sigma: auto — the smallest edge length along the trajectory, "
                  f"{_fmt(dmin)}, is the (posterior) sigma used in the gain condition.")
    else:
        ok_msg = f"min ||y_k(t)|| = {_fmt(dmin)} > sigma = {_fmt(sigma)}."
    out.append(_check_assumption(
        "assumption4", "Assumption 4: ||y_k(t)|| > sigma",
        _get(trep, "assumption4_holds"),
        "simulated: output grid and the dense check grid (as for Assumption 2)",
        ok_msg, f"min ||y_k(t)|| = {_fmt(dmin)} is not above sigma = {_fmt(sigma)}.",
        {"min_edge_length": dmin, "sigma": sigma, "sigma_auto": sigma_auto}))
    return out


def _motion_and_promise(formation, traj, trep, gains, rig, checks, sim, settings):
    t = np.asarray(traj.t, dtype=float)
    enorm = np.asarray(traj.error_norm, dtype=float)
    e0 = float(enorm[0])
    final = float(enorm[-1])
    a, b = formation.gains
    if sim["law"] == "plain":
        b = 0.0
    eps = float(sim["regularization"])
    lam = _num(_get(gains, "lambda_min_used")) if gains else None
    if lam is None:
        lam = _num(_get(rig, "lambda_min_lower_bound")) or _num(_get(rig, "lambda_min")) or 0.0
    d_max = float(np.max(np.linalg.norm(formation.targets[formation.edges[:, 1]]
                                        - formation.targets[formation.edges[:, 0]], axis=1)))
    psit = _psitilde_on(formation, t)
    floor = regularization_floor(t, psit, a=a, b=b, eps=eps, lambda_min=lam, d_max=d_max,
                                 n_followers=formation.n_followers)
    floor_T = float(floor[-1]) if floor.size else 0.0
    finite_floor = floor_T if math.isfinite(floor_T) else float("nan")
    n, p = formation.n, formation.dimension
    tol = settings.envelope_safety * (sim["rtol"] * enorm + sim["atol"] * math.sqrt(n * p))
    series: dict[str, FloatArray] = {"floor": floor, "tolerance": tol, "psitilde": psit}

    floor_desc = ("quasi-static linearised estimate sqrt(n_f) psitilde(t) d_max / "
                  "((a + b psitilde(t)^2/eps) lambda_min), not a rigorous bound")
    if eps > 0 and b > 0:
        floor_note = (f"The simulated law is regularised (eps = {eps:g}): it differs from (3) for "
                      f"||xi|| near sqrt(eps) = {math.sqrt(eps):.3g}, which leaves an error floor "
                      f"estimated at {_fmt(finite_floor)} at t = {_fmt(t[-1])} "
                      f"({floor_desc}); the comparison with the theorem allows for it.")
    elif b == 0:
        floor_note = (f"Without compensation (b = 0) the disturbance leaves an error floor estimated "
                      f"at {_fmt(finite_floor)} at t = {_fmt(t[-1])} ({floor_desc}).")
    else:
        floor_note = "The simulated law is the paper's exact law (eps = 0): no error floor allowed."

    errs = np.asarray(traj.errors, dtype=float)
    finite = bool(np.all(np.isfinite(enorm)) and np.all(np.isfinite(errs)))
    diverge_at = settings.divergence_factor * max(e0, 1.0)
    diverged = (not finite) or bool(np.nanmax(enorm) > diverge_at)
    min_len = float(np.min(traj.min_edge_length))
    collision = min_len <= settings.collision_length * d_max
    motion_values = {"e0": e0, "final_error": final, "max_error": float(np.nanmax(enorm)),
                     "divergence_threshold": diverge_at, "min_edge_length": min_len,
                     "empirical_rate": _get(trep, "empirical_rate"), "floor_final": finite_floor}
    if not formation.moving_leaders:
        allowance = min(2.0 * finite_floor, 0.1 * e0) if math.isfinite(floor_T) else 0.0
        threshold = settings.convergence_rtol * e0 + allowance
        motion_values["threshold"] = threshold
        method = "simulated: final ||e|| against a threshold"
        tol_text = (f"||e(T)|| <= {settings.convergence_rtol:g}·||e(0)|| + "
                    "min(2·floor(T), 0.1·||e(0)||)")
        if collision:
            motion = Check("convergence", "Convergence (fixed leaders)", FAIL,
                           f"Collision: an edge length fell to {_fmt(min_len)}.", method, tol_text,
                           motion_values)
        elif diverged:
            motion = Check("convergence", "Convergence (fixed leaders)", FAIL,
                           f"The error diverged: max ||e|| = {_fmt(np.nanmax(enorm))} > "
                           f"{_fmt(diverge_at)}.", method, tol_text, motion_values)
        elif final <= threshold:
            motion = Check("convergence", "Convergence (fixed leaders)", PASS,
                           f"||e|| fell from {_fmt(e0)} to {_fmt(final)} at t = {_fmt(t[-1])} "
                           f"(threshold {_fmt(threshold)}).", method, tol_text, motion_values)
        else:
            motion = Check("convergence", "Convergence (fixed leaders)", FAIL,
                           f"Not converged within the horizon: ||e(T)|| = {_fmt(final)} at "
                           f"t = {_fmt(t[-1])} exceeds {_fmt(threshold)} (||e(0)|| = {_fmt(e0)}).",
                           method, tol_text, motion_values)
    else:
        half = t >= 0.5 * t[-1]
        late = float(np.nanmax(enorm[half]))
        radius = _num(_get(_get(gains, "theorem2"), "bound_radius")) if gains else None
        limit = 1.1 * max(e0, radius or 0.0) + (finite_floor if math.isfinite(floor_T) else 0.0)
        motion_values.update({"max_error_last_half": late, "limit": limit, "bound_radius": radius})
        method = "simulated: largest ||e|| over the last half of the run"
        tol_text = "max over t >= T/2 of ||e|| <= 1.1·max(||e(0)||, bound radius) + floor(T)"
        if collision:
            motion = Check("boundedness", "Boundedness (moving leaders)", FAIL,
                           f"Collision: an edge length fell to {_fmt(min_len)}.", method, tol_text,
                           motion_values)
        elif diverged or late > limit:
            motion = Check("boundedness", "Boundedness (moving leaders)", FAIL,
                           f"The error is not bounded: max ||e|| over the last half = {_fmt(late)}"
                           f" > {_fmt(limit)}.", method, tol_text, motion_values)
        else:
            motion = Check("boundedness", "Boundedness (moving leaders)", PASS,
                           f"max ||e|| over the last half of the run = {_fmt(late)} <= "
                           f"{_fmt(limit)} (||e(0)|| = {_fmt(e0)}).", method, tol_text,
                           motion_values)

    # the theorem's promise --------------------------------------------------------
    by_key = {c.key: c.status for c in checks}
    preconditions = all(by_key.get(k) == PASS for k in
                        ("uniqueness", "condition", "assumption1", "assumption2", "assumption4"))
    prom: dict[str, Any] = {"floor_note": floor_note, "floor_method": floor_desc,
                            "floor_final": finite_floor, "regularization": eps}
    if not formation.moving_leaders:
        rate = _num(_get(_get(gains, "theorem1"), "rate")) if gains else None
        title = "Theorem 1's promise: ||e(t)|| <= ||e(0)|| exp(-atilde t / 2)"
        method = "simulated, compared on the output grid"
        tol_text = (f"allowance floor(t) + {settings.envelope_safety:g}·(rtol·||e|| + "
                    f"atol·sqrt(n p))")
        values: dict[str, Any] = {"rate": rate, "e0": e0}
        if rate is not None and rate > 0:
            from bearingcert.gains import conditions

            env = np.asarray(conditions.envelope(t, e0, rate), dtype=float)
            series["envelope"] = env
            allowed = env + np.where(np.isfinite(floor), floor, 0.0) + tol
            excess = enorm - allowed
            k = int(np.argmax(excess))
            violated = bool(excess[k] > 0)
            ratio = enorm / np.maximum(allowed, np.finfo(float).tiny)
            values.update({"max_ratio_to_allowed": float(np.max(ratio)), "violated": violated,
                           "worst_time": float(t[k]), "worst_error": float(enorm[k]),
                           "worst_allowed": float(allowed[k])})
            if not preconditions:
                status = NOT_APPLICABLE
                msg = (f"The theorem's conditions do not all hold, so it promises nothing; for "
                       f"reference, ||e(t)|| {'exceeds' if violated else 'stays below'} the "
                       f"envelope with rate atilde = {_fmt(rate)} "
                       f"(largest ratio {_fmt(np.max(ratio))}).")
            elif violated:
                status = FAIL
                msg = (f"||e(t)|| = {_fmt(enorm[k])} at t = {_fmt(t[k])} exceeds the envelope plus "
                       f"allowance, {_fmt(allowed[k])} (atilde = {_fmt(rate)}).")
            else:
                status = PASS
                msg = (f"||e(t)|| stays below ||e(0)|| exp(-atilde t/2) plus the allowance on the "
                       f"whole grid (atilde = {_fmt(rate)}; largest ratio {_fmt(np.max(ratio))}).")
        else:
            status = NOT_APPLICABLE if not preconditions else INCONCLUSIVE
            msg = (f"No decaying envelope: Theorem 1's rate atilde = {_fmt(rate)} is not positive."
                   if rate is not None else "No rate available from the gain analysis.")
    else:
        thm2 = _get(gains, "theorem2") if gains else None
        radius = _num(_get(thm2, "bound_radius"))
        title = "Theorem 2's promise: ||e(T)||^2 <= 4 b^2 m^2 sigma^2 vtilde^2 / n"
        method = "simulated, final point of the run"
        tol_text = "allowance floor(T) + the integrator tolerance at T"
        values = {"bound_radius": radius, "final_error": final, "vtilde": _get(thm2, "vtilde")}
        if radius is not None:
            series["bound_radius"] = np.full(t.shape, radius)
            allowed = radius + (finite_floor if math.isfinite(floor_T) else 0.0) + float(tol[-1])
            inside = final <= allowed
            values.update({"allowed": allowed, "inside": inside})
            if not preconditions:
                status = NOT_APPLICABLE
                msg = (f"The theorem's conditions do not all hold, so it promises nothing; for "
                       f"reference, ||e(T)|| = {_fmt(final)} is "
                       f"{'inside' if inside else 'outside'} the radius {_fmt(radius)}.")
            elif inside:
                status = PASS
                msg = (f"||e(T)|| = {_fmt(final)} is inside Theorem 2's set (radius "
                       f"{_fmt(radius)}, allowance {_fmt(allowed)}).")
            else:
                status = FAIL
                msg = (f"||e(T)|| = {_fmt(final)} is outside Theorem 2's set: radius "
                       f"{_fmt(radius)}, allowance {_fmt(allowed)}.")
        else:
            status = NOT_APPLICABLE if not preconditions else INCONCLUSIVE
            msg = "No ultimate bound available from the gain analysis."
    prom.update({"applicable": preconditions, "title": title, "status": status, "message": msg,
                 "method": method, "tolerance": tol_text, "values": values})
    return motion, prom, series

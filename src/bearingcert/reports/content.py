"""The report's content, once, as plain sections (rendered to HTML and to PDF).

:func:`report_sections` turns a :class:`~bearingcert.certificate.model.Certificate`
into an ordered list of :class:`Section` objects: the verdict with the key
figures and every check, what was certified (the spec), uniqueness, the
proof, the gains, one section per figure of the run, the integrator, the
methods and the reproducibility data. Both renderers walk the same list, so
the HTML and the PDF say the same thing.

Tables are for people: labelled quantities (no dotted keys, no dumps),
robots named by their spec ids, every method string written once in the
*Methods and tolerances* section (rows refer to it as ``M1``, ``M2`` ...),
statuses coloured by the renderers, long detail in collapsed tables
(``<details>`` in HTML, an appendix in the PDF).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any

import numpy as np
from bearingcert.checks.trajectory import TRANSIENT_FRACTION
from bearingcert.dynamics.laws import law_label
from bearingcert.formatting import number

__all__ = ["Table", "Section", "report_sections", "format_value", "source_date",
           "key_figures", "STATUS_WORDS"]

_MAX_LISTED = 20
#: Robots listed in the spec summary before it is abbreviated.
_MAX_ROBOT_ROWS = 24
#: Edges listed before the list is abbreviated.
_MAX_EDGES = 40
#: Followers listed one by one in the input table (beyond: the largest peaks).
_MAX_INPUT_ROWS = 40
#: How the renderers show a status (colour classes ``status-<word>``).
STATUS_WORDS = ("pass", "fail", "inconclusive", "not-applicable")


@dataclass(frozen=True)
class Table:
    """A table of text cells.

    Attributes
    ----------
    header : tuple of str
        Column headings.
    rows : tuple of tuple of str
        The cells, already formatted.
    caption : str
        A caption (may be empty).
    collapsed : bool
        Long detail: a ``<details>`` element in HTML, the appendix in the PDF.
    wrap : tuple of int
        Columns that may wrap (the others keep one line); default the last.
    """

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""
    collapsed: bool = False
    wrap: tuple[int, ...] = ()

    @property
    def wrapping(self) -> tuple[int, ...]:
        """The columns that may wrap (``wrap``, or the last column)."""
        return self.wrap or (len(self.header) - 1,)


@dataclass(frozen=True)
class Section:
    """One section of the report.

    Attributes
    ----------
    key : str
        Identifier, used as the HTML id (``verdict``, ``spec``, ``rigidity`` ...).
    title : str
        Heading.
    paragraphs : tuple of str
        Text paragraphs, before the figures and tables.
    tables : tuple of Table
        Tables, after the figures.
    figures : tuple of str
        Keys of figures (see :func:`bearingcert.reports.figures.report_figures`).
    after : tuple of str
        Paragraphs after the tables.
    """

    key: str
    title: str
    paragraphs: tuple[str, ...] = ()
    tables: tuple[Table, ...] = ()
    figures: tuple[str, ...] = field(default_factory=tuple)
    after: tuple[str, ...] = ()


def format_value(value: Any) -> str:
    """Format a value for a report cell (deterministic, 6 significant digits).

    Parameters
    ----------
    value : Any
        A number, string, bool, None, list or dict.

    Returns
    -------
    str

    Examples
    --------
    >>> format_value(0.29289321881345254), format_value(None), format_value([1, 2])
    ('0.292893', 'n/a', '1, 2')
    >>> format_value(1.5e-7), format_value(True)
    ('1.5e-07', 'yes')
    >>> format_value(["S(t) <= S0 holds.", "sigma is a priori."])
    'S(t) <= S0 holds. sigma is a priori.'
    >>> format_value(list(range(1, 101)))
    '1, 2, 3, 4, 5, 6, 7, 8, 9, 10, …, 98, 99, 100 (100 in all)'

    Lists longer than 20 items are abbreviated (the JSON keeps them whole).
    """
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.6g}"
    if isinstance(value, Mapping):
        return "; ".join(f"{k} = {format_value(v)}" for k, v in value.items())
    if isinstance(value, (list, tuple)):
        if len(value) > _MAX_LISTED:
            head = ", ".join(format_value(v) for v in value[:10])
            tail = ", ".join(format_value(v) for v in value[-3:])
            return f"{head}, …, {tail} ({len(value)} in all)"
        items = [format_value(v) for v in value]
        if items and all(isinstance(v, str) and v.rstrip().endswith(".") for v in value):
            return " ".join(items)  # a list of sentences reads as a paragraph
        return ", ".join(items)
    return str(value)


def source_date() -> datetime | None:
    """The build date from ``SOURCE_DATE_EPOCH``, or None when it is not set.

    Returns
    -------
    datetime or None
        A UTC datetime.
    """
    raw = os.environ.get("SOURCE_DATE_EPOCH")
    if not raw:
        return None
    try:
        return datetime.fromtimestamp(int(raw), tz=timezone.utc)
    except (ValueError, OverflowError, OSError):
        return None


# --------------------------------------------------------------------------- helpers


def _n(x: Any, digits: int = 4) -> str:
    """A number for a sentence or a cell (:func:`bearingcert.formatting.number`)."""
    return number(x, digits, scientific=True, nonfinite="signed", yes_no=True)


def _point(values: Sequence[Any]) -> str:
    return "(" + ", ".join(_n(v) if isinstance(v, (int, float)) and not isinstance(v, bool)
                           else str(v) for v in values) + ")"


def _abbreviated(items: Sequence[str], limit: int, head: int = 0) -> str:
    if len(items) <= limit:
        return ", ".join(items)
    head = head or limit - 4
    return ", ".join(items[:head]) + ", …, " + ", ".join(items[-3:]) + f" ({len(items)} in all)"


class _Methods:
    """Every method string once: rows refer to it as M1, M2 ..."""

    def __init__(self) -> None:
        self.items: dict[tuple[str, str], str] = {}

    def ref(self, method: str, tolerance: str = "") -> str:
        method = (method or "").strip()
        if not method or method == "none":
            return "—"
        key = (method, (tolerance or "").strip())
        if key not in self.items:
            self.items[key] = f"M{len(self.items) + 1}"
        return self.items[key]

    def table(self) -> Table:
        rows = tuple((ref, method, tol or "—") for (method, tol), ref in self.items.items())
        return Table(("ref", "method", "tolerance"), rows,
                     "Each method (and its tolerance) once; the tables above refer to it by "
                     "its reference.", wrap=(1, 2))


def _kv(rows: Sequence[tuple[str, Any]], caption: str = "", collapsed: bool = False) -> Table:
    return Table(("quantity", "value"), tuple((k, v if isinstance(v, str) else _n(v))
                                              for k, v in rows if v is not None),
                 caption, collapsed)


def _ids_text(ids: Sequence[Any]) -> str:
    return _abbreviated([str(i) for i in ids], _MAX_LISTED)


# --------------------------------------------------------------------------- key figures


def key_figures(certificate: Any) -> list[tuple[str, str]]:
    """The verdict's key figures, one labelled line each (the top table of the report).

    Parameters
    ----------
    certificate : Certificate
        The certificate.

    Returns
    -------
    list of (str, str)
    """
    from bearingcert.reports import plots

    c = certificate
    f = c.formation
    rows: list[tuple[str, str]] = [("Simulated law", c.simulation.law)]
    rig = c.rigidity
    if rig is not None:
        rows.append(("Uniqueness (Lemma 1)", f"{rig.status.upper()}: {rig.reason}"))
    proof = c.proof
    if proof is not None:
        ball = proof.ball
        rows.append(("Start", f"||e(0)|| = {_n(ball.e0_norm)}; geometric limit r_sigma = "
                              f"{_n(ball.radius)}"))
        pat = proof.pattern
        if proof.holds:
            if proof.ball_holds:
                rows.append(("The proof", f"PROVEN for all t >= 0: ||e(0)|| <= r = {_n(ball.r)} "
                                          f"(invariant ball), decay rate beta = {_n(ball.beta)}"))
            if proof.prefix_holds and proof.prefix is not None:
                rows.append(("The proof", "PROVEN for all t >= 0 by the validated transient then "
                                          f"the sliding-pattern certificate: {proof.prefix.reason}"))
            if proof.pattern_holds and pat is not None:
                rows.append(("The proof" if not proof.ball_holds else "The proof (also)",
                             f"PROVEN for all t >= 0 by the sliding-pattern certificate: "
                             f"{pat.reason}"))
        else:
            first = next((ch for ch in c.checks if ch.role == "proof" and ch.status != "pass"),
                         None)
            rows.append(("The proof", "not proven: " + (first.message if first is not None
                                                        else "a part failed")))
        if pat is not None and pat.attempted:
            rows.append(("Sliding-pattern certificate (law (3), sound while bearing errors slide)",
                         f"{pat.patterns} sliding sets; kappa_P(0) = {_n(pat.kappa0)}, "
                         f"kappa_P(r_sigma) = {_n(pat.kappa_limit)} against a·b = {_n(pat.ab)}; "
                         f"certified radius {_n(pat.radius)}"
                         + (f", rate >= {_n(pat.radius_rate)} on it" if pat.radius_rate
                            is not None else "")
                         + (f"; regularised law (eps = {pat.eps:g}): practical radius "
                            f"{_n(pat.practical_radius)}" if pat.practical_radius is not None
                            else "")))
        elif pat is not None:
            rows.append(("Sliding-pattern certificate", pat.reason))
        q = proof.prefix
        if q is not None:
            head = ("PROVEN: " if proof.prefix_holds else "not proven: " if q.attempted else "")
            rows.append(("Validated transient (enclosure of [0, T], then the pattern ball)",
                         head + q.reason + (f" [T = {_n(q.T)}, {q.steps} steps, width at T "
                                            f"{_n(q.width_at_T)}]" if q.attempted else "")))
    over = plots.certificate_overlays(c) if c.trajectory is not None else {}
    if over.get("ball") is not None:
        rows.append(("Certified ball", f"every start with ||e(0)|| < {_n(over['ball'])} converges "
                                       "(proven)"))
    if c.entry_time is not None:
        rows.append(("Entry into the certified ball", f"t = {_n(c.entry_time)}"))
    g = c.gains
    if g is not None:
        moving = f.moving_leaders
        kname, eq = ("kappa2", "(18)") if moving else ("kappa1", "(8)")
        kappa = g.kappa2 if moving else g.kappa1
        rows.append((f"Paper's condition {eq} (evidence)",
                     f"a·b = {_n(g.ab)} {'>' if g.ab > kappa else '<='} {kname} = {_n(kappa)} "
                     f"({'met' if g.ab > kappa else 'not met'}; with the sigma and S0 it assumes)"))
        ap = getattr(g, "apriori", None)
        if ap is not None:
            rows.append(("Paper-style radii (NOT guaranteed: assume no sliding)",
                         f"corrected paper r* = {_n(ap.paper.radius)}, sharpened r* = "
                         f"{_n(ap.sharpened.radius)}"))
    motion = next((ch for ch in c.checks if ch.key in ("convergence", "boundedness")), None)
    if motion is not None:
        rows.append(("Simulation", f"{motion.status}: {motion.message}"))
    corr = c.corroboration
    if corr is not None and corr.applicable:
        rows.append(("Simulation against the proven bound", f"{corr.status}: {corr.message}"))
    traj = plots.figure_trajectory(c) if c.trajectory is not None else None
    if traj is not None:
        st = plots.input_stats(traj)
        u_max = f.spec.u_max
        rows.append(("Peak input", f"{_n(st['peak'])} (robot {st['peak_robot']}, t = "
                                   f"{_n(st['peak_time'])}); RMS {_n(st['rms'])}; "
                                   + (f"u_max = {_n(u_max)}" if u_max is not None
                                      else "no u_max set")))
        pairs = float(np.nanmin(plots.min_pair_distance(traj)))
        edges = float(np.nanmin(np.asarray(c.trajectory.min_edge_length)))
        rows.append(("Smallest distance", f"{_n(pairs)} over all pairs, {_n(edges)} over the "
                                          "sensing edges"))
    runs = getattr(c, "figure_runs", None)
    if runs is not None and runs.other is not None:
        label = law_label(runs.other_law)
        rows.append((f"Same start, {label}", f"final ||e|| = {_n(runs.other.error_norm[-1])} "
                                             + ("" if runs.other_failure is None else
                                                f"(stopped early: {runs.other_failure})")))
    return rows


# --------------------------------------------------------------------------- sections


def _verdict(c: Any, methods: _Methods) -> Section:
    rows = tuple((ch.title, ch.role, ch.status, ch.message, methods.ref(ch.method, ch.tolerance))
                 for ch in c.checks)
    checks = Table(("check", "role", "status", "finding", "method"), rows,
                   "Every check. Roles: proof (decides certified), corroboration (the simulation "
                   "against the proof), motion (decides empirical or failed without a proof), "
                   "evidence (shown, never decisive). Methods: see the Methods section.",
                   wrap=(0, 3))
    paras = [f"Verdict: {c.verdict.upper()} (exit code {c.exit_code}).", c.headline]
    said = c.headline.lower()
    after = [f"Also: {r}" for r in c.reasons[1:] if r.rstrip(".").lower() not in said]
    after += [f"Note: {n}" for n in c.notes]
    return Section("verdict", "Verdict", tuple(paras),
                   (Table(("", ""), tuple(key_figures(c)), "Key figures.", wrap=(1,)), checks),
                   after=tuple(after))


def _robot_rows(f: Any) -> list[tuple[str, ...]]:
    by_id = {r.id: r for r in f.spec.robots}
    rows = []
    for k, rid in enumerate(f.ids):
        r = by_id.get(rid)
        target = _point(r.target) if r is not None else _point(f.targets[k])
        if r is not None and r.initial is not None:
            initial = _point(r.initial)
        elif k < f.n_leaders:
            initial = "= target"
        else:
            initial = _point(f.initial[k])
        rows.append((str(rid), "leader" if k < f.n_leaders else "follower", target, initial))
    return rows


def _dynamics_rows(c: Any) -> list[tuple[str, str]]:
    f = c.formation
    spec_dyn = c.spec.get("dynamics") or {}
    if not spec_dyn or f.psi_is_zero:
        return [("all followers", "0 (no disturbance)")]
    rows = []
    g = f.dynamics_groups
    followers = list(f.follower_ids)
    if "default" in spec_dyn:
        ids = [str(followers[k]) for k in np.asarray(g.default_followers, dtype=int).tolist()]
        rows.append((f"{_ids_text(ids)} (default; i = the robot id)",
                     _point(spec_dyn["default"])))
    for key, value in spec_dyn.items():
        if key != "default":
            rows.append((f"{key}", _point(value)))
    return rows


def _spec(c: Any) -> Section:
    f = c.formation
    s = c.spec
    spec = f.spec
    lv = s.get("leader_velocity")
    edges = [f"{f.ids[u]}-{f.ids[v]}" for u, v in np.asarray(f.edges).tolist()]
    limits = s.get("gain_limits")
    lim_text = "none" if not limits else "; ".join(
        f"{k} in [{_n(v[0])}, {_n(v[1])}]" for k, v in limits.items() if v)
    sigma = spec.sigma
    sigma_text = ("auto: a priori from the target and initial edge lengths (the paper's "
                  "conditions); the proof needs none" if sigma == "auto" else format_value(sigma))
    S0 = spec.S0
    params = f.parameters or {}
    rows = [("Name", s["name"]), ("Description", s.get("description") or "—"),
            ("Source", f"{s.get('source')} (sha256 {str(s.get('sha256'))[:16]}…)"),
            ("Dimension", f"p = {f.dimension}"),
            ("Robots", f"n = {f.n}: leaders {_ids_text(f.leader_ids)}; followers "
                       f"{_ids_text(f.follower_ids)}"),
            ("Leaders", "fixed (Theorem 1)" if lv is None else
             f"moving with v(t) = {_point(lv)} (Theorem 2)"),
            ("Sensing edges", f"m = {f.m}: {_abbreviated(edges, _MAX_EDGES, 30)}"),
            ("Bound psitilde(t) (Assumption 1)", s.get("bound")),
            ("Gains", f"a = {_n(s['gains']['a'])}, b = {_n(s['gains']['b'])}"),
            ("Gain limits", lim_text),
            ("Input limit u_max", "none" if s.get("u_max") is None else _n(s["u_max"])),
            ("sigma (Assumption 4)", sigma_text),
            ("S0 (Assumption 2)", "S(0) of the start (default)" if S0 is None
             else format_value(S0))]
    if params:
        rows.append(("Parameters (nominal)", ", ".join(f"{k} = {_n(v)}" for k, v in
                                                      params.items())))
    tables = [_kv(rows, "The spec, as written (robots by their spec ids)."),
              Table(("followers", "psi_i(x, t)"), tuple(_dynamics_rows(c)),
                    "Follower dynamics dx_i/dt = psi_i(x_i, t) + u_i, grouped where shared.",
                    wrap=(0, 1))]
    robots = _robot_rows(f)
    header = ("id", "role", "target x*_i", "initial x_i(0)")
    if len(robots) <= _MAX_ROBOT_ROWS:
        tables.append(Table(header, tuple(robots), "Targets and initial positions.",
                            wrap=(2, 3)))
    else:
        shown = robots[:12] + [("…", "…", "…", "…")] + robots[-4:]
        tables.append(Table(header, tuple(shown), f"Targets and initial positions: 16 of {f.n} "
                            "robots (the spec file lists all).", wrap=(2, 3)))
        if len(robots) <= 200:
            tables.append(Table(header, tuple(robots), f"All {f.n} robots.", collapsed=True,
                                wrap=(2, 3)))
    paras = [s["notes"]] if s.get("notes") else []
    return Section("spec", "What was certified", tuple(paras), tuple(tables))


def _rigidity(c: Any, methods: _Methods, have: set[str]) -> Section:
    rig = c.rigidity
    chk = c.check("uniqueness")
    paras = [chk.message] if chk is not None else []
    tables: list[Table] = []
    if rig is not None:
        rows = [("Verdict", f"{rig.status.upper()} ({methods.ref(rig.method, chk.tolerance if chk else '')})"),
                ("lambda_min(B_ff), float", f"{_n(rig.lambda_min, 6)} (residual "
                                            f"{_n(rig.lambda_min_residual, 2)}; "
                                            f"{methods.ref(rig.lambda_min_method)})"),
                ("lambda_min(B_ff), proven lower bound",
                 _n(rig.lambda_min_lower_bound, 6) if rig.lambda_min_lower_bound is not None
                 else "none"),
                ("Nullity of B_ff", f"{rig.null_dimension}"
                                    + (" (exact)" if rig.null_dimension_exact else "")),
                ("Bearing rigidity rank", f"{rig.rigidity_rank} of {rig.expected_rank} "
                                          f"({'infinitesimally bearing rigid' if rig.infinitesimally_bearing_rigid else 'not infinitesimally bearing rigid'}; "
                                          f"{methods.ref(rig.rank_method)})")]
        tables.append(_kv(rows, "Lemma 1: the leaders and the bearings fix the target formation "
                                "iff B_ff is nonsingular (Assumption 3)."))
        if rig.free_followers:
            tables.append(Table(("follower", "free directions"), tuple(
                (str(ff.get("id")), "; ".join(_point(d) for d in ff.get("directions", [])))
                for ff in rig.free_followers), "Followers the bearings do not fix (null space "
                "of B_ff, per robot).", wrap=(1,)))
        if rig.suggested_edges:
            tables.append(Table(("add edge", "length", "lambda_min after", "nullity after"), tuple(
                (f"{s_['edge'][0]}-{s_['edge'][1]}", _n(s_.get("length")),
                 _n(s_.get("lambda_min")), str(s_.get("null_dimension", "")))
                for s_ in rig.suggested_edges), "Candidate edges, one added at a time."
                + ("" if rig.suggestions_complete else " They do not suffice on their own.")))
    return Section("rigidity", "Uniqueness and topology (Lemma 1)", tuple(paras), tuple(tables),
                   tuple(k for k in ("topology",) if k in have))


def _a1_counterexample_rows(a1: Any) -> list[tuple[str, ...]]:
    cx = getattr(a1, "counterexample", None) if a1 is not None else None
    if not cx:
        return []
    return [(str(cx.get("robot")), _n(cx.get("t")), _point(cx.get("x", ())),
             _n(cx.get("psi_norm")), _n(cx.get("psitilde")))]


def _proof(c: Any, methods: _Methods) -> Section:
    proof = c.proof
    ap = c.apriori()
    rows = tuple((ch.title, ch.status, ch.message, methods.ref(ch.method, ch.tolerance))
                 for ch in c.checks if ch.role == "proof" and ch.key != "uniqueness")
    paras = []
    if proof is not None and proof.holds:
        paras.append(f"Proven for all t >= 0 by the compensation-free invariant ball (docs/theory.md "
                     f"9b): ||e(0)|| = {_n(ap['e0_norm'])} <= r = {_n(ap['r'])} < the geometric "
                     f"limit {_n(ap['radius_ball'])}; ||e(t)|| <= exp(-beta t) ||e(0)|| + "
                     f"sqrt(n_f) int exp(-beta (t - s)) (psitilde(s) + vtilde) ds with beta = "
                     f"{_n(ap['rate'])}. It needs no condition on b and covers the regularised "
                     "law that is simulated.")
    else:
        paras.append("No proof covers this start; the parts are listed below with the first one "
                     "that fails.")
    if c.entry_time is not None:
        paras.append(f"The simulated state enters the certified ball at t = {_n(c.entry_time)}: "
                     "from then on convergence is proven, if the simulation is accurate.")
    tables = [Table(("part of the proof", "status", "finding", "method"), rows,
                    "The a-priori proof, for all t >= 0 (nothing here looks at the simulation).",
                    wrap=(0, 2))]
    nums = [("||e(0)||", ap.get("e0_norm")),
            ("Geometric limit r_sigma = min ||y*_k|| / c_k", ap.get("radius_ball")),
            ("Smallest invariant radius r_min", ap.get("r_min")),
            ("Ball radius used r", ap.get("r")),
            ("Decay rate beta = a lambda / (2 Y(r))", ap.get("rate")),
            ("sigma(r) (edge lengths stay above)", ap.get("sigma")),
            ("Y(r) (edge lengths stay below)", ap.get("Y")),
            ("Sbar(r) (scale stays below)", ap.get("Sbar")),
            ("sup psitilde over t >= 0", ap.get("psitilde_sup")),
            ("sup ||v|| over t >= 0 (vtilde)", ap.get("vtilde"))]
    tables.append(_kv([(k, "n/a" if v is None else _n(v)) for k, v in nums],
                      "The ball's figures (n/a: no invariant ball)."))
    a1 = None if proof is None else proof.assumption1
    cx = _a1_counterexample_rows(a1)
    if cx:
        tables.append(Table(("robot", "t", "x", "||psi_i||", "psitilde(t)"), tuple(cx),
                            "Assumption 1 refuted on the ball: a point where ||psi_i|| exceeds "
                            "psitilde (interval arithmetic, rigorous)."))
    g = c.gains
    apc = getattr(g, "apriori", None) if g is not None else None
    if apc is not None:
        rows2 = []
        for rad in (apc.paper, apc.sharpened):
            rows2.append((rad.condition, _n(rad.radius), "yes" if rad.verified else "no",
                          getattr(rad, "reason", "") or ""))
        tables.append(Table(("condition", "radius r*", "verified", "note"), tuple(rows2),
                            "The paper-style radii (Theorem "
                            f"{apc.theorem}): conditional on no bearing error being exactly 0, "
                            "which law (3) violates by sliding, so NOT guaranteed and not used "
                            "as the proof.", wrap=(3,)))
    return Section("proof", "The proof for all t >= 0", tuple(paras), tuple(tables))


def _gains(c: Any, methods: _Methods, have: set[str]) -> Section:
    g = c.gains
    chk = c.check("paper_condition")
    paras = [chk.message] if chk is not None else []
    tables: list[Table] = []
    if g is not None:
        d = g.to_dict()
        rows = []
        for label, th, applies in (("Theorem 1, condition (8)", d["theorem1"], not g.moving_leaders),
                                   ("Theorem 2, condition (18)", d["theorem2"], g.moving_leaders)):
            rows.append((label, _n(th.get("kappa")), _n(g.ab), _n(th.get("margin"), 3),
                         "met" if th.get("satisfied") else "NOT met", "yes" if applies else "no"))
        tables.append(Table(("condition", "kappa", "a·b", "a·b / kappa", "condition", "applies"),
                            tuple(rows), f"The paper's conditions as published, with sigma = "
                            f"{_n(g.sigma)} ({g.sigma_source}), S0 = {_n(g.S0)} ({g.S0_source}) "
                            f"and lambda = {_n(g.lambda_min_used)} "
                            f"({methods.ref(g.lambda_method)}): evidence, their hypotheses are "
                            "not proven.", wrap=()))
        rec = g.recommended
        region = g.region
        rec_rows = [("Admissible region", region.reason),
                    ("Objective", f"{rec.objective} ({rec.solver}, {rec.status})"),
                    ("Recommended a, b", "none" if rec.a is None else
                     f"a = {_n(rec.a)}, b = {_n(rec.b)}"),
                    ("Rate, bound radius", "n/a" if rec.a is None else
                     f"{_n(rec.rate)}, {_n(rec.bound_radius)}")]
        tables.append(_kv(rec_rows, "Gain design in the region the proof certifies "
                                    f"(margin {g.margin:g})."))
        front = getattr(rec, "pareto", None) or []
        if front:
            tables.append(Table(("rate floor", "a", "b", "rate", "bound radius"), tuple(
                (_n(p.get("rate_floor")), _n(p.get("a")), _n(p.get("b")), _n(p.get("rate")),
                 _n(p.get("bound_radius"))) for p in front), "The Pareto sweep.",
                collapsed=True))
    return Section("gains", "Gains", tuple(paras), tuple(tables),
                   tuple(k for k in ("gains",) if k in have))


def _errors(c: Any, methods: _Methods) -> Section:
    paras = []
    for key in ("corroboration", "convergence", "boundedness"):
        chk = c.check(key)
        if chk is not None:
            paras.append(f"{chk.title}: {chk.status} — {chk.message}")
    tr = c.trajectory_report
    tables = []
    if tr is not None:
        window = tr.empirical_rate_window
        rows = [("||e(0)||", tr.initial_error), ("||e(T)||", tr.final_error),
                ("End of the transient (||e|| <= 0.1 ||e(0)||)", tr.transient_end),
                ("Settling time (||e|| <= 0.02 ||e(0)|| from then on)", tr.settling_time),
                ("Empirical rate of ||e||", None if tr.empirical_rate is None else
                 f"{_n(tr.empirical_rate)} (fit on [{_n(window[0])}, {_n(window[1])}])"
                 if window else _n(tr.empirical_rate)),
                ("max ||e||^2 over the last half", tr.max_sq_error_last_half)]
        corr = c.corroboration
        if corr is not None and corr.max_ratio is not None:
            rows.append(("Largest ||e(t)|| / bound(t)", f"{_n(corr.max_ratio)} at t = "
                                                      f"{_n(corr.worst_time)}"))
        tables.append(_kv([(k, "n/a" if v is None else v if isinstance(v, str) else _n(v))
                           for k, v in rows], "Convergence figures of the run (||e||: all robots "
                                              "stacked)."))
    return Section("errors", "Formation errors", tuple(paras), tuple(tables), ("errors",))


def _inputs(c: Any) -> Section:
    from bearingcert.reports import plots

    traj = plots.figure_trajectory(c)
    st = plots.input_stats(traj)
    proof = c.proof
    paras = []
    if proof is not None:
        inp = proof.inputs
        paras.append(f"A-priori bound of the simulated law: ||u_i|| <= {_n(inp.bound)} for all t "
                     f"(max follower degree {inp.max_degree}; max_i deg_i (2 a + b sup psitilde^2"
                     " / (2 sqrt(eps))))" + ("" if inp.u_max is None else
                                             f", against u_max = {_n(inp.u_max)}") + ".")
    per = list(st["per_robot"])
    caption = "Per follower."
    if len(per) > _MAX_INPUT_ROWS:
        per = sorted(per, key=lambda r: -r[1])[:10]
        caption = (f"The 10 followers with the largest peak input, of {len(st['per_robot'])} "
                   "(Trajectory.to_csv has all the inputs).")
    rows = tuple((str(rid), _n(pk), _n(tp), _n(rms)) for rid, pk, tp, rms in per)
    tables = (Table(("follower", "peak ||u_i||", "at t", "RMS"), rows, caption,
                    collapsed=len(rows) > 8),) if rows else ()
    return Section("inputs", "Control inputs", tuple(paras), tables, ("inputs",))


def _psi_counterexamples(c: Any) -> list[tuple[str, ...]]:
    """Per follower, the worst sampled point where ||psi_i|| exceeds psitilde (if any)."""
    tr = c.trajectory_report
    if tr is None or tr.assumption1_holds is not False or c.trajectory is None:
        return []
    from bearingcert.checks.trajectory import psi_along_trajectory
    from bearingcert.certificate.promise import psitilde_on

    traj = c.trajectory
    f = c.formation
    t = np.asarray(traj.t, dtype=float)
    try:
        psi = np.asarray(psi_along_trajectory(f, t, np.asarray(traj.x)), dtype=float)
    except Exception:  # pragma: no cover - evaluation problems were reported by the check
        return []
    bound = psitilde_on(f, t)
    rows = []
    for k, rid in enumerate(f.follower_ids):
        excess = psi[:, k] - bound
        j = int(np.nanargmax(excess))
        if excess[j] > 0:
            rows.append((str(rid), _n(t[j]), _n(psi[j, k]), _n(bound[j]), _n(excess[j])))
    return rows


def _assumptions(c: Any, methods: _Methods) -> Section:
    rows = []
    for key in ("assumption1", "assumption2", "assumption4"):
        chk = c.check(key)
        if chk is not None:
            rows.append((chk.title, chk.status, chk.message, methods.ref(chk.method, chk.tolerance)))
    tables = [Table(("assumption", "status", "finding", "method"), tuple(rows),
                    "Sampled along one run up to the horizon.", wrap=(0, 2))]
    cx = _psi_counterexamples(c)
    if cx:
        tables.append(Table(("robot", "t", "||psi_i||", "psitilde(t)", "excess"), tuple(cx),
                            "Assumption 1 along the run: each follower's worst point where "
                            "||psi_i(x_i(t), t)|| exceeds psitilde(t)."))
    return Section("assumptions", "Distances and scale (Assumptions 2 and 4, evidence)",
                   ("Sampled along one simulated run: evidence shown beside the proof, never a "
                    "part of it.",), tuple(tables), ("distances",))


def _comparison(c: Any) -> Section:
    runs = c.figure_runs
    base = runs.dense if runs.dense is not None else c.trajectory
    other = runs.other
    from bearingcert.reports import plots

    def row(label: str, traj: Any, failure: str | None) -> tuple[str, ...]:
        st = plots.input_stats(traj)
        tf = plots.transient_time(traj)
        return (label, _n(traj.error_norm[-1]), "n/a" if tf is None else _n(tf), _n(st["peak"]),
                _n(st["rms"]), failure or "—")

    this = law_label(c.simulation.settings.law)
    other_label = law_label(runs.other_law)
    mark = " (certified)" if c.verdict == "certified" else " (the spec's law)"
    rows = (row(f"{this}{mark}", base, None),
            row(other_label, other, runs.other_failure))
    table = Table(("law", "final ||e||", f"||e|| <= {TRANSIENT_FRACTION:.0%} of ||e(0)|| at t",
                   "peak input", "RMS input",
                   "stopped early"), rows, f"The same start; the {other_label}: "
                  f"{runs.other_text}.", wrap=(5,))
    return Section("comparison", "Compensated against plain", (
        "What the compensation term buys on this start: the paper's law (3) against the plain "
        "bearing law, both simulated with the same integrator and tolerances. For the figures "
        "only; the verdict is about the certified law.",), (table,), ("comparison",))


_STATS_LABELS = (("integrator", "Integrator"), ("linear_solver", "Newton linear solver"),
                 ("steps", "Accepted steps"), ("rejected_steps", "Rejected steps"),
                 ("rhs_evaluations", "Right-hand-side evaluations"),
                 ("jacobian_evaluations", "Jacobian evaluations"),
                 ("nonlinear_failures", "Nonlinear convergence failures"),
                 ("min_step", "Smallest step"), ("status", "Status"))
_SETTING_LABELS = (("horizon", "Horizon T"), ("points", "Output points"),
                   ("rtol", "Relative tolerance rtol"), ("atol", "Absolute tolerance atol"),
                   ("regularization", "Regularisation eps"), ("integrator", "Integrator"),
                   ("law", "Law"), ("max_steps", "Step limit"), ("newton", "Newton linear algebra"),
                   ("check_refine", "Check-grid refinement"), ("step_size", "Fixed step size"))


def _integrator(c: Any, methods: _Methods) -> Section:
    sim = c.simulation
    st = sim.stats
    paras = [f"Simulated: {sim.law}."]
    eps = sim.settings.regularization
    paras.append(f"Regularisation eps = {_n(eps)}" + (" (the paper's exact law)." if eps == 0 else
                 "; the simulated law differs from (3) for ||xi|| near sqrt(eps), and the "
                 "compensation-free proof covers it all the same."))
    if sim.failure is not None:
        paras.append(f"The integrator stopped at t = {_n(sim.failure_time)}: {sim.failure}.")
    tables = []
    if st is not None:
        sd = st.to_dict()
        rows = [(label, "n/a" if sd.get(k) in (None, "") else str(sd[k]) if isinstance(sd[k], str)
                 else _n(sd[k], 6)) for k, label in _STATS_LABELS if k in sd]
        if sd.get("min_step_source"):
            rows.append(("Smallest step, how", methods.ref(sd["min_step_source"])))
        tables.append(_kv(rows, "Integrator statistics (wall-clock times are left out so that "
                                "the files are reproducible; certify --json prints them)."))
    s = sim.settings.model_dump()
    tables.append(_kv([(label, "default" if s.get(k) is None else
                        s[k] if isinstance(s[k], str) else _n(s[k], 6))
                       for k, label in _SETTING_LABELS if k in s], "Simulation settings."))
    if c.trajectory is not None and getattr(c.trajectory, "step_source", ""):
        paras.append("Assumptions 2 and 4 are also checked at: "
                     f"{c.trajectory.step_source}.")
    return Section("integrator", "Integrator and regularisation", tuple(paras), tuple(tables))


def _reproducibility(c: Any) -> Section:
    s = c.spec
    date = source_date()
    paras = [f"Spec sha256: {s.get('sha256')} (source: {s.get('source')}).",
             f"Reproduce: bearingcert certify {s.get('source')}"
             + ("" if c.settings.objective == "max-rate" else "")]
    if date is not None:
        paras.append(f"Generated (SOURCE_DATE_EPOCH): {date.strftime('%Y-%m-%d %H:%M:%S UTC')}.")
    versions = tuple((k, str(v)) for k, v in sorted(c.versions.items()))
    tables = [Table(("package", "version"), versions, "Versions."),
              _kv([("Gain-design objective", c.settings.objective),
                   ("Gain-design margin", c.settings.margin)], "Certification settings.")]
    return Section("reproducibility", "Reproducibility", tuple(paras), tuple(tables))


def report_sections(certificate: Any, figures: Sequence[str] = ()) -> list[Section]:
    """Build the report's sections, in order.

    Parameters
    ----------
    certificate : Certificate
        The certificate.
    figures : sequence of str
        Keys of the figures available (a section lists only those).

    Returns
    -------
    list of Section
    """
    c = certificate
    have = set(figures)
    methods = _Methods()
    secs: list[Section] = [_verdict(c, methods), _spec(c), _rigidity(c, methods, have),
                           _proof(c, methods), _gains(c, methods, have)]
    if c.trajectory is not None:
        partial = () if c.trajectory_complete else (
            f"PARTIAL: the run up to the integration failure at t = "
            f"{_n(c.simulation.failure_time)} ({c.simulation.failure}).",)
        secs.append(Section("trajectories", "Trajectories", partial,
                            figures=tuple(k for k in ("trajectories",) if k in have)))
        if "prefix" in have:
            q = c.proof.prefix
            secs.append(Section("prefix", "Validated transient", (
                "A start outside every certified ball is certified by a rigorous enclosure of "
                "the closed loop on [0, T] (ball arithmetic: the boxes contain the exact "
                "trajectory, collisions excluded) that ends inside the pattern-certified ball; "
                "from T on the sliding-pattern certificate holds (docs/theory.md section 16). "
                + q.reason[0].upper() + q.reason[1:] + ".",), figures=("prefix",)))
        sec = _errors(c, methods)
        secs.append(Section(sec.key, sec.title, sec.paragraphs, sec.tables,
                            tuple(k for k in sec.figures if k in have)))
        if "bearing_errors" in have:
            secs.append(Section("bearing-errors", "Bearing errors", (
                "The bearing errors xi_k = z_k - z*_k the law acts on. Near xi_k = 0 the "
                "compensation term b psitilde^2 xi / (||xi||^2 + eps) is large and switches sign "
                "with xi: the error chatters at about sqrt(eps) (sliding), where the "
                "compensation is lost (docs/theory.md 9a); the proof does not rely on it.",),
                figures=("bearing_errors",)))
        sec = _inputs(c)
        secs.append(Section(sec.key, sec.title, sec.paragraphs, sec.tables,
                            tuple(k for k in sec.figures if k in have)))
        sec = _assumptions(c, methods)
        secs.append(Section(sec.key, sec.title, sec.paragraphs, sec.tables,
                            tuple(k for k in sec.figures if k in have)))
        if getattr(c, "figure_runs", None) is not None and c.figure_runs.other is not None \
                and "comparison" in have:
            secs.append(_comparison(c))
    else:
        secs.append(Section("trajectories", "Trajectories", (
            f"The simulation did not produce a trajectory: {c.simulation.failure}.",)))
    if getattr(c, "implementation", None) is not None:  # the implemented controller: evidence
        imp = c.implementation
        secs.append(Section("implementation", "The law as implemented (evidence)", (
            imp.statement, imp.note), (Table(("quantity", "continuous law", "implemented"),
                                             tuple((k, _n(a), _n(b)) for k, a, b in imp.rows()),
                                             f"The same start over the same horizon; implemented: "
                                             f"{imp.description}."),)))
    secs.append(_integrator(c, methods))
    secs.append(Section("methods", "Methods and tolerances", (), (methods.table(),)))
    secs.append(_reproducibility(c))
    return secs

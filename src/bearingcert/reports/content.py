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
from typing import TYPE_CHECKING, Any

import numpy as np
from bearingcert.dynamics.laws import law_label
from bearingcert.formatting import number

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["Table", "Section", "format_value", "source_date",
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


def key_figures(certificate: Certificate) -> list[tuple[str, str]]:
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
    sr = proof.start_radius if proof is not None else None
    if sr is not None:
        e0 = proof.ball.e0_norm
        rows.append(("Largest proven start radius",
                     sr.sentence(f.moving_leaders)
                     + (f"; this start: ||e(0)|| <= {_n(e0)}" if e0 is not None else "")))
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

"""The report's content, once, as plain sections (rendered to HTML and to PDF).

:func:`report_sections` turns a :class:`~bearingcert.certificate.certify.Certificate`
into an ordered list of :class:`Section` objects, in the report's order:
verdict, spec summary, topology, rigidity, gains, trajectories, errors,
assumptions 2 and 4, integrator, reproducibility. Both renderers walk the
same list, so the HTML and the PDF say the same thing.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any

__all__ = ["Table", "Section", "report_sections", "format_value", "source_date"]

_MAX_LISTED = 20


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
    """

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""


@dataclass(frozen=True)
class Section:
    """One section of the report.

    Attributes
    ----------
    key : str
        Identifier, used as the HTML id (``verdict``, ``spec``, ``topology`` ...).
    title : str
        Heading.
    paragraphs : tuple of str
        Text paragraphs.
    tables : tuple of Table
        Tables, after the paragraphs.
    figures : tuple of str
        Keys of figures (see :func:`bearingcert.reports.plots.report_figures`).
    """

    key: str
    title: str
    paragraphs: tuple[str, ...] = ()
    tables: tuple[Table, ...] = ()
    figures: tuple[str, ...] = field(default_factory=tuple)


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


def _kv_table(data: Mapping[str, Any] | None, keys: Sequence[str] | None = None,
              caption: str = "", skip: Sequence[str] = ()) -> Table:
    data = data or {}
    rows = []
    for key in keys if keys is not None else list(data):
        if key in skip or key not in data:
            continue
        value = data[key]
        if isinstance(value, Mapping):
            for sub, v in value.items():
                rows.append((f"{key}.{sub}", format_value(v)))
        else:
            rows.append((key, format_value(value)))
    return Table(("quantity", "value"), tuple(rows), caption)


def _records_table(records: Sequence[Mapping[str, Any]], caption: str) -> Table:
    header: list[str] = []
    for rec in records:
        for k in rec:
            if k not in header:
                header.append(k)
    rows = tuple(tuple(format_value(rec.get(k)) for k in header) for rec in records)
    return Table(tuple(header), rows, caption)


def _flatten(data: Any, prefix: str = "") -> list[tuple[str, str]]:
    if isinstance(data, Mapping):
        out = []
        for k, v in data.items():
            out.extend(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return [(prefix, format_value(data))]


def _gains_table(prior: Mapping[str, Any] | None) -> Table:
    columns = [("a priori sigma", prior)]
    keys = []
    for _, d in columns:
        for k, _v in _flatten(d or {}):
            if k not in keys:
                keys.append(k)
    flat = [dict(_flatten(d or {})) for _, d in columns]
    rows = tuple((k, *(f.get(k, "n/a") for f in flat)) for k in keys)
    return Table(("quantity", *(c for c, _ in columns)), rows,
                 "Gain analysis (conditions (8) and (18)): "
                 "kappa1 = 2 n^2 S0 / (m sigma lambda), kappa2 = 4 n^2 S0 / (m sigma lambda).")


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
    d = c.to_dict(timings=False)
    have = set(figures)
    spec = d["spec"]
    secs: list[Section] = []

    # verdict ------------------------------------------------------------------
    evidence = Table(
        ("check", "status", "finding", "method", "tolerance"),
        tuple((ch.title, ch.status, ch.message, ch.method, ch.tolerance) for ch in c.checks),
        "Every check, with the method and tolerance that decided it.")
    paras = [f"Verdict: {c.verdict.upper()} (exit code {c.exit_code})."]
    paras += [f"Reason: {r}" for r in c.reasons]
    paras += [f"Note: {n}" for n in c.notes]
    secs.append(Section("verdict", "Verdict", tuple(paras), (evidence,)))

    # spec ---------------------------------------------------------------------
    keys = ("name", "description", "notes", "source", "sha256", "dimension", "n", "m",
            "leaders", "followers", "moving_leaders", "leader_velocity", "bound", "psi_is_zero",
            "gains", "gain_limits", "u_max", "sigma", "S0")
    secs.append(Section("spec", "Spec summary", (), (_kv_table(spec, keys),)))

    secs.append(Section("topology", "Topology", (
        f"{spec['n']} robots ({len(spec['leaders'])} leaders, {len(spec['followers'])} "
        f"followers), {spec['m']} edges, dimension {spec['dimension']}.",),
        figures=tuple(k for k in ("topology",) if k in have)))

    # rigidity -----------------------------------------------------------------
    rig = d["rigidity"]
    chk = c.check("uniqueness")
    tables: list[Table] = []
    paras = [chk.message] if chk is not None else []
    if rig:
        tables.append(_kv_table(rig, skip=("free_followers", "suggested_edges"),
                                caption="Rigidity analysis: lambda_min of B_ff and its "
                                "bound, uniqueness (Lemma 1), bearing rigidity rank."))
        if rig.get("free_followers"):
            tables.append(_records_table(rig["free_followers"], "Free followers (null space of "
                                         "B_ff mapped to robots and directions)."))
        if rig.get("suggested_edges"):
            tables.append(_records_table(rig["suggested_edges"], "Candidate edges that make "
                                         "B_ff nonsingular."))
    secs.append(Section("rigidity", "Rigidity (Lemma 1, Assumption 3)", tuple(paras),
                        tuple(tables)))

    # the proof ------------------------------------------------------------------
    ap = d["apriori"]
    rows = tuple((ch.title, ch.status, ch.message, ch.method) for ch in c.checks
                 if ch.role == "proof" and ch.key != "uniqueness")
    paras = []
    if ap.get("certified_by"):
        paras.append(f"Proven for all t >= 0 by the {ap['certified_by']}: ||e(0)|| = "
                     f"{format_value(ap['e0_norm'])} < {format_value(ap['radius_ball'])} "
                     f"(geometric limit), decay rate {format_value(ap['rate'])}.")
    else:
        paras.append("No proof covers this start: the first failing part is listed below.")
    if c.entry_time is not None:
        paras.append(f"The simulated state enters the certified ball at t = "
                     f"{format_value(c.entry_time)}; from then on convergence is proven, if the "
                     "simulation is accurate.")
    tables = [Table(("part of the proof", "status", "finding", "method"), rows,
                    "The a-priori proof (compensation-free invariant ball), all t >= 0.")]
    radii = {k: ap.get(k) for k in ("e0_norm", "radius_ball", "r_min", "r", "rate", "sigma", "Y",
                                     "Sbar", "psitilde_sup", "vtilde", "radius_paper",
                                     "radius_sharpened")}
    tables.append(_kv_table(radii, caption="A-priori figures. radius_paper / radius_sharpened: "
                            "the paper-style radii, which assume no bearing error is ever "
                            "exactly 0 (not used as a proof)."))
    secs.append(Section("proof", "The proof (all t >= 0)", tuple(paras), tuple(tables)))

    # gains --------------------------------------------------------------------
    chk = c.check("paper_condition")
    paras = [chk.message] if chk is not None else []
    tables = [_gains_table(d["gains"])] if d["gains"] else []
    secs.append(Section("gains", "Gains: the paper's conditions (8) and (18), as published",
                        tuple(paras), tuple(tables), tuple(k for k in ("gains",) if k in have)))

    # trajectories ---------------------------------------------------------------
    sim = d["simulation"] or {}
    paras = []
    if sim.get("error"):
        paras.append(f"The simulation did not finish: {format_value(sim['error'])}.")
    secs.append(Section("trajectories", "Trajectories", tuple(paras),
                        figures=tuple(k for k in ("trajectories",) if k in have)))

    # errors -------------------------------------------------------------------
    tr = d["trajectory"] or {}
    paras = []
    for key in ("corroboration", "convergence", "boundedness"):
        chk = c.check(key)
        if chk is not None:
            paras.append(f"{chk.title}: {chk.status} — {chk.message}")
    paras += list(c.notes)
    err_keys = [k for k in tr if "error" in k or "rate" in k or "settling" in k]
    tables = [_kv_table(tr, err_keys, "Convergence figures of the trajectory.")] \
        if err_keys else []
    corr = d["corroboration"]
    if corr:
        tables.append(_kv_table(corr, caption="The simulation against the proven bound "
                                "(corroboration, not proof)."))
    secs.append(Section("errors", "Formation errors", tuple(paras), tuple(tables),
                        tuple(k for k in ("errors",) if k in have)))

    # assumptions ----------------------------------------------------------------
    rows = []
    for key in ("assumption1", "assumption2", "assumption4"):
        chk = c.check(key)
        if chk is not None:
            rows.append((chk.title, chk.status, chk.message, chk.method))
    tables = [Table(("assumption", "status", "finding", "method"), tuple(rows))]
    if tr:
        tables.append(_kv_table(tr, skip=tuple(err_keys),
                                caption="Trajectory analysis: Assumptions 1, 2 and 4 "
                                "checked along the simulated trajectory."))
    secs.append(Section("assumptions", "Assumptions along the trajectory (evidence, sampled)",
                        ("Sampled along one simulated trajectory up to the horizon: evidence "
                         "shown beside the proof, never a part of it.",), tuple(tables),
                        tuple(k for k in ("assumptions",) if k in have)))

    if getattr(c, "implementation", None) is not None:  # the implemented controller: evidence
        imp = c.implementation
        secs.append(Section("implementation", "The law as implemented (evidence)", (
            imp.statement, imp.note), (Table(("quantity", "continuous law", "implemented"),
                                             tuple((k, format_value(a), format_value(b))
                                                   for k, a, b in imp.rows()),
                                             f"The same start over the same horizon; implemented: "
                                             f"{imp.description}."),)))

    # integrator -----------------------------------------------------------------
    stats = sim.get("stats") or {}
    tables = []
    if stats:
        tables.append(_kv_table(stats, caption="Integrator statistics."))
    if sim.get("settings"):
        tables.append(_kv_table(sim["settings"], caption="Simulation settings."))
    eps = (sim.get("settings") or {}).get("regularization")
    paras = [f"Simulated: {sim.get('law')}."]
    paras.append(f"Regularisation eps = {format_value(eps)}"
                 + (" (the paper's exact law)." if eps == 0 else
                    "; the simulated law differs from (3) for ||xi|| near sqrt(eps), and the "
                    "compensation-free proof covers it all the same."))
    paras.append("Wall-clock times are left out of the report files so that the same spec "
                 "and version give identical bytes; `bearingcert certify --json` prints them.")
    secs.append(Section("integrator", "Integrator and regularisation", tuple(paras),
                        tuple(tables)))

    # reproducibility ---------------------------------------------------------------
    date = source_date()
    paras = [f"Spec sha256: {spec.get('sha256')} (source: {spec.get('source')})."]
    if date is not None:
        paras.append(f"Generated (SOURCE_DATE_EPOCH): {date.strftime('%Y-%m-%d %H:%M:%S UTC')}.")
    tables = [Table(("package", "version"), tuple(sorted(d["versions"].items()))),
              Table(("setting", "value"), tuple(_flatten(d["settings"])),
                    "All settings of the run.")]
    secs.append(Section("reproducibility", "Reproducibility", tuple(paras), tuple(tables)))
    return secs

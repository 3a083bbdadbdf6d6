"""A campaign's report: ``campaign.html`` and ``campaign.pdf``, their tables and text.

The figures are :mod:`~bearingcert.campaigns.figures`' (importable from here).
The HTML is one self-contained file (inline SVG and CSS, autoescaped); the
PDF has a text page and one page per figure. A campaign in which a certified
start's run contradicts the proof says so first, in red.
"""

from __future__ import annotations

import io
import textwrap
from typing import Any

from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from bearingcert.campaigns.axes import IMPLEMENTATION, LEVEL_AXES, MODEL_AXES
from bearingcert.campaigns.figures import (
    campaign_figures,
    figure_convergence,
    figure_gain_map,
    figure_histograms,
    figure_implementation,
    figure_speeds,
)
from bearingcert.campaigns.result import IMPLEMENTATION_EVIDENCE
from bearingcert.formatting import key_values, number
from bearingcert.reports.plots import figure_svg, report_style
from bearingcert.tolerances import FLOOR_FACTOR

__all__ = [
    "campaign_figures",
    "figure_convergence",
    "figure_gain_map",
    "figure_speeds",
    "figure_implementation",
    "figure_histograms",
    "implementation_rows",
    "IMPLEMENTATION_HEADER",
    "render_campaign_html",
    "render_campaign_pdf",
]

#: The implementation table's columns (:attr:`ImplementationAxis.summary_header
#: <bearingcert.campaigns.axes.implementation.ImplementationAxis.summary_header>`).
IMPLEMENTATION_HEADER: list[str] = list(IMPLEMENTATION.summary_header)


def implementation_rows(result: Any) -> list[list[str]]:
    """The implementation table: one row per implementation level and gain / speed / parameter
    point (the implementation axis's
    :meth:`~bearingcert.campaigns.axes.implementation.ImplementationAxis.summary_rows`).

    Parameters
    ----------
    result : CampaignResult
        The campaign.

    Returns
    -------
    list of list of str
        Columns :data:`IMPLEMENTATION_HEADER`.
    """
    return IMPLEMENTATION.summary_rows(result)


def _fmt(v: Any, digits: int = 4) -> str:
    return number(v, digits, yes_no=True, floats_only=True, nonfinite="missing")


def _level_rows(result: Any) -> list[list[str]]:
    rows = []
    plan = result.plan
    for lv in result.levels:
        # the level axes' parts (the implementation level), then the model's
        extra = [p for axis in LEVEL_AXES + MODEL_AXES for p in axis.level_parts(plan, lv)]
        rows.append([str(lv.index), _fmt(lv.radius), " ".join(extra) or "-", str(lv.n),
                     str(lv.success), f"{lv.p:.3f}", f"[{lv.ci[0]:.3f}, {lv.ci[1]:.3f}]",
                     " ".join(f"{k}:{v}" for k, v in lv.outcomes.items() if v),
                     str(lv.certified), str(lv.violations),
                     _fmt(lv.final_error.get("p50")), _fmt(lv.final_error.get("p95")),
                     _fmt(lv.settling_time.get("p50")), _fmt(lv.peak_control.get("max")),
                     _fmt(lv.min_pair_distance)])
    return rows


_LEVEL_HEADER = ["level", "||e(0)||", "point", "n", "success", "p", "95 % CI", "outcomes",
                 "certified", "violations", "final p50", "final p95", "settling p50",
                 "peak |u|", "min distance"]

_TEMPLATE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>bearingcert campaign: {{ name }}</title>
<style>
body { font-family: "DejaVu Sans", Arial, sans-serif; font-size: 14px; margin: 2em auto;
       max-width: 1100px; color: #1f2328; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.6em; }
.box { border: 2px solid; border-radius: 6px; padding: 0.8em 1em; margin: 1em 0; }
.ok { border-color: #1a7f37; background: #dafbe1; }
.warn { border-color: #9a6700; background: #fff8c5; }
.fail { border-color: #cf222e; background: #ffebe9; font-weight: bold; }
table { border-collapse: collapse; font-size: 12px; margin: 0.6em 0; }
td, th { border: 1px solid #d0d7de; padding: 2px 6px; text-align: left; vertical-align: top; }
th { background: #f6f8fa; }
code, pre { font-family: "DejaVu Sans Mono", monospace; font-size: 12px; }
pre { background: #f6f8fa; padding: 0.5em; white-space: pre-wrap; }
figure { margin: 1em 0; } figcaption { font-size: 12px; color: #57606a; }
</style></head><body>
<h1>bearingcert campaign: {{ name }}</h1>
<p>Spec <code>{{ source }}</code> (sha256 {{ sha256[:16] }}&hellip;), law {{ law }},
{{ n }} samples over {{ radii|length }} radii and {{ models }} gain / speed / parameter point(s),
seed {{ seed }}, horizon {{ horizon }}.</p>
<div class="box {{ status }}">{{ headline }}</div>
{% if violations %}
<h2>Proof contradicted</h2>
<p class="box fail">These samples start inside the certified ball, where the compensation-free
proof promises {{ promise }}, and did not behave so. This means a flaw in the proof or in the
code: replay them (commands below).</p>
<table><tr><th>sample</th><th>||e(0)||</th><th>outcome</th><th>what</th></tr>
{% for r in violations %}<tr><td>{{ r.id }}</td><td>{{ '%.6g' % r.e0 }}</td><td>{{ r.outcome }}</td>
<td>{{ r.proof_note }}</td></tr>{% endfor %}</table>
{% endif %}
<h2>Certified radii (at the spec's gains)</h2>
<table><tr><th>certificate</th><th>radius</th><th>kind</th></tr>
{% for key, c in certified.items() %}<tr><td>{{ key }}</td><td>{{ c.radius_text }}</td>
<td>{{ c.kind }}{% if c.reason %}: {{ c.reason }}{% endif %}</td></tr>{% endfor %}</table>
<p>Automatic radii are scaled to {{ reference_kind }} ({{ reference }}). Success means
{{ success }}; outcomes: converged (||e(T)|| &le; max(10<sup>-3</sup> ||e(0)||, {{ floor_factor }} &times; the regularisation floor at T: the distance of the frozen-time equilibrium from the target, the same test as <code>simulate</code> and <code>certify</code>; sampled-data samples are held against the continuous law's floor), bounded, diverged,
collision (any pair of robots, not only neighbours), inconclusive (with the reason).</p>
{% if implementation_rows %}
<h2>Implemented controller (sampled-data levels)</h2>
<p class="box warn">{{ implementation_evidence }}</p>
<p>The continuous law's certified radius: {{ certified.ball.radius_text }} (the
compensation-free ball, a proof). Ultimate error: max ||e(t)|| over the last 10 % of the
horizon, the floor a sampled, noisy run sits on; pooled over the radii.</p>
<table><tr>{% for h in implementation_header %}<th>{{ h }}</th>{% endfor %}</tr>
{% for row in implementation_rows %}<tr>{% for c in row %}<td>{{ c }}</td>{% endfor %}</tr>{% endfor %}
</table>
{% endif %}
{% for key, fig in figures %}<figure>{{ fig.svg|safe }}<figcaption>Figure {{ loop.index }}:
{{ fig.caption }}</figcaption></figure>{% endfor %}
<h2>Levels</h2>
<table><tr>{% for h in level_header %}<th>{{ h }}</th>{% endfor %}</tr>
{% for row in level_rows %}<tr>{% for c in row %}<td>{{ c }}</td>{% endfor %}</tr>{% endfor %}
</table>
<h2>Worst cases</h2>
{% for w in worst %}<p><b>{{ w.id }}</b>: {{ w.why }} &mdash; outcome {{ w.record.outcome }}
({{ w.record.reason }}); ||e(0)|| = {{ '%.6g' % w.record.e0 }}, gains a = {{ w.record.a }},
b = {{ w.record.b }}.</p>{% if w.commands %}<pre>{% for c in w.commands %}{{ c }}
{% endfor %}</pre>{% endif %}{% else %}<p>None.</p>{% endfor %}
<h2>What is proven at each point</h2>
<table><tr><th>point</th><th>start-independent parts of the proof</th></tr>
{% for m, p in proofs %}<tr><td>{{ m }}</td><td>{{ p }}</td></tr>{% endfor %}</table>
<h2>Run</h2>
<pre>{{ run }}</pre>
</body></html>
"""


def _context(result: Any) -> dict[str, Any]:
    plan = result.plan
    cr = result.certified_radius
    certified = {}
    for key, c in cr.items():
        radius = c.get("radius")
        certified[key] = {"radius_text": _fmt(radius, 6) if radius else "none",
                          "kind": c["kind"], "reason": c.get("reason", "")}
    status = "fail" if result.violations else ("warn" if result.exit_code else "ok")
    run = "\n".join([
        "options:\n" + key_values(plan.options.model_dump()),
        "settings:\n" + key_values(plan.settings.model_dump()),
        f"lambda_min(B_ff) >= {_fmt(plan.lambda_lower, 8)} ({plan.lambda_method})",
        # the report depends only on the plan: how it ran differs run to run
        "scheduler, workers, batches and wall times: timing.json beside this report",
        f"config hash {plan.config_hash}",
    ])
    proofs = []
    seen = set()
    for m, p in zip(plan.models, plan.model_proofs):
        key = m.proof_key()
        if key in seen:
            continue
        seen.add(key)
        label = ", ".join(q for axis in MODEL_AXES for q in axis.proof_parts(plan, m))
        proofs.append((label, p.reason))
    return {
        "name": plan.name, "source": plan.source, "sha256": plan.sha256, "law": plan.law,
        "n": result.n_samples, "radii": plan.radii, "models": len(plan.models),
        "seed": plan.options.seed, "horizon": _fmt(plan.settings.horizon),
        "headline": result.headline, "status": status, "violations": result.violations,
        "promise": ("convergence" if plan.nominal.converges else
                    "that the error stays under the proven bound"),
        "certified": certified, "reference_kind": plan.reference_kind,
        "reference": _fmt(plan.reference_radius, 6),
        "success": ("converged or bounded" if plan.moving_leaders else "converged"),
        "floor_factor": f"{FLOOR_FACTOR:g}",
        "level_header": _LEVEL_HEADER, "level_rows": _level_rows(result),
        "worst": result.worst, "proofs": proofs, "run": run,
        "implementation_header": IMPLEMENTATION_HEADER,
        "implementation_rows": implementation_rows(result),
        "implementation_evidence": IMPLEMENTATION_EVIDENCE,
    }


def render_campaign_html(result: Any, figures: dict[str, tuple[Figure, str]] | None = None
                         ) -> str:
    """Render ``campaign.html``: one self-contained, autoescaped file with inline SVG figures.

    Parameters
    ----------
    result : CampaignResult
        The campaign.
    figures : dict, optional
        :func:`campaign_figures`'s output (drawn when omitted).

    Returns
    -------
    str
    """
    import jinja2

    figures = campaign_figures(result) if figures is None else figures
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    ctx = _context(result)
    ctx["figures"] = [(key, {"svg": figure_svg(fig, f"campaign-{key}"), "caption": caption})
                      for key, (fig, caption) in figures.items()]
    return env.from_string(_TEMPLATE).render(**ctx)


def _hanging(text: str, width: int = 118) -> list[tuple[str, str]]:
    """``text`` wrapped to ``width`` as PDF lines in the mono style, continuations indented."""
    return [(("  " if k else "") + part, "mono")
            for k, part in enumerate(textwrap.wrap(text, width))]


def _pdf_lines(result: Any, ctx: dict[str, Any]) -> list[tuple[str, str]]:
    """The text pages of ``campaign.pdf`` as ``(text, style)`` lines, already wrapped."""
    lines: list[tuple[str, str]] = [(f"bearingcert campaign: {ctx['name']}", "title"),
                                    ("", "body")]
    for text in textwrap.wrap(ctx["headline"], 95):
        lines.append((text, "alert" if result.violations else "body"))
    lines.append(("", "body"))
    lines.append(("Certified radii (at the spec's gains)", "h2"))
    for key, c in ctx["certified"].items():
        lines.extend(_hanging(f"{key}: {c['radius_text']} — {c['kind']}", 110))
    lines.append(("", "body"))
    if ctx["implementation_rows"]:
        lines.append(("Implemented controller (sampled-data levels)", "h2"))
        for text in textwrap.wrap(ctx["implementation_evidence"], 110):
            lines.append((text, "body"))
        for row in ctx["implementation_rows"]:
            text = (f"{row[0]} {row[1]} h={row[2]} ms noise={row[3]} deg bias={row[4]} deg "
                    f"delay={row[5]} sat={row[6]} n={row[7]} P(conv) {row[8]} P(bounded) "
                    f"{row[9]} ultimate p50 {row[10]} ({row[11]}) sat. duty {row[13]}")
            lines.extend(_hanging(text))
        lines.append(("", "body"))
    lines.append(("Levels", "h2"))
    for row in ctx["level_rows"]:
        text = (f"L{row[0]} r={row[1]} {row[2]} n={row[3]} p={row[5]} CI {row[6]} {row[7]} "
                f"certified {row[8]} violations {row[9]} final p50 {row[10]}")
        lines.extend(_hanging(text))
    lines.append(("", "body"))
    lines.append(("Worst cases", "h2"))
    for w in result.worst:
        lines.extend(_hanging(f"{w.id}: {w.why}; {w.record['outcome']} ({w.record['reason']})"))
        for c in w.commands:
            for k, part in enumerate(textwrap.wrap(c, 116)):
                lines.append(("    " + part, "mono"))
    return lines

def render_campaign_pdf(result: Any, figures: dict[str, tuple[Figure, str]] | None = None
                        ) -> bytes:
    """Render ``campaign.pdf``: text pages (summary, levels, worst cases), then the figures.

    Parameters
    ----------
    result : CampaignResult
        The campaign.
    figures : dict, optional
        :func:`campaign_figures`'s output (drawn when omitted).

    Returns
    -------
    bytes
    """
    figures = campaign_figures(result) if figures is None else figures
    ctx = _context(result)
    lines = _pdf_lines(result, ctx)
    sizes = {"title": (14, 20, "bold", "#1f2328"), "h2": (11, 17, "bold", "#1f2328"),
             "body": (9, 12, "normal", "#1f2328"), "alert": (9, 12, "bold", "#cf222e"),
             "mono": (7, 9.5, "normal", "#1f2328")}
    buf = io.BytesIO()
    with report_style(), PdfPages(buf, metadata={"Title": f"bearingcert campaign: {ctx['name']}",
                                                 "CreationDate": None, "ModDate": None}) as pdf:
        page, y = None, 0.0
        height_pt = 11.69 * 72
        for text, style in lines:
            size, step, weight, colour = sizes[style]
            if page is None or y + step > height_pt - 50:
                if page is not None:
                    pdf.savefig(page)
                page, y = Figure(figsize=(8.27, 11.69)), 50.0
            y += step
            page.text(0.085, 1 - y / height_pt, text, fontsize=size, weight=weight, color=colour,
                      family="DejaVu Sans Mono" if style == "mono" else "DejaVu Sans")
        if page is not None:
            pdf.savefig(page)
        for key, (fig, caption) in figures.items():
            fig.text(0.01, 0.005, textwrap.shorten(caption, 160), fontsize=6, color="#57606a")
            pdf.savefig(fig)
    return buf.getvalue()

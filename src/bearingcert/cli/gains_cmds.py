"""``bearingcert gains``: certify the spec's gains and recommend gains."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from bearingcert.cli.common import SPEC_HELP, emit_json, fail, handle_errors
from bearingcert.formatting import number

__all__ = ["register", "render_gains", "write_gains_plot", "PLOT_FORMATS"]

#: File types ``--plot`` writes, by suffix.
PLOT_FORMATS = (".svg", ".pdf", ".png")


def _num(v: float | None, digits: int = 4) -> str:
    return number(v, digits, missing="—")


def render_gains(report) -> None:
    """Print a readable summary of a gain report on stdout (rich).

    Parameters
    ----------
    report : GainReport
        The report of :func:`bearingcert.gains.analyze.analyze_gains`.
    """
    from rich.console import Console
    from rich.table import Table

    console = Console(highlight=False)
    d = report.to_dict()
    kind = "moving leaders: Theorem 2, condition (18)" if report.moving_leaders \
        else "fixed leaders: Theorem 1, condition (8)"
    console.print(f"[bold]{report.name}[/bold] — n = {report.n}, m = {report.m}; {kind}")
    console.print(f"  lambda = {_num(report.lambda_min_used, 6)}: {report.lambda_method}")
    pr = report.proof
    if pr is not None:
        _render_proof(console, pr)
    ap = report.apriori
    if ap is not None:
        _render_apriori(console, ap)
    console.print("  The paper's conditions as published (evaluated with the sigma and S0 below; "
                  "hypotheses not proven):")
    console.print(f"  S0 = {_num(report.S0, 6)} ({report.S0_source}); sigma = "
                  f"{_num(report.sigma, 6)} ({report.sigma_source})")
    table = Table(show_header=True, header_style="bold")
    for col in ("", "kappa", "a·b", "margin a·b/kappa", "condition", "applies"):
        table.add_column(col)
    t1, t2 = d["theorem1"], d["theorem2"]
    for label, th in (("Theorem 1 (8)", t1), ("Theorem 2 (18)", t2)):
        table.add_row(label, _num(th["kappa"]), _num(report.ab), _num(th["margin"], 3),
                      "met" if th["satisfied"] else "NOT met", "yes" if th["applicable"] else "no")
    console.print(table)
    rate = report.theorem1.rate
    if rate is not None and rate > 0:
        console.print(f"  Paper's Theorem 1 rate atilde = {_num(rate)}: ||e(t)|| <= "
                      f"{_num(report.theorem1.e0)} exp(-{_num(rate)} t / 2)")
    else:
        console.print(f"  Paper's Theorem 1 rate atilde = {_num(rate)} (no guaranteed decay)")
    if report.moving_leaders:
        console.print(f"  Theorem 2: vtilde = {_num(t2['vtilde'], 6)} ({t2['vtilde_method']}); "
                      f"ultimate bound radius {_num(t2['bound_radius'])}")
    region = report.region
    at = report.pattern_radius
    what = (f"a·b >= kappa_P({_num(at)})·(1 + {report.margin:g}), the sliding-pattern "
            "certificate" if at is not None else
            f"a above the invariant ball's floor and a·b >= kappa_S(||e(0)||)·"
            f"(1 + {report.margin:g})")
    console.print(f"  Admissible region ({what}, limits: {region.limits_source}): "
                  f"{region.reason}")
    rec = report.recommended
    if rec.a is not None:
        console.print(f"  Recommended ({rec.objective}, {rec.solver} {rec.status}): "
                      f"a = {_num(rec.a, 6)}, b = {_num(rec.b, 6)}, rate {_num(rec.rate)}, "
                      f"bound radius {_num(rec.bound_radius)}")
    else:
        console.print(f"  Recommended ({rec.objective}): none — {rec.status}")
    for note in report.notes:
        if not note.startswith("Verdict: "):  # the a-priori reason, printed above
            console.print(f"  note: {note}")
    console.print(f"Verdict: {report.verdict}")


def _render_proof(console, pr) -> None:
    """The proofs that decide the verdict: the compensation-free ball, the sliding patterns."""
    ball = pr.ball
    state = "PROVEN" if pr.ball_holds else "not proven"
    console.print(f"  [bold]Proof for all t >= 0[/bold] (compensation-free invariant ball): "
                  f"{state}")
    console.print(f"    {ball.reason}")
    console.print(f"    geometric limit r_sigma = {_num(ball.radius, 6)}; smallest invariant "
                  f"radius {_num(ball.r_min, 6)}; sup psitilde = {_num(pr.psitilde_sup.value)}")
    p = pr.pattern
    if p is not None:
        state = "PROVEN" if pr.pattern_holds else "not proven"
        console.print(f"  [bold]Proof for all t >= 0[/bold] (sliding-pattern certificate): {state}")
        console.print(f"    {p.reason}")
        if p.attempted:
            console.print(f"    kappa_P(0) = {_num(p.kappa0)}, kappa_P(r_sigma) = "
                          f"{_num(p.kappa_limit)}, a·b = {_num(p.ab)}; certified radius "
                          f"{_num(p.radius, 6)} (r_sigma = {_num(p.r_sigma, 6)}); "
                          f"{p.patterns} sliding sets, n_Z "
                          f"{'exact' if p.supports_exact else 'bounded by n_f'}")
    a1 = pr.assumption1
    if a1 is not None:
        st = {True: "proven", False: "REFUTED", None: "not proven"}[a1.holds]
        console.print(f"    Assumption 1 for all t >= 0 on the ball (r = {_num(a1.radius, 6)}): "
                      f"{st}")
    if not pr.gain_limits_ok:
        console.print(f"    {pr.gain_limits_reason}")
    if pr.inputs.holds is False:
        console.print(f"    input bound {_num(pr.inputs.bound)} > u_max = {_num(pr.inputs.u_max)}")


def _render_apriori(console, ap) -> None:
    """The paper-style conditions as functions of r: radii, conditional on no sliding."""
    th = "Theorem 2 (moving leaders)" if ap.theorem == 2 else "Theorem 1 (fixed leaders)"
    console.print(f"  [bold]Paper-style radii[/bold] ({th}; valid only while no bearing error "
                  "is exactly 0 — law (3) slides there — so not used as the proof):")
    console.print(f"    radius r* = {_num(ap.sharpened.radius, 6)} (sharpened), "
                  f"{_num(ap.paper.radius, 6)} (corrected paper); ||e(0)|| = "
                  f"{_num(ap.e0_norm, 6)}, n_f = {ap.data.n_followers}, m_f = {ap.data.m_f}")
    for rad in (ap.sharpened, ap.paper):
        if not rad.verified:
            console.print(f"    {rad.condition}: {rad.reason}")
    at = ap.at_start
    if ap.certified_by:
        console.print(f"    start inside the {ap.certified_by} radius: at r = "
                      f"{_num(at.r, 6)}, a·b = {_num(at.ab)} > kappa = {_num(at.kappa)}; sigma = "
                      f"{_num(at.sigma)}, Y = {_num(at.Y)}, Sbar = {_num(at.Sbar)}, rate "
                      f"{_num(at.rate)}")
        env = ap.envelope_dict() or {}
        if ap.theorem == 1:
            console.print(f"    ||e(t)|| <= {_num(ap.e0_upper)} exp(-{_num(at.rate)} t / 2)")
        else:
            console.print(f"    ||e(t)||^2 <= e0^2 exp(-rate t) + (2c/rate)(1 - exp(-rate t)), "
                          f"c = {_num(env.get('c'))}; set radius {_num(at.set_radius)}")
    else:
        console.print(f"    start outside both radii: {ap.reason}")
    if ap.vtilde is not None:
        console.print(f"    vtilde on [0, inf): {ap.vtilde.reason}")
    a1 = ap.assumption1
    if a1 is not None:
        state = {True: "proven", False: "REFUTED", None: "not proven"}[a1.holds]
        console.print(f"    Assumption 1 for all t >= 0 on the ball (r = {_num(a1.radius, 6)}): "
                      f"{state} — {a1.reason}")


def write_gains_plot(report, path: Path) -> Path:
    """Write the gain plane (and the Pareto front, when the design has one) to ``path``.

    Parameters
    ----------
    report : GainReport
        The report of :func:`bearingcert.gains.analyze.analyze_gains`.
    path : pathlib.Path
        The file; its suffix (one of :data:`PLOT_FORMATS`) picks the format.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    import io

    from bearingcert.fileio import atomic_write
    from bearingcert.reports.figures import gains_figure
    from bearingcert.reports.plots import report_style

    fmt = path.suffix.lower()[1:]
    metadata = {"svg": {"Date": None}, "pdf": {"CreationDate": None}, "png": {}}[fmt]
    buf = io.BytesIO()
    fig = gains_figure(report)
    with report_style({"svg.hashsalt": "bearingcert-gains"}):
        fig.savefig(buf, format=fmt, metadata=metadata)
    return atomic_write(path, buf.getvalue())


def register(app: typer.Typer) -> None:
    """Add the ``gains`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    @handle_errors
    def gains(
        spec: Annotated[str, typer.Argument(help=SPEC_HELP)] = "paper-case1",
        objective: Annotated[str, typer.Option(
            "--objective", help="max-rate | min-bound | min-gain | pareto.")] = "max-rate",
        margin: Annotated[float, typer.Option(
            "--margin", help="Relative margin: a·b >= kappa·(1 + margin).")] = 0.1,
        json_: Annotated[bool, typer.Option("--json", help="Print one JSON document.")] = False,
        plot: Annotated[Optional[Path], typer.Option(
            "--plot", help="Write the (a, b) plane to FILE (.svg, .pdf or .png); with "
            "--objective pareto, the Pareto front below it.", show_default=False)] = None,
        radius: Annotated[Optional[float], typer.Option(
            "--radius", help="Design gains that certify every start within R of the target "
            "(sliding-pattern certificate; default ||e(0)||).", show_default=False)] = None,
    ) -> None:
        """Certify the spec's start and gains a priori, quote conditions (8)/(18), recommend gains.

        Exit 0 when the a-priori certificate covers the start (a condition
        proved at r = ||e(0)||, Assumption 1 and vtilde proved for all t),
        1 when it does not, 2 bad input, 3 inconclusive (no proved lambda
        bound, Assumption 1 or vtilde undecided, or the solver did not return
        an optimal status).
        """
        from bearingcert.gains import analyze_gains
        from bearingcert.model import load_formation

        if plot is not None and plot.suffix.lower() not in PLOT_FORMATS:
            fail(f"--plot: {plot.name}: unknown file type {plot.suffix or '(none)'}; "
                 f"use {', '.join(PLOT_FORMATS)}", 2)
        formation = load_formation(spec)
        if objective == "min-bound" and not formation.moving_leaders:
            fail("--objective min-bound: the leaders are fixed, so there is no ultimate bound "
                 "to minimise (the error converges to 0); use max-rate, min-gain or pareto", 2)
        if radius is not None and not radius > 0:
            fail(f"--radius: must be a positive number, got {radius:g}", 2)
        report = analyze_gains(formation, objective=objective, margin=margin, radius=radius)
        if json_:
            emit_json(report)
        else:
            render_gains(report)
        if plot is not None:
            try:
                write_gains_plot(report, plot)
            except OSError as err:
                fail(f"--plot: cannot write {plot}: {err}", 2)
            if objective == "pareto" and not report.recommended.pareto:
                print(f"bearingcert: no Pareto front to plot ({report.recommended.status}); "
                      f"wrote the (a, b) plane to {plot}", file=sys.stderr)
            elif not json_:
                print(f"wrote {plot}", file=sys.stderr)
        raise typer.Exit(report.exit_code)

"""``bearingcert gains``: certify the spec's gains and recommend gains."""

from __future__ import annotations

import math
from typing import Annotated

import typer

from bearingcert.cli.common import SPEC_HELP, emit_json, handle_errors

__all__ = ["register", "render_gains"]


def _num(v: float | None, digits: int = 4) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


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
    console.print(f"  S0 = {_num(report.S0, 6)} ({report.S0_source}); sigma = "
                  f"{_num(report.sigma, 6)} ({report.sigma_source})")
    console.print(f"  lambda = {_num(report.lambda_min_used, 6)}: {report.lambda_method}")
    table = Table(show_header=True, header_style="bold")
    for col in ("", "kappa", "a·b", "margin a·b/kappa", "condition", "applies"):
        table.add_column(col)
    t1, t2 = d["theorem1"], d["theorem2"]
    for label, th in (("Theorem 1 (8)", t1), ("Theorem 2 (18)", t2)):
        table.add_row(label, _num(th["kappa"]), _num(report.ab), _num(th["margin"], 3),
                      "met" if th["satisfied"] else "NOT met", "yes" if th["applicable"] else "no")
    console.print(table)
    rate = report.theorem1["rate"]
    if rate is not None and rate > 0:
        console.print(f"  Theorem 1 rate atilde = {_num(rate)}: ||e(t)|| <= "
                      f"{_num(report.theorem1['e0'])} exp(-{_num(rate)} t / 2)")
    else:
        console.print(f"  Theorem 1 rate atilde = {_num(rate)} (no guaranteed decay)")
    if report.moving_leaders:
        console.print(f"  Theorem 2: vtilde = {_num(t2['vtilde'], 6)} ({t2['vtilde_method']}); "
                      f"ultimate bound radius {_num(t2['bound_radius'])}")
    region = report.region
    console.print(f"  Admissible region (a·b >= kappa·(1 + {report.margin:g}), limits: "
                  f"{region.limits_source}): {region.reason}")
    rec = report.recommended
    if rec.a is not None:
        console.print(f"  Recommended ({rec.objective}, {rec.solver} {rec.status}): "
                      f"a = {_num(rec.a, 6)}, b = {_num(rec.b, 6)}, rate {_num(rec.rate)}, "
                      f"bound radius {_num(rec.bound_radius)}")
    else:
        console.print(f"  Recommended ({rec.objective}): none — {rec.status}")
    for note in report.notes:
        console.print(f"  note: {note}")
    console.print(f"Verdict: {report.verdict}")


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
    ) -> None:
        """Check the spec's gains against conditions (8)/(18) and recommend gains.

        Exit 0 when the gains meet the applicable theorem (Theorem 1 fixed
        leaders, Theorem 2 moving), 1 when not or the admissible region is
        empty, 2 bad input, 3 inconclusive (no proved lambda bound, or the
        solver did not return an optimal status).
        """
        from bearingcert.gains import analyze_gains
        from bearingcert.spec import load_formation

        report = analyze_gains(load_formation(spec), objective=objective, margin=margin)
        if json_:
            emit_json(report)
        else:
            render_gains(report)
        raise typer.Exit(report.exit_code)

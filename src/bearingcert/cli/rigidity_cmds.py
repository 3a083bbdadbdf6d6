"""``bearingcert rigidity`` and ``bearingcert generate``."""

from __future__ import annotations

import contextlib
import shlex
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Optional

import typer

from bearingcert.cli.common import SPEC_HELP, emit_json, fail, handle_errors
from bearingcert.errors import NumericalApproximationWarning
from bearingcert.formatting import number

__all__ = ["register", "render_report"]


def _fmt(v: object) -> str:
    return number(v, 6, missing="—", floats_only=True)


#: Formations at least this large get progress lines on stderr (also when not a terminal).
PROGRESS_MIN_ROBOTS = 20_000


def _note(message: str) -> None:
    print(f"bearingcert: {message}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def _status(message: str) -> Iterator[None]:
    """A transient spinner on a terminal's stderr while a long step runs (nothing otherwise)."""
    if not sys.stderr.isatty():
        yield
        return
    from bearingcert.cli.common import err_console

    with err_console().status(message):
        yield


def render_report(report) -> None:
    """Print a readable summary of a :class:`~bearingcert.rigidity.analyze.RigidityReport`.

    Parameters
    ----------
    report : RigidityReport
        The analysis result.
    """
    from rich.console import Console
    from rich.table import Table

    con = Console(highlight=False, soft_wrap=True)
    verdict = {True: "[green]UNIQUE[/]", False: "[red]NOT UNIQUE[/]",
               None: "[yellow]INCONCLUSIVE[/]"}[report.unique]
    con.print(f"[bold]{report.name}[/]: n = {report.n} ({len(report.leaders)} leaders), "
              f"m = {report.m}, p = {report.dimension} — {verdict}")
    t = Table(show_header=False, box=None, pad_edge=False)
    t.add_column(style="bold")
    t.add_column(overflow="fold")
    t.add_row("lambda_min(B_ff)", f"{_fmt(report.lambda_min)}  ({report.lambda_min_method}; "
              f"residual {report.lambda_min_residual:.1e})")
    t.add_row("lower bound", f"{_fmt(report.lambda_min_lower_bound)}  ({report.bound_method})")
    t.add_row("verdict", f"{report.status}: {report.reason}")
    t.add_row("proof", report.method)
    rigid = "yes" if report.infinitesimally_bearing_rigid else "no"
    t.add_row("inf. bearing rigid", f"{rigid}: rank R_B = {report.rigidity_rank}, "
              f"pn - p - 1 = {report.expected_rank} ({report.rank_method})")
    con.print(t)
    if report.free_followers:
        ft = Table(title=f"free followers (null space of B_ff, dimension {report.null_dimension})")
        ft.add_column("follower")
        ft.add_column("dof")
        ft.add_column("directions")
        for f in report.free_followers:
            dirs = "; ".join("(" + ", ".join(f"{c:.3f}" for c in d) + ")" for d in f["directions"])
            ft.add_row(str(f["id"]), str(f["dof"]), dirs)
        con.print(ft)
    lead = report.leader_suggestion
    if lead is not None:
        con.print(f"[bold red]leaders[/]: {lead['summary']}")
        con.print(f"  why: {lead['reason']}")
        con.print(f"  ({lead['method']})")
    if report.suggested_edges:
        done = "makes B_ff nonsingular" if report.suggestions_complete else "NOT sufficient"
        st = Table(title=f"suggested edges (greedy, cumulative; {done})")
        st.add_column("edge")
        st.add_column("length")
        st.add_column("lambda_min after")
        st.add_column("null dim after")
        for s in report.suggested_edges:
            st.add_row(f"{s['edge'][0]} - {s['edge'][1]}", f"{s['length']:.4g}",
                       f"{s['lambda_min']:.4g}", str(s["null_dimension"]))
        con.print(st)


def register(app: typer.Typer) -> None:
    """Add the ``rigidity`` and ``generate`` commands to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    @handle_errors
    def rigidity(
        spec: Annotated[Optional[str], typer.Argument(help=SPEC_HELP)] = None,
        json_: Annotated[bool, typer.Option("--json", help="Print one JSON document.")] = False,
        rigorous: Annotated[bool, typer.Option(
            "--rigorous/--no-rigorous",
            help="Prove a lower bound on lambda_min(B_ff) (exact or verified floating point).",
        )] = True,
    ) -> None:
        """Bearing rigidity: is the formation fixed by its leaders and bearings (Lemma 1)?

        Exit 0 unique (rigorous bound > 0), 1 not unique (an exactly verified
        null vector of B_ff), 2 bad input, 3 inconclusive (neither proven).
        """
        from bearingcert.rigidity import analyze_rigidity
        from bearingcert.model import load_formation

        start = time.perf_counter()
        with _status("loading the spec"):
            formation = load_formation(spec)
        loaded = time.perf_counter() - start
        big = formation.n >= PROGRESS_MIN_ROBOTS or loaded > 2.0
        if big:
            _note(f"loaded {formation.name}: n = {formation.n}, m = {formation.m} in "
                  f"{loaded:.1f} s; analysing B_ff ({formation.dimension * formation.n_followers}"
                  " x same)")
        with warnings.catch_warnings(record=True) as caught, \
                _status(f"analysing {formation.name} (n = {formation.n})"):
            warnings.simplefilter("always", NumericalApproximationWarning)
            report = analyze_rigidity(formation, rigorous=rigorous)
        if big:
            _note(f"analysed in {time.perf_counter() - start - loaded:.1f} s")
        for w in caught:
            print(f"bearingcert: warning: {w.message}", file=sys.stderr)
        if json_:
            emit_json(report)
        else:
            render_report(report)
        raise typer.Exit(report.exit_code)

    @app.command()
    @handle_errors
    def generate(
        kind: Annotated[str, typer.Argument(help="Generator: grid or delaunay.")],
        n: Annotated[int, typer.Option("--n", help="Number of robots.")] = 100,
        dimension: Annotated[int, typer.Option("--dimension", "-p", help="2 or 3.")] = 2,
        seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
        out: Annotated[Optional[Path], typer.Option(
            "--out", help="Write to this file (.yaml/.yml or .json); default stdout.")] = None,
        name: Annotated[Optional[str], typer.Option("--name", help="Spec name.")] = None,
        horizon: Annotated[float, typer.Option("--horizon", help="Simulation horizon.")] = 30.0,
        perturbation: Annotated[float, typer.Option(
            "--perturbation", help="Std. dev. of the followers' initial offsets.")] = 0.2,
    ) -> None:
        """Generate a formation spec (two leaders; followers start near their targets)."""
        from bearingcert.design.generators import KINDS, generate_spec, spec_to_yaml

        if kind not in KINDS:
            fail(f"generate: unknown kind '{kind}' (use {', '.join(KINDS)})", 2)
        if dimension not in (2, 3):
            fail(f"generate: --dimension must be 2 or 3, got {dimension}", 2)
        if n < dimension + 1:
            fail(f"generate: --n must be at least {dimension + 1}, got {n}", 2)
        if not (horizon > 0 and perturbation >= 0):
            fail("generate: --horizon must be positive and --perturbation non-negative", 2)
        spec = generate_spec(kind, n, dimension, seed=seed, name=name,  # type: ignore[arg-type]
                             horizon=horizon, perturbation=perturbation)
        cmd = ["bearingcert", "generate", kind, "--n", str(n), "--dimension", str(dimension),
               "--seed", str(seed)]
        if name:
            cmd += ["--name", name]
        if horizon != 30.0:
            cmd += ["--horizon", f"{horizon:g}"]
        if perturbation != 0.2:
            cmd += ["--perturbation", f"{perturbation:g}"]
        if out is not None:
            cmd += ["--out", str(out)]
        header = (f"Generated by: {shlex.join(cmd)}\n{spec['description']}\n"
                  f"Followers start at target + N(0, {perturbation:g}^2) per coordinate (seeded); "
                  "dynamics and bound as the paper's (24).")
        if out is not None and out.suffix.lower() == ".json":
            from bearingcert.jsonutil import dumps

            text = dumps(spec) + "\n"
        elif out is None or out.suffix.lower() in (".yaml", ".yml"):
            text = spec_to_yaml(spec, header=header)
        else:
            fail(f"generate: --out {out}: use a .yaml, .yml or .json file", 2)
        if out is None:
            sys.stdout.write(text)
        else:
            try:
                out.write_text(text, encoding="utf-8")
            except OSError as exc:
                fail(f"generate: cannot write {out}: {exc.strerror}", 2)
            print(f"wrote {out}: n = {n}, m = {len(spec['edges'])}", file=sys.stderr)

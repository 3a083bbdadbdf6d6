"""``bearingcert certify``: certificates and their HTML/PDF/JSON reports.

Exit codes: 0 certified, 1 empirical or failed, 2 bad input, 3 inconclusive;
with several specs, the largest of their codes.
"""

from __future__ import annotations

import gc
import sys
import time
from contextlib import nullcontext
from pathlib import Path
from typing import Annotated, Any

import typer

from bearingcert.cli.common import emit_json, fail
from bearingcert.errors import BearingCertError, exit_code_for
from bearingcert.processes import collector_paused
from bearingcert.reports.early import EarlyReportWriter

__all__ = ["register", "run_certify", "parse_formats", "regenerate_shipped_reports"]

FORMAT_HELP = "Comma-separated report formats: html, pdf, json (default: all three)."


def parse_formats(text: str) -> tuple[str, ...]:
    """Parse ``--format``: a comma-separated subset of html, pdf, json.

    Parameters
    ----------
    text : str
        E.g. ``"html,json"``.

    Returns
    -------
    tuple of str

    Raises
    ------
    ValueError
        For an unknown or empty list.

    Examples
    --------
    >>> parse_formats("json, html")
    ('json', 'html')
    """
    from bearingcert.types import REPORT_FORMATS  # not the writer: it imports matplotlib

    formats = tuple(dict.fromkeys(f.strip().lower() for f in text.split(",") if f.strip()))
    bad = [f for f in formats if f not in REPORT_FORMATS]
    if bad or not formats:
        raise ValueError(f"--format: unknown format(s) {', '.join(bad) or '(none)'}; "
                         f"choose from {', '.join(REPORT_FORMATS)}")
    return formats


class _Progress:
    """Progress lines on stderr: one per step, with the time since the spec started."""

    def __init__(self, label: str, quiet: bool = False) -> None:
        self.label = label
        self.quiet = quiet
        self.start = time.perf_counter()

    def __call__(self, message: str) -> None:
        if not self.quiet:
            elapsed = time.perf_counter() - self.start
            print(f"bearingcert: [{self.label}] {elapsed:6.2f} s  {message}", file=sys.stderr,
                  flush=True)


def run_certify(
    spec: str | None,
    out: Path,
    formats: tuple[str, ...],
    *,
    quiet: bool = False,
    overrides: dict[str, Any] | None = None,
) -> tuple[int, Any]:
    """Certify one spec and write its reports (the body of the command, per spec).

    Parameters
    ----------
    spec : str or None
        A spec path or shipped name (None: the default formation).
    out : pathlib.Path
        The reports directory.
    formats : tuple of str
        Report formats to write.
    quiet : bool
        Suppress the progress lines.
    overrides : dict, optional
        Keyword overrides passed to :func:`bearingcert.certificate.certify`.

    Returns
    -------
    tuple of (int, Certificate or None)
        The exit code and the certificate (None on bad input or an error).
    """
    # a cold process: a child imports the report stack (matplotlib, fonts, templates) while
    # this one imports the analysis stack and certifies; the child then writes the reports
    writer = EarlyReportWriter.start(out, formats) \
        if "bearingcert.reports.writer" not in sys.modules else None
    with collector_paused():  # the imports: long-lived objects, no garbage
        from bearingcert.certificate import certify
        from bearingcert.model import load_formation

    label = spec or "paper-case1"
    gc.freeze()  # ... never walked again by a full collection until this spec is done
    try:
        formation = load_formation(spec)
        progress = _Progress(label, quiet)
        cert = certify(formation, progress=progress, **(overrides or {}))
        progress("writing reports: " + ", ".join(formats))
        early, writer = writer, None  # finished once, whatever happens below
        written = early.finish(cert) if early is not None else None
        if written is None:  # no child, or it failed: the same files, written here
            from bearingcert.reports import write_report

            with collector_paused():  # the figures' objects become garbage only at the end
                written = write_report(cert, out, formats, parallel=True)
    except BearingCertError as err:
        print(f"bearingcert: error: {err}", file=sys.stderr)
        return exit_code_for(err), None
    except OSError as err:
        print(f"bearingcert: error: {label}: cannot write the report: {err}", file=sys.stderr)
        return 2, None
    finally:
        if writer is not None:
            writer.finish(None)  # nothing to write (an error before the reports)
        gc.unfreeze()
    progress(f"done: {cert.verdict}")
    if not quiet:
        files = ", ".join(str(p) for p in written.values())
        print(f"bearingcert: [{label}] wrote {files}", file=sys.stderr)
    return cert.exit_code, cert


def regenerate_shipped_reports(
    out: Path, formats: tuple[str, ...], *, quiet: bool = False,
    specs: dict[str, Path] | None = None,
) -> tuple[int, list[dict[str, Any]]]:
    """Certify every shipped formation into ``out`` and write ``out/index.json``.

    All specs are certified in this process, one after the other; each spec's
    files are byte-identical to those of a single-spec run, because nothing a
    certification computes depends on what ran before it in the process (the
    sparse eigensolver starts from a seeded vector, the gain design builds
    fresh cvxpy problems, figures are bare matplotlib Figures with fixed SVG
    hash salts; ``tests/test_reports.py`` checks this in both orders).

    Parameters
    ----------
    out : pathlib.Path
        The reports directory (``reports`` in the repository).
    formats : tuple of str
        Report formats to write.
    quiet : bool
        Suppress the progress lines.
    specs : dict of str to pathlib.Path, optional
        The specs by name; default the shipped formations.

    Returns
    -------
    tuple of (int, list of dict)
        The largest exit code and the certificates (as JSON data).
    """
    import json

    from bearingcert import __version__
    from bearingcert.jsonutil import dumps
    from bearingcert.reports.writer import REPORT_FILES, report_dirname, write_manifest
    from bearingcert.model import shipped_formations

    shipped = specs is None
    specs = shipped_formations() if specs is None else specs
    worst, certs, entries = 0, [], []
    for stem, path in specs.items():
        target = stem if shipped else str(path)  # shipped ones by name, as a user would
        code, cert = run_certify(target, out, formats, quiet=quiet)
        worst = max(worst, code)
        if cert is None:
            print(f"bearingcert: error: {stem}: no certificate (exit {code})", file=sys.stderr)
            continue
        data = json.loads(dumps(cert.to_dict()))
        del cert  # one certificate (trajectory, figures) in memory at a time
        certs.append(data)
        entries.append({
            "name": data["name"], "spec": path.name, "sha256": data["spec"]["sha256"],
            "verdict": data["verdict"], "exit_code": data["exit_code"],
            "directory": report_dirname(data["name"]),
            "files": [REPORT_FILES[f] for f in formats],
        })
    write_manifest(out, entries, __version__)
    return worst, certs


def register(app: typer.Typer) -> None:
    """Add ``certify`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    def certify(
        specs: Annotated[list[str] | None, typer.Argument(
            help="Spec files or shipped formation names; default paper-case1.",
            show_default=False)] = None,
        out: Annotated[Path, typer.Option("--out", help="Reports directory.")] = Path("reports"),
        format_: Annotated[str, typer.Option("--format", help=FORMAT_HELP)] = "html,pdf,json",
        json_: Annotated[bool, typer.Option(
            "--json", help="Print the certificate(s) as JSON on stdout.")] = False,
        all_: Annotated[bool, typer.Option(
            "--all", help="Certify every shipped formation and write OUT/index.json "
            "(regenerates the repository's reports/: bearingcert certify --all --out reports).")
        ] = False,
        horizon: Annotated[float | None, typer.Option(
            help="Override the simulation horizon.")] = None,
        regularization: Annotated[float | None, typer.Option(
            help="Override eps of the compensation term (0: the paper's exact law).")] = None,
        proof_budget: Annotated[int | None, typer.Option(
            "--proof-budget", help="Override the spec's proof.max_evaluations: interval box "
            "evaluations of the all-time branch and bound per follower group (default 4000; "
            "effort only: a proof that does not finish is inconclusive).")] = None,
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress lines.")] = False,
    ) -> None:
        """Certify formations: one verdict each, with HTML, PDF and JSON reports.

        Exit 0 certified, 1 empirical or failed, 2 bad input, 3 inconclusive
        (several specs: the largest code).
        """
        try:
            formats = parse_formats(format_)
        except ValueError as err:
            fail(str(err), 2)
        for name, value in (("--horizon", horizon), ("--regularization", regularization)):
            if value is not None and not (value >= 0 and value < float("inf")):
                fail(f"{name}: must be a finite non-negative number, got {value}", 2)
        if horizon is not None and horizon <= 0:
            fail(f"--horizon: must be positive, got {horizon}", 2)
        if proof_budget is not None and proof_budget < 1:
            fail(f"--proof-budget: must be an integer >= 1, got {proof_budget}", 2)
        overrides = {"horizon": horizon, "regularization": regularization}
        if all_:
            if specs:
                fail("--all certifies every shipped formation: give no SPEC with it", 2)
            if horizon is not None or regularization is not None or proof_budget is not None:
                fail("--all uses each spec's own settings: no --horizon/--regularization/"
                     "--proof-budget", 2)
            try:
                code, certs = regenerate_shipped_reports(out, formats, quiet=quiet)
            except KeyboardInterrupt:
                fail("interrupted", 130)
            if json_:
                emit_json(certs)
            else:
                for c in certs:
                    print(f"{c['name']}: {c['verdict'].upper()} — {c['reasons'][0]}")
            raise typer.Exit(code)
        worst, certs = 0, []
        budget: Any = nullcontext()
        if proof_budget is not None:  # imported only then: a cold run forks its writer first
            from bearingcert.proofs.forms import proof_budget as proof_budget_context

            budget = proof_budget_context(proof_budget)
        try:
            with budget:
                for spec in specs or [None]:
                    code, cert = run_certify(spec, out, formats, quiet=quiet,
                                             overrides=overrides)
                    worst = max(worst, code)
                    if cert is not None:
                        certs.append(cert)
                        if not json_:
                            print(f"{cert.name}: {cert.verdict.upper()} — {cert.headline}")
                            for step in cert.next_steps:
                                print(f"  next ({step.kind}): {step.text}")
        except KeyboardInterrupt:
            fail("interrupted", 130)
        if json_:
            if len(specs or [None]) == 1:
                if certs:
                    emit_json(certs[0].to_dict())
            else:
                emit_json([c.to_dict() for c in certs])
        raise typer.Exit(worst)

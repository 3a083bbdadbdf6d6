"""``bearingcert design``: choose a sensing topology (``--edges``) or the leaders
(``--leaders K``) that maximise lambda_min(B_ff)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from bearingcert.cli.common import SPEC_HELP, emit_json, fail, handle_errors

__all__ = ["register", "design_header", "render_leaders"]


def design_header(result, source: str, budget: int, radius: float | None) -> str:
    """The comment written at the top of a designed spec (says NOT UNIQUE when it is).

    Parameters
    ----------
    result : TopologyDesign
        The design.
    source : str
        The spec it started from.
    budget : int
        ``--edges``.
    radius : float or None
        ``--radius``.

    Returns
    -------
    str
    """
    cmd = (f"bearingcert design {source} --edges {budget}"
           f"{'' if radius is None else f' --radius {radius:g}'}")
    text = (f"Designed by `{cmd}`: lambda_min(B_ff) = {result.lambda_min:.6g} "
            f"(SDP bound {result.relaxation_bound:.6g}); {result.kappa_name} = "
            f"{result.kappa:.6g}. Uniqueness (Lemma 1): {result.status} — {result.status_reason}.")
    if result.status == "not unique":
        text = ("NOT UNIQUE: B_ff of this topology is singular, so the leaders and the bearings "
                "do not fix the formation; do not use it as is (give more --edges or a larger "
                "--radius).\n" + text)
    return text


def render_leaders(result, name: str) -> None:
    """Print a :class:`~bearingcert.design.leaders.LeaderSelection` in a few lines.

    Parameters
    ----------
    result : LeaderSelection
        The selection.
    name : str
        The formation's name.
    """
    lower = ("none" if result.lambda_min_lower_bound is None
             else f"{result.lambda_min_lower_bound:.6g}")
    print(f"{name}: {result.k} leaders among {result.sets} candidate sets "
          f"({result.method}{', optimal' if result.optimal else ''})")
    print(f"  spec leaders   {' '.join(map(str, result.baseline_leaders)):<14} lambda_min = "
          f"{result.baseline_lambda_min:.6g}")
    print(f"  chosen leaders {' '.join(map(str, result.leaders)):<14} lambda_min = "
          f"{result.lambda_min:.6g} (proven >= {lower})")
    bounds = ", ".join(f"{k} {v:.6g}" for k, v in result.bounds.items())
    gap = "0 (every set evaluated)" if result.optimal else f"{result.optimality_gap:.6g}"
    print(f"  upper bound for every {result.k}-leader set: {result.upper_bound:.6g} "
          f"({bounds}); gap {gap}")
    print(f"  uniqueness (Lemma 1): {result.status.upper()} — {result.status_reason}")


def register(app: typer.Typer) -> None:
    """Add the design command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    @handle_errors
    def design(
        spec: Annotated[Optional[str], typer.Argument(help=SPEC_HELP)] = None,
        edges: Annotated[Optional[int], typer.Option(
            "--edges", min=1, help="Follower-incident edges to choose (default: as many as the spec has).")] = None,
        radius: Annotated[Optional[float], typer.Option(
            "--radius", min=0.0, help="Sensing range: only pairs closer than this.")] = None,
        out: Annotated[Optional[Path], typer.Option(
            "--out", help="Write the designed spec (YAML) here.")] = None,
        leaders: Annotated[Optional[int], typer.Option(
            "--leaders", help="Choose this many leaders instead (the graph and targets stay): "
            "exact by enumeration when feasible, else greedy with a proven bound.")] = None,
        method: Annotated[str, typer.Option(
            "--method", help="With --leaders: auto, exact or greedy.")] = "auto",
        keep: Annotated[Optional[str], typer.Option(
            "--keep", help="With --leaders: robot ids that must lead, comma-separated.")] = None,
        json_: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Design the sensing graph (SDP relaxation + rounding, repaired when singular),
        or with --leaders K choose the K leaders that maximise lambda_min(B_ff).

        Exit 0 when the designed B_ff is proven nonsingular (unique), 1 when it is
        proven singular (NOT UNIQUE, said loudly; the spec is still written with
        --out, marked so), 3 when neither could be proven; 2 on bad input.
        """
        from bearingcert.model import load_formation

        if leaders is None and (method != "auto" or keep is not None):
            fail("design: --method and --keep apply to --leaders", 2)
        if leaders is not None and (edges is not None or radius is not None or out is not None):
            fail("design: --leaders chooses roles, not edges: --edges, --radius and --out "
                 "apply to the topology design", 2)
        formation = load_formation(spec)
        if leaders is not None:
            from bearingcert.design.leaders import select_leaders

            kept = [] if keep is None else [v.strip() for v in keep.split(",") if v.strip()]
            choice = select_leaders(formation, leaders, method=method, keep=kept)  # type: ignore[arg-type]
            if json_:
                emit_json(choice.to_dict())
            else:
                render_leaders(choice, formation.name)
            if choice.status == "not unique":
                print(f"bearingcert: NOT UNIQUE: even the chosen {leaders} leaders leave B_ff "
                      f"singular (upper bound for every set {choice.upper_bound:.3g}); add edges "
                      "(bearingcert design --edges) or leaders", file=sys.stderr)
            raise typer.Exit(choice.exit_code)
        from bearingcert.design.generators import spec_to_yaml
        from bearingcert.design.topology import design_topology
        from bearingcert.fileio import atomic_write

        nl = formation.n_leaders
        budget = edges or int(sum(1 for u, v in formation.edges if u >= nl or v >= nl))
        result = design_topology(formation, budget, radius=radius)
        singular = result.status == "not unique"
        if out is not None:
            data = result.formation.spec.model_dump(mode="json", exclude_none=True)
            atomic_write(out, spec_to_yaml(data, header=design_header(
                result, formation.source, budget, radius)))
        if json_:
            emit_json(result.to_dict())
        else:
            k = result.kappa_name
            which = "condition (18), moving leaders" if result.moving_leaders else \
                "condition (8), fixed leaders"
            print(f"{formation.name}: {result.candidates} candidate pairs, budget {budget}")
            print(f"  spec graph   m = {result.baseline_m:3d}  lambda_min = "
                  f"{result.baseline_lambda_min:.6g}  {k} = {result.baseline_kappa:.6g}")
            print(f"  designed     m = {result.m:3d}  lambda_min = {result.lambda_min:.6g}  "
                  f"{k} = {result.kappa:.6g}  ({k}: {which})")
            print(f"  SDP relaxation bound (no {budget}-edge choice beats it): "
                  f"{result.relaxation_bound:.6g}")
            print(f"  uniqueness (Lemma 1): {result.status.upper()} — {result.status_reason}")
            print("  edges: " + " ".join(f"{u}-{v}" for u, v in result.edges))
            if out is not None:
                print(f"  wrote {out}" + (" (marked NOT UNIQUE)" if singular else ""))
        if singular:
            print(f"bearingcert: NOT UNIQUE: the designed topology leaves B_ff singular "
                  f"(lambda_min = {result.lambda_min:.3g}): the leaders and the bearings do not "
                  f"fix the formation; give more --edges (now {budget}) or a larger --radius",
                  file=sys.stderr)
        elif result.status != "unique":
            print(f"bearingcert: warning: uniqueness of the design is not proven: "
                  f"{result.status_reason}", file=sys.stderr)
        raise typer.Exit({"unique": 0, "not unique": 1}.get(result.status, 3))

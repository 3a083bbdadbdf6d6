"""``bearingcert design``: choose a sensing topology that maximises lambda_min(B_ff)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from bearingcert.cli.common import SPEC_HELP, emit_json, handle_errors

__all__ = ["register"]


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
        json_: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Design the sensing graph: SDP relaxation + rounding; exit 0 when B_ff is nonsingular."""
        from bearingcert.design.generators import spec_to_yaml
        from bearingcert.design.topology import design_topology
        from bearingcert.fileio import atomic_write
        from bearingcert.spec import load_formation

        formation = load_formation(spec)
        nl = formation.n_leaders
        budget = edges or int(sum(1 for u, v in formation.edges if u >= nl or v >= nl))
        result = design_topology(formation, budget, radius=radius)
        if out is not None:
            data = result.formation.spec.model_dump(mode="json", exclude_none=True)
            header = (f"Designed by `bearingcert design {formation.source} --edges {budget}"
                      f"{'' if radius is None else f' --radius {radius:g}'}`: "
                      f"lambda_min(B_ff) = {result.lambda_min:.6g} "
                      f"(SDP bound {result.relaxation_bound:.6g}).")
            atomic_write(out, spec_to_yaml(data, header=header))
        if json_:
            emit_json(result.to_dict())
        else:
            print(f"{formation.name}: {result.candidates} candidate pairs, budget {budget}")
            print(f"  spec graph   m = {result.baseline_m:3d}  lambda_min = {result.baseline_lambda_min:.6g}"
                  f"  kappa1 = {result.baseline_kappa1:.6g}")
            print(f"  designed     m = {result.m:3d}  lambda_min = {result.lambda_min:.6g}"
                  f"  kappa1 = {result.kappa1:.6g}")
            print(f"  SDP relaxation bound (no {budget}-edge choice beats it): "
                  f"{result.relaxation_bound:.6g}")
            print("  edges: " + " ".join(f"{u}-{v}" for u, v in result.edges))
            if out is not None:
                print(f"  wrote {out}")
        raise typer.Exit(0 if result.lambda_min > 1e-9 else 1)

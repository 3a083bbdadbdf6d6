"""``bearingcert animate``: a GIF (or MP4) of the robots moving with their sensing edges."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from bearingcert.cli.common import SPEC_HELP, fail, handle_errors
from bearingcert.errors import IntegrationError

__all__ = ["register", "ANIMATION_POINTS"]

#: Output points of the run animated (a fine grid, so a fast transient gets frames).
ANIMATION_POINTS = 2001


def register(app: typer.Typer) -> None:
    """Add the ``animate`` command to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    @handle_errors
    def animate(
        spec: Annotated[Optional[str], typer.Argument(help=SPEC_HELP, show_default=False)] = None,
        out: Annotated[Optional[Path], typer.Option(
            "--out", help="The file: .gif (Pillow) or .mp4 (ffmpeg on the PATH, or pip install "
            "'bearingcert[video]'); default <name>.gif in the current directory.")] = None,
        frames: Annotated[int, typer.Option("--frames", min=2, max=2000,
                                            help="At most this many frames (distinct output times).")] = 120,
        fps: Annotated[float, typer.Option("--fps", min=1.0, max=120.0,
                                           help="Frames per second.")] = 15.0,
        horizon: Annotated[Optional[float], typer.Option(
            "--horizon", help="Override the simulation horizon.")] = None,
        law: Annotated[Optional[str], typer.Option(
            "--law", help="Simulate this registered law (default: the spec's).")] = None,
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress lines.")] = False,
    ) -> None:
        """Animate a formation: robots, their sensing edges, the target formation, the time.

        Exit 0 written, 2 bad input, 3 the integration failed (the part before
        the failure is animated).
        """
        from bearingcert.reports.animation import (
            ANIMATION_FORMATS,
            FFMPEG_HINT,
            ffmpeg_path,
            save_animation,
        )
        from bearingcert.reports.animation import animate as make
        from bearingcert.simulation import simulate
        from bearingcert.model import load_formation

        formation = load_formation(spec)
        target = out if out is not None else Path(f"{formation.name}.gif")
        if target.suffix.lower() not in ANIMATION_FORMATS:
            fail(f"--out {target}: write a .gif or an .mp4", 2)
        if target.suffix.lower() == ".mp4" and ffmpeg_path() is None:
            fail(f"--out {target}: MP4 needs ffmpeg, which is not installed: {FFMPEG_HINT}", 2)
        if horizon is not None and not (0 < horizon < float("inf")):
            fail(f"--horizon: must be a positive finite number, got {horizon}", 2)
        overrides = {"points": max(ANIMATION_POINTS, formation.simulation.points)}
        if horizon is not None:
            overrides["horizon"] = horizon
        code = 0
        say = (lambda msg: None) if quiet else (
            lambda msg: print(f"bearingcert: [{formation.name}] {msg}", file=sys.stderr, flush=True))
        say("simulating")
        try:
            traj = simulate(formation, law=law, **overrides)
        except IntegrationError as err:
            if err.partial is None:
                raise
            print(f"bearingcert: warning: the integration stopped at t = {err.time}: "
                  f"{err.reason}; animating the run up to there", file=sys.stderr)
            traj, code = err.partial, 3
        anim = make(traj, frames=frames)
        shown = len(anim.frame_times)
        say(f"drawing {shown} frames" + ("" if shown == frames else
                                         f" (of at most {frames}: distinct output times)"))
        written = save_animation(anim, target, fps=fps)
        print(f"wrote {written}")
        raise typer.Exit(code)

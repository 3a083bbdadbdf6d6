"""Animations of a run: robots moving with their sensing edges and the target formation.

:func:`animate` returns a :class:`matplotlib.animation.FuncAnimation` on a
bare Figure (no pyplot, no backend selected), so in a notebook::

    from IPython.display import HTML
    HTML(bc.animate(traj).to_jshtml())

and :func:`save_animation` writes a GIF through Pillow (a matplotlib
dependency, pip only) or an MP4 through ffmpeg: the one on the PATH, or the
static binary of the ``imageio-ffmpeg`` package (pip only:
``pip install "bearingcert[video]"``), see :func:`ffmpeg_path`.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.figure import Figure

from bearingcert.errors import ArgumentError
from bearingcert.reports import plots
from bearingcert.reports.plots.style import _LEADER, _coords, _equal_space
from bearingcert.types import FloatArray

__all__ = ["animate", "save_animation", "frame_indices", "ffmpeg_path", "ANIMATION_FORMATS",
           "FFMPEG_HINT"]

#: File suffixes :func:`save_animation` writes, and how.
ANIMATION_FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}
#: How to get ffmpeg for MP4 (said when it is missing).
FFMPEG_HINT = ('pip install "bearingcert[video]" (imageio-ffmpeg, a static ffmpeg), or put ffmpeg '
               "on the PATH; or write a .gif")


def ffmpeg_path() -> str | None:
    """The ffmpeg executable MP4 is written with: on the PATH, else imageio-ffmpeg's.

    Returns
    -------
    str or None
        The executable; None when ffmpeg is neither on the PATH nor shipped by
        an installed ``imageio-ffmpeg`` (see :data:`FFMPEG_HINT`).
    """
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:  # the package is there but its binary is not (an unsupported platform)
        return None


def frame_indices(trajectory: Any, frames: int) -> np.ndarray:
    """Output times shown as frames: evenly in a blend of time and motion.

    A fast transient gets frames of its own, so it is not over in one frame;
    the frame's time label says where in the run it is.

    Parameters
    ----------
    trajectory : Trajectory
        The run.
    frames : int
        Number of frames (at most the number of output times).

    Returns
    -------
    ndarray of int

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> t = np.linspace(0, 10, 1001)
    >>> x = np.exp(-20 * t)[:, None, None] * np.ones((1, 2, 2))
    >>> idx = frame_indices(SimpleNamespace(t=t, x=x, error_norm=np.exp(-20 * t)), 50)
    >>> len(idx) <= 50, int(idx[0]), int(idx[-1])
    (True, 0, 1000)
    """
    if frames < 2:
        raise ArgumentError(f"frames: at least 2, got {frames}")
    return plots.plot_index(trajectory, limit=frames)


def _fixed_equal_limits(ax: Any, points: FloatArray, size: tuple[float, float]) -> None:
    """Limits that hold every frame, widened to the Axes' shape so that x and y scale alike."""
    pts = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2 * 1.08, 1e-9)
    w, h = 0.86 * size[0], 0.84 * size[1]
    half = np.maximum(half, np.array([half[1] * w / h, half[0] * h / w]))
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def _trajectory_of(obj: Any) -> Any:
    if hasattr(obj, "verdict") and hasattr(obj, "trajectory"):
        traj = plots.figure_trajectory(obj)
        if traj is None:
            raise ArgumentError("the certificate has no trajectory to animate")
        return traj
    if not hasattr(obj, "x") or not hasattr(obj, "t"):
        raise ArgumentError(f"expected a Trajectory or a Certificate, got {type(obj).__name__}")
    return obj


def animate(trajectory: Any, *, frames: int = 120, interval: float = 60.0, trail: bool = True,
            targets: bool = True, labels: bool | None = None, size: tuple[float, float] = (6.4, 5.2),
            title: str | None = None) -> FuncAnimation:
    """Animate a run: robots with their sensing edges, the target formation dashed, a time label.

    Parameters
    ----------
    trajectory : Trajectory or Certificate
        The run (a certificate's dense trajectory when it has one).
    frames : int
        Number of frames, chosen where the robots move (see :func:`frame_indices`).
    interval : float
        Milliseconds between frames.
    trail : bool
        Draw each robot's path so far.
    targets : bool
        Draw the target formation (moving with the leaders when they move).
    labels : bool, optional
        Write the robots' ids (default: up to
        :data:`~bearingcert.reports.plots.MAX_LABELLED_ROBOTS` robots).
    size : tuple of float
        Figure size in inches.
    title : str, optional
        Title (default: the formation's name).

    Returns
    -------
    matplotlib.animation.FuncAnimation
        With ``anim.frame_times``, the output times shown (distinct, so there may
        be fewer than ``frames``).
        On a bare Figure (``anim._fig``); ``anim.to_jshtml()`` for a notebook,
        :func:`save_animation` for a file.
    """
    traj = _trajectory_of(trajectory)
    x = np.asarray(traj.x, dtype=float)
    tg = np.asarray(traj.targets, dtype=float)
    t = np.asarray(traj.t, dtype=float)
    n, p, nl = traj.n, traj.dimension, traj.n_leaders
    idx = frame_indices(traj, frames)
    edges = np.asarray(traj.edges, dtype=np.int64).reshape(-1, 2)
    shown = plots.plotted_followers(nl, n)
    colours = plots.follower_colours(n - nl)
    ids = tuple(getattr(traj, "ids", ())) or tuple(range(1, n + 1))
    fig = Figure(figsize=size)  # laid out once below: no layout engine at every frame
    if p == 3:
        ax = fig.add_axes((0.02, 0.02, 0.96, 0.88), projection="3d")
        _equal_space(ax, np.concatenate([x.reshape(-1, p), tg.reshape(-1, p)]), p)
    else:
        ax = fig.add_subplot()
        _fixed_equal_limits(ax, np.concatenate([x.reshape(-1, p), tg.reshape(-1, p)]), size)
    from matplotlib.collections import LineCollection

    def segs(pos: FloatArray) -> np.ndarray:
        return np.stack([pos[edges[:, 0]], pos[edges[:, 1]]], axis=1)

    if p == 3:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        target_edges = Line3DCollection(segs(tg[idx[0]]), colors="0.6", linewidths=0.8,
                                        linestyles="--")
        sensing = Line3DCollection(segs(x[idx[0]]), colors="0.35", linewidths=1.0)
        ax.add_collection3d(target_edges)
        ax.add_collection3d(sensing)
    else:
        target_edges = LineCollection(segs(tg[idx[0]]), colors="0.6", linewidths=0.8,
                                      linestyles="--", zorder=1)
        sensing = LineCollection(segs(x[idx[0]]), colors="0.35", linewidths=1.0, zorder=2)
        ax.add_collection(target_edges)
        ax.add_collection(sensing)
    target_edges.set_visible(targets)
    trails = [ax.plot(*_coords(x[:1, k]), color=colours[k - nl] if k >= nl
                      else _LEADER, lw=0.8, alpha=0.7)[0] for k in range(n)] if trail else []
    fol = ax.scatter(*_coords(x[idx[0], shown]), s=30, c=[colours[k - nl] for k in shown],
                     zorder=4)
    lead = ax.scatter(*_coords(x[idx[0], :nl]), s=140, marker="*", color=_LEADER,
                      zorder=5)
    named = labels if labels is not None else n <= plots.MAX_LABELLED_ROBOTS
    span = float(np.nanmax(np.ptp(x.reshape(-1, p), axis=0))) or 1.0
    texts = [ax.text(*(x[idx[0], k] + 0.02 * span), plots.plot_text(ids[k]), fontsize=7)
             for k in range(n)] if named else []
    name = title if title is not None else \
        plots.plot_text(getattr(traj, "formation_name", "") or "formation")
    # the clock is the title's second line: above the data, never over a robot
    enorm = np.asarray(traj.error_norm, dtype=float)

    def clock_text(k: int) -> str:
        return f"{name}\n{plots.time_text(t[k])}   " + plots.plot_math(f"||e|| = {enorm[k]:.3g}")

    clock = ax.set_title(clock_text(int(idx[0])))
    if p != 3:  # the labels inside the figure, computed once for the fixed limits
        fig.tight_layout(pad=0.4)

    def update(j: int) -> list[Any]:
        k = int(idx[j])
        pos = x[k]
        sensing.set_segments(segs(pos))
        if targets:
            target_edges.set_segments(segs(tg[k]))
        if p == 3:
            fol._offsets3d = tuple(pos[shown, d] for d in range(3))
            lead._offsets3d = tuple(pos[:nl, d] for d in range(3))
        else:
            fol.set_offsets(pos[shown])
            lead.set_offsets(pos[:nl])
        for r, line in enumerate(trails):
            path = x[: k + 1, r]
            if p == 3:
                line.set_data_3d(path[:, 0], path[:, 1], path[:, 2])
            else:
                line.set_data(path[:, 0], path[:, 1])
        for r, txt in enumerate(texts):
            if p == 3:
                txt.set_position_3d(pos[r] + 0.02 * span)
            else:
                txt.set_position(pos[r] + 0.02 * span)
        clock.set_text(clock_text(k))
        return [sensing, target_edges, fol, lead, clock, *trails, *texts]

    anim = FuncAnimation(fig, update, frames=len(idx), interval=interval, blit=False,
                         repeat=True)
    anim.frame_times = np.asarray(t)[idx]  # the output times shown (at most ``frames``)
    return anim


def save_animation(anim: FuncAnimation, path: str | os.PathLike[str], *, fps: float = 15.0,
                   dpi: float = 80.0) -> Path:
    """Write an animation: ``.gif`` through Pillow, ``.mp4`` through ffmpeg (:func:`ffmpeg_path`).

    Parameters
    ----------
    anim : matplotlib.animation.FuncAnimation
        From :func:`animate`.
    path : str or path-like
        The file; its suffix chooses the format.
    fps : float
        Frames per second.
    dpi : float
        Resolution.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ArgumentError
        For another suffix, or ``.mp4`` without ffmpeg.
    """
    path = Path(path)
    kind = ANIMATION_FORMATS.get(path.suffix.lower())
    if kind is None:
        raise ArgumentError(f"{path}: write a .gif or an .mp4 (got {path.suffix or 'no suffix'})")
    settings: dict[str, Any] = {}
    if kind == "ffmpeg":
        exe = ffmpeg_path()
        if exe is None:
            raise ArgumentError(f"{path}: MP4 needs ffmpeg, which is not installed: {FFMPEG_HINT}")
        settings["animation.ffmpeg_path"] = exe  # for this file only, the user's rcParams kept
        writer: Any = FFMpegWriter(fps=fps)
    else:
        writer = PillowWriter(fps=fps)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        with matplotlib.rc_context(settings):
            anim.save(str(tmp), writer=writer, dpi=dpi)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


"""Figure layout: a pixel baseline of every report figure kind, and geometric checks of the
defects a reviewer saw (legends over the data or the zoom, a clipped label, a threshold drawn
on a curve, a caption describing what is not drawn).

The geometric checks work in display coordinates after ``fig.canvas.draw()``; the pixel
checks compare a low-resolution PNG against ``tests/baseline/`` with a tolerance (fixed
rcParams, Agg, matplotlib's own DejaVu fonts, no metadata). After an intended change of a
figure, rewrite the baselines with ``BEARINGCERT_UPDATE_BASELINES=1 pytest
tests/test_figure_layout.py`` and look at them before committing.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.testing.compare import compare_images

import bearingcert as bc
from bearingcert.gains.region import admissible_region
from bearingcert.reports.figures import report_figures, standalone
from bearingcert.reports.plots import TIME_LABEL, report_style

BASELINE = Path(__file__).parent / "baseline"
#: RMS difference (grey levels 0-255) tolerated: anti-aliasing and font builds, not a moved legend.
TOLERANCE = 4.0
#: Low resolution keeps the baselines small (a few kB each).
DPI = 40
#: What makes the PNGs reproducible beyond the report style.
_PIXEL_STYLE = {"text.hinting": "none", "savefig.dpi": DPI}
#: The report figures of the square, one per figure kind.
KINDS = ("topology", "gains", "trajectories", "errors", "bearing_errors", "inputs", "distances",
         "comparison")


def _png(fig, path: Path) -> Path:
    FigureCanvasAgg(fig)
    with report_style(_PIXEL_STYLE):
        fig.savefig(path, dpi=DPI, metadata={"Software": None})
    return path


def _against_baseline(fig, name: str, tmp_path: Path) -> dict | None:
    """None when the figure matches its baseline, else compare_images' report."""
    actual = _png(fig, tmp_path / f"{name}.png")
    expected = BASELINE / f"{name}.png"
    if os.environ.get("BEARINGCERT_UPDATE_BASELINES") == "1":
        BASELINE.mkdir(exist_ok=True)
        shutil.copyfile(actual, expected)
    assert expected.is_file(), (f"no baseline {expected.name}: run with "
                                "BEARINGCERT_UPDATE_BASELINES=1 and look at it")
    return compare_images(str(expected), str(actual), tol=TOLERANCE, in_decorator=True)


def _drawn(fig):
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.fixture(scope="module")
def plans(plot_square):
    return {p.key: p for p in report_figures(plot_square)}


@pytest.fixture(scope="module")
def figures(plans):
    return {key: standalone(plan) for key, plan in plans.items()}


# --------------------------------------------------------------------------- pixels


@pytest.mark.parametrize("key", KINDS)
def test_report_figure_matches_its_baseline(figures, key, tmp_path):
    assert _against_baseline(figures[key], f"square-{key}", tmp_path) is None


def test_animation_frame_matches_its_baseline(plot_square, tmp_path):
    anim = bc.animate(plot_square, frames=6, size=(4.0, 3.4))
    anim._func(3)
    anim._draw_was_started = True  # drawn by hand: no "deleted without rendering" warning
    assert _against_baseline(anim._fig, "square-animation", tmp_path) is None


def test_the_tolerance_sees_a_moved_legend(plans, tmp_path):
    """The pixel check can fail: the errors figure with its legend inside the data does."""
    fig = standalone(plans["errors"])
    ax = fig.axes[0]
    ax.get_legend().remove()
    ax.legend(loc="lower left", fontsize=7)
    moved = _png(fig, tmp_path / "moved.png")
    report = compare_images(str(BASELINE / "square-errors.png"), str(moved), tol=TOLERANCE,
                            in_decorator=True)
    assert report is not None and report["rms"] > TOLERANCE


# --------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("key", KINDS)
def test_labels_inside_the_figure_and_time_in_seconds(figures, key):
    fig = figures[key]
    renderer = _drawn(fig)
    box = fig.bbox
    for ax in fig.axes:
        for label in (ax.xaxis.label, ax.yaxis.label, ax.title):
            if label.get_text():
                ext = label.get_window_extent(renderer)
                assert box.x0 - 1 <= ext.x0 and ext.x1 <= box.x1 + 1, (key, label.get_text())
                assert box.y0 - 1 <= ext.y0 and ext.y1 <= box.y1 + 1, (key, label.get_text())
        if key not in ("topology", "trajectories", "gains"):
            assert ax.get_xlabel() == TIME_LABEL, (key, ax.get_xlabel())


def _fast_transient():
    """Two followers whose error falls 10^5-fold in the first 2 % of the horizon."""
    t = np.linspace(0.0, 10.0, 400)
    e = np.stack([np.exp(-200 * t) + 1e-6, 0.5 * np.exp(-150 * t) + 2e-6], axis=1)
    x = np.zeros((t.size, 3, 2))
    x[:, 1:, 0] = e
    return SimpleNamespace(t=t, x=x, errors=np.concatenate([np.zeros((t.size, 1)), e], axis=1),
                           error_norm=np.linalg.norm(e, axis=1), n_leaders=1, n=3,
                           ids=(1, 2, 3))


@pytest.mark.parametrize("legend", ["outside", "best"])
def test_errors_legend_leaves_the_zoom_free(legend):
    ax = bc.plot.errors(_fast_transient(), legend=legend)
    renderer = _drawn(ax.figure)
    (inset,) = ax.child_axes
    legend_box = ax.get_legend().get_window_extent(renderer)
    assert not _overlap(legend_box, inset.get_window_extent(renderer))
    if legend == "outside":
        assert legend_box.x0 >= ax.get_window_extent(renderer).x1


def _path_points(ax) -> np.ndarray:
    pts = [ln.get_transform().transform(ln.get_xydata()) for ln in ax.get_lines()
           if len(ln.get_xdata()) > 1]
    return np.concatenate(pts)


@pytest.mark.parametrize("case", ["api", "report"])
def test_trajectories_legend_covers_no_path(plot_unproven, figures, case):
    if case == "api":
        ax = bc.plot.trajectories(plot_unproven)
        fig = ax.figure
    else:
        fig = figures["trajectories"]
        ax = fig.axes[0]
    renderer = _drawn(fig)
    box = ax.get_legend().get_window_extent(renderer)
    pts = _path_points(ax)
    inside = ((pts[:, 0] > box.x0) & (pts[:, 0] < box.x1) & (pts[:, 1] > box.y0)
              & (pts[:, 1] < box.y1))
    assert pts.shape[0] > 20 and not inside.any()


def test_animation_keeps_its_labels_and_clock_off_the_robots(plot_unproven):
    anim = bc.animate(plot_unproven, frames=8)
    anim._draw_was_started = True  # drawn by hand below
    fig, ax = anim._fig, anim._fig.axes[0]
    for frame in (0, 4, 7):
        anim._func(frame)
        renderer = _drawn(fig)
        for label in (ax.yaxis.label, ax.xaxis.label, ax.title):
            ext = label.get_window_extent(renderer)
            assert fig.bbox.x0 <= ext.x0 and ext.x1 <= fig.bbox.x1, label.get_text()
            assert fig.bbox.y0 <= ext.y0 and ext.y1 <= fig.bbox.y1, label.get_text()
        # the clock is the title: wholly above the data
        assert ax.title.get_window_extent(renderer).y0 >= ax.get_window_extent(renderer).y1
        assert "$t$ = " in ax.get_title() and " s " in ax.get_title()


def test_distances_threshold_is_told_apart_from_the_curves(plot_square, figures):
    """The square's sigma = 1 (posterior: the smallest edge length) lies on the curves."""
    ax = figures["distances"].axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    (sigma_label,) = [k for k in lines if k.startswith(r"$\sigma$ = ")]
    sigma, curves = lines[sigma_label], [lines["min over all pairs"],
                                         lines["min over sensing edges"]]
    assert "on the edge curve" in sigma_label
    for curve in curves:
        assert sigma.get_zorder() < curve.get_zorder()
        assert sigma.get_color() != curve.get_color()
        assert sigma.get_linewidth() > 1.5 * curve.get_linewidth()
    assert lines["min over sensing edges"].get_linestyle() != lines["min over all pairs"] \
        .get_linestyle()
    renderer = _drawn(figures["distances"])
    (note,) = [t for t in ax.texts if t.get_text().startswith(r"$\sigma$")]
    assert not _overlap(note.get_window_extent(renderer),
                        ax.get_legend().get_window_extent(renderer))


def _legend_texts(ax) -> list[str]:
    return [t.get_text().replace("\n", " ") for t in ax.get_legend().get_texts()]


def test_gains_names_the_spec_limits_and_the_ball_floor(plot_square):
    """A floor a >= 3.19 inside the spec's a in [1, 50] is a line of its own, not 'limits'."""
    rep = plot_square.gains
    region = admissible_region(rep.region.kappa, rep.region.margin, (1.0, 50.0), (0.5, 4.0),
                               a_floor=3.19)
    assert region.a_limits == (3.19, 50.0) and region.gain_limits == ((1.0, 50.0), (0.5, 4.0))
    ax = bc.plot.gains(dataclasses.replace(rep, region=region))
    texts = _legend_texts(ax)
    assert r"gain limits (spec): $a \in [1, 50]$, $b \in [0.5, 4]$" in texts
    assert any("floor" in t and "3.19" in t for t in texts)
    assert not any("limits" in t and "3.19" in t for t in texts)
    floor = [ln for ln in ax.get_lines() if "floor" in ln.get_label()]
    assert np.allclose(floor[0].get_xdata(), 3.19)


def test_gains_caption_says_what_is_drawn(plot_square, plot_unproven, plans):
    caption = plans["gains"].caption
    assert "Shaded" in caption and "star the recommended" in caption
    (empty,) = [p for p in report_figures(plot_unproven) if p.key == "gains"]
    assert plot_unproven.gains.region.empty
    assert "No region is shaded" in empty.caption
    assert "star the recommended" not in empty.caption and "Shaded:" not in empty.caption
    ax = bc.plot.gains(plot_unproven)  # and indeed: no shading, no star
    assert not ax.collections and not any(ln.get_marker() == "*" for ln in ax.get_lines())

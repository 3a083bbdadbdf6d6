"""The plotting API (bearingcert.plot), the animation, the notebook views and the exports."""

from __future__ import annotations

import os
import subprocess
import sys
from html.parser import HTMLParser

import numpy as np
import pytest
from conftest import make_spec
from matplotlib.figure import Figure

import bearingcert as bc
from bearingcert.certificate import certify
from bearingcert.errors import ArgumentError
from bearingcert.model import formation_from_dict, load_formation

#: Largest length of a one-line ``__repr__``.
MAX_REPR = 500


@pytest.fixture(scope="module")
def cert(plot_square):
    """The square: certified, so its bound is proven (conftest's, shared by the figure tests)."""
    return plot_square


@pytest.fixture(scope="module")
def unproven(plot_unproven):
    """paper-case1 over a short horizon: no invariant ball covers its start."""
    return plot_unproven


@pytest.fixture(scope="module")
def cert3d():
    return certify(load_formation("bipyramid-3d"), horizon=2)


def _labels(ax) -> list[str]:
    legend = ax.get_legend()
    # a legend outside the data wraps its entries: read them as one line each
    return [t.get_text().replace("\n", " ") for t in legend.get_texts()] if legend else []


# --------------------------------------------------------------------------- the API


@pytest.mark.parametrize("name", ["trajectories", "errors", "bearing_errors", "inputs",
                                  "distances", "scale", "comparison"])
def test_public_function_returns_axes_on_a_bare_figure(cert, name):
    ax = getattr(bc.plot, name)(cert)
    assert type(ax.figure) is Figure  # no pyplot in this process: a bare Figure
    assert ax.get_title()
    # the same call on a given Axes draws there and returns it
    fig = Figure()
    mine = fig.add_subplot()
    assert getattr(bc.plot, name)(cert, ax=mine) is mine


def test_topology_and_gains(cert):
    ax = bc.plot.topology(cert.formation)
    assert "Sensing graph" in ax.get_title()
    ax = bc.plot.gains(cert)
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    legend = ax.get_legend()
    assert legend.get_bbox_to_anchor().x0 > ax.get_window_extent().x1 - 1  # outside the data
    assert any("spec gains" in t for t in _labels(ax))


def test_errors_proven_bound_and_ball(cert):
    ax = bc.plot.errors(cert)
    labels = " ".join(_labels(ax))
    assert "proven bound" in labels and "NOT guaranteed (the proof" not in labels
    assert "certified ball" in labels
    assert ax.get_yscale() == "log"


def test_errors_unproven_bound_says_so(unproven):
    assert not unproven.proof.holds
    ax = bc.plot.errors(unproven)
    labels = " ".join(_labels(ax))
    assert "proven bound" not in labels
    # the paper-style radius is conditional: drawn only with "NOT guaranteed"
    radius = [t for t in _labels(ax) if "paper-style" in t]
    assert radius and all("NOT guaranteed" in t for t in radius)


def test_errors_given_bound_defaults_to_not_guaranteed(cert):
    traj = cert.trajectory
    ax = bc.plot.errors(traj, bound=2 * np.asarray(traj.error_norm))
    assert any("NOT guaranteed" in t for t in _labels(ax))
    ax = bc.plot.errors(traj, bound=2 * np.asarray(traj.error_norm), proven=True)
    assert any("proven bound" in t for t in _labels(ax))


def test_trajectories_equal_scaling_3d_and_leaders(cert3d):
    ax = bc.plot.trajectories(cert3d)
    assert ax.name == "3d"
    spans = [np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    assert np.allclose(spans, spans[0])
    with pytest.raises(ArgumentError, match="3-D"):
        bc.plot.trajectories(cert3d, ax=Figure().add_subplot())


def test_trajectories_2d_equal_aspect_and_dashed_targets(cert):
    ax = bc.plot.trajectories(cert)
    assert ax.get_aspect() == 1.0
    dashed = [c for c in ax.collections if c.get_linestyle() and c.get_linestyle()[0][1]]
    assert dashed  # the target formation, dashed
    labels = " ".join(_labels(ax))
    assert "leader" in labels and "target formation" in labels


def test_dense_output_draws_the_transient(cert3d):
    """bipyramid-3d converges in about 0.2 s of 2 s: the figure run has points there."""
    runs = cert3d.figure_runs
    assert runs.dense.t.size > cert3d.trajectory.t.size
    idx = bc.reports.plots.plot_index(runs.dense)
    assert (runs.dense.t[idx] < 0.2).sum() >= 20
    ax = bc.plot.errors(cert3d)
    assert ax.child_axes  # the zoom on the fast transient


def test_inputs_u_max_line_and_stats(cert):
    traj = cert.trajectory
    ax = bc.plot.inputs(traj, u_max=5.0)
    assert r"$u_{\max}$ = 5" in _labels(ax)  # mathtext: u_max renders as u with max below
    st = bc.plot.input_stats(traj)
    u = np.asarray(traj.control)[:, traj.n_leaders:]
    assert st["peak"] == pytest.approx(u.max())
    assert st["peak_robot"] in cert.formation.follower_ids
    assert 0 < st["rms"] <= st["peak"]


def test_min_pair_distance_over_all_pairs(cert):
    traj = cert.trajectory
    x = np.asarray(traj.x)
    brute = np.array([min(np.linalg.norm(x[k, i] - x[k, j]) for i in range(traj.n)
                          for j in range(i + 1, traj.n)) for k in range(x.shape[0])])
    np.testing.assert_allclose(bc.plot.min_pair_distance(traj), brute, rtol=1e-12)
    ax = bc.plot.distances(cert)
    labels = " ".join(_labels(ax))
    assert "all pairs" in labels and "sensing edges" in labels and "collision" in labels


def test_comparison_needs_a_second_run(cert):
    ax = bc.plot.comparison(cert)
    assert any("plain" in t for t in _labels(ax))
    with pytest.raises(ArgumentError, match="plain"):
        bc.plot.comparison(cert.trajectory)


def test_api_leaves_pyplot_and_rcparams_alone():
    code = ("import sys, matplotlib; before = dict(matplotlib.rcParams)\n"
            "import bearingcert as bc\n"
            "traj = bc.simulate(bc.load_formation('square'), horizon=1, points=21)\n"
            "for f in (bc.plot.trajectories, bc.plot.errors, bc.plot.inputs): f(traj)\n"
            "after = dict(matplotlib.rcParams)\n"
            "print('matplotlib.pyplot' in sys.modules, sorted(k for k in before "
            "if before[k] != after[k]))")
    env = {**os.environ, "MPLBACKEND": "agg"}  # reading rcParams must not resolve a backend
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True, env=env).stdout.strip()
    assert out == "False []"


def test_api_uses_pyplot_when_the_session_has_it():
    code = ("import matplotlib; matplotlib.use('agg'); import matplotlib.pyplot as plt\n"
            "import bearingcert as bc\n"
            "traj = bc.simulate(bc.load_formation('square'), horizon=1, points=21)\n"
            "ax = bc.plot.errors(traj); print(plt.gcf() is ax.figure)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True).stdout.strip()
    assert out == "True"


# --------------------------------------------------------------------------- the Pareto front


@pytest.fixture(scope="module")
def pareto_moving():
    """The square with slowly moving leaders: a Pareto front of rate against bound radius."""
    from bearingcert.gains import analyze_gains

    spec = make_spec(leaders={"velocity": ["0.01", "0"]})
    return spec, analyze_gains(formation_from_dict(spec), objective="pareto")


def _line(ax, gid):
    lines = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(lines) == 1
    return np.asarray(lines[0].get_xdata(), float), np.asarray(lines[0].get_ydata(), float)


def test_pareto_plot_draws_the_designed_front(pareto_moving):
    _, report = pareto_moving
    front = report.recommended.pareto
    assert report.moving_leaders and len(front) >= 5
    ax = bc.plot.pareto(report)
    x, y = _line(ax, "pareto-front")
    np.testing.assert_array_equal(x, [p["bound_radius"] for p in front])
    np.testing.assert_array_equal(y, [p["rate"] for p in front])
    assert ax.get_xlabel() == "ultimate-bound radius" and ax.get_ylabel() == "decay rate"
    # the legend outside the data: to the right of the Axes
    ax.figure.draw_without_rendering()
    assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    # the (a, b) plane draws the same sweep, at its gains
    plane = bc.plot.gains(report)
    lines = [ln for ln in plane.get_lines() if str(ln.get_label()).startswith("Pareto front")]
    assert len(lines) == 1
    line = lines[0]
    np.testing.assert_array_equal(line.get_xdata(), [p["a"] for p in front])
    np.testing.assert_array_equal(line.get_ydata(), [p["b"] for p in front])


def test_pareto_plot_fixed_leaders_and_no_front(unproven):
    from bearingcert.gains import analyze_gains

    report = analyze_gains(formation_from_dict(make_spec()), objective="pareto")
    assert not report.moving_leaders
    x, y = _line(bc.plot.pareto(report), "pareto-front")  # no bound: rate against b
    np.testing.assert_array_equal(x, [p["b"] for p in report.recommended.pareto])
    np.testing.assert_array_equal(y, [p["rate"] for p in report.recommended.pareto])
    with pytest.raises(ArgumentError, match="no Pareto front"):
        bc.plot.pareto(analyze_gains(formation_from_dict(make_spec()), objective="max-rate"))
    with pytest.raises(ArgumentError, match="region empty"):
        bc.plot.pareto(unproven)  # paper-case1: the admissible region is empty


def test_gains_cli_plot(pareto_moving, tmp_path):
    import yaml
    from typer.testing import CliRunner

    from bearingcert.cli.app import app

    spec, _ = pareto_moving
    path = tmp_path / "moving.yaml"
    path.write_text(yaml.safe_dump(spec))
    for name in ("front.svg", "front.pdf", "front.png"):
        out = tmp_path / name
        res = CliRunner().invoke(app, ["gains", str(path), "--objective", "pareto",
                                       "--plot", str(out)])
        assert res.exit_code == 0, res.output
        assert out.stat().st_size > 1000
    svg = (tmp_path / "front.svg").read_text()
    assert "Gains: the Pareto front" in svg and "Gains: the (a, b) plane" in svg
    res = CliRunner().invoke(app, ["gains", str(path), "--plot", str(tmp_path / "plane.svg")])
    assert res.exit_code == 0, res.output
    assert "Pareto front" not in (tmp_path / "plane.svg").read_text()  # max-rate: no front
    res = CliRunner().invoke(app, ["gains", str(path), "--plot", str(tmp_path / "x.txt")])
    assert res.exit_code == 2 and "--plot" in res.stderr and not (tmp_path / "x.txt").exists()


# --------------------------------------------------------------------------- animation


def test_animate_writes_a_gif_with_frames(cert, tmp_path):
    from PIL import Image

    anim = bc.animate(cert, frames=12)
    path = bc.plot.save_animation(anim, tmp_path / "square.gif", fps=10)
    with Image.open(path) as im:
        assert im.n_frames > 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["square.gif"]  # no temporary left


def test_animate_frame_times_are_the_frames_written(cert, tmp_path):
    """More frames asked than distinct output times: the animation says how many it shows
    (anim.frame_times), and that is what the file holds (the CLI reports the same count)."""
    from PIL import Image

    from bearingcert.model import load_formation

    traj = bc.simulate(load_formation("square"), horizon=1.0, points=9)
    anim = bc.animate(traj, frames=50)
    shown = len(anim.frame_times)
    assert 2 <= shown <= 9 and np.all(np.diff(anim.frame_times) > 0)
    path = bc.plot.save_animation(anim, tmp_path / "many.gif", fps=30)
    with Image.open(path) as im:
        assert im.n_frames == shown


def test_animate_writes_an_mp4_with_frames(cert, tmp_path):
    import matplotlib

    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")  # in the [test] and [video] extras
    before = matplotlib.rcParams["animation.ffmpeg_path"]
    anim = bc.animate(cert, frames=5)
    path = bc.plot.save_animation(anim, tmp_path / "square.mp4", fps=5, dpi=40)
    data = path.read_bytes()
    assert data[4:8] == b"ftyp"  # an ISO-BMFF (MP4) file: its first box is 'ftyp'
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == 5 and secs == pytest.approx(1.0, abs=0.25)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["square.mp4"]  # no temporary left
    assert matplotlib.rcParams["animation.ffmpeg_path"] == before  # set for that file only


def _hide_ffmpeg(monkeypatch):
    """No ffmpeg on the PATH and no imageio-ffmpeg package."""
    import shutil

    real_which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda cmd, *a, **k: None if cmd == "ffmpeg"
                        else real_which(cmd, *a, **k))
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import raises ImportError


def test_mp4_without_ffmpeg_says_how_to_get_it(cert, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from bearingcert.cli.app import app
    from bearingcert.reports.animation import ffmpeg_path

    with monkeypatch.context() as m:
        m.setattr("shutil.which", lambda cmd, *a, **k: "/opt/bin/ffmpeg" if cmd == "ffmpeg"
                  else None)
        assert ffmpeg_path() == "/opt/bin/ffmpeg"  # the PATH's ffmpeg first
    _hide_ffmpeg(monkeypatch)
    assert ffmpeg_path() is None
    anim = bc.animate(cert, frames=3)
    with pytest.raises(ArgumentError, match=r"bearingcert\[video\]"):
        bc.plot.save_animation(anim, tmp_path / "x.mp4")
    anim.to_jshtml()  # rendered: no "deleted without rendering" warning
    res = CliRunner().invoke(app, ["animate", "square", "--out", str(tmp_path / "x.mp4"), "-q"])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "ffmpeg" in lines[0] and 'pip install "bearingcert[video]"' in lines[0]
    assert not any(tmp_path.iterdir())


def test_animate_to_jshtml_and_3d(cert3d):
    from matplotlib.animation import FuncAnimation

    anim = bc.animate(cert3d.trajectory, frames=4)
    assert isinstance(anim, FuncAnimation)
    html = anim.to_jshtml()
    assert "<img" in html and html.count("data:image/png;base64") >= 2


def test_animate_errors(cert, tmp_path):
    anim = bc.animate(cert, frames=3)
    with pytest.raises(ArgumentError, match="gif"):
        bc.plot.save_animation(anim, tmp_path / "x.avi")
    anim.to_jshtml()  # rendered: no "deleted without rendering" warning
    with pytest.raises(ArgumentError, match="frames"):
        bc.animate(cert, frames=1)


def test_animate_cli(tmp_path):
    from PIL import Image
    from typer.testing import CliRunner

    from bearingcert.cli.app import app

    out = tmp_path / "sq.gif"
    res = CliRunner().invoke(app, ["animate", "square", "--out", str(out), "--frames", "8",
                                   "--horizon", "2", "-q"])
    assert res.exit_code == 0, res.output
    with Image.open(out) as im:
        assert im.n_frames > 1
    res = CliRunner().invoke(app, ["animate", "square", "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "gif" in res.stderr


# --------------------------------------------------------------------------- notebook views


class _Balanced(HTMLParser):
    VOID = {"br", "img", "meta", "hr", "input", "link"}

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.seen = 0

    def handle_starttag(self, tag, attrs):
        self.seen += 1
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes {self.stack[-1:]}"
        self.stack.pop()


def _views(cert):
    return [cert.formation, cert.rigidity, cert.gains, cert.trajectory, cert]


def test_reprs_are_one_short_line(cert, unproven):
    grid = load_formation("grid-1000")
    for obj in [*_views(cert), *_views(unproven), grid]:
        text = repr(obj)
        assert len(text) < MAX_REPR and "\n" not in text, (type(obj).__name__, len(text))
        assert text.startswith(type(obj).__name__ + "(")


def test_repr_html_parses(cert, unproven):
    for obj in [*_views(cert), *_views(unproven)]:
        page = obj._repr_html_()
        parser = _Balanced()
        parser.feed(page)
        parser.close()
        assert parser.seen > 3 and not parser.stack, type(obj).__name__
    page = cert._repr_html_()
    assert "CERTIFIED" in page and "lambda_min" in page and "checks" in page


def test_repr_html_escapes_spec_text():
    data = make_spec(name="<script>x</script>", simulation={"horizon": 1})
    c = certify(formation_from_dict(data))
    for obj in _views(c):
        assert "<script>" not in obj._repr_html_()


# --------------------------------------------------------------------------- exports


def test_to_csv_round_trips(cert, tmp_path):
    traj = cert.trajectory
    path = traj.to_csv(tmp_path / "run.csv")
    back = type(traj).read_csv(path)
    for name in ("t", "x", "errors", "control", "error_norm"):
        assert np.array_equal(back[name], np.asarray(getattr(traj, name), dtype=float)), name
    assert back["ids"] == tuple(str(i) for i in traj.ids)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "x1_1", "x2_1"] and header[-1] == "error_norm"
    # any CSV reader gets the same numbers
    loaded = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.array_equal(loaded[:, 0], traj.t)


def test_read_csv_refuses_other_files(tmp_path):
    from bearingcert.errors import SpecFileError
    from bearingcert.simulation.trajectory import Trajectory

    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(SpecFileError, match="not a bearingcert trajectory"):
        Trajectory.read_csv(bad)


def test_to_latex_table(cert):
    tex = cert.to_latex()
    assert tex.startswith("\\begin{table}") and tex.rstrip().endswith("\\end{table}")
    for needle in (r"$\lambda_{\min}(B_{ff})$ &", r"$\kappa_1$ (8)", r"$\|e(0)\|$, geometric",
                   "certified", "invariant ball", f"{cert.rigidity.lambda_min:.4g}",
                   "paper-style radii", r"rate $\beta$"):
        assert needle in tex, needle
    # every row's mathematics is closed: an even number of unescaped $ per line
    import re

    assert all(len(re.findall(r"(?<!\\)\$", line)) % 2 == 0 for line in tex.splitlines())
    assert "lambda_min" not in tex and "kappa1" not in tex  # no plain spelling left
    assert tex.count("\\\\") >= 8  # one row per quantity


def test_lazy_exports():
    assert bc.plot.errors is bc.reports.plots.errors
    assert callable(bc.animate) and "plot" in dir(bc) and "animate" in dir(bc)

"""The reports: HTML structure and figures, PDF pages and text, determinism, escaping,
atomic writing, the figure files, the index, the CLI, and the shipped reports being current."""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest
import yaml
from conftest import make_spec

from bearingcert.certificate import certify
from bearingcert.fileio import atomic_write
from bearingcert.reports import read_manifest, render_html, render_pdf, write_report
from bearingcert.reports import writer as reports_mod
from bearingcert.model import formation_from_dict, load_formation, shipped_formations

REPO = Path(__file__).resolve().parents[1]
SECTIONS = ["verdict", "spec", "rigidity", "proof", "gains", "trajectories", "errors",
            "bearing-errors", "inputs", "assumptions", "comparison", "integrator", "methods",
            "reproducibility"]
FIGURES = ["topology", "gains", "trajectories", "errors", "bearing_errors", "inputs", "distances",
           "comparison"]
#: Every PDF page holds at least this much text (a figure and its caption, or a table, does).
MIN_PAGE_TEXT = 300


class _Collector(HTMLParser):
    """Records the tags of a document: section ids, figures with inline SVG, forbidden tags."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: list[str] = []
        self.figures: list[str] = []
        self.svg_in_figure: list[str] = []
        self.tags: list[str] = []
        self.attrs: list[tuple[str, str | None]] = []
        self._figure: str | None = None
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.attrs.extend(attrs)
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a.get("id"))
        if tag == "figure":
            self._figure = a.get("id", "").removeprefix("figure-")
            self.figures.append(self._figure)
        if tag == "svg" and self._figure is not None:
            self.svg_in_figure.append(self._figure)

    def handle_endtag(self, tag):
        if tag == "figure":
            self._figure = None

    def handle_data(self, data):
        self.text.append(data)


def _parse(html: str) -> _Collector:
    p = _Collector()
    p.feed(html)
    p.close()
    return p


@pytest.fixture(scope="module")
def cert():
    return certify(formation_from_dict(make_spec(gains={"a": 20, "b": 2})))


@pytest.fixture(scope="module")
def written(cert, tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    return write_report(cert, out)


def test_write_report_files(written, cert):
    assert {k: p.name for k, p in written.items()} == {
        "html": "report.html", "pdf": "report.pdf", "json": "certificate.json"}
    assert {p.parent.name for p in written.values()} == {"square-diagonals"}
    data = json.loads(written["json"].read_text())
    assert data["verdict"] == "certified" == cert.verdict
    assert data["spec"]["sha256"] == cert.formation.sha256
    assert "timings" not in data and "wall_time_s" not in data["simulation"]["stats"]
    assert data["comparison"]["law"] == "plain"  # the overlay run, for the figures only
    # no temporary files left behind; every figure as a separate SVG and PDF
    folder = written["json"].parent
    assert sorted(p.name for p in folder.iterdir()) == [
        "certificate.json", "figures", "report.html", "report.pdf", "versions.json"]
    assert sorted(p.name for p in (folder / "figures").iterdir()) == sorted(
        f"{key}.{ext}" for key in FIGURES for ext in ("pdf", "svg"))
    for key in FIGURES:
        assert (folder / "figures" / f"{key}.svg").read_text().startswith("<?xml")
        assert (folder / "figures" / f"{key}.pdf").read_bytes().startswith(b"%PDF")


def test_html_sections_and_figures(written, cert):
    html = written["html"].read_text(encoding="utf-8")
    doc = _parse(html)
    assert doc.sections == SECTIONS
    assert doc.figures == FIGURES
    assert doc.svg_in_figure == FIGURES  # every figure is an inline SVG
    text = " ".join(doc.text)
    assert "CERTIFIED" in text and cert.headline in text
    assert f"{cert.gains.kappa1:.4g}" in text
    assert cert.formation.sha256 in text
    # self-contained: no scripts, no external resources
    assert "script" not in doc.tags and "link" not in doc.tags and "img" not in doc.tags
    links = [v for k, v in doc.attrs if k in ("src", "href") and v and not v.startswith("#")]
    assert sorted(set(links)) == sorted(f"figures/{key}.{ext}" for key in FIGURES
                                        for ext in ("pdf", "svg"))  # only the figure files
    assert "@import" not in html and not re.search(r"url\((?!#)", html)  # only in-page refs


def test_pdf_pages_and_text(written, cert):
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(str(written["pdf"]))
    pages = [page.extract_text() for page in reader.pages]
    text = "\n".join(pages)
    assert "CERTIFIED" in pages[0]
    for title in ("Verdict", "What was certified", "Uniqueness and topology", "The proof",
                  "Gains", "Methods and tolerances", "Reproducibility"):
        assert title in text
    # no page that holds only a heading and a caption; every page numbered
    for k, page in enumerate(pages, start=1):
        assert len(page) >= MIN_PAGE_TEXT, f"page {k} holds only {len(page)} characters"
        assert f"page {k} of {len(pages)}" in page
    # the checks as a real table: a header row, then one row per check with its status
    assert re.search(r"check\s+role\s+status\s+finding\s+method", pages[0])
    for check in cert.checks[:3]:
        assert check.status in text
    assert cert.formation.sha256 in text.replace("\n", "")
    assert "/CreationDate" not in (reader.metadata or {})
    assert reader.metadata["/Subject"] == "verdict: certified"


def test_figure_pdf_files_hold_their_figure_only(written, cert):
    """Each figures/<key>.pdf is its figure's box of the report page, drawn by the same calls:
    one page of the figure's size, its title and tick labels, none of the page's other text."""
    from bearingcert.reports.figures import FIGURE_WIDTH, report_figures

    pypdf = pytest.importorskip("pypdf")
    report = _squash(" ".join(p.extract_text() for p in pypdf.PdfReader(str(written["pdf"])).pages))
    folder = written["pdf"].parent / "figures"
    for plan in report_figures(cert):
        reader = pypdf.PdfReader(str(folder / f"{plan.key}.pdf"))
        assert len(reader.pages) == 1, plan.key
        box = reader.pages[0].mediabox
        assert (float(box.width), float(box.height)) == pytest.approx(
            (72 * FIGURE_WIDTH, 72 * plan.height)), plan.key
        text = reader.pages[0].extract_text()
        assert _squash(plan.title) in _squash(text), plan.key
        lines = [_squash(ln) for ln in text.splitlines() if ln.strip()]
        assert len(lines) > 5 and all(ln in report for ln in lines), plan.key  # the page's marks
        assert "Figure" not in text and "page " not in text, plan.key  # no caption, no footer
        assert reader.metadata["/Title"] == f"{cert.name}: {plan.title}"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks on Linux only")
def test_write_report_parallel_same_files(written, cert, tmp_path, monkeypatch):
    """The HTML rendered in a forked child gives the same files; a failed child's HTML is
    written by the parent."""
    par = write_report(cert, tmp_path / "par", parallel=True)
    assert list(par) == ["html", "pdf", "json"]
    assert _read_reports(par["json"].parent) == _read_reports(written["json"].parent)
    parent = os.getpid()
    real = reports_mod.render_html

    def fails_in_child(*args, **kwargs):
        if os.getpid() != parent:
            raise RuntimeError("child failure")
        return real(*args, **kwargs)

    monkeypatch.setattr(reports_mod, "render_html", fails_in_child)
    again = write_report(cert, tmp_path / "again", parallel=True)
    assert _read_reports(again["json"].parent) == _read_reports(written["json"].parent)


def test_write_report_parallel_hung_child(written, cert, tmp_path, monkeypatch):
    """A forked HTML writer that never finishes is killed after the wait limit and the
    parent writes the same HTML itself: the command cannot hang on its child."""
    import time

    parent = os.getpid()
    real = reports_mod.render_html

    def hangs_in_child(*args, **kwargs):
        if os.getpid() != parent:
            time.sleep(3600)
        return real(*args, **kwargs)

    monkeypatch.setattr(reports_mod, "render_html", hangs_in_child)
    import bearingcert.processes as processes

    monkeypatch.setattr(processes, "FORK_WAIT_S", 1.0)
    start = time.monotonic()
    hung = write_report(cert, tmp_path / "hung", parallel=True)
    assert time.monotonic() - start < 30
    assert _read_reports(hung["json"].parent) == _read_reports(written["json"].parent)


def test_early_writer_writes_the_same_files(written, cert, tmp_path):
    """The CLI's early writer (a child that imports the report stack while the parent
    certifies, then writes what it is sent) gives the same files; with nothing sent it
    writes nothing; a file where the reports directory should be is the same OSError."""
    from bearingcert.reports.early import EarlyReportWriter as _EarlyWriter
    from bearingcert.reports.writer import FORMATS

    early = _EarlyWriter.start(tmp_path / "early", FORMATS)
    got = early.finish(cert)
    assert {k: p.name for k, p in got.items()} == {k: p.name for k, p in written.items()}
    assert _read_reports(got["json"].parent) == _read_reports(written["json"].parent)
    assert _EarlyWriter.start(tmp_path / "none", FORMATS).finish(None) is None
    assert not (tmp_path / "none").exists()
    blocked = tmp_path / "blocked"
    blocked.write_text("a file, not a directory")
    with pytest.raises(OSError):
        _EarlyWriter.start(blocked, FORMATS).finish(cert)


def test_early_writer_killed_child_is_redone_by_the_parent(written, cert, tmp_path,
                                                            monkeypatch):
    """A writer child that dies mid-run (here: killed before it writes) yields None, and
    run_certify's parent then writes the same files itself."""
    import bearingcert.reports as reports_pkg
    from bearingcert.reports.early import EarlyReportWriter as _EarlyWriter
    from bearingcert.reports.writer import FORMATS

    parent = os.getpid()
    real = reports_pkg.write_report

    def dies_in_child(*args, **kwargs):
        if os.getpid() != parent:
            os._exit(9)
        return real(*args, **kwargs)

    monkeypatch.setattr(reports_pkg, "write_report", dies_in_child)
    early = _EarlyWriter.start(tmp_path / "killed", FORMATS)
    assert early.finish(cert) is None
    assert not (tmp_path / "killed").exists()  # nothing half-written


def test_pdf_source_date_epoch(cert, monkeypatch):
    pypdf = pytest.importorskip("pypdf")
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "946684800")  # 2000-01-01T00:00:00Z
    reader = pypdf.PdfReader(io.BytesIO(render_pdf(cert)))
    assert reader.metadata["/CreationDate"].startswith("D:20000101000000")
    html = render_html(cert)
    assert "2000-01-01 00:00:00 UTC" in html


def test_reports_deterministic(tmp_path):
    """Two separate runs of the command give byte-identical JSON, HTML and PDF."""
    spec = tmp_path / "square.yaml"
    spec.write_text(yaml.safe_dump(make_spec(gains={"a": 20, "b": 2}, simulation={"horizon": 3})))
    env = {k: v for k, v in os.environ.items() if k != "SOURCE_DATE_EPOCH"}
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        proc = subprocess.run([sys.executable, "-m", "bearingcert", "certify", str(spec), "--out",
                               str(out), "--quiet"], capture_output=True, text=True, env=env,
                              cwd=tmp_path, timeout=300)
        assert proc.returncode == 0, proc.stderr
        outs.append(out / "square-diagonals")
    for name in ("certificate.json", "report.html", "report.pdf",
                 *(f"figures/{key}.{ext}" for key in FIGURES for ext in ("svg", "pdf"))):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name


def test_hostile_names_are_escaped(tmp_path):
    hostile = "<script>alert(1)</script>"
    data = make_spec(name=hostile, description='"><img src=x onerror=alert(2)>',
                     simulation={"horizon": 2})
    data["robots"][2]["id"] = "<b>x</b>"
    data["edges"] = [[e if e != 3 else "<b>x</b>" for e in edge] for edge in data["edges"]]
    c = certify(formation_from_dict(data))
    files = write_report(c, tmp_path, ("html", "json"))
    assert files["html"].parent.name == "script-alert-1-script"
    html = files["html"].read_text(encoding="utf-8")
    doc = _parse(html)
    assert "script" not in doc.tags and "img" not in doc.tags and "b" not in doc.tags
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert hostile in " ".join(doc.text)  # shown to the reader as text
    assert json.loads(files["json"].read_text())["name"] == hostile


def test_atomic_write_failure_leaves_no_file(tmp_path, monkeypatch):
    target = tmp_path / "report.html"
    target.write_text("old report")

    real_fdopen = os.fdopen

    def failing_fdopen(fd, mode="r", *args, **kwargs):
        fh = real_fdopen(fd, mode, *args, **kwargs)
        real_write = fh.write

        def write(data):
            real_write(data[: len(data) // 2])  # half of it reaches the disk...
            raise OSError(28, "No space left on device")  # ...then the disk is full

        fh.write = write
        return fh

    monkeypatch.setattr(os, "fdopen", failing_fdopen)
    with pytest.raises(OSError, match="No space"):
        atomic_write(target, "new report " * 1000)
    assert target.read_text() == "old report"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]  # no temp file
    with pytest.raises(OSError):
        atomic_write(tmp_path / "new.pdf", b"%PDF" * 100)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]


def test_write_report_interrupted_leaves_no_partial_file(cert, tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(reports_mod, "_save_pdf", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(cert, tmp_path)
    folder = tmp_path / "square-diagonals"
    names = sorted(p.name for p in folder.iterdir())
    # html finished before (and versions.json, first); no pdf, no temporaries
    assert names == ["figures", "report.html", "versions.json"]
    assert sorted(p.name for p in (folder / "figures").iterdir()) == sorted(
        f"{key}.svg" for key in FIGURES)


def test_write_report_error(cert, tmp_path):
    with pytest.raises(ValueError, match="unknown report format"):
        write_report(cert, tmp_path, ("docx",))


@pytest.mark.skipif(shutil.which("chromium") is None,
                    reason="chromium is not on PATH: headless screenshot not possible here")
def test_html_renders_in_chromium(written, tmp_path):
    """The report's first screen (1200 x 900) in headless Chromium: the verdict box is there.

    Its fill and border colours are read from the report's own CSS for its verdict; the box
    must be a wide block of the fill colour starting in the upper half of the screen, framed
    by the border colour (the word CERTIFIED is drawn in it too).
    """
    import matplotlib.image as mpimg
    import numpy as np

    png = tmp_path / "shot.png"
    profile = tmp_path / "profile"
    width, height = 1200, 900
    subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                    "--disable-background-networking", "--disable-component-update",
                    "--disable-sync", "--no-first-run", "--hide-scrollbars",
                    f"--user-data-dir={profile}", f"--window-size={width},{height}",
                    f"--screenshot={png}", written["html"].resolve().as_uri()],
                   capture_output=True, timeout=120, check=True)
    img = mpimg.imread(str(png))[..., :3]
    assert img.shape[:2] == (height, width)
    assert float(img.std()) > 0.02  # not a blank page
    html = written["html"].read_text()
    verdict = json.loads(written["json"].read_text())["verdict"]
    css = re.search(r"\.verdict-%s \{ border-color: (#[0-9a-f]{6}); background: (#[0-9a-f]{6}); \}"
                    % verdict, html)
    assert css, verdict

    def near(colour: str) -> np.ndarray:
        rgb = np.array([int(colour[k:k + 2], 16) for k in (1, 3, 5)]) / 255.0
        return np.all(np.abs(img - rgb) <= 4 / 255.0, axis=-1)

    fill, border = near(css.group(2)), near(css.group(1))
    rows = np.flatnonzero(fill.sum(axis=1) > 0.5 * width)  # rows the box spans, wall to wall
    assert rows.size >= 60, rows.size                      # a box, not a stray line
    assert rows[0] < height / 2                            # on the first screen, near the top
    top, bottom = rows[0], rows[-1]
    framed = border[max(top - 10, 0):bottom + 10]
    assert framed.sum() > 2 * (bottom - top) + width       # its border (and the word) around it
    assert fill.mean() > 0.05 and not border[: max(top - 10, 0)].any()


def test_cli_certify_json(tmp_path):
    from typer.testing import CliRunner

    from bearingcert.cli.app import app

    spec = tmp_path / "sq.yaml"
    spec.write_text(yaml.safe_dump(make_spec(gains={"a": 20, "b": 2}, simulation={"horizon": 3})))
    runner = CliRunner()
    res = runner.invoke(app, ["certify", str(spec), "--out", str(tmp_path / "r"), "--json",
                              "--format", "json", "-q"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["verdict"] == "certified" and data["exit_code"] == 0
    assert "wall_time_s" in data["simulation"]["stats"]
    assert (tmp_path / "r" / "square-diagonals" / "certificate.json").is_file()
    assert not (tmp_path / "r" / "square-diagonals" / "report.html").exists()


def test_cli_certify_error(tmp_path):
    from typer.testing import CliRunner

    from bearingcert.cli.app import app

    runner = CliRunner()
    res = runner.invoke(app, ["certify", str(tmp_path / "missing.yaml"), "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert "missing.yaml" in res.stderr and "Traceback" not in res.stderr
    res = runner.invoke(app, ["certify", "--format", "html,docx", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "docx" in res.stderr
    # several specs: the worst code (bad input 2 beats empirical 1)
    res = runner.invoke(app, ["certify", "paper-case1", str(tmp_path / "missing.yaml"),
                              "--out", str(tmp_path), "--format", "json", "-q"])
    assert res.exit_code == 2
    assert json.loads((tmp_path / "paper-case1" / "certificate.json").read_text())[
        "verdict"] == "empirical"


def test_regenerate_writes_manifest(tmp_path):
    from bearingcert.cli import certify_cmds

    spec = tmp_path / "specs" / "sq.yaml"
    spec.parent.mkdir()
    spec.write_text(yaml.safe_dump(make_spec(gains={"a": 20, "b": 2}, simulation={"horizon": 3})))
    code, certs = certify_cmds.regenerate_shipped_reports(tmp_path / "out", ("json",), quiet=True,
                                                          specs={"sq": spec})
    assert code == 0 and [c["verdict"] for c in certs] == ["certified"]
    index = read_manifest(tmp_path / "out")
    (entry,) = index["reports"]
    assert entry["sha256"] == hashlib.sha256(spec.read_bytes()).hexdigest()
    assert entry["spec"] == "sq.yaml" and entry["directory"] == "square-diagonals"
    assert index["bearingcert_version"] == certs[0]["versions"]["bearingcert"]
    written = json.loads((tmp_path / "out" / "square-diagonals" / "certificate.json").read_text())
    assert written["spec"]["sha256"] == entry["sha256"]
    # the human index: every report with its verdict badge and links
    doc = _parse((tmp_path / "out" / "index.html").read_text(encoding="utf-8"))
    text = " ".join(doc.text)
    assert "square-diagonals" in text and "CERTIFIED" in text and written["reasons"][0] in text
    hrefs = [v for k, v in doc.attrs if k == "href"]
    assert "square-diagonals/report.html" in hrefs and "square-diagonals/certificate.json" in hrefs


def test_shipped_reports_are_current():
    """reports/ was regenerated (bearingcert certify --all --out reports) after the specs changed."""
    reports = REPO / "reports"
    assert (reports / "index.json").is_file(), \
        "reports/index.json is missing: run bearingcert certify --all --out reports"
    assert (reports / "index.html").is_file(), \
        "reports/index.html is missing: run bearingcert certify --all --out reports"
    index = read_manifest(reports)
    by_spec = {e["spec"]: e for e in index["reports"]}
    shipped = shipped_formations()
    assert sorted(by_spec) == sorted(p.name for p in shipped.values()), \
        "reports/index.json does not list exactly the shipped formations: regenerate reports/"
    for path in shipped.values():
        entry = by_spec[path.name]
        sha = hashlib.sha256(path.read_bytes()).hexdigest()
        assert entry["sha256"] == sha, f"reports/ is stale for {path.name}: regenerate it"
        folder = reports / entry["directory"]
        cert = json.loads((folder / "certificate.json").read_text(encoding="utf-8"))
        assert cert["spec"]["sha256"] == sha and cert["verdict"] == entry["verdict"]
        for name in entry["files"]:
            assert (folder / name).stat().st_size > 0
        assert load_formation(path).name == cert["name"]


# -------------------------------------------- one process, many specs; the user's matplotlib

_REPORT_NAMES = ("certificate.json", "report.html", "report.pdf")

_USER_SESSION = r"""
import json, sys
import matplotlib
# a user's session: own settings, own backend (MPLBACKEND=svg), set before bearingcert comes in
matplotlib.rcParams.update({"lines.linewidth": 4.0, "font.size": 17.0, "axes.grid": False,
                            "svg.hashsalt": "users-salt", "path.simplify": False})
backend = matplotlib.get_backend()
before = dict(matplotlib.rcParams)
import bearingcert.reports
after_import = dict(matplotlib.rcParams)
from bearingcert.certificate import certify
from bearingcert.reports import write_report
from bearingcert.model import load_formation
write_report(certify(load_formation(sys.argv[1])), sys.argv[2])
after = dict(matplotlib.rcParams)
print(json.dumps({
    "backend": [backend, matplotlib.get_backend()],
    "changed_by_import": sorted(k for k in before if before[k] != after_import[k]),
    "changed_by_report": sorted(k for k in before if before[k] != after[k]),
    "pyplot": "matplotlib.pyplot" in sys.modules}))
"""


@pytest.fixture(scope="module")
def small_specs(tmp_path_factory):
    """Two small formations (2-D square, 3-D bipyramid) with a short horizon, as spec files."""
    folder = tmp_path_factory.mktemp("specs")
    bipyramid = yaml.safe_load((REPO / "formations" / "bipyramid-3d.yaml").read_text())
    bipyramid["simulation"]["horizon"] = 2
    specs = {"square-diagonals": make_spec(gains={"a": 20, "b": 2}, simulation={"horizon": 2}),
             "bipyramid-3d": bipyramid}
    paths = {}
    for name, data in specs.items():
        paths[name] = folder / f"{name}.yaml"
        paths[name].write_text(yaml.safe_dump(data))
    return paths


def _read_reports(folder: Path) -> dict[str, bytes]:
    files = {name: (folder / name).read_bytes() for name in _REPORT_NAMES}
    files.update({f"figures/{p.name}": p.read_bytes()
                  for p in sorted((folder / "figures").iterdir())})
    return files


@pytest.fixture(scope="module")
def fresh_runs(small_specs, tmp_path_factory):
    """Each spec certified alone in a fresh ``bearingcert certify`` process (run side by side),
    and the square once more from a user's session with its own backend and rcParams."""
    root = tmp_path_factory.mktemp("fresh")
    env = {k: v for k, v in os.environ.items() if k not in ("SOURCE_DATE_EPOCH", "MPLBACKEND")}
    procs = {name: subprocess.Popen(
        [sys.executable, "-m", "bearingcert", "certify", str(path), "--out", str(root / "cli"),
         "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        cwd=root) for name, path in small_specs.items()}
    procs["user"] = subprocess.Popen(
        [sys.executable, "-c", _USER_SESSION, str(small_specs["square-diagonals"]),
         str(root / "user")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**env, "MPLBACKEND": "svg"}, cwd=root)
    results = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=300)
        results[name] = (proc.returncode, out, err)
    for name, (code, _, err) in results.items():
        assert code in (0, 1) and not err.count("Traceback"), f"{name}: exit {code}\n{err}"
    return {"reports": {name: _read_reports(root / "cli" / name) for name in small_specs},
            "user": json.loads(results["user"][1]),
            "user_reports": _read_reports(root / "user" / "square-diagonals")}


def test_certify_in_one_process_matches_fresh_runs(small_specs, fresh_runs, tmp_path,
                                                   monkeypatch):
    """``certify --all`` runs every spec in one process: no state leaks from one spec (or from
    the tests that ran before in this process) into the next one's files, in either order."""
    from bearingcert.cli.certify_cmds import regenerate_shipped_reports, run_certify

    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    square, bipyramid = small_specs["square-diagonals"], small_specs["bipyramid-3d"]
    code, certs = regenerate_shipped_reports(tmp_path / "all", ("html", "pdf", "json"),
                                             quiet=True, specs={"a": square, "b": bipyramid})
    assert code == 1 and [c["name"] for c in certs] == ["square-diagonals", "bipyramid-3d"]
    assert [e["spec"] for e in read_manifest(tmp_path / "all")["reports"]] == [
        "bipyramid-3d.yaml", "square-diagonals.yaml"]
    code, _ = run_certify(str(square), tmp_path / "again", ("html", "pdf", "json"), quiet=True)
    assert code == 0
    runs = {"square-diagonals first": (tmp_path / "all", "square-diagonals"),
            "bipyramid-3d after square-diagonals": (tmp_path / "all", "bipyramid-3d"),
            "square-diagonals after bipyramid-3d": (tmp_path / "again", "square-diagonals")}
    for label, (out, name) in runs.items():
        got = _read_reports(out / name)
        for file, data in fresh_runs["reports"][name].items():
            assert got[file] == data, f"{label}: {file} differs from a fresh single-spec run"


def test_reports_leave_the_users_matplotlib_alone(fresh_runs):
    """Importing bearingcert.reports and writing a report selects no backend, changes no
    rcParams, imports no pyplot; and the user's settings do not change the report."""
    user = fresh_runs["user"]
    assert user["backend"] == ["svg", "svg"]
    assert user["changed_by_import"] == [] and user["changed_by_report"] == []
    assert user["pyplot"] is False
    for file, data in fresh_runs["reports"]["square-diagonals"].items():
        assert fresh_runs["user_reports"][file] == data, file


# ------------------------------------------------ the figure set: titles, the public functions

#: The public plotting functions each report figure is drawn with.
FIGURE_FUNCTIONS = {"topology": {"topology"}, "gains": {"gains"},
                    "trajectories": {"trajectories"}, "errors": {"errors"},
                    "bearing_errors": {"bearing_errors"}, "inputs": {"inputs"},
                    "distances": {"distances", "scale"}, "comparison": {"comparison"}}


def _squash(text: str) -> str:
    return re.sub(r"\s+", "", text)


def test_every_figure_in_html_and_pdf_by_title(written, cert):
    import html as html_mod

    from bearingcert.reports.figures import report_figures

    pypdf = pytest.importorskip("pypdf")
    plans = report_figures(cert)
    assert [p.key for p in plans] == FIGURES
    assert len({p.title for p in plans}) == len(plans)  # titles are unique
    page = written["html"].read_text(encoding="utf-8")
    pdf = _squash(" ".join(p.extract_text() for p in pypdf.PdfReader(str(written["pdf"])).pages))
    for plan in plans:
        assert html_mod.escape(plan.title, quote=False) in page, plan.key
        assert _squash(plan.title) in pdf, plan.key
        svg = (written["html"].parent / "figures" / f"{plan.key}.svg").read_text()
        assert html_mod.escape(plan.title, quote=False) in svg, plan.key


def test_report_figures_use_the_public_plotting_functions(cert, monkeypatch):
    import bearingcert
    from bearingcert.reports import figures, plots

    calls: dict[str, list[str]] = {}
    current = {"key": None}
    for names in FIGURE_FUNCTIONS.values():
        for name in names:
            original = getattr(plots, name)
            assert getattr(bearingcert.plot, name) is original  # bearingcert.plot is this API

            def spy(*args, __original=original, __name=name, **kwargs):
                calls.setdefault(current["key"], []).append(__name)
                return __original(*args, **kwargs)

            monkeypatch.setattr(plots, name, spy)
    for plan in figures.report_figures(cert):
        current["key"] = plan.key
        figures.standalone(plan)
    assert {k: set(v) for k, v in calls.items()} == FIGURE_FUNCTIONS


def test_pdf_core_fonts_only_when_encodable(tmp_path):
    """Spec ids the PDF core fonts cannot encode are drawn with DejaVu Sans, not as '?'."""
    pypdf = pytest.importorskip("pypdf")
    data = make_spec(name="Ω-square", simulation={"horizon": 2})
    data["robots"][2]["id"] = "ψ3"
    data["edges"] = [[e if e != 3 else "ψ3" for e in edge] for edge in data["edges"]]
    c = certify(formation_from_dict(data))
    reader = pypdf.PdfReader(io.BytesIO(render_pdf(c)))
    text = "\n".join(p.extract_text() for p in reader.pages)
    assert "Ω-square" in text and "ψ3" in text and "?3" not in text


def test_only_a_certified_run_is_labelled_certified(cert, tmp_path):
    """The comparison table and figure call the spec's law 'certified' only when it is:
    the same report for an empirical verdict (a = 2: no ball) says "the spec's law"."""
    import dataclasses

    assert cert.verdict == "certified"
    html = write_report(cert, tmp_path / "c", ("html",))["html"].read_text()
    assert "law (3) (certified)" in html
    empirical = dataclasses.replace(cert, verdict="empirical")
    html = write_report(empirical, tmp_path / "e", ("html",))["html"].read_text()
    assert "law (3) (certified)" not in html and "certified</text>" not in html
    assert "law (3) (the spec&#39;s law)" in html and "law (3), the spec's law</text>" in html


class _Tables(HTMLParser):
    """The HTML's tables: each a list of rows, each row its cells' text."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th") and self.tables:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _in_order(text: str, needles: list[str], start: int = 0) -> int:
    """Every needle found in ``text`` after the one before it; the position after the last."""
    for needle in needles:
        found = text.find(needle, start)
        assert found >= 0, f"{needle!r} missing (or out of order) after position {start}"
        start = found + len(needle)
    return start


def test_pdf_text_holds_the_verdict_every_heading_and_every_row(written):
    """The PDF's text (pymupdf), read against the certificate JSON and the HTML: the verdict
    on page 1, every section heading in the HTML's order, each check's row (title, role,
    status) in the JSON's order, and every row of every HTML table, cell by cell."""
    import html as html_mod

    pymupdf = pytest.importorskip("pymupdf")
    doc = pymupdf.open(str(written["pdf"]))
    pages = [_squash(page.get_text()) for page in doc]
    text = "".join(pages)
    data = json.loads(written["json"].read_text(encoding="utf-8"))
    page_html = written["html"].read_text(encoding="utf-8")
    assert data["verdict"].upper() in pages[0]
    headings = [html_mod.unescape(h) for h in re.findall(r"<h2>([^<]+)</h2>", page_html)]
    assert len(headings) == len(SECTIONS)
    _in_order(text, [_squash(h) for h in headings])
    start = text.find(_squash("Every check."))
    assert start >= 0
    for check in data["checks"]:
        start = _in_order(text, [_squash(check["title"]), check["role"], check["status"]], start)
    parser = _Tables()
    parser.feed(page_html)
    assert len(parser.tables) > 10
    for table in parser.tables:
        for row in table:
            _in_order(text, [_squash(cell) for cell in row if cell.strip()])

"""Conventions a Python user expects (issue 22): ``--version``, a formation by name
everywhere, a short campaign repr and ``to_pandas``, exactly N samples, line progress
on a non-terminal stderr, reproducible campaign files, reports that a dependency
bump does not change."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

from typer.testing import CliRunner

import bearingcert
from bearingcert.cli.app import app, package_version

REPO = Path(__file__).resolve().parents[1]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO / "src")}


def test_version_flag_prints_the_package_version():
    from importlib.metadata import version

    expected = version("bearingcert")
    assert package_version() == expected == bearingcert.__version__
    res = CliRunner().invoke(app, ["--version"])
    assert res.exit_code == 0, res.output
    assert res.stdout.strip() == f"bearingcert {expected}"
    # the console script is this app's main
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["bearingcert"] == "bearingcert.cli.app:main"
    script = ("import sys; sys.argv = ['bearingcert', '--version'];"
              " from bearingcert.cli.app import main; main()")
    run = subprocess.run([sys.executable, "-c", script],
                         capture_output=True, text=True, env=_env(), timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"bearingcert {expected}"
    run = subprocess.run([sys.executable, "-m", "bearingcert", "--version"],
                         capture_output=True, text=True, env=_env(), timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"bearingcert {expected}"


def test_version_falls_back_to_the_module_attribute(monkeypatch):
    import importlib.metadata as md

    def missing(name):
        raise md.PackageNotFoundError(name)

    monkeypatch.setattr(md, "version", missing)
    monkeypatch.setattr(bearingcert, "__version__", "9.9.9+test")
    assert package_version() == "9.9.9+test"
    res = CliRunner().invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout.strip() == "bearingcert 9.9.9+test"


# -- a formation by name everywhere ------------------------------------------------------

#: Results whose ``formation`` field holds the loaded formation (built by the library).
_RESULTS = {"bearingcert.Certificate"}


def _formation_takers():
    """Every public callable of ``bearingcert`` and ``bearingcert.plot`` with a
    ``formation`` parameter, by qualified name."""
    import inspect

    out = {}
    for space, names in (("bearingcert", bearingcert.__all__),
                         ("bearingcert.plot", bearingcert.plot.__all__)):
        module = bearingcert if space == "bearingcert" else bearingcert.plot
        for name in names:
            obj = getattr(module, name)
            if not callable(obj) or isinstance(obj, type(bearingcert)):
                continue
            try:
                params = inspect.signature(obj).parameters
            except (TypeError, ValueError):
                continue
            if "formation" in params and f"{space}.{name}" not in _RESULTS:
                out[f"{space}.{name}"] = (obj, params["formation"])
    return out


def _sim(f, **kw):
    return f("square", horizon=1.0, points=11, **kw)


#: How to call each formation-taking function cheaply with a name (its result is checked).
_BY_NAME = {
    "bearingcert.as_formation": (lambda f: f("square"), lambda r: r.name == "square"),
    "bearingcert.analyze_rigidity": (lambda f: f("cycle"), lambda r: r.unique is False),
    "bearingcert.analyze_gains": (lambda f: f("square"), lambda r: r.verdict == "certified"),
    "bearingcert.analyze_trajectory": (
        lambda f: f(bearingcert.simulate("square", horizon=1.0, points=11), "square"),
        lambda r: r.assumption1_holds),
    "bearingcert.simulate": (_sim, lambda r: r.x.shape == (11, 4, 2)),
    "bearingcert.Simulator": (_sim, lambda r: r.formation.name == "square"),
    "bearingcert.certify": (lambda f: f("square"), lambda r: r.verdict == "certified"),
    "bearingcert.design_topology": (lambda f: f("square", 4), lambda r: r.lambda_min > 0),
    "bearingcert.campaign": (
        lambda f: f("square", scheduler="none", samples=2, radii=[0.3], horizon=1.0, report=False),
        lambda r: len(r.records) == 2),
    "bearingcert.simulate_sampled": (lambda f: f("square", horizon=1.0, points=5, period=0.05),
                                     lambda r: r.samples == 20),
    "bearingcert.SampledSimulator": (lambda f: f("square", horizon=1.0, points=5, period=0.05),
                                     lambda r: r.formation.name == "square"),
    "bearingcert.plot.topology": (lambda f: f("square"), lambda r: "n = 4, m = 6" in r.get_title()),
    "bearingcert.select_leaders": (lambda f: f("square", 2), lambda r: r.lambda_min > 0.99),
}

#: The other arguments a formation-taking function needs before it reads the formation.
_OTHER_ARGS = {"bearingcert.analyze_trajectory": lambda f, spec: f(None, spec),
               "bearingcert.design_topology": lambda f, spec: f(spec, 4),
               "bearingcert.select_leaders": lambda f, spec: f(spec, 2)}


def test_every_formation_taking_function_is_covered():
    found = set(_formation_takers())
    assert {"bearingcert.certify", "bearingcert.simulate", "bearingcert.plot.topology"} <= found
    assert found == set(_BY_NAME), ("add these to _BY_NAME (and resolve their formation with "
                                    f"bearingcert.model.as_formation): {found ^ set(_BY_NAME)}")


def test_every_formation_taking_function_says_so_in_its_annotation():
    for qual, (_, param) in _formation_takers().items():
        ann = str(param.annotation)
        assert "FormationLike" in ann or "str" in ann, f"{qual}: formation annotated {ann!r}"


def test_every_formation_taking_function_accepts_a_shipped_name():
    import matplotlib.pyplot as plt

    try:
        for qual, (fn, _) in _formation_takers().items():
            call, check = _BY_NAME[qual]
            assert check(call(fn)), qual
    finally:
        plt.close("all")


def test_a_bad_name_is_the_package_error_everywhere():
    from bearingcert.errors import ArgumentError, SpecFileError

    for qual, (fn, _) in _formation_takers().items():
        call = _OTHER_ARGS.get(qual, lambda f, spec: f(spec))
        try:
            call(fn, "no-such-formation")
        except SpecFileError as err:
            assert "no shipped formation of that name" in str(err), qual
        else:
            raise AssertionError(f"{qual} accepted a bad name")
        try:
            call(fn, 42)
        except ArgumentError as err:
            assert "formation:" in str(err) and "int" in str(err), qual
        else:
            raise AssertionError(f"{qual} accepted a number as its formation")


def test_a_spec_path_is_accepted():
    from bearingcert.model import shipped_formations

    path = shipped_formations()["cycle"]
    assert bearingcert.analyze_rigidity(path).unique is False
    assert bearingcert.analyze_rigidity(str(path)).unique is False


# -- campaigns: repr, to_pandas, exactly N samples, progress, reproducible files ---------

def _tiny(samples, **kw):
    from bearingcert import campaign

    return campaign("square", scheduler="none", samples=samples, horizon=1.0, report=False,
                    **kw)


def test_campaign_repr_is_short_and_says_what_matters():
    r = _tiny(6, radii=[0.3, 0.6])
    text = repr(r)
    assert len(text) < 1000 and len(text.splitlines()) <= 6, text
    assert text.startswith("<CampaignResult 'square': 6 samples, 2 levels, exit code 0")
    assert r.headline in text
    assert "r=0.3: 3/3" in text and "r=0.6: 3/3" in text  # P(success) per level
    ball = r.certified_radius["ball"]["radius"]
    assert f"ball {ball:.4g}" in text
    # many levels: the first few listed, the rest counted
    many = _tiny(9)
    assert len(repr(many)) < 1200 and f"{len(many.levels) - 6} more levels" in repr(many)


def test_campaign_to_pandas_is_the_record_table():
    import pyarrow.parquet as pq

    from bearingcert.campaigns.store import RECORD_FIELDS, _schema

    r = _tiny(5, radii=[0.3, 0.6])
    df = r.to_pandas()
    assert len(df) == r.n_samples == 5
    assert list(df.columns) == _schema(r.plan.parameter_names).names
    assert set(df.columns) == set(RECORD_FIELDS) - {"parameters"}  # square has no parameters
    assert df["id"].tolist() == [rec["id"] for rec in r.records]
    assert df["final_error"].tolist() == [rec["final_error"] for rec in r.records]
    # the same table as the stored samples.parquet
    out = _tiny(5, radii=[0.3, 0.6])
    assert out.to_pandas().equals(df)


def test_campaign_with_parameters_has_one_column_per_parameter():
    from bearingcert import campaign
    from bearingcert.campaigns.store import _schema

    r = campaign("square-class", scheduler="none", samples=2, radii=[0.3], horizon=1.0,
                 report=False, parameter_sampling="grid", parameter_points=2)
    df = r.to_pandas()
    assert r.plan.parameter_names and len(r.plan.models) >= 2
    assert len(df) == r.n_samples == 2 * len(r.plan.models)
    assert list(df.columns) == _schema(r.plan.parameter_names).names
    for p in r.plan.parameter_names:
        assert df[f"param_{p}"].tolist() == [rec["parameters"][p] for rec in r.records]


def test_samples_means_exactly_n():
    from bearingcert.campaigns.plan import samples_per_radius

    for n in (5, 7, 20):
        r = _tiny(n)  # 8 automatic radii by default: 5 and 7 use fewer radii, 20 uses all 8
        assert len(r.records) == n and sum(lv.n for lv in r.levels) == n
        assert len(r.levels) == min(n, 8)
        counts = [lv.n for lv in r.levels]
        assert max(counts) - min(counts) <= 1
    assert samples_per_radius(20, 8) == (3, 3, 3, 3, 2, 2, 2, 2)
    two = _tiny(7, radii=[0.2, 0.4], batch_size=2)
    assert [lv.n for lv in two.levels] == [4, 3] and len(two.records) == 7
    # exactly N per gain point
    sweep = _tiny(5, radii=[0.3], gains={"a": [2, 4, 2], "b": [1, 1, 1]})
    assert len(sweep.plan.models) == 2 and len(sweep.records) == 10


def test_fewer_samples_than_given_radii_is_an_argument_error():
    import pytest

    from bearingcert.errors import ArgumentError

    with pytest.raises(ArgumentError, match="samples: 2 samples cannot cover 3 radii"):
        _tiny(2, radii=[0.1, 0.2, 0.3])


def test_cli_samples_is_exact_and_progress_is_lines_on_a_pipe(tmp_path):
    import json

    args = [sys.executable, "-m", "bearingcert", "campaign", "square", "--samples", "7",
            "--horizon", "1", "--scheduler", "none", "--batch-size", "1", "--out",
            str(tmp_path / "c"), "--no-report", "--json"]
    run = subprocess.run(args, capture_output=True, text=True, env=_env(), timeout=600)
    assert run.returncode == 0, run.stderr
    doc = json.loads(run.stdout)
    assert doc["n_samples"] == 7
    lines = run.stderr.splitlines()
    assert lines and all(line.strip() for line in lines), repr(run.stderr)
    progress = [line for line in lines if line.startswith("bearingcert: campaign: ")]
    assert progress[0].startswith("bearingcert: campaign: 0/7 samples (0 %)")
    assert progress[-1].startswith("bearingcert: campaign: 7/7 samples (100 %)")
    assert len(progress) >= 3  # a line at least every 10 % (batches of one sample)
    assert "\x1b" not in run.stderr  # no terminal control codes


def test_progress_lines_are_thinned():
    import io
    from contextlib import redirect_stderr

    from bearingcert.cli.campaign_cmds import CampaignProgress

    buf = io.StringIO()
    with redirect_stderr(buf):
        p = CampaignProgress(tty=False)
        for done in range(0, 1001):
            p(done, 1000)
    lines = buf.getvalue().splitlines()
    # the first, one per 10 % (or per LINE_EVERY seconds, never in this fast loop), the last
    assert 11 <= len(lines) <= 12, lines
    assert lines[0].startswith("bearingcert: campaign: 0/1000") and "100 %" in lines[-1]


def test_two_runs_write_identical_files_but_timing(tmp_path, monkeypatch):
    from bearingcert import campaign
    from bearingcert.campaigns.api import TIMING_FILE

    trees = []
    for name in ("one", "two", "two"):  # the third resumes the second (every batch reused)
        (tmp_path / name).mkdir(exist_ok=True)
        monkeypatch.chdir(tmp_path / name)
        r = campaign("square", scheduler="none", samples=5, horizon=1.0, out="campaigns",
                     batch_size=2)
        root = tmp_path / name / "campaigns" / "square"
        trees.append({p.relative_to(root).as_posix(): p.read_bytes()
                      for p in sorted(root.rglob("*")) if p.is_file()})
        assert {"campaign.json", "campaign.html", "campaign.pdf", "samples.parquet",
                TIMING_FILE} <= set(trees[-1])
        assert "execution" not in json.loads(trees[-1]["campaign.json"])
        timing = json.loads(trees[-1][TIMING_FILE])
        assert timing["execution"]["scheduler"] == r.execution["scheduler"]
        assert set(timing["sample_wall_time_s"]) == {rec["id"] for rec in r.records}
    assert r.execution["batches_reused"] == len(r.plan.batches)
    for other in trees[1:]:
        assert set(other) == set(trees[0])
        differ = sorted(k for k in trees[0] if trees[0][k] != other[k])
        assert differ in ([], [TIMING_FILE]), differ
    assert trees[0][TIMING_FILE] != trees[1][TIMING_FILE]
    # the stored records carry no wall time
    assert b"wall_time_s" not in trees[0]["samples.parquet"]


# -- a dependency bump alone does not change the reports -------------------------------

def test_dependency_versions_do_not_change_the_report_files(tmp_path, monkeypatch):
    import importlib

    from bearingcert.certificate.model import environment_versions
    from bearingcert.reports.writer import VERSIONS_FILE, write_report

    certify_mod = importlib.import_module("bearingcert.certificate.certify")
    real = environment_versions()
    bumped = {k: ("99.0.1" if k != "bearingcert" else v) for k, v in real.items()}
    trees, certs = [], []
    for name, versions in (("real", real), ("bumped", bumped)):
        monkeypatch.setattr(certify_mod, "environment_versions", lambda v=versions: dict(v))
        cert = bearingcert.certify("square")
        assert dict(cert.versions) == versions  # the library keeps them
        certs.append(cert)
        write_report(cert, tmp_path / name, ("html", "pdf", "json"))
        root = tmp_path / name / "square"
        trees.append({p.relative_to(root).as_posix(): p.read_bytes()
                      for p in sorted(root.rglob("*")) if p.is_file()})
    assert set(trees[0]) == set(trees[1])
    assert {"certificate.json", "report.html", "report.pdf", VERSIONS_FILE} <= set(trees[0])
    differ = sorted(k for k in trees[0] if trees[0][k] != trees[1][k])
    assert differ == [VERSIONS_FILE], differ
    assert json.loads(trees[1][VERSIONS_FILE])["versions"] == bumped
    doc = json.loads(trees[0]["certificate.json"])
    assert "versions" not in doc and doc["bearingcert_version"] == real["bearingcert"]
    assert not [k for k, data in trees[1].items() if b"99.0.1" in data and k != VERSIONS_FILE]
    assert "versions.json" in trees[0]["report.html"].decode()
    # the full versions stay in the library's data and the command line's --json
    assert certs[1].to_dict()["versions"] == bumped
    # the certificate.json written now follows the checked-in schema
    jsonschema = __import__("pytest").importorskip("jsonschema")
    schema = json.loads((REPO / "schema" / "certificate.schema.json").read_text())
    validator = jsonschema.Draft202012Validator(schema)
    assert not [e.message for e in validator.iter_errors(doc)]
    assert validator.is_valid(certs[1].to_dict(timings=False))  # with versions: valid too


def test_the_reports_folder_ignores_the_versions_file():
    from bearingcert.reports.writer import VERSIONS_FILE

    ignore = (REPO / "reports" / ".gitignore").read_text().splitlines()
    assert VERSIONS_FILE in ignore
    run = subprocess.run(["git", "check-ignore", "-q", f"reports/square/{VERSIONS_FILE}"],
                         cwd=REPO, capture_output=True, text=True)
    assert run.returncode in (0, 128), run.stderr  # 128: not a git checkout (an sdist)
    if run.returncode != 128:
        assert run.returncode == 0


def test_the_public_namespace_holds_only_what_all_names():
    # a helper imported at the top of bearingcert/__init__.py (importlib's version, say) must
    # not show up as bearingcert.version
    import types

    stray = [n for n in dir(bearingcert) if not n.startswith("_") and n not in bearingcert.__all__
             and not isinstance(getattr(bearingcert, n), types.ModuleType)]
    assert stray == []

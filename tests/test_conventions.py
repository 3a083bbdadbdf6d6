"""Conventions a Python user expects (issue 22): ``--version``, a formation by name
everywhere, a short campaign repr and ``to_pandas``, exactly N samples, line progress
on a non-terminal stderr, reproducible campaign files, reports that a dependency
bump does not change."""

from __future__ import annotations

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
    run = subprocess.run([sys.executable, "-c", "import sys; sys.argv = ['bearingcert', '--version'];"
                          " from bearingcert.cli.app import main; main()"],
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
}

#: The other arguments a formation-taking function needs before it reads the formation.
_OTHER_ARGS = {"bearingcert.analyze_trajectory": lambda f, spec: f(None, spec),
               "bearingcert.design_topology": lambda f, spec: f(spec, 4)}


def test_every_formation_taking_function_is_covered():
    found = set(_formation_takers())
    assert {"bearingcert.certify", "bearingcert.simulate", "bearingcert.plot.topology"} <= found
    assert found == set(_BY_NAME), ("add these to _BY_NAME (and resolve their formation with "
                                    f"bearingcert.spec.as_formation): {found ^ set(_BY_NAME)}")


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
    from bearingcert.spec import shipped_formations

    path = shipped_formations()["cycle"]
    assert bearingcert.analyze_rigidity(path).unique is False
    assert bearingcert.analyze_rigidity(str(path)).unique is False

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

"""User-facing fixes: validate's default spec, "did you mean", min-bound with fixed leaders,
and the formation files pointing at the project's docs/theory.md."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import make_spec
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.errors import SpecError
from bearingcert.model import formation_from_dict, shipped_formations

REPO = Path(__file__).resolve().parents[1]


def test_validate_defaults_to_paper_case1_as_its_help_says():
    runner = CliRunner()
    res = runner.invoke(app, ["validate"])
    assert res.exit_code == 0, res.output
    assert "paper-case1" in res.stdout
    usage = runner.invoke(app, ["validate", "--help"]).stdout
    assert "[spec]" in usage.lower() and "default paper-case1" in " ".join(usage.split())


@pytest.mark.parametrize("change, where, suggestion", [
    (lambda d: d.__setitem__("edgse", d.pop("edges")), "edgse", "edges"),
    (lambda d: d["robots"][0].__setitem__("rol", d["robots"][0].pop("role")), "robots[0].rol",
     "role"),
    (lambda d: d["simulation"].__setitem__("horizn", 3), "simulation.horizn", "horizon"),
    (lambda d: d.__setitem__("gain_limit", {"a": [1, 2]}), "gain_limit", "gain_limits"),
])
def test_unknown_field_suggests_the_nearest(change, where, suggestion):
    data = make_spec()
    change(data)
    with pytest.raises(SpecError) as err:
        formation_from_dict(data)
    assert f"{where}: unknown field (did you mean {suggestion}?)" in str(err.value)


def test_unknown_field_without_a_near_name():
    data = make_spec(zzzz=1)
    with pytest.raises(SpecError, match=r"zzzz: unknown field$"):
        formation_from_dict(data)


def test_min_bound_with_fixed_leaders_is_refused():
    runner = CliRunner()
    res = runner.invoke(app, ["gains", "square", "--objective", "min-bound"])
    assert res.exit_code == 2
    assert "fixed" in res.stderr and "no ultimate bound" in res.stderr
    res = runner.invoke(app, ["gains", "paper-case2", "--objective", "min-bound", "--json"])
    assert res.exit_code in (0, 1), res.output  # moving leaders: it has a meaning


def test_formation_headers_point_to_docs_theory():
    assert (REPO / "docs" / "theory.md").is_file()
    for path in shipped_formations().values():
        text = path.read_text(encoding="utf-8")
        assert "THEORY.md" not in text, path.name
    for name in ("paper-case1", "paper-case2"):
        assert "docs/theory.md" in shipped_formations()[name].read_text(encoding="utf-8")

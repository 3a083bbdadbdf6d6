"""Issue 21 (house, step two), what is dead or stray stays gone."""

from __future__ import annotations

import ast
from pathlib import Path

import bearingcert

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src" / "bearingcert"


def test_no_future_import_leaks_into_the_public_namespace():
    assert not hasattr(bearingcert, "annotations")
    assert "annotations" not in dir(bearingcert)


def test_no_wheel_is_committed_at_the_root():
    assert not list(REPO.glob("*.whl"))


def test_no_module_level_assert_in_the_package():
    """A module-level assert vanishes under ``python -O``: an invariant is built in, or tested."""
    offenders = []
    for path in SRC.rglob("*.py"):
        tree = ast.parse(path.read_text())
        offenders += [f"{path.relative_to(SRC)}:{n.lineno}" for n in tree.body
                      if isinstance(n, ast.Assert)]
    assert not offenders, offenders


def test_report_files_follow_the_report_formats():
    from bearingcert.reports.writer import REPORT_FILES
    from bearingcert.types import REPORT_FORMATS

    assert tuple(REPORT_FILES) == tuple(REPORT_FORMATS)


def test_gains_raise_the_package_argument_error():
    import pytest

    from bearingcert.errors import ArgumentError
    from bearingcert.gains.apriori.edges import _check_theorem
    from bearingcert.gains.conditions import kappa_threshold
    from bearingcert.gains.design import design_gains
    from bearingcert.gains.region import admissible_region

    with pytest.raises(ArgumentError, match="theorem must be 1 or 2"):
        _check_theorem(3)
    with pytest.raises(ArgumentError, match="margin must be >= 0"):
        admissible_region(1.0, -1.0, (1, 5), (1, 5))
    with pytest.raises(ArgumentError, match="theorem must be 1 or 2"):
        kappa_threshold(4, 6, 1.0, 1.0, 0.5, theorem=3)
    with pytest.raises(ArgumentError, match="unknown objective 'fastest'"):
        design_gains(admissible_region(10.0, 0.1, (1, 5), (1, 5)), "fastest",
                     rate_coeffs=(0.1, 0.5))
    for bad in ValueError, ArgumentError:  # callers catching ValueError keep working
        with pytest.raises(bad):
            kappa_threshold(4, 6, 1.0, 1.0, 0.5, theorem=0)


def test_laws_carry_their_label_and_comparison():
    from bearingcert.dynamics.laws import get_law, law_label, law_uses_eps

    comp, plain = get_law("compensated"), get_law("plain")
    assert (comp.label, comp.compared_with, comp.uses_eps) == ("law (3)", "plain", True)
    assert (plain.label, plain.compared_with, plain.uses_eps) == ("plain bearing law",
                                                                  "compensated", False)
    assert law_label("not-registered") == "not-registered" and law_uses_eps("not-registered")


def test_no_law_name_is_compared_as_a_string_outside_the_laws():
    import re

    pattern = re.compile(r'''[!=]= ["'](plain|compensated)["']|["'](plain|compensated)["'] if ''')
    hits = []
    for path in SRC.rglob("*.py"):
        if path.name == "laws.py":
            continue
        for k, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{path.relative_to(SRC)}:{k}: {line.strip()}")
    assert not hits, hits


def test_no_speed_assertion_in_the_suite():
    """Speed is measured in benchmarks/ (figures printed), never asserted: a timing
    assertion fails on a busy machine and passes on a fast one. Wall-time checks remain
    only where a time limit is the feature under test (computer-algebra budgets, a
    hung report writer), in the files listed here."""
    import re

    allowed = {"test_cas_budget.py", "test_reports.py"}
    pattern = re.compile(r"assert .*(perf_counter|monotonic)\(\)|assert (elapsed|spent)\b")
    hits = [f"{p.name}:{k}" for p in (REPO / "tests").glob("test_*.py") if p.name not in allowed
            for k, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert not hits, hits


def _architecture(text: str | None = None):
    """The package order and the known exceptions, as docs/architecture.md states them."""
    import re

    text = (REPO / "docs" / "architecture.md").read_text() if text is None else text
    flow = text[text.index("## The data flow"):text.index("## One line per module")]
    order = []
    for line in flow.splitlines():
        if not re.match(r"^\s*\d+\.\s|^\s{3,}`", line):
            continue
        for name in re.findall(r"`([a-z_]+)/", line):
            if (SRC / name).is_dir() and name not in order:
                order.append(name)
    start = text.index("<!-- import-exceptions -->") + len("<!-- import-exceptions -->")
    block = text[start:text.index("<!-- /import-exceptions -->")]
    allowed = set()
    for line in filter(str.strip, block.splitlines()):
        # an exception is a line of its own and says why: "- `here -> there, other`: reason"
        listed = re.fullmatch(r"- `([a-z_.]+) -> ([a-z_, ]+)`: *(\S.*)", line.strip())
        assert listed, f"docs/architecture.md: an import exception without its reason: {line!r}"
        for d in listed.group(2).split(","):
            allowed.add((listed.group(1).strip(), d.strip()))
    return order, allowed


def test_imports_follow_the_documented_layers():
    order, allowed = _architecture()
    assert order[:6] == ["symbolic", "dynamics", "model", "rigidity", "proofs", "gains"], order
    rank = {p: k for k, p in enumerate(order)}
    found = set()
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).parts
        here = rel[0] if len(rel) > 1 else path.name
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([node.module] if isinstance(node, ast.ImportFrom) and node.module else
                     [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            for name in names:
                if not name.startswith("bearingcert.") or name.count(".") < 1:
                    continue
                there = name.split(".")[1]
                if there not in rank:
                    continue
                if len(rel) == 1:
                    if path.name not in ("__init__.py", "__main__.py", "plot.py"):
                        found.add((path.name, there))
                elif here in rank and rank[there] > rank[here]:
                    found.add((here, there))
    assert found == allowed, (sorted(found - allowed), sorted(allowed - found))


def test_an_import_exception_needs_its_reason():
    import pytest

    text = (REPO / "docs" / "architecture.md").read_text()
    marker = "<!-- import-exceptions -->\n"
    with_reason = text.replace(marker, marker + "- `model -> rigidity, proofs`: a reason\n")
    assert _architecture(with_reason)[1] == _architecture(text)[1] | {("model", "rigidity"),
                                                                    ("model", "proofs")}
    with pytest.raises(AssertionError, match="without its reason"):
        _architecture(text.replace(marker, marker + "- `model -> rigidity`\n"))

"""docs/theory.md §14 "What a certificate rests on" is kept true by reading the code.

Every call into computer algebra (sympy's limit, integrate, simplify, exact
null spaces, nsimplify, ...) on a proof path must be listed in the section's
table with how it is bounded and checked, and every row of the table must
still name a call that exists. A CAS answer that a verdict depends on must
also run under the time budget: the call is made through
:func:`bearingcert.symbolic.cas.cas_call`, unless the table says it is
"mechanical" (an operation whose answer is checked by the code right after
it, or that cannot change a value).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "src" / "bearingcert"
THEORY = REPO / "docs" / "theory.md"

#: The modules a certified verdict's proof runs through (the spec's exact
#: values, the rigidity proof, the all-time bounds, the ball, the proof report).
PROOF_MODULES = (
    "symbolic/expressions.py",
    "model/formation/values.py",
    "model/formation/resolved.py",
    "model/formation/claims.py",
    "model/formation/build.py",
    "model/formation/displacement.py",
    "proofs/alltime.py",
    "proofs/forms.py",
    "proofs/sups.py",
    "symbolic/intervals/arithmetic.py",
    "symbolic/intervals/search.py",
    "symbolic/intervals/windows.py",
    "proofs/quadrature.py",
    "symbolic/cas.py",
    "rigidity/verified.py",
    "rigidity/exact.py",
    "rigidity/rump.py",
    "rigidity/multiprecision.py",
    "rigidity/singular.py",
    "rigidity/null_vectors.py",
    "rigidity/analyze.py",
    "proofs/ball.py",
    "proofs/pattern/search.py",
    "proofs/pattern/supports.py",
    "proofs/pattern/certificate.py",
    "proofs/prefix/jets.py",
    "proofs/prefix/field.py",
    "proofs/prefix/steps.py",
    "proofs/prefix/comparison.py",
    "proofs/prefix/sliding.py",
    "proofs/prefix/enclosure.py",
    "proofs/prefix/certificate.py",
    "proofs/start.py",
    "certificate/verdict.py",
)

#: sympy operations whose answer is a computer-algebra claim (not a construction).
CAS_OPERATIONS = frozenset({
    "limit", "integrate", "simplify", "nsimplify", "cancel", "together", "factor",
    "expand", "trigsimp", "powsimp", "radsimp", "ratsimp", "apart", "solve", "nullspace",
    "rref", "inv", "LUsolve", "series", "equals", "minimal_polynomial", "N", "evalf",
    "diff",
})

#: sympy assumption queries (attributes, not calls): each is an answer of the
#: assumptions system, a computer-algebra claim like any other.
CAS_QUERIES = frozenset({
    "is_positive", "is_negative", "is_nonnegative", "is_nonpositive", "is_zero",
    "is_nonzero", "is_real", "is_extended_real", "is_integer", "is_rational",
})


def _budgeted_functions(tree: ast.Module) -> set[str]:
    """Module functions whose body runs under cas_call.

    Those passed to ``cas_call`` (by name, or wrapped in ``functools.partial``),
    and, to a fixed point, private functions (a leading underscore) called only
    from such functions.
    """
    defs = {n.name: n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    passed = set()
    callers: dict[str, set[str]] = {name: set() for name in defs}
    for fname, fdef in [("<module>", tree), *defs.items()]:
        for node in ast.walk(fdef):
            if not isinstance(node, ast.Call):
                continue
            callee = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(
                node.func, "id", None)
            if callee == "cas_call" and node.args:
                first = node.args[0]
                if isinstance(first, ast.Call) and first.args:  # functools.partial(f, ...)
                    first = first.args[0]
                if isinstance(first, ast.Name) and first.id in defs:
                    passed.add(first.id)
            elif isinstance(node.func, ast.Name) and node.func.id in defs and fname != "<module>":
                callers[node.func.id].add(fname)
    budgeted = set(passed)
    changed = True
    while changed:
        changed = False
        for name, who in callers.items():
            if name not in budgeted and name.startswith("_") and who and who <= budgeted:
                budgeted.add(name)
                changed = True
    return budgeted


def _calls(path: Path):
    """(function qualname, operation, through cas_call) for each CAS operation used in a module."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    budgeted_defs = _budgeted_functions(tree)

    def op_name(node):
        if isinstance(node, ast.Attribute) and node.attr in CAS_OPERATIONS:
            return node.attr
        if isinstance(node, ast.Name) and node.id in CAS_OPERATIONS:
            return node.id
        return None

    def visit(node, scope, under_cas):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            scope = f"{scope}.{node.name}" if scope else node.name
            under_cas = under_cas or node.name in budgeted_defs
        if isinstance(node, ast.Call):
            fname = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(
                node.func, "id", None)
            if fname == "cas_call" and node.args:
                name = op_name(node.args[0])
                if name is None and isinstance(node.args[0], ast.Attribute):
                    # cas_call(M.nullspace, ...): a bound method
                    name = op_name(node.args[0])
                if name is not None:
                    found.add((scope or "<module>", name, True))
                for child in ast.iter_child_nodes(node):  # a lambda's body too
                    visit(child, scope, True)
                return
            name = op_name(node.func)
            if name is not None:
                found.add((scope or "<module>", name, under_cas))
        if (isinstance(node, ast.Attribute) and node.attr in CAS_QUERIES
                and isinstance(node.ctx, ast.Load)):
            found.add((scope or "<module>", node.attr, under_cas))
        for child in ast.iter_child_nodes(node):
            visit(child, scope, under_cas)

    visit(tree, "", False)
    return found


def _code_rows():
    rows = {}
    for rel in PROOF_MODULES:
        path = PACKAGE / rel
        # a listed module that moved would drop out of the check silently: list its new home
        assert path.exists(), f"PROOF_MODULES lists {rel}, which does not exist"
        for scope, op, budgeted in _calls(path):
            rows[(rel, scope, op)] = budgeted
    return rows


def _doc_rows():
    text = THEORY.read_text(encoding="utf-8")
    match = re.search(r"^## 14\. What a certificate rests on\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert match, "docs/theory.md has no section '## 14. What a certificate rests on'"
    section = match.group(1)
    table = re.search(r"<!-- cas-table -->\n(.*?)<!-- /cas-table -->", section, re.S)
    assert table, "section 14 has no <!-- cas-table --> ... <!-- /cas-table --> block"
    rows = {}
    for line in table.group(1).splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) < 4 or cells[0] in ("module", "") or set(cells[0]) <= {"-", ":"}:
            continue
        module, scope, ops, how = cells[:4]
        for op in (o.strip().strip("`") for o in ops.split(",")):
            rows[(module, scope, op)] = how
    return section, rows


def test_every_cas_call_on_a_proof_path_is_listed():
    code = _code_rows()
    _, doc = _doc_rows()
    missing = sorted(k for k in code if k not in doc)
    assert not missing, ("computer-algebra calls on a proof path not listed in docs/theory.md "
                         f"§14 (module, function, operation): {missing}")


def test_every_listed_cas_call_exists():
    code = _code_rows()
    _, doc = _doc_rows()
    stale = sorted(k for k in doc if k not in code)
    assert not stale, f"docs/theory.md §14 lists calls the code no longer makes: {stale}"


def test_cas_answers_run_under_the_budget():
    """A row that is not 'mechanical' is a CAS answer: it must go through cas_call."""
    code = _code_rows()
    _, doc = _doc_rows()
    def exempt(how: str) -> bool:
        how = how.lower()
        return "mechanical" in how or "not a proof step" in how

    unbudgeted = sorted(k for k, budgeted in code.items()
                        if not budgeted and not exempt(doc.get(k, "")))
    assert not unbudgeted, f"CAS calls a verdict depends on without a time budget: {unbudgeted}"


@pytest.mark.parametrize("word", ["sympy.limit", "float"])
def test_section_says_what_is_not_a_proof_step(word):
    section, _ = _doc_rows()
    assert word in section


def test_walker_sees_calls_it_must_see(tmp_path):
    """The walker itself: a direct call, a method call and a budgeted call are all found."""
    src = tmp_path / "m.py"
    src.write_text(
        "import sympy as sp\n"
        "def f(e, M):\n"
        "    a = sp.limit(e, 1, 2)\n"
        "    b = M.nullspace()\n"
        "    c = cas_call(sp.integrate, e, what='x')\n"
        "    d = cas_call(lambda: sp.limit(e, 1, 2).evalf(), what='y')\n"
        "    return a, b, c, d\n", encoding="utf-8")
    assert _calls(src) == {("f", "limit", False), ("f", "nullspace", False),
                           ("f", "integrate", True), ("f", "limit", True),
                           ("f", "evalf", True)}


def test_walker_follows_functions_run_under_the_budget(tmp_path):
    """A function passed to cas_call, and a private helper only it calls, are budgeted;
    a public helper (callable from anywhere) and an assumption query are seen too."""
    src = tmp_path / "m.py"
    src.write_text(
        "import functools\n"
        "import sympy as sp\n"
        "def _inner(M):\n"
        "    return M.nullspace()\n"
        "def public(e):\n"
        "    return sp.simplify(e)\n"
        "def _work(M, e):\n"
        "    return _inner(M), public(e), e.is_positive\n"
        "def entry(M, e):\n"
        "    return cas_call(functools.partial(_work, M), e, what='x')\n", encoding="utf-8")
    assert _calls(src) == {("_inner", "nullspace", True), ("public", "simplify", False),
                           ("_work", "is_positive", True)}

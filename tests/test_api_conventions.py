"""Conventions of the public API: ``__all__`` everywhere, documented parameters."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import bearingcert

MODULES = sorted(
    m.name for m in pkgutil.walk_packages(bearingcert.__path__, prefix="bearingcert.")
)


def _documented_parameters(doc: str) -> set[str]:
    match = re.search(r"^\s*Parameters\s*\n\s*-{3,}\s*\n(.*?)(?:^\s*\w[\w ]*\n\s*-{3,}\s*$|\Z)",
                      doc, re.S | re.M)
    if not match:
        return set()
    names = set()
    for line in match.group(1).splitlines():
        m = re.match(r"^\s{0,8}(\*{0,2}[A-Za-z_][\w]*(?:\s*,\s*\*{0,2}[A-Za-z_]\w*)*)\s*(?::|$)", line)
        if m and not line.startswith(" " * 9):
            for part in m.group(1).split(","):
                names.add(part.strip().lstrip("*"))
    return names


def _public_functions():
    seen = set()
    for name in MODULES:
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", []):
            obj = getattr(module, attr)
            targets = []
            if inspect.isfunction(obj) and obj.__module__ == module.__name__:
                targets.append((f"{name}.{attr}", obj))
            elif inspect.isclass(obj) and obj.__module__ == module.__name__:
                for meth_name, meth in vars(obj).items():
                    if meth_name.startswith("_") or not inspect.isfunction(meth):
                        continue
                    targets.append((f"{name}.{attr}.{meth_name}", meth))
            for qual, func in targets:
                if id(func) not in seen:
                    seen.add(id(func))
                    yield qual, func


@pytest.mark.parametrize("name", MODULES)
def test_module_has_all(name):
    module = importlib.import_module(name)
    assert hasattr(module, "__all__"), f"{name} has no __all__"
    for attr in module.__all__:
        assert hasattr(module, attr), f"{name}.__all__ names missing {attr}"


def test_public_functions_document_parameters():
    problems = []
    for qual, func in _public_functions():
        doc = inspect.getdoc(func) or ""
        if not doc:
            problems.append(f"{qual}: no docstring")
            continue
        params = [p for p in inspect.signature(func).parameters.values()
                  if p.name not in ("self", "cls")]
        if not params:
            continue
        documented = _documented_parameters(doc)
        missing = [p.name for p in params if p.name not in documented]
        if missing:
            problems.append(f"{qual}: parameters not documented: {', '.join(missing)}")
    assert not problems, "\n".join(problems)


def test_errors_subclass_builtins():
    from bearingcert import errors

    assert issubclass(errors.SpecError, ValueError)
    assert issubclass(errors.SpecError, errors.BearingCertError)
    assert issubclass(errors.IntegrationError, RuntimeError)
    assert issubclass(errors.NumericalApproximationWarning, UserWarning)


def test_py_typed_marker():
    from importlib import resources

    assert (resources.files("bearingcert") / "py.typed").is_file()


def _var_keyword_functions():
    """Every public function or class that takes ``**kwargs``."""
    out = []
    for qual, fn in _public_functions():
        try:
            params = inspect.signature(fn).parameters.values()
        except (TypeError, ValueError):
            continue
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
            out.append((qual, fn))
    return out


#: How to call each ``**kwargs`` function with a valid first argument.
_KWARGS_CALLS = {
    "bearingcert.simulation.integrate.simulate": lambda f, **kw: f(_square(), **kw),
    "bearingcert.simulation.integrate.Simulator": lambda f, **kw: f(_square(), **kw),
    "bearingcert.simulation.settings.resolve_settings": lambda f, **kw: f(_square(), **kw),
    "bearingcert.simulation.scipy_backend.simulate_scipy": lambda f, **kw: f(_square(), **kw),
    "bearingcert.certificate.certify.certify": lambda f, **kw: f(_square(), **kw),
    "bearingcert.implementation.sampled.simulate_sampled": lambda f, **kw: f(_square(), **kw),
}


def _square():
    from bearingcert.model import load_formation

    return load_formation("square")


def test_no_keyword_is_silently_ignored():
    """A misspelt keyword is an ArgumentError, never ignored (python-control's kwargs_test)."""
    from bearingcert.errors import ArgumentError

    found = {qual for qual, _ in _var_keyword_functions()}
    known = set(_KWARGS_CALLS) | {q for q in found if q.startswith("bearingcert.campaigns.")}
    assert found <= known, f"add these **kwargs functions to _KWARGS_CALLS: {found - known}"
    for qual, fn in _var_keyword_functions():
        call = _KWARGS_CALLS.get(qual)
        if call is None:
            continue
        with pytest.raises(ArgumentError, match="horizn"):
            call(fn, horizn=1.0)


def test_every_module_imports_first():
    """Each module imports on its own in a fresh interpreter (an import cycle shows only
    when its module is the first one imported, which in-process tests never see)."""
    import subprocess
    import sys

    script = ("import importlib, subprocess, sys\n"
              "mods = sys.argv[1:]\n"
              "procs = [(m, subprocess.Popen([sys.executable, '-c', f'import {m}'],\n"
              "          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))\n"
              "         for m in mods]\n"
              "bad = [(m, p.communicate()[1].strip().splitlines()[-1:]) for m, p in procs]\n"
              "print([b for b in bad if b[1]])\n")
    packages = [m for m in MODULES if importlib.util.find_spec(m).submodule_search_locations]
    leaves = [m for m in MODULES if m.startswith("bearingcert.symbolic.")]
    out = subprocess.run([sys.executable, "-c", script, *packages, *leaves],
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", out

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

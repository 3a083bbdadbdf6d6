"""Lazily re-exported names (PEP 562): a package's ``__getattr__`` and ``__dir__`` that import
a name's module on its first use, so that importing the package, or one of its subpackages,
loads none of them (``bearingcert``, ``bearingcert.campaigns``)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, table: Mapping[str, str], namespace: dict[str, Any],
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's module-level ``__getattr__`` and ``__dir__`` for its lazy names.

    Parameters
    ----------
    package : str
        The package's name (``__name__``).
    table : mapping of str to str
        Each lazy name's module (a name that is the module itself, ``package.name``, is
        the module).
    namespace : dict
        The package's ``globals()``: a name imported once is kept there.

    Returns
    -------
    __getattr__, __dir__ : callable

    Examples
    --------
    >>> ns = {}
    >>> get, names = lazy_exports("pkg", {"dumps": "json"}, ns)
    >>> get("dumps").__module__, "dumps" in ns, names()
    ('json', True, ['dumps'])
    """

    def __getattr__(name: str) -> Any:
        """Import the lazily re-exported names on first use (PEP 562)."""
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        imported = importlib.import_module(module)
        value = imported if module == f"{package}.{name}" else getattr(imported, name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        """List the module's names, the lazy ones included."""
        return sorted(set(namespace) | set(table))

    return __getattr__, __dir__

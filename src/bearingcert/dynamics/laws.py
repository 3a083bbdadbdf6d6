"""Control laws: one object per law, one registry, one file to add a law.

A :class:`ControlLaw` says what each follower applies along each of its
sensing edges, as a function of the bearing error ``xi_ij = z_ij - z*_ij``,
the gains ``a, b``, the bound ``psitilde(t)`` and the regularisation
``eps``; the scatter to the robots (the tail of edge ``(i, j)`` gets
``+term``, the head ``-term``, leaders nothing) is common to every law and
lives in the closed loop. A law carries both back ends — the CasADi term the
simulator integrates and the NumPy term of the SciPy cross-check — and says
whether the invariant-ball certificate covers it and whether the paper's
conditions (8)/(18) are about it.

Built in:

``compensated``
    Law (3): ``a xi + b psitilde(t)^2 xi / ||xi||^2``, simulated as
    ``a xi + b psitilde^2 xi / (||xi||^2 + eps)`` (``eps = 0`` is the exact law,
    with ``Psi(0) = 0``). Covered by the certificates.
``plain``
    The bearing-only law without compensation, ``a xi`` (``b = 0``). Covered
    by the compensation-free certificate; the paper's conditions are not about it.

A new law is a subclass registered with :func:`register_law`; the spec's
``simulation.law`` and every ``law=`` argument accept any registered name.

Examples
--------
>>> sorted(LAWS)
['compensated', 'plain']
>>> get_law("plain").paper_conditions
False
>>> xi = np.array([[0.1, 0.0]])
>>> get_law("compensated").numpy_term(xi, a=1.0, b=1.0, psitilde=1.0, eps=0.0)
array([[10.1,  0. ]])
"""

from __future__ import annotations

import abc
import difflib
from collections.abc import Sequence
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from bearingcert.errors import ArgumentError
from bearingcert.types import FloatArray

__all__ = [
    "ControlLaw",
    "CompensatedLaw",
    "PlainLaw",
    "LAWS",
    "register_law",
    "get_law",
    "law_label",
    "law_names",
    "law_uses_eps",
    "LAW_ENTRY_POINTS",
    "BUILTIN_LAWS",
    "load_law_plugins",
    "user_laws",
    "ensure_laws",
]


class ControlLaw(abc.ABC):
    """A control law of the form ``u_i = sum_{j in N_i} term(xi_ij)``.

    Subclasses set :attr:`name`, :attr:`title`, :attr:`certifiable` and
    implement the hooks ``_casadi_term(xi, a, b, psitilde, eps)`` and
    ``_numpy_term(xi, a, b, psitilde, eps)`` (the same formula in both back
    ends; a test holds them against each other), optionally ``_describe(eps)``.

    Attributes
    ----------
    name : str
        The registered name (``simulation.law`` in a spec).
    title : str
        One line for reports.
    certifiable : bool
        True when the compensation-free invariant-ball certificate
        (:mod:`bearingcert.proofs.ball`) covers the law: its term is
        ``a xi + phi xi`` with ``phi >= 0``.
    paper_conditions : bool
        True when the paper's conditions (8)/(18) and their corrected forms
        are about this law (law (3)).
    uses_b : bool
        False when the law ignores the gain ``b`` (reported as ``b = 0``).
    label : str
        A short name for tables and legends (default: :attr:`name`).
    compared_with : str
        The registered law the reports draw beside this one, from the same start.
    uses_eps : bool
        True when the regularisation ``eps`` enters the law (figures then mark
        the scale ``sqrt(eps)``).
    pattern_certifiable : bool
        True when the sliding-pattern certificate (:mod:`bearingcert.proofs.pattern`)
        covers the law: its term is exactly ``a xi + b psitilde^2 xi / (||xi||^2 + eps)``.
    runtime_gains : bool
        True when ``_casadi_term`` accepts ``a`` (and, when it is not 0, ``b``) as CasADi
        symbols: the simulated closed loop then takes the gains as runtime parameters
        (one build per formation for any number of gain points,
        :class:`~bearingcert.simulation.Simulator`). False (the default for a
        registered law) builds the closed loop with the gains as constants.
    """

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    label: ClassVar[str] = ""
    compared_with: ClassVar[str] = "plain"
    uses_eps: ClassVar[bool] = True
    certifiable: ClassVar[bool] = False
    pattern_certifiable: ClassVar[bool] = False
    paper_conditions: ClassVar[bool] = False
    uses_b: ClassVar[bool] = True
    runtime_gains: ClassVar[bool] = False

    def effective_gains(self, a: float, b: float) -> tuple[float, float]:
        """The gains the law actually uses.

        Parameters
        ----------
        a, b : float
            The spec's gains.

        Returns
        -------
        tuple of float
            ``(a, b)``, with ``b = 0`` for a law that ignores it.
        """
        return (float(a), float(b) if self.uses_b else 0.0)

    def casadi_term(self, xi: Any, *, a: float, b: float, psitilde: Any, eps: float) -> Any:
        """The per-edge term as a CasADi expression.

        Parameters
        ----------
        xi : casadi.SX, shape (p, m)
            Bearing errors, one column per edge.
        a, b : float
            The effective gains.
        psitilde : casadi.SX
            ``psitilde(t)`` (scalar).
        eps : float
            The regularisation.

        Returns
        -------
        casadi.SX, shape (p, m)
        """
        return self._casadi_term(xi, a, b, psitilde, eps)

    def numpy_term(self, xi: FloatArray, *, a: float, b: float, psitilde: float,
                   eps: float) -> FloatArray:
        """The per-edge term in NumPy (the SciPy cross-check).

        Parameters
        ----------
        xi : ndarray, shape (m, p)
            Bearing errors, one row per edge.
        a, b : float
            The effective gains.
        psitilde : float
            ``psitilde(t)``.
        eps : float
            The regularisation.

        Returns
        -------
        ndarray, shape (m, p)
        """
        return self._numpy_term(xi, a, b, psitilde, eps)

    def describe(self, eps: float) -> str:
        """What is simulated, in words (for reports).

        Parameters
        ----------
        eps : float
            The regularisation.

        Returns
        -------
        str
        """
        return self._describe(eps)

    # the hooks a law implements (positional: xi, a, b, psitilde, eps) ---------------
    @abc.abstractmethod
    def _casadi_term(self, xi: Any, a: float, b: float, psitilde: Any, eps: float) -> Any:
        """The per-edge term in CasADi (a subclass defines it)."""

    @abc.abstractmethod
    def _numpy_term(self, xi: FloatArray, a: float, b: float, psitilde: float,
                    eps: float) -> FloatArray:
        """The per-edge term in NumPy (a subclass defines it)."""

    def _describe(self, eps: float) -> str:
        return self.title

    def __repr__(self) -> str:
        return f"<ControlLaw {self.name!r}>"


class CompensatedLaw(ControlLaw):
    """Law (3) of the paper, ``a xi + b psitilde^2 xi / ||xi||^2``, regularised by ``eps``."""

    name = "compensated"
    title = "law (3): a xi + b psitilde(t)^2 xi / ||xi||^2"
    label = "law (3)"
    certifiable = True
    pattern_certifiable = True
    paper_conditions = True
    runtime_gains = True

    def _casadi_term(self, xi: Any, a: Any, b: Any, psitilde: Any, eps: float) -> Any:
        term = a * xi
        if isinstance(b, float) and b == 0.0:  # b may be a symbol (runtime gains)
            return term
        p = xi.shape[0]
        n2 = ca.repmat(ca.sum1(xi * xi), p, 1)
        if eps > 0.0:
            comp = xi / (n2 + eps)
        else:  # the paper's law: Psi(0) = 0
            comp = ca.if_else(n2 > 0, xi / ca.if_else(n2 > 0, n2, 1), 0)
        return term + (b * psitilde**2) * comp

    def _numpy_term(self, xi: FloatArray, a: float, b: float, psitilde: float,
                    eps: float) -> FloatArray:
        term = a * xi
        if b == 0.0:
            return term
        n2 = (xi * xi).sum(axis=1, keepdims=True)
        if eps > 0:
            comp = xi / (n2 + eps)
        else:
            comp = np.divide(xi, n2, out=np.zeros_like(xi), where=n2 > 0)
        return term + b * psitilde**2 * comp

    def _describe(self, eps: float) -> str:
        if eps > 0:
            return (f"law (3) regularised: a xi + b psitilde(t)^2 xi / (||xi||^2 + eps), "
                    f"eps = {eps:g}")
        return "law (3) exactly: a xi + b psitilde(t)^2 xi / ||xi||^2 (Psi(0) = 0)"


class PlainLaw(ControlLaw):
    """The bearing-only law without compensation, ``a xi`` (``b = 0``)."""

    name = "plain"
    title = "plain bearing law: a xi (no compensation, b = 0)"
    label = "plain bearing law"
    compared_with = "compensated"
    certifiable = True
    uses_b = False
    uses_eps = False
    runtime_gains = True

    def _casadi_term(self, xi: Any, a: float, b: float, psitilde: Any, eps: float) -> Any:
        return a * xi

    def _numpy_term(self, xi: FloatArray, a: float, b: float, psitilde: float,
                    eps: float) -> FloatArray:
        return a * xi


#: The registry: name -> law object.
LAWS: dict[str, ControlLaw] = {}


def register_law(law: ControlLaw, *, replace: bool = False) -> ControlLaw:
    """Add a control law to the registry.

    Parameters
    ----------
    law : ControlLaw
        An instance of a :class:`ControlLaw` subclass with a non-empty ``name``.
    replace : bool
        Allow replacing a registered law of the same name.

    Returns
    -------
    ControlLaw
        ``law`` (so the call can decorate an instantiation).

    Raises
    ------
    ArgumentError
        For a law without a name, or a name already taken.
    """
    if not isinstance(law, ControlLaw) or not law.name:
        raise ArgumentError("a law must be a ControlLaw instance with a name")
    if law.name in LAWS and not replace:
        raise ArgumentError(f"a law named {law.name!r} is already registered")
    LAWS[law.name] = law
    return law


def law_names() -> tuple[str, ...]:
    """The registered laws' names.

    Returns
    -------
    tuple of str
    """
    return tuple(LAWS)


def _registered(law: str | ControlLaw) -> ControlLaw | None:
    return law if isinstance(law, ControlLaw) else LAWS.get(str(law))


def law_label(law: str | ControlLaw) -> str:
    """The short label of a law for tables and legends; an unregistered name as it is.

    Parameters
    ----------
    law : str or ControlLaw
        A law or the name recorded in a certificate.

    Returns
    -------
    str

    Examples
    --------
    >>> law_label("compensated"), law_label("plain"), law_label("mine")
    ('law (3)', 'plain bearing law', 'mine')
    """
    found = _registered(law)
    return str(law) if found is None else (found.label or found.name)


def law_uses_eps(law: str | ControlLaw) -> bool:
    """Whether ``eps`` enters a law (True for an unregistered name: it may).

    Parameters
    ----------
    law : str or ControlLaw
        A law or the name recorded in a certificate.

    Returns
    -------
    bool
    """
    found = _registered(law)
    return True if found is None else bool(found.uses_eps)


def get_law(law: str | ControlLaw) -> ControlLaw:
    """Look a law up by name (a law object is returned as it is).

    Parameters
    ----------
    law : str or ControlLaw
        A registered name or a law.

    Returns
    -------
    ControlLaw

    Raises
    ------
    ArgumentError
        For an unknown name (with the nearest registered names).

    Examples
    --------
    >>> get_law("compensated").name
    'compensated'
    >>> get_law("compensatd")
    Traceback (most recent call last):
    ...
    bearingcert.errors.ArgumentError: unknown law 'compensatd' (did you mean 'compensated'?; registered: compensated, plain)
    """
    if isinstance(law, ControlLaw):
        return law
    found = LAWS.get(str(law))
    if found is None and load_law_plugins():
        found = LAWS.get(str(law))
    if found is None:
        near = difflib.get_close_matches(str(law), LAWS, n=1)
        hint = f"did you mean {near[0]!r}?; " if near else ""
        raise ArgumentError(f"unknown law {law!r} ({hint}registered: {', '.join(LAWS)})")
    return found


#: The entry-point group of installed law plugins (a ``ControlLaw`` instance per entry).
LAW_ENTRY_POINTS = "bearingcert.laws"


def load_law_plugins() -> tuple[str, ...]:
    """Register the laws that installed packages declare under :data:`LAW_ENTRY_POINTS`.

    A package adds ``[project.entry-points."bearingcert.laws"] mylaw = "pkg.mod:MY_LAW"``; the
    names are loaded once per process (Dask workers load them as well). A name already
    registered is left as it is.

    Returns
    -------
    tuple of str
        The names registered by this call.
    """
    from importlib.metadata import entry_points

    added = []
    for ep in entry_points(group=LAW_ENTRY_POINTS):
        if ep.name in LAWS:
            continue
        obj = ep.load()
        law = obj() if isinstance(obj, type) else obj
        if isinstance(law, ControlLaw) and law.name and law.name not in LAWS:
            LAWS[law.name] = law
            added.append(law.name)
    return tuple(added)


def user_laws() -> tuple[ControlLaw, ...]:
    """The laws registered in this process beyond the built-in ones.

    A campaign ships them with every batch to its Dask workers (spawned processes that never
    ran the script or test module that registered them).

    Returns
    -------
    tuple of ControlLaw

    Examples
    --------
    >>> all(law.name not in BUILTIN_LAWS for law in user_laws())
    True
    """
    return tuple(law for name, law in LAWS.items() if name not in BUILTIN_LAWS)


def ensure_laws(laws: Sequence[ControlLaw]) -> None:
    """Register laws shipped from another process (a campaign's client), replacing none.

    Parameters
    ----------
    laws : sequence of ControlLaw
        The laws (:func:`user_laws` of the client).
    """
    for law in laws:
        if law.name not in LAWS:
            register_law(law)


register_law(CompensatedLaw())
register_law(PlainLaw())
#: The laws bearingcert itself registers.
BUILTIN_LAWS = frozenset(LAWS)

"""The report's section registry: what a section builder receives, and the order they run in.

A section is one module of :mod:`bearingcert.reports.sections` with a ``build(ctx)`` that returns
a :class:`~bearingcert.reports.content.Section` (or None when it does not apply). Adding a
section is adding its module and its name to :data:`ORDER`; the methods table is filled as the
sections are built, so the order matters.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from bearingcert.reports.content import Section, _Methods

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["Context", "ORDER"]

#: The sections, in report order (module names of :mod:`bearingcert.reports.sections`).
ORDER: tuple[str, ...] = (
    "verdict", "spec", "rigidity", "proof", "gains", "trajectories", "prefix", "errors",
    "bearing_errors", "inputs", "assumptions", "comparison", "implementation", "integrator",
    "methods", "reproducibility",
)


@dataclass
class Context:
    """What every section builder receives.

    Attributes
    ----------
    certificate : Certificate
        The certificate.
    have : set of str
        The keys of the figures available (a section lists only those).
    methods : _Methods
        The methods table, filled as the sections are built.
    """

    certificate: Certificate
    have: set[str] = field(default_factory=set)
    methods: _Methods = field(default_factory=_Methods)

    def only_available(self, sec: Section) -> Section:
        """The section with only the figures that are available.

        Parameters
        ----------
        sec : Section
            A section.

        Returns
        -------
        Section
        """
        return Section(sec.key, sec.title, sec.paragraphs, sec.tables,
                       tuple(k for k in sec.figures if k in self.have))

    def figures(self, keys: Sequence[str]) -> tuple[str, ...]:
        """The available ones of ``keys``, in order.

        Parameters
        ----------
        keys : sequence of str
            Figure keys.

        Returns
        -------
        tuple of str
        """
        return tuple(k for k in keys if k in self.have)

"""A validated formation: the spec resolved to arrays and sympy expressions.

Robots are reordered leaders first (as in the paper: ``n_l`` leaders, then
``n_f`` followers), keeping the spec's order within each group; ``ids``
maps internal indices back to the spec's ids. Edges keep the spec's
orientation ``i -> j``.

The package: :mod:`~bearingcert.model.formation.resolved` (:class:`Formation` and
its parts), :mod:`~bearingcert.model.formation.values` (the coordinates' floats,
exact values and enclosures), :mod:`~bearingcert.model.formation.claims` (the
claims checked at ``t = 0``), :mod:`~bearingcert.model.formation.build`
(:func:`build_formation`) and :mod:`~bearingcert.model.formation.displacement`
(the moving leaders' checked displacement).
"""

from __future__ import annotations

from bearingcert.model.formation.build import build_formation, parameter_values
from bearingcert.model.formation.claims import check_campaign, check_initial_claims
from bearingcert.model.formation.displacement import checked_integrals, leader_displacement
from bearingcert.model.formation.resolved import (
    EXACT_ID_LIMIT,
    DynamicsClass,
    DynamicsGroups,
    Formation,
    StartEnclosure,
)

__all__ = ["DynamicsClass", "DynamicsGroups", "Formation", "StartEnclosure", "build_formation",
           "leader_displacement", "checked_integrals", "check_initial_claims",
           "parameter_values", "check_campaign",
           "EXACT_ID_LIMIT"]

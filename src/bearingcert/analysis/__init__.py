"""Analysis of a formation: graph primitives, rigidity, gains, assumptions."""

from __future__ import annotations

from bearingcert.analysis.gains import (
    AdmissibleRegion,
    GainDesign,
    GainReport,
    admissible_region,
    analyze_gains,
    design_gains,
)
from bearingcert.analysis.graph import (
    bearings,
    edge_lengths,
    edge_vectors,
    formation_scale,
    incidence_matrix,
)
from bearingcert.analysis.intervals import BoundCheck, SupNormBound, sup_norm, verify_psi_bound

__all__ = [
    "AdmissibleRegion",
    "BoundCheck",
    "GainDesign",
    "GainReport",
    "SupNormBound",
    "admissible_region",
    "analyze_gains",
    "design_gains",
    "sup_norm",
    "verify_psi_bound",
    "bearings",
    "edge_lengths",
    "edge_vectors",
    "formation_scale",
    "incidence_matrix",
]

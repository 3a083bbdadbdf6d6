"""Analysis of a formation: graph primitives, rigidity, gains, assumptions."""

from __future__ import annotations

from bearingcert.analysis.graph import (
    bearings,
    edge_lengths,
    edge_vectors,
    formation_scale,
    incidence_matrix,
)

__all__ = [
    "bearings",
    "edge_lengths",
    "edge_vectors",
    "formation_scale",
    "incidence_matrix",
]

"""Analysis of a formation: graph primitives, rigidity, gains, assumptions."""

from __future__ import annotations

from bearingcert.analysis.assumptions import TrajectoryReport, analyze_trajectory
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
from bearingcert.analysis.laplacian import (
    bearing_laplacian,
    bearing_rigidity_matrix,
    follower_block,
    formation_follower_block,
)
from bearingcert.analysis.rigidity import (
    RigidityReport,
    analyze_rigidity,
    lambda_min,
    rigidity_from_graph,
)
from bearingcert.analysis.verified import LowerBound, lower_bound_lambda_min

__all__ = [
    "TrajectoryReport",
    "analyze_trajectory",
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
    "bearing_laplacian",
    "bearing_rigidity_matrix",
    "follower_block",
    "formation_follower_block",
    "RigidityReport",
    "analyze_rigidity",
    "lambda_min",
    "rigidity_from_graph",
    "LowerBound",
    "lower_bound_lambda_min",
]

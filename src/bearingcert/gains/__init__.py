"""Gains: the a-priori (invariant-ball) certificate, conditions (8) and (18), the admissible
region and recommended gains."""

from __future__ import annotations

from bearingcert.gains.analyze import analyze_gains
from bearingcert.gains.apriori import (
    AprioriCertificate,
    BallEdgeData,
    CertifiedRadius,
    ConditionAtRadius,
    apriori_certificate,
    ball_edge_data,
    certified_radius,
    check_condition,
    kappa_apriori,
    minimal_ball_radius,
    rate_apriori,
    set_radius,
)
from bearingcert.gains.conditions import (
    convergence_rate,
    envelope,
    kappa_threshold,
    ultimate_bound_radius,
)
from bearingcert.gains.design import (
    OBJECTIVES,
    GainDesign,
    design_gains,
)
from bearingcert.gains.region import (
    DEFAULT_GAIN_LIMITS,
    AdmissibleRegion,
    admissible_region,
)
from bearingcert.gains.report import GainReport

__all__ = [
    "AprioriCertificate",
    "BallEdgeData",
    "CertifiedRadius",
    "ConditionAtRadius",
    "apriori_certificate",
    "ball_edge_data",
    "certified_radius",
    "check_condition",
    "kappa_apriori",
    "minimal_ball_radius",
    "rate_apriori",
    "set_radius",
    "kappa_threshold",
    "convergence_rate",
    "envelope",
    "ultimate_bound_radius",
    "DEFAULT_GAIN_LIMITS",
    "AdmissibleRegion",
    "admissible_region",
    "OBJECTIVES",
    "GainDesign",
    "design_gains",
    "GainReport",
    "analyze_gains",
]

"""Gains: conditions (8) and (18), the admissible region and recommended gains."""

from __future__ import annotations

from bearingcert.gains.analyze import (
    GainReport,
    analyze_gains,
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

__all__ = [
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

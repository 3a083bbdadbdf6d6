"""bearingcert: design and certify bearing-only formation controllers.

The data flow: a spec (:mod:`bearingcert.spec`) is analysed
(:mod:`bearingcert.analysis`: rigidity, gains, assumptions), simulated
(:mod:`bearingcert.simulation`) and certified (:mod:`bearingcert.certificate`).
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from bearingcert.errors import (
    BearingCertError,
    ExpressionError,
    InconclusiveError,
    IntegrationError,
    NumericalApproximationWarning,
    RegularizationWarning,
    SolverError,
    SpecError,
    SpecFileError,
)
from bearingcert.spec import (
    Formation,
    FormationSpec,
    load_formation,
    loads_formation,
    parse_expression,
    shipped_formations,
    spec_json_schema,
)

try:
    __version__ = version("bearingcert")
except PackageNotFoundError:  # pragma: no cover - source tree without install
    __version__ = "0.0.0+unknown"

__all__ = [
    "__version__",
    "BearingCertError",
    "ExpressionError",
    "InconclusiveError",
    "IntegrationError",
    "NumericalApproximationWarning",
    "RegularizationWarning",
    "SolverError",
    "SpecError",
    "SpecFileError",
    "Formation",
    "FormationSpec",
    "load_formation",
    "loads_formation",
    "parse_expression",
    "shipped_formations",
    "spec_json_schema",
]

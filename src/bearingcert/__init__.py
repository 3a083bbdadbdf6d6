"""bearingcert: design and certify bearing-only formation controllers.

The data flow: a spec (:mod:`bearingcert.model`) is analysed for rigidity
(:mod:`bearingcert.rigidity`) and gains (:mod:`bearingcert.gains`), simulated
under a control law (:mod:`bearingcert.dynamics`, :mod:`bearingcert.simulation`),
checked along the trajectory (:mod:`bearingcert.checks`), certified
(:mod:`bearingcert.certificate`) and reported (:mod:`bearingcert.reports`).
See ``docs/architecture.md``.
"""

from importlib.metadata import PackageNotFoundError as _PackageNotFoundError, version as _version

from bearingcert.errors import (
    ArgumentError,
    BearingCertError,
    ExpressionError,
    IntegrationError,
    NumericalApproximationWarning,
    SolverError,
    SpecError,
    SpecFileError,
)
from bearingcert.lazy import lazy_exports as _lazy_exports

#: Public names re-exported lazily from the spec, analysis, simulation, certificate
#: and design layers (importing them pulls in sympy, SciPy, pydantic, cvxpy, CasADi
#: or matplotlib, so the command line and ``import bearingcert`` stay fast).
_LAZY = {
    "Formation": "bearingcert.model",
    "FormationSpec": "bearingcert.model",
    "load_formation": "bearingcert.model",
    "as_formation": "bearingcert.model",
    "loads_formation": "bearingcert.model",
    "parse_expression": "bearingcert.model",
    "shipped_formations": "bearingcert.model",
    "spec_json_schema": "bearingcert.model",
    "analyze_rigidity": "bearingcert.rigidity.analyze",
    "RigidityReport": "bearingcert.rigidity.analyze",
    "rigidity_from_graph": "bearingcert.rigidity.analyze",
    "analyze_gains": "bearingcert.gains.analyze",
    "GainReport": "bearingcert.gains.report",
    "analyze_trajectory": "bearingcert.checks.trajectory",
    "simulate": "bearingcert.simulation.integrate",
    "Simulator": "bearingcert.simulation.integrate",
    "SimulationSettings": "bearingcert.simulation.settings",
    "register_law": "bearingcert.dynamics.laws",
    "ControlLaw": "bearingcert.dynamics.laws",
    "Trajectory": "bearingcert.simulation.trajectory",
    "certify": "bearingcert.certificate.certify",
    "Certificate": "bearingcert.certificate.model",
    "write_report": "bearingcert.reports.writer",
    "plot": "bearingcert.plot",
    "animate": "bearingcert.reports.animation",
    "design_topology": "bearingcert.design.topology",
    "select_leaders": "bearingcert.design.leaders",
    "LeaderSelection": "bearingcert.design.leaders",
    "generate_spec": "bearingcert.design.generators",
    "campaign": "bearingcert.campaigns.api",
    "CampaignResult": "bearingcert.campaigns.result",
    "simulate_sampled": "bearingcert.implementation.sampled",
    "SampledSimulator": "bearingcert.implementation.sampled",
    "SampledRun": "bearingcert.implementation.sampled",
}


__getattr__, __dir__ = _lazy_exports(__name__, _LAZY, globals())


try:
    __version__ = _version("bearingcert")
except _PackageNotFoundError:  # pragma: no cover - source tree without install
    __version__ = "0.0.0+unknown"

__all__ = [
    "__version__",
    "ArgumentError",
    "BearingCertError",
    "ExpressionError",
    "IntegrationError",
    "NumericalApproximationWarning",
    "SolverError",
    "SpecError",
    "SpecFileError",
    *_LAZY,
]

"""The certificate: one verdict with its evidence, decided on typed results.

:func:`certify` runs rigidity, the a-priori proof, the paper's conditions,
the simulation and the trajectory checks on a formation and returns a
:class:`Certificate` with one verdict — ``certified``, ``empirical``,
``failed`` or ``inconclusive`` — and every check's role, method, tolerance and
settings. The reports are written by :mod:`bearingcert.reports`.
"""

from __future__ import annotations

from bearingcert.certificate.certify import certify
from bearingcert.certificate.model import (
    Certificate,
    CertifySettings,
    SimulationRecord,
    environment_versions,
    spec_summary,
    strip_timings,
)
from bearingcert.certificate.checks import Check
from bearingcert.certificate.promise import Corroboration
from bearingcert.certificate.verdict import decide_verdict
from bearingcert.proofs.start import ProofReport, prove_start

__all__ = [
    "Certificate",
    "CertifySettings",
    "Check",
    "Corroboration",
    "ProofReport",
    "SimulationRecord",
    "certify",
    "decide_verdict",
    "environment_versions",
    "prove_start",
    "spec_summary",
    "strip_timings",
]

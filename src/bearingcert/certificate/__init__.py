"""The certificate: one verdict with its evidence, decided on typed results.

:func:`certify` runs rigidity, gains, the simulation and the trajectory
checks on a formation and returns a :class:`Certificate` with one verdict —
``certified``, ``empirical``, ``failed`` or ``inconclusive`` — and every
check's method, tolerance and settings. The reports are written by
:mod:`bearingcert.reports`.
"""

from __future__ import annotations

from bearingcert.certificate.certify import (
    Certificate,
    CertifySettings,
    Check,
    certify,
    decide_verdict,
    environment_versions,
    regularization_floor,
)

__all__ = [
    "Certificate",
    "CertifySettings",
    "Check",
    "certify",
    "decide_verdict",
    "environment_versions",
    "regularization_floor",
]

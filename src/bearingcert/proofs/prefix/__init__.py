"""The validated transient: an enclosure of ``[0, T]``, then a ball certificate (issue 20).

* :mod:`~bearingcert.proofs.prefix.jets` — ball arithmetic and jets for spec expressions;
* :mod:`~bearingcert.proofs.prefix.field` — the closed loop in floats and in balls;
* :mod:`~bearingcert.proofs.prefix.steps` — the pieces every validated step shares;
* :mod:`~bearingcert.proofs.prefix.comparison` — a sliding edge's scalar nonlinear comparison;
* :mod:`~bearingcert.proofs.prefix.sliding` — the sliding-aware step (docs/theory.md 16.5);
* :mod:`~bearingcert.proofs.prefix.enclosure` — the validated integrator.
"""

from bearingcert.proofs.prefix.enclosure import PREFIX_METHOD, PrefixEnclosure, enclose_transient
from bearingcert.proofs.prefix.field import ClosedLoopField, closed_loop_field

__all__ = ["PREFIX_METHOD", "PrefixEnclosure", "enclose_transient", "ClosedLoopField",
           "closed_loop_field"]

"""The proofs a ``certified`` verdict rests on, in one package (docs/theory.md section 14).

- :mod:`~bearingcert.proofs.ball`: the compensation-free invariant ball (section 9b),
  exact rational arithmetic on proven enclosures.
- :mod:`~bearingcert.proofs.pattern`: the sliding-pattern certificate (section 15), law (3)
  with its compensation, sound while bearing errors slide.
- :mod:`~bearingcert.proofs.alltime`: Assumption 1 on a ball for all ``t >= 0``
  (interval branch and bound on compactified time, :mod:`~bearingcert.proofs.forms`);
- :mod:`~bearingcert.proofs.sups`: sups over ``[0, inf)`` and verified tail majorants.
- :mod:`~bearingcert.proofs.quadrature`: the leaders' displacement by validated
  quadrature where no checked closed form exists.
- :mod:`~bearingcert.proofs.start`: ``prove_start``, every part of the proof for the
  spec's start assembled into a ``ProofReport``.

The certificate still to come (the validated prefix of a far start) belongs here too.
"""

from bearingcert.proofs.alltime import AllTimeBound, verify_psi_bound_all_time

from bearingcert.proofs.forms import SimplificationDisagrees, proof_budget

from bearingcert.proofs.sups import AllTimeSupNorm, sup_norm_all_time, vanishing_majorant
from bearingcert.proofs.ball import (
    BALL_METHOD,
    BallCertificate,
    compensation_free_certificate,
    minimal_gain,
    start_error_bounds,
)
from bearingcert.proofs.pattern import (
    PATTERN_METHOD,
    PatternCertificate,
    PatternData,
    pattern_certificate,
    pattern_data,
)
from bearingcert.proofs.quadrature import displacement_enclosure, verify_on_time_slabs
from bearingcert.proofs.start import (
    InputBound,
    LimitCheck,
    ProofReport,
    input_bound,
    prove_start,
    vanishes_at_infinity,
)

__all__ = [
    "AllTimeBound",
    "AllTimeSupNorm",
    "SimplificationDisagrees",
    "proof_budget",
    "sup_norm_all_time",
    "vanishing_majorant",
    "verify_psi_bound_all_time",
    "BALL_METHOD",
    "BallCertificate",
    "compensation_free_certificate",
    "minimal_gain",
    "start_error_bounds",
    "PATTERN_METHOD",
    "PatternCertificate",
    "PatternData",
    "pattern_certificate",
    "pattern_data",
    "displacement_enclosure",
    "verify_on_time_slabs",
    "InputBound",
    "LimitCheck",
    "ProofReport",
    "input_bound",
    "prove_start",
    "vanishes_at_infinity",
]

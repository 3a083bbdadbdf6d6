"""Sympy expressions: parsed from a spec's text (:mod:`~bearingcert.symbolic.expressions`),
evaluated by one walker each per back end: NumPy, CasADi, intervals."""

from __future__ import annotations

from bearingcert.symbolic.backends import (
    CASADI_OPS,
    NUMPY_OPS,
    compile_expression,
    sympy_to_backend,
)
from bearingcert.symbolic.intervals import (
    INTERVAL_METHOD,
    SAMPLING_METHOD,
    BoundCheck,
    IntervalUnsupported,
    SupNormBound,
    compile_interval,
    enclose,
    sup_norm,
    verify_psi_bound,
)

__all__ = [
    "CASADI_OPS",
    "NUMPY_OPS",
    "sympy_to_backend",
    "compile_expression",
    "BoundCheck",
    "SupNormBound",
    "IntervalUnsupported",
    "compile_interval",
    "enclose",
    "verify_psi_bound",
    "sup_norm",
    "INTERVAL_METHOD",
    "SAMPLING_METHOD",
]

"""Directed rounding of exact values to floats, and rational square-root bounds.

The one home of the helpers every proof uses to hand an exact value
(``fractions.Fraction``, ``int`` or an mpmath ``mpf``) to float code without
losing what it proves: :func:`float_down` is never above the value,
:func:`float_up` never below, and neither raises on a value beyond the float
range (``1e400`` rounds up to ``inf`` and down to the largest float).

Examples
--------
>>> from fractions import Fraction
>>> float_down(Fraction(1, 10)) < 0.1 == float_up(Fraction(1, 10))
True
>>> float_up(Fraction(10) ** 400), float_down(Fraction(10) ** 400) == FLOAT_MAX_VALUE
(inf, True)
>>> sqrt_down(Fraction(2)) ** 2 <= 2 <= sqrt_up(Fraction(2)) ** 2
True
>>> from mpmath import mp
>>> float_down(-mp.mpf(2) ** -1100), float_up(-mp.mpf(2) ** -1100), float_up(mp.mpf("-0.5"))
(-5e-324, -0.0, -0.5)
>>> huge = mp.mpf(2) ** (10**12)        # its exact value would not fit in memory
>>> float_up(huge), float_down(huge) == FLOAT_MAX_VALUE, float_up(1 / huge), float_down(-1 / huge)
(inf, True, 5e-324, -5e-324)
"""

from __future__ import annotations

import math
import sys
from fractions import Fraction
from typing import Any

from mpmath import mp

__all__ = ["FLOAT_MAX_VALUE", "SQRT_BITS", "float_down", "float_up", "sqrt_down", "sqrt_up",
           "sqrt_up_relative"]

#: The largest float.
FLOAT_MAX_VALUE = sys.float_info.max
_FLOAT_MAX = Fraction(FLOAT_MAX_VALUE)
#: Bits of the rational square-root bounds (outward rounded): far below float resolution.
SQRT_BITS = 80


#: Binary magnitudes beyond which an mpf is rounded without building its exact value
#: (``2**exp`` of an mpf like ``exp(cosh(2^53))`` would not fit in memory).
_HUGE_MAGNITUDE = 1100
_TINY_MAGNITUDE = -1100
_SMALLEST = 5e-324


def _exact(v: Any) -> Fraction | float | None:
    """``v`` as a Fraction, or the directed-rounding answer's sign class for an mpf beyond
    the float range (``+-inf`` for huge, ``+-0.0`` for tiny), or None (an infinite or NaN
    value)."""
    if isinstance(v, Fraction):
        return v
    if isinstance(v, int):
        return Fraction(v)
    if isinstance(v, float):
        return Fraction(v) if math.isfinite(v) else None
    if not mp.isfinite(v):
        return None
    sign, man, exp, bc = mp.mpf(v)._mpf_  # value = (-1)^sign man 2^exp, man >= 0
    if man == 0:
        return Fraction(0)
    magnitude = exp + bc  # 2^(magnitude - 1) <= |v| < 2^magnitude
    if magnitude > _HUGE_MAGNITUDE:
        return -math.inf if sign else math.inf
    if magnitude < _TINY_MAGNITUDE:
        return -0.0 if sign else 0.0
    q = Fraction(int(man) * 2**exp) if exp >= 0 else Fraction(int(man), 2**-exp)
    return -q if sign else q


def float_down(v: Any) -> float:
    """The largest float ``<= v`` (``-inf`` below the float range); never raises.

    Parameters
    ----------
    v : Fraction, int, float or mpmath.mpf
        An exact value (a NaN gives NaN).

    Returns
    -------
    float
    """
    q = _exact(v)
    if q is None:
        return float(v)
    if isinstance(q, float):  # an mpf beyond the float range: huge, or tiny and nonzero
        if math.isinf(q):
            return FLOAT_MAX_VALUE if q > 0 else -math.inf
        return 0.0 if math.copysign(1.0, q) > 0 else -_SMALLEST
    if q > _FLOAT_MAX:
        return FLOAT_MAX_VALUE
    if q < -_FLOAT_MAX:
        return -math.inf
    f = float(q)
    return math.nextafter(f, -math.inf) if Fraction(f) > q else f


def float_up(v: Any) -> float:
    """The smallest float ``>= v`` (``inf`` above the float range); never raises.

    Parameters
    ----------
    v : Fraction, int, float or mpmath.mpf
        An exact value (a NaN gives NaN).

    Returns
    -------
    float
    """
    q = _exact(v)
    if q is None:
        return float(v)
    if isinstance(q, float):  # an mpf beyond the float range: huge, or tiny and nonzero
        if math.isinf(q):
            return math.inf if q > 0 else -FLOAT_MAX_VALUE
        return _SMALLEST if math.copysign(1.0, q) > 0 else -0.0
    if q > _FLOAT_MAX:
        return math.inf
    if q < -_FLOAT_MAX:
        return -FLOAT_MAX_VALUE
    f = float(q)
    return math.nextafter(f, math.inf) if Fraction(f) < q else f


def sqrt_down(q: Fraction, bits: int = SQRT_BITS) -> Fraction:
    """A rational lower bound of ``sqrt(q)`` within ``2**-bits`` (0 for ``q <= 0``).

    Parameters
    ----------
    q : Fraction
    bits : int

    Returns
    -------
    Fraction
    """
    if q <= 0:
        return Fraction(0)
    return Fraction(math.isqrt(q.numerator * 4**bits // q.denominator), 2**bits)


def sqrt_up(q: Fraction, bits: int = SQRT_BITS) -> Fraction:
    """A rational upper bound of ``sqrt(q)`` within ``2**-bits`` (0 for ``q <= 0``).

    Parameters
    ----------
    q : Fraction
    bits : int

    Returns
    -------
    Fraction
    """
    if q <= 0:
        return Fraction(0)
    return Fraction(math.isqrt(-(-q.numerator * 4**bits // q.denominator)) + 1, 2**bits)


def sqrt_up_relative(q: Fraction, bits: int = 64) -> Fraction:
    """An upper bound of ``sqrt(q)`` within a relative ``2**-bits``, at any magnitude.

    Parameters
    ----------
    q : Fraction
    bits : int

    Returns
    -------
    Fraction
    """
    if q <= 0:
        return Fraction(0)
    n, d = q.numerator, q.denominator
    k = max(0, bits + 2 - (n.bit_length() - d.bit_length()) // 2)
    return Fraction(math.isqrt(n * 4**k // d) + 1, 2**k)

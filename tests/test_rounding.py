"""bearingcert.rounding: the one copy of directed rounding every proof uses.

Checked against exact rational comparisons (Fraction(float) is exact) on values of
every kind a proof hands over: Fractions, ints beyond 2^53 and 10^400, mpmath mpf of
both signs (an mpf keeps its sign apart from its mantissa), subnormal and huge."""

from __future__ import annotations

import math
import random
from fractions import Fraction

import pytest
from mpmath import mp

from bearingcert.rounding import float_down, float_up, sqrt_down, sqrt_up, sqrt_up_relative


def _as_fraction(v):
    if isinstance(v, (Fraction, int)):
        return Fraction(v)
    sign, man, exp, _ = v._mpf_
    q = Fraction(man) * (Fraction(2) ** exp)
    return -q if sign else q


def _values():
    rng = random.Random(21)
    out = [Fraction(1, 3), Fraction(-1, 3), Fraction(10) ** 400, -Fraction(10) ** 400,
           Fraction(1, 10**400), -Fraction(1, 10**400), 2**53 + 1, -(2**53 + 1), 0]
    for _ in range(300):
        out.append(Fraction(rng.randint(-10**30, 10**30), rng.randint(1, 10**30)))
        x = mp.mpf(rng.uniform(-1, 1)) * mp.mpf(2) ** rng.randint(-1200, 1200) / 3
        out.append(x)
    return out


@pytest.mark.parametrize("v", _values()[:40] + _values()[-40:])
def test_directed_rounding_brackets_the_exact_value(v):
    q = _as_fraction(v)
    lo, hi = float_down(v), float_up(v)
    assert lo == -math.inf or Fraction(lo) <= q
    assert hi == math.inf or q <= Fraction(hi)
    # and tightly: the neighbour beyond each is on the wrong side
    if math.isfinite(lo) and Fraction(lo) != q and abs(lo) < 1.7976931348623157e308:
        assert Fraction(math.nextafter(lo, math.inf)) > q
    if math.isfinite(hi) and Fraction(hi) != q and abs(hi) < 1.7976931348623157e308:
        assert Fraction(math.nextafter(hi, -math.inf)) < q


def test_all_values_are_bracketed():
    for v in _values():
        q = _as_fraction(v)
        lo, hi = float_down(v), float_up(v)
        assert (lo == -math.inf or Fraction(lo) <= q) and (hi == math.inf or q <= Fraction(hi))


def test_non_finite():
    assert float_up(mp.inf) == math.inf and float_down(-mp.inf) == -math.inf
    assert math.isnan(float_up(mp.nan)) and math.isnan(float_down(mp.nan))


@pytest.mark.parametrize("q", [Fraction(2), Fraction(1, 10**12), Fraction(10**40 + 1, 3)])
def test_square_root_bounds(q):
    lo, hi, rel = sqrt_down(q), sqrt_up(q), sqrt_up_relative(q)
    assert lo * lo <= q <= hi * hi and q <= rel * rel
    assert hi - lo <= Fraction(2, 2**80)
    assert rel * rel - q <= q * Fraction(4, 2**64)


@pytest.mark.parametrize("k", [1100, 1101, 5000, 10**9, 10**12])
def test_mpf_beyond_the_float_range_is_rounded_without_its_exact_value(k):
    """2^k for k = 10^12 has no exact value in memory (the fuzzer's exp(cosh(2^53 + 1))
    hung here): rounded by its magnitude, compared in mpmath."""
    for v in (mp.mpf(2) ** k, -(mp.mpf(2) ** k), mp.mpf(2) ** -k, -(mp.mpf(2) ** -k),
              mp.mpf(3) * mp.mpf(2) ** -k):
        lo, hi = float_down(v), float_up(v)
        assert mp.mpf(lo) <= v <= mp.mpf(hi), (k, v, lo, hi)
        assert lo <= hi

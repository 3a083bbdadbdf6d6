"""Issue 18, items 5 and 6: proof arithmetic cannot overflow into a traceback, and the
plain law ``b = 0`` (allowed by the schema) is accepted by loader and proof alike.

Item 5: ``bound: "1e300"`` ended in ``OverflowError`` in ``proofs/start.input_bound``.
The bound of the input is now exact rational arithmetic: huge is ``inf`` (no finite
bound), never an exception, and a ``u_max`` is never "respected" by an infinite bound.

Item 6: ``b: 0`` was "gains must be positive" (exit 2) although the schema allows it.
The compensation-free ball does not need ``b`` (docs/theory.md 9b): with ``b = 0`` the
square certifies by the same ball as with ``b = 2``, and the paper-style conditions say
"not applicable" instead of pretending to prove anything.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction

import pytest
from conftest import make_spec
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.gains.apriori import B_ZERO_REASON
from bearingcert.rounding import float_down as _down
from bearingcert.rounding import float_up as _up
from bearingcert.proofs.start import input_bound
from bearingcert.model import formation_from_dict

runner = CliRunner()


# --------------------------------------------------------------------------- item 5


@pytest.mark.parametrize("sup", [1e300, 1.7976931348623157e308, math.inf, None])
def test_input_bound_never_overflows(sup):
    f = formation_from_dict(make_spec(u_max=100.0))
    ib = input_bound(f, 20.0, 2.0, 1e-6, sup)
    assert ib.bound == math.inf
    assert ib.holds is False  # an infinite bound never respects u_max


def test_input_bound_is_the_closed_form_rounded_up():
    # deg_max (2 a + b s^2 / (2 sqrt eps)); square: deg 3, a = 20, b = 2, s = 1/8, eps = 1/4
    f = formation_from_dict(make_spec(u_max=1000.0))
    ib = input_bound(f, 20.0, 2.0, 0.25, 0.125)
    exact = 3 * (40 + Fraction(2) * Fraction(1, 64) / (2 * Fraction(1, 2)))
    assert Fraction(ib.bound) >= exact
    assert ib.bound == float(exact) or ib.bound == math.nextafter(float(exact), math.inf)
    assert ib.holds is True


@pytest.mark.parametrize("q", [Fraction(10) ** 400, Fraction(-(10 ** 400)), Fraction(1, 10 ** 400),
                               Fraction(-1, 10 ** 400)])
def test_outward_rounding_is_safe_beyond_the_float_range(q):
    lo, hi = _down(q), _up(q)
    assert lo <= hi
    assert (lo == -math.inf or Fraction(lo) <= q) and (hi == math.inf or q <= Fraction(hi))


def test_huge_bound_certify_is_a_verdict_not_a_traceback(tmp_path):
    spec = tmp_path / "huge.yaml"
    import yaml

    spec.write_text(yaml.safe_dump(make_spec(bound="1e300", u_max=100.0)))
    res = runner.invoke(app, ["certify", str(spec), "--format", "json", "--out",
                              str(tmp_path / "out"), "--json", "-q"])
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert res.exit_code in (1, 3), res.output
    cert = json.loads(res.stdout)
    assert cert["verdict"] != "certified"


# --------------------------------------------------------------------------- item 6


def _plain(**more):
    # gain_limits.b is a design range of the b > 0 conditions: left out for the plain law
    return make_spec(gains={"a": 20, "b": 0}, gain_limits={"a": [1, 50]}, **more)


def test_b_zero_loads_and_the_law_is_plain():
    f = formation_from_dict(_plain())
    assert tuple(float(v) for v in f.gains) == (20.0, 0.0)


def test_b_zero_certifies_by_the_ball_and_the_paper_conditions_do_not_apply(tmp_path):
    import yaml

    spec = tmp_path / "plain.yaml"
    spec.write_text(yaml.safe_dump(_plain()))
    res = runner.invoke(app, ["certify", str(spec), "--format", "json", "--out",
                              str(tmp_path / "out"), "--json", "-q"])
    assert res.exit_code == 0, res.output
    cert = json.loads(res.stdout)
    assert cert["verdict"] == "certified"
    assert "ball" in cert["apriori"]["certified_by"]
    # the same ball as the shipped square (b plays no part in it): r = 1/sqrt(2)
    assert cert["apriori"]["radius_ball"] == pytest.approx(2 ** -0.5, rel=1e-12)
    gains = runner.invoke(app, ["gains", str(spec), "--json"])
    assert gains.exit_code in (0, 1), gains.output
    assert "not applicable" in gains.stdout and "b > 0" in B_ZERO_REASON


def test_negative_b_is_a_clear_error(tmp_path):
    import yaml

    spec = tmp_path / "neg.yaml"
    spec.write_text(yaml.safe_dump(make_spec(gains={"a": 20, "b": -1})))
    res = runner.invoke(app, ["certify", str(spec), "-q"])
    assert res.exit_code == 2
    line = res.stderr.strip() if hasattr(res, "stderr") else res.output.strip()
    assert "neg.yaml" in line and "gains" in line and "Traceback" not in res.output

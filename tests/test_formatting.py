"""bearingcert.formatting: the one number formatter, in the styles its callers use.

The expected strings are those the ten private formatters it replaced produced
(reports/content._n, reports/figures._num, certificate/checks.fmt, the CLI's and the
campaign report's), so reports and messages keep their numbers."""

from __future__ import annotations

import pytest

from bearingcert.formatting import number, seconds

INF, NAN = float("inf"), float("nan")

CASES = [
    # value, sentence (checks.fmt), cell (content._n), label (figures._num),
    # cli (floats only), campaign report
    (None, "n/a", "n/a", "n/a", "n/a", "n/a"),
    (True, "1", "yes", "1", "True", "yes"),
    (0.0, "0", "0", "0", "0", "0"),
    (3, "3", "3", "3", "3", "3"),
    (12345678, "1.235e+07", "1.235e+07", "1.235e+07", "12345678", "12345678"),
    (1 / 3, "0.3333", "0.3333", "0.3333", "0.3333", "0.3333"),
    (-2.5e-7, "-2.500e-07", "-2.500e-07", "-2.500e-07", "-2.5e-07", "-2.5e-07"),
    (INF, "inf", "inf", "inf", "inf", "n/a"),
    (-INF, "-inf", "-inf", "-inf", "-inf", "n/a"),
    (NAN, "n/a", "n/a", "nan", "nan", "n/a"),
    ("abc", "abc", "abc", "n/a", "abc", "abc"),
]


@pytest.mark.parametrize("v, sentence, cell, label, cli, campaign", CASES)
def test_styles(v, sentence, cell, label, cli, campaign):
    assert number(v, scientific=True, nonfinite="signed") == sentence
    assert number(v, scientific=True, nonfinite="signed", yes_no=True) == cell
    assert number(v, scientific=True, unconvertible="missing") == label
    assert number(v, floats_only=True) == cli
    assert number(v, yes_no=True, floats_only=True, nonfinite="missing") == campaign


def test_digits_and_missing():
    assert number(2 / 3, 6, missing="—") == "0.666667"
    assert number(None, missing="—") == "—"
    assert seconds(0.5) == "0.5 s" and seconds(123.456) == "123 s"


def test_the_private_copies_are_gone():
    import re
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src" / "bearingcert"
    pattern = re.compile(r'return f"\{v:\.\{digits\}g\}"|return f"\{x:\.\{digits\}g\}"')
    copies = [str(p.relative_to(src)) for p in src.rglob("*.py")
              if p.name != "formatting.py" and pattern.search(p.read_text())]
    assert not copies, copies

"""The items of evidence of a certificate, one :class:`Check` each, and how each is built.

Every check has a *role*:

``proof``
    A part of the a-priori proof for all t >= 0 (uniqueness, the law, the
    invariant ball, Assumption 1 for all t, ``vtilde``, ``psitilde -> 0``, the
    gain limits, the input bound). ``certified`` needs every one to pass.
``corroboration``
    The integration and the comparison of the simulation with the proven
    bound. A proof is corroborated, never replaced, by a simulation.
``motion``
    Convergence (fixed leaders) or boundedness (moving leaders) of the
    simulated run: decides ``empirical`` against ``failed`` when there is no proof.
``evidence``
    What one sampled trajectory says (Assumptions 1, 2, 4 along it; the
    paper's own conditions evaluated with the sigma and S0 it uses). Shown,
    never decisive.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from bearingcert.formatting import number
from bearingcert.jsonutil import to_jsonable
from bearingcert.types import CheckStatus

__all__ = [
    "Check",
    "CheckRole",
    "PASS",
    "FAIL",
    "INCONCLUSIVE",
    "NOT_APPLICABLE",
    "fmt",
    "status_of",
]

#: What a check is for (see the module docstring).
CheckRole = Literal["proof", "corroboration", "motion", "evidence"]

PASS: CheckStatus = "pass"
FAIL: CheckStatus = "fail"
INCONCLUSIVE: CheckStatus = "inconclusive"
NOT_APPLICABLE: CheckStatus = "not-applicable"


@dataclass(frozen=True)
class Check:
    """One item of evidence: what was checked, how, and what came out.

    Attributes
    ----------
    key : str
        Identifier (``uniqueness``, ``ball``, ``assumption1_all_time`` ...).
    title : str
        Human-readable name.
    status : {'pass', 'fail', 'inconclusive', 'not-applicable'}
        The outcome.
    message : str
        One sentence with the numbers.
    method : str
        How it was decided (exact, rigorous, numerical, sampled, simulated).
    tolerance : str
        The tolerance applied, in words ("none" when exact).
    values : dict
        The numbers behind the message.
    role : {'proof', 'corroboration', 'motion', 'evidence'}
        What the check is for.
    """

    key: str
    title: str
    status: CheckStatus
    message: str
    method: str
    tolerance: str = "none"
    values: Mapping[str, Any] = field(default_factory=dict)
    role: CheckRole = "evidence"

    def to_dict(self) -> dict[str, Any]:
        """Return the check as JSON-ready data.

        Returns
        -------
        dict
        """
        return {"key": self.key, "title": self.title, "status": self.status,
                "role": self.role, "message": self.message, "method": self.method,
                "tolerance": self.tolerance, "values": to_jsonable(dict(self.values))}


def status_of(holds: bool | None) -> CheckStatus:
    """Map True / False / None to pass / fail / inconclusive.

    Parameters
    ----------
    holds : bool or None
        The outcome.

    Returns
    -------
    str

    Examples
    --------
    >>> status_of(True), status_of(False), status_of(None)
    ('pass', 'fail', 'inconclusive')
    """
    return PASS if holds is True else FAIL if holds is False else INCONCLUSIVE


def fmt(x: Any, digits: int = 4) -> str:
    """A number for a sentence: ``digits`` significant digits, ``n/a`` for None.

    Parameters
    ----------
    x : Any
        A number (or None, or anything printable).
    digits : int
        Significant digits.

    Returns
    -------
    str

    Examples
    --------
    >>> fmt(0.000123456), fmt(23.6389), fmt(None), fmt(float("inf"))
    ('1.235e-04', '23.64', 'n/a', 'inf')
    """
    return number(x, digits, scientific=True, nonfinite="signed")

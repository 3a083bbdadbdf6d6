"""The verdict from the checks, and the one sentence that says why.

Examples
--------
>>> from bearingcert.certificate.checks import Check
>>> proof = [Check(k, k, "pass", "", "m", role="proof") for k in ("uniqueness", "ball")]
>>> run = [Check("integration", "i", "pass", "", "m", role="corroboration"),
...        Check("corroboration", "c", "pass", "", "m", role="corroboration")]
>>> decide_verdict(proof + run)
'certified'
>>> decide_verdict([proof[0], Check("ball", "b", "fail", "", "m", role="proof")] + run
...                + [Check("convergence", "c", "pass", "", "m", role="motion")])
'empirical'
"""

from __future__ import annotations

from collections.abc import Sequence

from bearingcert.certificate.checks import FAIL, INCONCLUSIVE, PASS, Check, fmt
from bearingcert.types import Verdict

__all__ = ["decide_verdict", "headline"]


def _proof(checks: Sequence[Check]) -> list[Check]:
    return [c for c in checks if c.role == "proof"]


def decide_verdict(checks: Sequence[Check]) -> Verdict:
    """Decide the verdict from the checks.

    In order: a proven NOT UNIQUE or a collision is ``failed``; an
    undecided uniqueness or integration is ``inconclusive``; when every
    proof check passes, the corroboration decides (pass ``certified``, fail
    ``failed`` — loudly —, otherwise ``inconclusive``); without a proof the
    simulated motion decides (pass ``empirical``, fail ``failed``, otherwise
    ``inconclusive``). Evidence checks never decide.

    Parameters
    ----------
    checks : sequence of Check
        The evidence.

    Returns
    -------
    str
        The verdict.
    """
    by_key = {c.key: c for c in checks}
    uniq = by_key.get("uniqueness")
    if uniq is not None and uniq.status == FAIL:
        return "failed"
    integ = by_key.get("integration")
    if integ is not None and integ.status == FAIL:
        return "failed"
    if uniq is None or uniq.status == INCONCLUSIVE:
        return "inconclusive"
    if integ is None or integ.status == INCONCLUSIVE:
        return "inconclusive"
    if all(c.status == PASS for c in _proof(checks)):
        corr = by_key.get("corroboration")
        if corr is not None and corr.status == PASS:
            return "certified"
        if corr is not None and corr.status == FAIL:
            return "failed"
        return "inconclusive"
    motion = [c for c in checks if c.role == "motion"]
    if any(c.status == FAIL for c in motion):
        return "failed"
    if motion and all(c.status == PASS for c in motion):
        return "empirical"
    return "inconclusive"


def _clause(message: str) -> str:
    """A check's sentence as a clause: first letter lowered (unless a symbol), no final stop."""
    text = message.rstrip(".")
    if len(text) > 1 and text[0].isupper() and text[1].islower():
        text = text[0].lower() + text[1:]
    return text


def headline(verdict: Verdict, checks: Sequence[Check], moving: bool,
             entry_time: float | None = None, law3_entry_time: float | None = None) -> str:
    """The one sentence that says why.

    Parameters
    ----------
    verdict : str
        The verdict.
    checks : sequence of Check
        The checks it was decided on.
    moving : bool
        Moving leaders (boundedness) or fixed (convergence).
    entry_time : float, optional
        When an unproven run enters the certified ball.
    law3_entry_time : float, optional
        When it enters the ball the sliding-pattern certificate proves for law (3) only.

    Returns
    -------
    str
    """
    by_key = {c.key: c for c in checks}
    what = "to stay bounded for all t >= 0" if moving else "to converge, for all t >= 0,"
    if verdict == "certified":
        ball = by_key["ball"]
        pattern = by_key.get("pattern")
        if ball.role != "proof" and pattern is not None and pattern.role == "proof":
            # the sliding-pattern certificate alone: an exponential envelope, to within the
            # regularised law's practical radius
            what = ("to stay within its exponential envelope for all t >= 0" if not moving
                    else what)
            ball = pattern
        prefix = by_key.get("prefix")
        if ball.role != "proof" and prefix is not None and prefix.role == "proof":
            # the validated transient on [0, T], then the sliding-pattern ball from T
            what = ("to stay within the proven envelope for all t >= 0" if not moving
                    else what)
            ball = prefix
        cls = by_key.get("parameter_class")
        ranges = (cls.values or {}).get("ranges") if cls is not None else None
        members = "" if not ranges else (
            " for every member of the declared class ("
            + ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in ranges.items()) + ")")
        return (f"Certified: proven {what} from this start{members} — {_clause(ball.message)}; "
                "the simulation stays under the proven bound.")
    if verdict == "failed":
        corr = by_key.get("corroboration")
        if corr is not None and corr.status == FAIL:
            return ("FAILED LOUDLY: a proof covers this start but the simulation leaves its bound "
                    f"— {_clause(corr.message)}.")
        for key in ("uniqueness", "integration", "convergence", "boundedness"):
            c = by_key.get(key)
            if c is not None and c.status == FAIL:
                return f"Failed: {_clause(c.message)}."
    if verdict == "empirical":
        failing = [c for c in _proof(checks) if c.status != PASS]
        motion = next((c for c in checks if c.role == "motion"), None)
        word = "stayed bounded" if moving else "converged"
        first = _clause(failing[0].message) if failing else "not proven"
        tail = f" ({_clause(motion.message)})" if motion is not None else ""
        entry = (f"; from t = {fmt(entry_time)} on it lies in the certified ball"
                 if entry_time is not None else
                 f"; from t = {fmt(law3_entry_time)} on it lies in the ball certified for "
                 "law (3)" if law3_entry_time is not None else "")
        pattern = by_key.get("pattern")
        also = (f"; {_clause(pattern.message)}" if pattern is not None and pattern.role != "proof"
                and (pattern.values or {}).get("radius") and failing
                and failing[0] is not pattern else "")
        prefix = by_key.get("prefix")
        if prefix is not None and prefix.status == FAIL and failing and failing[0] is not prefix:
            stop = (prefix.values or {}).get("stopped_at")
            also += (f"; the validated transient stopped at t = {fmt(stop)}" if stop is not None
                     else f"; the validated transient: {_clause(prefix.message)}")
        return f"Not certified: {first}{also}; the simulation {word} empirically{tail}{entry}."
    for c in checks:
        if c.role != "evidence" and c.status == INCONCLUSIVE:
            return f"Inconclusive: {_clause(c.message)}."
    return f"Verdict: {verdict}."

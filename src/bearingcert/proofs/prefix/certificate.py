"""The hybrid certificate: a validated enclosure of ``[0, T]``, then the sliding-pattern ball.

A start outside every certified ball (``||e(0)|| >= r_sigma`` at the least) is certified when a
validated enclosure of the closed loop (:func:`~bearingcert.proofs.prefix.enclosure.enclose_transient`)
reaches a time ``T`` with the whole enclosure inside the pattern-certified ball and every
follower edge bounded away from 0 on ``[0, T]``; from ``T`` on the sliding-pattern certificate
(:mod:`bearingcert.proofs.pattern`) holds, because it is time-invariant (it uses no value of
``psitilde``; Assumption 1 on its ball for all ``t >= 0`` is proven separately). docs/theory.md
section 16.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from flint import arb

from bearingcert.proofs.pattern.certificate import PatternCertificate, pattern_certificate
from bearingcert.proofs.prefix.enclosure import PREFIX_METHOD, PrefixEnclosure, enclose_transient
from bearingcert.proofs.prefix.field import closed_loop_field
from bearingcert.proofs.start import target_boxes
from bearingcert.rounding import float_down, float_up
from bearingcert.model.formation import Formation
from bearingcert.symbolic.cas import search_clock, search_time_left
from bearingcert.tolerances import (PREFIX_BALL_MARGIN, PREFIX_MAX_STEP, PREFIX_MAX_T,
                                    PREFIX_TIME_BUDGET_S)
from bearingcert.types import FloatArray

__all__ = ["PrefixCertificate", "prefix_certificate", "error_upper"]


@dataclass
class PrefixCertificate:
    """The validated transient and the ball certificate that takes over at ``T``.

    Attributes
    ----------
    holds : bool
        The start is certified: enclosure on ``[0, T]``, no collision, and the suffix holds.
    attempted : bool
        An enclosure was tried.
    reason : str
        One sentence with the numbers.
    T : float or None
        The switching time.
    method : str
        The enclosure's method.
    steps : int
        Validated steps.
    width_at_T : float or None
        Largest box width of the enclosure at ``T`` (or where it stopped).
    stopped_at : float or None
        The time the enclosure could not pass (None when it reached ``T``).
    e_T_upper : float or None
        Proven upper bound of ``||e(T)||`` over the enclosure.
    aim : float or None
        The ball radius ``T`` was chosen for (numerical trajectory inside it from ``T`` on).
    min_edge : float or None
        Proven lower bound of every follower edge's length on ``[0, T]``.
    seconds : float
        Wall time of the enclosure.
    suffix : PatternCertificate or None
        The sliding-pattern certificate from ``T`` (with ``||e(T)|| <= e_T_upper``).
    enclosure : PrefixEnclosure or None
        The enclosure itself (boxes per node and per step).
    """

    holds: bool
    attempted: bool
    reason: str
    T: float | None = None
    method: str = PREFIX_METHOD
    steps: int = 0
    width_at_T: float | None = None
    stopped_at: float | None = None
    e_T_upper: float | None = None
    aim: float | None = None
    min_edge: float | None = None
    seconds: float = 0.0
    suffix: PatternCertificate | None = None
    enclosure: PrefixEnclosure | None = field(default=None, repr=False)
    error_tube: FloatArray | None = field(default=None, repr=False)

    @property
    def r(self) -> float | None:
        """The suffix's ball (where Assumption 1 must hold), None when not proven."""
        return None if self.suffix is None or not self.suffix.holds else self.suffix.r

    def envelope(self, t: FloatArray) -> FloatArray:
        """The proven bound of ``||e(t)||``: the enclosure on ``[0, T]``, the suffix after.

        Parameters
        ----------
        t : ndarray
            Times.

        Returns
        -------
        ndarray
            NaN where nothing is proven.
        """
        t = np.asarray(t, dtype=float)
        out = np.full_like(t, np.nan)
        if not self.holds or self.enclosure is None or self.error_tube is None:
            return out
        enc = self.enclosure
        k = np.clip(np.searchsorted(enc.times, t, side="left") - 1, 0, len(self.error_tube) - 1)
        inside = t <= enc.times[-1]
        out[inside] = self.error_tube[k[inside]]
        after = ~inside
        if after.any() and self.suffix is not None:
            out[after] = self.suffix.envelope(t[after] - float(self.T), float(self.e_T_upper))
        return out

    #: Persisted figures are rounded outward (the float centre is not bit-reproducible across
    #: processes: alignment-dependent BLAS kernels change last bits, which the step halving at
    #: a stop amplifies to about the 6th digit): bounds in their safe direction.
    persisted = True

    def to_dict(self) -> dict[str, Any]:
        """The ``apriori.prefix`` section (no wall time: persisted files do not change run to run).

        Upper bounds (``width_at_T``, ``e_T_upper``) are rounded up and the lower bound
        ``min_edge`` down to 4 significant digits; ``stopped_at`` to 4 (a place, not a bound).

        Returns
        -------
        dict
        """
        s = self.suffix
        return {"holds": self.holds, "attempted": self.attempted, "reason": self.reason,
                "T": self.T, "method": self.method, "steps": self.steps,
                "width_at_T": _sig(self.width_at_T, "up"),
                "stopped_at": _sig(self.stopped_at, "near"),
                "e_T_upper": _sig(self.e_T_upper, "up"), "aim": self.aim,
                "min_edge": _sig(self.min_edge, "down"),
                "suffix_radius": None if s is None else s.radius,
                "suffix_rate": None if s is None or not s.holds else
                (s.practical_rate if s.practical_radius is not None else s.rate),
                "suffix_practical_radius": None if s is None else s.practical_radius}


def _sig(x: float | None, direction: str, digits: int = 4) -> float | None:
    """``x`` to ``digits`` significant digits, rounded up, down or to nearest."""
    if x is None or not math.isfinite(x) or x == 0:
        return x
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(abs(x))))
    f = {"up": math.ceil, "down": math.floor, "near": round}[direction]
    v = float(f"{f(x * scale) / scale:.{digits}g}")
    # the decimal may round to the wrong side of x: one ulp more in the safe direction
    if direction == "up" and v < x:
        v = float(np.nextafter(v, math.inf))
    elif direction == "down" and v > x:
        v = float(np.nextafter(v, -math.inf))
    return v


def error_upper(formation: Formation, lo: FloatArray, hi: FloatArray) -> float:
    """A proven upper bound of ``||x - x*||`` over the box ``[lo, hi]`` of follower positions.

    Parameters
    ----------
    formation : Formation
        The formation (its exact targets are enclosed rigorously).
    lo, hi : ndarray, shape (n_f p,)
        The box.

    Returns
    -------
    float

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("triangle-constant")
    >>> error_upper(f, np.array([1.0, 3.5]), np.array([1.0, 3.5])) >= 2.0
    True
    """
    tb = target_boxes(formation).reshape(-1, 2)
    s = arb(0)
    for k in range(len(lo)):  # x - x* lies in [lo - t_hi, hi - t_lo], in balls (no rounding)
        worst = max((arb(float(hi[k])) - arb(float(tb[k, 0]))).abs_upper(),
                    (arb(float(lo[k])) - arb(float(tb[k, 1]))).abs_upper())
        s += arb(worst) ** 2
    return float_up(float(s.sqrt().upper()) * (1 + 2.0**-50))


def _start_box(formation: Formation) -> tuple[FloatArray, FloatArray] | str:
    box = formation.start_enclosure()
    if box.problem is not None:
        return box.problem
    nl = formation.n_leaders
    lo = np.array([float_down(v) for row in box.lo[nl:] for v in row])
    hi = np.array([float_up(v) for row in box.hi[nl:] for v in row])
    return lo, hi


class _OutOfTime(Exception):
    """The numerical trajectory did not finish within the transient's budget."""


def _switch_time(fld, formation: Formation, c0: FloatArray, aim: float,
                 deadline: float) -> float | None:
    """The first time after which the numerical trajectory stays inside the ball ``aim``.

    A float computation that only chooses ``T`` (no proof step); it stops at ``deadline``
    (:func:`~bearingcert.symbolic.cas.search_clock`) with :class:`_OutOfTime`,
    and a trajectory that fails or is not finite gives None.
    """
    from scipy.integrate import solve_ivp

    def f(t, x):
        if search_clock() > deadline:
            raise _OutOfTime()
        return fld.f(t, x)

    horizon = min(float(formation.simulation.horizon), PREFIX_MAX_T)
    with np.errstate(all="ignore"):
        sol = solve_ivp(f, (0.0, horizon), c0, method="Radau", rtol=1e-7, atol=1e-9,
                        dense_output=True, jac=fld.jacobian)
    if not sol.success or not np.isfinite(sol.y).all():
        return None
    tt = np.linspace(0.0, sol.t[-1], 20001)
    tgt = formation.targets[formation.n_leaders:].ravel()
    e = np.linalg.norm(sol.sol(tt).T - tgt, axis=1)
    outside = np.nonzero(e > aim)[0]
    if len(outside) == 0:
        return 0.0
    if outside[-1] + 1 >= len(tt):
        return None
    return float(tt[outside[-1] + 1])


def prefix_certificate(
    formation: Formation,
    pattern: PatternCertificate,
    *,
    a: float,
    b: float,
    eps: float,
    time_budget: float = PREFIX_TIME_BUDGET_S,
    max_step: float = PREFIX_MAX_STEP,
) -> PrefixCertificate:
    """Certify a start outside the pattern-certified ball by a validated transient.

    Parameters
    ----------
    formation : Formation
        The formation (fixed leaders; the law is the regularised law (3)).
    pattern : PatternCertificate
        The sliding-pattern certificate of the formation (its search is reused).
    a, b, eps : float
        The gains and the regularisation simulated.
    time_budget : float
        Wall-time budget of the enclosure (seconds).
    max_step : float
        Largest validation step.

    Returns
    -------
    PrefixCertificate

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("triangle-far")
    >>> pat = pattern_certificate(f, 8 / 13 - 1e-9)
    >>> c = prefix_certificate(f, pat, a=1.0, b=10.0, eps=1e-6)
    >>> c.holds, c.T < 0.2, c.e_T_upper < pat.radius
    (True, True, True)
    """
    got = _start_box(formation)
    # everything the result depends on: a formation changed in memory keeps its spec's sha256
    # (another start, horizon or parameter point must not reuse a result)
    key = (formation.sha256, None if isinstance(got, str) else (tuple(got[0]), tuple(got[1])),
           str(got) if isinstance(got, str) else None, float(formation.simulation.horizon),
           repr(formation.dynamics), str(formation.bound), repr(formation.targets.tolist()),
           formation.moving_leaders, float(a), float(b), float(eps), float(time_budget),
           float(max_step), pattern.radius, pattern.kappa0, id(pattern.data))
    if key in _MEMO:  # the same start, system and ball (a certify and its report, tests)
        return _MEMO[key][1]
    # the transient's own budget, never beyond an enclosing search deadline (a caller's
    # limit of effort: the fuzz of issue 18 runs cases under a few seconds)
    left = search_time_left()
    budget = min(float(time_budget), left) if math.isfinite(left) else float(time_budget)
    timed = False
    try:
        out = _prefix_certificate(formation, pattern, got, a=a, b=b, eps=eps,
                                  time_budget=budget, max_step=max_step)
        timed = out.enclosure is not None and out.enclosure.out_of_time
    except _OutOfTime:
        timed = True
        out = PrefixCertificate(holds=False, attempted=True,
                                reason=f"not proven: the numerical trajectory that chooses T did "
                                       f"not finish within the budget ({budget:.3g} s)")
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as err:
        # a float failure of the centre (a start on a leader, psi not finite ...) is a
        # transient that is not proven, never a traceback
        out = PrefixCertificate(holds=False, attempted=True,
                                reason=f"not proven: {type(err).__name__}: "
                                       f"{' '.join(str(err).split())[:160]}")
    if timed:  # where a time budget stopped it depends on the machine and the caller's deadline
        return out
    if len(_MEMO) > 64:
        _MEMO.clear()
    # the entry keeps the ball's data alive: its id() in the key cannot be reused by another
    # pattern's data while the entry lives (a stale hit once the first had been freed)
    _MEMO[key] = (pattern.data, out)
    return out


#: Results per (spec sha256, gains, eps, settings, ball): the enclosure is deterministic.
_MEMO: dict[tuple, tuple[Any, PrefixCertificate]] = {}


def _prefix_certificate(formation: Formation, pattern: PatternCertificate,
                        got: tuple[FloatArray, FloatArray] | str, *, a: float,
                        b: float, eps: float, time_budget: float,
                        max_step: float) -> PrefixCertificate:
    def no(reason: str, **kw: Any) -> PrefixCertificate:
        return PrefixCertificate(holds=False, attempted=kw.pop("attempted", False),
                                 reason=reason, **kw)

    if formation.moving_leaders:
        return no("not attempted: the validated transient covers fixed leaders only")
    if pattern.data is None or not pattern.attempted or not pattern.radius > 0:
        return no("not attempted: no pattern-certified ball to reach")
    if not (a > 0 and b > 0):
        return no("not attempted: the pattern certificate needs a, b > 0")
    if not eps > 0:
        return no("not attempted: the validated transient needs the regularised law (eps > 0); "
                  "law (3) itself is not locally bounded at xi_k = 0")
    if isinstance(got, str):
        return no(f"not attempted: the start is not proven ({got})")
    lo, hi = got
    started = search_clock()
    fld = closed_loop_field(formation, a=a, b=b, eps=eps)
    aim = pattern.radius * (1 - PREFIX_BALL_MARGIN)
    c0 = 0.5 * (lo + hi)
    T = _switch_time(fld, formation, c0, aim, started + time_budget)
    if T is None:
        return no(f"not attempted: the numerical trajectory does not stay inside the ball "
                  f"{aim:.4g} before t = {min(formation.simulation.horizon, PREFIX_MAX_T):.4g}",
                  aim=aim)
    T = max(T, 1e-6)
    enc = enclose_transient(fld, lo, hi, T, max_step=max_step,
                            time_budget=max(time_budget - (search_clock() - started), 0.0))
    if not enc.complete and enc.sliding_tries:
        # the sliding-aware step (docs/theory.md 16.5) is a choice of coordinates: where it
        # stops, the plain step alone may reach further (a square start just beyond r_sigma
        # does); both are proofs, the enclosure that reaches further is kept (a run that
        # never tried sliding coordinates, as in 3-D, was the plain step already)
        plain = enclose_transient(fld, lo, hi, T, max_step=max_step, sliding=0.0,
                                  time_budget=max(time_budget - (search_clock() - started),
                                                  0.0))
        if plain.complete or (plain.stopped_at or 0.0) > (enc.stopped_at or 0.0):
            enc = plain
    common = dict(attempted=True, T=T, steps=enc.steps, width_at_T=enc.width_at_end,
                  stopped_at=enc.stopped_at, aim=aim, seconds=enc.seconds, enclosure=enc,
                  min_edge=enc.min_edge if math.isfinite(enc.min_edge) else None)
    if not enc.complete:
        return no(f"the enclosure stopped at t = {enc.stopped_at:.4g} before T = {T:.6g} "
                  f"(width {enc.width_at_end:.3g} there): {enc.reason}", **common)
    e_T = error_upper(formation, enc.lo[-1], enc.hi[-1])
    tube = np.array([error_upper(formation, l, h) for l, h in zip(enc.tube_lo, enc.tube_hi)])
    common.update(e_T_upper=e_T, error_tube=tube)
    suffix = pattern_certificate(formation, None, a=a, b=b, eps=eps, data=pattern.data,
                                 e0_upper=e_T)
    common["suffix"] = suffix
    if not (enc.min_edge > 0):
        return no("the enclosure does not exclude a collision on [0, T]", **common)
    if not suffix.holds:
        return no(f"enclosed on [0, {T:.6g}] (||e(T)|| <= {e_T:.6g}), but the ball certificate "
                  f"from T does not hold: {suffix.reason}", **common)
    tail = (f"max({suffix.practical_radius:.4g}, {e_T:.4g} exp(-{suffix.practical_rate:.4g} "
            f"(t - T)/2))" if suffix.practical_radius is not None else
            f"{e_T:.4g} exp(-{suffix.rate:.4g} (t - T)/2)")
    return PrefixCertificate(
        holds=True,
        reason=(f"validated enclosure of [0, {T:.6g}] ({enc.steps} steps; "
                f"follower edges >= {enc.min_edge:.4g}, width {enc.width_at_end:.2g} at T) puts "
                f"||e(T)|| <= {e_T:.6g} inside the pattern-certified ball {pattern.radius:.6g}; "
                f"from T: ||e(t)|| <= {tail}"),
        **common)

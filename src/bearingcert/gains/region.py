"""The admissible region ``{a, b : a b >= kappa (1 + margin)}`` within the gain and effort limits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bearingcert.errors import ArgumentError
from bearingcert.types import FloatArray
from bearingcert.formatting import number

__all__ = ['DEFAULT_GAIN_LIMITS', 'AdmissibleRegion', 'admissible_region']


#: Gain limits used when a spec gives none (stated in every report).
DEFAULT_GAIN_LIMITS: dict[str, tuple[float, float]] = {"a": (0.01, 100.0), "b": (0.01, 100.0)}


def _fmt(v: float) -> str:
    return number(v)


@dataclass(frozen=True)
class AdmissibleRegion:
    """The gains ``(a, b)`` that meet a condition with a margin, within limits.

    ``{a_lo <= a <= a_hi, b_lo <= b <= b_hi, a b >= kappa (1 + margin)}``
    and, when ``u_max`` is given, ``max_degree (2 a + effort_coeff b) <=
    u_max`` with ``effort_coeff = psitilde_max^2 / (2 sqrt(eps))`` (the
    largest ``||Psi||`` of the regularised law ``xi psitilde^2 / (||xi||^2
    + eps)``; ``||xi|| <= 2``).

    Attributes
    ----------
    kappa : float
        The threshold of the theorem that applies.
    margin : float
        Relative margin.
    a_limits, b_limits : (float, float)
        Gain limits.
    limits_source : str
        ``"spec"`` or the default used.
    u_max : float or None
        Control-effort limit per follower.
    max_degree : int
        Largest follower degree.
    effort_coeff : float
        ``psitilde_max^2 / (2 sqrt(eps))`` (``inf`` for ``eps = 0``).
    max_product : float
        Largest ``a b`` in the limits (and effort limit); ``-inf`` if none is feasible.
    b_max : float or None
        An upper bound on ``b`` from the certificate (Theorem 2's set must fit
        in the ball), already applied to ``b_limits`` when it lies inside them.
    a_floor : float or None
        The invariant ball's floor on ``a`` (margin included), already applied to
        ``a_limits`` (clipped to them).
    gain_limits : ((float, float), (float, float)) or None
        The limits on ``a`` and ``b`` before the floor and the cap: the spec's
        (or the defaults, see ``limits_source``).
    """

    kappa: float
    margin: float
    a_limits: tuple[float, float]
    b_limits: tuple[float, float]
    limits_source: str = "spec"
    u_max: float | None = None
    max_degree: int = 0
    effort_coeff: float = 0.0
    regularization: float | None = None
    max_product: float = field(default=math.nan)
    b_max: float | None = None
    a_floor: float | None = None
    gain_limits: tuple[tuple[float, float], tuple[float, float]] | None = None
    _reason: str = field(default="", repr=False)

    @property
    def threshold(self) -> float:
        """``kappa (1 + margin)``."""
        return self.kappa * (1.0 + self.margin)

    @property
    def has_effort_limit(self) -> bool:
        """True when the control-effort constraint applies."""
        return self.u_max is not None and self.max_degree > 0

    @property
    def effort_rhs(self) -> float:
        """``u_max / max_degree`` (``inf`` without an effort limit)."""
        return self.u_max / self.max_degree if self.has_effort_limit else math.inf

    @property
    def empty(self) -> bool:
        """True when no gains meet every constraint."""
        return not (self.max_product >= self.threshold)

    @property
    def reason(self) -> str:
        """One sentence with numbers: why the region is empty, or that it is not."""
        return self._reason

    def contains(self, a, b, rtol: float = 0.0):
        """Test membership of gains (vectorised).

        Parameters
        ----------
        a, b : float or ndarray
            Gains.
        rtol : float
            Relative slack on every constraint (for solver output).

        Returns
        -------
        bool or ndarray of bool

        Examples
        --------
        >>> r = admissible_region(10.0, 0.1, (1, 5), (1, 5))
        >>> bool(r.contains(5, 3)), bool(r.contains(2, 2))
        (True, False)
        """
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        lo, hi = 1 - rtol, 1 + rtol
        ok = ((a >= self.a_limits[0] * lo) & (a <= self.a_limits[1] * hi)
              & (b >= self.b_limits[0] * lo) & (b <= self.b_limits[1] * hi)
              & (a * b >= self.threshold * lo))
        if self.b_max is not None:
            ok &= b <= self.b_max * hi
        if self.has_effort_limit:
            with np.errstate(invalid="ignore"):
                load = 2 * a + np.where(b > 0, self.effort_coeff * b, 0.0)
            ok &= load <= self.effort_rhs * hi
        return bool(ok) if ok.ndim == 0 else ok

    def boundary(self, num: int = 200) -> dict[str, FloatArray]:
        """Return boundary curves for plotting.

        Parameters
        ----------
        num : int
            Number of points on the hyperbola.

        Returns
        -------
        dict
            ``"hyperbola"``: points of ``a b = kappa (1 + margin)`` inside the
            limits, shape ``(k, 2)`` (empty when it misses the box);
            ``"limits"``: the limit box as a closed polygon ``(5, 2)``;
            ``"effort"``: the segment of ``2 a + c b = u_max / deg`` in the
            box (only with an effort limit).

        Examples
        --------
        >>> r = admissible_region(10.0, 0.0, (1, 5), (1, 5))
        >>> b = r.boundary(3)
        >>> b["hyperbola"].round(4).tolist(), b["limits"].shape
        ([[2.0, 5.0], [3.1623, 3.1623], [5.0, 2.0]], (5, 2))
        """
        (alo, ahi), (blo, bhi) = self.a_limits, self.b_limits
        k = self.threshold
        out: dict[str, FloatArray] = {
            "limits": np.array([[alo, blo], [ahi, blo], [ahi, bhi], [alo, bhi], [alo, blo]]),
        }
        start, stop = max(alo, k / bhi), min(ahi, k / blo)
        if math.isfinite(k) and start <= stop:
            a = np.geomspace(start, stop, num)
            out["hyperbola"] = np.column_stack([a, k / a])
        else:
            out["hyperbola"] = np.empty((0, 2))
        if self.has_effort_limit and math.isfinite(self.effort_coeff) and self.effort_coeff > 0:
            seg = _line_in_box(self.a_limits, self.b_limits, self.effort_coeff, self.effort_rhs)
            out["effort"] = np.array(seg) if seg else np.empty((0, 2))
        return out

    def to_dict(self) -> dict[str, Any]:
        """Return the region as JSON-ready data.

        Returns
        -------
        dict
        """
        return {
            "empty": self.empty, "reason": self.reason, "kappa": self.kappa,
            "margin": self.margin, "threshold": self.threshold,
            "a_limits": list(self.a_limits), "b_limits": list(self.b_limits),
            "limits_source": self.limits_source, "u_max": self.u_max,
            "max_degree": self.max_degree, "effort_coeff": self.effort_coeff,
            "regularization": self.regularization, "max_product": self.max_product,
            "b_max": self.b_max, "a_floor": self.a_floor,
            "gain_limits": None if self.gain_limits is None else [list(v) for v in
                                                                   self.gain_limits],
        }


def _line_in_box(a_lim, b_lim, c: float, rhs: float) -> list[tuple[float, float]]:
    """End points of the segment ``2 a + c b = rhs`` inside the box."""
    (alo, ahi), (blo, bhi) = a_lim, b_lim
    pts = []
    for b in (blo, bhi):
        a = (rhs - c * b) / 2
        if alo <= a <= ahi:
            pts.append((a, b))
    for a in (alo, ahi):
        b = (rhs - 2 * a) / c
        if blo <= b <= bhi:
            pts.append((a, b))
    return sorted(set(pts))


def _max_product(a_lim, b_lim, c: float, rhs: float) -> float:
    """Largest ``a b`` on the box intersected with ``2 a + c b <= rhs`` (``-inf`` if empty)."""
    (alo, ahi), (blo, bhi) = a_lim, b_lim
    if not math.isfinite(rhs):
        return ahi * bhi
    cand = [(a, b) for a in (alo, ahi) for b in (blo, bhi) if 2 * a + c * b <= rhs]
    cand += _line_in_box(a_lim, b_lim, c, rhs)
    if c > 0:  # tangent point of a b on the line: a = rhs / 4, b = rhs / (2 c)
        a, b = rhs / 4, rhs / (2 * c)
        if alo <= a <= ahi and blo <= b <= bhi:
            cand.append((a, b))
    return max((a * b for a, b in cand), default=-math.inf)


def admissible_region(
    kappa: float,
    margin: float,
    a_limits: Sequence[float],
    b_limits: Sequence[float],
    *,
    u_max: float | None = None,
    max_degree: int = 0,
    psitilde_max: float = 0.0,
    regularization: float | None = None,
    limits_source: str = "spec",
    b_max: float | None = None,
    b_max_source: str = "",
    infeasible_reason: str | None = None,
    a_floor: float | None = None,
) -> AdmissibleRegion:
    """Build the admissible region and explain whether it is empty.

    Parameters
    ----------
    kappa : float
        The threshold (``kappa_1`` or ``kappa_2``).
    margin : float
        Relative margin, ``>= 0`` (``a b >= kappa (1 + margin)``).
    a_limits, b_limits : (float, float)
        Closed positive limits.
    u_max : float, optional
        Control-effort limit per follower.
    max_degree : int
        Largest follower degree (needed with ``u_max``).
    psitilde_max : float
        ``sup_t psitilde(t)`` (``psitilde(0)`` for a decreasing bound).
    regularization : float, optional
        ``eps`` of the simulated law; ``0`` is the paper's exact law, whose
        compensation term is unbounded.
    limits_source : str
        Where the limits came from (stated in the report).
    b_max : float, optional
        An extra upper bound on ``b`` (Theorem 2: the set must fit in the ball).
    b_max_source : str
        Why ``b_max`` applies (stated in the reason).
    infeasible_reason : str, optional
        The reason stated when ``kappa`` is infinite (default: Assumption 3 fails).
    a_floor : float, optional
        A lower bound on ``a`` (the invariant ball's, margin included), clipped to
        ``a_limits`` and applied to them.

    Returns
    -------
    AdmissibleRegion

    Examples
    --------
    >>> admissible_region(35.0 / 1.1, 0.1, (1, 5), (1, 5)).reason
    'needs a·b >= 35, but a <= 5 and b <= 5 give at most 25'
    """
    if not margin >= 0:
        raise ArgumentError(f"margin must be >= 0, got {margin}")
    a_lim = (float(a_limits[0]), float(a_limits[1]))
    b_lim = (float(b_limits[0]), float(b_limits[1]))
    if not (0 < a_lim[0] <= a_lim[1] and 0 < b_lim[0] <= b_lim[1]):
        raise ArgumentError(f"gain limits must be positive intervals, got a {a_lim}, b {b_lim}")
    given = (a_lim, b_lim)
    if a_floor is not None:
        a_floor = float(a_floor)
        a_lim = (max(a_lim[0], min(a_floor, a_lim[1])), a_lim[1])
    threshold = kappa * (1 + margin)
    capped = ""
    if b_max is not None and b_max < b_lim[1] and b_max >= b_lim[0]:
        b_lim = (b_lim[0], float(b_max))
        capped = f"; b <= {_fmt(b_max)} ({b_max_source or 'certificate'})"
        limits_source = limits_source + capped
    has_effort = u_max is not None and max_degree > 0
    coeff = 0.0
    if has_effort and psitilde_max > 0:
        eps = regularization or 0.0
        # float products and quotients (no **): beyond the largest float the coefficient is
        # inf, never an OverflowError
        coeff = math.inf if eps <= 0 else psitilde_max * psitilde_max / (2 * math.sqrt(eps))
    rhs = u_max / max_degree if has_effort else math.inf
    fields = dict(kappa=kappa, margin=float(margin), a_limits=a_lim, b_limits=b_lim,
                  limits_source=limits_source, u_max=u_max,
                  max_degree=int(max_degree), effort_coeff=coeff, regularization=regularization,
                  b_max=None if b_max is None else float(b_max), a_floor=a_floor,
                  gain_limits=given)
    need = f"needs a·b >= {_fmt(threshold)}"
    if not math.isfinite(kappa):
        return AdmissibleRegion(**fields, max_product=-math.inf, _reason=infeasible_reason or (
            "lambda_min(B_ff) <= 0: the target formation is not unique (Assumption 3 "
            "fails), so no gains meet the condition"))
    if b_max is not None and b_max < b_lim[0]:
        return AdmissibleRegion(**fields, max_product=-math.inf, _reason=(
            f"{b_max_source or 'the certificate'} needs b <= {_fmt(b_max)}, but the limits "
            f"require b >= {_fmt(b_lim[0])}"))
    if has_effort and math.isinf(coeff):
        why = ("with regularization eps = 0: the compensation term ||Psi|| = psitilde^2/||xi|| "
               "is unbounded" if not (regularization or 0.0) > 0 else
               "the bound psitilde_max^2 / (2 sqrt(eps)) of the compensation term exceeds the "
               "largest float")
        return AdmissibleRegion(**fields, max_product=-math.inf, _reason=(
            f"u_max = {_fmt(u_max)} {why}, so only b = 0 meets the control-effort "
            f"limit, but b >= {_fmt(b_lim[0])} is required"))
    best = _max_product(a_lim, b_lim, coeff, rhs)
    box = f"a <= {_fmt(a_lim[1])} and b <= {_fmt(b_lim[1])}"
    if capped:
        box += f" ({b_max_source})"
    if best == -math.inf:
        reason = (f"the control-effort limit excludes every gain in the limits: "
                  f"{max_degree}·(2·{_fmt(a_lim[0])} + {_fmt(coeff)}·{_fmt(b_lim[0])}) > "
                  f"u_max = {_fmt(u_max)}")
    elif best < threshold:
        if has_effort and best < a_lim[1] * b_lim[1]:
            reason = (f"{need}, but {box} with the control-effort limit "
                      f"{max_degree}·(2a + {_fmt(coeff)}·b) <= {_fmt(u_max)} give at most "
                      f"{_fmt(best)}")
        else:
            reason = f"{need}, but {box} give at most {_fmt(best)}"
    else:
        reason = (f"non-empty: {need} and the limits allow up to {_fmt(best)}")
    return AdmissibleRegion(**fields, max_product=best, _reason=reason)

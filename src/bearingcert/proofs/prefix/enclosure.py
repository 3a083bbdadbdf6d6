"""A validated enclosure of the closed loop on ``[0, T]`` that passes sliding onsets.

The scheme (docs/theory.md section 16): a numerical centre ``c(t)`` (SciPy Radau, the cubic Hermite
interpolant between validation nodes), the error ``e = x - c`` measured componentwise in coordinates
``eps = W e`` with ``W = V^{-1}`` for an eigenbasis ``V`` of the Jacobian at the step's middle
(floats: any invertible ``V`` is sound, a good one makes the bound tight), and a componentwise
comparison system. On a step ``[t0, t1]``, for every state in the a-priori tube ``X``
(``c(t) + V [-G, G]``), the mean value theorem gives

    D+|eps_i| <= M_ii |eps_i| + sum_{j != i} M_ij |eps_j| + g_i,

with ``M`` the Metzler majorant of ``W J(X, [t0, t1]) V`` (upper ends of the diagonal, of the
off-diagonal magnitudes) and ``g`` a bound of ``|W (f(c(t), t) - c'(t))|`` (the defect of the
centre, by the mean value form around the step's middle). A vector ``E(t)`` linear on the step
with ``E(t0) >= |eps(t0)|`` and ``E' >= M E + g`` at both ends is a supersolution of this
quasi-monotone system (Kamke's comparison theorem), so ``|eps(t)| <= E(t)`` while the state
stays in the tube, and it does when ``E < G``. ``E(t1)`` is taken from the implicit Euler step
``(I - h M) E1 = E0 + h g`` (A-stable: the stiff directions of sliding edges, ``M_ii`` about
``-b psitilde^2 / (eps ||y||)``, cost nothing), then checked in ball arithmetic. A step that
fails is halved; at a sliding onset the steps shrink to the boundary layer's time scale.

Every bound is computed in ``arb`` ball arithmetic (python-flint) from enclosures of the field
(:mod:`bearingcert.proofs.prefix.field`); the floats (centre, basis, ``E1``) are guesses whose
consequences are checked. An edge that may reach length 0 in a tube stops the enclosure there.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from flint import arb, arb_mat
from scipy.integrate import solve_ivp

from bearingcert.proofs.prefix.field import ClosedLoopField
from bearingcert.proofs.prefix.jets import NotEnclosable, arb_hull
from bearingcert.proofs.prefix.sliding import mixed_error, sliding_edges, sliding_try
from bearingcert.proofs.prefix.steps import (centre_defect, edge_lower, eigenbasis,
                                             supersolution, upper)
from bearingcert.errors import ArgumentError
from bearingcert.symbolic.cas import search_clock
from bearingcert.types import FloatArray, FrameChoice
from bearingcert.tolerances import (PREFIX_CONTROL_STEP, PREFIX_CRAWL, PREFIX_INPUT_RATE,
                                    PREFIX_MAX_ATTEMPTS, PREFIX_SLIDING_XI, PREFIX_STEP_GROWTH)

__all__ = ["PrefixEnclosure", "enclose_transient", "PREFIX_METHOD"]

#: Method name of the validated transient.
PREFIX_METHOD = ("validated enclosure: cubic Hermite centre (SciPy Radau, rtol 1e-11), componentwise "
                 "comparison system in an eigenbasis of the Jacobian, implicit-Euler "
                 "supersolution checked in arb ball arithmetic (python-flint)")


@dataclass
class PrefixEnclosure:
    """A validated enclosure of the trajectory on ``[0, reached]``.

    Attributes
    ----------
    T : float
        The time asked for.
    reached : float
        The time up to which the enclosure is proven (``T`` when it got there).
    stopped_at : float or None
        Where it could not pass (None when it reached ``T``).
    reason : str
        Why it stopped, or what it proved.
    steps : int
        Validated steps.
    rejected : int
        Steps tried and halved.
    times : ndarray, shape (K+1,)
        The validation nodes.
    lo, hi : ndarray, shape (K+1, N)
        Boxes containing the state at the nodes.
    tube_lo, tube_hi : ndarray, shape (K, N)
        Boxes containing the state on each step.
    min_edge : float
        A proven lower bound of every follower edge's length on ``[0, reached]``.
    width_at_end : float
        Largest box width at ``reached``.
    seconds : float
        Wall time.
    method : str
        :data:`PREFIX_METHOD`.
    sliding_tries : int
        Step attempts made in sliding coordinates (0: the run was the plain step alone).
    out_of_time : bool
        It stopped on its time budget (where, then, depends on the machine; never memoised).
    """

    T: float
    reached: float
    stopped_at: float | None
    reason: str
    steps: int
    rejected: int
    times: FloatArray
    lo: FloatArray
    hi: FloatArray
    tube_lo: FloatArray
    tube_hi: FloatArray
    min_edge: float
    width_at_end: float
    seconds: float
    method: str = PREFIX_METHOD
    sliding_tries: int = 0
    out_of_time: bool = False
    centres: FloatArray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    @property
    def complete(self) -> bool:
        """True when the enclosure reached ``T``."""
        return self.stopped_at is None


class _Frame:
    """Coordinates ``eps = W e`` with ``W`` the exact inverse of a float matrix ``V``."""

    def __init__(self, V: FloatArray) -> None:
        self.V = V
        self.Vb = arb_mat(V.tolist())
        self.W = self.Vb.inv()  # rigorous enclosure of the exact inverse
        self.N = V.shape[0]

    def transfer(self, other: "_Frame", E: FloatArray) -> FloatArray:
        """Upper bound of ``|W_self V_other| E`` (the same error in this frame)."""
        if other is self:
            return E
        C = self.W * other.Vb
        out = np.empty(self.N)
        for i in range(self.N):
            s = arb(0)
            for j in range(self.N):
                s += arb(C[i, j].abs_upper()) * arb(float(E[j]))
            out[i] = upper(s)
        return out

    def take(self, B: arb_mat, mags: FloatArray) -> FloatArray:
        """Upper bound of ``|W B| mags`` (an error ``B [-mags, mags]`` in this frame)."""
        C = self.W * B
        out = np.empty(self.N)
        for i in range(self.N):
            s = arb(0)
            for j in range(C.ncols()):
                if mags[j] > 0:
                    s += arb(C[i, j].abs_upper()) * arb(float(mags[j]))
            out[i] = upper(s)
        return out

    def box(self, lo_c: FloatArray, hi_c: FloatArray, G: FloatArray) -> list[arb]:
        """Balls containing ``hull(lo_c, hi_c) + V [-G, G]``."""
        out = []
        for i in range(self.N):
            s = arb_hull(min(lo_c[i], hi_c[i]), max(lo_c[i], hi_c[i]))
            for j in range(self.N):
                if G[j] > 0 and self.V[i, j] != 0:
                    s += arb(float(self.V[i, j])) * arb(0, float(G[j]))
            out.append(s)
        return out

    def apply(self, vec: list[arb]) -> list[arb]:
        """``W vec`` in balls."""
        return [sum((self.W[i, j] * vec[j] for j in range(self.N)), arb(0))
                for i in range(self.N)]


def _metzler(frame: _Frame, J: list[list[arb]]) -> FloatArray:
    A = frame.W * arb_mat(J) * frame.Vb
    N = frame.N
    M = np.empty((N, N))
    for i in range(N):
        for j in range(N):
            M[i, j] = upper(A[i, j]) if i == j else float(A[i, j].abs_upper())
    return M


def enclose_transient(
    fld: ClosedLoopField,
    lo0: FloatArray,
    hi0: FloatArray,
    T: float,
    *,
    max_step: float = 5e-3,
    min_step: float = 1e-10,
    time_budget: float = 120.0,
    max_attempts: int = PREFIX_MAX_ATTEMPTS,
    refresh: bool = True,
    sliding: float = PREFIX_SLIDING_XI,
    frames: FrameChoice = "fresh",
) -> PrefixEnclosure:
    """Enclose every trajectory of the closed loop from the box ``[lo0, hi0]`` on ``[0, T]``.

    Parameters
    ----------
    fld : ClosedLoopField
        The closed loop.
    lo0, hi0 : ndarray, shape (N,)
        A box containing the start (the followers' positions).
    T : float
        The horizon of the enclosure.
    max_step, min_step : float
        Bounds of the validation step.
    time_budget : float
        Budget in seconds of this thread's CPU time (:func:`~bearingcert.symbolic.cas.search_clock`); the enclosure
        stops (not proven beyond) when spent: a safety net, measured in CPU time so that
        other processes on a loaded machine do not move where it binds.
    max_attempts : int
        Budget of step attempts, validated or rejected: the work limit that binds first in
        practice, so that where an enclosure stops does not depend on the machine's load.
    refresh : bool
        Take a fresh eigenbasis at every step (else only when a step fails).
    sliding : float
        Edges whose bearing error along the centre is below this norm are carried by their
        normal coordinates (the sliding-aware step, docs/theory.md section 16.5); 0 turns the
        sliding-aware step off.
    frames : {"fresh", "cheaper"}
        The plain step's coordinates: a fresh eigenbasis of the Jacobian at every step, or
        (``cheaper``) the previous frame kept where a fresh one would widen the box more by
        the wrapping of the error carried into it (docs/theory.md section 16.8). A choice of
        coordinates: both are proofs.

    Returns
    -------
    PrefixEnclosure

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> from bearingcert.proofs.prefix.field import closed_loop_field
    >>> fld = closed_loop_field(load_formation("triangle-far"))
    >>> enc = enclose_transient(fld, np.array([1.0, 4.0]), np.array([1.0, 4.0]), 0.05)
    >>> enc.complete, enc.width_at_end < 1e-4
    (True, True)
    """
    if frames not in ("fresh", "cheaper"):
        raise ArgumentError(f"frames must be 'fresh' or 'cheaper', not {frames!r}")
    started = time.perf_counter()
    effort = search_clock()
    lo0 = np.asarray(lo0, dtype=float)
    hi0 = np.asarray(hi0, dtype=float)
    N = lo0.size
    c0 = 0.5 * (lo0 + hi0)
    centre = _Centre(fld, c0, T, max_step, effort + time_budget)
    times, los, his, tlo, thi, centres = [0.0], [lo0.copy()], [hi0.copy()], [], [], [c0]
    V0 = eigenbasis(fld.jacobian(0.0, c0)) if N > 1 else np.eye(N)
    frame = _Frame(V0 if V0 is not None else np.eye(N))
    e_box = [arb_hull(float(l), float(h)) - arb(float(c)) for l, h, c in zip(lo0, hi0, c0)]
    E = np.array([upper(v.abs_upper() + 0) for v in frame.apply(e_box)])
    t0, x0 = 0.0, c0
    mixed = None  # (frame, E, lo, hi) while in sliding coordinates (docs/theory.md 16.5)
    steps = rejected = slid = tries = 0
    min_edge = math.inf
    h = min(max_step, T) / 8
    reason = ""
    stopped: float | None = None
    width_now = float(np.max(hi0 - lo0)) if N else 0.0
    out_of_time = False
    history = [0.0]  # t0 at every attempt: the crawl rule below reads only these
    while t0 < T:
        if steps + rejected >= max_attempts:
            stopped, reason = t0, f"budget spent ({max_attempts} step attempts) at t = {t0:.4g}"
            break
        crawl = _crawling(history, T, max_attempts)
        if crawl is not None:
            stopped, reason = t0, crawl
            break
        if search_clock() - effort > time_budget:
            stopped, reason = t0, f"budget spent ({time_budget:.0f} s) at t = {t0:.4g}"
            out_of_time = True
            break
        got = centre.after(t0, h)
        if got is None:
            spent = out_of_time = search_clock() - effort > time_budget
            stopped, reason = t0, (f"budget spent ({time_budget:.3g} s) at t = {t0:.4g}" if spent
                                   else f"the numerical centre stopped at t = {t0:.4g}")
            break
        t1, x1 = got
        hh = t1 - t0
        done = None
        edges = sliding_edges(fld, x0, sliding) if sliding > 0 else []
        if mixed is not None:
            B, mags = mixed_error(*mixed, x0)
        if edges:
            tries += 1
            # near a sliding onset: the sliding edges by their normal coordinates (16.5)
            got_m = sliding_try(fld, edges, mixed, B if mixed is not None else frame.Vb,
                                mags if mixed is not None else E, t0, t1, x0, x1)
            if got_m is not None:
                mf, (Em, nlo, nhi, X, edge, box, control) = got_m
                done = True
        else:
            start = frame.take(B, mags) if mixed is not None else E
            # the frames to try, the first that proves the step is kept (E1 is in it)
            order = [(frame, start)]
            if N > 1 and refresh:
                # a fresh eigenbasis at the step's middle: the stiff directions decouple;
                # carrying the error into it wraps it, so with frames="cheaper" it comes
                # second where the old frame's coupling costs less (a float estimate)
                Jm = fld.jacobian(0.5 * (t0 + t1), 0.5 * (x0 + x1))
                Vn = eigenbasis(Jm)
                if Vn is not None:
                    new = _Frame(Vn)
                    moved = new.take(B, mags) if mixed is not None else new.transfer(frame, E)
                    stale_first = (frames == "cheaper" and mixed is None
                                   and _stale_is_cheaper(frame.V, Vn, Jm, E, moved, hh))
                    order.insert(len(order) if stale_first else 0, (new, moved))
            for fr, st in order:
                done = _step(fld, fr, st, t0, t1, x0, x1)
                if done is not None:
                    step_frame = fr
                    break
        if done is not None and done is not True:
            control = done[3]
        # the step size follows the error it lets in (a choice, never a proof step): the
        # centre's defect per unit time against the width carried, and in sliding
        # coordinates the normal coordinates' motion against their spread
        over = 0.0
        if done is not None:
            rate = PREFIX_INPUT_RATE[0] + PREFIX_INPUT_RATE[1] * width_now
            new_box = box if edges else frame.box(x1, x1, done[0])
            width_new = max(float(b.upper() - b.lower()) for b in new_box) if N else 0.0
            growth = max(width_new - width_now, 0.0) / (PREFIX_STEP_GROWTH * width_now
                                                        + PREFIX_INPUT_RATE[0] * hh)
            over = max(control[0] / rate, growth)
            if over > 8 and hh > 2 * PREFIX_CONTROL_STEP:
                done = None  # proven, but it would let in too much: taken again shorter
        history.append(t1 if done is not None else t0)
        if done is None:
            rejected += 1
            h = hh / 2
            if h < min_step:
                stopped = t0
                reason = (f"the enclosure could not pass t = {t0:.4g} (step {hh:.1g} "
                          f"rejected, below the minimum {min_step:.1g})")
                break
            continue
        if edges:
            mixed = (mf, Em, nlo, nhi)
            slid += 1
        else:
            E, X, edge, _ = done
            frame, mixed = step_frame, None
            box = frame.box(x1, x1, E)
        steps += 1
        min_edge = min(min_edge, edge)
        t0, x0 = t1, x1
        times.append(t1)
        los.append(np.array([float(b.lower()) for b in box]))
        his.append(np.array([float(b.upper()) for b in box]))
        tlo.append(np.array([float(b.lower()) for b in X]))
        thi.append(np.array([float(b.upper()) for b in X]))
        centres.append(np.asarray(x1, dtype=float))
        width_now = float(np.max(his[-1] - los[-1]))
        grow = min(2.0, max(0.5, 0.9 / math.sqrt(over))) if over > 0 else 2.0
        if hh >= 0.499 * h or grow < 1:  # (else a chunk's end cut the step short)
            # the growth control shrinks no step below PREFIX_CONTROL_STEP (a basis change
            # widens the box by an amount no step size removes); failed proofs still halve it
            h = min(max(hh * grow, min(hh, PREFIX_CONTROL_STEP)), max_step)
    reached = times[-1]
    if stopped is None:
        reason = (f"enclosed on [0, {T:.6g}] in {steps} steps ({rejected} rejected"
                  + (f", {slid} in sliding coordinates" if slid else "")
                  + f"); follower edges >= {min_edge:.4g}")
    width = float(np.max(his[-1] - los[-1])) if N else 0.0
    return PrefixEnclosure(
        T=float(T), reached=float(reached), stopped_at=stopped, reason=reason, steps=steps,
        rejected=rejected, times=np.array(times), lo=np.array(los), hi=np.array(his),
        tube_lo=np.array(tlo).reshape(-1, N), tube_hi=np.array(thi).reshape(-1, N),
        min_edge=float(min_edge), width_at_end=width, out_of_time=out_of_time,
        seconds=time.perf_counter() - started, sliding_tries=tries, centres=np.array(centres))


def _stale_is_cheaper(V: FloatArray, Vn: FloatArray, J: FloatArray, E: FloatArray,
                      moved: FloatArray, h: float) -> bool:
    """Whether a step in the old frame ``V`` would widen the box less than the new ``Vn``.

    The new frame costs the wrapping of the error carried into it (``moved``); the old one
    the coupling of ``J``'s off-diagonal part in its coordinates over the step. Widths in
    ``x`` (``|V| E``), floats: a choice of coordinates, never a proof step.
    """
    try:
        M = np.abs(np.linalg.solve(V, J @ V))
    except np.linalg.LinAlgError:
        return False
    np.fill_diagonal(M, 0.0)
    stale = np.abs(V) @ (E + h * (M @ E))
    fresh = np.abs(Vn) @ moved
    return bool(np.max(stale) <= np.max(fresh))


def _crawling(history: list[float], T: float, max_attempts: int) -> str | None:
    """Why the enclosure cannot reach ``T`` on its attempt budget, or None.

    A function of the attempts' times only (never of wall time), so where it stops is the same
    on every machine: with ``window, factor =`` :data:`PREFIX_CRAWL`, once the mean progress per
    attempt over the last ``window`` attempts would need more than ``factor`` times the whole
    budget to reach ``T``. A sliding onset that is passed crawls for a while and then speeds
    up (measured: at most 39 times the budget on paper-case1, 16 on the triangle from
    (3.5, 2.5)); a space formation without the sliding-aware step only slows down.
    """
    window, factor = PREFIX_CRAWL
    done = len(history) - 1
    if done < window:
        return None
    t0 = history[-1]
    mean = (t0 - history[-1 - window]) / window
    need = (T - t0) / mean if mean > 0 else math.inf
    if need <= factor * max_attempts:
        return None
    about = f"about {need:.2g} more" if math.isfinite(need) else "unboundedly many"
    return (f"at the current step size (~{mean:.1g} per attempt over the last {window} attempts) "
            f"the enclosure would need {about} steps to reach T = {T:.4g}, more than {factor:g} "
            f"times its whole budget of {max_attempts} attempts: stopped at t = {t0:.4g} after "
            f"{done} attempts")


class _Spent(Exception):
    """The enclosure's budget ran out inside the numerical centre."""


class _Centre:
    """The numerical centre: SciPy Radau in chunks, as far as the enclosure goes."""

    def __init__(self, fld: ClosedLoopField, c0: FloatArray, T: float, max_step: float,
                 deadline: float = math.inf) -> None:
        self.fld, self.T, self.max_step, self.deadline = fld, float(T), max_step, deadline
        self.chunk = max(200 * max_step, T / 16)
        self.start, self.x = 0.0, np.asarray(c0, dtype=float)
        self.sol = None
        self.nodes: list[float] = [0.0]
        self.ok = True

    def _extend(self) -> bool:
        if not self.ok or self.start >= self.T:
            return False
        end = min(self.start + self.chunk, self.T)
        def f(t: float, x: FloatArray) -> FloatArray:
            if search_clock() > self.deadline:
                raise _Spent()
            return self.fld.f(t, x)

        try:
            with np.errstate(all="ignore"):
                sol = solve_ivp(f, (self.start, end), self.x, method="Radau",
                                rtol=1e-11, atol=1e-13, dense_output=True,
                                max_step=self.max_step, jac=self.fld.jacobian)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError, _Spent):
            self.ok = False
            return False
        if not sol.success or not np.isfinite(sol.y).all():
            self.ok = False
            return False
        self.sol, self.nodes = sol, [float(v) for v in sol.t]
        self.start, self.x = float(sol.t[-1]), np.asarray(sol.y[:, -1], dtype=float)
        return True

    def after(self, t0: float, h: float) -> tuple[float, FloatArray] | None:
        """The next validation node ``t1 <= t0 + h`` and the centre there.

        A step may span several solver steps (docs/theory.md 16.2: any centre is sound, the
        cubic Hermite one of the two nodes is what the step validates): ``t1`` is the last
        solver node in ``[t0 + h/2, t0 + h]`` when there is one (the solver's own point),
        else ``t0 + h`` on its dense output; never beyond the current chunk.
        """
        if self.sol is None or t0 >= self.nodes[-1]:
            if t0 >= self.T or not self._extend():
                return None
        end = min(t0 + h, self.nodes[-1], self.T)
        if not end > t0:
            return None
        k = int(np.searchsorted(self.nodes, end, side="right")) - 1
        if k >= 0 and self.nodes[k] > t0 and self.nodes[k] >= t0 + 0.5 * (end - t0):
            return self.nodes[k], np.asarray(self.sol.y[:, k], dtype=float)
        return end, np.asarray(self.sol.sol(end), dtype=float)


def _step(fld: ClosedLoopField, frame: _Frame, E0: FloatArray, t0: float, t1: float,
          x0: FloatArray, x1: FloatArray):
    """One validated step; ``(E1, tube, min edge, input)`` or None when it cannot be proven.

    ``input`` is ``(largest component of the defect's bound g, 0)``: what steers the step size.

    The centre and its defect: :func:`~bearingcert.proofs.prefix.steps.centre_defect`
    (docs/theory.md section 16.2).
    """
    dfc = centre_defect(fld, t0, t1, x0, x1)
    if dfc is None:
        return None
    defect = dfc.combined()
    G = np.maximum(2.0 * E0, 1e-15) + 1e-12
    for _ in range(4):
        X = frame.box(dfc.lo_c, dfc.hi_c, G)
        try:
            J, _ = fld.jacobian_ball(X, dfc.T)
        except (NotEnclosable, ZeroDivisionError):
            return None
        M = _metzler(frame, J)
        g = np.array([float(d.abs_upper()) for d in frame.apply(defect)])
        E1 = supersolution(M, g, E0, t1 - t0, dfc.hb)
        if E1 is None:
            return None
        need = np.maximum(E0, E1)
        if (need < G).all():
            return E1, X, edge_lower(fld, X), (float(np.max(g, initial=0.0)), 0.0)
        G = 2.0 * need + 1e-15
    return None

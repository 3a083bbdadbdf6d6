"""The validated transient against an independent 50-digit reference (issue 20, docs/theory.md 16.5-16.6).

The reference (tests/mp_reference.py) is the closed loop written out by hand in mpmath from the
spec file (bearingcert's parser only turns the spec's strings into sympy), integrated by
extrapolated linearly implicit Euler at 50 digits through the boundary layer. Measured once
(not asserted: wall time): tolerance 1e-14 (order 6) and 1e-16 (order 7) agree to 1.1e-14 at
t = 0.06 on paper-case1, past its first sliding onset; the enclosure's boxes are at least
3.6e-8 wide there (6.5e-11 at the narrowest early on).
"""

from __future__ import annotations

import sys
from pathlib import Path

import mpmath as mm
import numpy as np
import pytest
from flint import arb

import bearingcert.proofs.prefix.sliding as sliding_mod
import bearingcert.proofs.prefix.steps as steps_mod
from bearingcert.model import load_formation
from bearingcert.proofs.pattern.certificate import pattern_certificate
from bearingcert.proofs.prefix import closed_loop_field, enclose_transient
from bearingcert.proofs.prefix.certificate import error_upper, prefix_certificate
from bearingcert.tolerances import PREFIX_MAX_STEP

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mp_reference import MpLoop, bearing_errors, limex  # noqa: E402

FORMATIONS = Path(__file__).resolve().parents[1] / "formations"
LAMBDA = 8 / 13 - 1e-9  # the triangle's lambda_min(B_ff) = 8/13 (closed form), as in test_prefix
WINDOW = 0.06  # paper-case1: first sliding onset at t = 0.0244, then sliding


def _patch_everywhere(mp: pytest.MonkeyPatch, original, replacement) -> int:
    """Replace ``original`` by ``replacement`` in every prefix module that holds it by name."""
    n = 0
    for name, mod in list(sys.modules.items()):
        if name.startswith("bearingcert.proofs.prefix") and mod is not None:
            for attr, val in list(vars(mod).items()):
                if val is original:
                    mp.setattr(mod, attr, replacement)
                    n += 1
    return n


def _mp(x: arb) -> mm.mpf:
    """An exact mpf of an exact arb point (an end of a ball)."""
    m, e = x.man_exp()
    return mm.mpf((int(m), int(e)))


def _inside(ball: arb, v: mm.mpf) -> bool:
    return _mp(ball.lower()) <= v <= _mp(ball.upper())


@pytest.fixture(scope="module")
def pc1():
    """paper-case1's enclosure of [0, 0.06] (the certificate's step bound), with a sample of the
    plain steps' defects and of the equal-time bounds the run computed (spies: values unchanged)."""
    f = load_formation("paper-case1")
    loop = MpLoop(FORMATIONS / "paper-case1.yaml")
    assert list(f.follower_ids) == loop.followers  # the internal order is the spec's
    fld = closed_loop_field(f)
    x0 = f.initial[f.n_leaders:].ravel()
    lo, hi = np.nextafter(x0, -np.inf), np.nextafter(x0, np.inf)  # holds the exact decimals
    defects, tracks = [], []
    real_cd, real_tr = steps_mod.centre_defect, sliding_mod._tracking

    def spy_cd(fld_, t0, t1, x0_, x1_, skip=frozenset()):
        out = real_cd(fld_, t0, t1, x0_, x1_, skip)
        if out is not None and not skip and len(defects) < 400:
            defects.append((t0, t1, np.array(x0_), np.array(x1_), out))
        return out

    def spy_tr(V, e, hb, sign):
        out = real_tr(V, e, hb, sign)
        tracks.append((list(V), e, hb, sign, out))
        return out

    with pytest.MonkeyPatch.context() as mp:
        assert _patch_everywhere(mp, real_cd, spy_cd) >= 1
        assert _patch_everywhere(mp, real_tr, spy_tr) >= 1
        enc = enclose_transient(fld, lo, hi, WINDOW, max_step=PREFIX_MAX_STEP)
    return f, fld, loop, enc, defects, tracks


def test_paper_case1_through_its_first_onset_holds_the_50_digit_reference(pc1):
    """Every sampled node box and step tube of [0, 0.06] (dense through the onset and the layer,
    0.0243 to 0.0246) holds the reference; the tube of a step also holds it at both ends."""
    _, _, loop, enc, _, _ = pc1
    assert enc.complete and enc.reached == WINDOW and "in sliding coordinates" in enc.reason
    t = enc.times
    K = len(t) - 1
    layer = np.nonzero((t >= 0.0243) & (t <= 0.0246))[0]
    assert len(layer) >= 10
    idx = set(np.linspace(0, K, 16).astype(int)) | set(layer[np.linspace(0, len(layer) - 1, 16)
                                                           .astype(int)])
    after = np.nonzero(t > 0.0246)[0]
    idx |= set(after[:4]) | {K}
    idx = sorted(int(k) for k in idx)
    steps_ = [k for k in idx if k < K]
    samples = sorted([(float(t[k]), "node", k) for k in idx] + [(float(t[k + 1]), "node", k + 1)
                     for k in steps_] + [(0.5 * (float(t[k]) + float(t[k + 1])), "tube", k)
                                         for k in steps_])
    times = sorted({s[0] for s in samples})
    ref = dict(zip(times, limex(loop, times, tol=1e-14, k=6)))
    for tt, kind, k in samples:
        r = np.array([float(v) for v in ref[tt]])  # float(mpf) is nearest: margins are >= 6e-11
        boxes = [(enc.lo[k], enc.hi[k])] if kind == "node" else [(enc.tube_lo[k], enc.tube_hi[k])]
        if kind == "node":  # a node is the end of the steps around it: their tubes hold it too
            boxes += [(enc.tube_lo[q], enc.tube_hi[q]) for q in (k - 1, k) if 0 <= q < K]
        for lo, hi in boxes:
            bad = np.nonzero((r < lo) | (r > hi))[0]
            assert not len(bad), (tt, kind, k, bad, r[bad], lo[bad], hi[bad])
    # the window is what it claims: the reference has an edge in its layer at the end
    with mm.workdps(50):
        loop.setup()
        assert min(bearing_errors(loop, ref[times[-1]])) < 1e-3
        assert min(bearing_errors(loop, ref[times[0]])) > 0.05


def _hermite(t0, t1, x0, x1, m0, m1):
    """The centre's cubic Hermite interpolant in mpmath (exact from the floats)."""
    t0, t1 = mm.mpf(t0), mm.mpf(t1)
    h = t1 - t0
    P = [[mm.mpf(float(v)) for v in a] for a in (x0, x1, m0, m1)]

    def c(t):
        u = (t - t0) / h
        h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
        h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
        return [h00 * a + h10 * h * m + h01 * b + h11 * h * n for a, b, m, n in zip(*P)]

    return c


def _third_coefficient(loop, c, t):
    """``F'''(t)/6`` for ``F(t) = f(t, c(t))`` at 50 digits (5-point central difference, step
    1e-10: truncation about 1e-20 relative, rounding about 1e-20)."""
    d = mm.mpf(10) ** -10
    F = [loop.f(t + k * d, c(t + k * d)) for k in (-2, -1, 1, 2)]
    return [(F[3][r] - 2 * F[2][r] + 2 * F[1][r] - F[0][r]) / (2 * d**3) / 6
            for r in range(loop.N)]


def test_third_order_remainder_holds_the_reference_and_a_shrunk_one_does_not(pc1, monkeypatch):
    """docs/theory.md 16.6: the remainder coefficient ``q3`` of a step encloses the third Taylor
    coefficient of ``f(c(t), t)`` at every point of the step. Checked against the 50-digit
    field at both ends and the middle of sampled plain steps of paper-case1; the same function
    tampered (``q3`` shrunk by 10 %, monkeypatched) leaves the reference on some step, i.e.
    the check would see it. (Measured: the tamper does not make a whole enclosure of the
    triangle onset start leave the reference or refuse a step: the comparison's other bounds
    have the slack; so it is detected here, where it acts.)"""
    _, fld, loop, _, defects, _ = pc1
    assert len(defects) >= 100
    sample = defects[:: max(1, len(defects) // 12)]
    real = steps_mod.centre_defect

    def shrunk(*args, **kwargs):
        out = real(*args, **kwargs)
        if out is not None:
            out.q3 = [v * arb(0.9) for v in out.q3]
        return out

    caught = 0
    with mm.workdps(50):
        loop.setup()
        for t0, t1, x0, x1, dfc in sample:
            c = _hermite(t0, t1, x0, x1, fld.f(t0, x0), fld.f(t1, x1))
            tm = (mm.mpf(t0) + mm.mpf(t1)) / 2
            points = [mm.mpf(t0), tm, mm.mpf(t1)]
            truth = [_third_coefficient(loop, c, p) for p in points]
            for row in truth:
                for r, v in enumerate(row):
                    assert _inside(dfc.q3[r], v), (t0, t1, r, v, dfc.q3[r])
            assert _patch_everywhere(monkeypatch, real, shrunk) >= 1
            bad = steps_mod.centre_defect(fld, t0, t1, x0, x1)
            monkeypatch.undo()
            caught += any(not _inside(bad.q3[r], v) for row in truth for r, v in enumerate(row))
    assert caught >= len(sample) // 2, (caught, len(sample))


def _tracking_truth(V, e, hb, sign) -> mm.mpf:
    """``sup sign (V(s) - nu_c(s))`` over ``|s| <= h/2`` at 50 digits: ``V`` linear on equal
    substeps, ``nu_c`` the cubic with the mid coefficients; the maximum of a cubic on each
    substep at its ends and the real roots of its derivative."""
    e = [_mp(b.mid()) for b in e]
    h = _mp(hb.mid())
    n = len(V) - 1
    D = h / n
    g = lambda s, j: sign * (mm.mpf(V[j]) + (mm.mpf(V[j + 1]) - mm.mpf(V[j])) * (s - sa) / D  # noqa: E731
                             - (e[0] + s * (e[1] + s * (e[2] + s * e[3]))))
    best = -mm.inf
    for j in range(n):
        sa = -h / 2 + D * j
        cands = [sa, sa + D]
        # d/ds: slope - e1 - 2 e2 s - 3 e3 s^2 = 0
        slope = (mm.mpf(V[j + 1]) - mm.mpf(V[j])) / D
        A, B, C = 3 * e[3], 2 * e[2], e[1] - slope
        if A != 0:
            disc = B * B - 4 * A * C
            if disc >= 0:
                cands += [(-B + sgn * mm.sqrt(disc)) / (2 * A) for sgn in (1, -1)]
        elif B != 0:
            cands.append(-C / B)
        for s in cands:
            if sa <= s <= sa + D:
                best = max(best, g(s, j))
    return best


def test_equal_time_bound_holds_the_reference_and_a_shrunk_one_does_not(pc1, monkeypatch):
    """docs/theory.md 16.6 (i): the bound of ``sup sign (V - nu_c)`` (upper/lower function against
    the centre's cubic at equal times) is above the 50-digit maximum on every sampled sliding
    step of paper-case1; the function tampered (result times 0.9, monkeypatched) falls below
    the reference's maximum on some of them."""
    _, _, _, _, _, tracks = pc1
    assert len(tracks) >= 200
    real = sliding_mod._tracking
    caught = checked = 0
    with mm.workdps(50):
        for V, e, hb, sign, got in tracks[:: max(1, len(tracks) // 60)]:
            truth = _tracking_truth(V, e, hb, sign)
            assert truth <= mm.mpf(got), (V, sign, got, truth)
            assert _patch_everywhere(monkeypatch, real, lambda *a: real(*a) * 0.9) >= 1
            bad = sliding_mod._tracking(V, e, hb, sign)
            monkeypatch.undo()
            checked += 1
            caught += bool(mm.mpf(bad) < truth)
    assert caught >= 1, (caught, checked)


def test_the_certificate_reports_what_its_boxes_say():
    """triangle-onset: ``steps``, ``width_at_T``, ``stopped_at``, ``T`` and ``e_T_upper`` of the
    certificate (and of its persisted form) recomputed from the enclosure's own boxes; and the
    same for an enclosure stopped on its attempt budget."""
    f = load_formation("triangle-onset")
    c = prefix_certificate(f, pattern_certificate(f, LAMBDA), a=1.0, b=10.0, eps=1e-6)
    assert c.holds, c.reason
    enc = c.enclosure
    K = len(enc.times) - 1
    assert c.steps == enc.steps == K == len(enc.tube_lo) == len(enc.tube_hi)
    assert enc.times[0] == 0.0 and (np.diff(enc.times) > 0).all()
    assert c.T == enc.T == enc.reached == enc.times[-1]
    width = float(np.max(enc.hi[-1] - enc.lo[-1]))
    assert c.width_at_T == enc.width_at_end == width
    assert c.stopped_at is None and enc.stopped_at is None
    assert c.e_T_upper == error_upper(f, enc.lo[-1], enc.hi[-1])
    assert (enc.lo <= enc.hi).all() and (enc.tube_lo <= enc.tube_hi).all()
    d = c.to_dict()
    assert d["steps"] == K and d["stopped_at"] is None
    assert width <= d["width_at_T"] <= width * (1 + 1e-3)
    assert c.e_T_upper <= d["e_T_upper"] <= c.e_T_upper * (1 + 1e-3)
    # an enclosure stopped on its budget: what it reports is where its boxes end
    fld = closed_loop_field(f)
    x0 = f.initial[f.n_leaders:].ravel()
    cut = enclose_transient(fld, x0, x0, c.T, max_attempts=200)
    assert not cut.complete and cut.steps + cut.rejected == 200
    assert cut.stopped_at == cut.reached == cut.times[-1] < c.T
    assert cut.steps == len(cut.times) - 1 == len(cut.tube_lo)
    assert cut.width_at_end == float(np.max(cut.hi[-1] - cut.lo[-1]))


def test_keeping_the_frame_where_it_is_cheaper_narrows_the_box_inside_the_reference(pc1):
    """docs/theory.md 16.8: a fresh eigenbasis at every plain step wraps the error carried into
    it (about 2 % per step on paper-case1 before its first onset, a factor ~1800 by t = 0.02),
    while the old frame's coupling over a short step costs far less. ``frames="cheaper"``
    keeps the old frame where a float estimate says so: on [0, 0.015] the box at the end is
    more than 10 times narrower (measured 2.4e-7 against 4.2e-6, 93 steps against 307), and
    every sampled node and tube still holds the 50-digit reference."""
    from bearingcert.errors import ArgumentError

    f, fld, loop, _, _, _ = pc1
    x0 = f.initial[f.n_leaders:].ravel()
    lo, hi = np.nextafter(x0, -np.inf), np.nextafter(x0, np.inf)
    fresh = enclose_transient(fld, lo, hi, 0.015, max_step=PREFIX_MAX_STEP)
    cheap = enclose_transient(fld, lo, hi, 0.015, max_step=PREFIX_MAX_STEP, frames="cheaper")
    assert fresh.complete and cheap.complete
    assert cheap.width_at_end < fresh.width_at_end / 10
    K = len(cheap.times) - 1
    idx = sorted(set(np.linspace(0, K, 12).astype(int)))
    samples = [(float(cheap.times[k]), cheap.lo[k], cheap.hi[k]) for k in idx]
    samples += [(0.5 * float(cheap.times[k] + cheap.times[k + 1]), cheap.tube_lo[k],
                 cheap.tube_hi[k]) for k in idx if k < K]
    times = sorted({s[0] for s in samples})
    ref = dict(zip(times, limex(loop, times, tol=1e-14, k=6)))
    for t, blo, bhi in samples:
        r = np.array([float(v) for v in ref[t]])
        assert ((blo <= r) & (r <= bhi)).all(), t
    with pytest.raises(ArgumentError, match="frames"):
        enclose_transient(fld, lo, hi, 0.015, frames="stale")

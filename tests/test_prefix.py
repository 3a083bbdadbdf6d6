"""The validated transient (issue 20): enclosures against a 50-digit reference, and its attacks.

The reference is independent of bearingcert: the triangle's closed loop written out by hand in
mpmath and integrated by mpmath's Taylor-series ``odefun`` at 50 digits.
"""

from __future__ import annotations

import dataclasses
import json
import math

import mpmath as mm
import numpy as np
import pytest
import sympy as sp
from flint import arb

from bearingcert.proofs.pattern.certificate import pattern_certificate
from bearingcert.proofs.prefix import closed_loop_field, enclose_transient
from bearingcert.proofs.prefix.certificate import error_upper, prefix_certificate
from bearingcert.proofs.prefix.jets import Jet, NotEnclosable, compile_jet
from bearingcert.model import load_formation
from bearingcert.model import formation_from_dict

LAMBDA = 8 / 13 - 1e-9  # a proven lower bound: lambda_min(B_ff) = 8/13 (closed form)


_SOLUTIONS: dict = {}


def _mp_field():
    """The triangle's regularised closed loop, written out by hand in mpmath (the working dps)."""
    a, b, psit, eps = 1, 10, mm.mpf(1) / 2, mm.mpf(10) ** -6
    leaders = [(mm.mpf(0), mm.mpf(0)), (mm.mpf(2), mm.mpf(0))]
    tgt = (mm.mpf(1), mm.mpf(3) / 2)
    zs = []
    for lx, ly in leaders:  # z*_ij = (x*_j - x*_i)/||.|| for i the follower, j a leader
        dx, dy = lx - tgt[0], ly - tgt[1]
        n = mm.sqrt(dx * dx + dy * dy)
        zs.append((dx / n, dy / n))

    def F(t, X):
        x, y = X
        u = [mm.mpf(3) / 10 * mm.sin(x + t), mm.mpf(3) / 10 * mm.cos(y)]
        for (lx, ly), (zx, zy) in zip(leaders, zs):
            dx, dy = lx - x, ly - y
            n = mm.sqrt(dx * dx + dy * dy)
            xi = (dx / n - zx, dy / n - zy)
            q = xi[0] ** 2 + xi[1] ** 2
            for k in range(2):
                u[k] += a * xi[k] + b * psit**2 * xi[k] / (q + eps)
        return u

    return F


def _reference(x0, times, dps=50):
    """The triangle's regularised closed loop at 50 digits (hand-written, mpmath odefun).

    mpmath's ``odefun`` keeps its Taylor series, so one solution per start serves every test.
    """
    key = (tuple(float(v) for v in x0), dps)
    with mm.workdps(dps):
        if key not in _SOLUTIONS:
            _SOLUTIONS[key] = mm.odefun(_mp_field(), 0, [mm.mpf(v) for v in x0])
        sol = _SOLUTIONS[key]
        return [[sol(mm.mpf(float(t)))[k] for k in range(2)] for t in times]


# Dormand-Prince 5(4) (exact rational coefficients): the stiff reference through a sliding onset
_DP_C = [(0, 1), (1, 5), (3, 10), (4, 5), (8, 9), (1, 1), (1, 1)]
_DP_A = [[], [(1, 5)], [(3, 40), (9, 40)], [(44, 45), (-56, 15), (32, 9)],
         [(19372, 6561), (-25360, 2187), (64448, 6561), (-212, 729)],
         [(9017, 3168), (-355, 33), (46732, 5247), (49, 176), (-5103, 18656)],
         [(35, 384), (0, 1), (500, 1113), (125, 192), (-2187, 6784), (11, 84)]]
_DP_E = [(71, 57600), (0, 1), (-71, 16695), (71, 1920), (-17253, 339200), (22, 525), (-1, 40)]


def _stiff_reference(x0, times, dps=50, tol=1e-16):
    """The same closed loop through its boundary layer: adaptive Dormand-Prince 5(4) at ``dps``
    digits with the local error held below ``tol`` (steps down to the layer's time scale,
    about 1e-8; tol 1e-14 and 1e-18 agree to 1e-14 at t = 0.1 from (3.5, 2.5))."""
    with mm.workdps(dps):
        q = lambda r: mm.mpf(r[0]) / r[1]  # noqa: E731
        C = [q(c) for c in _DP_C]
        A = [[q(a) for a in row] for row in _DP_A]
        Er = [q(e) for e in _DP_E]
        F, tol_ = _mp_field(), mm.mpf(tol)
        t, x, h = mm.mpf(0), [mm.mpf(float(v)) for v in x0], mm.mpf(10) ** -6
        k1, out = F(t, x), []
        for T in times:
            T = mm.mpf(float(T))
            while t < T:
                hh = min(h, T - t)
                ks = [k1]
                for s in range(1, 7):
                    xs = [x[d] + hh * sum(A[s][j] * ks[j][d] for j in range(s)) for d in range(2)]
                    ks.append(F(t + C[s] * hh, xs))
                err = max(abs(hh * sum(Er[j] * ks[j][d] for j in range(7))) for d in range(2))
                if err <= tol_:
                    x = [x[d] + hh * sum(A[6][j] * ks[j][d] for j in range(6)) for d in range(2)]
                    t, k1 = t + hh, ks[6]
                fac = mm.mpf(9) / 10 * (tol_ / err) ** (mm.mpf(1) / 5) if err > 0 else 5
                h = hh * min(5, max(mm.mpf(1) / 5, fac))
            out.append(list(x))
        return out


@pytest.fixture(scope="module")
def far():
    f = load_formation("triangle-far")
    fld = closed_loop_field(f)
    x0 = np.array([1.0, 4.0])
    enc = enclose_transient(fld, x0, x0, 0.122)
    return f, fld, enc


def test_every_enclosure_contains_the_50_digit_reference(far):
    """Node boxes and step tubes of the far start hold the mpmath solution (the issue's test)."""
    _, _, enc = far
    assert enc.complete and enc.steps > 50
    idx = np.linspace(0, len(enc.times) - 1, 12).astype(int)
    ref = _reference([1, 4], enc.times[idx])
    for k, r in zip(idx, ref):
        for d in range(2):
            assert enc.lo[k, d] <= r[d] <= enc.hi[k, d], (enc.times[k], d)
    # inside steps: the tube of step k covers [t_k, t_{k+1}]
    mids = [0.5 * (enc.times[k] + enc.times[k + 1]) for k in idx[:-1]]
    for k, r in zip(idx[:-1], _reference([1, 4], mids)):
        for d in range(2):
            assert enc.tube_lo[k, d] <= r[d] <= enc.tube_hi[k, d]
    # and it is tight: the width is what the certificate needs, not a vacuous box
    assert enc.width_at_end < 1e-3


def test_a_box_of_starts_is_enclosed_with_every_corner_inside():
    f = load_formation("triangle-far")
    fld = closed_loop_field(f)
    lo, hi = np.array([1.0 - 1e-4, 4.0 - 1e-4]), np.array([1.0 + 1e-4, 4.0 + 1e-4])
    enc = enclose_transient(fld, lo, hi, 0.05)
    assert enc.complete
    corners = [(lo[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    k = len(enc.times) - 1
    for c in corners:
        r = _reference(c, [enc.times[k]], dps=20)[0]
        assert all(enc.lo[k, d] <= r[d] <= enc.hi[k, d] for d in range(2))
    # the start box itself is the first node's box
    assert (enc.lo[0] <= lo).all() and (enc.hi[0] >= hi).all()


def test_far_triangle_is_certified_and_the_suffix_takes_the_enclosure_bound(far):
    f, _, _ = far
    pat = pattern_certificate(f, LAMBDA)
    assert not pat.holds and pat.e0_upper >= pat.radius  # outside every ball: 2.5 > r_sigma
    c = prefix_certificate(f, pat, a=1.0, b=10.0, eps=1e-6)
    assert c.holds, c.reason
    assert c.e_T_upper < pat.radius == pytest.approx(math.sqrt(13) / 2)
    assert c.suffix.holds and c.suffix.r == c.e_T_upper
    # the envelope: the tube on [0, T], the suffix's envelope (shifted to T) after
    t = np.array([0.0, 0.06, c.T, c.T + 1.0, c.T + 20.0])
    env = c.envelope(t)
    assert env[0] >= 2.5 and env[1] < 2.5
    assert env[3] == pytest.approx(c.suffix.envelope(np.array([1.0]), c.e_T_upper)[0])
    assert env[4] < env[3] < c.e_T_upper


def test_enclosure_at_T_bounds_the_reference_error():
    """``error_upper`` over the final box is above the exact error of the reference."""
    f = load_formation("triangle-far")
    pat = pattern_certificate(f, LAMBDA)
    c = prefix_certificate(f, pat, a=1.0, b=10.0, eps=1e-6)
    r = _reference([1, 4], [c.T])[0]
    exact = math.sqrt((float(r[0]) - 1) ** 2 + (float(r[1]) - 1.5) ** 2)
    assert exact <= c.e_T_upper < exact + 1e-3


def _onset_start():
    f = load_formation("triangle-far")
    spec = f.spec.model_dump(mode="json", exclude_none=True)
    spec["robots"][2]["initial"] = [3.5, 2.5]
    return formation_from_dict(spec)


def test_without_the_sliding_aware_step_a_sliding_onset_stops_the_enclosure():
    """The start (3.5, 2.5) slides on edge 1-3 at t = 0.0899 before it reaches the ball
    (t = 0.2145): the plain step (16.2) alone stops there and says so."""
    fld = closed_loop_field(_onset_start())
    x0 = np.array([3.5, 2.5])
    enc = enclose_transient(fld, x0, x0, 0.2, sliding=0.0)
    assert not enc.complete and 0.08 < enc.stopped_at < 0.0905
    # it stops there on a step it cannot prove, or earlier on the crawl rule (PREFIX_CRAWL)
    assert enc.reached == enc.times[-1] == enc.stopped_at
    assert "could not pass" in enc.reason or "would need about" in enc.reason
    assert len(enc.tube_lo) == len(enc.times) - 1


@pytest.fixture(scope="module")
def onset():
    fld = closed_loop_field(_onset_start())
    x0 = np.array([3.5, 2.5])
    return enclose_transient(fld, x0, x0, 0.1)


def test_the_sliding_aware_step_passes_the_onset_inside_the_50_digit_reference(onset):
    """Through the onset (0.0899) and 0.01 of sliding: every sampled node box and step tube
    holds the 50-digit Dormand-Prince solution resolved through the boundary layer."""
    enc = onset
    assert enc.complete and "in sliding coordinates" in enc.reason
    near = np.nonzero((enc.times > 0.0895) & (enc.times < 0.0901))[0]
    idx = sorted(set(np.linspace(0, len(enc.times) - 1, 10).astype(int)) |
                 set(near[np.linspace(0, len(near) - 1, 8).astype(int)]))
    mids = [0.5 * (enc.times[k] + enc.times[k + 1]) for k in idx[:-1]]
    times = sorted([(float(enc.times[k]), "node", k) for k in idx] +
                   [(m, "tube", k) for m, k in zip(mids, idx[:-1])])
    ref = _stiff_reference([3.5, 2.5], [t for t, _, _ in times])
    for (t, kind, k), r in zip(times, ref):
        lo, hi = (enc.lo[k], enc.hi[k]) if kind == "node" else (enc.tube_lo[k], enc.tube_hi[k])
        for d in range(2):
            assert lo[d] <= r[d] <= hi[d], (t, kind, d)
    # the layer is passed, not papered over: the width after it (8.7e-5 at t = 0.1; 3e-4
    # before the third-order defect) is within the approach's inherent factor of about 80
    # (||xi|| from 0.08 to the layer) of the width before it (1.7e-6 at t = 0.085)
    k = int(np.searchsorted(enc.times, 0.085))
    assert np.max(enc.hi[-1] - enc.lo[-1]) < 80 * np.max(enc.hi[k] - enc.lo[k]) < 2e-4
    # the 50-digit reference agrees with the (independent) Taylor reference before the onset
    a = _stiff_reference([3.5, 2.5], [0.05])[0]
    b = _reference([3.5, 2.5], [0.05], dps=20)[0]
    assert all(abs(float(a[d] - b[d])) < 1e-12 for d in range(2))


def test_the_onset_start_is_certified_by_the_hybrid_certificate():
    """Certified, and the whole enclosure of [0, T] (onset at 0.0899, sliding to T = 0.2145)
    holds the 50-digit Dormand-Prince solution at sampled nodes and inside sampled steps."""
    g = _onset_start()
    pat = pattern_certificate(g, LAMBDA)
    assert not pat.holds and pat.e0_upper >= pat.radius  # outside every ball
    c = prefix_certificate(g, pat, a=1.0, b=10.0, eps=1e-6)
    assert c.holds, c.reason
    assert 0.0899 < c.T and c.stopped_at is None and c.e_T_upper < pat.radius
    enc = c.enclosure
    idx = sorted(set(np.linspace(0, len(enc.times) - 2, 14).astype(int)))
    times = sorted([(float(enc.times[k]), "node", k) for k in idx] + [(float(enc.times[-1]),
                   "node", len(enc.times) - 1)] +
                   [(0.5 * (enc.times[k] + enc.times[k + 1]), "tube", k) for k in idx])
    ref = _stiff_reference([3.5, 2.5], [t for t, _, _ in times])
    for (t, kind, k), r in zip(times, ref):
        lo, hi = (enc.lo[k], enc.hi[k]) if kind == "node" else (enc.tube_lo[k], enc.tube_hi[k])
        for d in range(2):
            assert lo[d] <= r[d] <= hi[d], (t, kind, d)


# a sliding state of the onset start (t = 0.095): edge length, gain, other forces' normal part
_U, _C, _A, _EPS, _G = 3.88, 2.5, 1.0, 1e-6, 2.6


def _rate(G=_G):
    from bearingcert.proofs.prefix.comparison import own_rate

    u, c, a, eps = arb(_U), arb(_C), arb(_A), arb(_EPS)
    return lambda v: own_rate(v, u, c, a, eps, 1) + arb(G)


def _barrier_roots():
    """The ends of the barrier range in closed form at 50 digits: (a + c/(w + eps)) s = G with
    s = nu/u = sin(theta), w = 2 - 2 cos(theta) (nu' < 0 at nu = u s exactly between them)."""
    with mm.workdps(50):
        def g(s):
            w = 2 - 2 * mm.sqrt(1 - s * s)
            return (_A + _C / (w + mm.mpf(_EPS))) * s - _G
        lo = mm.findroot(g, mm.mpf(_G) * _EPS / _C)
        hi = mm.findroot(g, (mm.mpf("0.5"), mm.mpf("0.99")), solver="bisect")
        return float(lo) * _U, float(hi) * _U


def test_a_constant_barrier_is_proven_exactly_inside_its_valid_range():
    """The barrier {nu <= eta} (the lead's idea (b), the constant upper function): the check
    accepts it inside the closed-form range and refuses it outside, and the sketch's sufficient
    condition c sqrt(w)(1 - w/4) > F (w + eps) (a dropped) lies inside the proven range."""
    from bearingcert.proofs.prefix.comparison import slope_gap

    lo, hi = _barrier_roots()
    hs = arb(1e-4)
    for nu, ok in ((0.9 * lo, False), (1.1 * lo, True), (0.5 * hi, True), (0.9 * hi, True),
                   (1.02 * hi, False), (-1.1 * lo, False)):
        assert (slope_gap(nu, nu, hs, _rate()) < 0) is ok, (nu, lo, hi)
    for eta in (1e-11, 1e-8, 1e-4, 0.1, 0.5):
        if _C * math.sqrt(eta) * (1 - eta / 4) > _G * (eta + _EPS):
            s = math.sqrt(eta * (1 - eta / 4))
            assert slope_gap(_U * s, _U * s, hs, _rate()) < 0, eta


def test_an_upper_function_from_an_underestimated_force_is_refused():
    """A float guess made with the other forces 10 % too small is not an upper function of the
    true equation: the check refuses it; the step's own answer is what the check proved."""
    from bearingcert.proofs.prefix import comparison as sliding

    v0, h = 4e-6, 1e-5
    rate = _rate()
    phi_true = lambda v: sliding._phi_float(v, _U, _C, _A, _EPS, 1, _G)  # noqa: E731
    phi_low = lambda v: sliding._phi_float(v, _U, _C, _A, _EPS, 1, 0.9 * _G)  # noqa: E731
    low = sliding._guess(v0, h, phi_low, _U)
    true = sliding._guess(v0, h, phi_true, _U)
    assert low < true
    assert not slope_gap_ok(low, v0, h, rate)
    got = sliding.normal_upper(v0, arb(_G), arb(_U), arb(_C), arb(_A), arb(_EPS), 1, arb(h))
    # its pieces (16 first, comparison._SUBSTEPS) end below a one-piece implicit guess with
    # the true force: the first-order loss of one piece's slope is what they cut
    assert got is not None and low < true and got[0] < true
    # and it is above the scalar equation's own solution (50 digits, mpmath odefun), tightly
    with mm.workdps(50):
        def rhs(t, v):
            s_ = v / _U
            w = 2 - 2 * mm.sqrt(1 - s_ * s_)
            return -(_A + _C / (w + mm.mpf(_EPS))) * s_ + _G
        exact = float(mm.odefun(rhs, 0, mm.mpf(v0))(mm.mpf(h)))
    assert exact <= got[0] < 1.01 * exact


def slope_gap_ok(v1, v0, h, rate):
    from bearingcert.proofs.prefix.comparison import slope_gap

    return slope_gap(v0, v1, arb(h), rate) < 0


def test_pattern_certificate_from_a_given_error_bound():
    f = load_formation("triangle-far")
    inside = pattern_certificate(f, LAMBDA, e0_upper=1.7)
    outside = pattern_certificate(f, LAMBDA, e0_upper=1.9)
    bad = pattern_certificate(f, LAMBDA, e0_upper=float("nan"))
    assert inside.holds and inside.r == pytest.approx(1.7)
    assert not outside.holds and "outside" in outside.reason
    assert not bad.holds and "not proven" in bad.reason


def test_a_box_around_a_leader_is_not_enclosable():
    fld = closed_loop_field(load_formation("triangle-far"))
    box = [arb(0, 0.01), arb(0, 0.01)]  # the follower may sit on leader 1
    with pytest.raises(NotEnclosable):
        fld.f_ball(box, arb(0))
    with pytest.raises(NotEnclosable):
        fld.jacobian_ball(box, arb(0))


def test_ball_field_and_jacobian_contain_the_float_ones():
    """At a point the ball field and Jacobian contain the float field and a sympy Jacobian."""
    f = load_formation("paper-case1")
    fld = closed_loop_field(f)
    x = f.initial[f.n_leaders:].ravel() * 0.5 + f.targets[f.n_leaders:].ravel() * 0.5
    X = [arb(float(v)) for v in x]
    fb = fld.f_ball(X, arb(0.3))
    ff = fld.f(0.3, x)
    J, ft = fld.jacobian_ball(X, arb(0.3))
    Jf = fld.jacobian(0.3, x)
    for r in range(len(x)):
        assert abs(float(fb[r].mid()) - ff[r]) < 1e-9 * max(1, abs(ff[r]))
        for c in range(len(x)):
            assert abs(float(J[r][c].mid()) - Jf[r, c]) < 1e-5 * max(1, abs(Jf[r, c]))
    # d f / d t by central differences in floats
    h = 1e-6
    fd = (fld.f(0.3 + h, x) - fld.f(0.3 - h, x)) / (2 * h)
    assert np.allclose([float(v.mid()) for v in ft], fd, rtol=1e-5, atol=1e-7)


def test_jets_differentiate_what_sympy_differentiates():
    x, t = sp.symbols("x t")
    expr = sp.sin(x * t) / (1 + x**2) + sp.sqrt(2 + sp.cos(t)) * sp.exp(-x)
    f = compile_jet(expr, [x, t])
    out = f(Jet.variable(arb(0.7), 0, 2), Jet.variable(arb(1.3), 1, 2))
    for k, s in enumerate((x, t)):
        want = float(sp.diff(expr, s).subs({x: 0.7, t: 1.3}))
        assert out.grad[k].contains(arb(want).mid()) or abs(float(out.grad[k].mid()) - want) < 1e-14
    with pytest.raises(NotEnclosable):
        compile_jet(sp.log(x), [x])(Jet.variable(arb(0, 1), 0, 1))


def test_moving_leaders_are_not_attempted():
    f = load_formation("paper-case2")
    pat = pattern_certificate(f, 0.05, vtilde=0.2)
    c = prefix_certificate(f, pat, a=f.gains[0], b=f.gains[1], eps=1e-6)
    assert not c.holds and not c.attempted and "fixed leaders" in c.reason
    with pytest.raises(ValueError, match="fixed leaders"):
        closed_loop_field(f)


def test_error_upper_is_an_upper_bound():
    f = load_formation("triangle-far")
    lo, hi = np.array([0.9, 3.9]), np.array([1.2, 4.1])
    e = error_upper(f, lo, hi)
    worst = max(math.hypot(x - 1, y - 1.5) for x in (0.9, 1.2) for y in (3.9, 4.1))
    assert worst <= e < worst + 1e-12


def test_certify_cli_certifies_the_far_start_and_writes_the_prefix(tmp_path):
    from typer.testing import CliRunner

    from bearingcert.cli.app import app

    res = CliRunner().invoke(app, ["certify", "triangle-far", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    d = json.loads((tmp_path / "triangle-far" / "certificate.json").read_text())
    assert d["verdict"] == "certified"
    p = d["apriori"]["prefix"]
    assert p["holds"] and p["stopped_at"] is None and 0 < p["T"] < 0.2
    assert p["width_at_T"] < 1e-3 and p["steps"] > 0 and "ball arithmetic" in p["method"]
    assert "validated transient" in d["apriori"]["certified_by"]
    roles = {c["key"]: (c["status"], c["role"]) for c in d["checks"]}
    assert roles["prefix"] == ("pass", "proof")
    assert roles["pattern"][1] == "evidence" and roles["corroboration"][0] == "pass"


def test_an_enclosure_is_not_reported_past_what_it_proved():
    """Asked for T beyond where it can go, the enclosure's boxes end where it stopped."""
    f = load_formation("triangle-far")
    fld = closed_loop_field(f)
    x0 = np.array([3.5, 2.5])
    enc = enclose_transient(fld, x0, x0, 0.2, max_attempts=300)
    assert not enc.complete and enc.reached == enc.times[-1] == enc.stopped_at < 0.2
    assert len(enc.tube_lo) == len(enc.times) - 1 == enc.steps and "300 step" in enc.reason


def test_replace_keeps_the_dataclass_shape():
    c = prefix_certificate(load_formation("triangle-far"),
                           pattern_certificate(load_formation("triangle-far"), LAMBDA),
                           a=1.0, b=10.0, eps=1e-6)
    d = dataclasses.replace(c, holds=False)
    assert np.isnan(d.envelope(np.array([0.0]))).all()


def test_a_result_is_not_reused_for_another_start_or_horizon():
    """Formations changed in memory keep their spec's sha256: the prefix's cache must still
    tell them apart (a stale T or enclosure for another start would be a false proof)."""
    f = load_formation("triangle-far")
    pat = pattern_certificate(f, LAMBDA)
    first = prefix_certificate(f, pat, a=1.0, b=10.0, eps=1e-6)
    spec = f.spec.model_dump(mode="json", exclude_none=True)
    spec["robots"][2]["initial"] = [3.5, 2.5]
    other = formation_from_dict(spec)
    moved = dataclasses.replace(other, sha256=f.sha256)  # same hash, another start
    again = prefix_certificate(moved, pattern_certificate(moved, LAMBDA), a=1.0, b=10.0,
                               eps=1e-6)
    assert first.holds and again.T != first.T and again.steps != first.steps
    spec["robots"][2]["initial"] = [1, 4]
    spec["simulation"]["horizon"] = 0.05  # too short to reach the ball: T is not found
    short = dataclasses.replace(formation_from_dict(spec), sha256=f.sha256)
    late = prefix_certificate(short, pat, a=1.0, b=10.0, eps=1e-6)
    assert not late.holds and late.T is None


def test_law_3_itself_is_not_enclosed():
    """eps = 0 (fuzz case 1000454 of issue 18: a start on its target bearing gave 0/0 in the
    float centre and a traceback): the field is singular at xi_k = 0, so not attempted."""
    f = load_formation("triangle-far")
    c = prefix_certificate(f, pattern_certificate(f, LAMBDA), a=1.0, b=10.0, eps=0.0)
    assert not c.holds and not c.attempted and "eps > 0" in c.reason


def test_a_float_failure_of_the_centre_is_not_proven_never_a_traceback(monkeypatch):
    """Fuzz case 1000426: psi not finite along the float centre raised 'array must not contain
    infs or NaNs' out of the eigenbasis; any float failure is a transient not proven."""
    import bearingcert.proofs.prefix.certificate as pc

    f = load_formation("triangle-far")
    pat = pattern_certificate(f, LAMBDA)
    real = pc.closed_loop_field

    def nan_field(*args, **kwargs):
        fld = real(*args, **kwargs)
        monkeypatch.setattr(fld, "f", lambda t, x: np.full(np.size(x), np.nan))
        return fld

    monkeypatch.setattr(pc, "closed_loop_field", nan_field)
    pc._MEMO.clear()
    c = prefix_certificate(f, pat, a=1.0, b=10.0, eps=1e-6)
    assert not c.holds and c.reason.startswith(("not attempted", "not proven", "the enclosure"))
    pc._MEMO.clear()


def test_the_transient_keeps_to_an_enclosing_search_deadline():
    """Fuzz case 1000120 ran past its 60 s wall inside the transient: its budget is never
    beyond the caller's search deadline, and a budget spent is said, not certified."""
    from bearingcert.symbolic.cas import search_time_budget
    import bearingcert.proofs.prefix.certificate as pc

    f = load_formation("paper-case1")
    pat = pattern_certificate(f, 0.05)
    pc._MEMO.clear()
    with search_time_budget(0.3):
        c = prefix_certificate(f, pat, a=f.gains[0], b=f.gains[1], eps=1e-6)
    # where a time budget stopped it depends on the machine: never kept for the next caller
    assert not pc._MEMO
    pc._MEMO.clear()
    assert not c.holds
    assert "budget" in c.reason


def test_the_work_budget_not_the_clock_decides_where_an_enclosure_stops():
    # under load the wall-time budget made bipyramid-3d stop earlier in one process than in
    # another; the attempt budget binds first and is the same on every machine
    from bearingcert.proofs.prefix.enclosure import enclose_transient
    from bearingcert.proofs.prefix.field import closed_loop_field

    f = load_formation("triangle-far")
    fld = closed_loop_field(f)
    x0 = f.initial[f.n_leaders:].ravel()
    runs = [enclose_transient(fld, x0, x0, 0.122, max_step=1e-3, max_attempts=40)
            for _ in range(2)]
    assert [r.steps for r in runs] == [40, 40] and not runs[0].complete
    assert runs[0].stopped_at == runs[1].stopped_at and "40 step attempts" in runs[0].reason
    assert enclose_transient(fld, x0, x0, 0.122, max_step=1e-3).complete   # 99 steps



def test_the_budget_counts_this_threads_effort_not_the_wall_clock():
    """CI: three certificates side by side on two cores, one fresh bipyramid-3d stopped at
    t = 0.001598 instead of 0.001619 (its wall-time budget bound). The budget now counts this
    thread's CPU time: a field whose evaluations wait (as a loaded machine makes them) costs
    wall time, not effort, and the enclosure is the same as an unhindered one."""
    import time as _time

    from bearingcert.symbolic.cas import search_clock
    from bearingcert.proofs.prefix.field import closed_loop_field as clf

    x0 = np.array([1.0, 4.0])
    counted = clf(load_formation("triangle-far"))
    inner, calls = counted.f, []
    counted.f = lambda t, x: calls.append(t) or inner(t, x)
    cpu = search_clock()
    free = enclose_transient(counted, x0, x0, 0.05, max_step=1e-3)
    # waking from a wait costs some CPU itself (measured: about 2.5 x the free run's effort
    # with 471 waits), hence the margin; the waits alone add up to twice the budget
    budget = 6 * (search_clock() - cpu) + 0.5
    pause = 2 * budget / len(calls)

    slowed = clf(load_formation("triangle-far"))
    slowed.f = lambda t, x: _time.sleep(pause) or inner(t, x)
    held = enclose_transient(slowed, x0, x0, 0.05, max_step=1e-3, time_budget=budget)
    assert free.complete and held.complete and held.steps == free.steps
    assert np.array_equal(held.hi, free.hi) and np.array_equal(held.lo, free.lo)


def test_a_crawling_enclosure_stops_on_its_attempts_not_the_clock(monkeypatch):
    """The crawl rule (tolerances.PREFIX_CRAWL) reads only the attempts' times: a steady 1e-6
    per attempt stops (with the projected count), a crawl that speeds up again does not, and
    an enclosure stopped by it stops at the same attempt on every run."""
    import bearingcert.proofs.prefix.enclosure as pe

    window, factor = pe.PREFIX_CRAWL
    slow = [1e-6 * k for k in range(window + 1)]
    why = pe._crawling(slow, 1.0, 3000)
    assert why is not None and "1e+06" in why and f"{factor:g} times" in why
    # need = (1 - 3e-4) / 1e-6 ~ 1e6 steps: not stopped when the budget times factor exceeds it
    assert pe._crawling(slow, 1.0, int(1.1e6 / factor)) is None
    assert pe._crawling(slow[:-1], 1.0, 3000) is None          # fewer attempts than the window
    fast = slow + [slow[-1] + 1e-3 * k for k in range(1, window // 2)]
    assert pe._crawling(fast, 1.0, 3000) is None
    monkeypatch.setattr(pe, "PREFIX_CRAWL", (20, 1.0))
    fld = closed_loop_field(load_formation("triangle-far"))
    x0 = np.array([1.0, 4.0])
    runs = [enclose_transient(fld, x0, x0, 0.122, max_step=1e-3, max_attempts=40)
            for _ in range(2)]
    assert not runs[0].complete and runs[0].steps == runs[1].steps == 20
    assert runs[0].stopped_at == runs[1].stopped_at == runs[0].reached
    assert "more than 1 times its whole budget of 40 attempts" in runs[0].reason


def test_the_memo_never_answers_for_a_freed_balls_data():
    """CI twice: bipyramid-3d certified in one process after other tests stopped its transient
    at another time than a fresh process did. The memo's key holds ``id(pattern.data)``; once
    that data was freed, another pattern's data could take its address and get the old answer.
    The entry now keeps the data alive, so no later pattern's data has an id in the memo."""
    import gc

    import bearingcert.proofs.prefix.certificate as pc

    f = load_formation("triangle-far")
    pc._MEMO.clear()
    first = pattern_certificate(f, LAMBDA)
    prefix_certificate(f, first, a=1.0, b=10.0, eps=1e-6, max_step=2e-3)
    held = {key[-1] for key in pc._MEMO}
    # the invariant: every id in a key is the id of an object the memo itself keeps alive
    assert held and all(isinstance(v, tuple) and id(v[0]) == key[-1]
                        for key, v in pc._MEMO.items())
    del first
    gc.collect()
    for _ in range(30):
        again = pattern_certificate(f, LAMBDA)
        assert id(again.data) not in held
        del again
    pc._MEMO.clear()

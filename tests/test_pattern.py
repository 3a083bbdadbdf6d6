"""The sliding-pattern certificate (bearingcert.proofs.pattern, docs/theory.md section 15).

Closed forms on the triangle, an independent float search (kernels by SVD, no penalty) to
hold the proven constants against, and a falsification test: the closed loop written out
here from the paper's equations, its dV/dt at states that slide on a pattern (law (3)) or
nearly slide (regularised law), for the worst admissible psi, against the proven rate.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import bearingcert.proofs.pattern.certificate as pattern_certificate_module
import bearingcert.proofs.pattern.search as pattern_search_module
from bearingcert.proofs.ball import follower_edges
from bearingcert.proofs.pattern import pattern_certificate, pattern_data
from bearingcert.proofs.pattern.search import _verified_shifts
from bearingcert.rigidity import analyze_rigidity
from bearingcert.model import load_formation


def _data(name):
    f = load_formation(name)
    lam = analyze_rigidity(f).lambda_min_lower_bound
    return f, lam, pattern_data(f, lam)


def _float_search(f, r, supports=True):
    """kappa_P(r) and alpha(r) by brute force in floats: kernels by SVD (a second method)."""
    X, p, nl = f.targets, f.dimension, f.n_leaders
    nf = f.n - nl
    N = p * nf
    idx, both = follower_edges(f)
    C, s = [], []
    for k in idx.tolist():
        t, h = f.edges[k]
        y = X[h] - X[t]
        z = y / np.linalg.norm(y)
        P = np.eye(p) - np.outer(z, z)
        Ck = np.zeros((p, N))
        if h >= nl:
            Ck[:, (h - nl) * p:(h - nl + 1) * p] += P
        if t >= nl:
            Ck[:, (t - nl) * p:(t - nl + 1) * p] -= P
        C.append(Ck)
        s.append(np.linalg.norm(y))
    s, c = np.array(s), np.where(both, math.sqrt(2), 1.0)
    B = sum(Ck.T @ Ck for Ck in C)
    yhat = max((s + c * r) ** 2 / (2 * s + c * r))
    out = []
    for bits in range(2 ** len(C) - 1):
        Z = [k for k in range(len(C)) if bits >> k & 1]
        if Z:
            _, sv, vt = np.linalg.svd(np.vstack([C[k] for k in Z]))
            rank = int((sv > 1e-9).sum())
            Q = vt[rank:].T
        else:
            Q = np.eye(N)
        if Q.shape[1] == 0:
            continue
        mu = np.linalg.eigvalsh(Q.T @ B @ Q)[0]
        nZ = sum(np.linalg.norm(Q[i * p:(i + 1) * p]) > 1e-9 for i in range(nf)) if supports \
            else nf
        sig = sum(2 * s[k] - c[k] * r for k in range(len(C)) if k not in Z)
        out.append((nZ * yhat / (mu * sig), Z, Q, mu, nZ, sig))
    return out, yhat


def test_triangle_closed_forms():
    """Two leaders (0,0), (2,0), follower (1,1.5): kappa_P(r) = Yhat(r) / (mu (2 s - r)),
    mu = 144/169 (one edge sliding), lambda = 8/13 (none), s = sqrt(13)/2."""
    f, lam, d = _data("triangle-constant")
    assert 8 / 13 * 0.998 <= lam <= 8 / 13  # a proven lower bound, not the value
    s = math.sqrt(13) / 2
    for r in (0.0, 0.5, 1.0, 1.7):
        yhat = (s + r) ** 2 / (2 * s + r)
        exact = max(yhat / (144 / 169 * (2 * s - r)), yhat / (8 / 13 * 2 * (2 * s - r)))
        got = d.kappa(r)
        assert exact <= got <= exact * (1 + 1e-6), (r, got, exact)
    assert abs(d.kappa(0.0) - 169 / 576) < 1e-6
    assert d.r_sigma <= s and d.r_sigma > s * (1 - 1e-12)
    assert d.supports_exact and d.patterns == 3


def test_square_closed_form():
    """The square (leaders (0,0), (1,0); followers (1,1), (0,1); K4). The worst pattern at
    r = 0 is Z = {3-4, 1-3, 2-4}: e3 = alpha (1, 1), e4 = alpha (-1, 1), so N(Z) is one line,
    n_Z = 2, mu_Z = (e3x^2 + e4x^2) / ||e||^2 = 1/2 (only the verticals 2-3 and 4-1 see it),
    Sigma = 2 + 2 = 4, Yhat(0) = sqrt(2)/2: kappa_P(0) = 2 (sqrt2/2) / (1/2 * 4) = 1/sqrt(2)."""
    f, lam, d = _data("square")
    assert abs(d.kappa(0.0) - 2 ** -0.5) < 1e-6 and d.kappa(0.0) >= 2 ** -0.5
    assert sorted(d.worst(0.0)) == ["1-3", "2-4", "3-4"]
    k = int(np.argmax(d.kappa_all(0.0)))
    assert d.n_upper[k] == 2 and abs(d.mu_lower[k] - 0.5) < 1e-6 and d.mu_lower[k] <= 0.5


@pytest.mark.parametrize("name,kappa0,supports", [("square", 0.707, True),
                                                  ("triangle-constant", 0.293, True),
                                                  ("paper-case1", 3.027, True)])
def test_proven_kappa_against_an_independent_float_search(name, kappa0, supports):
    """Sound (never below the float value) and sharp (within 1e-5: the penalty t = 2^20 leaves
    m_t a little below mu_Z); paper-case1's supports are exact in its algebraic field
    (THEORY.md's float prototype: 3.03 at r = 0, 7.94 just below r_sigma)."""
    f, lam, d = _data(name)
    for r in (0.0, 0.5 * d.r_sigma, d.r_sigma):
        ref, _ = _float_search(f, r, supports)
        k_ref = max(x[0] for x in ref)
        assert k_ref * (1 - 1e-9) <= d.kappa(r) <= k_ref * (1 + 1e-5), (r, d.kappa(r), k_ref)
    assert abs(d.kappa(0.0) - kappa0) < 1e-3
    assert d.exact_ranks


def _dV(f, e, a, b, psit, eps):
    """dV/dt of the closed loop written out from the paper: law (3) for eps = 0 (Psi(0) = 0),
    the regularised law otherwise; psi_i = psit e_i / ||e_i|| (the worst admissible)."""
    X, nl, p = f.targets, f.n_leaders, f.dimension
    x = X.copy()
    x[nl:] += e.reshape(-1, p)
    u = np.zeros_like(x)
    for i, j in f.edges:
        y, ys = x[j] - x[i], X[j] - X[i]
        xi = y / np.linalg.norm(y) - ys / np.linalg.norm(ys)
        n2 = float(xi @ xi)
        if eps == 0:
            comp = np.zeros(p) if n2 < 1e-24 else psit ** 2 * xi / n2
        else:
            comp = psit ** 2 * xi / (n2 + eps)
        term = a * xi + b * comp
        u[i] += term
        u[j] -= term
    ef = e.reshape(-1, p)
    nrm = np.linalg.norm(ef, axis=1, keepdims=True)
    psi = np.where(nrm > 0, psit * ef / np.maximum(nrm, 1e-300), 0.0)
    return float(np.sum(ef * (u[nl:] + psi)))


@pytest.mark.parametrize("name", ["triangle-constant", "square"])
def test_falsification_sliding_and_generic_states(name):
    """8,000 states: on every pattern's kernel (law (3) slides there), generic states in the
    ball, and near-sliding states on the annulus for the regularised law; every dV/dt is at
    most -alpha V for the worst psi, whatever psitilde."""
    f, lam, d = _data(name)
    a, b = (float(v) for v in f.gains)
    rng = np.random.default_rng(7)
    r = 0.97 * d.r_sigma
    alpha = d.rate(r, a, b)
    assert alpha > 0
    ref, _ = _float_search(f, r)
    N = f.dimension * f.n_followers
    # ratio = -dV/dt / (alpha V): at least 1 for every state means dV/dt <= -alpha V
    ratios = []
    for _ in range(2000):
        _, Z, Q, *_ = ref[rng.integers(len(ref))]
        e = Q @ rng.normal(size=Q.shape[1])
        e *= rng.uniform(0.05, 1.0) * r / np.linalg.norm(e)
        for psit in (0.1, 1.0, 10.0):
            ratios.append(-_dV(f, e, a, b, psit, 0.0) / (alpha * (e @ e) / 2))
        g = rng.normal(size=N)
        g *= rng.uniform(0.05, 1.0) * r / np.linalg.norm(g)
        ratios.append(-_dV(f, g, a, b, 1.0, 0.0) / (alpha * (g @ g) / 2))
    assert min(ratios) >= 1 - 1e-9, min(ratios)
    # the regularised law on the annulus [R, r], states close to a pattern's kernel
    eps = 1e-6
    got = pattern_certificate_module._practical(d, r, a, b, eps, alpha / 2)
    assert got is not None
    R, rate_eps, K, bound = got
    assert bound == "linear"        # section 15.5 gives the smaller R on both formations
    _falsify_practical(f, ref, R, r, rate_eps, eps, rng, 2000)


def _falsify_practical(f, ref, R, r, rate_eps, eps, rng, count):
    """States on the annulus [R, r] close to a pattern's kernel (bearing errors down to the
    boundary layer ||xi||^2 ~ eps), psitilde on a log grid through the worst value of the
    15.5 bound (sqrt(n_f) ||e|| / (2 X)): every dV/dt is at most -rate_eps V."""
    a, b = (float(v) for v in f.gains)
    N = f.dimension * f.n_followers
    mins = []
    for _ in range(count):
        _, Z, Q, *_ = ref[rng.integers(len(ref))]
        e = Q @ rng.normal(size=Q.shape[1])
        e /= np.linalg.norm(e)
        e = e + rng.normal(size=N) * 10 ** rng.uniform(-6, -1)
        e *= math.exp(rng.uniform(math.log(R), math.log(r))) / np.linalg.norm(e)
        for psit in np.geomspace(1e-4, 10.0, 11):
            mins.append(-_dV(f, e, a, b, psit, eps) / (rate_eps * (e @ e) / 2))
    assert min(mins) >= 1 - 1e-9, min(mins)


def test_a_non_decaying_bound_only_the_pattern_certificate_proves(tmp_path):
    """triangle-constant: psitilde = 0.5 for ever; the compensation-free ball fails, the
    pattern certificate proves the start, and the simulation stays under its envelope."""
    from bearingcert import certify

    f = load_formation("triangle-constant")
    cert = certify(f)
    data = cert.to_dict()
    assert data["verdict"] == "certified"
    ap = data["apriori"]
    assert ap["certified_by"] == "sliding-pattern certificate"
    assert ap["pattern"]["holds"] and ap["pattern"]["practical_radius"] < 0.01
    by_key = {c["key"]: c for c in data["checks"]}
    assert by_key["ball"]["status"] == "fail" and by_key["ball"]["role"] == "evidence"
    assert by_key["pattern"]["status"] == "pass" and by_key["pattern"]["role"] == "proof"
    assert by_key["corroboration"]["status"] == "pass"
    json.dumps(data)


def test_search_beyond_the_edge_limit_says_not_attempted(monkeypatch):
    """Never a silent partial search: beyond PATTERN_MAX_EDGES the reason names m_f."""
    monkeypatch.setattr(pattern_search_module, "PATTERN_MAX_EDGES", 3)
    f, lam, d = _data("square")
    assert not d.attempted and "not attempted: m_f = 5" in d.reason
    c = pattern_certificate(f, lam, data=d)
    assert not c.holds and c.patterns == 0


def test_verified_shift_is_a_lower_bound_and_refuses_the_impossible():
    """m <= lambda_min(M) - err whenever returned; NaN where no shift can be proven."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(50, 6, 6))
    M = A @ np.transpose(A, (0, 2, 1)) + 0.01 * np.eye(6)
    lam = np.linalg.eigvalsh(M)[:, 0]
    err = np.full(50, 0.003)
    m = _verified_shifts(M, err)
    ok = np.isfinite(m)
    assert ok.sum() >= 45
    assert np.all(m[ok] <= lam[ok] - err[ok])
    # an error as large as the whole matrix: the true matrix may be indefinite
    big = _verified_shifts(M, np.full(50, 1e6))
    assert np.all(big[np.isfinite(big)] <= lam[np.isfinite(big)] - 1e6)


def test_pattern_radius_and_rate_of_paper_case1():
    """paper-case1: certified for every start within r_sigma = 3 sin(pi/5)... = 2.1213 under
    law (3) (a b = 20 > kappa_P up to the limit), its own start stays outside."""
    f, lam, d = _data("paper-case1")
    c = pattern_certificate(f, lam, data=d)
    assert not c.holds
    assert abs(c.radius - 1.5 * math.sqrt(2)) < 1e-9
    assert c.radius_rate is not None and c.radius_rate > 0.1
    assert c.kappa_limit < 20 < 1e9
    assert "outside the pattern-certified ball" in c.reason


def test_campaign_uses_the_pattern_radius_and_its_envelope(tmp_path):
    """triangle-constant has no invariant ball: every certified start of a campaign is the
    pattern certificate's (radius r_sigma = sqrt(13)/2), each held against max(R, e0 e^{-rate t/2})."""
    from bearingcert.campaigns import campaign

    r = campaign("triangle-constant", scheduler="none", samples=12, radii=[0.5, 1.2, 2.5],
                 horizon=6, out=tmp_path)
    cr = r.certified_radius
    assert cr["ball"]["radius"] is None and not cr["ball"]["holds"]
    assert cr["pattern"]["holds"]
    # Assumption 1 is proven just inside the limit (1 - 1e-6 of it)
    assert abs(cr["pattern"]["radius"] - math.sqrt(13) / 2) < 1e-5
    certified = [x for x in r.records if x["certified"]]
    assert len(certified) == 8                       # the starts at 0.5 and 1.2
    assert all(x["e0"] < cr["pattern"]["radius"] for x in certified)
    assert not any(x["certified"] for x in r.records if x["e0"] > cr["pattern"]["radius"])
    assert all(x["proof_check"] == "consistent" for x in certified), \
        [x["proof_check"] for x in certified]
    assert not r.violations


def _moving_triangle(speed):
    import yaml

    from bearingcert.model import loads_formation

    from pathlib import Path
    d = yaml.safe_load((Path(__file__).resolve().parents[1] / "formations"
                        / "triangle-constant.yaml").read_text())
    d["name"] = "triangle-moving"
    d["leaders"] = {"velocity": [str(speed), f"{speed}*sin(t)"]}
    return loads_formation(yaml.safe_dump(d))


def test_moving_leaders_ultimate_radius_and_corroboration():
    """Theorem 2 on the patterns: D+||e|| <= -(alpha_Z/2)||e|| + sqrt(n_Z) vtilde; the ball
    must hold rho* = max_Z 2 sqrt(n_Z) vtilde / alpha_Z. Slow leaders: certified, and the run
    stays under rho* + (e0 - rho*) exp(-alpha t/2); fast ones: rho* leaves the ball."""
    from bearingcert import certify

    f = _moving_triangle(0.01)
    lam = analyze_rigidity(f).lambda_min_lower_bound
    d = pattern_data(f, lam)
    vt = 0.01 * math.sqrt(2)
    r = 0.6
    a, b = (float(v) for v in f.gains)
    # closed form: two patterns with n_Z = 1 and Z = {}; rho* = 2 vt / min alpha_Z
    sig, yh = d.sigma_sums(r), d.yhat(r)
    alphas = a * d.mu_lower / yh - 1 / (b * sig)
    assert d.ultimate_radius(r, a, b, vt) == pytest.approx(2 * vt / alphas.min(), rel=1e-6)
    cert = certify(f).to_dict()
    assert cert["verdict"] == "certified"
    p = cert["apriori"]["pattern"]
    assert "pattern" in cert["apriori"]["certified_by"] and p["ultimate_radius"] > 0
    assert {c["key"]: c["status"] for c in cert["checks"]}["corroboration"] == "pass"
    fast = pattern_certificate(_moving_triangle(0.5), lam, vtilde=0.5 * math.sqrt(2))
    assert not fast.holds and "ultimate radius" in fast.reason
    # paper-case2 (moving leaders, vtilde = 0.1487): even a start on the target is not
    # certified, no ball holds rho* (docs/theory.md 15.4)
    f2 = load_formation("paper-case2")
    c2 = pattern_certificate(f2, analyze_rigidity(f2).lambda_min_lower_bound, vtilde=0.1487,
                             x0=f2.targets)
    assert not c2.holds and "rho*" in c2.reason


def test_paper_case1_report_says_when_it_enters_the_certified_ball():
    """The issue's wording: certified for every start within 2.1213 (law (3), and the
    regularised law to within its practical radius, section 15.5), the rate, and from which
    time the (simulated) trajectory lies in that ball (THEORY.md: t = 1.3204)."""
    from bearingcert import certify

    c = certify(load_formation("paper-case1"))
    head = c.reasons[0]
    assert c.verdict == "empirical"
    assert "law (3) is certified for every start with ||e(0)|| < 2.12132" in head
    assert "the regularised law (eps = 1e-06) too, up to 1.39" in head
    t_in = float(head.split("from t = ")[1].split(" on it lies in the certified ball")[0])
    assert 1.32 <= t_in <= 1.6
    start = next(s for s in c.next_steps if s.kind == "start")
    assert "to within ||e|| <= 1.39" in start.text and start.values["practical_radius"] < 1.4
    assert not any(s.kind in ("law3", "eps") for s in c.next_steps)
    assert any("from then on convergence to within ||e|| <= 1.39" in n for n in c.notes)


def _triangle_linear_rate(r, R, a, b, eps, K, ts, lam):
    """Section 15.5's rate for triangle-constant in 50-digit arithmetic, from closed forms:
    both target edges have s = sqrt(13)/2, c_k = 1, unit normals with n1.n2 = 5/13, so
    lambda = 8/13 (``lam``, the line ``G >= lambda ||e||^2``, is the certificate's proven
    lower bound of it, 0.1 % below) and
    m_t = lambda_min((1+t) n1 n1^T + n2 n2^T) = ((2+t) - sqrt((2+t)^2 - 4 (1+t)(1 -
    (5/13)^2))) / 2; the minimum over h by the envelope's breakpoints."""
    from mpmath import mp, mpf, sqrt

    with mp.workdps(50):
        r, R, a, b, eps, K, lam = (mpf(v) for v in (r, R, a, b, eps, K, lam))
        s, c = sqrt(13) / 2, mpf(5) / 13
        yhat = (s + r) ** 2 / (2 * s + r)

        def g(env, h, sig):
            return a / yhat * env - (K + 1) / (b * (K * sig + h * R ** 2 / (eps * yhat)))

        # Z = {}: h = 0, and m_t = lambda_min(B_ff) = 8/13 exactly (B_ff(Z) = 0)
        rates = [g(mpf(8) / 13, 0, 2 * (2 * s - r))]
        lines = [(lam, mpf(0)), (mpf(0), mpf(-1))] + [
            (((2 + t) - sqrt((2 + t) ** 2 - 4 * (1 + t) * (1 - c * c))) / 2, mpf(t)) for t in ts]
        hmax = K * eps * (s + r) ** 2 / R ** 2                      # one edge near sliding
        pts = {mpf(0), hmax}
        for i, (p1, q1) in enumerate(lines):
            for p2, q2 in lines[i + 1:]:
                if q1 != q2 and 0 <= (p1 - p2) / (q1 - q2) <= hmax:
                    pts.add((p1 - p2) / (q1 - q2))
        env = lambda h: max(p - q * h for p, q in lines)          # noqa: E731
        rates.append(min(g(env(h), h, 2 * s - r) for h in pts))
        # the concavity step, checked on a grid: no h in [0, hmax] is below the breakpoints
        grid = np.concatenate([np.linspace(0, float(hmax), 4001),
                               np.geomspace(1e-12, float(hmax), 4001)])
        assert min(g(env(mpf(h)), mpf(h), 2 * s - r) for h in grid[::7]) >= rates[-1] - 1e-30
        if not K * eps * 2 * (s + r) ** 2 / lam < R ** 2:           # Z = E_f not excluded
            rates.append(a * lam / yhat - (K + 1) * eps * yhat / (b * lam * R ** 2))
        return min(rates)


def test_linear_bound_against_closed_forms_on_one_follower():
    """triangle-constant: the proven 15.5 rate is below the 50-digit closed form and within
    1e-6 of it; the certificate's practical radius is the closed form's smallest R (sound,
    and within 1e-5), and smaller than 15.3's (0.004303 at eps = 1e-6)."""
    from mpmath import mpf

    from bearingcert.proofs.pattern import linear_rate_function
    from bearingcert.tolerances import PATTERN_PENALTIES, PATTERN_PRACTICAL_K

    f, lam, d = _data("triangle-constant")
    assert 8 / 13 * 0.998 <= lam <= 8 / 13
    a, b = (float(v) for v in f.gains)
    eps, r = 1e-6, 0.9 * d.r_sigma
    for K in PATTERN_PRACTICAL_K:
        rate = linear_rate_function(d, r, a, b, eps, K)
        for R in (3e-4, 1e-3, 3e-3, 1e-2, 0.1, 0.5 * r, r):
            exact = float(_triangle_linear_rate(r, R, a, b, eps, K, PATTERN_PENALTIES, lam))
            got = rate(R)
            assert exact - 1e-6 * (1 + abs(exact)) <= got <= exact, (K, R, got, exact)
    c = pattern_certificate(f, lam, data=d)
    assert c.holds and c.practical_method == "linear" and c.eps == eps
    target, K = mpf(c.rate) / 2, c.practical_K
    lo, hi = 1e-9, c.r
    for _ in range(80):
        mid = (lo * hi) ** 0.5
        if _triangle_linear_rate(c.r, mid, a, b, eps, K, PATTERN_PENALTIES, lam) >= target:
            hi = mid
        else:
            lo = mid
    assert hi <= c.practical_radius <= hi * (1 + 1e-5), (c.practical_radius, hi)
    assert c.practical_radius < 0.004303 / 2
    assert "bound 15.5" in c.reason


def test_paper_case1_practical_radius_at_the_spec_eps():
    """The moonshot's suffix: at eps = 1e-6, where 15.3 proves none, 15.5 proves a practical
    radius on paper-case1's whole ball, against the float prototype (benchmarks/
    practical_split.py, float m_t and lambda: R = 1.3898); R scales like sqrt(eps)."""
    import importlib.util
    from pathlib import Path

    f, lam, d = _data("paper-case1")
    c = pattern_certificate(f, lam, data=d)
    assert c.eps == 1e-6 and not c.holds
    R = c.radius_practical
    assert R is not None and 0 < R < c.radius and c.radius_practical_method == "linear"
    assert "too, up to" in c.reason and "bound 15.5" in c.reason
    spec = importlib.util.spec_from_file_location(
        "practical_split", Path(__file__).resolve().parents[1] / "benchmarks" / "practical_split.py")
    proto = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(proto)
    fd = proto.float_patterns("paper-case1")
    r_in = c.radius * (1 - 2.0**-30)
    target = c.radius_rate / 2
    # the prototype (true constants) agrees: R proves, a radius 1 % smaller does not
    assert proto.rate_155(fd, r_in, R, 1e-6, 64.0) >= target
    assert max(proto.rate_155(fd, r_in, 0.99 * R, 1e-6, K) for K in (1.0, 4.0, 16.0, 64.0)) \
        < target
    assert 1.3898 <= R <= 1.3898 * 1.005
    c8 = pattern_certificate(f, lam, data=d, eps=1e-8)
    assert c8.radius_practical == pytest.approx(R / 10, rel=1e-3)
    # the hybrid certificate's suffix from an enclosure that reaches its aim, 0.9 r_sigma
    # (proofs/prefix): it now holds at the spec's eps
    from bearingcert.tolerances import PREFIX_BALL_MARGIN

    aim = c.radius * (1 - PREFIX_BALL_MARGIN)
    suffix = pattern_certificate(f, None, data=d, e0_upper=aim)
    assert suffix.holds and suffix.practical_method == "linear"
    assert 0 < suffix.practical_radius < R and suffix.practical_rate > 0


def test_simulated_runs_stay_under_the_practical_envelope_and_above_the_floor():
    """A proven practical radius below the simulated equilibrium distance would be a lie.
    paper-case1 at its eps = 1e-6 from starts inside its ball: every run stays under
    max(R, ||e(0)|| exp(-rate t/2)), and the regularisation floor (docs/theory.md section 18,
    the frozen-time equilibrium's distance) stays below R at every time up to 1e6; the same
    floor test for every shipped formation with a practical radius."""
    from bearingcert import simulate
    from bearingcert.checks.convergence import regularisation_floor

    f, lam, d = _data("paper-case1")
    rng = np.random.default_rng(11)
    for radius in (0.5, 1.5, 2.0):
        e = rng.normal(size=(f.n_followers, f.dimension))
        e *= radius / np.linalg.norm(e)
        x0 = f.targets.copy()
        x0[f.n_leaders:] += e
        c = pattern_certificate(f, lam, data=d, x0=x0)
        assert c.holds and c.practical_radius is not None and c.practical_method == "linear"
        tr = simulate(f, x0=x0)
        bound = c.envelope(np.asarray(tr.t), radius)
        assert np.all(np.asarray(tr.error_norm) <= bound * (1 + 1e-6) + 1e-9)
    for name in ("paper-case1", "square", "triangle-constant", "triangle-far", "bipyramid-3d"):
        g, lam_g, dg = (f, lam, d) if name == "paper-case1" else _data(name)
        cg = pattern_certificate(g, lam_g, data=dg)
        R = cg.practical_radius if cg.practical_radius is not None else cg.radius_practical
        assert R is not None, name
        # one time per call (an array is sampled linearly): the peak, where b psitilde^2 ~
        # a eps, is on the geometric grid (paper-case1: 2.0e-3 near t = 300)
        floor = max(float(regularisation_floor(g, float(t)).value[0])
                    for t in np.geomspace(0.1, 1e6, 41))
        assert floor <= R, (name, floor, R)
        if name == "paper-case1":
            assert floor > 1.9e-3     # the grid reaches the peak

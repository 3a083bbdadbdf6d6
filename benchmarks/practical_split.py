"""Research (issue 20): how small a practical radius can a sharper regularised-law bound prove?

Float prototype, not a proof. Three bounds of the regularised law's decay rate on the annulus
``R <= ||e|| <= r`` are set side by side, each with its smallest ``R`` whose rate is at least
half law (3)'s (``alpha_P(r) / 2``, the target bearingcert uses):

``15.3``
    today's practical bound (docs/theory.md 15.3): the near-sliding set ``Z`` loses its
    compensation, the penalty ``t`` multiplies ``delta = K eps``.
``split``
    the spectral split (paper-case1 only, as first measured): ``e = e_N + e_perp``
    (``||e_perp||^2 <= e^T B_ff(Z) e / sigma_Z^+``, ``sigma_Z^+`` the smallest positive
    eigenvalue of ``B_ff(Z)``, so ``e^T B_ff e >= (sqrt(mu_Z (1 - x)) - sqrt(lambda_max x))^2``
    with ``x = delta W_Z / (R^2 sigma_Z^+)``) and exact supports (``sqrt(n_eff) = sqrt(n_Z) +
    sqrt(n_f x)``). Seen: R = 1.32 at eps = 1e-8, 0.13 at 1e-10, none at 1e-6 (it scales like
    sqrt(eps) and would be about 13 > r_sigma there). Its Yhat is ``max(s + c r)`` (cruder).
``15.5``
    the linear gain near ``xi = 0`` (docs/theory.md 15.5): on ``Z`` the compensation keeps
    ``q_k >= w_k / ((K+1) eps)``, hence the b-term is at least
    ``(b psitilde^2 / (2 (K+1) eps Yhat)) h ||e||^2`` with ``h = e^T B_ff(Z) e / ||e||^2``;
    maximised over ``psitilde``, the rate is ``min_Z min_{0 <= h <= K eps W_Z / R^2}
    [(a / Yhat) env_Z(h) - n_f (K+1) / (b (K Sigma_L + h R^2 / (eps Yhat)))]``, ``env_Z(h) =
    max(lambda, h, max_t (m_t - t h))``. Here the inner minimum is taken exactly (the function
    is concave on each piece of the envelope: every breakpoint is evaluated), with float
    ``m_t`` for the same penalties as the certificate.

Run: ``python benchmarks/practical_split.py [formation ...]`` (default paper-case1; about 10 s
each, cube-3d's 2^17 patterns several minutes).

Seen (2026-12-26; r = r_sigma, the certified radius of each; target alpha_P(r) / 2; float
constants; the proven figures of ``certify`` are within 0.5 % above): R at eps = 1e-6 (each
scales like sqrt(eps): 1e-8 and 1e-10 are 10 and 100 times smaller)

================  =========  =========  ======================
formation         15.3       15.5       split (paper-case1)
================  =========  =========  ======================
paper-case1       none       1.3898     none (1.317 at 1e-8)
square            0.008018   0.002003
triangle-far      0.006500   0.002347
bipyramid-3d      0.03945    0.007038
cube-3d           0.02239    0.004348
================  =========  =========  ======================

(15.3 on paper-case1: none at 1e-8 either, 0.4162 at 1e-10.) On paper-case1 the worst patterns
are large ``Z`` with a thin law (3) margin (docs/theory.md 15.5): eleven penalties ``t = 4^k``
instead of three give 0.87, the target ``alpha_P / 10`` 0.16.
"""
import math
import sys

import numpy as np

import bearingcert as bc
from bearingcert.tolerances import PATTERN_PENALTIES, PATTERN_PRACTICAL_K


def float_patterns(name, penalties=PATTERN_PENALTIES):
    """Every sliding set of the formation with float constants (no proof)."""
    f = bc.load_formation(name)
    x, nl, p = f.targets, f.n_leaders, f.dimension
    nf = f.n - nl
    E = [tuple(e) for e in f.edges if max(e) >= nl]
    m = len(E)
    C, s, c = [], [], []
    for i, j in E:
        y = x[j] - x[i]
        sk = np.linalg.norm(y)
        z = y / sk
        P = np.eye(p) - np.outer(z, z)
        Ck = np.zeros((p, nf * p))
        if j >= nl:
            Ck[:, (j - nl) * p:(j - nl + 1) * p] += P
        if i >= nl:
            Ck[:, (i - nl) * p:(i - nl + 1) * p] -= P
        C.append(Ck)
        s.append(sk)
        c.append(math.sqrt(2) if (i >= nl and j >= nl) else 1.0)
    Bk = np.array([Ck.T @ Ck for Ck in C])
    B = Bk.sum(axis=0)
    ev = np.linalg.eigvalsh(B)
    masks = ((np.arange(0, 2**m - 1)[:, None] >> np.arange(m)[None, :]) & 1).astype(bool)
    BZ = np.einsum("pk,kij->pij", masks.astype(float), Bk)
    w, V = np.linalg.eigh(BZ)
    tol = 1e-9 * np.maximum(1, w[:, -1])
    mu = np.full(len(masks), np.inf)
    nZ = np.zeros(len(masks), dtype=int)
    sig = np.full(len(masks), np.inf)
    for q in range(len(masks)):
        kern = V[q][:, w[q] <= tol[q]]
        pos = w[q][w[q] > tol[q]]
        sig[q] = pos[0] if pos.size else np.inf
        if kern.shape[1]:
            mu[q] = np.linalg.eigvalsh(kern.T @ B @ kern)[0]
            nZ[q] = int(np.sum(np.linalg.norm(kern.reshape(nf, p, -1), axis=(1, 2)) > 1e-9))
    mt = np.stack([np.linalg.eigvalsh(B[None] + t * BZ)[:, 0] for t in penalties], 1)
    mt = np.maximum(mt, ev[0])
    return dict(f=f, a=float(f.gains[0]), b=float(f.gains[1]), nf=nf, m=m, s=np.array(s),
                c=np.array(c), lam=ev[0], lmax=ev[-1], masks=masks, mu=mu, nZ=nZ, sig=sig,
                mt=mt, ts=np.asarray(penalties, dtype=float), r_sigma=float(np.min(np.array(s) / np.array(c))))


def figures_at(d, r):
    """Yhat(r), Sigma_L(r), W_Z(r) and law (3)'s alpha_P(r) (patterns with a kernel)."""
    s, c, masks = d["s"], d["c"], d["masks"]
    yhat = float(np.max((s + c * r) ** 2 / (2 * s + c * r)))
    SigL = (~masks).astype(float) @ (2 * s - c * r)
    WZ = masks.astype(float) @ (s + c * r) ** 2
    W_all = float(np.sum((s + c * r) ** 2))
    kern = np.isfinite(d["mu"])
    alpha3 = float(np.min(d["a"] * d["mu"][kern] / yhat - d["nZ"][kern] / (d["b"] * SigL[kern])))
    return yhat, SigL, WZ, W_all, alpha3


def rate_153(d, r, R, eps, K):
    """Today's practical bound (15.3) at ``R``."""
    yhat, SigL, WZ, W_all, _ = figures_at(d, r)
    a, b, lam, nf = d["a"], d["b"], d["lam"], d["nf"]
    if not K * eps * W_all / lam < R * R:
        return -math.inf
    ts = d["ts"]
    env = np.maximum(lam, np.max(d["mt"] - ts[None] * (K * eps * WZ / R**2)[:, None], axis=1))
    return float(np.min(a / yhat * env - nf * (K + 1) / (b * K * SigL)))


def rate_155(d, r, R, eps, K):
    """The linear-gain bound (15.5) at ``R``: the inner minimum over ``h`` exactly."""
    yhat, SigL, WZ, W_all, _ = figures_at(d, r)
    a, b, lam, nf = d["a"], d["b"], d["lam"], d["nf"]
    ts = d["ts"]
    P = len(SigL)
    # lines p - q h: the penalties, lambda, and h itself (B_ff >= B_ff(Z))
    pp = np.concatenate([d["mt"], np.full((P, 1), lam), np.zeros((P, 1))], axis=1)
    qq = np.concatenate([np.tile(ts, (P, 1)), np.zeros((P, 1)), -np.ones((P, 1))], axis=1)
    hmax = K * eps * WZ / R**2
    pts = [np.zeros(P), hmax]
    n = pp.shape[1]
    for i in range(n):
        for j in range(i + 1, n):
            with np.errstate(divide="ignore", invalid="ignore"):
                h = (pp[:, i] - pp[:, j]) / (qq[:, i] - qq[:, j])
            h = np.where(np.isfinite(h) & (h >= 0) & (h <= hmax), h, 0.0)
            pts.append(h)
    H = np.stack(pts, axis=1)                                   # (P, points)
    env = np.max(pp[:, :, None] - qq[:, :, None] * H[:, None, :], axis=1)
    D = nf * (K + 1) / (b * (K * SigL[:, None] + H * R**2 / (eps * yhat)))
    worst = float(np.min(a / yhat * env - D))
    # Z = E_f: G = H >= lambda ||e||^2, Sigma_L = 0 (or excluded as in 15.3)
    if K * eps * W_all / lam < R * R:
        return worst
    return min(worst, a * lam / yhat - nf * (K + 1) * eps * yhat / (b * lam * R**2))


def _smallest(ok, r, Ks, lo0):
    """The smallest ``R`` in ``[lo0, r]`` (geometric bisection) with ``ok(R, K)``, best K."""
    best = None
    for K in Ks:
        if not ok(r, K):
            continue
        lo, hi = lo0, r
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if ok(mid, K):
                hi = mid
            else:
                lo = mid
        if best is None or hi < best[0]:
            best = (hi, K)
    return best


def smallest_R(d, r, eps, rate):
    """The smallest ``R`` (bisection, best K) with ``rate >= alpha_P(r) / 2``; None if none."""
    target = figures_at(d, r)[4] / 2
    return _smallest(lambda R, K: rate(d, r, R, eps, K) >= target, r, PATTERN_PRACTICAL_K,
                     r * 1e-9)


def alpha_split(d, r, R, eps, K):
    """The spectral-split bound (first measured on paper-case1; Yhat = max(s + c r))."""
    s, c, masks = d["s"], d["c"], d["masks"]
    a, b, lam, lmax, nf = d["a"], d["b"], d["lam"], d["lmax"], d["nf"]
    Yhat = max(s + c * r)
    delta = K * eps
    worst = math.inf
    for q in np.flatnonzero(np.isfinite(d["mu"])):
        mu, sig, nZ = d["mu"][q], d["sig"][q], d["nZ"][q]
        SigL = float(np.sum((2 * s - c * r)[~masks[q]]))
        WZ = float(np.sum(((s + c * r) ** 2)[masks[q]]))
        frac = delta * WZ / R**2 / sig
        if frac >= 1:
            Eb, neff = lam, nf
        else:
            dd = math.sqrt(mu * (1 - frac)) - math.sqrt(lmax * frac)
            Eb = max(lam, dd * dd if dd > 0 else 0.0)
            neff = min(nf, (math.sqrt(nZ) + math.sqrt(nf * frac)) ** 2)
        worst = min(worst, a * Eb / Yhat - neff * (K + 1) / (b * K * SigL))
    return worst


def split_R(d, r, eps):
    """The spectral split's smallest R (its own target: alpha_P with Yhat = max(s + c r))."""
    s, c, masks = d["s"], d["c"], d["masks"]
    Yhat = max(s + c * r)
    kern = np.isfinite(d["mu"])
    SigL = (~masks).astype(float) @ (2 * s - c * r)
    alpha3 = float(np.min(d["a"] * d["mu"][kern] / Yhat - d["nZ"][kern] / (d["b"] * SigL[kern])))
    return _smallest(lambda R, K: alpha_split(d, r, R, eps, K) >= alpha3 / 2, r,
                     (0.5, 1, 2, 4, 8, 16, 64), 1e-6)


def main(names):
    for name in names:
        d = float_patterns(name)
        r = d["r_sigma"] * (1 - 1e-9)
        print(f"{name}: lambda {d['lam']:.6g}, m_f {d['m']}, n_f {d['nf']}, r = {r:.6g}, "
              f"law (3) alpha_P(r) = {figures_at(d, r)[4]:.6g}")
        for eps in (1e-6, 1e-8, 1e-10):
            old, new = smallest_R(d, r, eps, rate_153), smallest_R(d, r, eps, rate_155)
            line = f"  eps {eps:g}: 15.3 R = {old}, 15.5 R = {new}"
            if name == "paper-case1":
                line += f", split R = {split_R(d, r, eps)}"
            print(line)


if __name__ == "__main__":
    main(sys.argv[1:] or ["paper-case1"])

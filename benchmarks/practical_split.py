"""Research (issue 20): how small a practical radius could a sharper regularised-law bound prove?

Float prototype, not a proof. The sliding-pattern certificate's practical version (docs/theory.md
15.3) pays twice for ``eps > 0``: the penalty ``t`` that makes ``m_t`` reach ``mu_Z`` multiplies
``delta = K eps``, and off ``N(Z)`` the disturbance counts all ``n_f`` followers. This script
evaluates, on paper-case1's own ball (``r = r_sigma``), the bound with a *spectral split*
``e = e_N + e_perp`` (``||e_perp||^2 <= e^T B_ff(Z) e / sigma_Z^+`` with ``sigma_Z^+`` the
smallest positive eigenvalue of ``B_ff(Z)``, so ``e^T B_ff e >= (sqrt(mu_Z (1 - x)) -
sqrt(lambda_max x))^2`` with ``x = delta W_Z / (R^2 sigma_Z^+)``) and *exact supports*
(``sqrt(n_eff) = sqrt(n_Z) + sqrt(n_f x)``), and prints the smallest ``R`` with a rate of at
least half law (3)'s. A rigorous version needs ``sigma_Z^+`` proven (the inertia of
``B_ff(Z) - sigma I`` by an exact LDL^T, with the kernel dimension known exactly) for every
sliding set. Run: ``python benchmarks/practical_split.py`` (a few seconds).

Seen (2026-12-25): R = 1.32 at eps = 1e-8, 0.13 at eps = 1e-10 (today's bound: none at 1e-8,
0.42 at 1e-10), and none at eps = 1e-6, where paper-case1 is simulated: R scales like
sqrt(eps) and would be about 13 > r_sigma = 2.12. So even a perfect enclosure of the transient
would not certify paper-case1 at eps = 1e-6 with a bound of this kind; the regularised law's
linear gain a + b psitilde^2 / eps near xi = 0 (docs/theory.md section 18) is what one would
have to use.
"""
import itertools, math, numpy as np, sys
import bearingcert as bc
f = bc.load_formation("paper-case1")
x = f.targets; nl = f.n_leaders; p = 2; nf = f.n - nl
E = [tuple(e) for e in f.edges if max(e) >= nl]
a, b = f.gains
def Ck(i, j):
    y = x[j] - x[i]; s = np.linalg.norm(y); z = y/s; P = np.eye(p) - np.outer(z, z)
    C = np.zeros((p, nf*p))
    if j >= nl: C[:, (j-nl)*p:(j-nl+1)*p] += P
    if i >= nl: C[:, (i-nl)*p:(i-nl+1)*p] -= P
    return C, s, (math.sqrt(2) if (i >= nl and j >= nl) else 1.0)
data = [Ck(i, j) for i, j in E]
Bk = [C.T @ C for C, _, _ in data]
B = sum(Bk); lam = np.linalg.eigvalsh(B)[0]; lmax = np.linalg.eigvalsh(B)[-1]
s = np.array([d[1] for d in data]); c = np.array([d[2] for d in data]); m = len(E)
r_sigma = min(s / c); print("lam", lam, "lmax", lmax, "r_sigma", r_sigma, "m_f", m)
r = r_sigma * (1 - 1e-9)
Yhat = max(s + c * r)
pats = []
for mask in range(1, 2**m - 1):
    Z = [k for k in range(m) if mask >> k & 1]
    BZ = sum(Bk[k] for k in Z)
    w, V = np.linalg.eigh(BZ)
    tol = 1e-9 * max(1, w[-1])
    kern = V[:, w <= tol]
    if kern.shape[1] == 0:
        continue   # e = 0 only: cannot slide on the annulus? (then Q >= sigma_min ||e||^2)
    muZ = np.linalg.eigvalsh(kern.T @ B @ kern)[0]
    sig = w[w > tol][0]
    L = [k for k in range(m) if not mask >> k & 1]
    SigL = sum(2 * s[k] - c[k] * r for k in L)
    WZ = sum((s[k] + c[k] * r) ** 2 for k in Z)
    nZ = int(np.sum(np.linalg.norm(kern.reshape(nf, p, -1), axis=(1, 2)) > 1e-9))
    pats.append((muZ, sig, SigL, WZ, nZ, len(Z)))
print("patterns with a kernel:", len(pats))
alpha3 = min(a * mu / Yhat - nZ / (b * SigL) for mu, sig, SigL, WZ, nZ, _ in pats)
print("law (3) alpha_P(r_sigma) =", alpha3)
def alpha_eps2(R, eps, K):
    delta = K * eps
    worst = math.inf
    for mu, sig, SigL, WZ, nZ, _ in pats:
        frac = delta * WZ / R**2 / sig
        if frac >= 1:
            Eb, neff = lam, nf
        else:
            d = math.sqrt(mu * (1 - frac)) - math.sqrt(lmax * frac)
            Eb = max(lam, d * d if d > 0 else 0.0)
            neff = min(nf, (math.sqrt(nZ) + math.sqrt(nf * frac)) ** 2)
        worst = min(worst, a * Eb / Yhat - neff * (K + 1) / (b * K * SigL))
    return worst
for eps in (1e-6, 1e-8, 1e-10):
    best = None
    for K in (0.5, 1, 2, 4, 8, 16, 64):
        lo, hi = 1e-6, r
        if alpha_eps2(hi, eps, K) < alpha3 / 2:
            continue
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if alpha_eps2(mid, eps, K) >= alpha3 / 2: hi = mid
            else: lo = mid
        if best is None or hi < best[0]: best = (hi, K)
    print("eps", eps, "spectral split + supports: R =", best)

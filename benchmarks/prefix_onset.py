"""Where paper-case1's second sliding onset is lost (docs/theory.md 16.7): a per-step trace.

    PYTHONPATH=src python benchmarks/prefix_onset.py

Runs the enclosure of paper-case1 (point start, T = 1.366, max step 1e-3) with the
sliding-aware step's pieces wrapped (nothing in the proof changes) and prints, for steps
sampled from the first onset to where it stops: the step, the node box width, the reduced
error bound max E, the follower-follower edge (1, 2)'s normal coordinate bounds and its
input ball G_12, the centred slope dG_12/dnu_12 over the tube, the part of G_12 from the
reduced error (|dG/deta| E), the comparison's largest diagonal M_ii, and per step the growth
of E split into the projected defect (h g_def), the coupling to the normal coordinates
(h |A| dnu), the diagonal (h M_ii E) and off-diagonal (h M_ij E) parts; the frame's condition
number. Not a test: it prints its figures.
"""

from __future__ import annotations

import numpy as np
from flint import arb_mat

import bearingcert.proofs.prefix.enclosure as enclosure
import bearingcert.proofs.prefix.sliding as sliding
from bearingcert.model import load_formation
from bearingcert.proofs.prefix import closed_loop_field

__all__ = ["trace"]


def trace(name: str = "paper-case1", T: float = 1.366) -> tuple[list[dict], object]:
    """The sliding-aware steps of the enclosure of ``name`` with their pieces.

    Parameters
    ----------
    name : str
        A shipped formation.
    T : float
        The horizon asked for.

    Returns
    -------
    rows : list of dict
        One per proven sliding-aware step.
    enc : PrefixEnclosure
        The enclosure itself.
    """
    f = load_formation(name)
    fld = closed_loop_field(f)
    x0 = f.initial[f.n_leaders:].ravel()
    cur: dict = {}
    rows: list[dict] = []
    real_jb, real_nu, real_tr = fld.jacobian_ball, sliding.normal_upper, sliding._tracking
    real_ss, real_ms = sliding.supersolution, sliding.mixed_step

    def jb(X, T_, skip=frozenset()):
        out = real_jb(X, T_, skip)
        cur["Jr"] = out[0]
        return out

    def nu_(v0, G, *a):
        cur.setdefault("G", []).append((float(G.lower()), float(G.upper())))
        return real_nu(v0, G, *a)

    def tr(V, e, hb, sign):
        got = real_tr(V, e, hb, sign)
        cur.setdefault("trk", []).append(got)
        return got

    def ss(M, g, E0, h, hb):
        E1 = real_ss(M, g, E0, h, hb)
        cur["ss"] = (M.copy(), g.copy(), h)
        return E1

    def ms(fld_, mf, E0, lo0, hi0, t0, t1, xa, xb):
        cur.clear()
        got = real_ms(fld_, mf, E0, lo0, hi0, t0, t1, xa, xb)
        if got is None:
            return None
        M, g, h = cur["ss"]
        E1, lo1, hi1, _, _, node, _ = got
        r, K, N = mf.r, len(mf.edges), mf.N
        trk = cur["trk"][-2 * K:]
        dnu = [max(trk[2 * k], trk[2 * k + 1], 0.0) for k in range(K)]
        Jr = arb_mat(cur["Jr"])
        A_ = mf.Rb * Jr * mf.Ainv
        coup = np.array([[float(A_[i, r + k].abs_upper()) * dnu[k] for k in range(K)]
                         for i in range(r)])
        Cn = arb_mat([[mf.A[r + k, j] for j in range(N)] for k in range(K)]) * Jr * mf.Ainv
        Af = np.array([[float(mf.A[i, j].mid()) for j in range(N)] for i in range(N)])
        off = M - np.diag(np.diag(M))
        rows.append(dict(
            t0=t0, h=h, edges=[(e.i, e.j) for e in mf.edges], E1=E1, lo1=lo1, hi1=hi1,
            G=cur["G"][-K:], dnu=dnu, cond=float(np.linalg.cond(Af)),
            gdef=h * float(np.max(g - coup.sum(axis=1))), coup=h * float(coup.sum(axis=1).max()),
            diag=h * float(np.max(np.diag(M) * E1)), off=h * float(np.max(off @ E1)),
            Mdiag=float(np.diag(M).max()),
            Cnn=[(float(Cn[k, r + k].lower()), float(Cn[k, r + k].upper())) for k in range(K)],
            Cne=[sum(float(Cn[k, a].abs_upper()) * float(E1[a]) for a in range(r))
                 for k in range(K)],
            width=max(float(b.upper() - b.lower()) for b in node)))
        return got

    fld.jacobian_ball = jb
    patched = dict(normal_upper=nu_, _tracking=tr, supersolution=ss, mixed_step=ms)
    saved = {k: getattr(sliding, k) for k in patched}
    try:
        for k, v in patched.items():
            setattr(sliding, k, v)
        enc = enclosure.enclose_transient(fld, x0, x0, T, max_step=1e-3)
    finally:
        for k, v in saved.items():
            setattr(sliding, k, v)
    return rows, enc


def main() -> None:
    rows, enc = trace()
    print(enc.reason, f"({enc.steps} steps, {enc.seconds:.1f} s)")
    print(f"{'t':>8s} {'h':>7s} K {'width':>8s} {'max E':>8s} {'nu_12 bounds':>20s} "
          f"{'G_12':>14s} {'dG/dnu':>12s} {'dG/deta E':>9s} {'M_ii':>6s} "
          f"{'h g_def':>8s} {'h|A|dnu':>8s} {'h M_ii E':>8s} {'h M_ij E':>8s} cond")
    marks = [0.03, 0.1, 0.15, 0.2, 0.205, 0.21, 0.2125]
    picked = [min(range(len(rows)), key=lambda k: abs(rows[k]["t0"] - t)) for t in marks]
    two = [k for k, r in enumerate(rows) if len(r["edges"]) > 1]
    if two:
        picked += list(range(two[0], len(rows), max(1, (len(rows) - two[0]) // 20)))
        picked.append(len(rows) - 1)
    for k in sorted(set(picked)):
        r = rows[k]
        q = next((n for n, e in enumerate(r["edges"]) if e == (1, 2)), None)
        nu = f"[{r['lo1'][q]:.4f}, {r['hi1'][q]:.4f}]" if q is not None else "-"
        G = f"{r['G'][q][0]:.1f}..{r['G'][q][1]:.1f}" if q is not None else "-"
        C = f"{r['Cnn'][q][0]:.0f}..{r['Cnn'][q][1]:.0f}" if q is not None else "-"
        Ce = f"{r['Cne'][q]:.2f}" if q is not None else "-"
        print(f"{r['t0']:8.5f} {r['h']:7.1e} {len(r['edges'])} {r['width']:8.2e} "
              f"{r['E1'].max():8.2e} {nu:>20s} {G:>14s} {C:>12s} {Ce:>9s} {r['Mdiag']:6.0f} "
              f"{r['gdef']:8.1e} {r['coup']:8.1e} {r['diag']:8.1e} {r['off']:8.1e} "
              f"{r['cond']:.2f}")


if __name__ == "__main__":
    main()

"""A 50-digit reference solution of a formation's closed loop, independent of bearingcert's field.

The closed loop of the regularised law (docs/theory.md section 2),

    dx_i/dt = psi_i(x_i, t) + sum_{j in N_i} (a xi_ij + c(t) xi_ij / (||xi_ij||^2 + eps)),
    c = b psitilde(t)^2,  xi_ij = (x_j - x_i)/||x_j - x_i|| - z*_ij,

is written out here by hand in mpmath from the spec file itself (the YAML read with PyYAML): only
bearingcert's expression parser is used, to turn the spec's strings (targets, starts, ``psi``,
``psitilde``) into sympy, which sympy's ``lambdify`` turns into mpmath functions. Nothing of
``bearingcert.proofs.prefix`` is used. The Jacobian is the edge term's derivative written out
(docs/theory.md 16.3) plus sympy's derivatives of ``psi``.

The integrator is stiff (a sliding edge's boundary layer has ``|eig J|`` up to about ``6e5`` on
paper-case1): extrapolated linearly implicit Euler (the LIMEX scheme of Deuflhard; Hairer and
Wanner, *Solving ODEs II*, IV.9) with the harmonic sequence 1, 2, ..., k, the Jacobian at the
start of each step, adaptive step, at 50 digits. Linearly implicit Euler has an
asymptotic expansion in the step for any fixed matrix, so the Aitken-Neville tableau raises its
order whatever the Jacobian's accuracy; the Jacobian only buys the stability. The step lands on
every requested time (no interpolation).
"""

from __future__ import annotations

from pathlib import Path

import mpmath as mm
import sympy as sp
import yaml

from bearingcert.symbolic.expressions import ROBOT_ID, TIME, parse_expression, position_symbols

__all__ = ["MpLoop", "limex", "bearing_errors"]


def _value(text) -> mm.mpf:
    """A spec number or constant expression at the working precision (exact rationals stay exact
    until mpmath rounds them)."""
    return mm.mpf(sp.lambdify((), parse_expression(text), "mpmath")())


class MpLoop:
    """The closed loop of a planar spec with fixed leaders, in mpmath (call under ``workdps``).

    Parameters
    ----------
    path : str or Path
        The formation's YAML file.
    eps : float, optional
        The regularisation (default the spec's ``simulation.regularization``, as the double that
        bearingcert's field takes).
    """

    def __init__(self, path: str | Path, eps: float | None = None) -> None:
        spec = yaml.safe_load(Path(path).read_text())
        if spec["dimension"] != 2 or set(spec["dynamics"]) != {"default"}:
            raise ValueError("the reference covers planar specs with default dynamics only")
        if (spec.get("leaders") or {}).get("velocity"):
            raise ValueError("fixed leaders only")
        robots = spec["robots"]
        self.followers = [r["id"] for r in robots if r["role"] == "follower"]
        self.pos = {i: 2 * k for k, i in enumerate(self.followers)}
        self.N = 2 * len(self.followers)
        self._targets = {r["id"]: list(r["target"]) for r in robots}
        self._initial = [v for r in robots if r["role"] == "follower" for v in r["initial"]]
        self._edges = [tuple(e) for e in spec["edges"]]
        self._a, self._b = spec["gains"]["a"], spec["gains"]["b"]
        self._eps = float(spec["simulation"]["regularization"] if eps is None else eps)
        xs = position_symbols(2)
        syms = (TIME, ROBOT_ID) + tuple(xs)
        psi = [parse_expression(e, syms) for e in spec["dynamics"]["default"]]
        bound = parse_expression(spec["bound"], (TIME,))
        lam = lambda e, s=syms: sp.lambdify(s, e, "mpmath")  # noqa: E731
        self.psi = [lam(e) for e in psi]
        self.psi_x = [[lam(sp.diff(e, x)) for x in xs] for e in psi]
        self.psi_t = [lam(sp.diff(e, TIME)) for e in psi]
        self.bound = lam(bound, (TIME,))
        self.bound_t = lam(sp.diff(bound, TIME), (TIME,))

    def setup(self) -> None:
        """Constants at the current working precision (call inside ``workdps``)."""
        tgt = {i: [_value(v) for v in xy] for i, xy in self._targets.items()}
        self.a, self.b, self.eps = _value(self._a), _value(self._b), mm.mpf(self._eps)
        self.leaders = {i: xy for i, xy in tgt.items() if i not in self.pos}
        self.x0 = [_value(v) for v in self._initial]
        # per follower its neighbours j and the target bearing z*_ij (exact targets, 50 digits)
        self.nbr = {i: [] for i in self.followers}
        for i, j in self._edges:
            for u, v in ((i, j), (j, i)):
                if u in self.pos:
                    d = [tgt[v][k] - tgt[u][k] for k in range(2)]
                    n = mm.sqrt(d[0] ** 2 + d[1] ** 2)
                    self.nbr[u].append((v, d[0] / n, d[1] / n))

    def _other(self, j, x):
        return (x[self.pos[j]], x[self.pos[j] + 1]) if j in self.pos else self.leaders[j]

    def _terms(self, i, x):
        """Per neighbour of follower ``i``: ``(j, xi, z, ||y||, q + eps)``."""
        xi_, yi_ = x[self.pos[i]], x[self.pos[i] + 1]
        out = []
        for j, zx, zy in self.nbr[i]:
            xj, yj = self._other(j, x)
            dx, dy = xj - xi_, yj - yi_
            n = mm.sqrt(dx * dx + dy * dy)
            z = (dx / n, dy / n)
            e = (z[0] - zx, z[1] - zy)
            out.append((j, e, z, n, e[0] * e[0] + e[1] * e[1] + self.eps))
        return out

    def f(self, t, x):
        """The closed loop's right side at ``(t, x)``."""
        c = self.b * self.bound(t) ** 2
        out = []
        for i in self.followers:
            p = self.pos[i]
            u = [self.psi[d](t, i, x[p], x[p + 1]) for d in range(2)]
            for _, e, _, _, den in self._terms(i, x):
                k = self.a + c / den
                u[0] += k * e[0]
                u[1] += k * e[1]
            out += u
        return out

    def jac(self, t, x):
        """``(J, f_t)``: the Jacobian in ``x`` and the partial derivative in ``t``.

        The edge term's derivative in ``y = x_j - x_i``:
        ``((a + c/(q + eps)) I - 2 c xi xi^T/(q + eps)^2) (I - z z^T)/||y||``.
        """
        ps = self.bound(t)
        c = self.b * ps**2
        ct = 2 * self.b * ps * self.bound_t(t)
        N = self.N
        J = [[mm.mpf(0)] * N for _ in range(N)]
        ft = [mm.mpf(0)] * N
        for i in self.followers:
            p = self.pos[i]
            for d in range(2):
                ft[p + d] = self.psi_t[d](t, i, x[p], x[p + 1])
                for q in range(2):
                    J[p + d][p + q] = self.psi_x[d][q](t, i, x[p], x[p + 1])
            for j, e, z, n, den in self._terms(i, x):
                k = self.a + c / den
                P = [[(1 if r == s else 0) - z[r] * z[s] for s in range(2)] for r in range(2)]
                K = [[(k if r == s else 0) - 2 * c * e[r] * e[s] / den**2 for s in range(2)]
                     for r in range(2)]
                D = [[(K[r][0] * P[0][s] + K[r][1] * P[1][s]) / n for s in range(2)]
                     for r in range(2)]
                for r in range(2):
                    ft[p + r] += ct * e[r] / den
                    for s in range(2):
                        J[p + r][p + s] -= D[r][s]
                        if j in self.pos:
                            J[p + r][self.pos[j] + s] += D[r][s]
        return J, ft


def _lu(M):
    """LU with partial pivoting of a square list-of-lists matrix (in place on a copy)."""
    n = len(M)
    A = [row[:] for row in M]
    perm = list(range(n))
    for k in range(n):
        piv = max(range(k, n), key=lambda r: abs(A[r][k]))
        if A[piv][k] == 0:
            raise ZeroDivisionError("singular iteration matrix")
        if piv != k:
            A[k], A[piv] = A[piv], A[k]
            perm[k], perm[piv] = perm[piv], perm[k]
        for r in range(k + 1, n):
            m = A[r][k] / A[k][k]
            A[r][k] = m
            if m:
                Ar, Ak = A[r], A[k]
                for s in range(k + 1, n):
                    Ar[s] -= m * Ak[s]
    return A, perm


def _solve(LU, rhs):
    A, perm = LU
    n = len(A)
    y = [rhs[perm[r]] for r in range(n)]
    for r in range(n):
        Ar = A[r]
        acc = y[r]
        for s in range(r):
            acc -= Ar[s] * y[s]
        y[r] = acc
    for r in range(n - 1, -1, -1):
        Ar = A[r]
        acc = y[r]
        for s in range(r + 1, n):
            acc -= Ar[s] * y[s]
        y[r] = acc / Ar[r]
    return y


def _euler(loop, J, ft, t, x, H, n):
    """``n`` linearly implicit Euler steps of ``H/n`` with the fixed matrix ``J``:
    ``(I - h J) dx = h f(t_k, x_k) + h^2 f_t`` (time as a state with ``t' = 1``)."""
    h = H / n
    N = len(x)
    LU = _lu([[(1 if r == s else 0) - h * J[r][s] for s in range(N)] for r in range(N)])
    y = list(x)
    for k in range(n):
        fy = loop.f(t + k * h, y)
        d = _solve(LU, [h * fy[r] + h * h * ft[r] for r in range(N)])
        y = [y[r] + d[r] for r in range(N)]
    return y


def limex(loop: MpLoop, times, *, dps: int = 50, tol: float = 1e-16, k: int = 6,
          h0: float = 1e-6, stats: dict | None = None) -> list[list[mm.mpf]]:
    """The loop's solution from its spec start at each of ``times`` (ascending), at ``dps``.

    Parameters
    ----------
    loop : MpLoop
        The closed loop.
    times : sequence of float
        Output times (ascending, >= 0); the steps land on each.
    dps : int
        Working decimal digits.
    tol : float
        Bound of the local error estimate ``max_i |T_kk - T_k,k-1|`` (absolute: positions are
        of order 10).
    k : int
        The extrapolation order (``k`` columns of the harmonic sequence ``1, ..., k``).
    h0 : float
        First step.
    stats : dict, optional
        Filled with ``steps``, ``rejected``, ``min_step``.

    Returns
    -------
    list of list of mpmath.mpf
    """
    with mm.workdps(dps):
        loop.setup()
        tol_ = mm.mpf(tol)
        t, x, H = mm.mpf(0), list(loop.x0), mm.mpf(h0)
        out = []
        n_ok = n_bad = 0
        hmin = mm.inf
        for T in times:
            T = mm.mpf(float(T))
            while t < T:
                Hs = min(H, T - t)
                J, ft = loop.jac(t, x)
                rows = []
                for j in range(1, k + 1):
                    row = [_euler(loop, J, ft, t, x, Hs, j)]
                    for l in range(1, j):  # Aitken-Neville in h (not h^2)
                        fac = mm.mpf(j) / (j - l) - 1
                        row.append([a + (a - b) / fac for a, b in zip(row[l - 1], rows[-1][l - 1])])
                    rows.append(row)
                err = max(abs(a - b) for a, b in zip(rows[-1][-1], rows[-1][-2])) / tol_
                fac = mm.mpf(9) / 10 * (1 / max(err, mm.mpf(10) ** -30)) ** (mm.mpf(1) / k)
                if err <= 1:
                    x, t = rows[-1][-1], t + Hs
                    n_ok += 1
                    hmin = min(hmin, Hs)
                    if Hs == H or fac < 1:
                        H = Hs * min(4, max(mm.mpf(1) / 5, fac))
                else:
                    n_bad += 1
                    H = Hs * min(mm.mpf(1) / 2, max(mm.mpf(1) / 10, fac))
            out.append(list(x))
        if stats is not None:
            stats.update(steps=n_ok, rejected=n_bad, min_step=float(hmin))
        return out


def bearing_errors(loop: MpLoop, x) -> list:
    """``||xi_ij||`` of every directed follower edge at ``x`` (call under ``workdps`` after
    :meth:`MpLoop.setup`)."""
    return [mm.sqrt(den - loop.eps) for i in loop.followers for *_, den in loop._terms(i, x)]

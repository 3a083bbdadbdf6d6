"""Rigorous lower bounds on lambda_min(B_ff): exact LDL^T and Rump's verified Cholesky test."""

from __future__ import annotations

from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy as sp

from bearingcert.design.generators import delaunay_layout
from bearingcert.rigidity.laplacian import formation_follower_block
from bearingcert.rigidity.verified import (
    UNIT_ROUNDOFF,
    enclosure_error,
    exact_follower_block,
    float_follower_block_error,
    gamma,
    is_positive_definite_exact,
    is_positive_definite_verified,
    lower_bound_lambda_min,
    target_enclosure,
)
from bearingcert.model import load_formation
from bearingcert.symbolic.intervals import interval_of

LAM_SQUARE = 1 - 1 / np.sqrt(2)


def test_gamma_value():
    assert gamma(10) == pytest.approx(10 * UNIT_ROUNDOFF / (1 - 10 * UNIT_ROUNDOFF), rel=1e-14)
    assert gamma(10) >= 10 * UNIT_ROUNDOFF / (1 - 10 * UNIT_ROUNDOFF)


def test_gamma_error():
    with pytest.raises(ValueError):
        gamma(2**53)


@pytest.mark.parametrize("expr", [sp.sqrt(3), 3 * sp.sin(2 * sp.pi / 5), 6 + 3 * sp.cos(2 * sp.pi / 5),
                                  sp.atan(sp.Rational(1, 3)), sp.exp(sp.Rational(1, 2))])
def test_interval_of_encloses(expr):
    lo, hi = interval_of(expr)
    with mpmath.workdps(80):
        v = mpmath.mpf(str(sp.N(expr, 80)))
        assert mpmath.mpf(lo.numerator) / lo.denominator <= v <= mpmath.mpf(hi.numerator) / hi.denominator
    assert hi - lo < Fraction(1, 10**50)


def test_enclosure_error_zero_for_rational(square):
    mid, rad = target_enclosure(square.targets_exact)
    assert all(r == 0 for r in rad)
    assert enclosure_error(mid, rad, square.edges, 2) == 0


def test_exact_block_equals_float_block(square):
    mid, _ = target_enclosure(square.targets_exact)
    exact = np.array([[float(v) for v in row] for row in exact_follower_block(mid, square.edges, 2)])
    assert np.abs(exact - formation_follower_block(square, sparse=False)).max() < 1e-15


def test_float_error_bound_covers_actual_error():
    """The a-priori bound on ||B_ff - fl(B_ff)|| is at least the true difference (paper case 1)."""
    f = load_formation("paper-case1")
    mid, rad = target_enclosure(f.targets_exact)
    exact = exact_follower_block(mid, f.edges, f.n_leaders)
    fl = formation_follower_block(f, sparse=False)
    diff = np.array([[float(Fraction(fl[i, j]) - exact[i][j]) for j in range(fl.shape[1])]
                     for i in range(fl.shape[0])])
    actual = np.linalg.norm(diff, 2) - float(enclosure_error(mid, rad, f.edges, f.n_leaders))
    rho = np.full(f.n, 2 * UNIT_ROUNDOFF * np.abs(f.targets).max())
    bound = float_follower_block_error(f.targets, f.edges, f.n_leaders, rho)
    assert 0 < actual <= bound < 1e-12


@pytest.mark.parametrize("method", ["exact", "verified"])
def test_square_bound_both_methods(square, method):
    lb = lower_bound_lambda_min(square.targets, square.edges, 2, LAM_SQUARE,
                                targets_exact=square.targets_exact, method=method)
    assert lb.proven and lb.method == method
    assert lb.value <= LAM_SQUARE <= lb.value * 1.01 + 1e-12


@pytest.mark.parametrize("name, lam", [("paper-case1", 0.102), ("paper-case2", 0.0563)])
@pytest.mark.parametrize("method", ["exact", "verified"])
def test_paper_bounds_both_methods(name, lam, method):
    f = load_formation(name)
    lam_float = float(np.linalg.eigvalsh(formation_follower_block(f, sparse=False))[0])
    assert lam_float == pytest.approx(lam, abs=5e-4)
    lb = lower_bound_lambda_min(f.targets, f.edges, f.n_leaders, lam_float,
                                targets_exact=f.targets_exact, method=method)
    assert lb.proven and lb.value <= lam_float <= lb.value * 1.01 + 1e-12
    assert method in lb.description and lb.relative_gap < 0.01


def test_exact_refuses_above_true_lambda(square):
    """lambda = 1 - 1/sqrt(2) is irrational: a shift 1e-12 above must be refused, 1e-12 below proven."""
    mid, _ = target_enclosure(square.targets_exact)
    B = exact_follower_block(mid, square.edges, 2)
    above = Fraction(LAM_SQUARE) + Fraction(1, 10**12)
    below = Fraction(LAM_SQUARE) - Fraction(1, 10**12)
    assert is_positive_definite_exact(B, above)[0] is False
    assert is_positive_definite_exact(B, below)[0] is True


def test_exact_dyadic_scaling_path():
    """Entries with huge denominators take the dyadic path; the verdict is still right."""
    big = Fraction(1, 3**400)
    A = [[Fraction(2) + big, Fraction(-1)], [Fraction(-1), Fraction(2) + big]]  # lambda = 1 + big
    ok, info = is_positive_definite_exact(A, Fraction(999, 1000))
    assert ok and info["scaling"].startswith("dyadic")
    assert is_positive_definite_exact(A, Fraction(1001, 1000))[0] is False


def test_verified_refuses_above_true_lambda():
    A = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]])
    lam = 2 - np.sqrt(2)  # exact smallest eigenvalue
    assert is_positive_definite_verified(A, lam * (1 - 1e-9))[0]
    assert not is_positive_definite_verified(A, lam * (1 + 1e-9))[0]
    # a data error larger than the margin must make it refuse too
    assert not is_positive_definite_verified(A, lam * (1 - 1e-9), error=1e-6)[0]


def test_lower_bound_refuses_wrong_estimate(square):
    """An estimate 5% too high: every delta tried close to it is above lambda, so refuse."""
    lb = lower_bound_lambda_min(square.targets, square.edges, 2, LAM_SQUARE * 1.05,
                                method="exact", factors=(0.999, 0.99))
    assert not lb.proven and lb.value is None


def test_lower_bound_not_positive(square):
    lb = lower_bound_lambda_min(square.targets, square.edges, 2, 0.0)
    assert not lb.proven and "not positive" in lb.description


def test_verified_float_medium_size():
    """Verified bound on a 2-D Delaunay formation with p n_f = 996 (checked against dense eigvalsh)."""
    lay = delaunay_layout(500, 2, seed=11)
    from bearingcert.rigidity.laplacian import bearing_laplacian, follower_block

    Bff = follower_block(bearing_laplacian(lay.positions, lay.edges, sparse=True), 2, 2)
    lam = float(np.linalg.eigvalsh(Bff.toarray())[0])
    lb = lower_bound_lambda_min(lay.positions, lay.edges, 2, lam, B_ff=Bff)
    assert lb.method == "verified" and lb.proven
    assert lb.value <= lam <= lb.value * 1.01


def test_lower_bound_method_error(square):
    with pytest.raises(ValueError):
        lower_bound_lambda_min(square.targets, square.edges, 2, 0.1, method="magic")


# ------------------------------------------------ exact proofs of singularity


def test_exact_null_space_matches_sympy_rank():
    """Exact rank of B_ff over QQ agrees with sympy's rank on random rational frameworks."""
    from bearingcert.rigidity.singular import exact_follower_matrix, exact_null_space

    rng = np.random.default_rng(3)
    for trial in range(4):
        x = rng.integers(-5, 6, size=(6, 2)).astype(float)
        x[:, 0] += np.arange(6) * 11  # distinct points
        pairs = [(i, j) for i in range(6) for j in range(i + 1, 6)]
        pick = rng.choice(len(pairs), size=5 + trial, replace=False)
        e = np.array([pairs[k] for k in pick])
        proof = exact_null_space(x, e, 2)
        M, field = exact_follower_matrix(x, e, 2)
        rank = M.to_Matrix().rank()
        assert field == "QQ" and proof.dimension == 8 - rank
        assert proof.singular is (rank < 8)


def test_verify_null_vector_is_exact():
    """A vector off the null space by 1e-15 (far below float resolution of B_ff) is rejected."""
    from bearingcert.rigidity.singular import rational_targets, verify_null_vector

    x = np.array([[0., 0.], [1., 0.], [1., 1.], [0., 1.]])
    e = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    rat = rational_targets(x)
    one, zero, tiny = Fraction(1), Fraction(0), Fraction(1, 10**15)
    assert verify_null_vector(rat, e, 2, {0: [zero, one], 1: [zero, one]})
    assert not verify_null_vector(rat, e, 2, {0: [zero, one], 1: [tiny, one]})
    assert not verify_null_vector(rat, e, 2, {})


def test_structural_null_vectors_3d_and_isolated():
    """3-D: a follower without edges gives p = 3 vectors; collinear edges one vector."""
    from bearingcert.rigidity.singular import prove_singular, structural_null_vectors

    x = np.array([[0., 0., 0.], [1., 0., 0.], [2., 0., 0.], [5., 5., 5.]])
    e = np.array([[0, 2], [1, 2], [0, 1]])
    rat = [[Fraction(v) for v in row] for row in x]
    found = structural_null_vectors(rat, e, 2)
    assert [(i, why) for i, _, why in found] == [(2, "all 2 edges collinear")] + [(3, "no edges")] * 3
    proof = prove_singular(x, e, 2, exact_max=0)
    assert proof.singular and proof.dimension == 4


def test_verified_below_resolution_not_attempted():
    """A float estimate below Rump's shift cannot be proven: no Cholesky is attempted."""
    x = np.array([[0., 0.], [2., 0.], [1., 1e-9]])
    e = np.array([[0, 2], [1, 2]])
    lb = lower_bound_lambda_min(x, e, 2, 1e-17, method="verified")
    assert not lb.proven and "not attempted" in lb.description and lb.settings["resolution"] > 1e-17
    # at 1e-6 off the line (lambda = 2e-12, far above the resolution) it proves the bound
    x[2, 1] = 1e-6
    lb = lower_bound_lambda_min(x, e, 2, 2e-12 / (1 + 1e-12), method="verified",
                                factors=(0.99, 0.9))
    assert lb.proven and 1.9e-12 < lb.value < 2e-12


# --------------------------------------------------------------------------- sparse verified


def _delaunay_block(n, seed=3):
    import scipy.sparse  # noqa: F401

    from bearingcert.rigidity.laplacian import bearing_laplacian, follower_block
    lay = delaunay_layout(n, 2, seed=seed)
    B = bearing_laplacian(lay.positions, lay.edges, sparse=True)
    return lay, follower_block(B, lay.n_leaders, 2).tocsr()


def test_sparse_cholesky_against_dense():
    import scipy.sparse as sps

    from bearingcert.rigidity.cholesky import sparse_cholesky
    rng = np.random.default_rng(4)
    M = sps.random(120, 120, density=0.04, random_state=5, format="csr")
    A = (M @ M.T + sps.identity(120) * 0.5).tocsr()
    order = rng.permutation(120)
    ok, F = sparse_cholesky(A, order)
    assert ok
    Ap = A[order][:, order].toarray()
    L_dense = np.linalg.cholesky(Ap)
    assert np.allclose(F.L.toarray(), L_dense, rtol=1e-12, atol=1e-12)
    assert F.row_max == max(int(np.count_nonzero(np.abs(L_dense[k, :k]) > 0)) for k in range(120))


def test_is_positive_definite_verified_sparse_is_sound():
    """Over shifts approaching lambda_min (dense eigvalsh), a 'proven' answer is given only
    when delta + c is below lambda_min, and never at or above it."""
    import scipy.sparse  # noqa: F401

    from bearingcert.rigidity.verified import is_positive_definite_verified_sparse
    _, Bff = _delaunay_block(300)
    lam = float(np.linalg.eigvalsh(Bff.toarray())[0])
    seen_true = False
    for k in range(1, 12):
        delta = lam * (1 - 10.0 ** -k)
        ok, info = is_positive_definite_verified_sparse(Bff, delta)
        assert info["row_max"] < Bff.shape[0]
        if ok:
            seen_true = True
            assert delta + info["c"] <= lam
    assert seen_true
    for above in (lam * (1 + 1e-9), lam * 1.01, 2 * lam):
        assert is_positive_definite_verified_sparse(Bff, above)[0] is False


def test_sparse_and_dense_verified_bounds_agree():
    import scipy.sparse  # noqa: F401

    lay, Bff = _delaunay_block(1000)
    lam = float(np.linalg.eigvalsh(Bff.toarray())[0])
    dense = lower_bound_lambda_min(lay.positions, lay.edges, lay.n_leaders, lam, B_ff=Bff,
                                   method="verified")
    sparse = lower_bound_lambda_min(lay.positions, lay.edges, lay.n_leaders, lam, B_ff=Bff,
                                    method="verified-sparse")
    assert dense.proven and sparse.proven and sparse.method == "verified-sparse"
    assert 0.5 * lam <= sparse.value < lam and sparse.value <= lam - sparse.settings["c"]
    # fewer products per entry than N: a smaller Cholesky shift than the dense test's
    assert sparse.settings["c"] < dense.settings["c"]


def test_analyze_uses_the_sparse_bound_beyond_the_dense_limit():
    from bearingcert.rigidity import analyze_targets
    lay, Bff = _delaunay_block(400)  # p n_f = 796 > DENSE_MAX: the sparse eigen route
    lam = float(np.linalg.eigvalsh(Bff.toarray())[0])
    r = analyze_targets(lay.positions, lay.edges, lay.n_leaders, verified_max=10,
                        target_error=np.full(lay.n, 1e-15))
    assert r.unique is True and r.bound.method == "verified-sparse"
    assert r.lambda_min_lower_bound <= lam
    assert r.bound.settings["target_error_max"] == 1e-15
    from bearingcert.errors import NumericalApproximationWarning
    with pytest.warns(NumericalApproximationWarning, match="no rigorous bound"):
        off = analyze_targets(lay.positions, lay.edges, lay.n_leaders, verified_max=10,
                              verified_sparse_max=10)
    assert off.unique is None and "exceeds the verified limit" in off.bound_method


def test_float_target_error():
    from bearingcert.model import formation_from_dict
    spec = load_formation("square").spec.model_dump(exclude_none=True)
    for robot, xy in zip(spec["robots"], ([0.1, 0.0], [1.3, 0.2], [0.9, 1.1],
                                          [0.3333333333333333, 0.7])):
        robot["target"] = xy
    f = formation_from_dict(spec)
    rho = f.float_target_error()
    exact = f.targets_exact
    for i in range(f.n):
        for a in range(f.dimension):
            gap = abs(Fraction(float(f.targets[i, a])) - Fraction(str(exact[i, a])))
            assert gap <= Fraction(float(rho[i]))
    assert any(Fraction(float(f.targets[i, a])) != Fraction(str(exact[i, a]))
               for i in range(f.n) for a in range(f.dimension))  # the bound is needed
    spec["robots"][3]["target"] = ["0", "sqrt(3)/3"]
    assert formation_from_dict(spec).float_target_error() is None


def test_sparse_verified_is_not_fooled_by_a_false_estimate():
    """A follower held by a single bearing can slide along it: B_ff is singular. Told a
    float lambda_min of 0.01 (a lie), the sparse method must not prove anything."""
    import scipy.sparse  # noqa: F401

    from bearingcert.rigidity.laplacian import bearing_laplacian, follower_block
    from bearingcert.rigidity.verified import is_positive_definite_verified_sparse
    lay = delaunay_layout(300, 2, seed=3)
    x = np.vstack([lay.positions, lay.positions[5] + [0.37, 0.21]])
    e = np.vstack([lay.edges, [[5, x.shape[0] - 1]]])
    Bff = follower_block(bearing_laplacian(x, e, sparse=True), lay.n_leaders, 2)
    assert np.linalg.eigvalsh(Bff.toarray())[0] < 1e-12  # singular indeed
    lb = lower_bound_lambda_min(x, e, lay.n_leaders, 1e-2, B_ff=Bff, method="verified-sparse")
    assert lb.proven is False and lb.value is None
    assert is_positive_definite_verified_sparse(Bff, 0.0)[0] is False

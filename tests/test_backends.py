"""Integrator back ends held against each other: CasADi's CVODES, the ``cvode`` back end
(scikit-sundae's CVODE on compiled kernels), SciPy; the route chosen by size; the
fixed-step error estimate; the large-spec loading path (fast YAML, plain numbers, lazy
per-robot dynamics)."""

from __future__ import annotations

import json
import warnings

import casadi as ca
import numpy as np
import pytest
import sympy as sp
import yaml
from conftest import make_spec
from typer.testing import CliRunner

import bearingcert.simulation.integrate as integrate
from bearingcert.cli.app import app
from bearingcert.design.generators import generate_spec, spec_to_yaml
from bearingcert.dynamics import LAWS, ControlLaw, get_law, register_law
from bearingcert.errors import ArgumentError, IntegrationError, NumericalApproximationWarning
from bearingcert.simulation import Simulator, build_closed_loop, simulate
from bearingcert.simulation.cvode_backend import CompiledClosedLoop
from bearingcert.simulation.scipy_backend import simulate_scipy
from bearingcert.model import formation_from_dict, load_formation, loads_formation
from bearingcert.symbolic.expressions import ROBOT_ID, parse_number, position_symbols

pytest.importorskip("sksundae")
pytest.importorskip("numba")


@pytest.fixture(scope="module")
def grid100():
    """``bearingcert generate grid --n 100`` (seed 0, perturbation 0.2)."""
    return formation_from_dict(generate_spec("grid", 100))


class _CubicLaw(ControlLaw):
    """A law with no compiled kernel: the cvode back end's generic path (NumPy term, CasADi Jacobian)."""

    name = "test-cubic"
    title = "a xi + b psitilde^2 ||xi||^2 xi"

    def _casadi_term(self, xi, a, b, psitilde, eps):
        p = xi.shape[0]
        return a * xi + b * psitilde**2 * ca.repmat(ca.sum1(xi * xi), p, 1) * xi

    def _numpy_term(self, xi, a, b, psitilde, eps):
        return a * xi + b * psitilde**2 * (xi * xi).sum(axis=1, keepdims=True) * xi


@pytest.fixture
def cubic():
    law = register_law(_CubicLaw(), replace=True)
    yield law
    LAWS.pop(law.name, None)


def _casadi_rhs_jacobian(formation, law, eps, t, x):
    loop = build_closed_loop(formation, law=law, regularization=eps)
    jac = ca.Function("J", [loop.t, loop.x], [ca.jacobian(loop.ode, loop.x)])
    return np.asarray(loop.rhs(t, x)).ravel(), np.asarray(jac(t, x).full())


@pytest.mark.parametrize("name", ["paper-case1", "paper-case2", "bipyramid-3d", "near-degenerate"])
@pytest.mark.parametrize("law, eps", [("compensated", 1e-6), ("compensated", 0.0),
                                      ("plain", 1e-6)])
def test_compiled_rhs_and_jacobian_match_casadi(name, law, eps):
    f = load_formation(name)
    cl = CompiledClosedLoop(f, get_law(law), eps)
    rng = np.random.default_rng(1)
    for t in (0.0, 0.7):
        x = f.initial.ravel() + rng.normal(scale=0.05, size=f.initial.size)
        x[: f.n_leaders * f.dimension] = f.initial[: f.n_leaders].ravel()
        ref_rhs, ref_jac = _casadi_rhs_jacobian(f, law, eps, t, x)
        rhs = cl.rhs(t, x, np.zeros(cl.n_states))
        scale = max(1.0, np.abs(ref_jac).max())
        assert np.allclose(rhs, ref_rhs, rtol=1e-12, atol=1e-10)
        jac = cl.jacobian_matrix(t, x).toarray()
        assert np.abs(jac - ref_jac).max() <= 1e-11 * scale
        v = rng.normal(size=cl.n_states)
        assert np.allclose(cl.jacobian_times(v, np.zeros_like(v)), ref_jac @ v,
                           rtol=1e-11, atol=1e-11 * scale)


def test_generic_law_path_matches_casadi(square, cubic):
    cl = CompiledClosedLoop(square, cubic, 1e-6)
    x = square.initial.ravel()
    ref_rhs, ref_jac = _casadi_rhs_jacobian(square, cubic, 1e-6, 0.4, x)
    assert np.allclose(cl.rhs(0.4, x, np.zeros(cl.n_states)), ref_rhs, rtol=1e-12, atol=1e-12)
    assert np.allclose(cl.jacobian_matrix(0.4, x).toarray(), ref_jac, rtol=1e-12, atol=1e-12)
    a = simulate(square, law=cubic, horizon=3, points=31, integrator="casadi-cvodes")
    b = simulate(square, law=cubic, horizon=3, points=31, integrator="cvode")
    assert b.stats.integrator == "cvode" and np.abs(a.x - b.x).max() < 1e-5
    assert abs(a.final_error - b.final_error) < 1e-6


def test_cvode_with_overrides_and_named_ids(square_dict):
    """Followers off the shared default (one walk each) and named robots (i = position)."""
    spec = make_spec(square_dict, dynamics={"default": ["0.2*sin(i*x1)/(t+1)", "0.1*cos(x2)"],
                                            "4": ["0.3*x2/(t+1)", "-0.1*x1**2/(t+2)"]},
                     bound="1/(t+1)")
    named = make_spec(spec)
    for robot in named["robots"]:
        robot["id"] = f"r{robot['id']}"
    named["edges"] = [[f"r{u}", f"r{v}"] for u, v in named["edges"]]
    named["dynamics"] = {"default": spec["dynamics"]["default"],
                         "r4": spec["dynamics"]["4"]}
    for data in (spec, named):
        f = formation_from_dict(data)
        a = simulate(f, horizon=3, points=31, integrator="casadi-cvodes")
        b = simulate(f, horizon=3, points=31, integrator="cvode")
        assert np.abs(a.x - b.x).max() < 1e-5 and abs(a.final_error - b.final_error) < 1e-6


def test_back_ends_agree_on_grid100(grid100):
    """CasADi's CVODES and the cvode back end on the same system: final errors within 1e-6."""
    runs = {integ: simulate(grid100, horizon=2, points=21, integrator=integ)
            for integ in ("casadi-cvodes", "cvode")}
    a, b = runs["casadi-cvodes"], runs["cvode"]
    assert (a.stats.integrator, b.stats.integrator) == ("cvodes", "cvode")
    assert a.stats.status == b.stats.status == "success"
    assert abs(a.final_error - b.final_error) < 1e-6
    assert np.abs(a.x - b.x).max() < 1e-6
    # the fine check grid is each solver's interpolant between its own steps
    assert np.abs(a.step_min_edge_length - b.step_min_edge_length).max() < 1e-4
    np.testing.assert_allclose(a.step_times, b.step_times, rtol=0, atol=1e-12)



@pytest.mark.parametrize("name", ["paper-case1", "paper-case2", "bipyramid-3d"])
def test_cvode_agrees_with_scipy(name):
    """The cvode back end against SciPy's LSODA (NumPy right-hand side), as CasADi's is."""
    f = load_formation(name)
    a = simulate(f, horizon=5, points=51, integrator="cvode")
    b = simulate_scipy(f, "LSODA", horizon=5, points=51)
    assert a.stats.status == "success" and a.stats.steps > 0
    assert np.abs(a.x[-1] - b.x[-1]).max() < 1e-4
    assert abs(a.final_error - b.final_error) < 1e-4


def test_cvode_is_deterministic(grid100):
    sim = Simulator(grid100, horizon=1, points=11, integrator="cvode")
    a, b = sim.run(), sim.run()
    c = simulate(grid100, horizon=1, points=11, integrator="cvode")
    for other in (b, c):
        for name in ("x", "step_times", "step_scale", "step_min_edge_length", "control"):
            assert np.array_equal(getattr(a, name), getattr(other, name)), name
        sa, so = a.stats.to_dict(), other.stats.to_dict()
        for key in ("wall_time_s", "build_time_s"):
            sa.pop(key), so.pop(key)
        assert sa == so


def test_route_by_size(grid100, square):
    big = formation_from_dict(generate_spec("grid", 200, horizon=1))
    assert 2 * big.n >= integrate.CVODE_MIN_STATES > 2 * grid100.n
    assert Simulator(big).route == "cvode"
    assert Simulator(big, integrator="casadi-cvodes").route == "casadi"
    assert Simulator(big, newton="gmres").route == "casadi"  # CasADi's Jacobian-free variant
    assert Simulator(grid100).route == "casadi"
    assert Simulator(square, integrator="cvode").route == "cvode"
    tr = simulate(big, horizon=0.2, points=5)
    assert tr.stats.integrator == "cvode" and "GMRES" in tr.stats.linear_solver
    assert tr.stats.factorizations == sum(
        tr.stats.factorization_kinds[k] for k in ("ilu0", "superlu"))
    with pytest.raises(ArgumentError, match="newton"):
        simulate(square, integrator="cvode", newton="gmres")


def test_cvode_progress_and_chunks(square):
    calls = []
    sim = Simulator(square, horizon=4, points=41, integrator="cvode")
    one = sim.run()
    many = sim.run(chunks=4, progress=lambda t, h: calls.append((t, h, sim.live["steps"])))
    assert np.array_equal(one.x, many.x)  # chunks only report progress: one run
    assert [c[0] for c in calls][-1] == 4.0 and len(calls) >= 4
    assert all(c[2] > 0 for c in calls) and calls[-1][2] == many.stats.steps
    assert one.stats.min_step is not None and 0 < one.stats.min_step <= 4
    assert one.step_times.size == 401 and one.step_times[-1] == 4.0


def test_cvode_failures_carry_partial(square):
    # max_steps counts steps per interval of the check grid (SUNDIALS' mxstep): one interval
    with pytest.raises(IntegrationError, match="too much work") as info:
        simulate(square, integrator="cvode", max_steps=50, horizon=5, points=2, check_refine=1)
    assert info.value.partial is not None and info.value.partial.stats.integrator == "cvode"
    assert info.value.partial.stats.steps == 51
    # a drift that blows up at t = 0.5 (not integrable), as in test_simulation
    f = formation_from_dict(make_spec(dynamics={"default": ["1/(t - 0.5)**2", "0"]},
                                      bound="1/(t - 0.5)**2"))
    with pytest.raises(IntegrationError) as info:
        simulate(f, horizon=1.0, points=11, max_steps=20000, law="plain", integrator="cvode")
    assert 0.45 <= info.value.time <= 0.5 + 1e-6
    partial = info.value.partial
    assert partial.t[-1] == pytest.approx(0.4) and np.isfinite(partial.x).all()
    # a right-hand side outside its domain (NaN) is a failure with its time, not a warning
    f = formation_from_dict(make_spec(dynamics={"default": ["sqrt(x1 - 1.05)", "0"]}))
    with pytest.raises(IntegrationError, match="NaN or infinite at t = 0"):
        simulate(f, horizon=2, points=11, integrator="cvode")


def test_rk_error_estimate_flags_the_exact_law():
    f = load_formation("paper-case1")
    with pytest.warns(NumericalApproximationWarning, match="estimated error"):
        tr = simulate(f, integrator="rk", regularization=0.0, horizon=10, points=101)
    st = tr.stats
    assert st.status == "success" and st.error_estimate > 100 * st.error_tolerance
    assert "step doubling" in st.error_estimate_method and st.accuracy_warning
    # resolved: a small step on the plain law agrees with cvodes and is not flagged
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fine = simulate(f, integrator="rk", law="plain", horizon=2, points=21, step_size=1e-3)
    assert fine.stats.error_estimate < fine.stats.error_tolerance
    assert not fine.stats.accuracy_warning
    assert simulate(f, law="plain", horizon=2, points=21).stats.error_estimate is None


def test_cli_marks_an_inaccurate_run():
    res = CliRunner().invoke(app, ["simulate", "paper-case1", "--integrator", "rk",
                                   "--regularization", "0", "--horizon", "10", "--json"])
    assert res.exit_code == 3
    data = json.loads(res.stdout)
    assert data["accuracy_warning"] and data["error_estimate"] > data["error_tolerance"]
    res = CliRunner().invoke(app, ["simulate", "paper-case1", "--integrator", "rk",
                                   "--regularization", "0", "--horizon", "10"])
    assert "NOT ACCURATE" in res.stdout


# ----------------------------------------------------------------- loading large specs


@pytest.mark.parametrize("kind, n, p", [("grid", 300, 2), ("delaunay", 400, 2), ("grid", 200, 3)])
def test_large_generated_specs_load_by_the_one_yaml_path(kind, n, p):
    """One YAML path (libyaml's loader): a generated spec loads to what SafeLoader reads."""
    text = spec_to_yaml(generate_spec(kind, n, p, seed=2))
    f = loads_formation(text)
    assert f.n == n and f.spec.model_dump() == formation_from_dict(
        yaml.safe_load(text)).spec.model_dump()


def test_no_second_yaml_parser():
    import bearingcert.model.loader as loader

    assert not hasattr(loader, "_fast_yaml") and not hasattr(loader, "FAST_YAML_MIN_CHARS")


def test_plain_numbers_and_lazy_dynamics():
    spec = make_spec(dynamics={"default": ["0.5*sin(i*x1)/(t+1)", "i*x2/10"],
                               "4": ["x1**2", "sqrt(2)"]})
    spec["robots"][2]["target"] = [1.25, "sqrt(2)/2 + 1/3"]
    f = formation_from_dict(spec)
    assert f.targets[2].tolist() == [1.25, parse_number("sqrt(2)/2 + 1/3")[1]]
    assert f.targets_exact[2, 1] == parse_number("sqrt(2)/2 + 1/3")[0]
    assert f.targets_exact[2, 0] == sp.Rational(5, 4)
    dyn = f.dynamics
    assert len(dyn) == 2 and dyn[0] == dyn[-2]
    x1, x2 = position_symbols(2)
    default = f.dynamics_groups.default
    assert dyn[0] == tuple(sp.sympify(e).subs(ROBOT_ID, 3) for e in default)  # robot id 3
    assert dyn[0][1] == sp.Rational(3, 10) * x2 and dyn[1] == (x1**2, sp.sqrt(2))
    assert dyn == tuple(dyn) and dyn[:1] == (dyn[0],)
    assert not any(e.has(ROBOT_ID) for row in dyn for e in row)
    with pytest.raises(IndexError):
        dyn[2]
    assert not f.psi_is_zero
    assert formation_from_dict(make_spec()).psi_is_zero

"""Closed-loop simulation: right-hand side, integrators, failures, trajectories, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp
from conftest import make_spec
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.errors import ArgumentError, IntegrationError, SpecError
from bearingcert.simulation import Trajectory, build_closed_loop, simulate
from bearingcert.simulation.scipy_backend import (
    jacobian_sparsity,
    numpy_rhs,
    simulate_scipy,
)
from bearingcert.model import formation_from_dict, load_formation
from bearingcert.symbolic.expressions import TIME, parse_expression, position_symbols
from bearingcert.symbolic.backends import (
    CASADI_OPS,
    NUMPY_OPS,
    compile_expression,
    sympy_to_backend,
)


def _three_d():
    return load_formation("bipyramid-3d")


def _loop_rhs(formation, t, x, law="compensated", eps=1e-6):
    """Law (3) written per robot and per neighbour, from the paper's formula."""
    n, p, nl = formation.n, formation.dimension, formation.n_leaders
    X = x.reshape(n, p)
    a, b = formation.gains
    if law == "plain":
        b = 0.0
    psit = float(formation.bound.subs(TIME, t))
    nbrs = {i: [] for i in range(n)}
    for i, j in formation.edges:
        nbrs[i].append(j)
        nbrs[j].append(i)
    out = np.zeros((n, p))
    xs = position_symbols(p)
    for i in range(nl, n):
        u = np.zeros(p)
        for j in nbrs[i]:
            z = (X[j] - X[i]) / np.linalg.norm(X[j] - X[i])
            zs = formation.targets[j] - formation.targets[i]
            xi = z - zs / np.linalg.norm(zs)
            u += a * xi + b * xi / (xi @ xi + eps) * psit**2
        subs = {TIME: t, **{xs[k]: X[i, k] for k in range(p)}}
        psi = [float(e.subs(subs)) for e in formation.dynamics[i - nl]]
        out[i] = u + psi
    if formation.leader_velocity is not None:
        out[:nl] = [float(v.subs(TIME, t)) for v in formation.leader_velocity]
    return out.ravel()


@pytest.mark.parametrize("name", ["paper-case1", "paper-case2", "3d"])
def test_rhs_matches_per_robot_formula(name):
    f = _three_d() if name == "3d" else load_formation(name)
    loop = build_closed_loop(f)
    fn = numpy_rhs(f)
    rng = np.random.default_rng(3)
    for t in (0.0, 0.7, 4.0):
        x = f.initial.ravel() + rng.normal(0, 0.2, f.n * f.dimension)
        ref = _loop_rhs(f, t, x)
        assert np.allclose(np.asarray(loop.rhs(t, x)).ravel(), ref, rtol=1e-12, atol=1e-12)
        assert np.allclose(fn(t, x), ref, rtol=1e-12, atol=1e-12)


def test_rhs_plain_and_exact_law():
    f = load_formation("paper-case1")
    x = f.initial.ravel()
    plain = build_closed_loop(f, law="plain")
    assert plain.b == 0.0
    assert np.allclose(np.asarray(plain.rhs(0.5, x)).ravel(), _loop_rhs(f, 0.5, x, law="plain"))
    exact = build_closed_loop(f, regularization=0.0)
    assert np.allclose(np.asarray(exact.rhs(0.5, x)).ravel(), _loop_rhs(f, 0.5, x, eps=0.0))
    # at the target every xi is 0, and the exact law's Psi(0) = 0: only psi remains
    dx = np.asarray(exact.rhs(0.5, f.targets.ravel())).ravel().reshape(f.n, 2)
    psi = [[float(e.subs({TIME: 0.5, sp.Symbol("x1", real=True): f.targets[i + 2, 0],
                          sp.Symbol("x2", real=True): f.targets[i + 2, 1]})) for e in d]
           for i, d in enumerate(f.dynamics)]
    assert np.isfinite(dx).all()
    assert np.allclose(dx[2:], psi, atol=1e-12)


def test_sympy_to_backend_node_types():
    t, x1, x2 = TIME, *position_symbols(2)
    text = ("abs(x1) - min(x1, x2, 0.5) + max(x2, 1/3) + atan2(x2, x1) + sign(x1 - 0.2)"
            " + sqrt(x2**2 + 1) + exp(-t) + log(t + 2) + pi*e + tanh(x1) + x1**(-2) + x2**1.5")
    expr = parse_expression(text, (t, x1, x2))
    pts = [(0.3, 0.7, 1.2), (-1.1, 0.4, 0.0), (2.0, 3.0, 5.5)]
    for a_, b_, c_ in pts:
        ref = float(expr.subs({x1: a_, x2: b_, t: c_}).evalf(30))
        num = float(sympy_to_backend(expr, {x1: a_, x2: b_, t: c_}, NUMPY_OPS))
        cas = float(sympy_to_backend(expr, {x1: a_, x2: b_, t: c_}, CASADI_OPS))
        comp = float(compile_expression(expr, (x1, x2, t))(a_, b_, c_))
        assert num == pytest.approx(ref, rel=1e-12)
        assert cas == pytest.approx(ref, rel=1e-12)
        assert comp == pytest.approx(ref, rel=1e-12)


def test_sympy_to_backend_error():
    from bearingcert.errors import ExpressionError

    x = sp.Symbol("x")
    with pytest.raises(ExpressionError, match="cannot be converted"):
        sympy_to_backend(sp.gamma(x), {x: 1.0}, NUMPY_OPS)
    with pytest.raises(ExpressionError, match="no value"):
        sympy_to_backend(x + 1, {}, NUMPY_OPS)


def test_vectorised_psi_matches_each_follower():
    spec = make_spec(dynamics={"default": ["0.5*sin(i*x1)/(t+1)", "cos(i*x2)"],
                               4: ["x1*x2", "t"]}, bound="2")
    f = formation_from_dict(spec)
    loop = build_closed_loop(f)
    x = f.initial.ravel() + 0.1
    psi = np.asarray(loop.psi(0.3, x))
    xs = position_symbols(2)
    X = x.reshape(f.n, 2)
    for pos, exprs in enumerate(f.dynamics):
        i = f.n_leaders + pos
        ref = [float(e.subs({TIME: 0.3, xs[0]: X[i, 0], xs[1]: X[i, 1]})) for e in exprs]
        assert np.allclose(psi[:, pos], ref, rtol=1e-13)


def test_construction_scales_to_n1000():
    f = load_formation("grid-1000")
    loop = build_closed_loop(f)  # its cost is measured in benchmarks/, not asserted here
    x = f.initial.ravel()
    assert np.allclose(np.asarray(loop.rhs(0.2, x)).ravel(), numpy_rhs(f)(0.2, x), atol=1e-12)
    pattern = jacobian_sparsity(f)
    assert pattern.nnz <= 4 * (f.n + 2 * f.m)


def test_jacobian_sparsity_contains_casadi_pattern():
    import casadi as ca

    f = load_formation("paper-case2")
    loop = build_closed_loop(f)
    jac = ca.jacobian(loop.ode, loop.x).sparsity()
    rows, cols = jac.get_triplet()
    pattern = jacobian_sparsity(f).toarray()
    assert pattern[np.asarray(rows), np.asarray(cols)].all()


@pytest.mark.parametrize("name", ["paper-case1", "paper-case2", "3d"])
def test_casadi_agrees_with_scipy(name):
    f = _three_d() if name == "3d" else load_formation(name)
    a = simulate(f, horizon=5, points=51)
    b = simulate_scipy(f, "LSODA", horizon=5, points=51)
    assert a.stats.status == "success" and a.stats.steps > 0
    assert np.abs(a.x[-1] - b.x[-1]).max() < 1e-4
    assert abs(a.final_error - b.final_error) < 1e-4


def test_one_follower_two_leaders_plain_lemma2():
    spec = {
        "name": "triangle", "dimension": 2,
        "robots": [{"id": 1, "role": "leader", "target": [0, 0]},
                   {"id": 2, "role": "leader", "target": [2, 0]},
                   {"id": 3, "role": "follower", "target": [1, 1], "initial": [3, 2.5]}],
        "edges": [[1, 3], [2, 3], [1, 2]],
        "gains": {"a": 2, "b": 0},
    }
    f = formation_from_dict(spec)
    traj = simulate(f, horizon=8, points=161, rtol=1e-9, atol=1e-11)
    # Lemma 2 (psi = 0, b = 0): ||e|| never increases
    assert np.all(np.diff(traj.error_norm) <= 1e-8)

    def rhs(_t, y):
        u = np.zeros(2)
        for leader, target in (((0.0, 0.0), (0.0, 0.0)), ((2.0, 0.0), (2.0, 0.0))):
            d = np.asarray(leader) - y
            ds = np.asarray(target) - np.array([1.0, 1.0])
            u += 2 * (d / np.linalg.norm(d) - ds / np.linalg.norm(ds))
        return u

    ref = solve_ivp(rhs, (0, 8), [3.0, 2.5], method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=traj.t)
    assert np.abs(ref.y.T - traj.x[:, 2, :]).max() < 1e-6


def test_moving_leaders_constant_velocity_offset():
    v = np.array([0.2, 0.1])
    spec = {
        "name": "moving-triangle", "dimension": 2,
        "robots": [{"id": 1, "role": "leader", "target": [0, 0]},
                   {"id": 2, "role": "leader", "target": [2, 0]},
                   {"id": 3, "role": "follower", "target": [1, 1], "initial": [1.4, 1.3]}],
        "edges": [[1, 3], [2, 3], [1, 2]],
        "leaders": {"velocity": ["0.2", "0.1"]},
        "gains": {"a": 3, "b": 0},
    }
    f = formation_from_dict(spec)
    traj = simulate(f, horizon=30, points=301)
    # the leaders and the targets move with v exactly
    assert np.allclose(traj.x[-1, :2], f.targets[:2] + 30 * v, atol=1e-6)
    assert np.allclose(traj.targets[-1], f.targets + 30 * v, atol=1e-12)
    # steady state in the moving frame: a * sum_j (z_3j - z*_3j) = v, solved independently
    leaders = f.targets[:2]
    zstar = [(leaders[k] - f.targets[2]) / np.linalg.norm(leaders[k] - f.targets[2])
             for k in range(2)]

    def residual(e):
        pos = f.targets[2] + e
        u = sum(3 * ((leaders[k] - pos) / np.linalg.norm(leaders[k] - pos) - zstar[k])
                for k in range(2))
        return u - v

    offset = fsolve(residual, np.zeros(2), xtol=1e-13)
    assert np.linalg.norm(offset) > 0.01  # the plain law lags: a true offset
    assert np.allclose(traj.x[-1, 2] - traj.targets[-1, 2], offset, atol=1e-5)


def test_eps_zero_is_integration_error():
    f = load_formation("paper-case1")
    with pytest.raises(IntegrationError, match="too much work") as info:
        simulate(f, regularization=0.0, max_steps=5000)  # bounded by max_steps, not a clock
    err = info.value
    assert err.time is not None and 0.0 < err.time < 1.0
    assert err.partial is not None and err.partial.stats.status == err.reason
    assert err.partial.t[0] == 0.0


def test_singular_dynamics_fail_with_time():
    # a drift that blows up at t = 0.5 (not integrable); the plain law cannot hold it
    spec = make_spec(dynamics={"default": ["1/(t - 0.5)**2", "0"]}, bound="1/(t - 0.5)**2")
    f = formation_from_dict(spec)
    with pytest.raises(IntegrationError) as info:
        simulate(f, horizon=1.0, points=11, max_steps=20000, law="plain")
    assert info.value.time is not None
    assert 0.45 <= info.value.time <= 0.5 + 1e-6
    partial = info.value.partial
    assert partial.t[-1] == pytest.approx(0.4) and np.isfinite(partial.x).all()


def test_idas_rk_collocation_agree_with_cvodes(square):
    ref = simulate(square, horizon=2, points=21, law="plain", rtol=1e-10, atol=1e-12)
    # the fixed-step methods are held (step doubling) to the default tolerances, rtol 1e-6
    for integ, kwargs in (("idas", {"rtol": 1e-10, "atol": 1e-12}), ("rk", {"step_size": 1e-3}),
                          ("collocation", {"step_size": 1e-2})):
        other = simulate(square, horizon=2, points=21, law="plain", integrator=integ, **kwargs)
        assert np.abs(other.x - ref.x).max() < 1e-6, integ
        assert other.stats.integrator == integ
        if integ != "idas":
            assert other.stats.error_estimate < other.stats.error_tolerance
            assert not other.stats.accuracy_warning
    rk = simulate(square, horizon=2, points=21, law="plain", integrator="rk", step_size=1e-2)
    assert rk.stats.steps == 200 and rk.stats.rhs_evaluations == 800
    assert rk.step_times.size == 201


def test_chunks_and_stats(square):
    one = simulate(square, horizon=4, points=41)
    many = simulate(square, horizon=4, points=41, chunks=4)
    assert np.abs(one.x - many.x).max() < 1e-5
    for tr in (one, many):
        st = tr.stats
        assert st.steps > 0 and st.rhs_evaluations >= st.steps
        assert st.jacobian_evaluations > 0 and st.wall_time_s > 0
        assert st.min_step is not None and 0 < st.min_step <= 4
    assert many.step_times.size == one.step_times.size == 401


def test_simulate_error(square_dict):
    f = formation_from_dict(square_dict)
    with pytest.raises(ArgumentError, match="integrator"):
        simulate(f, integrator="euler")
    with pytest.raises(ArgumentError, match="horizon"):
        simulate(f, horizon=-1)
    with pytest.raises(ArgumentError, match="max_steps"):
        simulate(f, integrator="rk", step_size=1e-6, max_steps=1000)
    with pytest.raises(ArgumentError, match="did you mean 'horizon'"):
        simulate(f, horizn=3)
    bad = make_spec(square_dict)
    bad["robots"][2]["initial"] = [1, 0]  # on top of leader 2, its neighbour
    with pytest.raises(SpecError, match="same position") as info:
        simulate(formation_from_dict(bad))
    assert info.value.field == "robots[2].initial"


def test_trajectory_save_load(tmp_path, square):
    traj = simulate(square, horizon=2, points=21)
    path = traj.save(tmp_path / "traj")
    assert path.suffix == ".npz"
    back = Trajectory.load(path)
    for name in ("t", "x", "targets", "errors", "error_norm", "scale", "edge_lengths",
                 "xi_norm", "control", "step_times", "step_scale"):
        assert np.array_equal(getattr(back, name), getattr(traj, name))
    assert back.stats == traj.stats and back.ids == traj.ids
    assert back.to_dict()["final_error"] == traj.final_error


def test_trajectory_load_error(tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(SpecError, match="not a bearingcert trajectory"):
        Trajectory.load(bad)


def test_trajectory_derived_series(square):
    traj = simulate(square, horizon=1, points=11)
    x = traj.x
    e = np.linalg.norm(x - square.targets, axis=-1)
    assert np.allclose(traj.errors, e)
    assert np.allclose(traj.error_norm, np.sqrt((e**2).sum(axis=1)))
    c = x - x.mean(axis=1, keepdims=True)
    assert np.allclose(traj.scale, np.sqrt((c**2).sum(axis=(1, 2)) / 4))
    loop = build_closed_loop(square)
    u0 = np.asarray(loop.control(0.0, x[0].ravel()))
    assert np.allclose(traj.control[0], np.linalg.norm(u0, axis=0))
    assert np.all(traj.control[:, :2] == 0)


def test_cli_simulate_json(tmp_path):
    runner = CliRunner()
    out = tmp_path / "t.npz"
    res = runner.invoke(app, ["simulate", "paper-case1", "--horizon", "10", "--json",
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    for key in ("final_error", "max_error_after_transient", "empirical_rate",
                "assumption1_holds", "assumption1_method", "assumption2_holds",
                "assumption4_holds", "min_edge_length", "max_scale", "S0", "sigma",
                "integrator", "steps", "rhs_evaluations", "jacobian_evaluations",
                "wall_time_s", "regularization", "status"):
        assert key in data
    assert data["final_error"] < 1e-3 and data["status"] == "success"
    back = Trajectory.load(out)
    assert back.final_error == pytest.approx(data["final_error"], rel=1e-12)


def test_cli_simulate_exit_codes():
    runner = CliRunner()
    res = runner.invoke(app, ["simulate", "paper-case1", "--regularization", "0",
                              "--max-steps", "3000", "--json"])
    assert res.exit_code == 3
    assert "too much work" in json.loads(res.stdout)["status"]
    assert runner.invoke(app, ["simulate", "paper-case1", "--law", "bogus"]).exit_code == 2
    assert runner.invoke(app, ["simulate", "no-such-spec"]).exit_code == 2


def test_large_formation_state_ordering_matches_natural_order(monkeypatch):
    """Nested-dissection state order + csparse gives the same trajectory as CasADi's default."""
    import bearingcert.simulation.casadi_backend as casadi_backend
    from bearingcert.design.generators import generate_spec
    from bearingcert.model import formation_from_dict

    f = formation_from_dict(generate_spec("grid", 225, seed=3))
    assert 2 * f.n >= casadi_backend.ORDERING_MIN_STATES
    ordered = simulate(f, horizon=0.5, points=11, integrator="casadi-cvodes")
    assert "nested-dissection" in ordered.stats.linear_solver
    monkeypatch.setattr(casadi_backend, "ORDERING_MIN_STATES", 10**9)
    natural = simulate(f, horizon=0.5, points=11, integrator="casadi-cvodes")
    assert natural.stats.linear_solver.startswith("qr")
    np.testing.assert_allclose(ordered.x, natural.x, atol=1e-4)
    assert ordered.error_norm[-1] < ordered.error_norm[0]


def test_simulators_share_a_closed_loop():
    """simulate() again on the same formation reuses its CasADi closed loop (same law and
    eps), and the run is the one a freshly built loop gives."""
    from bearingcert.design.generators import generate_spec
    from bearingcert.simulation import Simulator
    from bearingcert.simulation import integrate

    f = formation_from_dict(make_spec())  # a new object: nothing cached for it yet
    a, b = Simulator(f, horizon=2), Simulator(f, horizon=3, points=31)
    assert a.loop is b.loop
    assert a.loop_build_time_s > 0 and b.loop_build_time_s == 0.0
    assert Simulator(f, regularization=1e-3).loop is not a.loop
    assert Simulator(f, law="plain").loop is not a.loop
    fresh = Simulator(formation_from_dict(make_spec()), horizon=2)  # equal spec, new object
    assert fresh.loop is not a.loop
    assert np.array_equal(fresh.run().x, Simulator(f, horizon=2).run().x)
    # the cache is bounded, and large formations are not kept
    for k in range(integrate.LOOP_CACHE_SIZE + 2):
        Simulator(formation_from_dict(make_spec()), horizon=1).loop
    assert len(integrate._LOOPS) == integrate.LOOP_CACHE_SIZE
    big = formation_from_dict(generate_spec("grid", 200, 2, seed=0, perturbation=0.1))
    s1 = Simulator(big, horizon=0.01, points=2, integrator="casadi-cvodes")
    s2 = Simulator(big, horizon=0.01, points=2, integrator="casadi-cvodes")
    assert s1.loop is not s2.loop


def _constant_gain_run(f, x0, **settings):
    """The pre-runtime-gains integration: CVODES on the closed loop with its gains folded in
    as constants (``loop.ode``), the start time the only parameter, one call over the run."""
    import casadi as ca

    from bearingcert.simulation.casadi_backend import _plugin_options
    from bearingcert.simulation.integrate import Simulator as Sim

    sim = Sim(f, jit="never", **settings)
    loop, s = sim.loop, sim.settings
    tau, t0 = ca.SX.sym("tau"), ca.SX.sym("t0")
    dae = {"t": tau, "x": loop.x, "p": t0, "ode": ca.substitute(loop.ode, loop.t, t0 + tau)}
    k = sim._n_int * sim._per
    F = ca.integrator("F", "cvodes", dae, 0.0, (sim._dt * np.arange(1, k + 1)).tolist(),
                      _plugin_options(s))
    xf = np.asarray(F(x0=x0.ravel(), p=0.0)["xf"])
    return xf.T.reshape(k, f.n, f.dimension)[sim._per - 1:: sim._per]


@pytest.mark.parametrize("name,law", [("paper-case1", "compensated"), ("square", "compensated"),
                                      ("paper-case1", "plain")])
def test_runtime_gains_give_the_constant_gain_trajectory_bit_for_bit(name, law):
    """One simulator, the gains set per run: the same bits as CVODES on the expressions with
    each gain point's gains folded in as constants (the closed loop of that point)."""
    from bearingcert.campaigns.plan import level_formation
    from bearingcert.simulation import Simulator

    f = load_formation(name)
    sim = Simulator(f, law=law, jit="never", horizon=3.0)
    assert sim.loop.gains.numel() == 2
    x0 = f.targets.copy()
    x0[f.n_leaders:] += 0.15
    for a, b in ((3.7, 0.9), (f.gains[0], f.gains[1]), (25.0, 3.3)):
        point = level_formation(f.spec.model_dump(), {"a": a, "b": b, "speed": 1.0,
                                                      "parameters": {}},
                                f.simulation.model_dump() | {"law": law})
        ref = _constant_gain_run(point, x0, horizon=3.0)
        traj = sim.run(x0[f.n_leaders:], gains=(a, b))
        assert np.array_equal(traj.x[1:], ref)
        # the control series from the parametric function equals the constant loop's
        const = build_closed_loop(point, law=law)
        u = np.asarray(const.control.map(traj.t.size)(traj.t[None, :],
                                                      traj.x.reshape(traj.t.size, -1).T))
        u = u.reshape(f.dimension, traj.t.size, f.n).transpose(1, 2, 0)
        assert np.array_equal(traj.control, np.linalg.norm(u, axis=-1))
    assert sim.loop_build_time_s >= 0 and sim.runs == 3


@pytest.mark.parametrize("jit", ["never", "always"])
def test_runtime_parameters_give_each_parameter_point_s_own_trajectory_bit_for_bit(jit):
    """One simulator with the dynamics parameters at run time: each parameter point (and gain
    point) gives the same bits as CVODES on that point's own closed loop, its parameter
    folded in by the spec loader (an independent build and integration)."""
    from bearingcert.campaigns.plan import level_formation
    from bearingcert.simulation import Simulator, jit as jit_mod

    if jit == "always" and jit_mod.c_compiler() is None:
        pytest.skip("no C compiler")
    f = load_formation("square-class")
    sim = Simulator(f, runtime_parameters=True, jit=jit, horizon=3.0)
    assert sim.loop.parameter_names == ("k",) and sim.loop.parameters.numel() == 1
    x0 = f.targets.copy()
    x0[f.n_leaders:] += np.array([[0.2, -0.15], [0.1, 0.25]])
    for k, (a, b) in ((0.01, f.gains), (0.037, (12.0, 1.5)), (0.07, f.gains)):
        point = level_formation(f.spec.model_dump(), {"a": a, "b": b, "speed": 1.0,
                                                      "parameters": {"k": k}},
                                f.simulation.model_dump())
        assert sim.accepts(point)
        traj = sim.run(x0[f.n_leaders:], gains=(a, b), dynamics_of=point)
        assert np.array_equal(traj.x[1:], _constant_gain_run(point, x0, horizon=3.0))
        fresh = Simulator(point, jit=jit, horizon=3.0).run(x0[f.n_leaders:])
        assert np.array_equal(traj.x, fresh.x) and np.array_equal(traj.control, fresh.control)
    assert sim.runs == 3


def test_runtime_parameters_refuse_what_folds_a_parameter():
    from bearingcert.campaigns.plan import level_formation
    from bearingcert.simulation import Simulator

    spec = load_formation("square-class").spec.model_dump()
    spec["parameters"]["k"]["range"] = [0.0, 0.07]
    f = formation_from_dict(spec)
    sim = Simulator(f, runtime_parameters=True, horizon=1.0)

    def point(k, default=None):
        spec = f.spec.model_dump()
        if default is not None:
            spec["dynamics"] = {"default": default}
        return level_formation(spec, {"a": 20.0, "b": 2.0, "speed": 1.0,
                                      "parameters": {"k": k}}, f.simulation.model_dump())

    assert not sim.accepts(point(0.0))                  # 0 * x is dropped by CasADi
    with pytest.raises(ArgumentError, match="parameter value of 0"):
        sim.run(dynamics_of=point(0.0))
    # k**2 at k = 0.07: the loader folds 49/10000 (one rounding), the loop would compute
    # 0.07 * 0.07 (another): refused, checked on the expressions (at k = 0.04 they agree)
    squared = ["k**2*sin(x1)/(t + 1)", "k*sin(x2)/(t + 1)"]
    sq = Simulator(point(0.04, squared), runtime_parameters=True, horizon=1.0)
    assert sq.loop.parameter_names == ("k",) and sq.accepts(point(0.01, squared))
    assert not sq.accepts(point(0.07, squared))
    with pytest.raises(ArgumentError, match="not the parametric ones"):
        sq.loop.parameter_values(point(0.07, squared))
    assert sq.loop.parameter_values(point(0.01, squared)).tolist() == [0.01]
    low = point(0.01, squared)
    assert np.array_equal(sq.run(dynamics_of=low).x, Simulator(low, horizon=1.0).run().x)
    # at k = 0.05 the spec's own point folds differently: the loop has no runtime parameters
    assert Simulator(point(0.05, squared), runtime_parameters=True).loop.parameter_names == ()
    # the gains alone are runtime parameters without the flag; the parameters are not
    plain = Simulator(f, horizon=1.0)
    assert not plain.accepts(point(0.03)) and plain.loop.parameters.numel() == 0
    with pytest.raises(ArgumentError, match="no runtime dynamics parameters"):
        plain.run(dynamics_of=point(0.03))
    # a formation that differs beyond its parameters and gains is refused
    moved = f.spec.model_dump()
    moved["robots"][2]["target"] = [1.0, 1.5]
    other = level_formation(moved, {"a": 20.0, "b": 2.0, "speed": 1.0, "parameters": {"k": 0.03}},
                            f.simulation.model_dump())
    assert not sim.accepts(other)


def test_runtime_gains_refuse_what_changes_the_expressions():
    from bearingcert.simulation import Simulator

    f = load_formation("square")
    sim = Simulator(f, horizon=1.0)
    with pytest.raises(ArgumentError, match="b = 0 drops the compensation term"):
        sim.run(gains=(2.0, 0.0))
    plain = Simulator(f, law="plain", horizon=1.0)  # b is ignored by the plain law
    assert np.array_equal(plain.run(gains=(2.0, 0.0)).x, plain.run(gains=(2.0, 5.0)).x)
    assert build_closed_loop(f).gain_values((3.0, 0.5)).tolist() == [3.0, 0.5]

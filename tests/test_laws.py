"""Control laws as objects (bearingcert.dynamics.laws), the Simulator and x0."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest
from typer.testing import CliRunner

import bearingcert.simulation.closedloop as closedloop
from bearingcert.cli.app import app
from bearingcert.dynamics import LAWS, ControlLaw, get_law, register_law
from bearingcert.errors import ArgumentError, SpecError
from bearingcert.simulation import Simulator, simulate
from bearingcert.simulation.scipy_backend import numpy_rhs, simulate_scipy
from bearingcert.model import formation_from_dict
from conftest import make_spec


class SaturatedLaw(ControlLaw):
    """A third law, defined here: a xi with each edge's term clipped to norm 0.5."""

    name = "test-saturated"
    title = "a xi, clipped to norm 0.5 per edge"

    def _casadi_term(self, xi, a, b, psitilde, eps):
        p = xi.shape[0]
        norm = ca.repmat(ca.sqrt(ca.sum1(xi * xi)) + 1e-300, p, 1)
        return a * xi * ca.fmin(1, 0.5 / (a * norm))

    def _numpy_term(self, xi, a, b, psitilde, eps):
        norm = np.linalg.norm(xi, axis=1, keepdims=True) + 1e-300
        return a * xi * np.minimum(1.0, 0.5 / (a * norm))


@pytest.fixture
def saturated():
    law = register_law(SaturatedLaw(), replace=True)
    yield law
    LAWS.pop(law.name, None)


def test_third_law_plugs_in(square_dict, saturated):
    """A law defined in a test file: accepted by the spec, the CasADi and the NumPy back ends."""
    f = formation_from_dict(make_spec(square_dict, simulation={"law": "test-saturated",
                                                               "horizon": 4}))
    assert f.simulation.law == "test-saturated"
    traj = simulate(f, points=41)
    assert traj.stats.law == "test-saturated"
    # the control effort respects the clip: each follower has at most deg_i edges of norm 0.5
    deg = np.bincount(f.edges.ravel(), minlength=f.n)
    assert np.all(traj.control[:, f.n_leaders:] <= 0.5 * deg[f.n_leaders:] + 1e-12)
    cross = simulate_scipy(f, "LSODA", points=41, rtol=1e-9, atol=1e-11)
    assert np.allclose(traj.x, cross.x, atol=1e-4)


def test_casadi_and_numpy_terms_agree(square, saturated):
    rng = np.random.default_rng(3)
    for law in LAWS.values():
        for _ in range(3):
            x = square.targets + rng.normal(scale=0.2, size=square.targets.shape)
            x[:2] = square.targets[:2]
            loop = closedloop.build_closed_loop(square, law=law, regularization=1e-3)
            cas = np.asarray(loop.rhs(0.3, x.ravel())).ravel()
            num = numpy_rhs(square, law=law, regularization=1e-3)(0.3, x.ravel())
            assert np.allclose(cas, num, rtol=1e-12, atol=1e-12), law.name


def test_get_law_error():
    with pytest.raises(ArgumentError, match="did you mean 'plain'"):
        get_law("plian")
    with pytest.raises(ArgumentError, match="already registered"):
        register_law(type(get_law("plain"))())


def test_unknown_law_in_spec_error(square_dict):
    with pytest.raises(SpecError, match="simulation.law"):
        formation_from_dict(make_spec(square_dict, simulation={"law": "magic"}))


def test_unregistered_law_object_error(square):
    with pytest.raises(ArgumentError, match="not registered"):
        simulate(square, law=SaturatedLaw(), horizon=1)


def test_plain_law_ignores_b(square):
    plain = get_law("plain")
    assert plain.effective_gains(10, 3) == (10.0, 0.0) and not plain.paper_conditions
    assert plain.certifiable and get_law("compensated").paper_conditions
    assert not SaturatedLaw().certifiable  # a new law is not covered unless it says so


def test_simulate_x0_followers_and_all_robots(square):
    start = square.targets[square.n_leaders:] + np.array([[0.1, -0.05], [0.02, 0.1]])
    a = simulate(square, x0=start, horizon=2, points=21)
    full = np.vstack([square.initial[:square.n_leaders], start])
    b = simulate(square, x0=full, horizon=2, points=21)
    assert np.array_equal(a.x[0], full) and np.array_equal(a.x, b.x)
    # the error at t = 0 is the closed form ||x0 - x*||
    assert a.error_norm[0] == pytest.approx(np.linalg.norm(start - square.targets[2:]), rel=1e-14)


def test_simulate_x0_error(square):
    with pytest.raises(ArgumentError, match="shape"):
        simulate(square, x0=np.zeros((3, 2)), horizon=1)
    moved = square.initial.copy()
    moved[0] += 0.1
    with pytest.raises(ArgumentError, match="leaders"):
        simulate(square, x0=moved, horizon=1)
    on_leader = square.initial[2:].copy()
    on_leader[0] = square.initial[1]
    with pytest.raises(ArgumentError, match="same position"):
        simulate(square, x0=on_leader, horizon=1)
    with pytest.raises(ArgumentError, match="finite"):
        simulate(square, x0=np.full((2, 2), np.nan), horizon=1)


def test_settings_and_keywords_combine(square):
    from bearingcert.simulation import resolve_settings

    base = resolve_settings(square, horizon=3, rtol=1e-8)
    both = resolve_settings(square, base, rtol=1e-7)
    assert (both.horizon, both.rtol) == (3.0, 1e-7)  # keywords win over settings
    with pytest.raises(ArgumentError, match="did you mean 'rtol'"):
        resolve_settings(square, base, rtoll=1e-7)
    with pytest.raises(ArgumentError, match="'points'"):
        resolve_settings(square, points=1)


def test_simulator_builds_once(square, monkeypatch):
    """Many starts on one Simulator: the closed loop and its integrator are built once."""
    calls = {"loop": 0, "integrator": 0}
    real_loop, real_integrator = closedloop.build_closed_loop, ca.integrator

    def count_loop(*args, **kwargs):
        calls["loop"] += 1
        return real_loop(*args, **kwargs)

    def count_integrator(*args, **kwargs):
        calls["integrator"] += 1
        return real_integrator(*args, **kwargs)

    import bearingcert.simulation.integrate as integrate

    monkeypatch.setattr(integrate, "build_closed_loop", count_loop)
    monkeypatch.setattr(ca, "integrator", count_integrator)
    sim = Simulator(square, horizon=1, points=11)
    rng = np.random.default_rng(0)
    finals = []
    for _ in range(5):
        x0 = square.targets[2:] + rng.normal(scale=0.1, size=(2, 2))
        finals.append(sim.run(x0).final_error)
    assert calls == {"loop": 1, "integrator": 1} and sim.runs == 5
    # reuse changes nothing: a fresh simulate of the last start gives the same trajectory
    monkeypatch.undo()
    again = simulate(square, x0=x0, horizon=1, points=11)
    assert again.final_error == finals[-1]


def test_cli_simulate_x0(tmp_path):
    path = tmp_path / "x0.json"
    path.write_text(json.dumps([[1.1, 1.05], [-0.05, 0.9]]))
    res = CliRunner().invoke(app, ["simulate", "square", "--horizon", "2", "--x0", str(path),
                                   "--json"])
    assert res.exit_code in (0, 1), res.output
    data = json.loads(res.stdout)
    assert data["initial_error"] == pytest.approx(np.hypot(0.1, 0.05) * np.sqrt(2), rel=1e-12)
    bad = tmp_path / "x0.csv"
    bad.write_text("1, 2, 3\n")
    res = CliRunner().invoke(app, ["simulate", "square", "--x0", str(bad)])
    assert res.exit_code == 2 and "shape" in res.output and "Traceback" not in res.output


def test_law_without_its_terms_error():
    """A law that defines only one back end's term cannot be instantiated at all."""

    class Half(ControlLaw):
        name = "test-half"

        def _numpy_term(self, xi, a, b, psitilde, eps):
            return a * xi

    with pytest.raises(TypeError, match="_casadi_term"):
        Half()

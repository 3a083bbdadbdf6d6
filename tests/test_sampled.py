"""The law as robots run it: sampled-data control, bearing noise and bias, delay, saturation."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.errors import ArgumentError
from bearingcert.implementation import (
    SampledController,
    SampledSimulator,
    simulate_sampled,
)
from bearingcert.implementation.kernels import get_kernels, numba_available
from bearingcert.implementation.model import (
    DelayLine,
    angles_between,
    bias_direction,
    draw_noise,
    perturb_bearings,
    saturate,
    signed_angles,
)
from bearingcert.simulation import simulate
from bearingcert.model import formation_from_dict, load_formation
from bearingcert.model.spec import ImplementationSpec
from bearingcert.tolerances import RK4_STABILITY_LIMIT

ROOT = Path(__file__).resolve().parents[1]
SQUARE = ROOT / "formations" / "square.yaml"


def _square_dict(**implementation):
    data = yaml.safe_load(SQUARE.read_text())
    if implementation:
        data["implementation"] = implementation
    return data


def _with_impl(formation, **fields):
    return replace(formation, spec=formation.spec.model_copy(
        update={"implementation": ImplementationSpec(**fields)}))


def _unit(rng, k, p):
    v = rng.standard_normal((k, p))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# --------------------------------------------------------------------------- reproducibility


@pytest.mark.parametrize("name", ["square", "bipyramid-3d"])
def test_bit_for_bit_reproducible_for_a_seed(name):
    f = load_formation(name)
    kw = dict(period=0.02, noise=0.02, bias=0.01, delay=2, saturation=3.0, horizon=3, points=31)
    a = simulate_sampled(f, seed=11, **kw)
    b = simulate_sampled(f, seed=11, **kw)
    for key in ("x", "control", "error_norm", "step_times", "step_scale", "step_min_edge_length"):
        assert np.array_equal(getattr(a.trajectory, key), getattr(b.trajectory, key)), key
    for key in ("sample_error", "period_max_error", "saturated_fraction", "robot_duty_cycle"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert a.to_dict() | {"wall_time_s": 0, "build_time_s": 0} == \
        b.to_dict() | {"wall_time_s": 0, "build_time_s": 0}
    c = simulate_sampled(f, seed=12, **kw)
    assert not np.array_equal(a.trajectory.x, c.trajectory.x)
    # a simulator built once gives the same run again
    sim = SampledSimulator(f, seed=11, **kw)
    assert np.array_equal(sim.run().trajectory.x, a.trajectory.x)
    assert np.array_equal(sim.run().trajectory.x, a.trajectory.x) and sim.runs == 2


def test_trajectory_record_is_a_trajectory_with_honest_stats():
    f = load_formation("square")
    run = simulate_sampled(f, period=0.05, substeps=3, horizon=2, points=5)
    tr, st = run.trajectory, run.trajectory.stats
    assert (st.integrator, st.steps) == ("sampled-zoh(rk4)", 40)
    assert st.min_step == pytest.approx(0.05 / 3)
    assert st.rhs_evaluations == run.psi_evaluations == 1 + 4 * 3 * 40
    assert st.jacobian_evaluations is None and st.rejected_steps is None
    assert "no linear solves" in st.linear_solver and "kernels" in st.messages
    assert tr.t.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    # inter-sample points: every substep midpoint and interior substep end, and every sample
    assert tr.step_times.size == 41 + 40 * (2 * 3 - 1)
    assert np.all(np.diff(tr.step_times) >= 0)
    from bearingcert.checks.trajectory import analyze_trajectory

    rep = analyze_trajectory(tr, f)
    assert rep.assumption2_holds and rep.assumption4_holds
    assert run.rk4_stable and run.stiffness < 0.01


# --------------------------------------------------------------------------- the noise model


def test_noise_statistics_2d():
    rng = np.random.default_rng(0)
    k, noise, bias = 200_000, 0.03, 0.01
    v = _unit(rng, k, 2)
    g, _ = draw_noise(rng, k, 2)
    w = perturb_bearings(v, noise=noise, bias=bias, angles=g)
    assert np.allclose(np.linalg.norm(w, axis=1), 1.0, atol=1e-14)
    ang = signed_angles(v, w)
    se = noise / math.sqrt(k)
    assert abs(ang.mean() - bias) < 5 * se                      # mean angle error = bias
    assert abs(ang.std() - noise) < 5 * noise / math.sqrt(2 * k)  # spread = noise
    assert abs(np.abs(ang - bias).mean() - noise * math.sqrt(2 / math.pi)) < 5 * se
    # the bias alone is an exact counter-clockwise rotation
    w0 = perturb_bearings(v, noise=0.0, bias=bias, angles=np.zeros(k))
    assert np.allclose(signed_angles(v, w0), bias, atol=1e-14)


def test_noise_statistics_3d():
    rng = np.random.default_rng(1)
    k, noise, bias = 200_000, 0.03, 0.02
    v = _unit(rng, k, 3)
    # bias: exactly `bias` away from v, toward +e3 (toward +e1 near the poles)
    vb = perturb_bearings(v, noise=0.0, bias=bias, angles=np.zeros(k))
    assert np.allclose(angles_between(v, vb), bias, atol=1e-13)
    t = bias_direction(v)
    assert np.allclose((t * v).sum(axis=1), 0.0, atol=1e-14)
    polar = np.abs(v[:, 2]) > 0.9
    assert np.all(vb[~polar, 2] > v[~polar, 2]) and np.all(t[polar, 0] > 0)
    # noise: the angle to the biased bearing is half-normal |noise g|, the direction uniform
    g, q = draw_noise(rng, k, 3)
    w = perturb_bearings(v, noise=noise, bias=bias, angles=g, directions=q)
    assert np.allclose(np.linalg.norm(w, axis=1), 1.0, atol=1e-14)
    ang = angles_between(vb, w)
    assert np.allclose(ang, np.abs(noise * g), atol=1e-12)
    se = noise / math.sqrt(k)
    assert abs(ang.mean() - noise * math.sqrt(2 / math.pi)) < 5 * se
    assert abs(math.sqrt((ang**2).mean()) - noise) < 5 * se
    # the error's direction in the tangent plane of vb: mean zero, isotropic
    e1 = bias_direction(vb)
    e2 = np.cross(vb, e1)
    d = w - (w * vb).sum(axis=1, keepdims=True) * vb
    c1, c2 = (d * e1).sum(axis=1), (d * e2).sum(axis=1)
    assert abs(c1.mean()) < 5 * se and abs(c2.mean()) < 5 * se
    assert abs(c1.var() / c2.var() - 1.0) < 0.03
    assert abs((np.arctan2(c2, c1) > 0).mean() - 0.5) < 0.01


@pytest.mark.parametrize("dim", [2, 3])
def test_measurements_in_the_loop_follow_the_model(dim):
    """The loop's measured bearings (record) against the true bearings of the recorded states."""
    f = load_formation("square" if dim == 2 else "bipyramid-3d")
    noise, bias = 0.05, 0.02
    run = simulate_sampled(f, period=0.01, noise=noise, bias=bias, seed=3, horizon=2,
                           points=3, record=True)
    rec = run.record
    ctl = SampledController(f, "compensated", f.simulation.regularization)
    true, meas = [], []
    for k in range(rec.measurements.shape[0]):
        Z = ctl.bearings(rec.states[k])[0]
        v = ctl.sign[:, None] * Z[ctl.edge]              # what each follower sees
        w = ctl.sign[:, None] * (rec.measurements[k] + ctl.zstar[ctl.edge])
        true.append(v)
        meas.append(w)
    v, w = np.concatenate(true), np.concatenate(meas)
    K = v.shape[0]
    if dim == 2:
        ang = signed_angles(v, w)
        assert abs(ang.mean() - bias) < 5 * noise / math.sqrt(K)
        assert abs(ang.std() - noise) < 6 * noise / math.sqrt(2 * K)
    else:
        vb = perturb_bearings(v, noise=0.0, bias=bias, angles=np.zeros(K))
        ang = angles_between(vb, w)
        assert abs(ang.mean() - noise * math.sqrt(2 / math.pi)) < 5 * noise / math.sqrt(K)
        assert abs(math.sqrt((ang**2).mean()) - noise) < 5 * noise / math.sqrt(K)


@pytest.mark.skipif(not numba_available(), reason="numba not installed")
@pytest.mark.parametrize("dim", [2, 3])
def test_numba_kernels_match_the_numpy_reference(dim):
    rng = np.random.default_rng(5)
    nb, ref = get_kernels("numba"), get_kernels("numpy")
    n, m = 50, 120
    X = rng.standard_normal((n, dim))
    tails = rng.integers(0, n, m)
    heads = (tails + 1 + rng.integers(0, n - 1, m)) % n
    for a, b in zip(nb.bearings(X, tails, heads), ref.bearings(X, tails, heads)):
        assert np.allclose(a, b, rtol=1e-14, atol=1e-15)
    Z = ref.bearings(X, tails, heads)[0]
    zstar = _unit(rng, m, dim)
    K = 200
    edge = rng.integers(0, m, K)
    sign = np.where(rng.random(K) < 0.5, 1.0, -1.0)
    g, q = draw_noise(rng, K, dim)
    for noise, bias in ((0.0, 0.0), (0.0, 0.1), (0.05, 0.0), (0.05, -0.1)):
        a = nb.measure(Z, edge, sign, zstar, noise, bias, g if noise else None, q)
        b = ref.measure(Z, edge, sign, zstar, noise, bias, g if noise else None, q)
        assert np.allclose(a, b, rtol=0, atol=1e-14), (noise, bias)
    T = rng.standard_normal((K, dim))
    robot = rng.integers(0, n, K)
    assert np.allclose(nb.scatter(T, robot, sign, n), ref.scatter(T, robot, sign, n), atol=1e-13)
    assert nb.min_length(X, tails, heads) == pytest.approx(ref.min_length(X, tails, heads), 1e-14)
    off = rng.standard_normal(dim)
    for a, b in zip(nb.point_stats(X, Z[:n] if m >= n else X, off),
                    ref.point_stats(X, Z[:n] if m >= n else X, off)):
        assert a == pytest.approx(b, rel=1e-13)
    P1, P2, P3 = (rng.standard_normal((n, dim)) for _ in range(3))
    assert nb.stiffness(P1, P2, P3, 0.01) == pytest.approx(ref.stiffness(P1, P2, P3, 0.01), 1e-13)
    # a whole run agrees too
    f = load_formation("square" if dim == 2 else "bipyramid-3d")
    kw = dict(period=0.02, noise=0.02, bias=0.01, seed=2, horizon=2, points=11)
    ra = simulate_sampled(f, kernels="numba", **kw)
    rb = simulate_sampled(f, kernels="numpy", **kw)
    assert (ra.kernels, rb.kernels) == ("numba", "numpy")
    assert np.allclose(ra.trajectory.x, rb.trajectory.x, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- saturation, delay


def test_saturation_is_never_exceeded():
    f = load_formation("square")
    limit = 0.5
    run = simulate_sampled(f, period=0.02, noise=0.02, saturation=limit, seed=1, horizon=4,
                           points=41, record=True)
    u = run.record.inputs[:, f.n_leaders:]
    raw = run.record.unsaturated[:, f.n_leaders:]
    norms = np.linalg.norm(u, axis=-1)
    assert norms.max() <= limit and run.max_input <= limit
    assert run.trajectory.control.max() <= limit
    assert run.max_unsaturated_input > 5 * limit
    hit = np.linalg.norm(raw, axis=-1) > limit
    assert 0 < run.saturation_duty_cycle == pytest.approx(hit.mean())
    assert np.allclose(u[~hit], raw[~hit], rtol=0, atol=0)
    # the saturated input keeps the law's direction
    cos = (u[hit] * raw[hit]).sum(-1) / (norms[hit] * np.linalg.norm(raw[hit], axis=-1))
    assert np.allclose(cos, 1.0, atol=1e-12)
    assert run.saturated_fraction.shape == (run.samples,)
    # the float norm is within the limit even where scaling rounds up
    rng = np.random.default_rng(0)
    big = rng.standard_normal((10_000, 3)) * 10.0 ** rng.uniform(-3, 300, (10_000, 1))
    for lim in (1e-3, 0.1, 1.0, 3.0, 7.77):
        out, active = saturate(big.copy(), lim)
        assert np.linalg.norm(out, axis=1).max() <= lim and active.any()


def test_delay_shifts_the_measurement_by_exactly_d_samples():
    f = load_formation("square")
    d, seed, noise = 3, 4, 0.02
    run = simulate_sampled(f, period=0.02, noise=noise, delay=d, seed=seed, horizon=1,
                           points=2, record=True)
    rec = run.record
    ctl = SampledController(f, f.simulation.law, f.simulation.regularization)
    rng = np.random.default_rng(seed)
    for k in range(run.samples):
        # the measurement taken at sample k is of the state at sample k, with the k-th draw
        g, _ = draw_noise(rng, ctl.count, 2)
        assert np.array_equal(rec.measurements[k], ctl.measure(rec.states[k], noise=noise,
                                                               angles=g))
        # the input held on [t_k, t_k+1) is computed from the measurement of sample k - d
        used = rec.measurements[max(k - d, 0)]
        assert np.array_equal(rec.unsaturated[k], ctl.inputs(used, rec.times[k])), k
    # and not from any other sample
    assert not np.array_equal(rec.unsaturated[10], ctl.inputs(rec.measurements[10 - d + 1],
                                                              rec.times[10]))
    line = DelayLine(0)
    assert [line.push(k) for k in range(3)] == [0, 1, 2]


def test_no_noise_no_delay_is_the_continuous_law_at_the_samples():
    f = load_formation("square")
    run = simulate_sampled(f, period=0.05, horizon=1, points=2, record=True)
    from bearingcert.simulation.scipy_backend import numpy_rhs

    rhs = numpy_rhs(f, regularization=f.simulation.regularization)
    ctl = SampledController(f, "compensated", f.simulation.regularization)
    psi = f.initial * 0.0
    for k in (0, 7, 19):
        X = run.record.states[k]
        t = run.record.times[k]
        full = rhs(t, X.ravel()).reshape(X.shape)        # psi + u of the continuous law
        from bearingcert.implementation.sampled import _PsiField

        psi = np.zeros_like(X)
        psi[f.n_leaders:] = _PsiField(f)(t, X[f.n_leaders:])
        assert np.allclose(run.record.inputs[k], full - psi, rtol=1e-13, atol=1e-13)
        assert np.allclose(run.record.inputs[k], ctl.inputs(ctl.measure(X), t), rtol=0, atol=0)


def test_exact_flow_without_psi():
    data = _square_dict()
    data.pop("dynamics")
    f = formation_from_dict(data)
    run = simulate_sampled(f, period=0.05, horizon=1, points=21, record=True, substeps=4)
    assert run.integrator == run.trajectory.stats.integrator == "exact-flow"
    assert run.substeps == 1 and run.stiffness is None and run.rk4_stable is None
    rec = run.record
    for k in range(run.samples):
        step = rec.states[k] + (rec.times[k + 1] - rec.times[k]) * rec.inputs[k]
        assert np.allclose(rec.states[k + 1], step, rtol=0, atol=1e-15)


def test_moving_leaders_follow_v():
    f = load_formation("paper-case2")
    run = simulate_sampled(f, period=0.01, horizon=4, points=5, law="plain")
    cont = simulate(f, horizon=4, points=5, law="plain")
    lead = slice(0, f.n_leaders)
    assert np.allclose(run.trajectory.x[:, lead], cont.x[:, lead], atol=1e-9)
    assert np.allclose(run.trajectory.targets, cont.targets, atol=1e-12)
    assert np.abs(run.trajectory.x - cont.x).max() < 0.01      # O(h) behind the continuous law
    # law (3) itself is a high-gain law near xi = 0 (b psitilde^2 / ||xi||): held for 10 ms it
    # overshoots, and the implemented run stays far from the continuous one; at 0.1 ms it does not
    fast = simulate_sampled(f, period=1e-4, horizon=1, points=3)
    slow = simulate_sampled(f, period=1e-2, horizon=1, points=3)
    assert fast.trajectory.final_error < 0.05
    assert slow.trajectory.final_error > 1.0
    assert slow.max_input > 100


def test_stiffness_estimate_and_substeps():
    data = _square_dict()
    data["dynamics"] = {"default": ["-200*(x1 - 1)/(t+1)", "-200*(x2 - 1)/(t+1)"]}
    data["bound"] = "1000/(t+1)"
    f = formation_from_dict(data)
    one = simulate_sampled(f, period=0.02, horizon=0.2, points=3)
    # rho = 200 / (t + 1) at the stages' time t = h_sub / 2 of the first period
    assert one.stiffness == pytest.approx(0.02 * 200 / 1.01, rel=1e-9)
    assert one.rk4_stable is False and "use substeps >= 2" in one.trajectory.stats.messages
    two = simulate_sampled(f, period=0.02, horizon=0.2, points=3, substeps=2)
    assert two.stiffness == pytest.approx(0.01 * 200 / 1.005, rel=1e-9) and two.rk4_stable
    assert two.stiffness <= RK4_STABILITY_LIMIT


# --------------------------------------------------------------------------- h -> 0


def test_converges_to_the_continuous_run_at_first_order():
    """ZOH: max ||x_h(t) - x(t)|| on the output grid shrinks like h (square, psi kept)."""
    f = load_formation("square")
    for law, eps in (("compensated", 1e-2), ("plain", 1e-6)):
        ref = simulate(f, horizon=2, points=21, rtol=1e-10, atol=1e-12, law=law,
                       regularization=eps)
        errs = []
        for h in (0.02, 0.01, 0.005, 0.0025):
            run = simulate_sampled(f, period=h, horizon=2, points=21, law=law,
                                   regularization=eps)
            assert np.allclose(run.trajectory.t, ref.t, rtol=0, atol=1e-12)
            errs.append(np.abs(run.trajectory.x - ref.x).max())
        order = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        assert np.all((order > 0.9) & (order < 1.15)), (law, errs, order)
        assert errs[-1] < 2e-3


# --------------------------------------------------------------------------- spec, CLI


@pytest.mark.parametrize("section, field", [
    ({"period": -0.01}, "implementation.period"),
    ({"period": 0}, "implementation.period"),
    ({}, "implementation.period"),
    ({"period": 0.01, "noise": -0.1}, "implementation.noise"),
    ({"period": 0.01, "noise": 2.0}, "implementation.noise"),
    ({"period": 0.01, "bias": 3.0}, "implementation.bias"),
    ({"period": 0.01, "delay": 1.5}, "implementation.delay"),
    ({"period": 0.01, "delay": -1}, "implementation.delay"),
    ({"period": 0.01, "delay": True}, "implementation.delay"),
    ({"period": 0.01, "saturation": 0}, "implementation.saturation"),
    ({"period": 0.01, "seed": -3}, "implementation.seed"),
    ({"period": 0.01, "substeps": 0}, "implementation.substeps"),
    ({"period": 0.01, "jitter": 0.1}, "implementation.jitter"),
    ({"period": ".nan"}, "implementation.period"),
])
def test_bad_implementation_values_exit_2_with_one_line(tmp_path, section, field):
    data = _square_dict()
    data["implementation"] = section
    path = tmp_path / "bad.yaml"
    text = yaml.safe_dump(data).replace("'.nan'", ".nan")
    path.write_text(text)
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and field in lines[0], result.stderr


def test_good_implementation_validates(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(yaml.safe_dump(_square_dict(period=0.02, noise=0.0175, bias=-0.01, delay=2,
                                                saturation=None, seed=9, substeps=2)))
    assert CliRunner().invoke(app, ["validate", str(path)]).exit_code == 0
    f = load_formation(str(path))
    assert f.spec.implementation.delay == 2 and f.spec.implementation.saturation is None


def test_simulate_implementation_sampled_cli(tmp_path):
    path = tmp_path / "impl.yaml"
    path.write_text(yaml.safe_dump(_square_dict(period=0.02, noise=0.0175, seed=1)))
    runner = CliRunner()
    out = tmp_path / "run.npz"
    res = runner.invoke(app, ["simulate", str(path), "--implementation", "sampled", "--horizon",
                              "3", "--impl", "saturation=2", "--json", "--out", str(out)])
    assert res.exit_code in (0, 1), res.output
    doc = json.loads(res.stdout)
    assert doc["integrator"] == "sampled-zoh(rk4)" and doc["steps"] == 150
    assert doc["implementation"]["implementation"]["saturation"] == 2.0
    assert doc["implementation"]["max_input"] <= 2.0
    from bearingcert.simulation.trajectory import Trajectory

    assert Trajectory.load(out).stats.integrator == "sampled-zoh(rk4)"
    text = runner.invoke(app, ["simulate", str(path), "--implementation", "sampled",
                               "--horizon", "2"])
    assert "implemented: h = 20 ms, 1° noise" in text.stdout and "duty cycle" not in text.stdout
    for args, needle in ((["--impl", "nois=1"], "did you mean 'noise'"),
                         (["--impl", "period=-1"], "'period'"),
                         (["--impl", "period"], "KEY=VALUE"),
                         (["--rtol", "1e-3"], "not used by the sampled-data loop")):
        bad = runner.invoke(app, ["simulate", str(path), "--implementation", "sampled", *args])
        assert bad.exit_code == 2 and needle in bad.stderr, (args, bad.stderr)
        assert len(bad.stderr.strip().splitlines()) == 1
    for args, needle in ((["--implementation", "digital"], "continuous, sampled"),
                         (["--impl", "noise=0.1"], "needs --implementation sampled")):
        bad = runner.invoke(app, ["simulate", "square", *args])
        assert bad.exit_code == 2 and needle in bad.stderr
    nosec = runner.invoke(app, ["simulate", "square", "--implementation", "sampled"])
    assert nosec.exit_code == 2 and "no 'implementation:' section" in nosec.stderr
    ok = runner.invoke(app, ["simulate", "square", "--implementation", "sampled", "--impl",
                             "period=0.05", "--horizon", "1", "--json"])
    assert json.loads(ok.stdout)["implementation"]["samples"] == 20


def test_library_arguments():
    f = load_formation("square")
    with pytest.raises(ArgumentError, match="no 'implementation:' section"):
        simulate_sampled(f)
    with pytest.raises(ArgumentError, match="did you mean 'noise'"):
        simulate_sampled(f, period=0.1, nose=0.1)
    with pytest.raises(ArgumentError, match="'integrator' is not used"):
        simulate_sampled(f, period=0.1, integrator="rk")
    with pytest.raises(ArgumentError, match="max_steps"):
        simulate_sampled(f, period=1e-4, horizon=20)
    run = simulate_sampled(_with_impl(f, period=0.1), horizon=1, points=3, delay=1)
    assert run.implementation.delay == 1 and run.samples == 10


# --------------------------------------------------------------------------- certify


def test_certify_compares_the_continuous_law_and_the_implementation():
    jsonschema = pytest.importorskip("jsonschema")
    from bearingcert.certificate.certify import certify
    from bearingcert.jsonutil import dumps
    from bearingcert.reports.sections import report_sections

    f = formation_from_dict(_square_dict(period=0.02, noise=0.0175, seed=7))
    cert = certify(f, horizon=4)
    plain = certify(load_formation("square"), horizon=4)
    assert cert.verdict == plain.verdict == "certified"       # the verdict is about law (3)
    imp = cert.implementation
    assert imp is not None and plain.implementation is None
    assert imp.failure is None and "evidence" in imp.note.lower() and imp.note in cert.notes
    assert imp.statement.startswith("With h = 20 ms, 1° noise")
    assert imp.implemented.ultimate_error > imp.continuous.ultimate_error
    assert imp.implemented.min_distance <= imp.implemented.min_edge_length + 1e-12
    data = json.loads(dumps(cert.to_dict(timings=False)))
    assert data["implementation"]["implementation"]["period"] == 0.02
    schema = json.loads((ROOT / "schema" / "certificate.schema.json").read_text())
    errors = list(jsonschema.Draft202012Validator(schema).iter_errors(data))
    assert not errors, errors[:3]
    assert json.loads(dumps(plain.to_dict(timings=False)))["implementation"] is None
    sec = [s for s in report_sections(cert) if s.key == "implementation"]
    assert sec and sec[0].paragraphs[0] == imp.statement
    assert sec[0].tables[0].header == ("quantity", "continuous law", "implemented")
    assert not [s for s in report_sections(plain) if s.key == "implementation"]

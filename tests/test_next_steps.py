"""The verdict says what to do next: computed steps, each checked by a second method."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import bearingcert as bc
from bearingcert.cli.app import app
from bearingcert.proofs.ball import compensation_free_certificate
from bearingcert.proofs.pattern import pattern_certificate
from bearingcert.model.loader import formation_from_dict


#: A regularisation at which paper-case1's ball has no practical radius (15.5 gives R of
#: about 14 > r_sigma at eps = 1e-4; at the spec's 1e-6 it proves 1.391, section 15.5), so
#: the law (3), eps and gain steps are computed.
_EPS_NONE = 1e-4


@pytest.fixture(scope="module")
def case1_cert():
    return bc.certify(bc.load_formation("paper-case1"), regularization=_EPS_NONE)


def _step(cert, kind):
    return next((s for s in cert.next_steps if s.kind == kind), None)


def test_paper_case1_says_what_would_certify_it(case1_cert):
    c = case1_cert
    assert c.verdict == "empirical"
    kinds = [s.kind for s in c.next_steps]
    assert kinds[:2] == ["law3", "eps"] and {"gains", "transient", "edges"} <= set(kinds)
    assert c.to_dict()["next_steps"] == [s.to_dict() for s in c.next_steps]
    law3 = _step(c, "law3")
    assert law3.values["radius"] == pytest.approx(2.1213203, rel=1e-7)
    assert law3.values["entry_time"] == pytest.approx(1.4)


def test_the_gain_step_is_the_invariant_balls_threshold(case1_cert):
    f = bc.load_formation("paper-case1")
    step = _step(case1_cert, "gains")
    a_min = step.values["a_min"]
    assert "158.2" in step.text and "gain limits allow a <= 50" in step.text
    lam = case1_cert.rigidity.lambda_min_lower_bound
    # second method: the certificate itself, just above and just below the threshold
    near = f.targets.copy()
    near[f.n_leaders:] += 0.01
    above = compensation_free_certificate(f, lam, psitilde_sup=1.0, vtilde=0.0,
                                          a=a_min * 1.0001, x0=near)
    below = compensation_free_certificate(f, lam, psitilde_sup=1.0, vtilde=0.0,
                                          a=a_min * 0.9999, x0=near)
    assert above.r_min is not None and above.holds
    assert below.r_min is None and not below.holds and "no invariant ball" in below.reason


def test_the_eps_step_is_the_pattern_certificate_at_that_eps(case1_cert):
    step = _step(case1_cert, "eps")
    assert step.values["eps"] == pytest.approx(_EPS_NONE * 1e-4)
    q = pattern_certificate(bc.load_formation("paper-case1"),
                            case1_cert.rigidity.lambda_min_lower_bound, a=10, b=2,
                            eps=step.values["eps"], vtilde=0.0)
    assert q.radius_practical == pytest.approx(step.values["practical_radius"])
    # and the run's own eps has none (that is why the step exists)
    assert case1_cert.proof.pattern.radius_practical is None


def test_the_leader_step_is_the_best_leader_set(case1_cert):
    step = next(s for s in case1_cert.next_steps if s.kind == "leaders")
    sel = bc.select_leaders("paper-case1", 2, method="exact")
    assert step.values["leaders"] == [4, 7] and sorted(sel.leaders) == [4, 7]
    assert step.values["lambda_min"] == pytest.approx(sel.lambda_min, rel=1e-12)


def test_the_edge_step_matches_the_rigidity_analysis_of_the_new_graph(case1_cert):
    step = _step(case1_cert, "edges")
    f = bc.load_formation("paper-case1")
    spec = f.spec.model_dump(mode="json", exclude_none=True)
    spec["edges"] = [*spec["edges"], step.values["edge"]]
    rig = bc.analyze_rigidity(formation_from_dict(spec))
    assert rig.lambda_min == pytest.approx(step.values["lambda_min"], rel=1e-9)
    assert rig.lambda_min > case1_cert.rigidity.lambda_min
    # no other single edge does better (brute force over every non-edge pair with a follower)
    have = {tuple(sorted(e)) for e in spec["edges"][:-1]}
    best = 0.0
    ids = list(f.ids)
    for i in ids:
        for j in ids:
            if i < j and (i, j) not in have and not (i in (1, 2) and j in (1, 2)):
                s2 = dict(spec, edges=[*spec["edges"][:-1], [i, j]])
                fs = formation_from_dict(s2)
                B = np.asarray(bc.rigidity.laplacian.formation_follower_block(fs, sparse=False))
                best = max(best, float(np.linalg.eigvalsh(B)[0]))
    assert best == pytest.approx(step.values["lambda_min"], rel=1e-12)


def test_a_certified_verdict_has_no_next_steps():
    c = bc.certify(bc.load_formation("square"))
    assert c.verdict == "certified" and c.next_steps == () and c.to_dict()["next_steps"] == []


def test_one_leader_is_told_it_needs_two_not_an_edge():
    f = bc.load_formation("square")
    spec = f.spec.model_dump(mode="json", exclude_none=True)
    spec["robots"][1]["role"] = "follower"
    spec["robots"][1]["initial"] = spec["robots"][1]["target"]
    c = bc.certify(formation_from_dict(spec))
    assert c.verdict == "failed"
    kinds = [s.kind for s in c.next_steps]
    assert kinds == ["leaders"], kinds
    text = c.next_steps[0].text
    assert "make robot 3 a leader" in text and "No sensing edge can fix" in text
    assert "scaling" in text and c.next_steps[0].values["add_leaders"] == [3]


def test_cli_prints_the_next_steps_and_json_carries_them(tmp_path):
    r = CliRunner().invoke(app, ["certify", "triangle-constant", "--out", str(tmp_path),
                                 "--json", "--quiet"])
    data = json.loads(r.stdout)
    assert data["next_steps"] == [] if data["verdict"] == "certified" else data["next_steps"]
    f = bc.load_formation("square")
    spec = f.spec.model_dump(mode="json", exclude_none=True)
    spec["robots"][1]["role"] = "follower"
    spec["robots"][1]["initial"] = spec["robots"][1]["target"]
    path = tmp_path / "one-leader.json"
    path.write_text(json.dumps(spec))
    r = CliRunner().invoke(app, ["certify", str(path), "--out", str(tmp_path), "--quiet"])
    assert r.exit_code == 1 and "next (leaders): Leaders: make robot 3 a leader" in r.stdout


def test_one_certified_radius_in_the_report_and_the_campaign():
    # the square's report said "every start with ||e(0)|| < 0.6164" (its own start, excluded by
    # the strict <) while its campaign said 0.7071: one radius now, Assumption 1 proven on it
    from bearingcert.campaigns.certified import level_certificate, prove_model
    from bearingcert.dynamics.laws import get_law
    from bearingcert.reports.content import key_figures

    f = bc.load_formation("square")
    c = bc.certify(f)
    sr = c.proof.start_radius
    assert sr.radius == pytest.approx(2 ** -0.5, rel=2e-6) and sr.radius < 2 ** -0.5
    assert "sliding-pattern certificate" in sr.by and "invariant ball" in sr.by
    lam = c.rigidity.lambda_min_lower_bound
    model = prove_model(f, lam, get_law("compensated"), 1e-6)
    assert level_certificate(f, lam, get_law("compensated"), model).limit == pytest.approx(
        sr.radius, rel=1e-6)
    row = dict(key_figures(c))["Largest proven start radius"]
    assert "||e(0)|| <= 0.707106" in row and "this start: ||e(0)|| <= 0.6164" in row
    # a start just inside that radius, farther than the spec's own, is certified
    spec = f.spec.model_dump(mode="json", exclude_none=True)
    for r in spec["robots"]:
        if r["role"] == "follower":
            r["initial"] = [float(r["target"][0]) + 0.49, float(r["target"][1])]
    far = bc.certify(formation_from_dict(spec))
    assert 0.6164 < far.proof.ball.e0_norm < sr.radius and far.verdict == "certified"


def test_ranking_steps_keep_to_their_work_limit(case1_cert, monkeypatch):
    # a 200-robot formation would enumerate 19,900 leader pairs of order 396: the steps that rank
    # candidates by dense eigenvalues stay within NEXT_STEP_FLOPS (here: none allowed)
    import bearingcert.certificate.next_steps as ns

    c = case1_cert
    args = (c.verdict, c.formation, c.proof, c.checks, c.rigidity, c.entry_time, 1.4)
    assert {"leaders", "edges"} <= {s.kind for s in ns.next_steps(*args)}
    monkeypatch.setattr(ns, "NEXT_STEP_FLOPS", 0.0)
    kinds = {s.kind for s in ns.next_steps(*args)}
    assert "leaders" not in kinds and "edges" not in kinds and "gains" in kinds

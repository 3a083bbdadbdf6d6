"""The formation spec: loading, exactness, and every kind of bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
import yaml
from conftest import SQUARE, make_spec
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.errors import ExpressionError, SpecError, SpecFileError
from bearingcert.model import (
    formation_from_dict,
    load_formation,
    loads_formation,
    parse_expression,
    shipped_formations,
)
from bearingcert.symbolic.expressions import TIME, position_symbols

ISSUE_EXAMPLE = """\
name: paper-case1
description: Two pentagons, fixed leaders (paper Section 4.1); topology reconstructed.
dimension: 2
robots:
  - {id: 1, role: leader,   target: [3, 0]}
  - {id: 2, role: leader,   target: [6, 0]}
  - {id: 3, role: follower, target: ["6 + 3*cos(2*pi/5)", "3*sin(2*pi/5)"], initial: [15.9, 2]}
  # ...
edges: [[1, 2], [2, 3]]            # undirected sensing graph, robots by id
dynamics:                          # psi_i of the followers; symbols t, x1..xp (own position), i (robot id)
  default: ["0.5*sin(i*x1)/(t+1)", "0.5*sin(i*x2)/(t+1)"]
  # 5: ["0", "0.1*x1"]             # per-robot override by id
bound: "1/(t+1)"                   # psitilde(t) of Assumption 1
leaders:
  velocity: null                   # or a p-vector of expressions in t: moving leaders (Theorem 2)
gains: {a: 10, b: 2}
gain_limits: {a: [1, 50], b: [0.5, 4]}   # optional
sigma: auto                        # Assumption 4's sigma: a number, or auto
simulation: {horizon: 30, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
"""


def test_issue_example_loads_exactly():
    f = loads_formation(ISSUE_EXAMPLE, "yaml", "example.yaml")
    assert (f.n, f.m, f.n_leaders, f.dimension) == (3, 2, 2, 2)
    # the exact target is kept exactly: 6 + 3 cos(72 deg) = 6 + 3 (sqrt(5) - 1) / 4
    exact = f.targets_exact[2, 0]
    assert sp.simplify(exact - (6 + sp.Rational(3, 4) * (sp.sqrt(5) - 1))) == 0
    assert f.targets[2, 0] == pytest.approx(6 + 3 * math.cos(2 * math.pi / 5), abs=1e-15)
    # psi_3 has i substituted by the robot id 3
    x1, x2 = position_symbols(2)
    assert sp.simplify(f.dynamics[0][0] - sp.sin(3 * x1) / (2 * (TIME + 1))) == 0
    assert f.bound == 1 / (TIME + 1)
    assert f.leader_velocity is None
    assert f.spec.gain_limits.a == [1.0, 50.0]


def test_shipped_paper_cases():
    names = shipped_formations()
    assert {"paper-case1", "paper-case2"} <= set(names)
    c1 = load_formation("paper-case1")
    assert (c1.n, c1.m, c1.n_followers) == (8, 15, 6)
    np.testing.assert_allclose(c1.initial[2:], [[15.9, 2], [10, 2], [-5, 1], [-5.9, 3], [4, -9], [14, -8]])
    # the two pentagons have side 3: every pentagon side in the target has length 3
    sides = [(1, 2), (2, 3), (3, 4), (4, 5), (5, 1), (2, 6), (6, 7), (7, 8), (8, 1)]
    for u, v in sides:
        d = np.linalg.norm(c1.targets[c1.index_of(u)] - c1.targets[c1.index_of(v)])
        assert d == pytest.approx(3.0, abs=1e-12)
    c2 = load_formation("paper-case2")
    assert c2.moving_leaders and (c2.n, c2.m) == (6, 11)
    # regular hexagon of side 2
    for u, v in [(1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 1)]:
        d = np.linalg.norm(c2.targets[c2.index_of(u)] - c2.targets[c2.index_of(v)])
        assert d == pytest.approx(2.0, abs=1e-12)
    v = [float(e.subs(TIME, 40)) for e in c2.leader_velocity]
    assert v == pytest.approx([0.1, 0.1 * math.sin(math.pi / 2) + 0.01 * math.cos(0.8 * math.pi) ** 5])


@pytest.mark.parametrize("fmt", ["toml", "json"])
def test_formats_load_the_same(tmp_path, fmt):
    import tomli_w  # test dependency

    data = make_spec()
    text = tomli_w.dumps(data) if fmt == "toml" else json.dumps(data)
    path = tmp_path / f"square.{fmt}"
    path.write_text(text)
    f = load_formation(path)
    g = formation_from_dict(SQUARE)
    np.testing.assert_array_equal(f.targets, g.targets)
    np.testing.assert_array_equal(f.edges, g.edges)


def test_leaders_first_and_ids():
    data = make_spec(robots=[SQUARE["robots"][2], SQUARE["robots"][0], SQUARE["robots"][3],
                             SQUARE["robots"][1]])
    f = formation_from_dict(data)
    assert f.ids == (1, 2, 3, 4)
    assert f.leader_ids == (1, 2) and f.follower_ids == (3, 4)
    # a leader's initial position defaults to its target
    np.testing.assert_array_equal(f.initial[:2], f.targets[:2])


def test_dynamics_override_and_zero_default():
    data = make_spec(dynamics={"default": ["0.5*sin(i*x1)", "0"], 4: ["0", "0.1*x1"]})
    f = formation_from_dict(data)
    x1, _ = position_symbols(2)
    assert f.dynamics[0] == (sp.sin(3 * x1) / 2, 0)
    assert f.dynamics[1] == (0, x1 / 10)
    g = formation_from_dict(make_spec())
    assert g.psi_is_zero and g.bound == 0


def test_parse_expression_exact_decimals():
    assert parse_expression("0.1") == sp.Rational(1, 10)
    assert parse_expression("2*x1 - 0.25", position_symbols(2)) == 2 * sp.Symbol("x1", real=True) - sp.Rational(1, 4)
    assert parse_expression("min(1, 2) + max(3, 4)") == 5
    assert parse_expression("atan2(1, 1)") == sp.pi / 4
    assert parse_expression("-e**0") == -1


@pytest.mark.parametrize(
    "text, message",
    [
        ("__import__('os').system('true')", "attribute access"),
        ("__import__('os')", "unknown function '__import__'"),
        ("x1.real", "attribute access"),
        ("(lambda: 1)()", "calling a lambda"),
        ("lambda: 1", "lambda is not allowed"),
        ("[1, 2][0]", "subscript"),
        ("foo + 1", "unknown name 'foo'"),
        ("sin(1", "unbalanced parentheses"),
        ("(1 + 2))", "unbalanced parentheses"),
        ("1 +* 2", "cannot parse"),
        ("'abc'", "not a number"),
        ("sin(x=1)", "keyword arguments"),
        ("1 if t else 2", "conditional expression"),
        ("1 < 2", "comparison"),
        ("2^3", "use '**'"),
        ("1/0", "not finite"),
        ("2**(10**6)", "too large"),
        ("sin", "without a call"),
        ("sin(1, 2)", "takes 1 argument"),
        ("", "empty expression"),
        ("1" * 3000, "longer than"),
    ],
)
def test_parse_expression_error(text, message):
    with pytest.raises(ExpressionError, match=message.replace("(", r"\(").replace("*", r"\*")):
        parse_expression(text, (TIME,))


def test_parse_expression_never_evaluates(tmp_path, monkeypatch):
    marker = tmp_path / "pwned"
    monkeypatch.chdir(tmp_path)
    for text in [f"__import__('pathlib').Path('{marker}').touch()", "open('pwned', 'w')"]:
        with pytest.raises(ExpressionError):
            parse_expression(text)
    assert not marker.exists()


def _robots(**changes):
    robots = [dict(r) for r in SQUARE["robots"]]
    for index, robot in changes.items():
        robots[int(index[1:])] = robot
    return robots


BAD_SPECS = {
    "unknown field": (make_spec(colour="red"), "colour", "unknown field"),
    "unknown nested field": (make_spec(simulation={"horizon": 3, "stepsize": 1}),
                             "simulation.stepsize", "unknown field"),
    "wrong length": (make_spec(robots=_robots(r2={"id": 3, "role": "follower", "target": [1, 1, 0],
                                                   "initial": [0, 0]})),
                     "robots[2].target", "expected 2 components"),
    "wrong initial length": (make_spec(robots=_robots(r3={"id": 4, "role": "follower",
                                                          "target": [0, 1], "initial": [0]})),
                             "robots[3].initial", "expected 2 components"),
    "duplicate id": (make_spec(robots=_robots(r3={"id": 3, "role": "follower", "target": [0, 1],
                                                  "initial": [0, 2]})),
                     "robots[3].id", "duplicate robot id 3"),
    "unknown edge id": (make_spec(edges=SQUARE["edges"] + [[4, 9]]), "edges[6]", "unknown robot id 9"),
    "self-loop": (make_spec(edges=SQUARE["edges"][:4] + [[3, 3]]), "edges[4]", "self-loop"),
    "duplicate edge": (make_spec(edges=SQUARE["edges"] + [[2, 1]]), "edges[6]", "duplicate edge"),
    "no leader": (make_spec(robots=[dict(r, role="follower", initial=r["target"])
                                    for r in SQUARE["robots"]]), "robots", "no leader"),
    "no follower": (make_spec(robots=[dict(r, role="leader") for r in SQUARE["robots"]]),
                    "robots", "no follower"),
    "same target": (make_spec(robots=_robots(r3={"id": 4, "role": "follower", "target": ["1", "1.0"],
                                                 "initial": [0, 2]})),
                    "edges[2]", "same target"),
    "nan": (make_spec(robots=_robots(r2={"id": 3, "role": "follower", "target": [1, float("nan")],
                                         "initial": [0, 0]})),
            "robots[2].target[1]", "finite"),
    "infinite gain": (make_spec(gains={"a": float("inf"), "b": 1}), "gains.a", "finite"),
    "negative gain": (make_spec(gains={"a": 1, "b": -2}), "gains.b", "greater than or equal to 0"),
    "negative horizon": (make_spec(simulation={"horizon": -1}), "simulation.horizon", "greater than 0"),
    "unparsable expression": (make_spec(bound="1/(t+"), "bound", "cannot parse"),
    "unbalanced expression": (make_spec(dynamics={"default": ["sin(x1", "0"]}),
                              "dynamics.default[0]", "unbalanced"),
    "import": (make_spec(dynamics={"default": ["0", "__import__('os')"]}),
               "dynamics.default[1]", "__import__"),
    "attribute": (make_spec(bound="t.real"), "bound", "attribute access"),
    "lambda": (make_spec(bound="(lambda t: t)(1)"), "bound", "lambda"),
    "subscript": (make_spec(leaders={"velocity": ["t[0]", "0"]}), "leaders.velocity[0]", "subscript"),
    "unknown name": (make_spec(bound="x1 + t"), "bound", "unknown name 'x1'"),
    "expression target symbol": (make_spec(robots=_robots(r2={"id": 3, "role": "follower",
                                                              "target": ["t", 1], "initial": [0, 0]})),
                                 "robots[2].target[0]", "unknown name 't'"),
    "bad sigma": (make_spec(sigma="sometimes"), "sigma", "auto"),
    "reversed interval": (make_spec(sigma=[2, 1]), "sigma", "lower end exceeds"),
    "bad role": (make_spec(robots=_robots(r0={"id": 1, "role": "boss", "target": [0, 0]})),
                 "robots[0].role", "'leader' or 'follower'"),
    "leader dynamics": (make_spec(dynamics={1: ["0", "0"]}), "dynamics.1", "is a leader"),
    # claims the initial state refutes (issue 9, item 3): exit 2, no tolerance
    "fixed leader off its target": (
        make_spec(robots=_robots(r0={"id": 1, "role": "leader", "target": [0, 0],
                                     "initial": [0, 0.1]})),
        "robots[0].initial", "a fixed leader must start at its target"),
    "moving leader off its target": (
        make_spec(robots=_robots(r1={"id": 2, "role": "leader", "target": [1, 0],
                                     "initial": ["sqrt(2)", 0]}),
                  leaders={"velocity": ["0.1", "0"]}),
        "robots[1].initial", "a moving leader must start at its target"),
    "S0 below S(0)": (make_spec(S0=0.9), "S0", "S0 = 0.9 is below S(0) = 0.929382"),
    "S0 interval below S(0)": (make_spec(S0=[0.5, 0.92]), "S0",
                               "its upper end 0.92, the worst case a certificate uses"),
    "sigma above an initial edge": (make_spec(sigma=1.1), "sigma",
                                    "is above the initial length 1 of edge 1-2"),
    "sigma interval above an initial edge": (make_spec(sigma=[1.05, 2.0]), "sigma",
                                             "its lower end 1.05, the worst case"),
}


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_formation_from_dict_error(case):
    data, field, message = BAD_SPECS[case]
    with pytest.raises(SpecError) as info:
        formation_from_dict(data, "bad.yaml")
    err = info.value
    assert err.file == "bad.yaml"
    assert err.field == field, str(err)
    assert message in err.message, str(err)
    assert "\n" not in str(err)


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_validate_cli_error(tmp_path, case):
    data, field, message = BAD_SPECS[case]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))  # NaN and Infinity are written as JSON extensions
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(path) in lines[0] and field in lines[0] and message in lines[0]
    assert "Traceback" not in result.output and result.stdout == ""


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("spec.txt", "name: x", "not a YAML, TOML or JSON file"),
        ("spec", "name: x", "no such file"),
        ("spec.yaml", "name: [unclosed", "not valid YAML"),
        ("spec.yaml", "- just\n- a list\n", "top level must be a mapping"),
        ("spec.toml", "name = ", "not valid TOML"),
        ("spec.json", "{\"name\": ", "not valid JSON"),
        ("spec.yaml", "", "top level must be a mapping"),
    ],
)
def test_load_formation_file_error(tmp_path, name, text, message):
    path = tmp_path / name
    if name != "spec":
        path.write_text(text)
    with pytest.raises(SpecFileError, match=message):
        load_formation(path)


def test_validate_cli_not_a_spec_file(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("hello")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1 and "notes.txt" in result.stderr


def test_validate_cli_ok():
    result = CliRunner().invoke(app, ["validate", "paper-case2", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["valid"] and doc["n"] == 6 and doc["m"] == 11 and doc["moving_leaders"]


def test_console_script_bad_input_no_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    data = make_spec(edges=SQUARE["edges"] + [[4, 4]])
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.run([sys.executable, "-m", "bearingcert", "validate", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "edges[6]" in proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_shipped_formations_all_valid():
    for name, path in shipped_formations().items():
        f = load_formation(name)
        assert f.name == name, f"{path}: name field must match the file name"


def test_default_formation_is_named_like_the_shipped_one():
    # `bearingcert certify` with no SPEC must produce the same bytes as the shipped report
    default, named = load_formation(), load_formation("paper-case1")
    assert default.source == named.source == "paper-case1"
    assert default.sha256 == named.sha256


# ------------------------------------------------- claims refuted at t = 0


def _square_625(**changes):
    """Square whose followers start at height 3/4: S(0) = sqrt(1 + 9/16) / 2 = 5/8 exactly,
    shortest initial edge 3/4 (edges 2-3 and 4-1)."""
    robots = _robots(r2={"id": 3, "role": "follower", "target": [1, 1], "initial": [1, 0.75]},
                     r3={"id": 4, "role": "follower", "target": [0, 1], "initial": [0, "3/4"]})
    return make_spec(robots=robots, **changes)


def test_s0_claim_exact_boundary():
    """S0 = S(0) = 5/8 passes (no claim is refuted at equality); one ulp below is refused:
    the comparison is exact, with no slack either way."""
    below = math.nextafter(0.625, 0.0)
    f = formation_from_dict(_square_625(S0=0.625))
    assert f.spec.S0 == 0.625
    formation_from_dict(_square_625(S0=[0.1, 0.625]))  # the upper end is the claim
    with pytest.raises(SpecError) as info:
        formation_from_dict(_square_625(S0=below))
    assert info.value.field == "S0" and "S(0) = 0.625" in info.value.message
    with pytest.raises(SpecError, match="upper end"):
        formation_from_dict(_square_625(S0=[0.1, below]))


def test_sigma_claim_exact_boundary():
    """sigma equal to the shortest initial edge (3/4) passes; one ulp above is refused."""
    above = math.nextafter(0.75, 1.0)
    formation_from_dict(_square_625(sigma=0.75))
    formation_from_dict(_square_625(sigma=[0.75, 5.0]))  # the lower end is the claim
    with pytest.raises(SpecError) as info:
        formation_from_dict(_square_625(sigma=above))
    err = info.value
    assert err.field == "sigma" and "edge 2-3 (edges[1])" in err.message
    assert "Assumption 4" in err.message and "0.75" in err.message


def test_claims_with_irrational_initial_positions():
    """sqrt(2) coordinates are enclosed by interval arithmetic: refused only when definitely false."""
    robots = _robots(r2={"id": 3, "role": "follower", "target": [1, 1],
                         "initial": ["sqrt(2)", "sqrt(2)"]})
    x = np.array([[0, 0], [1, 0], [math.sqrt(2), math.sqrt(2)], [-0.2, 1.3]])
    s0 = float(np.sqrt(((x - x.mean(axis=0)) ** 2).sum() / 4))
    formation_from_dict(make_spec(robots=robots, S0=s0 * (1 + 1e-14)))
    with pytest.raises(SpecError, match="below S"):
        formation_from_dict(make_spec(robots=robots, S0=s0 * (1 - 1e-14)))


def test_leader_initial_equal_to_target_in_another_form():
    """A leader's initial equal to its target (written differently) is accepted, also when moving."""
    robots = _robots(r0={"id": 1, "role": "leader", "target": ["sqrt(2)", 0],
                         "initial": ["2/sqrt(2)", 0.0]},
                     r1={"id": 2, "role": "leader", "target": [1, 0], "initial": ["2/2", "0"]})
    f = formation_from_dict(make_spec(robots=robots))
    np.testing.assert_array_equal(f.initial[:2], f.targets[:2])
    formation_from_dict(make_spec(robots=robots, leaders={"velocity": ["0.1", "0"]}))


def test_leader_message_names_the_numbers():
    data, _, _ = BAD_SPECS["fixed leader off its target"]
    with pytest.raises(SpecError) as info:
        formation_from_dict(data)
    assert "initial [0, 0.1] but target [0, 0] (coordinate 2 differs)" in info.value.message


def test_edges_in_internal_order():
    # followers listed before leaders and string ids: the internal order puts leaders
    # first, and each edge must map to the internal indices of its two spec ids
    robots = [
        {"id": "f1", "role": "follower", "target": [1, 1], "initial": [1.3, 1.4]},
        {"id": "L1", "role": "leader", "target": [0, 0]},
        {"id": "f2", "role": "follower", "target": [0, 1], "initial": [-0.2, 1.3]},
        {"id": "L2", "role": "leader", "target": [1, 0]},
    ]
    edges = [["L1", "L2"], ["L2", "f1"], ["f1", "f2"], ["f2", "L1"], ["L1", "f1"], ["L2", "f2"]]
    f = formation_from_dict(make_spec(robots=robots, edges=edges))
    assert list(f.ids) == ["L1", "L2", "f1", "f2"]
    expected = [[list(f.ids).index(u), list(f.ids).index(v)] for u, v in edges]
    assert f.edges.tolist() == expected
    assert np.array_equal(f.targets[f.edges[1]], [[1, 0], [1, 1]])

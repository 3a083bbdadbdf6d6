"""The README's promises: its library example runs, CI runs its test command."""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_library_example_runs(tmp_path, monkeypatch, capsys):
    block = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    # lambda_min(B_ff) of paper-case1 and its proven bound (THEORY.md: about 0.102)
    lam, bound = (float(v) for v in out[0].split()[:2])
    assert abs(lam - 0.10196) < 1e-4 and bound <= lam <= bound * 1.01
    assert float(out[1].split()[0]) > 200  # kappa1 (THEORY.md: 242 with sigma = 3)
    assert float(out[3]) < float(out[2]) * 10  # a start 0.1 off the targets converges too
    assert out[4].startswith("empirical")
    assert (tmp_path / "reports" / "paper-case1" / "report.html").is_file()


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```bash\n(.*?)\n```", README, re.S)
    test_command = next(c for c in commands if "pytest" in c)
    ci = (ROOT / ".ci" / "run").read_text()
    assert test_command.strip() in ci.splitlines()
    assert any("bearingcert certify" in c for c in commands)


def test_readme_verdict_table_matches_the_shipped_reports():
    """The README's table of shipped formations says what reports/index.json says."""
    index = json.loads((ROOT / "reports" / "index.json").read_text())
    shipped = {e["name"]: e["verdict"] for e in index["reports"]}
    table = dict(re.findall(r"^\| `([\w-]+)` \| \*\*(\w+)\*\* \|", README, re.M))
    assert table == shipped

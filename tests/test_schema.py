"""The checked-in JSON Schema is the one the code prints."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.model import spec_json_schema

SCHEMA_FILE = Path(__file__).resolve().parents[1] / "schema" / "formation-spec.schema.json"


def test_schema_file_is_current():
    on_disk = json.loads(SCHEMA_FILE.read_text())
    assert on_disk == spec_json_schema(), (
        "schema/formation-spec.schema.json is stale: run "
        "`bearingcert schema > schema/formation-spec.schema.json`"
    )


def test_schema_cli_matches_library():
    result = CliRunner().invoke(app, ["schema"])
    assert result.exit_code == 0
    assert json.loads(result.stdout) == spec_json_schema()


def test_schema_forbids_extra_fields():
    schema = spec_json_schema()
    assert schema["additionalProperties"] is False
    for name, sub in schema["$defs"].items():
        assert sub.get("additionalProperties") is False, name
    assert {"name", "dimension", "robots", "edges", "gains"} <= set(schema["required"])


CERT_SCHEMA_FILE = SCHEMA_FILE.parent / "certificate.schema.json"
REPORTS = SCHEMA_FILE.parents[1] / "reports"


def _validator():
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(CERT_SCHEMA_FILE.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_shipped_certificates_match_schema():
    validator = _validator()
    files = sorted(REPORTS.glob("*/certificate.json"))
    assert len(files) >= 7
    for path in files:
        errors = [f"{'/'.join(map(str, e.path))}: {e.message}"
                  for e in validator.iter_errors(json.loads(path.read_text()))]
        assert not errors, f"{path.parent.name}: {errors[:3]}"


def test_certificate_schema_rejects_a_certified_verdict_without_proof(tmp_path):
    """The schema is not vacuous: a wrong field, a missing section, a bad status fail it."""
    validator = _validator()
    data = json.loads((REPORTS / "square" / "certificate.json").read_text())
    assert validator.is_valid(data)
    for broken in ({**data, "verdict": "proven"}, {k: v for k, v in data.items() if k != "apriori"},
                   {**data, "checks": [{**data["checks"][0], "status": "ok"}]},
                   {**data, "apriori": {**data["apriori"], "certified_by": "sharpened"}},
                   {**data, "extra": 1}):
        assert not validator.is_valid(broken)

"""The checked-in JSON Schema is the one the code prints."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.spec import spec_json_schema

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

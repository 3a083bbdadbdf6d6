"""The formation spec: the pydantic models, the resolved formation, loading.

The safe expression parser lives one layer below (:mod:`bearingcert.symbolic.expressions`);
its public functions are re-exported here.
"""

from __future__ import annotations

from bearingcert.symbolic.expressions import (
    parse_expression,
    parse_number,
    position_symbols,
)
from bearingcert.model.formation import Formation, build_formation
from bearingcert.model.loader import (
    DEFAULT_FORMATION,
    FormationLike,
    as_formation,
    formation_from_dict,
    formations_dir,
    load_formation,
    loads_formation,
    resolve_spec_path,
    shipped_formations,
)
from bearingcert.model.spec import FormationSpec, spec_json_schema

__all__ = [
    "DEFAULT_FORMATION",
    "Formation",
    "FormationLike",
    "as_formation",
    "FormationSpec",
    "build_formation",
    "formation_from_dict",
    "formations_dir",
    "load_formation",
    "loads_formation",
    "parse_expression",
    "parse_number",
    "position_symbols",
    "resolve_spec_path",
    "shipped_formations",
    "spec_json_schema",
]

"""A campaign's store: one Parquet file of records per batch, written atomically.

The record (:class:`SampleRecord`: its fields and their Arrow types); a batch is read back only
when its file carries the plan's ``config_hash``.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from dataclasses import field, fields, make_dataclass
from pathlib import Path
from typing import Any

from bearingcert.campaigns.axes import AXES, IMPLEMENTATION
from bearingcert.fileio import atomic_write

__all__ = [
    "SAMPLES_DIR",
    "SampleRecord",
    "RECORD_FIELDS",
    "record_type",
    "record_fields",
    "IMPLEMENTATION_RECORD_FIELDS",
    "TIMING_FIELD",
    "CPU_FIELD",
    "SIMULATION_CPU_FIELD",
    "batch_path",
    "records_table",
    "write_batch",
    "read_batch",
]

#: The raw samples' directory (one Parquet file per batch).
SAMPLES_DIR = "samples"


#: The record's own columns, around the axes' slots (:data:`bearingcert.campaigns.axes.SLOTS`):
#: each entry a (name, Arrow type) or a slot's name.
_CORE: tuple[tuple[str, str] | str, ...] = (
    ("id", "string"), ("level", "int32"), ("index", "int32"), ("model", "int32"),
    ("seed", "int64"), "start", ("e0", "float64"), ("sampling", "string"), "point",
    ("x0", "list<float64>"), ("outcome", "string"), ("reason", "string"),
    ("certified", "bool"), ("inside_paper", "bool"), ("inside_sharpened", "bool"),
    ("proof_check", "string"), ("proof_note", "string"), ("final_error", "float64"),
    ("ultimate_error", "float64"), ("peak_error", "float64"), ("settling_time", "float64"),
    ("min_pair_distance", "float64"), ("closest_pair", "string"),
    ("min_edge_length", "float64"), ("peak_control", "float64"), ("psi_ratio", "float64"),
    ("bound_respected", "bool"), "run", ("steps", "int64"), ("t_end", "float64"),
)
_PY_TYPES = {"string": "str | None", "int32": "int | None", "int64": "int | None",
             "float64": "float | None", "bool": "bool | None", "list<float64>": "list",
             "parameters": "dict"}


def _record_columns() -> list[tuple[str, str]]:
    """Every record column with its Arrow type: the record's own and the axes' (in slot)."""
    cols: list[tuple[str, str]] = []
    for item in _CORE:
        if isinstance(item, str):
            cols.extend((c.name, c.arrow) for axis in AXES for c in axis.columns
                        if c.slot == item)
        else:
            cols.append(item)
    return cols


_RECORD_DOC = """One sample's record: a row of its batch's Parquet file (the fields' Arrow types
    with them).

    The worker (:mod:`bearingcert.campaigns.worker`) produces the records as plain dicts with
    exactly these keys; ``parameters`` (a dict) is stored as one ``param_<name>`` column per
    dynamics parameter. The sampled-data fields (:data:`IMPLEMENTATION_RECORD_FIELDS`) are null
    for the continuous law's samples. The fields are the record's own and the axes'
    (:attr:`bearingcert.campaigns.axes.base.Axis.columns`): adding a record column is adding
    a column to its axis, or to the record's own.
    """


@functools.lru_cache(maxsize=8)
def _record_type(axes: tuple[Any, ...]) -> Any:
    """The record dataclass of these axes (built once per set of registered axes)."""
    cls = make_dataclass(
        "SampleRecord",
        [(name, _PY_TYPES[arrow], field(metadata={"arrow": arrow}))
         for name, arrow in _record_columns()],
        frozen=True)
    cls.__module__ = __name__
    cls.__doc__ = _RECORD_DOC
    return cls


def record_type() -> Any:
    """The record dataclass of the registered axes (:data:`SampleRecord` is the one of
    the axes registered now).

    Returns
    -------
    type
        A frozen dataclass, each field's Arrow type in its metadata (``arrow``).
    """
    return _record_type(tuple(AXES))


def record_fields() -> tuple[str, ...]:
    """Every field of a sample record of the registered axes, in order
    (:data:`RECORD_FIELDS` is the value for the axes registered now).

    Returns
    -------
    tuple of str
    """
    return tuple(f.name for f in fields(record_type()))


def __getattr__(name: str) -> Any:
    # ``SampleRecord`` and ``RECORD_FIELDS`` follow the registry (an axis registered later).
    if name == "SampleRecord":
        return record_type()
    if name == "RECORD_FIELDS":
        return record_fields()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The per-sample wall time that a batch task (``worker.run_batch``) adds to each record: not a
#: record field (it differs run to run); :func:`bearingcert.campaigns.execution.execute`
#: splits it off and the campaign keeps it in ``timing.json``, so that the stored records
#: depend on the plan only.
TIMING_FIELD = "wall_time_s"
#: The sample's CPU seconds in the worker's thread (:func:`time.thread_time`: the simulation,
#: its checks and its record; not the Dask worker's own threads), added like
#: :data:`TIMING_FIELD` and kept in ``timing.json``.
CPU_FIELD = "cpu_s"
#: Of :data:`CPU_FIELD`, the seconds in the run itself (``Simulator.run`` or
#: ``SampledSimulator.run``).
SIMULATION_CPU_FIELD = "simulation_cpu_s"
#: The record fields of a sampled-data level (null for the continuous law's samples).
IMPLEMENTATION_RECORD_FIELDS: tuple[str, ...] = tuple(c.name for c in IMPLEMENTATION.columns)


def batch_path(campaign_dir: str | os.PathLike[str], index: int) -> Path:
    """The file of one batch's records.

    Parameters
    ----------
    campaign_dir : str or path-like
        The campaign's directory.
    index : int
        The batch.

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> batch_path("out/square", 12).as_posix()
    'out/square/samples/batch-000012.parquet'
    """
    return Path(campaign_dir) / SAMPLES_DIR / f"batch-{int(index):06d}.parquet"


def _schema(parameter_names: Sequence[str]) -> Any:
    """The Arrow schema of a batch, from :class:`SampleRecord`'s fields."""
    import pyarrow as pa

    kinds = {"string": pa.string(), "int32": pa.int32(), "int64": pa.int64(),
             "float64": pa.float64(), "bool": pa.bool_(), "list<float64>": pa.list_(pa.float64())}
    cols = []
    for f in fields(record_type()):
        if f.metadata["arrow"] == "parameters":
            cols.extend(pa.field(f"param_{p}", pa.float64()) for p in parameter_names)
        else:
            cols.append(pa.field(f.name, kinds[f.metadata["arrow"]]))
    return pa.schema(cols)


def write_batch(path: str | os.PathLike[str], records: Sequence[dict[str, Any]],
                parameter_names: Sequence[str], config_hash: str, index: int) -> Path:
    """Write one batch's records atomically as Parquet (the plan's hash in the metadata).

    Parameters
    ----------
    path : str or path-like
        The file (:func:`batch_path`).
    records : sequence of dict
        The records.
    parameter_names : sequence of str
        The dynamics parameters (one column each).
    config_hash : str
        The plan's hash.
    index : int
        The batch.

    Returns
    -------
    pathlib.Path
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = records_table(records, parameter_names)
    table = table.replace_schema_metadata(
        {"bearingcert.campaign": config_hash, "bearingcert.batch": str(int(index))})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return atomic_write(path, sink.getvalue().to_pybytes())


def records_table(records: Sequence[dict[str, Any]], parameter_names: Sequence[str]) -> Any:
    """The records as an Arrow table of :class:`SampleRecord`'s schema (a batch file's rows).

    Parameters
    ----------
    records : sequence of dict
        The records (exactly :data:`RECORD_FIELDS`).
    parameter_names : sequence of str
        The dynamics parameters (one ``param_<name>`` column each).

    Returns
    -------
    pyarrow.Table

    Raises
    ------
    ValueError
        For a record whose keys are not :data:`RECORD_FIELDS`.
    """
    import pyarrow as pa

    names = frozenset(record_fields())
    rows = []
    for rec in records:
        if rec.keys() != names:
            missing, extra = sorted(names - rec.keys()), sorted(rec.keys() - names)
            raise ValueError(f"a sample record does not match SampleRecord (missing {missing}, "
                             f"extra {extra})")
        row = {k: v for k, v in rec.items() if k != "parameters"}
        for p in parameter_names:
            row[f"param_{p}"] = rec["parameters"].get(p)
        rows.append(row)
    return pa.Table.from_pylist(rows, schema=_schema(parameter_names))


def read_batch(path: str | os.PathLike[str], config_hash: str | None = None,
               ) -> list[dict[str, Any]] | None:
    """Read one batch's records; None when the file is missing, unreadable or of another plan.

    Parameters
    ----------
    path : str or path-like
        The file.
    config_hash : str, optional
        The plan's hash the file must carry.

    Returns
    -------
    list of dict or None
    """
    import pyarrow.parquet as pq

    p = Path(path)
    if not p.is_file():
        return None
    try:
        table = pq.read_table(p)
    except Exception:  # noqa: BLE001 - a damaged file is recomputed
        return None
    meta = table.schema.metadata or {}
    if config_hash is not None and meta.get(b"bearingcert.campaign", b"").decode() != config_hash:
        return None
    names = record_fields()
    out = []
    for row in table.to_pylist():
        params = {k[len("param_"):]: row.pop(k) for k in list(row) if k.startswith("param_")}
        rec = {k: row[k] for k in names if k != "parameters" and k in row}
        rec["parameters"] = params
        out.append({k: rec[k] for k in names})
    return out

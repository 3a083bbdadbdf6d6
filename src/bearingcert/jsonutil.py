"""Turning results into plain JSON: numpy scalars and arrays, NaN as null."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "dumps"]


def to_jsonable(obj: Any) -> Any:
    """Convert results to JSON-compatible Python objects.

    Numpy scalars and arrays become numbers and lists; non-finite floats
    become None; dataclasses and objects with ``to_dict`` are converted.

    Parameters
    ----------
    obj : Any
        The object.

    Returns
    -------
    Any

    Examples
    --------
    >>> to_jsonable({"a": np.float64(1.5), "b": np.array([1, 2]), "c": float("nan")})
    {'a': 1.5, 'b': [1, 2], 'c': None}
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.ndarray):
        return [to_jsonable(v) for v in obj.tolist()] if obj.ndim else to_jsonable(obj.item())
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "to_dict"):
        return to_jsonable(obj.to_dict())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
    return str(obj)


def dumps(obj: Any, indent: int | None = 2) -> str:
    """Serialise to a deterministic JSON string (sorted keys are not forced).

    Parameters
    ----------
    obj : Any
        The object, converted with :func:`to_jsonable`.
    indent : int or None
        Indentation.

    Returns
    -------
    str
    """
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False, ensure_ascii=False)

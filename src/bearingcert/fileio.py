"""Files: atomic writes (a temporary file in the target directory, then a rename),
and reading arrays of positions given on the command line.

An interrupted run leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from bearingcert.errors import SpecFileError
from bearingcert.types import FloatArray

__all__ = ["atomic_write", "read_positions"]


def atomic_write(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + :func:`os.replace`).

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its parent directories are created.
    data : bytes or str
        Content; ``str`` is encoded as UTF-8.

    Returns
    -------
    pathlib.Path
        The written path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> atomic_write(d / "a" / "x.txt", "hello").read_text()
    'hello'
    >>> sorted(p.name for p in (d / "a").iterdir())
    ['x.txt']
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def read_positions(path: str | os.PathLike[str]) -> FloatArray:
    """Read a matrix of positions (one row per robot) from a ``.json``, ``.csv`` or ``.npy`` file.

    Parameters
    ----------
    path : str or os.PathLike
        The file: JSON (a list of rows), CSV/TXT (comma or whitespace
        separated rows) or NumPy ``.npy``.

    Returns
    -------
    ndarray, shape (rows, p)

    Raises
    ------
    SpecFileError
        When the file cannot be read or is not a finite 2-D array of numbers.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "x0.json").write_text("[[1, 2], [3, 4.5]]")
    >>> read_positions(d / "x0.json").tolist()
    [[1.0, 2.0], [3.0, 4.5]]
    """
    p = Path(path)
    suffix = p.suffix.lower()
    try:
        if suffix == ".npy":
            arr = np.load(p, allow_pickle=False)
        elif suffix == ".json":
            arr = np.asarray(json.loads(p.read_text(encoding="utf-8")), dtype=float)
        elif suffix in (".csv", ".txt"):
            text = p.read_text(encoding="utf-8")
            arr = np.loadtxt(text.replace(",", " ").splitlines(), dtype=float, ndmin=2)
        else:
            raise SpecFileError(f"unknown positions format {suffix or '(none)'!r} "
                                "(use .json, .csv or .npy)", file=str(p))
    except SpecFileError:
        raise
    except (OSError, ValueError, TypeError) as err:
        raise SpecFileError(f"cannot read positions: {' '.join(str(err).split())[:200]}",
                            file=str(p)) from None
    arr = np.asarray(arr, dtype=float)
    if arr.ndim != 2 or not np.all(np.isfinite(arr)):
        raise SpecFileError(f"positions must be a finite 2-D array (rows of coordinates), got "
                            f"shape {arr.shape}", file=str(p))
    return arr

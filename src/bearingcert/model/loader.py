"""Reading formation specs from YAML, TOML or JSON files, and the shipped library."""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, TypeAlias

import yaml
from pydantic import ValidationError

from bearingcert.errors import ArgumentError, SpecError, SpecFileError
from bearingcert.model.formation import Formation, build_formation
from bearingcert.model.spec import CampaignSpec, FormationSpec, campaign_model

__all__ = [
    "DEFAULT_FORMATION",
    "SPEC_SUFFIXES",
    "formations_dir",
    "shipped_formations",
    "resolve_spec_path",
    "load_formation",
    "loads_formation",
    "as_formation",
    "FormationLike",
    "formation_from_dict",
]

#: The formation that commands use when none is given.
DEFAULT_FORMATION = "paper-case1"
#: What every public function that takes a formation accepts: a loaded
#: :class:`Formation`, a shipped formation's name or a spec file's path.
FormationLike: TypeAlias = "Formation | str | os.PathLike[str]"
#: File extensions understood, and the format each means.
SPEC_SUFFIXES = {".yaml": "yaml", ".yml": "yaml", ".toml": "toml", ".json": "json"}


def formations_dir() -> Path:
    """Return the directory of the shipped formation specs.

    In an installed wheel they live in the package (``bearingcert/_formations``);
    in a source checkout, in the repository's ``formations/``.

    Returns
    -------
    pathlib.Path
    """
    packaged = resources.files("bearingcert") / "_formations"
    if packaged.is_dir():
        return Path(str(packaged))
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "formations"
        if candidate.is_dir() and (parent / "pyproject.toml").is_file():
            return candidate
    raise SpecFileError("the shipped formation library is missing from this installation")


def shipped_formations() -> dict[str, Path]:
    """Return the shipped formations, by name (the file stem).

    Returns
    -------
    dict of str to pathlib.Path

    Examples
    --------
    >>> "paper-case1" in shipped_formations()
    True
    """
    root = formations_dir()
    return {
        p.stem: p for p in sorted(root.iterdir()) if p.suffix in SPEC_SUFFIXES and p.is_file()
    }


def resolve_spec_path(spec: str | Path | None) -> Path:
    """Resolve a path or a shipped formation's name to a file.

    Parameters
    ----------
    spec : str or pathlib.Path or None
        A file path, the name of a shipped formation, or None for the default.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    SpecFileError
        If it is neither an existing file nor a shipped name.
    """
    if spec is None:
        spec = DEFAULT_FORMATION
    path = Path(spec)
    if path.is_file():
        return path
    shipped = shipped_formations()
    if str(spec) in shipped:
        return shipped[str(spec)]
    if path.exists():
        raise SpecFileError("is not a regular file", file=str(spec))
    names = ", ".join(shipped)
    raise SpecFileError(f"no such file, and no shipped formation of that name (shipped: {names})",
                        file=str(spec))


def _format_loc(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part).startswith(("function-", "literal[", "constrained-", "list[")) or part in (
            "int", "str", "float", "union", "tagged-union"
        ):
            continue
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


_UNION_HINTS = {
    "sigma": "must be 'auto', a positive number, or an interval [lo, hi]",
    "S0": "must be a positive number or an interval [lo, hi]",
}


def _unwrap(tp: Any) -> list[Any]:
    """The types an annotation stands for (through Annotated, Optional and unions)."""
    import typing

    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(tp)[0])
    if origin is typing.Union or str(origin) == "<class 'types.UnionType'>":
        return [u for a in typing.get_args(tp) for u in _unwrap(a)]
    return [] if tp is type(None) else [tp]


def _valid_names(loc: tuple[Any, ...]) -> list[str]:
    """The field names (and aliases) the spec accepts where ``loc`` points."""
    import typing

    from pydantic import BaseModel

    def fields(tp: type[BaseModel]) -> dict[str, Any]:
        # the campaign section's keys are its own and the registered axes'
        return (campaign_model() if tp is CampaignSpec else tp).model_fields

    current = [FormationSpec]
    for part in loc[:-1]:
        following: list[Any] = []
        for tp in current:
            origin = typing.get_origin(tp)
            if isinstance(tp, type) and issubclass(tp, BaseModel):
                info = fields(tp).get(str(part))
                if info is not None:
                    following.extend(_unwrap(info.annotation))
            elif origin in (list, tuple) and isinstance(part, int):
                following.extend(u for a in typing.get_args(tp)[:1] for u in _unwrap(a))
            elif origin is dict:
                following.extend(_unwrap(typing.get_args(tp)[-1]))
        if following:
            current = following
    names: list[str] = []
    for tp in current:
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            for name, info in fields(tp).items():
                names.extend(n for n in (name, info.alias) if n and n not in names)
    return names


def _did_you_mean(loc: tuple[Any, ...]) -> str:
    """`` (did you mean edges?)`` for a misspelt field, else ``""``."""
    import difflib

    if not loc:
        return ""
    close = difflib.get_close_matches(str(loc[-1]), _valid_names(loc), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def _message(err: dict[str, Any], field: str = "", n_errors: int = 1) -> str:
    kind = err.get("type", "")
    if n_errors > 1 and field in _UNION_HINTS:
        return _UNION_HINTS[field]
    if kind == "extra_forbidden":
        return "unknown field" + _did_you_mean(tuple(err.get("loc", ())))
    if kind == "missing":
        return "required field is missing"
    msg = str(err.get("msg", "invalid"))
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if kind == "finite_number":
        msg = "must be a finite number (NaN and infinity are not allowed)"
    if msg.startswith("Input should be "):
        msg = "must be " + msg[len("Input should be "):]
    return msg


def formation_from_dict(
    data: Any, source: str = "<string>", sha256: str | None = None
) -> Formation:
    """Validate a spec given as plain data (as parsed from YAML/TOML/JSON).

    Parameters
    ----------
    data : Any
        The parsed document; must be a mapping.
    source : str
        Name used in error messages.
    sha256 : str, optional
        Hash of the source bytes.

    Returns
    -------
    Formation

    Raises
    ------
    SpecError
        On the first problem found, naming the field.

    Examples
    --------
    >>> f = formation_from_dict({"name": "x", "dimension": 2,
    ...     "robots": [{"id": 1, "role": "leader", "target": [0, 0]},
    ...                {"id": 2, "role": "follower", "target": [1, 0], "initial": [2, 1]}],
    ...     "edges": [[1, 2]], "gains": {"a": 1, "b": 0}})
    >>> f.n, f.m, f.n_leaders
    (2, 1, 1)
    """
    if not isinstance(data, dict):
        raise SpecFileError(
            f"top level must be a mapping of fields, got {type(data).__name__}", file=source
        )
    try:
        spec = FormationSpec.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        # prefer the most specific error (a union reports one per member); a misspelt field
        # first, since it is also why a required field is "missing"
        misspelt = [e for e in errors if e.get("type") == "extra_forbidden"
                    and _did_you_mean(tuple(e.get("loc", ())))]
        first = misspelt[0] if misspelt else errors[0]
        field = _format_loc(tuple(first["loc"]))
        same = sum(1 for e in errors if _format_loc(tuple(e["loc"]))[: len(field)] == field)
        raise SpecError(_message(first, field, same), field=field, file=source) from None
    return build_formation(spec, source, sha256)


#: The one YAML path: the C loader (libyaml) when PyYAML was built with it, the same
#: results as SafeLoader.
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _parse(text: str, fmt: str, source: str) -> Any:
    try:
        if fmt == "yaml":
            try:
                return yaml.load(text, Loader=_YAML_LOADER)
            except yaml.YAMLError:  # the pure-Python loader's message and position
                return yaml.safe_load(text)
        if fmt == "toml":
            return tomllib.loads(text)
        return json.loads(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise SpecFileError(f"not valid YAML{where}: {problem}", file=source) from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecFileError(f"not valid TOML: {exc}", file=source) from None
    except json.JSONDecodeError as exc:
        raise SpecFileError(f"not valid JSON: {exc.msg} at line {exc.lineno}", file=source) from None


def loads_formation(text: str, fmt: str = "yaml", source: str = "<string>") -> Formation:
    """Load a formation from a string.

    Parameters
    ----------
    text : str
        The document.
    fmt : {'yaml', 'toml', 'json'}
        Its format.
    source : str
        Name used in error messages.

    Returns
    -------
    Formation
    """
    if fmt not in ("yaml", "toml", "json"):
        raise SpecFileError(f"unknown format '{fmt}' (use yaml, toml or json)", file=source)
    sha = hashlib.sha256(text.encode()).hexdigest()
    return formation_from_dict(_parse(text, fmt, source), source, sha)


def load_formation(spec: str | Path | None = None) -> Formation:
    """Load a formation spec from a file or the shipped library.

    Parameters
    ----------
    spec : str or pathlib.Path or None
        A path to a ``.yaml``/``.yml``/``.toml``/``.json`` file, the name of a
        shipped formation (``"paper-case1"``), or None for the default.

    Returns
    -------
    Formation

    Raises
    ------
    SpecError
        If the file cannot be read or the spec is invalid; the message names
        the file and the field.

    Examples
    --------
    >>> f = load_formation("paper-case1")
    >>> f.n, f.m, f.n_leaders, f.dimension
    (8, 15, 2, 2)
    """
    path = resolve_spec_path(spec)
    source = str(spec) if spec is not None else DEFAULT_FORMATION
    fmt = SPEC_SUFFIXES.get(path.suffix.lower())
    if fmt is None:
        raise SpecFileError(
            f"not a YAML, TOML or JSON file (extension '{path.suffix}'; "
            "use .yaml, .yml, .toml or .json)", file=source
        )
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecFileError(f"cannot read: {exc.strerror}", file=source) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecFileError("not a text file (not UTF-8)", file=source) from None
    data = _parse(text, fmt, source)
    return formation_from_dict(data, source, hashlib.sha256(raw).hexdigest())


def as_formation(formation: FormationLike | None, *, default: str | None = None) -> Formation:
    """The one place a public function's ``formation`` argument becomes a :class:`Formation`.

    Parameters
    ----------
    formation : Formation or str or path-like or None
        A loaded formation (returned as it is), a shipped formation's name
        (``"square"``) or a spec file's path.
    default : str, optional
        What None stands for (a shipped name or a path); without it None is refused.

    Returns
    -------
    Formation

    Raises
    ------
    SpecError
        For a name that is neither a file nor a shipped formation, or a bad spec.
    ArgumentError
        For anything else (None without a default, a number, a dict ...).

    Examples
    --------
    >>> as_formation("square").name
    'square'
    >>> f = load_formation("square"); as_formation(f) is f
    True
    """
    if isinstance(formation, Formation):
        return formation
    if formation is None and default is not None:
        formation = default
    if isinstance(formation, (str, os.PathLike)):
        return load_formation(formation)
    raise ArgumentError(
        f"formation: expected a Formation, a shipped formation's name or a spec file's path, "
        f"got {type(formation).__name__} (load a dict with bearingcert.model.formation_from_dict)")

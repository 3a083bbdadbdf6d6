"""The compiled right-hand sides' folder on disk, and when it and its files are trusted.

The libraries :mod:`bearingcert.simulation.jit` compiles are code this process
loads, so they are used only when nobody else can have written them: the
cache root and the per-version folder (:func:`jit_cache_dir`) must be owned by
the user and not writable by group or others (the root may be world-writable
with the sticky bit, as ``/tmp``; :func:`cache_problem`), and a library must be
a regular file of the user's, not writable by group or others, whose SHA-256
equals the one written beside it (:func:`digest_path`, :func:`library_problem`).
Folders this module creates are private to the user (mode 0700). On systems
without POSIX ownership (Windows) only the hash is checked. :func:`cache_info`
says what the cache holds (``bearingcert cache``).
"""

from __future__ import annotations

import hashlib
import os
import platform
import stat
import sys
from pathlib import Path
from typing import Any

import casadi as ca

from bearingcert.errors import ArgumentError

__all__ = [
    "jit_cache_dir",
    "cache_problem",
    "library_problem",
    "digest_path",
    "cache_info",
]

#: Mode of the folders this module creates: private to the user.
_PRIVATE = 0o700
#: Permission bits that let the group or others write.
_GO_WRITE = stat.S_IWGRP | stat.S_IWOTH


def jit_cache_dir() -> Path:
    """The folder of compiled libraries for this CasADi version and machine type.

    Returns
    -------
    pathlib.Path
        Not created here.

    Examples
    --------
    >>> import casadi
    >>> casadi.__version__ in jit_cache_dir().name
    True
    """
    root = os.environ.get("BEARINGCERT_CACHE_DIR")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = os.path.join(xdg, "bearingcert") if xdg else os.path.join(
            os.path.expanduser("~"), ".cache", "bearingcert")
    return Path(root) / f"casadi-{ca.__version__}-{sys.platform}-{platform.machine()}"


def _euid() -> int | None:
    """This process's effective user id (None where there is no POSIX ownership)."""
    geteuid = getattr(os, "geteuid", None)
    return None if geteuid is None else geteuid()


def _writers(mode: int) -> str:
    who = [w for w, bit in (("group", stat.S_IWGRP), ("others", stat.S_IWOTH)) if mode & bit]
    return " and ".join(who)


def cache_problem(folder: Path | None = None) -> str | None:
    """Why the compiled-code cache must not be used, or None when it can be.

    The root (``$BEARINGCERT_CACHE_DIR`` ...) must be owned by this user (or by
    root) and not writable by group or others unless it has the sticky bit;
    the per-version folder must be owned by this user and not writable by group
    or others. A folder that does not exist yet is no problem (it is created
    private, mode 0700, when something is compiled).

    Parameters
    ----------
    folder : pathlib.Path, optional
        The per-version folder; default :func:`jit_cache_dir`.

    Returns
    -------
    str or None
        One sentence, e.g. ``"the cache folder /x is writable by group and others
        (mode 0777)"``.

    Examples
    --------
    >>> import tempfile
    >>> cache_problem(Path(tempfile.mkdtemp()) / "casadi-x") is None
    True
    """
    folder = jit_cache_dir() if folder is None else Path(folder)
    uid = _euid()
    if uid is None:
        return None
    for path, what in ((folder.parent, "the cache root"), (folder, "the cache folder")):
        try:
            st = path.stat()
        except FileNotFoundError:
            continue
        except OSError as exc:
            return f"{what} {path} cannot be examined: {exc.strerror or exc}"
        if not stat.S_ISDIR(st.st_mode):
            return None  # not a trust question: nothing can be written there (compile says so)
        mode = stat.S_IMODE(st.st_mode)
        owners = (uid, 0) if path == folder.parent else (uid,)
        if st.st_uid not in owners:
            return f"{what} {path} is owned by another user (uid {st.st_uid}, not {uid})"
        sticky = path == folder.parent and mode & stat.S_ISVTX
        if mode & _GO_WRITE and not sticky:
            return f"{what} {path} is writable by {_writers(mode)} (mode {mode:04o})"
    return None


def digest_path(library: Path) -> Path:
    """The file beside a library that holds its SHA-256 (``<library>.sha256``).

    Parameters
    ----------
    library : pathlib.Path
        The shared library.

    Returns
    -------
    pathlib.Path
    """
    return library.with_name(library.name + ".sha256")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _file_problem(path: Path, what: str) -> str | None:
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return f"{what} {path.name} is missing"
    if not stat.S_ISREG(st.st_mode):
        return f"{what} {path.name} is not a regular file"
    uid = _euid()
    if uid is None:
        return None
    mode = stat.S_IMODE(st.st_mode)
    if st.st_uid != uid:
        return f"{what} {path.name} is owned by another user (uid {st.st_uid}, not {uid})"
    if mode & _GO_WRITE:
        return f"{what} {path.name} is writable by {_writers(mode)} (mode {mode:04o})"
    return None


def library_problem(path: Path) -> str | None:
    """Why a cached library must not be loaded, or None when it may.

    It must be a regular file owned by this user and not writable by group or
    others, with a SHA-256 file beside it (:func:`digest_path`, the same rule)
    whose digest equals the library's.

    Parameters
    ----------
    path : pathlib.Path
        The library.

    Returns
    -------
    str or None
        One sentence.
    """
    path = Path(path)
    problem = _file_problem(path, "the library")
    if problem is not None:
        return problem
    digest = digest_path(path)
    if not os.path.lexists(digest):
        return f"the library {path.name} has no SHA-256 file beside it ({digest.name})"
    problem = _file_problem(digest, "its SHA-256 file")
    if problem is not None:
        return problem
    try:
        recorded = digest.read_text(encoding="ascii").split()
        actual = _sha256(path)
    except (OSError, UnicodeDecodeError) as exc:
        return f"the library {path.name} or its SHA-256 cannot be read: {exc}"
    if not recorded or recorded[0].lower() != actual:
        return (f"the library {path.name} does not match the SHA-256 recorded when it was "
                "compiled (its bytes changed)")
    return None


def _remove(*paths: Path) -> None:
    for path in paths:
        try:
            path.unlink()
        except OSError:
            pass


def _private_folder(folder: Path) -> None:
    """Create the root and ``folder`` private to the user (0700); raise if untrusted."""
    for d in (folder.parent, folder):
        if not d.exists():
            d.parent.mkdir(parents=True, exist_ok=True)
            try:
                d.mkdir(mode=_PRIVATE)
            except FileExistsError:
                pass  # created concurrently: checked below like any existing folder
            else:
                os.chmod(d, _PRIVATE)  # the mode given to mkdir is masked by the umask
    problem = cache_problem(folder)
    if problem is not None:
        raise ArgumentError(f"the compiled-code cache is not used: {problem}")



def cache_info() -> dict[str, Any]:
    """What the compiled-code cache holds.

    Returns
    -------
    dict
        ``folder`` (this CasADi version's), ``root``, ``libraries`` (count in
        ``folder``), ``bytes`` (their size), ``other_versions`` (folders of other
        CasADi versions or machines under ``root``, which this one never reads),
        ``trusted`` (False when :func:`cache_problem` refuses the folder), ``problem``
        (its reason, or None) and ``mode``/``owner`` of the folder (None when it
        does not exist).

    Examples
    --------
    >>> sorted(cache_info())  # doctest: +NORMALIZE_WHITESPACE
    ['bytes', 'folder', 'libraries', 'mode', 'other_versions', 'owner', 'problem', 'root',
     'trusted']
    """
    folder = jit_cache_dir()
    libs = sorted(folder.glob("ode_*.so")) if folder.is_dir() else []
    others = (sorted(str(d) for d in folder.parent.glob("casadi-*")
                     if d.is_dir() and d != folder) if folder.parent.is_dir() else [])
    problem = cache_problem(folder)
    try:
        st = folder.stat()
        mode, owner = f"{stat.S_IMODE(st.st_mode):04o}", st.st_uid
    except OSError:
        mode = owner = None
    return {"folder": str(folder), "root": str(folder.parent), "libraries": len(libs),
            "bytes": sum(p.stat().st_size for p in libs), "other_versions": others,
            "trusted": problem is None, "problem": problem, "mode": mode, "owner": owner}

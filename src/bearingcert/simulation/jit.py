"""Compiled C for CasADi's right-hand side and Jacobian, cached on disk.

CasADi evaluates the closed loop's SX expressions in its virtual machine. For
a small formation that evaluation is most of the integrator's time
(paper-case1: about 2,070 right-hand sides and 340 Jacobians per 10 s run),
and C compiled from the same expressions does it about twice as fast. This
module generates that C (CasADi's code generator: the right-hand side and the
Jacobian ``d ode / d (t, x, p)`` as ``jac_<name>``, which CasADi's
``external`` picks up for the integrator's Newton matrix), compiles it with
the system's C compiler and loads it as a CasADi ``external`` function, so the
integrator (CVODES or IDAS) is otherwise unchanged.

**Same numbers.** The C performs the same IEEE-754 operations in the same
order as the virtual machine: it is compiled with ``-O2 -ffp-contract=off``
(no fused multiply-adds, no fast-math reassociation), and the math functions
are the same C library's. The trajectories are bit-for-bit those of the
virtual machine: ``tests/test_jit.py`` compares every shipped formation
small enough for this route, for both laws, with ``==``. The evaluation engine
is recorded in :attr:`SolverStats.evaluation`.

**When.** ``simulation.jit`` (:data:`~bearingcert.types.JitPolicy`):

- ``"auto"`` (default): use the compiled code when the cache holds it; else
  integrate in the virtual machine, and compile before the next run once this
  process has spent :data:`JIT_BREAK_EVEN_S` integrating that closed loop (a
  campaign, a script looping over starts, a long simulation run again).
  Compiling costs about 0.5 s and a paper-case1 run saves about 6 ms, so only
  repeated runs pay for it. Formations of :data:`JIT_MAX_STATES` states or more
  are never compiled (their C takes minutes to compile; the ``cvode`` back end
  integrates them), nor are the fixed-step methods and the Jacobian-free
  ``newton = "gmres"`` (which needs directional derivatives the library does
  not export). A closed loop whose compilation failed is not tried again in
  the process; :attr:`SolverStats.evaluation` says why.
- ``"always"``: compile on the first run when the cache misses (an
  ``ArgumentError`` when there is no C compiler).
- ``"never"``: the virtual machine only.

**The cache** is ``$BEARINGCERT_CACHE_DIR``, else
``$XDG_CACHE_HOME/bearingcert``, else ``~/.cache/bearingcert``, in a folder
per CasADi version and machine type. A library is named by the SHA-256 of
what determines its code (the CasADi version, the serialised SX function, the
compiler flags and this module's code-layout version) and written under a
temporary name, then renamed, so concurrent processes never load half a file.
A library that fails to load is deleted and rebuilt. The compiler is
``$CC``, else ``cc`` or ``gcc`` on the PATH. Nothing is ever evicted:
``bearingcert cache`` shows the folder and its size, ``bearingcert cache
--clear`` (:func:`clear_cache`) empties it.

Examples
--------
>>> jit_cache_dir().name.startswith("casadi-")
True
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import casadi as ca

from bearingcert.errors import ArgumentError

__all__ = [
    "JIT_MAX_STATES",
    "JIT_FLAGS",
    "CompiledOde",
    "jit_cache_dir",
    "c_compiler",
    "ode_key",
    "compile_ode",
    "load_ode",
    "obtain",
    "spend",
    "JIT_BREAK_EVEN_S",
    "cache_info",
    "clear_cache",
    "failed",
]

#: Formations with this many states ``n p`` or more are never compiled (their
#: generated C grows with the graph: 10.7 MB and minutes of compile time at n = 1000).
JIT_MAX_STATES = 400
#: Compiler flags. ``-ffp-contract=off`` keeps every multiply and add separately
#: rounded, as in CasADi's virtual machine (no fused multiply-add), so the results
#: are the same bits.
JIT_FLAGS: tuple[str, ...] = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
#: Version of the generated code's layout (part of every cache key).
_LAYOUT = "bearingcert-jit-1"
#: ``jit = "auto"`` compiles a closed loop once this process has spent this long (s)
#: integrating it in the virtual machine: about one compilation's time (0.5 s for
#: paper-case1), so the runs never cost more than about twice what the better choice
#: in hindsight would have (the ski-rental rule).
JIT_BREAK_EVEN_S = 0.5
#: Integrator time spent per closed loop (by key) in the virtual machine, this process.
_SPENT: dict[str, float] = {}
#: Compiled right-hand sides loaded in this process, by key (loaded once).
_LOADED: dict[str, CompiledOde] = {}
#: Closed loops (by key) whose compilation failed in this process, and why: ``auto``
#: does not try again (a failing compiler would cost its time on every new simulator).
_FAILED: dict[str, str] = {}


@dataclasses.dataclass(frozen=True)
class CompiledOde:
    """A compiled right-hand side, loaded: the DAE for ``casadi.integrator`` and its origin.

    Attributes
    ----------
    dae : dict
        ``{"t", "x", "p", "ode"}`` in MX, the ``ode`` a call of the compiled function.
    path : pathlib.Path
        The shared library.
    description : str
        For :attr:`SolverStats.evaluation`.
    compile_time_s : float
        Seconds spent compiling in this process (0 when the cache held it).
    """

    dae: dict[str, Any]
    path: Path
    description: str
    compile_time_s: float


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


def c_compiler() -> str | None:
    """The C compiler: ``$CC`` if set and found, else ``cc`` or ``gcc`` on the PATH.

    Returns
    -------
    str or None
        Its path, or None when there is none.
    """
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name:
            found = shutil.which(name)
            if found:
                return found
    return None


def ode_key(fn: ca.Function) -> str:
    """The cache key of a right-hand-side function: SHA-256 of what determines its C.

    Parameters
    ----------
    fn : casadi.Function
        The SX function ``(t, x, p) -> ode``.

    Returns
    -------
    str
        32 hex digits.
    """
    h = hashlib.sha256()
    for part in (_LAYOUT, ca.__version__, " ".join(JIT_FLAGS), fn.serialize()):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:32]


def spend(key: str, seconds: float = 0.0) -> float:
    """Add integrator time spent on the closed loop ``key`` in the virtual machine.

    Parameters
    ----------
    key : str
        From :func:`ode_key`.
    seconds : float
        Wall time of one more run (0 to read the total).

    Returns
    -------
    float
        The total in this process.
    """
    _SPENT[key] = _SPENT.get(key, 0.0) + float(seconds)
    return _SPENT[key]


def failed(key: str, reason: str | None = None) -> str | None:
    """Record (with ``reason``) or read why compiling the closed loop ``key`` failed here.

    Parameters
    ----------
    key : str
        From :func:`ode_key`.
    reason : str, optional
        The failure, to record.

    Returns
    -------
    str or None
        The recorded reason, or None when it has not failed in this process.
    """
    if reason is not None:
        _FAILED[key] = reason
    return _FAILED.get(key)


def _library(key: str) -> Path:
    return jit_cache_dir() / f"ode_{key}.so"


def _symbol(key: str) -> str:
    # one name per library: two loaded libraries never export the same symbol
    return f"bc_ode_{key[:16]}"


def _source(fn: ca.Function, key: str) -> str:
    """The C of ``fn`` and of its Jacobian ``jac_<name>`` (CasADi's external protocol)."""
    t, x, p = fn.sx_in()
    ode = fn(t, x, p)
    name = _symbol(key)
    out = ca.SX.sym("out_ode", ode.sparsity())
    f = ca.Function(name, [t, x, p], [ode], ["t", "x", "p"], ["ode"])
    jac = ca.Function(f"jac_{name}", [t, x, p, out],
                      [ca.jacobian(ode, t), ca.jacobian(ode, x), ca.jacobian(ode, p)],
                      ["t", "x", "p", "out_ode"], ["jac_ode_t", "jac_ode_x", "jac_ode_p"])
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    gen.add(f)
    gen.add(jac)
    return gen.dump()


def compile_ode(fn: ca.Function, key: str | None = None) -> float:
    """Generate, compile and store the library of ``fn`` (and its Jacobian).

    Parameters
    ----------
    fn : casadi.Function
        The SX function ``(t, x, p) -> ode``.
    key : str, optional
        Its :func:`ode_key` (computed when omitted).

    Returns
    -------
    float
        Seconds spent.

    Raises
    ------
    ArgumentError
        When there is no C compiler, the cache folder cannot be written, or the
        compiler fails (its last message line included).
    """
    start = time.perf_counter()
    cc = c_compiler()
    if cc is None:
        raise ArgumentError("simulation setting 'jit' = 'always' needs a C compiler "
                            "(set $CC, or install cc/gcc)")
    key = key or ode_key(fn)
    target = _library(key)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_c = tempfile.mkstemp(suffix=".c", prefix=f"ode_{key}.", dir=target.parent)
    except OSError as exc:
        raise ArgumentError(f"cannot write the compiled-code cache {target.parent}: "
                            f"{exc.strerror or exc}") from None
    tmp_so = tmp_c[:-2] + ".so"
    try:
        with os.fdopen(fd, "w") as fh:
            try:
                fh.write(_source(fn, key))
            except RuntimeError as exc:
                raise ArgumentError("CasADi could not generate C for the closed loop: "
                                    f"{str(exc).strip().splitlines()[-1]}") from None
        try:
            done = subprocess.run([cc, *JIT_FLAGS, tmp_c, "-o", tmp_so, "-lm"],
                                  capture_output=True, text=True, check=False)
        except OSError as exc:
            raise ArgumentError(f"the C compiler {cc} could not be run: "
                                f"{exc.strerror or exc}") from None
        if done.returncode != 0:
            last = (done.stderr or done.stdout).strip().splitlines()
            raise ArgumentError(f"the C compiler {cc} failed on the closed loop's code: "
                                f"{last[-1] if last else f'exit {done.returncode}'}")
        os.replace(tmp_so, target)
    finally:
        for leftover in (tmp_c, tmp_so):
            try:
                os.unlink(leftover)
            except FileNotFoundError:
                pass
    return time.perf_counter() - start


def load_ode(fn: ca.Function, key: str | None = None, *, compile_time_s: float = 0.0
             ) -> CompiledOde | None:
    """Load the cached library of ``fn`` as the DAE of an integrator, or None on a miss.

    A library that exists but does not load (truncated, another machine's) is
    deleted, and None returned.

    Parameters
    ----------
    fn : casadi.Function
        The SX function ``(t, x, p) -> ode``.
    key : str, optional
        Its :func:`ode_key`.
    compile_time_s : float
        Recorded in the result (the caller's compile time, if it just compiled).

    Returns
    -------
    CompiledOde or None
    """
    key = key or ode_key(fn)
    if key in _LOADED:  # loaded in this process already (still valid if the file went)
        return dataclasses.replace(_LOADED[key], compile_time_s=compile_time_s)
    path = _library(key)
    if not path.is_file():
        return None
    try:
        ext = ca.external(_symbol(key), str(path))
    except RuntimeError:
        try:
            path.unlink()
        except OSError:
            pass
        return None
    t, x, p = (ca.MX.sym(n, fn.sparsity_in(i)) for i, n in enumerate(("t", "x", "p")))
    dae = {"t": t, "x": x, "p": p, "ode": ext(t, x, p)}
    flags = " ".join(f for f in JIT_FLAGS if f not in ("-fPIC", "-shared"))
    _LOADED[key] = CompiledOde(dae, path, f"compiled C ({flags}; CasADi code generation, "
                               "cached)", 0.0)
    return dataclasses.replace(_LOADED[key], compile_time_s=compile_time_s)


def cache_info() -> dict[str, Any]:
    """What the compiled-code cache holds.

    Returns
    -------
    dict
        ``folder`` (this CasADi version's), ``root``, ``libraries`` (count in
        ``folder``), ``bytes`` (their size), and ``other_versions`` (folders of other
        CasADi versions or machines under ``root``, which this one never reads).

    Examples
    --------
    >>> sorted(cache_info())
    ['bytes', 'folder', 'libraries', 'other_versions', 'root']
    """
    folder = jit_cache_dir()
    libs = sorted(folder.glob("ode_*.so")) if folder.is_dir() else []
    others = (sorted(str(d) for d in folder.parent.glob("casadi-*")
                     if d.is_dir() and d != folder) if folder.parent.is_dir() else [])
    return {"folder": str(folder), "root": str(folder.parent), "libraries": len(libs),
            "bytes": sum(p.stat().st_size for p in libs), "other_versions": others}


def clear_cache(*, all_versions: bool = False) -> int:
    """Delete the compiled libraries (simulators already built keep what they loaded).

    Parameters
    ----------
    all_versions : bool
        Also the folders of other CasADi versions and machines.

    Returns
    -------
    int
        Files deleted.
    """
    _LOADED.clear()  # later runs in this process start from an empty cache too
    folder = jit_cache_dir()
    folders = [folder]
    if all_versions and folder.parent.is_dir():
        folders = [d for d in folder.parent.glob("casadi-*") if d.is_dir()]
    removed = 0
    for d in folders:
        for path in list(d.glob("ode_*")) if d.is_dir() else []:
            try:
                path.unlink()
                removed += 1
            except OSError:
                pass
        try:
            d.rmdir()
        except OSError:
            pass
    return removed


def obtain(fn: ca.Function, key: str, policy: str) -> tuple[CompiledOde | None, str]:
    """What the ``jit`` policy gives for the closed loop ``key`` before its next run.

    The cached library when there is one; otherwise, under ``always`` or once
    :data:`JIT_BREAK_EVEN_S` were spent on it (:func:`spend`) under ``auto``,
    one compiled now. A failure is recorded (:func:`failed`) and ``auto`` does
    not try again in this process.

    Parameters
    ----------
    fn : casadi.Function
        The SX function ``(t, x, p) -> ode``.
    key : str
        Its :func:`ode_key`.
    policy : {'auto', 'always'}
        The ``jit`` setting.

    Returns
    -------
    compiled : CompiledOde or None
    why_not : str
        Empty when compiled, or when ``auto`` has not reached the break-even
        yet (ask again before the next run); else why the virtual machine stays.

    Raises
    ------
    ArgumentError
        Under ``always``, when the code cannot be compiled or loaded.
    """
    got = load_ode(fn, key)
    if got is not None:
        return got, ""
    if policy != "always" and spend(key) < JIT_BREAK_EVEN_S:
        return None, ""
    if policy != "always":
        if c_compiler() is None:
            return None, "no C compiler for jit = 'auto'"
        if failed(key) is not None:
            return None, f"not compiled: {failed(key)}"
    try:
        spent = compile_ode(fn, key)
    except ArgumentError as exc:
        failed(key, str(exc))
        if policy == "always":
            raise
        return None, f"compiling failed: {exc}"
    got = load_ode(fn, key, compile_time_s=spent)
    if got is not None:
        return got, ""
    reason = (f"the compiled library does not load from {jit_cache_dir()} (is the folder on "
              "a noexec file system? set $BEARINGCERT_CACHE_DIR)")
    failed(key, reason)
    if policy == "always":
        raise ArgumentError(f"simulation setting 'jit' = 'always': {reason}")
    return None, reason

"""Compiled C for CasADi's right-hand side and Jacobian, cached on disk.

CasADi evaluates the closed loop's SX expressions in its virtual machine. For
a small formation that evaluation is most of the integrator's time, and C
compiled from the same expressions does it faster (``benchmarks/simulate.py``
prints the figures). This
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
is recorded in :attr:`SolverStats.evaluation`. The gains are inputs of the
compiled function (:attr:`ClosedLoop.gains`, after the start time in ``p``), and so are
the runtime dynamics parameters of a loop built with them (:attr:`ClosedLoop.parameters`,
after the gains), so one library serves every gain and parameter point of a formation and
their values are not part of the key; whether the parameters are symbols changes the
code, and the serialised function in the key with it.

**When.** ``simulation.jit`` (:data:`~bearingcert.types.JitPolicy`):

- ``"auto"`` (default): use the compiled code when the cache holds it; else
  integrate in the virtual machine, and compile before the next run once this
  process has spent :data:`JIT_BREAK_EVEN_S` integrating that closed loop (a
  campaign, a script looping over starts, a long simulation run again).
  Compiling costs far more than one small run saves (``benchmarks/simulate.py``
  prints both), so only repeated runs pay for it. Formations of :data:`JIT_MAX_STATES` states or more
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
compiler flags and this module's code-layout version) and compiled in a
private temporary folder under a fixed name (so the bytes do not depend on
the build), then renamed into place, so concurrent processes never load half
a file. A library that fails to load is deleted and rebuilt. The compiler is
``$CC``, else ``cc`` or ``gcc`` on the PATH. Nothing is ever evicted:
``bearingcert cache`` shows the folder and its size, ``bearingcert cache
--clear`` (:func:`clear_cache`) empties it.

**The cache is code we load, so it is trusted only when nobody else can have
written it** (:mod:`~bearingcert.simulation.jit_cache`: :func:`cache_problem`,
:func:`library_problem`). The root and the
per-version folder are created private to the user (mode 0700). An existing
folder owned by another user, or writable by group or others (the root may
be world-writable only with the sticky bit, as ``/tmp``), is not used: under
``auto`` the run stays in the virtual machine and
:attr:`SolverStats.evaluation` says why; under ``always`` it is an
``ArgumentError``. A library is loaded only when it is a regular file owned by
the user, not writable by group or others, and its SHA-256 equals the one
written beside it (``ode_<key>.so.sha256``, written after the library, by an
atomic rename, with the same ownership rule). Otherwise it is deleted and the
reason is given: ``always`` rebuilds it at once (the evaluation says
``rebuilt: ...``), ``auto`` integrates this run in the virtual machine and
compiles again at the break-even. On systems without POSIX ownership
(Windows) only the hash is checked.

Examples
--------
>>> jit_cache_dir().name.startswith("casadi-")
True
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import stat
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import casadi as ca

from bearingcert.errors import ArgumentError
from bearingcert.simulation.jit_cache import (
    _GO_WRITE,
    _private_folder,
    _remove,
    _sha256,
    cache_info,
    cache_problem,
    digest_path,
    jit_cache_dir,
    library_problem,
)

__all__ = [
    "JIT_MAX_STATES",
    "JIT_FLAGS",
    "CompiledOde",
    "jit_cache_dir",
    "cache_problem",
    "library_problem",
    "digest_path",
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
#: integrating it in the virtual machine: about one compilation's time, so the runs
#: never cost more than about twice what the better choice in hindsight would have
#: (the ski-rental rule).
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
        When there is no C compiler, the cache folder cannot be written or is
        not trusted (:func:`cache_problem`), or the compiler fails (its last
        message line included).
    """
    start = time.perf_counter()
    cc = c_compiler()
    if cc is None:
        raise ArgumentError("simulation setting 'jit' = 'always' needs a C compiler "
                            "(set $CC, or install cc/gcc)")
    key = key or ode_key(fn)
    target = _library(key)
    try:
        _private_folder(target.parent)
        build = Path(tempfile.mkdtemp(prefix=f".build-{key}-", dir=target.parent))
    except OSError as exc:
        raise ArgumentError(f"cannot write the compiled-code cache {target.parent}: "
                            f"{exc.strerror or exc}") from None
    # a fixed source name in a private folder: the library's bytes (and SHA-256) do not
    # depend on the build, so concurrent builds of one key agree
    tmp_c, tmp_so = build / f"ode_{key}.c", build / f"ode_{key}.so"
    tmp_digest = build / f"ode_{key}.so.sha256"
    try:
        try:
            source = _source(fn, key)
        except RuntimeError as exc:
            raise ArgumentError("CasADi could not generate C for the closed loop: "
                                f"{str(exc).strip().splitlines()[-1]}") from None
        tmp_c.write_text(source)
        try:
            done = subprocess.run([cc, *JIT_FLAGS, tmp_c.name, "-o", tmp_so.name, "-lm"],
                                  capture_output=True, text=True, check=False, cwd=build)
        except OSError as exc:
            raise ArgumentError(f"the C compiler {cc} could not be run: "
                                f"{exc.strerror or exc}") from None
        if done.returncode != 0:
            last = (done.stderr or done.stdout).strip().splitlines()
            raise ArgumentError(f"the C compiler {cc} failed on the closed loop's code: "
                                f"{last[-1] if last else f'exit {done.returncode}'}")
        os.chmod(tmp_so, stat.S_IMODE(os.stat(tmp_so).st_mode) & ~_GO_WRITE)
        tmp_digest.write_text(_sha256(tmp_so) + "\n", encoding="ascii")
        os.chmod(tmp_digest, 0o600)
        os.replace(tmp_so, target)  # the library first, then its digest (both atomic)
        os.replace(tmp_digest, digest_path(target))
    finally:
        shutil.rmtree(build, ignore_errors=True)
    return time.perf_counter() - start


def load_ode(fn: ca.Function, key: str | None = None, *, compile_time_s: float = 0.0
             ) -> CompiledOde | None:
    """Load the cached library of ``fn`` as the DAE of an integrator, or None on a miss.

    A library that is not trusted (:func:`library_problem`: owner, mode,
    SHA-256) or exists but does not load (another machine's) is deleted with
    its SHA-256 file, and None returned (:func:`obtain` says why).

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
    return _load(fn, key or ode_key(fn), compile_time_s)[0]


def _load(fn: ca.Function, key: str, compile_time_s: float = 0.0
          ) -> tuple[CompiledOde | None, str]:
    """:func:`load_ode`, and why a library that was there was refused ("" on a plain miss)."""
    if key in _LOADED:  # loaded in this process already (still valid if the file went)
        return dataclasses.replace(_LOADED[key], compile_time_s=compile_time_s), ""
    path = _library(key)
    if not os.path.lexists(path):
        return None, ""
    problem = library_problem(path)
    if problem is not None:
        _remove(path, digest_path(path))
        return None, problem
    try:
        ext = ca.external(_symbol(key), str(path))
    except RuntimeError:
        _remove(path, digest_path(path))
        return None, f"the library {path.name} does not load"
    t, x, p = (ca.MX.sym(n, fn.sparsity_in(i)) for i, n in enumerate(("t", "x", "p")))
    dae = {"t": t, "x": x, "p": p, "ode": ext(t, x, p)}
    flags = " ".join(f for f in JIT_FLAGS if f not in ("-fPIC", "-shared"))
    _LOADED[key] = CompiledOde(dae, path, f"compiled C ({flags}; CasADi code generation, "
                               "cached, owner, mode and SHA-256 checked)", 0.0)
    return dataclasses.replace(_LOADED[key], compile_time_s=compile_time_s), ""


def clear_cache(*, all_versions: bool = False) -> int:
    """Delete the compiled libraries (simulators already built keep what they loaded).

    Parameters
    ----------
    all_versions : bool
        Also the folders of other CasADi versions and machines.

    Returns
    -------
    int
        Files deleted (a library and its SHA-256 file are two).
    """
    _LOADED.clear()  # later runs in this process start from an empty cache too
    folder = jit_cache_dir()
    folders = [folder]
    if all_versions and folder.parent.is_dir():
        folders = [d for d in folder.parent.glob("casadi-*") if d.is_dir()]
    removed = 0
    for d in folders:
        for build in list(d.glob(".build-*")) if d.is_dir() else []:
            shutil.rmtree(build, ignore_errors=True)  # a build that was interrupted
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

    The cached library when there is one and it is trusted; otherwise, under
    ``always`` or once :data:`JIT_BREAK_EVEN_S` were spent on it
    (:func:`spend`) under ``auto``, one compiled now. A failure is recorded
    (:func:`failed`) and ``auto`` does not try again in this process. A cache
    folder that is not trusted (:func:`cache_problem`) is not used: ``auto``
    stays in the virtual machine and says why. A cached library that is
    refused (:func:`library_problem`) is deleted: ``always`` rebuilds it (its
    description says why), ``auto`` says why and stays in the virtual machine
    for this simulator.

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
        Under ``always``, when the code cannot be compiled or loaded, or the cache
        folder is not trusted.
    """
    if key not in _LOADED:
        problem = cache_problem()
        if problem is not None:
            why = f"the compiled-code cache is not used: {problem}"
            if policy == "always":
                raise ArgumentError(f"simulation setting 'jit' = 'always': {why}")
            return None, why
    got, refused = _load(fn, key)
    if got is not None:
        return got, ""
    if refused:
        refused = f"cached library refused and deleted: {refused}"
        if policy != "always":
            return None, f"{refused}; compiled again at the break-even"
    elif policy != "always" and spend(key) < JIT_BREAK_EVEN_S:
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
    got, why = _load(fn, key, compile_time_s=spent)
    if got is not None:
        if refused:
            got = dataclasses.replace(got, description=f"{got.description}; rebuilt: {refused}")
        return got, ""
    reason = (f"the compiled library does not load from {jit_cache_dir()} (is the folder on "
              "a noexec file system? set $BEARINGCERT_CACHE_DIR)"
              + ("" if why.endswith("does not load") or not why else f": {why}"))
    failed(key, reason)
    if policy == "always":
        raise ArgumentError(f"simulation setting 'jit' = 'always': {reason}")
    return None, reason

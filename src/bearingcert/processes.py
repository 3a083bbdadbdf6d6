"""Forked helper processes (Linux): run work beside the parent, never let it hang the parent.

They overlap work that needs no result from the other side: the early report
writer (:class:`bearingcert.reports.early.EarlyReportWriter`) imports the
plotting stack while the parent computes the certificate, the HTML is rendered
while the PDF is, and a computer-algebra call runs under its time budget
(:func:`bearingcert.symbolic.cas.cas_call`). This module imports none of the
packages: the work a child does is the caller's. A
child prints nothing; it reports by its exit code (and, where a caller
needs more, through a pipe the caller owns), and the parent redoes the work
itself when a child failed, so a failed child changes no output.
"""

from __future__ import annotations

import contextlib
import gc
import os
import signal
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["FORK_WAIT_S", "can_fork", "collector_paused", "fork_child", "wait_child"]

#: Seconds a parent waits for a forked child before it kills it and does the work itself (a
#: child stuck after fork, e.g. on a lock another thread held, cannot hang the command).
FORK_WAIT_S = 120.0


def can_fork() -> bool:
    """True on Linux with ``os.fork`` (macOS children may not use the system's frameworks).

    Returns
    -------
    bool
    """
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def fork_child(work: Callable[[], Any]) -> int | None:
    """Run ``work`` in a forked child: its pid (None where nothing can be forked).

    The child exits with 0 when ``work`` returned and 1 when it raised.

    Parameters
    ----------
    work : callable
        Run in the child, with no arguments.

    Returns
    -------
    int or None
    """
    if not can_fork():
        return None
    sys.stdout.flush()
    sys.stderr.flush()
    with warnings.catch_warnings():
        # Python 3.12+ warns of fork() in a process with threads (here the linear-algebra
        # library's idle workers); the children only compute, draw and write files
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid:
        return pid
    code = 1
    try:
        work()
        code = 0
    except BaseException:  # noqa: BLE001 - reported by the exit code; the parent redoes it
        code = 1
    finally:
        os._exit(code)


def wait_child(pid: int, timeout: float | None = None) -> int:
    """The child's exit code; a child still running after ``timeout`` is killed (code 1).

    Parameters
    ----------
    pid : int
        The child.
    timeout : float, optional
        Seconds (default :data:`FORK_WAIT_S`, read when called).

    Returns
    -------
    int
    """
    deadline = time.monotonic() + (FORK_WAIT_S if timeout is None else timeout)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return 1
        time.sleep(0.005)


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """The cyclic garbage collector paused for the block (restored as it was).

    A certification imports sympy, SciPy, pydantic, CasADi and matplotlib:
    some 300,000 objects that live as long as the process and are never
    garbage. With the collector running, every full collection walks all of
    them again, during the imports and while the figures are rendered
    (``benchmarks/certify_cold.py`` measures it). :func:`bearingcert.cli.certify_cmds.run_certify` therefore
    imports with the collector paused and freezes what exists
    (:func:`gc.freeze`) until its spec is done (then :func:`gc.unfreeze`, so a
    longer-lived process leaks nothing); the report writer runs paused too
    (its figures become garbage only when the files are written).

    Yields
    ------
    None
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()

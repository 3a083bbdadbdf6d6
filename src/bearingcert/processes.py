"""Forked helper processes (Linux): run work beside the parent, never let it hang the parent.

The command line uses them to overlap work that needs no result from the
other side: the report writer imports its plotting stack while the parent
computes the certificate, and the HTML is rendered while the PDF is. A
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
from pathlib import Path
from typing import Any

__all__ = ["FORK_WAIT_S", "EarlyReportWriter", "can_fork", "collector_paused", "fork_child",
           "wait_child"]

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


class EarlyReportWriter:
    """A forked child that imports the report stack at once and writes the reports of the
    certificate it is later sent (pickled, through a pipe); its result comes back as JSON.

    An ``OSError`` while writing is sent back and raised again in the parent (the same
    one-line error); any other failure, a child that dies or one that does not finish
    within :data:`bearingcert.processes.FORK_WAIT_S`, returns None and the parent writes
    the reports itself (atomic files: a failed child leaves no partial report).
    """

    def __init__(self, pid: int, send: int, receive: int) -> None:
        self.pid, self.send, self.receive = pid, send, receive

    @classmethod
    def start(cls, out: Path, formats: tuple[str, ...]) -> EarlyReportWriter | None:
        """Fork the writer (None where nothing can be forked).

        Parameters
        ----------
        out : Path
            The reports folder.
        formats : tuple of str
            The report formats to write.

        Returns
        -------
        EarlyReportWriter or None
        """
        import os

        cert_r, cert_w = os.pipe()
        res_r, res_w = os.pipe()

        def work() -> None:
            os.close(cert_w)
            os.close(res_r)
            result: dict[str, Any] = {}
            try:
                import pickle

                with collector_paused():
                    from bearingcert.reports import write_report
                    import bearingcert.certificate  # noqa: F401 - what unpickling needs
                with os.fdopen(cert_r, "rb") as fh:
                    data = fh.read()
                if data:
                    with collector_paused():
                        written = write_report(pickle.loads(data), out, formats,
                                               parallel=True)
                    result = {"written": {k: str(v) for k, v in written.items()}}
            except OSError as err:
                result = {"oserror": str(err)}
            finally:
                import json

                with os.fdopen(res_w, "w") as fh:
                    fh.write(json.dumps(result))

        pid = fork_child(work)
        os.close(cert_r)
        os.close(res_w)
        if pid is None:
            os.close(cert_w)
            os.close(res_r)
            return None
        return cls(pid, cert_w, res_r)

    def finish(self, cert: Any) -> dict[str, Path] | None:
        """Send ``cert`` (None: nothing to write) and collect the files written, or None.

        Parameters
        ----------
        cert : Certificate or None
            What the child writes.

        Returns
        -------
        dict of str to Path, or None
            The files written, or None when the child wrote nothing (the caller then
            writes the reports itself).
        """
        import json
        import os
        import pickle

        try:
            payload = b"" if cert is None else pickle.dumps(cert, protocol=5)
        except Exception:  # noqa: BLE001 - an unpicklable certificate: written here instead
            payload = b""
        try:
            with os.fdopen(self.send, "wb") as fh:
                fh.write(payload)
        except OSError:  # the child is gone: written here instead
            pass
        code = wait_child(self.pid)
        with os.fdopen(self.receive) as fh:
            text = fh.read()
        try:
            result = json.loads(text) if code == 0 and text else {}
        except ValueError:
            result = {}
        if "oserror" in result:
            raise OSError(result["oserror"])
        if cert is None or "written" not in result:
            return None
        return {k: Path(v) for k, v in result["written"].items()}

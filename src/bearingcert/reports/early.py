"""The early report writer: a forked child imports the report stack while the parent certifies.

A cold ``bearingcert certify`` spends seconds importing matplotlib, its fonts and the
templates; :class:`EarlyReportWriter` forks a child at once (before the parent imports
the analysis stack) that imports them beside the certification and then writes the
reports of the certificate it is sent. The fork, the pipe and the wait limit are the
generic ones of :mod:`bearingcert.processes`; this module imports nothing of the report
stack itself (``bearingcert.reports`` imports its modules on first use), so the parent
can import it without paying for what the child imports.
"""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bearingcert.processes import collector_paused, fork_child, wait_child

if TYPE_CHECKING:
    from bearingcert.certificate.model import Certificate

__all__ = ["EarlyReportWriter"]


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
        cert_r, cert_w = os.pipe()
        res_r, res_w = os.pipe()

        def work() -> None:
            os.close(cert_w)
            os.close(res_r)
            result: dict[str, Any] = {}
            try:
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

    def finish(self, cert: Certificate | None) -> dict[str, Path] | None:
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

"""Test-session setup shared by the tests and the doctests (both collected from here).

Compiled right-hand sides (:mod:`bearingcert.simulation.jit`) go to a cache
folder of this session, not the user's: the tests neither read nor leave
libraries in ``~/.cache``. Set before anything imports bearingcert, and
inherited by the command-line tests' subprocesses.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

_CACHE = tempfile.mkdtemp(prefix="bearingcert-test-cache-")
os.environ["BEARINGCERT_CACHE_DIR"] = _CACHE
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)

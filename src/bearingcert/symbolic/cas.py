"""Computer algebra under a time budget: a sympy call either answers in time or fails soft.

sympy cannot be interrupted cooperatively: ``limit``, ``integrate``,
``simplify`` or an exact null space may run for minutes, or raise an
exception of any class from deep inside. Every sympy call a verdict depends
on goes through :func:`cas_call`, which turns both into a
:class:`~bearingcert.errors.CasFailure` whose ``reason`` a proof reports as
"not proven: <reason>" (an inconclusive verdict, never a traceback).

How the budget is enforced
--------------------------
* In the main thread on POSIX, ``signal.setitimer(ITIMER_REAL)`` arms a
  SIGALRM whose handler raises inside the sympy call. The previous handler
  and timer are restored afterwards (a timer that fell due meanwhile fires
  right after), and a nested call takes the smaller of its budget and its
  caller's remaining time.
* Elsewhere (a non-main thread, e.g. a Dask worker, or a main thread whose
  SIGALRM belongs to non-Python code) the call runs in a forked child
  (:func:`bearingcert.processes.fork_child`) whose pickled result the parent
  reads within the budget; the child is killed at the deadline.
* Where neither is possible (no ``setitimer``, no ``fork``: Windows, macOS
  threads), the call runs *without* a time limit; exceptions still become
  :class:`~bearingcert.errors.CasFailure`.

The budget is, in order: the ``budget`` argument, the innermost
:func:`cas_budget` context, the environment variable
``BEARINGCERT_CAS_BUDGET_S`` (read at each call), and
:data:`bearingcert.tolerances.CAS_BUDGET_S`.

Examples
--------
>>> import sympy as sp
>>> t = sp.Symbol("t")
>>> cas_call(sp.integrate, t, t, what="sympy.integrate")
t**2/2
>>> with cas_budget(2.0):
...     current_budget()
2.0
>>> try:
...     cas_call(lambda: 1 / 0, what="division")
... except CasFailure as err:
...     print(err.reason)
division raised ZeroDivisionError: division by zero
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
import pickle
import select
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from bearingcert.errors import CasFailure
from bearingcert.processes import can_fork, fork_child, wait_child
from bearingcert.tolerances import CAS_BUDGET_S, PROOF_SEARCH_TIME_S, PROOF_TIME_BUDGET_S
from bearingcert.formatting import seconds

__all__ = ["BUDGET_ENV", "PROOF_TIME_ENV", "CasFailure", "cas_budget", "cas_call",
           "search_clock", "search_clock_paused",
           "certificate_time_budget", "current_budget",
           "out_of_search_time", "search_time_budget", "search_time_left"]

#: Environment variable overriding :data:`~bearingcert.tolerances.CAS_BUDGET_S` (seconds).
BUDGET_ENV = "BEARINGCERT_CAS_BUDGET_S"
#: Environment variable overriding :data:`~bearingcert.tolerances.PROOF_TIME_BUDGET_S`.
PROOF_TIME_ENV = "BEARINGCERT_PROOF_TIME_BUDGET_S"

T = TypeVar("T")

_BUDGET: contextvars.ContextVar[float | None] = contextvars.ContextVar("cas_budget", default=None)

#: The least delay a timer is re-armed with (seconds) when it fell due during an inner call.
#: After the budget the timer fires again every _REARM_S until the call stops.
_REARM_S = 0.05

_MIN_DELAY_S = 1e-4


_DEADLINE: contextvars.ContextVar[float | None] = contextvars.ContextVar("proof_deadline",
                                                                          default=None)


def search_clock() -> float:
    """The clock of every search deadline: this thread's CPU time in seconds.

    Not the wall clock: a search given 20 s gets the same effort whether the machine is idle
    or three certificates share its two cores, so where a budget binds, and so what a
    certificate says, does not depend on the machine's load (CI once saw a wall-time budget
    stop the validated transient earlier in a loaded process). Work this thread waits for
    (a computer-algebra call run in a forked child) is not counted; each such call keeps its
    own wall-time limit (:func:`cas_call`).

    Returns
    -------
    float

    Examples
    --------
    >>> import time
    >>> t = search_clock(); time.sleep(0.05); search_clock() - t < 0.04
    True
    """
    return time.thread_time()


@contextlib.contextmanager
def search_time_budget(seconds: float | None = None) -> Iterator[float]:
    """Bound the effort (:func:`search_clock`) of the rigorous searches inside a ``with`` block.

    The deadline is ``now + seconds`` of this thread's CPU time (default
    :data:`bearingcert.tolerances.PROOF_SEARCH_TIME_S`), or the enclosing
    block's when that is earlier: an inner search never outlives its caller's
    budget. A search that reaches it stops as when its evaluation budget runs
    out (undecided, "not proven"; a sup only looser). A limit of effort, never
    of rigour.

    Parameters
    ----------
    seconds : float or None
        The budget (positive); None: ``PROOF_SEARCH_TIME_S``.

    Yields
    ------
    float
        The seconds left in force inside the block.

    Examples
    --------
    >>> with search_time_budget(30.0):
    ...     with search_time_budget(1000.0):
    ...         search_time_left() <= 30.0
    True
    >>> search_time_left()
    inf
    """
    budget = PROOF_SEARCH_TIME_S if seconds is None else float(seconds)
    if not budget > 0:
        raise ValueError(f"a search time budget must be positive, not {seconds!r}")
    mine = search_clock() + budget
    outer = _DEADLINE.get()
    token = _DEADLINE.set(mine if outer is None else min(outer, mine))
    try:
        yield search_time_left()
    finally:
        _DEADLINE.reset(token)


def search_time_left() -> float:
    """Seconds left before the innermost :func:`search_time_budget` deadline (``inf``: none).

    Returns
    -------
    float
    """
    deadline = _DEADLINE.get()
    return math.inf if deadline is None else max(0.0, deadline - search_clock())


@contextlib.contextmanager
def search_clock_paused() -> Iterator[None]:
    """Time spent inside the block is given back to the searches that follow it.

    Inside, the enclosing deadline still holds (a step with its own budget, the validated
    transient's :data:`bearingcert.tolerances.PREFIX_TIME_BUDGET_S`, keeps to the smaller of
    the two); after the block the deadline moves on by the time spent there, so the searches
    that follow get the same time whatever the block took: their (rigorous, only looser)
    results do not depend on how loaded the machine was.

    Yields
    ------
    None

    Examples
    --------
    >>> import time
    >>> with search_time_budget(30.0):
    ...     before = search_time_left()
    ...     with search_clock_paused():
    ...         inside = search_time_left() <= 30.0
    ...         time.sleep(0.05)
    ...     after = search_time_left()
    >>> inside, after > before - 0.04
    (True, True)
    """
    deadline = _DEADLINE.get()
    if deadline is None:
        yield
        return
    start = search_clock()
    try:
        yield
    finally:
        _DEADLINE.set(deadline + (search_clock() - start))


def out_of_search_time() -> bool:
    """True when the innermost :func:`search_time_budget` deadline has passed.

    Returns
    -------
    bool
    """
    deadline = _DEADLINE.get()
    return deadline is not None and search_clock() >= deadline


class _CasTimeout(BaseException):
    """Raised by the SIGALRM handler; a BaseException so sympy's ``except Exception`` misses it."""


def _on_alarm(signum: int, frame: object) -> None:  # noqa: ARG001 - signal handler signature
    raise _CasTimeout()


def current_budget() -> float:
    """The budget (seconds) a :func:`cas_call` without ``budget=`` gets here and now.

    Returns
    -------
    float
        Positive; ``math.inf`` means no limit.
    """
    value = _BUDGET.get()
    if value is not None:
        return value
    return _positive_env(BUDGET_ENV, CAS_BUDGET_S)


def _positive_env(name: str, default: float) -> float:
    """A positive number from the environment variable ``name``, else ``default``."""
    env = os.environ.get(name, "").strip()
    if env:
        try:
            parsed = float(env)
        except ValueError:
            parsed = float("nan")
        if parsed > 0:
            return parsed
    return float(default)


def certificate_time_budget() -> float:
    """Seconds all the rigorous searches of one certificate get together.

    :data:`~bearingcert.tolerances.PROOF_TIME_BUDGET_S`, or the environment variable
    :data:`PROOF_TIME_ENV` when it holds a positive number. A limit of effort: what
    runs out is "not proven", never certified.

    Returns
    -------
    float
    """
    return _positive_env(PROOF_TIME_ENV, PROOF_TIME_BUDGET_S)


@contextlib.contextmanager
def cas_budget(seconds: float | None) -> Iterator[float]:
    """Set the budget of every :func:`cas_call` inside the ``with`` block (a contextvar).

    Parameters
    ----------
    seconds : float or None
        Positive seconds (``math.inf``: no limit); None keeps the enclosing budget.

    Yields
    ------
    float
        The budget in force inside the block.

    Raises
    ------
    ValueError
        When ``seconds`` is not positive.
    """
    if seconds is None:
        yield current_budget()
        return
    seconds = float(seconds)
    if not seconds > 0:
        raise ValueError(f"a computer-algebra budget must be positive, not {seconds!r}")
    token = _BUDGET.set(seconds)
    try:
        yield seconds
    finally:
        _BUDGET.reset(token)


def _fmt(s: float) -> str:
    return seconds(s)


def _describe(what: str, err: BaseException) -> str:
    text = " ".join(str(err).split())
    if len(text) > 200:
        text = text[:197] + "..."
    return f"{what} raised {type(err).__name__}" + (f": {text}" if text else "")


def _can_alarm() -> bool:
    if not hasattr(signal, "setitimer") or not hasattr(signal, "SIGALRM"):
        return False
    if threading.current_thread() is not threading.main_thread():
        return False
    # a handler installed by non-Python code (getsignal -> None) cannot be restored
    return signal.getsignal(signal.SIGALRM) is not None


def _ignore_alarm(signum: int, frame: object) -> None:  # noqa: ARG001 - handler signature
    """A late re-fire of the timer while it is being disarmed: nothing to do."""


def _with_alarm(fn: Callable[..., T], args: tuple, kwargs: dict, what: str, budget: float) -> T:
    prev_handler = signal.signal(signal.SIGALRM, _on_alarm)
    prev_delay, prev_interval = signal.getitimer(signal.ITIMER_REAL)
    start = time.monotonic()
    delay = budget if prev_delay <= 0 else min(budget, prev_delay)
    timed_out = False
    try:
        try:
            # the timer re-fires every _REARM_S after the budget: an alarm that lands in code
            # with a bare ``except:`` (swallowed) is followed by the next one, never a hang
            signal.setitimer(signal.ITIMER_REAL, max(delay, _MIN_DELAY_S), _REARM_S)
            return fn(*args, **kwargs)
        except _CasTimeout:
            timed_out = True
        except CasFailure:
            raise
        except Exception as err:  # noqa: BLE001 - every sympy failure is a soft failure
            raise CasFailure(_describe(what, err)) from err
    except _CasTimeout:  # a re-fire that landed in the handlers above
        timed_out = True
    finally:
        # Disarm: stop the timer first, then swap the handlers. A re-fire can land on any
        # line here (a signal already delivered runs its handler at the next bytecode, even
        # inside signal.signal itself); it is caught and the disarm is done again, so no
        # _CasTimeout escapes and the timer never keeps firing after the call (issue 18's
        # fuzz found both).
        while True:
            try:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, _ignore_alarm)  # a late re-fire does nothing
                signal.signal(signal.SIGALRM, prev_handler)
                break
            except _CasTimeout:
                timed_out = True
        if prev_delay > 0:
            # the enclosing timer (an outer cas_call, pytest-timeout...) with its time spent
            left = prev_delay - (time.monotonic() - start)
            signal.setitimer(signal.ITIMER_REAL, max(left, _MIN_DELAY_S), prev_interval)
    assert timed_out
    spent = time.monotonic() - start
    if budget <= delay or spent >= budget:
        raise CasFailure(f"{what} timed out after {_fmt(budget)}")
    raise CasFailure(f"{what} stopped after {_fmt(spent)}: the enclosing time budget ran out")


def _in_child(fn: Callable[..., T], args: tuple, kwargs: dict, what: str, budget: float) -> T:
    read_fd, write_fd = os.pipe()

    def work() -> None:
        os.close(read_fd)
        try:
            payload = pickle.dumps(("ok", fn(*args, **kwargs)))
        except BaseException as err:  # noqa: BLE001 - reported to the parent
            payload = pickle.dumps(("error", _describe(what, err)))
        with os.fdopen(write_fd, "wb") as out:
            out.write(payload)

    pid = fork_child(work)
    os.close(write_fd)
    if pid is None:  # pragma: no cover - can_fork was checked
        os.close(read_fd)
        raise CasFailure(f"{what}: no child process could be started")
    start = time.monotonic()
    deadline = start + budget
    chunks: list[bytes] = []
    eof = False
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            ready, _, _ = select.select([read_fd], [], [], min(left, 1.0))
            if ready:
                chunk = os.read(read_fd, 1 << 20)
                if not chunk:
                    eof = True
                    break
                chunks.append(chunk)
    finally:
        os.close(read_fd)
    code = wait_child(pid, timeout=0.0 if not eof else max(1.0, deadline - time.monotonic()))
    if not eof:
        raise CasFailure(f"{what} timed out after {_fmt(budget)}")
    try:
        kind, value = pickle.loads(b"".join(chunks))
    except Exception as err:  # noqa: BLE001 - a child that died or sent garbage
        raise CasFailure(f"{what}: the child process failed (exit {code}): "
                         f"{type(err).__name__}") from err
    if kind != "ok":
        raise CasFailure(str(value))
    return value


def cas_call(fn: Callable[..., T], *args: Any, what: str, budget: float | None = None,
             within_search: bool = True) -> T:
    """``fn(*args)`` under a wall-time budget; a timeout or any exception is a CasFailure.

    Keyword arguments of ``fn`` are bound beforehand (``functools.partial``): a
    keyword given to ``cas_call`` itself is one of its own, so a misspelt one
    is a ``TypeError`` here, not a failure of ``fn`` reported as "not proven".

    Parameters
    ----------
    fn : callable
        The sympy call (or a function making several).
    *args
        Its positional arguments.
    what : str
        What is called, for the reason (``"sympy.limit"``).
    budget : float, optional
        Seconds; default :func:`current_budget`. ``math.inf`` runs without a limit.
    within_search : bool
        Keep to the deadline of the enclosing :func:`search_time_budget` as well
        (default). False only for a figure that is not a proof step (a value
        printed with a refutation), which then keeps to ``budget`` alone.

    Returns
    -------
    object
        What ``fn`` returned.

    Raises
    ------
    CasFailure
        On a timeout (``reason`` "sympy.limit timed out after 10 s") or any exception
        ("sympy.limit raised AttributeError: ..."); a CasFailure from a nested call passes
        unchanged. KeyboardInterrupt and SystemExit pass through.

    Notes
    -----
    Off the main thread the call runs in a forked child (its result must pickle); where
    neither a timer nor a fork is available it runs with no time limit.
    """
    kwargs: dict[str, Any] = {}
    seconds = current_budget() if budget is None else float(budget)
    if not seconds > 0:
        raise CasFailure(f"{what} was given no time (budget {seconds!r} s)")
    # inside a rigorous search, no longer than the search's own deadline
    left = search_time_left() if within_search else math.inf
    if left <= 0:
        raise CasFailure(f"{what} was not run: the search time budget ran out")
    seconds = min(seconds, left)
    if math.isinf(seconds):
        return _unbounded(fn, args, kwargs, what)
    if _can_alarm():
        return _with_alarm(fn, args, kwargs, what, seconds)
    if can_fork():
        return _in_child(fn, args, kwargs, what, seconds)
    return _unbounded(fn, args, kwargs, what)


def _unbounded(fn: Callable[..., T], args: tuple, kwargs: dict, what: str) -> T:
    try:
        return fn(*args, **kwargs)
    except CasFailure:
        raise
    except Exception as err:  # noqa: BLE001 - every sympy failure is a soft failure
        raise CasFailure(_describe(what, err)) from err

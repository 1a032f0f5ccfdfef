"""SIGINT and SIGTERM as :class:`~quadcosim.errors.Interrupted`, raised where it is safe.

The command line routes both signals to :class:`Interrupted` (:func:`install`, its first
statement; SIGTERM then behaves like Ctrl-C). Inside :func:`deferred` a signal only records
the request: the FMUs run Python in this
interpreter, and an exception raised by a signal handler in the middle of an FMU's code
would surface as that FMU's fmi2Fatal. The loop calls :func:`check` at each step boundary
and stops there, so an interruption is reported with the simulated time it reached and
every recorded row is kept. A second signal while one is recorded ends the process at once
(an FMU that never returns cannot hold it). Once the command is over, :func:`ignore` keeps a
late signal from turning the interpreter's clean-up into a traceback.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading

from .errors import Interrupted

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}
_pending: list[int] = []


def _raise(signum, frame) -> None:
    raise Interrupted(f"interrupted ({_NAMES[signum]})", signum)


def _record(signum, frame) -> None:
    if _pending:  # asked twice: the first request has not been reached, stop now
        os.write(2, f"quadcosim: error: interrupted again ({_NAMES[signum]}): stopped at "
                    f"once (partial results may lack their last rows and summary)\n".encode())
        os._exit(128 + signum)
    _pending.append(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _set(handler) -> None:
    if _main_thread():
        for signum in SIGNALS:
            signal.signal(signum, handler)


def install() -> None:
    """Route SIGINT and SIGTERM to :class:`Interrupted` (the command line does this once)."""
    _set(_raise)


def ignore() -> None:
    """Ignore SIGINT and SIGTERM (the command has ended; its exit code stands)."""
    _set(signal.SIG_IGN)


def pending() -> bool:
    """True if a signal arrived that no :func:`check` has raised yet."""
    return bool(_pending)


def check(time: float | None = None) -> None:
    """Raise :class:`Interrupted` if a signal arrived inside :func:`deferred`.

    Parameters
    ----------
    time : float, optional
        Simulated time reached (s), for the message.
    """
    if _pending:
        signum = _pending[0]
        _pending.clear()
        where = f" at t = {time:.6g} s" if time is not None else ""
        raise Interrupted(f"interrupted ({_NAMES[signum]}){where}", signum, time)


@contextlib.contextmanager
def deferred():
    """Within the block, SIGINT/SIGTERM wait for :func:`check` instead of raising at once.

    Only in the main thread (where Python runs signal handlers); the previous handlers are
    restored on exit, and a request still pending then is left for the next :func:`check`.
    """
    if not _main_thread():
        yield
        return
    previous = {signum: signal.signal(signum, _record) for signum in SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


__all__ = ["SIGNALS", "check", "deferred", "ignore", "install", "pending"]

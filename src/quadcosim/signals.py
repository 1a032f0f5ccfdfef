"""SIGINT and SIGTERM as :class:`~quadcosim.errors.Interrupted`, raised where it is safe.

The command line routes both signals to :class:`Interrupted` (:func:`install`, its first
statement; SIGTERM then behaves like Ctrl-C); before it, from the script's first statement,
they are recorded (:func:`record_until_installed`). Inside :func:`deferred` a signal only
records the request: the FMUs run Python in this interpreter, and an exception raised by a
signal handler in the middle of an FMU's code would surface as that FMU's fmi2Fatal. The
loop calls :func:`check` at each step boundary and stops there, so an interruption is
reported with the simulated time it reached and every recorded row is kept. A second signal
while one is recorded ends the process at once (an FMU that never returns cannot hold it).
:func:`held` holds them over a step that must not be cut in half (a Dask cluster's start or
shut-down) and raises once it is over; :func:`interruption` finds the signal behind an
exception a library made of it. Once the command is over, :func:`ignore` keeps a late signal
from turning the interpreter's clean-up into a traceback.

A handler's exception can also land where Python cannot raise it: a weakref callback (the
import system's module locks have one), a ``__del__``, a thread's clean-up. Python prints
"Exception ignored in ..." and goes on, and the command would finish as if never asked to
stop. :func:`install` therefore also sets :data:`sys.unraisablehook` to send such a
swallowed :class:`Interrupted`'s signal again, so that it is raised at the next place that
can raise it.
"""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import sys
import threading

from .errors import Interrupted

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}
_pending: list[int] = []
_other_unraisable = [sys.unraisablehook]  # the hook :func:`_redeliver` hands the rest to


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


def _redeliver(unraisable) -> None:
    """:data:`sys.unraisablehook`: an :class:`Interrupted` that could not be raised where the
    signal's handler ran is not lost but sent again; anything else goes to the hook before.
    """
    exc = unraisable.exc_value
    if isinstance(exc, Interrupted) and exc.signal_number in _NAMES:
        # As if the signal came again, from a thread of its own: its handler then runs in
        # the main thread at a bytecode boundary after this hook and the code that called
        # it have returned. (Tripping it from here, by any call, would run it at once,
        # inside this hook, where it would be swallowed again.)
        _thread.start_new_thread(_thread.interrupt_main, (exc.signal_number,))
        return
    _other_unraisable[0](unraisable)


def record_until_installed() -> None:
    """Until :func:`install`, SIGINT and SIGTERM only record the request.

    The ``quadcosim`` script's first statement (``quadcosim.__main__``): the command line's
    modules take a tenth of a second to import before :func:`install` runs, and a signal
    then would end the process in a ``KeyboardInterrupt`` traceback from the middle of an
    import (SIGTERM: with no line at all). Recorded, it is raised by :func:`install`, where
    the command line reports it as any interruption.
    """
    _set(_record)


def install() -> None:
    """Route SIGINT and SIGTERM to :class:`Interrupted` (the command line does this once).

    A signal recorded since :func:`record_until_installed` is raised here. Also sets
    :data:`sys.unraisablehook` (see the module's notes): an interruption raised in a weakref
    callback or a finaliser is sent again instead of printed and forgotten.
    """
    _set(_raise)
    if sys.unraisablehook is not _redeliver:
        _other_unraisable[0] = sys.unraisablehook
        sys.unraisablehook = _redeliver
    check()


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


@contextlib.contextmanager
def held():
    """Within the block, SIGINT/SIGTERM wait; at its end a signal that came is raised.

    :func:`deferred` followed by :func:`check`, also when the block raised (the
    :class:`Interrupted` then replaces its exception: the user asked to stop), so no request
    is left pending for a later, unrelated :func:`check`. For steps that must happen whole:
    a thread that another thread waits on (Dask's ``sync``) goes on after an exception
    raised in the waiting one, so a signal raised there would leave the step running behind
    the command's back.
    """
    try:
        with deferred():
            yield
    finally:
        check()


def interruption(exc: BaseException) -> Interrupted | None:
    """The :class:`Interrupted` behind ``exc``, if it was raised from or while handling one.

    Some libraries turn any exception into one of their own: pybind11's module
    initialisation makes a signal's :class:`Interrupted` raised in it an
    ``ImportError("initialization failed")`` whose cause is the interruption. The command
    line reports such an exception as the interruption it is (exit 130/143), not as a bug.

    Parameters
    ----------
    exc : BaseException
        An exception that reached the command line.

    Returns
    -------
    Interrupted or None
        The first one in the chain of causes and contexts of ``exc`` (``exc`` itself
        included); None if there is none.
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Interrupted):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ if exc.__cause__ is not None else exc.__context__
    return None


__all__ = ["SIGNALS", "check", "deferred", "held", "ignore", "install", "interruption",
           "pending", "record_until_installed"]

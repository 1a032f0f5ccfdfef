"""The one error hierarchy of quadcosim, with the exit code the command line gives each kind.

==================  =========  ===========================================================
class               exit code  meaning
==================  =========  ===========================================================
``UserError``       2          bad input: a file, field, value or argument that is not what
                               was expected (the message names it, on one line)
``SimulationError`` 3          a run that fails: an FMU returned fmi2Discard/Error/Fatal, the
                               co-simulation diverged (non-finite values), a campaign lost
                               its workers
``Interrupted``     130 / 143  stopped by SIGINT (Ctrl-C) / SIGTERM
==================  =========  ===========================================================

``Interrupted`` derives from ``BaseException`` (as KeyboardInterrupt does), the others from
``QuadcosimError``.
``quadcosim.models.parameters.ParameterError`` (a parameter out of its range, raised by the
FMI-free models, which import nothing from here) is bad input too: exit code 2.
Anything else is a bug: the command line prints one line and the path of a log file with the
full traceback, exit code 1. See ``docs/reliability.md``.
"""

from __future__ import annotations

import signal


class QuadcosimError(Exception):
    """Root of quadcosim's errors; ``exit_code`` is what the command line returns."""

    exit_code = 1


class UserError(QuadcosimError):
    """Bad input from the user: a file, field or value that is not what was expected.

    The message is a single line that names the file and the line or field, e.g.
    ``scenarios/paper.toml:28: instances.plant.parameters.Ixx: expected a number, got 'abc'``.
    """

    exit_code = 2


class SimulationError(QuadcosimError):
    """A run that failed: an FMU error, a divergence, a lost campaign.

    Parameters
    ----------
    message : str
        One line: what failed, where and when.
    instance, function, status, time, log
        As the attributes.

    Attributes
    ----------
    instance : str or None
        The FMU instance that failed.
    function : str or None
        The FMI function that failed (``fmi2DoStep`` …).
    status : str or None
        Its status (``fmi2Error`` …).
    time : float or None
        Simulated time of the failure (s).
    log : tuple of str
        The FMU's last log messages.
    result : object or None
        What was computed before the failure (a partial ``RunResult``), set by the execution.
    """

    exit_code = 3

    def __init__(self, message: str, *, instance: str | None = None,
                 function: str | None = None, status: str | None = None,
                 time: float | None = None, log: tuple[str, ...] = ()):
        super().__init__(message)
        self.instance, self.function, self.status = instance, function, status
        self.time, self.log = time, tuple(log)
        self.result = None


class Interrupted(BaseException):
    """The command was stopped by a signal (SIGINT or SIGTERM) at a step boundary.

    Like KeyboardInterrupt it is not an ``Exception``: the code that turns any exception
    of a library into a one-line error (an unreadable FMU, a failed sample) lets it through.

    Parameters
    ----------
    message : str
        One line.
    signal_number, time
        As the attributes.

    Attributes
    ----------
    signal_number : int
        ``signal.SIGINT`` or ``signal.SIGTERM``.
    time : float or None
        Simulated time reached (s), when a run was interrupted.
    result : object or None
        What was computed before the interruption (a partial ``RunResult``).
    """

    def __init__(self, message: str, signal_number: int = signal.SIGINT,
                 time: float | None = None):
        super().__init__(message)
        self.signal_number, self.time = signal_number, time
        self.result = None

    @property
    def exit_code(self) -> int:
        """The command's exit code, the shell's convention 128 + the signal number (130 for
        SIGINT, 143 for SIGTERM)."""
        return 128 + int(self.signal_number)


def exception_line(exc: BaseException) -> str:
    """``"TypeName: message"`` of an unexpected exception on one line (whitespace runs
    collapsed): how a failure that is not one of ours is recorded as data.

    Parameters
    ----------
    exc : BaseException
    """
    return " ".join(f"{type(exc).__name__}: {exc}".split())


__all__ = ["Interrupted", "QuadcosimError", "SimulationError", "UserError", "exception_line"]

"""The ``quadcosim`` command line: one sub-command per job, each with ``--help``.

Each sub-command lives beside the code it drives (a module with ``add_arguments(parser)`` and
``main(args) -> int`` that imports its heavy dependencies inside ``main``), so that
``quadcosim --help`` imports neither numpy nor FMPy. Every failure ends in one line on stderr
and an exit code (quadcosim.errors): bad input 2, a failed run 3, SIGINT 130, SIGTERM 143;
an unexpected exception (a bug) 1, with the full traceback in a log file whose path the line
gives. Warnings are one line each too. A closed stdout (the output piped into ``head``) ends
the command quietly with 141, as a shell's own tools do.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

from . import __version__, signals
from .errors import Interrupted, QuadcosimError

# name -> (module, one-line help)
SUBCOMMANDS = {
    "build": ("quadcosim.fmus.cli", "build the project's FMUs into build/fmus/"),
    "validate": ("quadcosim.fmus.validate_cli",
                 "check FMUs (FMPy's checks plus ours; runs their code unless --no-run)"),
    "run": ("quadcosim.paper.cli", "co-simulate a scenario through its FMUs"),
    "inprocess": ("quadcosim.paper.inprocess",
                  "run scenarios in-process (no FMI), the reference of the co-simulation"),
    "report": ("quadcosim.analysis.cli", "write the linear stability report of a scenario"),
    "sweep": ("quadcosim.campaigns.cli", "run a robustness campaign on Dask"),
    "export-ssp": ("quadcosim.paper.ssp_cli", "export a scenario as an SSP archive"),
    "scenarios": ("quadcosim.paper.scenarios_cli",
                  "list the packaged scenarios and campaigns"),
    "init": ("quadcosim.paper.init_cli",
             "copy the packaged scenarios into a folder for editing"),
    "completion": ("quadcosim.completion",
                   "print the shell completion script (bash): source <(quadcosim completion "
                   "bash)"),
}


#: Exit code when stdout's reader went away (128 + SIGPIPE, as a shell reports it).
BROKEN_PIPE = 141
#: Longest message line; a longer one (a long value quoted back) loses its middle.
MAX_LINE = 500


def one_line(text: str) -> str:
    """``text`` on one line of at most :data:`MAX_LINE` characters."""
    text = " ".join(str(text).split())
    if len(text) <= MAX_LINE:
        return text
    half = (MAX_LINE - 3) // 2
    return f"{text[:half]} … {text[-half:]}"


class OneLineParser(argparse.ArgumentParser):
    """Argument errors as one line (``quadcosim run: error: …``), exit code 2; the usage
    stays in ``--help``."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


#: reStructuredText inline markup of the docstrings: ``literal``, :role:`target`, *emphasis*
_MARKUP = re.compile(r"``(.+?)``|:[a-z:]+:`~?(.+?)`|(?<![\w*])\*(\S.*?)\*(?![\w*])")


def plain_text(text: str) -> str:
    """``text`` without its reStructuredText inline markup, for a terminal (``--help``).

    Parameters
    ----------
    text : str
        A docstring's paragraph.
    """
    return _MARKUP.sub(lambda m: next(g for g in m.groups() if g is not None), text)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="quadcosim", description=plain_text(__doc__.splitlines()[0]))
    parser.add_argument("--version", action="version", version=f"quadcosim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text,
                           description=plain_text(module.__doc__.split("\n\n")[0])
                           if module.__doc__ else help_text)
        module.add_arguments(p)
        p.set_defaults(_main=module.main)
    return parser


def _crash_log(command: str, argv: list[str]) -> str:
    """Write the command and the current exception's traceback to a log file; where it is
    (or why it could not be written: a full disk must not turn into a second traceback)."""
    folder = Path(tempfile.gettempdir()) / "quadcosim-logs"
    path = folder / f"{command}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
    try:
        folder.mkdir(exist_ok=True)
        path.write_text(f"quadcosim {' '.join(argv)}\n\n{traceback.format_exc()}",
                        encoding="utf-8", errors="backslashreplace")
    except OSError as exc:
        return f"not saved: {path}: {exc.strerror or exc}"
    return f"in {path}"


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit code (never raises, but SystemExit from argparse)."""
    given = sys.argv[1:] if argv is None else list(argv)
    command = f"quadcosim {given[0]}" if given and given[0] in SUBCOMMANDS else "quadcosim"

    def one_line_warning(message, category, filename, lineno, file=None, line=None):
        print(f"{command}: warning: {one_line(message)}", file=sys.stderr)

    try:
        signals.install()  # first, inside the try: a signal from here on is one line
        args = build_parser().parse_args(argv)
        command = f"quadcosim {args.command}"
        warnings.showwarning = one_line_warning
        return int(args._main(args) or 0)
    except (Interrupted, QuadcosimError) as exc:
        print(f"{command}: error: {one_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:  # a SIGINT outside quadcosim's handler (not the main thread)
        print(f"{command}: error: interrupted (SIGINT)", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout has gone (``quadcosim scenarios | head``): nothing to report;
        # stdout to /dev/null, so that the interpreter's final flush does not fail again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return BROKEN_PIPE
    except Exception as exc:
        from .models.parameters import ParameterError

        if isinstance(exc, ParameterError):  # bad input detected by the FMI-free models
            print(f"{command}: error: {one_line(exc)}", file=sys.stderr)
            return 2
        # a bug: one line, and the traceback where it can be read
        log = _crash_log(command.rpartition(" ")[2], given)
        print(f"{command}: internal error: {one_line(f'{type(exc).__name__}: {exc}')} "
              f"(traceback {log})", file=sys.stderr)
        return 1


def console_main() -> None:
    """Run the command line and exit with its code: the ``quadcosim`` script and ``python -m
    quadcosim`` (through ``quadcosim.__main__.main``, which records a signal that comes while
    this module and the commands' modules are imported).

    Once the command is over, SIGINT and SIGTERM are ignored: its files are written and its
    exit code decided, and a late signal must not end the interpreter's clean-up in a
    traceback. After an FMU returned fmi2Fatal the process ends at once (files written,
    streams flushed) instead of through the interpreter's clean-up, which a failed pythonfmu
    FMU can crash; see ``quadcosim.orchestrator.slave.FATAL_IN_PROCESS``.
    """
    try:
        code = main()
    except Interrupted as exc:  # a second signal while the first one was being reported
        code = exc.exit_code
    signals.ignore()
    slave = sys.modules.get("quadcosim.orchestrator.slave")
    if slave is not None and slave.FATAL_IN_PROCESS:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    console_main()

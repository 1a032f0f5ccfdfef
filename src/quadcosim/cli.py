"""The ``quadcosim`` command line: one sub-command per job, each with ``--help``.

Each sub-command lives beside the code it drives (``quadcosim.<package>.cli`` modules with
``add_arguments(parser)`` and ``main(args) -> int``) and is imported only when it is used, so
that ``quadcosim --help`` is fast and one broken optional dependency does not take down the
others. Bad input (:class:`UserError`, :class:`ParameterError`) becomes one line on stderr and
exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from .errors import UserError

# name -> (module, one-line help)
SUBCOMMANDS = {
    "inprocess": ("quadcosim.inprocess",
                  "run the paper's scenario in-process (no FMI) and print the tracking table"),
    "build": ("quadcosim.fmus.cli", "build the three FMUs into build/fmus/"),
    "validate": ("quadcosim.fmus.validate_cli", "validate FMUs (FMPy's checks plus ours)"),
    "run": ("quadcosim.orchestrator.cli", "co-simulate a scenario through the FMUs"),
    "report": ("quadcosim.analysis.cli", "write the linear stability report"),
    "sweep": ("quadcosim.campaigns.cli", "run a robustness campaign on Dask"),
    "export-ssp": ("quadcosim.interop.cli", "export a scenario as an SSP archive"),
}


def _load(module_name: str):
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            return None  # sub-command not built yet
        raise


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadcosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        module = _load(module_name)
        if module is None:
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_main=module.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .models.parameters import ParameterError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._main(args) or 0)
    except (UserError, ParameterError) as exc:
        print(f"quadcosim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"quadcosim {args.command}: interrupted", file=sys.stderr)
        return 130


def console_main() -> None:
    """Entry point of the ``quadcosim`` script and ``python -m quadcosim``.

    After an FMU returned fmi2Fatal the process ends at once (files written, streams
    flushed) instead of through the interpreter's clean-up, which a failed pythonfmu FMU can
    crash; see ``quadcosim.orchestrator.slave.FATAL_IN_PROCESS``.
    """
    code = main()
    slave = sys.modules.get("quadcosim.orchestrator.slave")
    if slave is not None and slave.FATAL_IN_PROCESS:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    console_main()

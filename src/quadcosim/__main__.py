"""The ``quadcosim`` script and ``python -m quadcosim``: :func:`main`."""

from . import signals


def main() -> None:
    """Run the command line (``quadcosim.cli.console_main``), a signal that comes while its
    modules are imported recorded and reported like any interruption (exit 130/143 and one
    line), not a traceback."""
    signals.record_until_installed()
    from .cli import console_main

    console_main()


if __name__ == "__main__":
    main()

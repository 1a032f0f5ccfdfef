"""``quadcosim completion bash``: print the shell completion script of the command line.

Load it into the current shell with ``source <(quadcosim completion bash)`` (a line of
``~/.bashrc`` for every new one; docs/cli.md). It completes the
commands, each command's options, the values of options with a fixed set of them
(``--fmus``, ``--algorithm`` …), folders and files where an option or argument takes one, and
the names of the scenarios and campaigns (``quadcosim run en`` → ``enhanced``), which it asks
``quadcosim scenarios --names`` for on each completion, so that they are those of the
working folder.

The script is generated from the argument parser of ``quadcosim`` itself
(:func:`quadcosim.cli.build_parser`), so a new command or option is completed without an edit
here; only a new kind of positional argument needs a line in :data:`POSITIONALS`.
"""

from __future__ import annotations

import argparse

#: The shells a script is written for.
SHELLS = ("bash",)

#: What a command's positional argument (by its ``dest``) is completed with: a kind of name
#: that ``quadcosim scenarios --names`` prints and globs of the files offered, or only folders.
POSITIONALS = {
    "scenario": ("scenario", ("*.toml", "*.ssp")),   # run, export-ssp
    "scenarios": ("scenario", ("*.toml", "*.ssp")),  # inprocess, report
    "campaign": ("campaign", ("*.toml",)),           # sweep
    "fmus": (None, ("*.fmu",)),                      # validate
    "folder": (None, ()),                            # init: a folder
    "shell": (None, None),                           # completion: its choices
}
#: Metavars of options whose value is a folder, and of those whose value is a file (with
#: the glob offered).
FOLDER_METAVARS = {"DIR"}
FILE_METAVARS = {"FILE": "*", "PEM": "*", "FILE.ssp": "*.ssp", "JSON": "*.json",
                 "FMU": "*.fmu"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("shell", choices=SHELLS,
                        help="the shell (bash; zsh and fish have no script yet)")


def main(args: argparse.Namespace) -> int:
    from .cli import build_parser

    print(bash_script(build_parser()), end="")
    return 0


def _words(words) -> str:
    return " ".join(words)


def _value_completion(action: argparse.Action) -> str:
    """The bash that completes the value of an option (after ``$prev``), '' for free text."""
    if action.choices:
        return f'_quadcosim_words "{_words(action.choices)}"'
    metavar = action.metavar if isinstance(action.metavar, str) else None
    if metavar in FOLDER_METAVARS:
        return "_quadcosim_paths"
    if metavar in FILE_METAVARS:
        return f"_quadcosim_paths '{FILE_METAVARS[metavar]}'"
    if action.type is not None and getattr(action.type, "__name__", "") == "Path":
        return "_quadcosim_paths '*.toml'" if action.dest == "scenario" else \
            "_quadcosim_paths '*'"
    return ":"  # a number, an assignment, an address: nothing to offer


def _positional_completion(action: argparse.Action, command: str) -> str:
    if action.dest not in POSITIONALS:
        raise ValueError(f"quadcosim {command}: positional argument {action.dest!r} has no "
                         f"completion rule (quadcosim.completion.POSITIONALS)")
    kind, globs = POSITIONALS[action.dest]
    if globs is None:
        return f'_quadcosim_words "{_words(action.choices or ())}"'
    steps = [f"_quadcosim_names {kind}"] if kind else []
    steps.append("_quadcosim_paths" + "".join(f" '{g}'" for g in globs))
    return "; ".join(steps)


def _command_case(name: str, parser: argparse.ArgumentParser) -> str:
    """The ``case`` branch of one command: the value of the option before the word, else
    the command's options (a word starting with ``-``), else its positional arguments."""
    options, values, positionals = [], [], []
    for action in parser._actions:
        if action.help == argparse.SUPPRESS:
            continue
        if not action.option_strings:
            positionals.append(_positional_completion(action, name))
            continue
        options += action.option_strings
        if action.nargs != 0:
            values.append(f"                {'|'.join(action.option_strings)}) "
                          f"{_value_completion(action)} ;;")
    otherwise = f'_quadcosim_words "{_words(options)}"'
    if positionals:
        otherwise = (f"if [[ $cur == -* ]]; then {otherwise}\n"
                     f"                    else {'; '.join(dict.fromkeys(positionals))}; fi")
    else:
        otherwise = f"[[ $cur == -* ]] && {otherwise}"
    return "\n".join([f"        {name})", "            case $prev in", *values,
                      f"                *) {otherwise} ;;", "            esac ;;"])


def bash_script(parser: argparse.ArgumentParser) -> str:
    """The bash completion script of ``parser`` (the ``quadcosim`` command's).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        :func:`quadcosim.cli.build_parser`'s: its sub-commands, their options and
        arguments.

    Returns
    -------
    str
        A script that defines ``_quadcosim`` and registers it (``complete -F``).
    """
    from . import __version__

    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    top = [s for a in parser._actions for s in a.option_strings]
    cases = "\n".join(_command_case(name, p) for name, p in sub.choices.items())
    return f'''# bash completion of quadcosim {__version__}: source <(quadcosim completion bash)
# (generated from the command's own parser by quadcosim.completion; docs/cli.md)

_quadcosim_words() {{  # the words of $1 that start with the word being completed
    local IFS=$' \\t\\n'
    COMPREPLY+=($(compgen -W "$1" -- "$cur"))
}}

_quadcosim_names() {{  # the names of the scenarios (campaigns) of this folder and packaged
    local names
    names=$("${{COMP_WORDS[0]}}" scenarios --names "$1" 2>/dev/null) || return 0
    _quadcosim_words "$names"
}}

_quadcosim_paths() {{  # folders, and the files matching the globs given ($1 …)
    local IFS=$'\\n' glob
    COMPREPLY+=($(compgen -d -S / -- "$cur"))
    for glob in "$@"; do
        COMPREPLY+=($(compgen -f -X "!$glob" -- "$cur" | while read -r f; do
            [[ -d $f ]] || printf '%s\\n' "$f"; done))
    done
}}

_quadcosim() {{
    local cur=${{COMP_WORDS[COMP_CWORD]}} prev=${{COMP_WORDS[COMP_CWORD-1]}} command= i
    COMPREPLY=()
    for ((i = 1; i < COMP_CWORD; i++)); do
        if [[ ${{COMP_WORDS[i]}} != -* ]]; then command=${{COMP_WORDS[i]}}; break; fi
    done
    case $command in
        "")
            if [[ $cur == -* ]]; then _quadcosim_words "{_words(top)}"
            else _quadcosim_words "{_words(sub.choices)}"; fi ;;
{cases}
    esac
    # a folder alone: no space after its slash, so that its files come next
    if [[ ${{#COMPREPLY[@]}} -eq 1 && ${{COMPREPLY[0]}} == */ ]]; then
        compopt -o nospace 2>/dev/null
    fi
    return 0
}}

complete -F _quadcosim quadcosim
'''

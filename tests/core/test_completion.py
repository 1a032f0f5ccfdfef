"""Shell completion (``quadcosim completion bash``), in a real bash.

The generated script is sourced into ``bash --norc --noprofile`` (no bash-completion
package needed) and its completion function asked what a TAB would offer, as bash asks it
(COMP_WORDS, COMP_CWORD → COMPREPLY): the commands, each command's options — all of them,
read from the command's own parser —, the values of options with choices, folders and files,
and the names of the packaged scenarios and campaigns. One test types TAB into an
interactive bash on a pseudo-terminal and reads back the completed line. bash is required:
without it these tests fail (they are not skipped).
"""

from __future__ import annotations

import argparse
import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadcosim.cli import SUBCOMMANDS, build_parser, main
from quadcosim.paper.catalogue import find
from quadcosim.paper.scenarios_cli import names

BIN = Path(sys.executable).parent  # the virtual environment's, where quadcosim is


@pytest.fixture(scope="module")
def script(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("completion") / "quadcosim.bash"
    with open(path, "w", encoding="utf-8") as out:
        done = subprocess.run([BIN / "quadcosim", "completion", "bash"], stdout=out,
                              stderr=subprocess.PIPE, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return path


@pytest.fixture
def folder(tmp_path) -> Path:
    """A working folder with a subfolder, a scenario file and another file."""
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "mine.toml").write_text("", encoding="utf-8")
    (tmp_path / "short.toml").write_text("", encoding="utf-8")
    (tmp_path / "notes.txt").write_text("", encoding="utf-8")
    return tmp_path


def environment(home: Path) -> dict[str, str]:
    return {"PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '/usr/bin:/bin')}",
            "HOME": str(home), "INPUTRC": "/dev/null", "TERM": "dumb", "LANG": "C.UTF-8"}


def complete(script: Path, folder: Path, lines: list[str]) -> list[list[str]]:
    """What ``_quadcosim`` offers for each command line (completing its last word; a line
    ending in a space completes an empty word), in one bash."""
    program = [f"source {script}",
               "complete -p quadcosim",
               'ask() { COMP_WORDS=("$@"); COMP_CWORD=$(( $# - 1 )); COMP_LINE="$*"; '
               'COMP_POINT=${#COMP_LINE}; COMPREPLY=(); '
               '_quadcosim quadcosim "${COMP_WORDS[COMP_CWORD]}" '
               '"${COMP_WORDS[COMP_CWORD-1]}"; '
               'printf "%s\\n" "${#COMPREPLY[@]}" "${COMPREPLY[@]}"; }']
    for line in lines:
        words = line.split(" ")
        program.append("ask " + " ".join(f"'{w}'" for w in words))
    done = subprocess.run(["bash", "--norc", "--noprofile", "-c", "\n".join(program)],
                          capture_output=True, text=True, cwd=folder, timeout=300,
                          env=environment(folder))
    assert done.returncode == 0 and done.stderr == "", done.stderr
    output = done.stdout.splitlines()
    assert output[0] == "complete -F _quadcosim quadcosim"
    replies, at = [], 1
    for _ in lines:
        count = int(output[at])
        replies.append(output[at + 1:at + 1 + count])
        at += 1 + count
    assert at == len(output)
    return replies


def test_words_values_folders_and_names(script, folder):
    scenarios, campaigns = names("scenario"), names("campaign")
    cases = {
        "quadcosim r": {"report", "run"},
        "quadcosim run en": {"enhanced"},
        "quadcosim ": set(SUBCOMMANDS),
        "quadcosim --ve": {"--version"},
        "quadcosim run --fm": {"--fmus"},
        "quadcosim run --fmus n": {"native", "native-fmi3"},
        "quadcosim run --algorithm ": {"gauss-seidel", "jacobi"},
        "quadcosim report --format ": {"md", "html"},
        "quadcosim sweep paper-in": {"paper-inertia"},
        "quadcosim sweep campaigns/": {"campaigns/enhanced-figure-eight",
                                       "campaigns/paper-inertia", "campaigns/paper-robustness"},
        "quadcosim run tracking/circle": {"tracking/circle-enhanced", "tracking/circle-paper"},
        "quadcosim run ": set(scenarios) | {"runs/", "short.toml"},  # not notes.txt
        "quadcosim sweep ": set(campaigns) | {"runs/", "short.toml"},
        "quadcosim run runs/": {"runs/mine.toml"},
        "quadcosim run --out ": {"runs/"},
        "quadcosim init ": {"runs/"},
        "quadcosim run --set ": set(),  # free text: nothing offered
        "quadcosim sweep --samples ": set(),
        "quadcosim completion ": {"bash"},
        "quadcosim export-ssp paper -o ": {"runs/"},
    }
    replies = complete(script, folder, list(cases))
    for (line, expected), reply in zip(cases.items(), replies):
        assert len(reply) == len(set(reply)), (line, reply)
        assert set(reply) == expected, line


def test_every_option_of_every_command(script, folder):
    """``quadcosim COMMAND -`` offers exactly the options of the command's parser (those
    shown in its --help), so a new option is completed as soon as it exists."""
    sub = next(a for a in build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    expected = {name: {s for a in parser._actions if a.help != argparse.SUPPRESS
                       for s in a.option_strings}
                for name, parser in sub.choices.items()}
    assert set(expected) == set(SUBCOMMANDS)
    replies = complete(script, folder, [f"quadcosim {name} -" for name in expected])
    for (name, options), reply in zip(expected.items(), replies):
        assert set(reply) == options, name
    assert "--fmus" not in expected["inprocess"]  # hidden (refused with a reason): not offered


@pytest.mark.parametrize("kind", ["scenario", "campaign"])
def test_every_name_offered_is_one_the_commands_take(kind, capsys):
    assert main(["scenarios", "--names", kind]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == names(kind) and len(printed) == len(set(printed))
    for name in printed:
        path = find(name, kind=kind)
        assert path.is_file(), name
    if kind == "scenario":
        assert {"paper", "enhanced", "tracking/circle-paper", "circle-paper"} <= set(printed)
    else:
        assert {"campaigns/paper-inertia", "paper-inertia"} <= set(printed)


def test_tab_in_an_interactive_bash(script, folder):
    """A real TAB: ``quadcosim run en`` becomes ``quadcosim run enhanced``; ``quadcosim r``
    and a second TAB list ``report`` and ``run``."""
    env = {**environment(folder), "PS1": "READY> "}
    master, slave = pty.openpty()
    shell = subprocess.Popen(["bash", "--norc", "--noprofile", "-i"], stdin=slave,
                             stdout=slave, stderr=slave, cwd=folder, env=env,
                             start_new_session=True)
    os.close(slave)
    seen = b""

    def until(marker: bytes, timeout: float = 60.0) -> bytes:
        nonlocal seen
        end = time.monotonic() + timeout
        while marker not in seen and time.monotonic() < end:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    seen += os.read(master, 65536)
                except OSError:
                    break
        assert marker in seen, seen.decode(errors="replace")
        part, _, seen = seen.partition(marker)
        return part

    try:
        until(b"READY> ")
        os.write(master, f"source {script}\n".encode())
        until(b"READY> ")
        # TAB completes the word; Ctrl-A, 'echo "<"', Ctrl-E, '">"' and Enter print the line
        os.write(master, b"quadcosim run en\t")
        until(b"enhanced ")
        os.write(master, b'\x01echo "<"\x05">"\n')
        until(b"<quadcosim run enhanced >\r\n")
        until(b"READY> ")  # typed before the prompt, the keys would be echoed, not read
        os.write(master, b"quadcosim r\t\t")
        listing = until(b"READY> ")  # the bell, the listing, the prompt and the line again
        assert listing.replace(b"\x07", b"").split() == [b"quadcosim", b"r", b"report",
                                                         b"run"], listing
        os.write(master, b"\x15exit\n")  # Ctrl-U: the line cleared
        assert shell.wait(timeout=60) == 0
    finally:
        if shell.poll() is None:
            shell.kill()
            shell.wait()
        os.close(master)

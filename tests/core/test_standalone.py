"""The repository stands alone: no tracked text file refers to a design-notes file
(``DESIGN.md``) that the repository does not contain, or to a ``shared/`` guidance folder
outside it (``../shared``, ``/work/shared/…``). What a maintainer needs is in docs/; a
reference to a file a fresh clone lacks is a dead end.

Text files are the tracked files (``git ls-files``) that decode as UTF-8 and hold no NUL
byte; this file itself names the patterns and is not searched.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
THIS_FILE = Path(__file__).resolve().relative_to(REPO).as_posix()
DESIGN_NOTES = re.compile(r"\bDESIGN\.md\b", re.IGNORECASE)
SHARED_FOLDER = re.compile(r"\.\./shared\b|(?<![\w.-])shared/")


def _tracked_files() -> list[str]:
    # a missing git or a folder that is not a clone fails the test (check=True), never skips
    listing = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, check=True,
                             capture_output=True).stdout.decode("utf-8")
    return [name for name in listing.split("\0") if name]


def _text(name: str) -> str | None:
    """The file's text, or None for a binary file (or one removed from the work tree)."""
    try:
        data = (REPO / name).read_bytes()
    except FileNotFoundError:
        return None
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _references(files: list[str]) -> dict[str, list[str]]:
    """File → ``line N: text`` of each reference to missing design notes or shared/."""
    has_design_notes = any(Path(name).name == "DESIGN.md" for name in files)
    found: dict[str, list[str]] = {}
    for name in files:
        text = _text(name) if name != THIS_FILE else None
        if text is None:
            continue
        for number, line in enumerate(text.splitlines(), start=1):
            if SHARED_FOLDER.search(line) or (DESIGN_NOTES.search(line)
                                              and not has_design_notes):
                found.setdefault(name, []).append(f"line {number}: {line.strip()}")
    return found


def test_patterns_find_what_they_are_meant_to():
    # guard against a regex that silently matches nothing
    for line in ("(DESIGN.md §2)", "see ../shared", "/work/shared/paper/x.txt",
                 "shared/DESIGN.md"):
        assert SHARED_FOLDER.search(line) or DESIGN_NOTES.search(line), line
    for line in ("the shared library", "/usr/share/doc", "unshared/x", "design notes"):
        assert not (SHARED_FOLDER.search(line) or DESIGN_NOTES.search(line)), line


def test_no_reference_outside_the_repository():
    files = _tracked_files()
    assert len(files) > 50 and "pyproject.toml" in files  # the listing is the repository's
    found = _references(files)
    assert not found, "\n".join(f"{name}: {line}" for name, lines in found.items()
                                for line in lines)

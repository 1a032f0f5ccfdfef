"""The packaged scenarios and campaigns: found by name, listed, copied out for editing.

The files of ``scenarios/`` are package data of ``quadcosim.scenarios``, so an installed
quadcosim carries them: ``quadcosim run`` with no argument runs the paper's scenario from any
folder, ``quadcosim run enhanced`` a packaged one by name, ``quadcosim scenarios`` lists them
and ``quadcosim init DIR`` copies the whole folder out, its tree kept, so that the relative
paths inside the files (``extends``, ``waypoints_file``, a campaign's ``scenario``) still work
in the copy.

A packaged file's name is its path below ``scenarios/`` without ``.toml``
(``tracking/circle-enhanced``); its last part alone (``circle-enhanced``) names it too when no
other file has that last part. A name is looked up in the working folder's ``scenarios/``
first (a checkout, or a folder made by ``quadcosim init``, whose copies a user edits), then
among the packaged files.
"""

from __future__ import annotations

import shutil
import tomllib
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

from quadcosim.errors import UserError

#: The package whose data the scenario files are.
PACKAGE = "quadcosim.scenarios"
#: The scenario ``quadcosim run`` runs when given none.
DEFAULT_NAME = "paper"


@dataclass(frozen=True)
class PackagedFile:
    """One packaged scenario or campaign file.

    Attributes
    ----------
    name : str
        Its name (the path below ``scenarios/`` without ``.toml``).
    path : Path
        The file.
    kind : str
        ``"scenario"`` or ``"campaign"`` (a campaign file names a base ``scenario`` or
        uncertain ``parameters``, and has neither ``instances`` nor ``extends``).
    description : str
        Its ``description`` field ("" when it has none).
    """

    name: str
    path: Path
    kind: str
    description: str


def folder() -> Path:
    """The packaged ``scenarios/`` folder (inside the installed package, or the checkout's
    for an editable install)."""
    return Path(str(files(PACKAGE)))


def packaged_files() -> list[PackagedFile]:
    """Every packaged scenario and campaign file, sorted by name.

    Returns
    -------
    list of PackagedFile
    """
    return _listing(folder())


def _listing(root: Path) -> list[PackagedFile]:
    """The scenario and campaign files below ``root``, named by their relative paths."""
    found = []
    for path in sorted(root.rglob("*.toml")):
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            data = {}  # a broken file of the user's: named, and its error left to loading
        campaign = ("scenario" in data or "parameters" in data) and not (
            "instances" in data or "extends" in data)
        found.append(PackagedFile(path.relative_to(root).with_suffix("").as_posix(), path,
                                  "campaign" if campaign else "scenario",
                                  str(data.get("description", ""))))
    return found


def _by_name(files_: list[PackagedFile], name: str, kind: str, text) -> Path | None:
    candidates = [f for f in files_ if f.kind == kind]
    exact = [f for f in candidates if f.name == name]
    matches = exact or [f for f in candidates if f.name.rpartition("/")[2] == name]
    if len(matches) > 1:
        raise UserError(f"{text}: more than one {kind} has that name: "
                        f"{', '.join(f.name for f in matches)}")
    return matches[0].path if matches else None


def find(text: str | Path, kind: str = "scenario") -> Path:
    """The file ``text`` names: a path to an existing file, else a scenario's name.

    Parameters
    ----------
    text : str or Path
        A file path (anything with a suffix such as ``.toml`` or ``.ssp`` is one), or a name
        listed by ``quadcosim scenarios`` (with or without its folder), looked up in the
        working folder's ``scenarios/`` first, then among the packaged files.
    kind : str
        ``"scenario"`` or ``"campaign"``: the kind of file a name may name.

    Returns
    -------
    Path

    Raises
    ------
    UserError
        A name that no file of that kind has, or a short name that several files share.
    """
    path = Path(text)
    if path.is_file() or path.suffix:  # a file's path: the loader names a missing one
        return path
    name = str(text)
    local = Path("scenarios")
    for listing in ([_listing(local)] if local.is_dir() else []) + [packaged_files()]:
        found = _by_name(listing, name, kind, text)
        if found is not None:
            return found
    raise UserError(f"{text}: no such {kind} file, and no packaged {kind} of that name "
                    f"('quadcosim scenarios' lists them)")


def default_scenario() -> Path:
    """The paper's scenario: ``scenarios/paper.toml`` of the working folder if there is one (a
    checkout, or a folder made by ``quadcosim init``), else the packaged one."""
    return find(DEFAULT_NAME)


def copy_out(target: Path, force: bool = False) -> list[Path]:
    """Copy every packaged file into ``target`` with the folder tree kept.

    Parameters
    ----------
    target : Path
        The folder to write (created); the files go to ``target/scenarios/…``, so that
        ``target`` is then a project folder (``quadcosim.places``).
    force : bool
        Overwrite files that exist already; without it an existing file is an error and
        nothing is written.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    UserError
        ``target`` is a file, or (without ``force``) a file to write exists already.
    """
    root = folder()
    sources = sorted(p for p in root.rglob("*") if p.is_file() and p.name != "__init__.py"
                     and "__pycache__" not in p.parts)
    destination = Path(target) / "scenarios"
    if Path(target).exists() and not Path(target).is_dir():
        raise UserError(f"{target}: exists and is not a folder")
    planned = [(source, destination / source.relative_to(root)) for source in sources]
    existing = [str(dest) for _, dest in planned if dest.exists()]
    if existing and not force:
        raise UserError(f"{existing[0]}: exists already ({len(existing)} of the "
                        f"{len(planned)} files); use --force to overwrite")
    written = []
    for source, dest in planned:
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, dest)
        written.append(dest)
    return written


__all__ = ["DEFAULT_NAME", "PACKAGE", "PackagedFile", "copy_out", "default_scenario", "find",
           "folder", "packaged_files"]

"""Shared pieces of the reliability tests: the paper's loop shortened, the command line run
and judged, snapshots of output folders, process trees.

Every case of these tests is judged by the same rules (:func:`problems`): the exit code is
one of those ``quadcosim.errors`` defines, stderr holds at most :data:`MAX_STDERR_LINES`
lines, never a traceback nor an internal error. :func:`unchanged` checks that the files of a
complete earlier run are still there, byte for byte.
"""

from __future__ import annotations

import copy
import hashlib
import json
import shutil
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

from quadcosim.orchestrator.parse import toml_literal

REPO = Path(__file__).resolve().parents[2]
#: The console script, as a user runs it (the test processes start it as a subprocess).
QUADCOSIM = Path(sys.executable).with_name("quadcosim")
MAX_STDERR_LINES = 3
#: A line longer than this is not a clear message (quadcosim.cli.MAX_LINE plus its prefix).
MAX_LINE_CHARACTERS = 600
#: Marks of a failure that is not one clear line (the CLI's own crash line included).
BAD_MARKS = ("Traceback", "internal error", "Exception ignored", "Error in atexit",
             "Fatal Python error", "Segmentation fault")

# The paper's loop (scenarios/paper.toml) cut to 0.04 s (40 base steps, a run of well under
# a second), the E-SSPC sampling at 20 ms so that the run length is a multiple of its step,
# one event of each kind inside the run and a record interval: every part a scenario can
# have, so that mutations of any part reach code that runs.
SHORT_SCENARIO = {
    "name": "short",
    "stop_time": 0.04,
    "step": 0.001,
    "algorithm": "gauss-seidel",
    "connections": ["plant -> mpc", "plant -> hinf", "mpc -> hinf", "mpc.U1 -> plant.U1",
                    "hinf -> plant"],
    "instances": {
        "plant": {"fmu": "QuadrotorPlant", "step": 0.001},
        "mpc": {"fmu": "ESSPCController", "step": 0.02, "sampled_data": True,
                "parameters": {"sample_time": 0.02, "trajectory": "helix"}},
        "hinf": {"fmu": "HinfAttitudeController", "step": 0.001, "sampled_data": True,
                 "parameters": {"sample_time": 0.001}},
    },
    "events": [
        {"time": 0.01, "variable": "plant.dist_tau_psi", "action": "set", "value": 0.5},
        {"time": 0.02, "variable": "plant.dist_fx", "action": "ramp", "value": 0.2,
         "duration": 0.01},
        {"time": 0.03, "variable": "mpc.z", "action": "bias", "value": 0.01},
    ],
    "record": {"interval": 0.002},
    "metrics": {"window": [0.0, 0.04]},
}


def short_scenario(**changes) -> dict:
    """A deep copy of :data:`SHORT_SCENARIO` with top-level fields replaced."""
    data = copy.deepcopy(SHORT_SCENARIO)
    data.update(changes)
    return data


@dataclass(frozen=True)
class Raw:
    """A value written into TOML as this literal text (nesting deeper than the recursion
    limit of a writer, say)."""

    text: str


def literal(value) -> str:
    """``value`` as a one-line TOML literal (:func:`toml_literal`, plus :class:`Raw`; a None
    leaves its key or array item out: TOML has no null)."""
    if isinstance(value, Raw):
        return value.text
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {literal(v)}"
                               for k, v in value.items() if v is not None) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(literal(v) for v in value if v is not None) + "]"
    return toml_literal(value)


def toml_text(data: dict) -> str:
    """A table as TOML text: one ``key = literal`` line per top-level field."""
    return "".join(f"{json.dumps(str(key))} = {literal(value)}\n"
                   for key, value in data.items() if value is not None)


def write_toml(path: Path, data: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(toml_text(data), encoding="utf-8")
    return path


#: The base scenario of the campaigns of these tests: the short loop for 2 s, measured whole.
CAMPAIGN_BASE = {"name": "sampled", "stop_time": 2.0, "metrics": {"window": [0.0, 2.0]}}


def write_campaign(folder: Path, name: str, samples: int, seed: int, parameters: dict,
                   metrics=("position.rmse_3d_m",), base: dict = CAMPAIGN_BASE) -> Path:
    """``folder/campaign.toml`` over ``folder/base.toml`` (:func:`short_scenario` with the
    fields of ``base``); its path.

    Parameters
    ----------
    folder : Path
    name : str
        The campaign's name.
    samples, seed : int
    parameters : dict
        ``instance.parameter`` → distribution table.
    metrics : sequence of str
    base : dict
        Top-level fields of the base scenario changed from :data:`SHORT_SCENARIO`.
    """
    write_toml(folder / "base.toml", short_scenario(**base))
    return write_toml(folder / "campaign.toml", {
        "name": name, "scenario": "base.toml", "samples": samples, "seed": seed,
        "metrics": list(metrics), "parameters": parameters})


@dataclass
class Outcome:
    """What one command did."""

    argv: list
    code: int
    stdout: str
    stderr: str
    seconds: float

    @property
    def lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]


def cli(argv: list, capfd) -> Outcome:
    """``quadcosim ARGV`` in this process (quadcosim.cli.main), its output captured at the
    file-descriptor level (what an FMU writes to fd 2 counts too)."""
    from quadcosim.cli import main

    capfd.readouterr()
    start = time.perf_counter()
    # Python shows a warning once per place and process: reset that, so that each command
    # prints the warnings a fresh process would.
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse: --help or an argument error (one line, 2)
            code = exc.code if isinstance(exc.code, int) else 1
    seconds = time.perf_counter() - start
    sys.stdout.flush()
    sys.stderr.flush()
    out, err = capfd.readouterr()
    return Outcome(list(argv), code, out, err, seconds)


def problems(outcome: Outcome, codes=(0, 2, 3)) -> list[str]:
    """What is wrong with an outcome (empty: it held)."""
    found = []
    if outcome.code not in codes:
        found.append(f"exit code {outcome.code} (expected one of {codes})")
    if len(outcome.lines) > MAX_STDERR_LINES:
        found.append(f"{len(outcome.lines)} lines on stderr (at most {MAX_STDERR_LINES})")
    for mark in BAD_MARKS:
        if mark in outcome.stderr:
            found.append(f"{mark!r} on stderr")
    longest = max(map(len, outcome.lines), default=0)
    if longest > MAX_LINE_CHARACTERS:
        found.append(f"a stderr line of {longest} characters")
    if outcome.code != 0 and not outcome.lines:
        found.append("failed without a message")
    return found


def snapshot(folder: Path) -> dict[str, str]:
    """Relative path → SHA-256 of every file under ``folder`` (empty if it does not exist)."""
    folder = Path(folder)
    if not folder.is_dir():
        return {}
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def unchanged(before: dict[str, str], folder: Path, exactly: bool = False) -> list[str]:
    """The files of ``before`` that ``folder`` no longer holds byte for byte; with
    ``exactly``, also the files added."""
    now = snapshot(folder)
    changed = [f"{name} changed or removed" for name, digest in before.items()
               if now.get(name) != digest]
    if exactly:
        changed += [f"{name} added" for name in sorted(set(now) - set(before))]
    return changed


class EarlierResult:
    """The complete result of an earlier command in a folder, and a copy of it to put back
    when a case broke it (so that one failure is reported once, not by every later case).

    Parameters
    ----------
    folder : Path
        Holds the complete result.
    """

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.copy = self.folder.with_name(self.folder.name + ".copy")
        self.accept()

    def accept(self) -> None:
        """The folder's content is the reference from now on (a case completed into it)."""
        self.reference = snapshot(self.folder)
        shutil.rmtree(self.copy, ignore_errors=True)
        shutil.copytree(self.folder, self.copy)

    def check(self, exactly_as: dict[str, str] | None = None) -> list[str]:
        """What changed in the reference files (and, with ``exactly_as``, any file at all
        since that snapshot); the folder is put back if anything did."""
        found = unchanged(self.reference, self.folder)
        if exactly_as is not None:
            found += unchanged(exactly_as, self.folder, exactly=True)
        if found:
            shutil.rmtree(self.folder)
            shutil.copytree(self.copy, self.folder)
        return found


def shorten(text: str, limit: int = 400) -> str:
    text = str(text)
    return text if len(text) <= limit else f"{text[:limit // 2]} … {text[-limit // 2:]}"


def describe(outcome: Outcome, extra: list[str], case=None) -> str:
    """One failure report: the command, what was wrong, its stderr and the case."""
    command = shorten(" ".join(map(str, outcome.argv)))
    return (f"quadcosim {command}\n    -> exit {outcome.code}: {'; '.join(extra)}\n"
            f"    stderr: {shorten(outcome.stderr.strip(), 1200)!r}"
            + (f"\n    case: {shorten(repr(case), 800)}" if case is not None else ""))


class Tally:
    """The cases of a generated test: counted by exit code, timed, failures kept.

    Parameters
    ----------
    name : str
        What the cases are, for the printed line.
    """

    def __init__(self, name: str):
        self.name = name
        self.counts: dict = {"tried": 0, 0: 0, 2: 0, 3: 0}
        self.seconds: dict = {}
        self.failures: list[str] = []

    def add(self, outcome: Outcome, found: list[str], case, timing_key=None) -> None:
        """One case: its outcome, what was wrong with it (empty: it held)."""
        self.counts["tried"] += 1
        self.counts[outcome.code] = self.counts.get(outcome.code, 0) + 1
        key = outcome.code if timing_key is None else timing_key
        self.seconds[key] = self.seconds.get(key, 0.0) + outcome.seconds
        if found:
            self.failures.append(describe(outcome, found, case))

    def check(self, required: int) -> None:
        """Print the counts; assert that every case held, that ``required`` were tried and
        that each of the exit codes 0, 2 and 3 was reached."""
        seconds = {k: round(v, 1) for k, v in sorted(self.seconds.items(), key=str)}
        print(f"\n{self.name}: {self.counts}; seconds: {seconds}")
        assert not self.failures, f"{len(self.failures)} of {self.counts['tried']} cases " \
            f"failed:\n" + "\n".join(self.failures[:60])
        assert self.counts["tried"] >= required
        assert min(self.counts[0], self.counts[2], self.counts[3]) > 0, self.counts


@pytest.fixture(scope="session")
def short_dir(tmp_path_factory, project_fmus) -> Path:
    """A folder with ``short.toml`` (:data:`SHORT_SCENARIO`); the project's FMUs are built."""
    folder = tmp_path_factory.mktemp("short")
    write_toml(folder / "short.toml", SHORT_SCENARIO)
    return folder

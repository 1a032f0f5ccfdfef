"""Real processes stopped at random moments: SIGINT, SIGTERM and SIGKILL of ``quadcosim run``
and ``quadcosim sweep``.

Each kill is a fresh ``quadcosim`` process (the console script, as a user runs it) in a
session of its own, with an environment marker its whole process tree inherits. SIGINT goes
to the process group, as a terminal's Ctrl-C does (the Dask workers of a sweep get it too);
SIGTERM and SIGKILL go to the process only, as ``kill PID`` does. The moments are drawn from
a seeded generator: a SIGKILL at any time from the start, a SIGINT or SIGTERM at any time
once the command has installed its handlers (before that, in the interpreter's own start-up
of a few tens of milliseconds, the signal's default action applies: see
docs/reliability.md). After every kill:

- every process of the tree is gone within :data:`ORPHAN_GRACE_S` (no orphan);
- SIGINT/SIGTERM: exit 130/143 and one line ``quadcosim run: error: interrupted (SIGINT) at
  t = … s; partial results in …`` with ``summary.partial.json`` marked ``incomplete`` at
  that time, or no file at all when the run had not started, or complete results when the
  signal came after the last step (or the command had ended);
- the partial table, when there is one, parses with ``read_table`` (time increasing);
- the earlier complete run in the output folder is byte-identical, unless the killed run
  completed into it (then the new run is complete and consistent);
- sweeps: every row in ``samples.csv`` is a sample of the campaign, at most once, and rows
  once written never change; ``quadcosim sweep --resume`` finishes the campaign with every
  sample exactly once, and a killed ``--resume`` of a finished campaign leaves its table
  byte-identical; stderr is empty after exit 0 and holds no line of a Dask process after a
  SIGKILL (what the cluster says goes to ``campaign.log``).

Some sweep kills wait for an event instead of a moment: a new row (between samples), or the
campaign's last row (its shut-down: client, workers, scheduler). In half of the sweeps the
embedded scheduler answers the workers' heartbeats late (a scheduler preload, through dask's
configuration in the environment), as a busy driver does, so that a worker that closes has a
heartbeat in flight, which distributed logs as an ERROR with a traceback: it must land in
``campaign.log``, and the test checks that it did at least once (else it lost its aim).

Kills run two at a time (the CI machine has two cores).
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import psutil
import pytest

from quadcosim.orchestrator.tables import read_table

from .conftest import QUADCOSIM, short_scenario, snapshot, unchanged, write_campaign, write_toml

KILLS_PER_SIGNAL = 20
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
ORPHAN_GRACE_S = 5.0
MARKER = "QUADCOSIM_FAULT_TEST_CASE"
#: The marker's value names this test process too: two test sessions on one machine (two
#: clones' suites at once) must not take each other's processes for their own orphans.
SESSION = str(os.getpid())
SEED = 14
#: The run killed: the paper's loop for 60 s (6·10⁴ steps, 0.6–0.9 s of loop).
RUN_STOP_TIME = 60.0
INTERRUPTED = re.compile(r"^quadcosim (run|sweep): error: interrupted \((SIGINT|SIGTERM)\)"
                         r"(?P<at> at t = (?P<t>[-+0-9.e]+) s)?(?P<rest>.*)$")


@dataclass
class Killed:
    """What one killed process did."""

    signal: int
    code: int
    stderr: str
    orphans: list[str]
    tree: int  # processes of the tree when the signal was sent

    @property
    def lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]


def handlers_installed(pid: int) -> bool:
    """True once the process catches SIGTERM (quadcosim's handler is installed)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            caught = next(line for line in f if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return bool(int(caught.split()[1], 16) & (1 << (signal.SIGTERM - 1)))


def marked(case: str) -> list[psutil.Process]:
    """Live processes (not zombies) whose environment carries the case's marker."""
    found = []
    for proc in psutil.process_iter():
        try:
            if proc.status() == psutil.STATUS_ZOMBIE:
                continue
            if proc.environ().get(MARKER) == f"{SESSION}:{case}":
                found.append(proc)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
    return found


def kill_at(argv: list, cwd: Path, case: str, signum: int, delay: float,
            env: dict | None = None, after=None) -> Killed:
    """Start ``quadcosim ARGV``, send ``signum`` after ``delay`` s, wait for the tree's end.

    For SIGINT and SIGTERM the delay counts from the moment quadcosim's handlers are
    installed; for SIGKILL from the start; with ``after`` (a callable), from the moment it
    first returns True (polled every 2 ms). ``env``: variables added to the environment.
    """
    env = dict(os.environ, **(env or {}), **{MARKER: f"{SESSION}:{case}"})
    err = cwd / f"{case}.stderr"
    with open(err, "wb") as stderr:
        proc = subprocess.Popen([str(QUADCOSIM), *map(str, argv)], cwd=cwd, env=env,
                                stdout=subprocess.DEVNULL, stderr=stderr,
                                start_new_session=True)
    deadline = time.monotonic() + 120
    if signum != signal.SIGKILL:
        while proc.poll() is None and time.monotonic() < deadline and \
                not handlers_installed(proc.pid):
            time.sleep(0.002)
    if after is not None:
        while proc.poll() is None and time.monotonic() < deadline and not after():
            time.sleep(0.002)
    time.sleep(delay)
    tree = len(marked(case))
    try:
        if signum == signal.SIGINT:
            os.killpg(proc.pid, signum)  # the terminal's Ctrl-C: the whole group
        else:
            proc.send_signal(signum)
    except ProcessLookupError:
        pass
    try:
        code = proc.wait(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        code = proc.wait()
        pytest.fail(f"{case}: still running 120 s after {signal.Signals(signum).name}")
    deadline = time.monotonic() + ORPHAN_GRACE_S
    orphans = marked(case)
    while orphans and time.monotonic() < deadline:
        time.sleep(0.1)
        orphans = marked(case)
    left = [f"{p.pid} {' '.join(p.cmdline())[:120]}" for p in orphans]
    for p in orphans:  # do not leave them to the next case
        p.kill()
    return Killed(signum, code, err.read_text(errors="replace"), left, tree)


def expected_code(signum: int) -> int:
    return -signal.SIGKILL if signum == signal.SIGKILL else 128 + signum


def run_phase(killed: Killed, folder: Path) -> str:
    """Where the run was when the signal came, from what it left."""
    if killed.code == 0:
        return "ended before the signal"
    if "after the run had completed" in killed.stderr:
        return "after the last step"
    if (folder / "summary.partial.json").is_file():
        return "in the loop"
    if (folder / "results.csv.partial").is_file():  # judge_run: only after a SIGKILL
        return "in the loop (killed)"
    return "before the first step"


def judge_process(killed: Killed) -> tuple[list[str], re.Match | None]:
    """What is wrong with any killed command (orphans, exit code, its line); the
    ``interrupted`` line when there is one."""
    found = [f"orphan process {o}" for o in killed.orphans]
    name = signal.Signals(killed.signal).name
    if killed.code not in (0, expected_code(killed.signal)):
        found.append(f"exit code {killed.code} after {name}")
    match = None
    if killed.signal != signal.SIGKILL and killed.code != 0:
        match = INTERRUPTED.match(killed.lines[0]) if len(killed.lines) == 1 else None
        if match is None or match.group(2) != name:
            found.append(f"stderr is not one 'interrupted ({name})' line: {killed.stderr!r}")
    return found, match


def judge_run(killed: Killed, folder: Path, earlier: dict[str, str]) -> list[str]:
    """What is wrong after a killed ``quadcosim run`` into ``folder``."""
    found, match = judge_process(killed)
    completed = killed.code == 0 or "after the run had completed" in killed.stderr
    if killed.signal == signal.SIGKILL and not completed:
        # A SIGKILL says nothing; a new summary.json (written atomically, after the table)
        # is the mark that the run had finished its files: they must then be complete.
        completed = snapshot(folder).get("summary.json") != earlier.get("summary.json")
    if killed.signal != signal.SIGKILL and killed.code != 0:
        partial = folder / "summary.partial.json"
        if partial.is_file():
            summary = json.loads(partial.read_text())
            if summary.get("status") != "incomplete":
                found.append(f"summary.partial.json status {summary.get('status')!r}")
            if match is None or match.group("t") is None or \
                    f"{summary.get('interrupted_at_s'):.6g}" != match.group("t"):
                found.append(f"summary.partial.json interrupted_at_s "
                             f"{summary.get('interrupted_at_s')} is not the line's time")
            elif "partial results in" not in match.group("rest"):
                found.append("the line does not say where the partial results are")
        elif not completed and snapshot(folder).keys() - earlier.keys():
            found.append("files written without a summary.partial.json")
    table = folder / "results.csv.partial"
    if table.is_file():
        time_, _ = read_table(table)  # parses, torn last line dropped
        if time_.size and not ((time_[1:] > time_[:-1]).all() and
                               time_[-1] <= RUN_STOP_TIME):
            found.append("results.csv.partial: time not increasing within the run")
    if completed:
        summary = json.loads((folder / "summary.json").read_text())
        time_, _ = read_table(folder / "results.csv")
        if summary["status"] != "complete" or time_.size != summary["run"]["rows"]:
            found.append("a completed run's summary and table disagree")
    else:
        found += unchanged(earlier, folder)
    return found


@pytest.fixture(scope="module")
def run_setup(tmp_path_factory, project_fmus) -> tuple[Path, Path, dict[str, str]]:
    """A scenario of the paper's loop for 10 s and a folder holding its complete run."""
    root = tmp_path_factory.mktemp("run-kills")
    scenario = write_toml(root / "run.toml", short_scenario(
        name="killed", stop_time=RUN_STOP_TIME, metrics={"window": [0.0, RUN_STOP_TIME]}))
    earlier = root / "earlier"
    done = subprocess.run([str(QUADCOSIM), "run", str(scenario), "--out", str(earlier),
                           "--no-plots", "--no-progress"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return root, scenario, snapshot(earlier)


def test_killed_runs_leave_no_orphan_and_readable_partial_results(run_setup):
    """20 SIGINT, 20 SIGTERM, 20 SIGKILL at seeded random moments of ``quadcosim run``."""
    root, scenario, earlier = run_setup
    rng = random.Random(SEED)
    cases = []
    for number in range(KILLS_PER_SIGNAL * len(SIGNALS)):
        signum = SIGNALS[number % len(SIGNALS)]
        plots = number % 2 == 0  # with figures the finishing phase lasts about a second
        # a run is ~0.3 s of start-up, 0.6–0.9 s of loop, ~0.3 s of files, ~0.9 s of figures
        delay = rng.uniform(0.0, 2.3 if plots else 1.5)
        cases.append((number, signum, plots, delay))

    phases: dict[str, int] = {}

    def one(case) -> list[str]:
        number, signum, plots, delay = case
        folder = root / f"run-{number}"
        shutil.copytree(root / "earlier", folder)
        argv = ["run", scenario, "--out", folder, "--no-progress"] + \
            ([] if plots else ["--no-plots"])
        killed = kill_at(argv, root, f"run-{number}", signum, delay)
        found = judge_run(killed, folder, earlier)
        phase = f"{signal.Signals(signum).name} {run_phase(killed, folder)}"
        phases[phase] = phases.get(phase, 0) + 1
        return [f"run-{number} {signal.Signals(signum).name} after {delay:.3f} s "
                f"(plots {plots}, exit {killed.code}): {'; '.join(found)}"] if found else []

    with ThreadPoolExecutor(2) as pool:
        failures = [f for found in pool.map(one, cases) for f in found]
    print(f"\nrun kills: {len(cases)}, failed {len(failures)}; {dict(sorted(phases.items()))}")
    assert not failures, "\n".join(failures)
    # the moments are meant to reach the loop, where the partial files are made
    assert all(any(p.startswith(f"{s.name} in the loop") for p in phases) for s in SIGNALS), \
        phases


# --------------------------------------------------------------------------- sweeps

#: A campaign of 24 samples of a 2 s run: finished over several killed invocations.
SWEEP_SAMPLES = 24
#: A sweep's phases with another sweep on the second core (s): start-up (imports, the base
#: scenario, the cluster, the first sample), then each sample, then the table and summary.
SWEEP_START_S, SWEEP_SAMPLE_S, SWEEP_FINISH_S = 1.6, 0.1, 0.6
#: Besides the chains' kills, AIMED kills (2 of each signal) aimed at the shut-down: a
#: campaign with its last AIMED_SAMPLES samples to run is resumed and the signal comes within
#: AIM_WINDOW_S (s) of its last row, while the driver closes its client, its workers and its
#: scheduler (≈ 25 ms on an idle machine) and writes its files.
AIMED, AIMED_SAMPLES, AIM_WINDOW_S = 6, 2, 0.05
#: Every MID_EVERY-th kill of a chain comes within MID_WINDOW_S (s) of the sweep's first new
#: row: between samples, whatever the machine's load.
MID_EVERY, MID_WINDOW_S = 5, 0.2
#: In every other chain and aimed kill the embedded scheduler answers a worker's heartbeat
#: this late (s; a worker beats every 0.5 s), as a busy driver does: a worker that closes
#: then often has a heartbeat in flight, which distributed logs as an ERROR with a 30-line
#: traceback. Without the delay that happens in about 1 of 60 kills under load (how the
#: defect was found).
SLOW_HEARTBEAT_S = 0.4
#: The start of that record.
HEARTBEAT_FAILURE = "Failed to communicate with scheduler during heartbeat"
#: A line only a Dask process writes (its logging), or a Python traceback.
DASK_LINE = re.compile(r" - (distributed|tornado|asyncio)[. ]|Traceback")
#: The scheduler preload of the slow cases (written into the test's folder; dask's
#: configuration hands it to the embedded scheduler through the environment).
SLOW_HEARTBEATS = f'''# scheduler preload: answer each worker's heartbeat {SLOW_HEARTBEAT_S} s late
import asyncio


def dask_setup(scheduler):
    answer = scheduler.handlers["heartbeat_worker"]

    async def slowly(**message):
        await asyncio.sleep({SLOW_HEARTBEAT_S!r})
        return answer(**message)

    scheduler.handlers["heartbeat_worker"] = slowly
'''


@pytest.fixture(scope="module")
def sweep_setup(tmp_path_factory, project_fmus) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("sweep-kills")
    campaign = write_campaign(
        root, "killed", SWEEP_SAMPLES, 3,
        {"plant.Ixx": {"distribution": "uniform", "relative": 0.2},
         "plant.m": {"distribution": "normal", "relative_std": 0.05}},
        metrics=["position.rmse_3d_m", "attitude.peak_error_deg"])
    return root, campaign


def table_rows(folder: Path) -> list[dict]:
    from quadcosim.campaigns.files import TABLE_NAME, read_samples

    path = folder / TABLE_NAME
    return read_samples(path)[1] if path.is_file() else []


def judge_sweep(killed: Killed, folder: Path, before: dict[int, dict],
                keys: dict[int, str]) -> list[str]:
    """What is wrong after a killed sweep; ``before``: the rows the table held."""
    found, _ = judge_process(killed)
    if killed.code == 0 and killed.lines:
        found.append(f"exit 0 with stderr {killed.stderr!r}")
    if killed.signal == signal.SIGKILL and any(DASK_LINE.search(x) for x in killed.lines):
        # the driver is gone at once, its scheduler first: its workers notice, into the
        # campaign's log (multiprocessing's resource tracker may warn: docs/reliability.md)
        found.append(f"a Dask process wrote to the terminal: {killed.stderr!r}")
    rows = table_rows(folder)  # parses (a torn last row is dropped)
    indices = [r["sample"] for r in rows]
    if len(indices) != len(set(indices)):
        found.append(f"a sample twice in samples.csv: {sorted(indices)}")
    for row in rows:
        if keys.get(row["sample"]) != row["key"]:
            found.append(f"row of sample {row['sample']} with a foreign key")
        old = before.get(row["sample"])
        if old is not None and {k: v for k, v in old.items() if v == v} != \
                {k: v for k, v in row.items() if v == v}:
            found.append(f"row of sample {row['sample']} changed")
    if set(before) - set(indices):
        found.append(f"rows lost: {sorted(set(before) - set(indices))}")
    if killed.code == 0 and sorted(indices) != list(range(SWEEP_SAMPLES)):
        found.append(f"exit 0 with samples {sorted(indices)}")
    return found


def _sweep(campaign_file: Path, folder: Path, resume: bool) -> list:
    return ["sweep", campaign_file, "--out", folder, "--workers", "1", "--no-plots",
            "--no-progress"] + (["--resume"] if resume else [])



def test_killed_sweeps_leave_no_orphan_and_resume_completes(sweep_setup):
    """20 SIGINT, 20 SIGTERM, 20 SIGKILL of ``quadcosim sweep`` at seeded random moments
    (every :data:`MID_EVERY`-th one just after a new row): a campaign is killed until it is
    complete and once more, then the next one begins; the last of each chain is finished by
    ``--resume``, every sample exactly once. Then :data:`AIMED` kills aimed at the
    shut-down, each just after the last row of a resumed campaign.

    In every other chain and aimed kill the embedded scheduler answers heartbeats late
    (:data:`SLOW_HEARTBEATS`), so that workers close with one in flight: that ERROR and its
    traceback must stay in ``campaign.log``. On the terminal: the one line of an
    interruption, nothing after exit 0, and no line of a Dask process even after SIGKILL.
    """
    from quadcosim.campaigns.spec import load_campaign

    root, campaign_file = sweep_setup
    keys = {s.index: s.key for s in load_campaign(campaign_file).draw()}
    preload = root / "slow_heartbeats.py"
    preload.write_text(SLOW_HEARTBEATS)
    slow = {"DASK_DISTRIBUTED__SCHEDULER__PRELOAD": json.dumps([str(preload)])}
    rng = random.Random(SEED)
    chains = 6  # each killed 10 times in a row, going on with a new campaign folder once one
    # finished campaign has been killed again, the last one then resumed to the end
    plan = [[(chain, step, SIGNALS[(chain + step) % 3], rng.uniform(0.0, 1.0))
             for step in range(KILLS_PER_SIGNAL * len(SIGNALS) // chains)]
            for chain in range(chains)]
    aimed = [(number, SIGNALS[number % 3], rng.uniform(0.0, AIM_WINDOW_S))
             for number in range(AIMED)]

    phases: dict[str, int] = {}
    seconds: dict[str, float] = {}
    in_shutdown: list[str] = []  # aimed kills that interrupted a sweep as it shut down

    def kill(case, argv, folder, signum, delay, env, before, after=None) -> tuple:
        start = time.monotonic()
        killed = kill_at(argv, root, case, signum, delay, env=env, after=after)
        found = judge_sweep(killed, folder, before, keys)
        rows = len(table_rows(folder))
        phase = (f"{signal.Signals(signum).name} "
                 + ("aimed, " if after is not None and not case.startswith("sweep") else
                    "after a row, " if after is not None else "")
                 + ("with workers, " if killed.tree > 1 else "")
                 + ("campaign already complete" if len(before) == SWEEP_SAMPLES else
                    "completed" if rows == SWEEP_SAMPLES else
                    "mid-campaign" if rows > len(before) else "no new row"))
        phases[phase] = phases.get(phase, 0) + 1
        seconds[phase] = seconds.get(phase, 0.0) + time.monotonic() - start
        failures = [f"{case} {signal.Signals(signum).name} after {delay:.3f} s (exit "
                    f"{killed.code}): {'; '.join(found)}"] if found else []
        return killed, rows, failures

    def run_chain(kills) -> list[str]:
        chain = kills[0][0]
        env = slow if chain % 2 else {}
        generation, killed_here = 0, 0
        folder = root / f"campaign-{chain}-0"
        failures = []
        finished_table = None  # the table of the folder's campaign once it was complete
        for _, step, signum, fraction in kills:
            if finished_table is not None and killed_here > 1:
                generation, killed_here, finished_table = generation + 1, 0, None
                folder = root / f"campaign-{chain}-{generation}"
            before = {r["sample"]: r for r in table_rows(folder)}
            after = None
            if step % MID_EVERY == MID_EVERY // 2:  # within MID_WINDOW_S of a new row
                delay = fraction * MID_WINDOW_S

                def after(folder=folder, had=len(before)) -> bool:
                    return len(table_rows(folder)) > had
            else:  # at a random fraction of the sweep's expected length (on a loaded
                # machine mostly in the start-up)
                delay = fraction * (SWEEP_START_S + SWEEP_SAMPLE_S *
                                    (SWEEP_SAMPLES - len(before)) + SWEEP_FINISH_S)
            _, rows, found = kill(f"sweep-{chain}-{step}",
                                  _sweep(campaign_file, folder, killed_here > 0), folder,
                                  signum, delay, env, before, after)
            killed_here += 1
            if finished_table is not None and \
                    (folder / "samples.csv").read_bytes() != finished_table:
                found.append(f"sweep-{chain}-{step}: the finished campaign's samples.csv "
                             f"changed")
            if rows == SWEEP_SAMPLES and finished_table is None:
                finished_table = (folder / "samples.csv").read_bytes()
            failures += found
        done = subprocess.run([str(QUADCOSIM), *map(str, _sweep(campaign_file, folder, True))],
                              capture_output=True, text=True, cwd=root,
                              env=dict(os.environ, **env))
        indices = sorted(r["sample"] for r in table_rows(folder))
        if done.returncode != 0 or indices != list(range(SWEEP_SAMPLES)) or done.stderr:
            failures.append(f"{folder.name}: --resume exit {done.returncode}, samples "
                            f"{indices}: {done.stderr.strip()[-300:]!r}")
        return failures

    def run_aimed(case) -> list[str]:
        number, signum, delay = case
        folder = root / f"aimed-{number}"
        folder.mkdir()
        with open(root / f"campaign-{number % 2}-0" / "samples.csv") as complete:
            head = complete.readlines()[:1 + SWEEP_SAMPLES - AIMED_SAMPLES]
        (folder / "samples.csv").write_text("".join(head))
        before = {r["sample"]: r for r in table_rows(folder)}
        killed, rows, failures = kill(
            f"aimed-{number}", _sweep(campaign_file, folder, True), folder, signum, delay,
            slow if number % 2 else {}, before,
            after=lambda: len(table_rows(folder)) == SWEEP_SAMPLES)
        if killed.code == expected_code(signum) and rows == SWEEP_SAMPLES:
            in_shutdown.append(f"aimed-{number}")
        return failures

    start = time.monotonic()
    with ThreadPoolExecutor(2) as pool:
        failures = [f for found in pool.map(run_chain, plan) for f in found]
        failures += [f for found in pool.map(run_aimed, aimed) for f in found]
    logged = sum(log.read_text(errors="replace").count(HEARTBEAT_FAILURE)
                 for log in root.glob("*/campaign.log"))
    print(f"\nsweep kills: {sum(len(k) for k in plan)} + {AIMED} aimed in "
          f"{time.monotonic() - start:.0f} s, failed {len(failures)}; aimed kills that "
          f"interrupted a shut-down: {len(in_shutdown)}; heartbeat ERRORs kept in "
          f"campaign.log: {logged}; {dict(sorted(phases.items()))}; seconds "
          f"{ {k: round(v) for k, v in sorted(seconds.items())} }")
    assert not failures, "\n".join(failures)
    # ... and to stop a campaign between samples, with finished rows on both sides
    assert any(p.endswith("mid-campaign") for p in phases), phases
    # the aimed kills reached the shut-down, and the slow heartbeats made workers close with
    # a heartbeat in flight (what, before campaign.log, came out on the terminal)
    assert in_shutdown, phases
    assert logged > 0, "no worker closed with a heartbeat in flight: the test lost its aim"


def test_an_interrupted_import_is_the_interruption(monkeypatch, capfd):
    """A signal raised inside a compiled module's initialisation comes back as that import's
    ``ImportError`` (pybind11: "initialization failed", the interruption as its cause): the
    sweep reports the interruption, one line and exit 130, not an internal error."""
    import quadcosim.campaigns.cli as sweep_cli
    from quadcosim.cli import main
    from quadcosim.errors import Interrupted

    def interrupted_import(args):
        try:
            raise Interrupted("interrupted (SIGINT)", signal.SIGINT)
        except Interrupted as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(sweep_cli, "_main", interrupted_import)
    capfd.readouterr()
    code = main(["sweep", "--scenario", "x.toml"])
    err = capfd.readouterr().err
    assert code == 130 and err == "quadcosim sweep: error: interrupted (SIGINT)\n", err


def test_an_interruption_raised_where_python_cannot_raise_it_is_not_lost(monkeypatch, capfd):
    """A signal whose handler runs inside a weakref callback (the import system's module
    locks have one; a CI run's sweep was killed there) raises :class:`Interrupted` where
    Python only prints "Exception ignored" and goes on. It is sent again and stops the
    command at the next place it can be raised: exit 130 and one line, not exit 0 with a
    traceback on the terminal after a command that ran to its end."""
    import weakref

    import quadcosim.campaigns.cli as sweep_cli
    from quadcosim.cli import main

    fired = []  # when the callback ran

    def interrupted_in_a_callback(args):
        class Lock:
            pass

        def callback(_):
            signal.raise_signal(signal.SIGINT)
            for _ in range(1000):  # the handler runs here, inside the callback
                pass

        lock = Lock()
        ref = weakref.ref(lock, callback)  # noqa: F841 (kept alive until the lock dies)
        del lock  # the callback runs now
        fired.append(time.monotonic())
        deadline = fired[0] + 20.0
        while time.monotonic() < deadline:  # the rest of the command
            pass
        return 0

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)
    monkeypatch.setattr(sweep_cli, "_main", interrupted_in_a_callback)
    capfd.readouterr()
    try:
        code = main(["sweep", "--scenario", "x.toml"])
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    stopped = time.monotonic()
    err = capfd.readouterr().err
    assert code == 130 and err == "quadcosim sweep: error: interrupted (SIGINT)\n", err
    # stopped soon after the callback (milliseconds; seconds on a loaded machine), not at
    # the command's end 20 s later
    assert stopped - fired[0] < 10.0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_command_line_is_imported_is_one_line(tmp_path, signum):
    """The script's first statement records SIGINT and SIGTERM until the command line's
    handlers are installed: a signal that comes while its modules are imported (here: sent
    right after that first statement) ends the command with the one line and exit code of
    any interruption, not a KeyboardInterrupt traceback (SIGTERM: no line at all)."""
    child = tmp_path / "child.py"
    child.write_text(
        "import os, sys\n"
        "from quadcosim import signals\n"
        "record = signals.record_until_installed\n"
        "def record_then_signal():\n"
        "    record()\n"
        f"    os.kill(os.getpid(), {int(signum)})\n"
        "signals.record_until_installed = record_then_signal\n"
        "sys.argv = ['quadcosim', 'run', 'missing.toml']\n"
        "from quadcosim.__main__ import main\n"
        "main()\n")
    done = subprocess.run([sys.executable, str(child)], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    name = signal.Signals(signum).name
    assert (done.returncode, done.stderr) == \
        (expected_code(signum), f"quadcosim run: error: interrupted ({name})\n")


# --------------------------------------------------------------------------- a full disk

def _file_size_limit(limit: int):
    """A child's RLIMIT_FSIZE: a write past ``limit`` bytes fails (EFBIG), like a full disk
    (Python ignores SIGXFSZ)."""
    import resource

    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_full_disk_during_the_run(run_setup):
    """A write that fails in the loop (the table past 2 MiB) is one line, exit 3; the
    partial table and summary are there, the earlier complete run is untouched."""
    root, scenario, earlier = run_setup
    folder = root / "full-disk"
    shutil.copytree(root / "earlier", folder)
    done = subprocess.run([str(QUADCOSIM), "run", str(scenario), "--out", str(folder),
                           "--no-plots", "--no-progress"], capture_output=True, text=True,
                          preexec_fn=_file_size_limit(2 * 2**20))
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 3 and len(lines) == 1, done.stderr
    assert "cannot write the results (File too large) at t = " in lines[0]
    assert f"partial results in {folder}" in lines[0]
    summary = json.loads((folder / "summary.partial.json").read_text())
    assert summary["status"] == "incomplete" and "File too large" in summary["error"]
    time_, _ = read_table(folder / "results.csv.partial")  # cut mid-line: that line dropped
    assert time_.size > 100 and (time_[1:] > time_[:-1]).all()
    assert (folder / "results.csv.partial").stat().st_size == 2 * 2**20
    assert not unchanged(earlier, folder)


def test_no_space_for_the_table(run_setup):
    """A table that cannot be created at all (ENOSPC, from /dev/full) is one line, exit 2,
    before the first step; the earlier complete run is untouched."""
    root, scenario, earlier = run_setup
    folder = root / "no-space"
    shutil.copytree(root / "earlier", folder)
    (folder / "results.csv.partial").symlink_to("/dev/full")
    done = subprocess.run([str(QUADCOSIM), "run", str(scenario), "--out", str(folder),
                           "--no-plots", "--no-progress"], capture_output=True, text=True)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "cannot write the results there (No space left on device)" in lines[0]
    assert not unchanged(earlier, folder)
    assert not (folder / "summary.partial.json").exists()


def test_full_disk_during_a_sweep(sweep_setup):
    """The campaign's table cannot grow (a file-size limit on the driver and its workers,
    whose FMU caches fail too): one line, exit 3, the rows written are readable, and
    ``--resume`` without the limit finishes the campaign, every sample once."""
    root, campaign_file = sweep_setup
    folder = root / "full-disk"
    argv = [str(QUADCOSIM), "sweep", str(campaign_file), "--out", str(folder), "--workers",
            "1", "--no-plots", "--no-progress"]
    done = subprocess.run(argv, capture_output=True, text=True, cwd=root,
                          preexec_fn=_file_size_limit(1500))
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 3 and len(lines) == 1, done.stderr
    assert "cannot write the campaign's files (File too large)" in lines[0]
    assert "--resume goes on" in lines[0]
    rows = table_rows(folder)
    assert rows and all("writing it failed: File too large" in r["reason"] for r in rows)
    done = subprocess.run([*argv, "--resume", "--retry-failed"], capture_output=True,
                          text=True, cwd=root)
    assert done.returncode == 0, done.stderr
    rows = table_rows(folder)
    assert sorted(r["sample"] for r in rows) == list(range(SWEEP_SAMPLES))
    assert all(r["status"] == "ok" for r in rows)


def test_lost_scheduler_during_a_sweep(sweep_setup, tmp_path):
    """The scheduler of ``--scheduler`` is killed mid-campaign: one line, exit 3, the rows
    written are readable, and ``--resume`` on another scheduler finishes the campaign."""
    root, campaign_file = sweep_setup
    dask = Path(sys.executable).with_name("dask")
    folder = tmp_path / "campaign"

    def cluster(name: str) -> tuple[list[subprocess.Popen], str]:
        address_file = tmp_path / f"{name}.json"
        logs = open(tmp_path / f"{name}.log", "wb")
        started = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port",
                                     "0", "--no-dashboard", "--scheduler-file",
                                     str(address_file)], stdout=logs, stderr=logs,
                                    cwd=tmp_path)]
        deadline = time.monotonic() + 60
        while not address_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        started.append(subprocess.Popen([str(dask), "worker", "--scheduler-file",
                                         str(address_file), "--nthreads", "1",
                                         "--no-dashboard"], stdout=logs, stderr=logs,
                                        cwd=tmp_path))
        return started, json.loads(address_file.read_text())["address"]

    first, address = cluster("first")
    try:
        # (the client tries to reconnect for the connect timeout: the default 5 s)
        sweep = subprocess.Popen([str(QUADCOSIM), "sweep", str(campaign_file), "--out",
                                  str(folder), "--scheduler", address, "--no-plots",
                                  "--no-progress"], cwd=root, text=True,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 60
        while len(table_rows(folder)) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        first[0].kill()  # the scheduler dies mid-campaign
        _, err = sweep.communicate(timeout=120)
    finally:
        for proc in first:
            proc.kill()
            proc.wait()
    lines = err.strip().splitlines()
    assert sweep.returncode == 3 and len(lines) == 1, err
    assert "lost the scheduler" in lines[0] and "--resume goes on" in lines[0]
    written = table_rows(folder)
    assert 3 <= len(written) < SWEEP_SAMPLES
    second, address = cluster("second")
    try:
        done = subprocess.run([str(QUADCOSIM), "sweep", str(campaign_file), "--out",
                               str(folder), "--scheduler", address, "--resume",
                               "--connect-timeout", "30", "--no-plots", "--no-progress"],
                              cwd=root, capture_output=True, text=True, timeout=300)
    finally:
        for proc in second:
            proc.kill()
            proc.wait()
    assert done.returncode == 0, done.stderr
    rows = table_rows(folder)
    assert sorted(r["sample"] for r in rows) == list(range(SWEEP_SAMPLES))
    assert [r for r in rows if r["sample"] in {w["sample"] for w in written}] == \
        sorted(written, key=lambda r: r["sample"])

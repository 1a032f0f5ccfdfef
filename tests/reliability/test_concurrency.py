"""Two commands into one output folder at once: one is refused with one line (exit 2), the
other's results are complete and consistent.

Both are real processes. The second one starts only once the kernel lists the first one's
lock on the folder (``/proc/locks``, read without taking the lock), and the first one holds
it for seconds (a 200 s scenario, a campaign of 8 samples), so the second one meets the lock
whatever the machine's speed: an earlier version started both together and timed the
overlap, which the speed work made too short for a run and a sweep.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest

from quadcosim.orchestrator.tables import read_table

from .conftest import CAMPAIGN_BASE, QUADCOSIM, short_scenario, snapshot, write_campaign, write_toml

REFUSED = "another quadcosim run is writing there"


def start(argv: list, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([str(QUADCOSIM), *map(str, argv)], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def holds_lock(proc: subprocess.Popen, folder: Path) -> bool:
    """Whether the kernel lists a lock of ``proc`` on ``folder`` (``/proc/locks`` lines are
    ``id: FLOCK ADVISORY WRITE pid major:minor:inode start end``)."""
    if not folder.is_dir():
        return False
    inode = folder.stat().st_ino
    for line in Path("/proc/locks").read_text().splitlines():
        fields = line.split()
        if "->" in fields:  # a process waiting for the lock, not holding it
            continue
        if len(fields) >= 6 and fields[4] == str(proc.pid) \
                and int(fields[5].rsplit(":", 1)[1]) == inode:
            return True
    return False


def one_after_the_other(first: list, second: list, out: Path,
                        cwd: Path) -> list[subprocess.CompletedProcess]:
    """Start ``first``, wait until it holds the lock on ``out``, then start ``second``."""
    holder = start(first, cwd)
    deadline = time.monotonic() + 120
    while not holds_lock(holder, out):
        assert holder.poll() is None, f"{first} ended before it locked {out}: " \
            f"{holder.communicate()}"
        assert time.monotonic() < deadline, f"{first} did not lock {out} in 120 s"
        time.sleep(0.005)
    late = start(second, cwd)
    done = []
    for proc, argv in ((holder, first), (late, second)):
        out_text, err = proc.communicate(timeout=300)
        done.append(subprocess.CompletedProcess(argv, proc.returncode, out_text, err))
    assert done[1].returncode == 2, "the second command was not refused"
    return done


def refused_and_winner(done: list[subprocess.CompletedProcess]):
    """The refused process and the one that ran, checking the refusal is one line."""
    codes = sorted(d.returncode for d in done)
    assert codes == [0, 2], [(d.returncode, d.stderr) for d in done]
    refused = next(d for d in done if d.returncode == 2)
    winner = next(d for d in done if d.returncode == 0)
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and REFUSED in lines[0], refused.stderr
    assert "Traceback" not in winner.stderr, winner.stderr
    return refused, winner


@pytest.fixture(scope="module")
def long_scenario(tmp_path_factory, project_fmus) -> Path:
    root = tmp_path_factory.mktemp("concurrent")
    return write_toml(root / "long.toml", short_scenario(
        name="long", stop_time=200.0, metrics={"window": [0.0, 200.0]},
        # one row in 10: the rows check stays about the 200 s, not about a big file
        record={"interval": 0.02}))


@pytest.mark.parametrize("round_", range(3))
def test_two_runs_into_one_folder(long_scenario, tmp_path, round_):
    out = tmp_path / "out"
    argv = ["run", long_scenario, "--out", out, "--no-plots", "--no-progress"]
    refused, _ = refused_and_winner(one_after_the_other(argv, argv, out, tmp_path))
    assert str(out) in refused.stderr
    summary = json.loads((out / "summary.json").read_text())
    times, _ = read_table(out / "results.csv")
    rows = 10001  # 200 s recorded every 20 ms
    assert summary["status"] == "complete" and summary["run"]["rows"] == times.size == rows
    assert (times[1:] > times[:-1]).all() and times[-1] == pytest.approx(200.0)
    assert set(snapshot(out)) == {"results.csv", "summary.json"}  # no partial file left


def campaign_of_8(folder: Path) -> Path:
    """A campaign of 8 samples of a 10 s run: some 8 s of samples on one worker, so that
    the second command meets the lock even when its own start-up (Dask's import, on a
    machine busy with another test worker) takes seconds. With 2 s samples (3 s in all) a
    second sweep started under load found the first one already done."""
    return write_campaign(folder, "together", 8, 5,
                          {"plant.Izz": {"distribution": "uniform", "relative": 0.2}},
                          base={**CAMPAIGN_BASE, "stop_time": 10.0,
                                "metrics": {"window": [0.0, 10.0]}})


def test_two_sweeps_into_one_folder(project_fmus, tmp_path):
    from quadcosim.campaigns.files import read_samples

    campaign = campaign_of_8(tmp_path)
    out = tmp_path / "out"
    argv = ["sweep", campaign, "--out", out, "--workers", "1", "--no-plots", "--no-progress"]
    refused_and_winner(one_after_the_other(argv, argv, out, tmp_path))
    _, rows = read_samples(out / "samples.csv")
    assert sorted(r["sample"] for r in rows) == list(range(8))
    assert all(r["status"] == "ok" for r in rows)
    assert json.loads((out / "campaign.json").read_text())["ok"] == 8


def test_a_run_and_a_sweep_into_one_folder(long_scenario, tmp_path):
    """The lock is the folder's, whatever the command."""
    campaign = campaign_of_8(tmp_path)
    out = tmp_path / "out"
    run = ["run", long_scenario, "--out", out, "--no-plots", "--no-progress"]
    sweep = ["sweep", campaign, "--out", out, "--workers", "1", "--no-plots",
             "--no-progress"]
    # the sweep first: it locks the folder before its cluster starts, and holds it longer
    refused_and_winner(one_after_the_other(sweep, run, out, tmp_path))

"""Two commands into one output folder at once: one is refused with one line (exit 2), the
other's results are complete and consistent.

Both are real processes started together; the runs are long enough (a 20 s scenario, a
campaign of 8 samples) that they overlap whatever the start-up jitter, so the second one
meets the first one's lock on the folder.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from quadcosim.orchestrator.tables import read_table

from .conftest import short_scenario, snapshot, write_toml

QUADCOSIM = Path(sys.executable).with_name("quadcosim")
REFUSED = "another quadcosim run is writing there"


def start_together(argvs: list[list], cwd: Path) -> list[subprocess.CompletedProcess]:
    processes = [subprocess.Popen([str(QUADCOSIM), *map(str, argv)], cwd=cwd, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)
                 for argv in argvs]
    done = []
    for proc, argv in zip(processes, argvs):
        out, err = proc.communicate(timeout=300)
        done.append(subprocess.CompletedProcess(argv, proc.returncode, out, err))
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
        name="long", stop_time=20.0, metrics={"window": [0.0, 20.0]}))


@pytest.mark.parametrize("round_", range(3))
def test_two_runs_into_one_folder(long_scenario, tmp_path, round_):
    out = tmp_path / "out"
    argv = ["run", long_scenario, "--out", out, "--no-plots", "--no-progress"]
    refused, _ = refused_and_winner(start_together([argv, argv], tmp_path))
    assert str(out) in refused.stderr
    summary = json.loads((out / "summary.json").read_text())
    time, columns = read_table(out / "results.csv")
    rows = 10001  # 20 s recorded every 2 ms
    assert summary["status"] == "complete" and summary["run"]["rows"] == time.size == rows
    assert (time[1:] > time[:-1]).all() and time[-1] == pytest.approx(20.0)
    assert set(snapshot(out)) == {"results.csv", "summary.json"}  # no partial file left


def write_campaign(folder: Path) -> Path:
    """A campaign of 8 samples of a 2 s run (some 3 s of samples on one worker)."""
    write_toml(folder / "base.toml", short_scenario(name="sampled", stop_time=2.0,
                                                    metrics={"window": [0.0, 2.0]}))
    return write_toml(folder / "campaign.toml", {
        "name": "together", "scenario": "base.toml", "samples": 8, "seed": 5,
        "metrics": ["position.rmse_3d_m"],
        "parameters": {"plant.Izz": {"distribution": "uniform", "relative": 0.2}}})


def test_two_sweeps_into_one_folder(long_scenario, tmp_path):
    from quadcosim.campaigns.files import read_samples

    campaign = write_campaign(tmp_path)
    out = tmp_path / "out"
    argv = ["sweep", campaign, "--out", out, "--workers", "1", "--no-plots", "--no-progress"]
    refused_and_winner(start_together([argv, argv], tmp_path))
    _, rows = read_samples(out / "samples.csv")
    assert sorted(r["sample"] for r in rows) == list(range(8))
    assert all(r["status"] == "ok" for r in rows)
    assert json.loads((out / "campaign.json").read_text())["ok"] == 8


def test_a_run_and_a_sweep_into_one_folder(long_scenario, tmp_path):
    """The lock is the folder's, whatever the command."""
    campaign = write_campaign(tmp_path)
    out = tmp_path / "out"
    run = ["run", long_scenario, "--out", out, "--no-plots", "--no-progress"]
    sweep = ["sweep", campaign, "--out", out, "--workers", "1", "--no-plots",
             "--no-progress"]
    refused_and_winner(start_together([run, sweep], tmp_path))

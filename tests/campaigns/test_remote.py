"""A real ``dask scheduler`` and two ``dask worker`` processes on loopback give exactly the
results of the embedded LocalCluster, without any of the driver's files."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadcosim.campaigns.execute import prepare, run_campaign
from quadcosim.campaigns.spec import load_campaign

DASK = str(Path(sys.executable).with_name("dask"))
START_TIMEOUT_S = 60
STOP_TIMEOUT_S = 10


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_port(port: int, process: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"dask scheduler exited with {process.returncode}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise TimeoutError(f"no scheduler on port {port} after {timeout} s")


def stop(processes: list[subprocess.Popen]) -> None:
    """SIGTERM each process group we started, then SIGKILL what is left."""
    for p in processes:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in processes:
        try:
            p.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=STOP_TIMEOUT_S)


@pytest.fixture
def loopback_cluster(tmp_path):
    """``tcp://127.0.0.1:PORT`` of a scheduler with two single-threaded workers, each started
    in a folder of its own (not the repository), cleaned up whatever happens."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("QUADCOSIM_")}
    logs = tmp_path / "logs"
    logs.mkdir()
    processes: list[subprocess.Popen] = []

    def start(args, cwd: Path, log: str) -> subprocess.Popen:
        cwd.mkdir(parents=True, exist_ok=True)
        process = subprocess.Popen([DASK, *args], cwd=cwd, env=env, start_new_session=True,
                                   stdout=open(logs / log, "wb"), stderr=subprocess.STDOUT)
        processes.append(process)
        return process

    try:
        scheduler = start(["scheduler", "--host", "127.0.0.1", "--port", str(port),
                           "--no-dashboard"], tmp_path / "scheduler", "scheduler.log")
        wait_for_port(port, scheduler, START_TIMEOUT_S)
        for i in range(2):
            workdir = tmp_path / f"worker{i}"
            start(["worker", f"tcp://127.0.0.1:{port}", "--nthreads", "1", "--nworkers", "1",
                   "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(workdir),
                   "--death-timeout", str(START_TIMEOUT_S), "--name", f"loopback-{i}"],
                  workdir, f"worker{i}.log")
        from distributed import Client

        with Client(f"tcp://127.0.0.1:{port}", timeout=START_TIMEOUT_S) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield f"tcp://127.0.0.1:{port}"
    finally:
        stop(processes)


def test_remote_cluster_equals_local_cluster(tmp_path, short_scenario, loopback_cluster,
                                             comparable):
    campaign = load_campaign(scenario=short_scenario, samples=5, seed=11, parameters={
        "plant.Ixx": {"distribution": "uniform", "relative": 0.2},
        "plant.m": {"distribution": "normal", "relative_std": 0.05},
        "events[1].value": {"distribution": "uniform", "low": 0.5, "high": 1.5},
    })
    plan = prepare(campaign)
    local = run_campaign(plan, tmp_path / "local", n_workers=2, progress=False, plots=False)

    # Nothing the driver has on disk is needed any more: the scenario and FMUs are gone.
    shutil.rmtree(short_scenario.parent)
    remote = run_campaign(plan, tmp_path / "remote", scheduler=loopback_cluster,
                          progress=False, plots=False)

    assert remote.workers == 2 and local.workers == 2
    assert [r["status"] for r in remote.rows] == ["ok"] * 5, [r["reason"] for r in remote.rows]
    assert comparable(remote.rows) == comparable(local.rows)  # bit for bit
    # the samples really ran on both loopback workers (distinct processes)
    assert len({r["worker"] for r in remote.rows}) == 2
    assert (tmp_path / "remote" / "samples.csv").read_text().count("\n") == 6
    assert (tmp_path / "remote" / "campaign.json").is_file()

"""The paper run has the same bits in every process, whatever BLAS kernel or thread count the
process's environment makes OpenBLAS pick (docs/performance.md, "Bits that do not depend on
the process").

Each setting below is given to child processes only (this process's environment is not
changed): the in-process loop, quadcosim's master (``quadcosim run``), the plain C host
(fmus/host/minimal_host.c, no Python in its environment) and libcosim (through
tests/fmus/hostrun.py). Every run under every setting must equal the same host's run under
the first setting to the last bit — and the in-process loop, the master and the C host must
equal each other. A canary product computed with numpy's ``@`` in the same children shows
that the settings do change BLAS's rounding: without the fixed-order arithmetic of
``quadcosim.models.fixed_order`` the runs differed by 4.4e-16 from t = 0.201 s on.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from quadcosim.interop import export_ssp
from quadcosim.models.parameters import paper_disturbances
from quadcosim.orchestrator.tables import read_table
from quadcosim.paper.project import load

from .conftest import HOSTRUN
from .test_hosts import PAPER, STATE, STEPS, _events

#: The process settings: OpenBLAS's own choice of kernel first (the baseline), then three
#: other kernels every x86-64 CPU with AVX2 runs (Haswell fuses multiply-adds, the other two
#: do not), then one and two BLAS threads.
SETTINGS = {
    "default": {},
    "OPENBLAS_CORETYPE=Haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "OPENBLAS_CORETYPE=Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "OPENBLAS_CORETYPE=Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "OPENBLAS_NUM_THREADS=1": {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    "OPENBLAS_NUM_THREADS=2": {"OPENBLAS_NUM_THREADS": "2", "OMP_NUM_THREADS": "2"},
}
#: Variables that choose the BLAS kernel or its threads: none is inherited from CI's shell.
BLAS_VARIABLES = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OPENBLAS_NUM_THREADS",
                  "OMP_NUM_THREADS", "GOTO_NUM_THREADS", "OPENBLAS_VERBOSE")


def environment(base: dict[str, str], setting: dict[str, str]) -> dict[str, str]:
    """``base`` without any BLAS variable, plus the setting's."""
    return {**{k: v for k, v in base.items() if k not in BLAS_VARIABLES}, **setting}


def run(args, env, cwd=None) -> subprocess.CompletedProcess:
    done = subprocess.run([str(a) for a in args], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, f"{args[:3]}: exit {done.returncode}\n{done.stderr[-3000:]}"
    return done


@pytest.fixture(scope="module")
def runs(minimal_host, extracted, clean_environment, tmp_path_factory):
    """Every host under every setting, two processes at a time: {setting: {host: value}}."""
    tmp = tmp_path_factory.mktemp("bits")
    scenario = load(PAPER)
    ssp = export_ssp(scenario, tmp / "paper.ssp")
    events = json.dumps(_events(scenario, scenario.base_step))
    disturbances = [f"{d.time}:{d.channel}={d.value}" for d in paper_disturbances()]

    def one(name: str, setting: dict[str, str]) -> dict:
        folder = tmp / name.replace("=", "-")
        folder.mkdir()
        python = environment(dict(os.environ), setting)
        probe = run([sys.executable, Path(__file__).with_name("blas_probe.py"),
                     folder / "inprocess.npy"], python)
        run([sys.executable, "-m", "quadcosim", "run", PAPER, "--out", folder / "master",
             "--no-progress", "--no-plots"], python)
        host = run([minimal_host, "loop", extracted["QuadrotorPlant"],
                    extracted["ESSPCController"], extracted["HinfAttitudeController"], 40,
                    *disturbances], environment(clean_environment(folder), setting))
        run([sys.executable, HOSTRUN, "loop", "libcosim", ssp, STEPS, events,
             folder / "libcosim.npy"], {**python, "TMPDIR": str(folder)})
        time, columns = read_table(folder / "master" / "results.csv")
        return {"probe": json.loads(probe.stdout.splitlines()[-1]),
                "inprocess": np.load(folder / "inprocess.npy"),
                "master": np.column_stack([time] + [columns[f"plant.{s}"] for s in STATE]),
                "master csv": (folder / "master" / "results.csv").read_bytes(),
                "metrics": json.loads((folder / "master" / "summary.json").read_text())["metrics"],
                "C host": np.loadtxt(host.stdout.splitlines()),
                "libcosim": np.load(folder / "libcosim.npy")}

    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(one, name, setting) for name, setting in SETTINGS.items()}
        return {name: future.result() for name, future in futures.items()}


def bits(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)


def test_the_settings_do_change_what_blas_computes(runs):
    """Not a vacuous test: the children picked at least three OpenBLAS kernels, and the same
    product computed with numpy's ``@`` gave different bits under them."""
    cores = {name: tuple(r["probe"]["cores"]) for name, r in runs.items()}
    assert len(set(cores.values())) >= 3, cores
    assert runs["OPENBLAS_CORETYPE=Haswell"]["probe"]["cores"] == ["Haswell"]
    assert runs["OPENBLAS_NUM_THREADS=1"]["probe"]["threads"] == [1]
    assert len({r["probe"]["canary"] for r in runs.values()}) >= 2


@pytest.mark.parametrize("host", ["inprocess", "master", "C host", "libcosim"])
def test_every_host_gives_the_same_bits_under_every_setting(runs, host):
    reference = runs["default"][host]
    assert reference.shape[0] == STEPS + 1
    for name, r in runs.items():
        assert np.array_equal(bits(r[host]), bits(reference)), f"{host} under {name}"


def test_the_master_writes_the_same_results_and_metrics_under_every_setting(runs):
    files = {name: r["master csv"] for name, r in runs.items()}
    assert len(set(files.values())) == 1, [name for name, f in files.items()
                                          if f != files["default"]]
    metrics = {name: json.dumps(r["metrics"], sort_keys=True) for name, r in runs.items()}
    assert len(set(metrics.values())) == 1, metrics


def test_in_process_master_and_c_host_are_the_same_run(runs):
    for name, r in runs.items():
        assert np.array_equal(bits(r["master"]), bits(r["inprocess"])), name
        assert np.array_equal(bits(r["C host"]), bits(r["inprocess"])), name

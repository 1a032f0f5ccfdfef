"""The FMUs in other FMI hosts, as a user runs them (docs/hosts.md): FMPy, libcosim
(libcosimpy 0.0.6), ecos (ecospy 0.7.2 and its ``ecos`` command line), fmu-manipulation-
toolbox's checker. Every host runs in a subprocess (tests/fmus/hostrun.py), so that a crash
is a failed test. The long runs start together (two cores) and are compared afterwards.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import json
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadcosim.interop import export_ssp
from quadcosim.models.esspc import ESSPCController as ESSPCModel
from quadcosim.models.hinf import HinfAttitudeController as HinfModel
from quadcosim.models.metrics import position_metrics
from quadcosim.models.parameters import STATE_NAMES, ESSPCParameters, HinfParameters
from quadcosim.models.plant import QuadrotorPlant as PlantModel
from quadcosim.models.trajectories import Helix
from quadcosim.orchestrator.tables import read_table
from quadcosim.paper.project import load

from ..conftest import copy_archive

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper.toml"
STATE = list(STATE_NAMES)  # the plant's outputs, in their order
STEPS = 40000  # the paper's 40 s at the base step of 1 ms


def expected_single_steps() -> dict:
    """Inputs, and the outputs after one 1 ms step from t = 0, of each FMU, from the models."""
    state = PlantModel().step(1e-3, 7.5, (1e-3, 0.0, 0.0), (0.2, 0.0, 0.0))
    measured = dict.fromkeys(STATE, 0.0) | {"x": 0.1, "z": 0.6, "psi": 0.4}
    mpc = ESSPCModel(ESSPCParameters(), Helix()).compute(0.0, list(measured.values()))
    tau = HinfModel(HinfParameters(), 1e-3).compute((0.05, 0.0, 0.0), (0.01, 0.0, 0.0),
                                                    (0.0, 0.0, 0.2))
    return {
        "QuadrotorPlant": {"inputs": {"U1": 7.5, "tau_phi": 1e-3, "dist_fx": 0.2},
                           "outputs": {"x": state[0], "z": state[2], "phi": state[6]}},
        "ESSPCController": {"inputs": {"x": 0.1, "z": 0.6, "psi": 0.4},
                            "outputs": {"U1": mpc.U1, "phi_ref": mpc.phi_ref,
                                        "theta_ref": mpc.theta_ref}},
        "HinfAttitudeController": {"inputs": {"phi_ref": 0.05, "phi": 0.01, "dpsi": 0.2},
                                   "outputs": {"tau_phi": tau[0], "tau_psi": tau[2]}},
    }


@pytest.mark.parametrize("host", ["fmpy", "libcosim", "ecos"])
def test_free_and_reload_in_every_order(host, fmus, start_hostrun, tmp_path):
    """Each of the 6 orders of the three FMUs, 10 cycles: load (a fresh extraction), set
    inputs, step, check the outputs against the models, free, the folder removed (the host
    removes it; checked). Any of them after any other, in one process."""
    process = start_hostrun(["reload", host, Path(fmus["QuadrotorPlant"]).parent, 10,
                             json.dumps(expected_single_steps())], tmp_path / "tmp")
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, f"{host} exited with {process.returncode}: {out}{err[-3000:]}"
    assert out.strip() == "ok 180"


# ------------------------------------------------------------------ the 40 s paper loop

def _events(scenario, base_step: float) -> list:
    events = []
    for event in scenario.events:
        assert event.action == "set", event  # the paper's disturbance steps
        events.append([round(event.time / base_step), *event.variable, event.value])
    return events


def _ecos_command_line(tmp: Path) -> Path:
    """ecos' command-line host from the ecospy wheel, which ships it without the executable
    bit."""
    tmp.mkdir(parents=True, exist_ok=True)
    package = importlib.util.find_spec("ecospy")  # not imported: it needs libtbb loaded first
    assert package is not None, "ecospy is not installed"
    binary = shutil.copy(Path(package.origin).parent / "binaries" / "ecos", tmp / "ecos")
    Path(binary).chmod(0o755)
    return Path(binary)


ECOS_CSV_CONFIG = """<?xml version="1.0" encoding="UTF-8"?>
<ecos:CsvConfig xmlns:ecos="http://github.com/Ecos-platform/libecos/resources/schema/CsvConfig">
  <ecos:components><ecos:component name="plant">{}</ecos:component></ecos:components>
</ecos:CsvConfig>
""".format("".join(f'<ecos:variable name="{n}"/>' for n in STATE))


def with_step_size_hint(ssp: Path, component: str, step: float, out: Path) -> Path:
    """A copy of ``ssp`` whose ``component`` carries an OSP StepSizeHint of ``step``."""
    from lxml import etree

    from quadcosim.interop.common import OSP_ANNOTATION, OSP_NAMESPACE

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}

    def edit(name: str, data: bytes) -> bytes:
        if name != "SystemStructure.ssd":
            return data
        root = etree.fromstring(data)
        element = root.find(f".//ssd:Component[@name='{component}']", ns)
        annotations = etree.SubElement(element, f"{{{ns['ssd']}}}Annotations")
        annotation = etree.SubElement(annotations, f"{{{ns['ssc']}}}Annotation",
                                      type=OSP_ANNOTATION)
        etree.SubElement(annotation, f"{{{OSP_NAMESPACE}}}StepSizeHint", value=str(step))
        return etree.tostring(root, xml_declaration=True, encoding="UTF-8")

    return copy_archive(ssp, out, edit=edit)


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory, start_hostrun, clean_environment):
    """Every 40 s run, started together: the exported paper SSP with its disturbance steps in
    libcosim and in ecospy; the SSP exported without events in libcosim, ecospy and ecos'
    command line (clean environment: no Python variables, only libtbb's folder for ecos
    itself); quadcosim's Jacobi master with and without events."""
    tmp = tmp_path_factory.mktemp("paper_runs")
    scenario = load(PAPER)
    with_events = export_ssp(scenario, tmp / "paper.ssp")
    without = export_ssp(load(PAPER, ("events=[]",)), tmp / "paper-no-events.ssp")
    events = json.dumps(_events(scenario, scenario.base_step))
    at_sample_time = with_step_size_hint(with_events, "mpc", 0.2, tmp / "paper-mpc-0.2.ssp")
    started = {"libcosim mpc 0.2": start_hostrun(
        ["loop", "libcosim", at_sample_time, STEPS, events, tmp / "libcosim-mpc-0.2.npy"],
        tmp / "libcosim-mpc-0.2")}
    for host in ("libcosim", "ecos"):
        started[f"{host} events"] = start_hostrun(
            ["loop", host, with_events, STEPS, events, tmp / f"{host}-events.npy"],
            tmp / f"{host}-events")
        started[host] = start_hostrun(["loop", host, without, STEPS, "[]", tmp / f"{host}.npy"],
                                      tmp / host)
    cli = _ecos_command_line(tmp / "cli")
    (tmp / "cli" / "plant.xml").write_text(ECOS_CSV_CONFIG)
    env = clean_environment(tmp / "cli", LD_LIBRARY_PATH=str(Path(sys.prefix) / "lib"),
                            TMPDIR=str(tmp / "cli"))
    started["ecos command line"] = subprocess.Popen(
        [str(cli), "simulate", "--path", str(without), "--stopTime", "40", "--stepSize", "0.001",
         "--csvConfig", "plant.xml"], cwd=tmp / "cli", env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    for name, overrides in (("jacobi events", []), ("jacobi", ["--set", "events=[]"])):
        started[name] = subprocess.Popen(
            [sys.executable, "-m", "quadcosim", "run", str(PAPER), "--algorithm", "jacobi",
             *overrides, "--out", str(tmp / name.replace(" ", "-")), "--no-progress",
             "--no-plots"], text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    logs = {}
    for name, process in started.items():
        out, err = process.communicate(timeout=600)
        logs[name] = out + (err or "")
        assert process.returncode == 0, f"{name}: exit {process.returncode}\n{logs[name][-3000:]}"
    runs = {name: np.load(tmp / f"{name.replace(' ', '-')}.npy")
            for name in ("libcosim events", "ecos events", "libcosim", "ecos",
                         "libcosim mpc 0.2")}
    for name in ("jacobi events", "jacobi"):
        _, columns = read_table(tmp / name.replace(" ", "-") / "results.csv")
        runs[name] = np.column_stack([columns[f"plant.{s}"] for s in STATE])
    with open(tmp / "cli" / "paper-no-events.csv") as f:
        runs["ecos command line"] = list(csv.DictReader(f, skipinitialspace=True))
    return runs, logs


def position_rmse(states: np.ndarray) -> float:
    """3-D position RMSE over the paper's window [10, 40] s against the helix (m)."""
    time = np.arange(len(states)) * 1e-3
    columns = {f"plant.{n}": states[:, i] for i, n in enumerate(STATE[:3])}
    return position_metrics(time, columns, Helix(), (10.0, 40.0))["rmse_3d_m"]


def test_libcosim_and_ecos_run_the_paper_loop_with_its_disturbance_steps(paper_runs):
    """40 s, the three FMUs stepped at the base step the SSP's OSP annotation gives (libcosim
    reads it itself), the paper's moment steps at 5, 15 and 25 s: libcosim and ecos agree to
    1e-9, and both are within 1 mm of quadcosim's Jacobi master (same exchange delay of one
    1 ms step; the difference is the initialisation, see docs/hosts.md)."""
    runs, _ = paper_runs
    libcosim, ecos, ours = runs["libcosim events"], runs["ecos events"], runs["jacobi events"]
    assert libcosim.shape == ecos.shape == ours.shape == (STEPS + 1, 12)
    assert np.abs(libcosim - ecos).max() < 1e-9
    gap = np.linalg.norm(libcosim[:, :3] - ours[:, :3], axis=1)
    assert 1e-5 < gap.max() < 1e-3  # measured 0.24 mm, at t = 0.47 s
    assert gap[-1] < 1e-6  # the initial difference has decayed
    # the disturbances act: the yaw step at 5 s moves psi away from its reference
    assert np.abs(libcosim[5000:5200, 8] - math.pi / 3).max() > 1e-3
    assert abs(position_rmse(libcosim) - position_rmse(ours)) < 1e-5
    assert 0.018 < position_rmse(libcosim) < 0.022  # the paper loop's tracking (0.0197 m)


def test_a_standard_master_stepping_the_esspc_at_its_sample_time_is_one_period_late(
        paper_runs):
    """Why the hint is the base step: libcosim stepping the E-SSPC FMU at T = 0.2 s (an OSP
    StepSizeHint of 0.2) publishes each command at the end of that step, one period late;
    the tracking error grows from 0.0198 m to 0.054 m RMSE, 0.10 m from the 1 ms run."""
    runs, _ = paper_runs
    late, base = runs["libcosim mpc 0.2"], runs["libcosim events"]
    assert position_rmse(late) > 0.05 > 0.025 > position_rmse(base)
    assert np.linalg.norm(late[:, :3] - base[:, :3], axis=1).max() > 0.09


def test_ecos_command_line_runs_the_exported_ssp_in_a_clean_environment(paper_runs):
    """``ecos simulate`` (a C++ program without Python) on the SSP exported without events,
    in an environment without LD_PRELOAD, PYTHONHOME, PYTHONPATH or VIRTUAL_ENV: it writes
    the same 40 s as ecospy to the 6 decimals its CSV has, ecospy equals libcosim
    to 1e-9, and the path is within 1 mm of quadcosim's Jacobi run."""
    runs, logs = paper_runs
    rows = runs["ecos command line"]
    assert "100% complete" in logs["ecos command line"]
    assert "error" not in logs["ecos command line"].lower()
    assert len(rows) == STEPS + 1
    printed = np.array([[float(r[f"plant::{n}[REAL]"]) for n in STATE] for r in rows])
    ecos, libcosim, ours = runs["ecos"], runs["libcosim"], runs["jacobi"]
    # ecos' CSV writer prints each double with 6 decimals (fixed): compare as printed
    mismatches = [(k, n) for k, r in enumerate(rows) for i, n in enumerate(STATE)
                  if r[f"plant::{n}[REAL]"] != f"{ecos[k, i]:.6f}"]
    assert mismatches == []
    assert np.abs(printed - libcosim).max() <= 5e-7 + 1e-12
    assert np.abs(ecos - libcosim).max() < 1e-9
    gap = np.linalg.norm(printed[:, :3] - ours[:, :3], axis=1)
    assert gap.max() < 1e-3  # measured 0.23 mm at t = 0.47 s, from the initialisation
    assert np.abs(printed[:, 2]).max() > 4.0  # the helix climbs to z = 5 m: not zeros


def test_fmu_manipulation_toolbox_finds_each_fmu_compliant(fmus):
    for path in fmus.values():
        done = subprocess.run([str(Path(sys.executable).parent / "fmutool"), "-input", str(path),
                               "-check"], capture_output=True, text=True, timeout=120)
        text = done.stdout + done.stderr
        assert done.returncode == 0, text
        assert "This FMU seems to be compliant with FMI-2.0." in text, text
        assert "No semantic error against the FMI-2 standard." in text, text


def test_fmpy_simulate_command_line(fmus, tmp_path):
    """``fmpy simulate`` with an input table (docs/hosts.md): the plant at hover thrust and a
    ramp of the roll moment, against the model stepped directly."""
    table = tmp_path / "input.csv"
    table.write_text('"time","U1","tau_phi"\n0,7.2594,0\n1,7.2594,0.001\n')
    out = tmp_path / "out.csv"
    done = subprocess.run([str(Path(sys.executable).parent / "fmpy"), "simulate",
                           str(fmus["QuadrotorPlant"]), "--input-file", str(table),
                           "--output-interval", "0.001", "--stop-time", "1",
                           "--output-file", str(out)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    result = np.genfromtxt(out, delimiter=",", names=True)
    plant = PlantModel()
    for k in range(1000):  # FMPy interpolates the input linearly at each point t_k
        state = plant.step(1e-3, 7.2594, (1e-3 * k * 1e-3, 0.0, 0.0))
    assert result["time"][-1] == pytest.approx(1.0)
    np.testing.assert_allclose([result[n][-1] for n in STATE], state, rtol=0, atol=1e-12)


def test_host_versions_are_the_pinned_ones():
    """The versions docs/hosts.md reports measurements for."""
    import importlib.metadata as metadata

    assert metadata.version("libcosimpy") == "0.0.6"
    assert metadata.version("ecospy") == "0.7.2"
    assert metadata.version("fmu-manipulation-toolbox") == "2.0"


def test_exported_ssp_gives_other_masters_the_base_step(tmp_path):
    """The OSP annotations libcosim's and ecos' SSP readers take: the base step as the fixed-
    step algorithm's step; no StepSizeHint for the FMUs that step at it (the plant, and the
    controllers, which sample themselves: the vendor annotation); a hint for an FMU that is
    not sampled-data and steps slower (here the plant at 2 ms)."""
    from lxml import etree

    from quadcosim.interop.common import OSP_NAMESPACE

    scenario = load(PAPER)
    plant = dataclasses.replace(scenario.instances["plant"], step=0.002, ratio=2)
    scenario = dataclasses.replace(scenario, instances={**scenario.instances, "plant": plant})
    with zipfile.ZipFile(export_ssp(scenario, tmp_path / "x.ssp")) as archive:
        root = etree.fromstring(archive.read("SystemStructure.ssd"))
    osp = {"osp": OSP_NAMESPACE}
    algorithm = root.findall(".//osp:Algorithm/osp:FixedStepAlgorithm", osp)
    assert [a.get("baseStepSize") for a in algorithm] == ["0.001"]
    hints = {element.getparent().getparent().getparent().get("name"): element.get("value")
             for element in root.iterfind(".//osp:StepSizeHint", osp)}
    assert hints == {"plant": "0.002"}
    assert scenario.instances["mpc"].step == 0.2  # quadcosim's own master keeps T

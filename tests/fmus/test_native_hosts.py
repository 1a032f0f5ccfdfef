"""The native FMUs (build/fmus/native/, docs/fmus.md) in the users' world (docs/hosts.md):

* libcosim (libcosimpy 0.0.6) and ecos (ecospy 0.7.2) run the paper loop of the SSP exported
  with the native FMI 2.0 FMUs, with its disturbance steps, as test_hosts.py runs the
  pythonfmu one, and equal that run in the same host bit for bit; ecos also with the native
  FMI 3.0 FMUs; libcosim refuses FMI 3.0 (its importer knows FMI 1.0 and 2.0 only);
* ``ecos simulate`` (no Python) on the native SSP in an environment of nothing but ecos' own
  needs writes the same file as on the pythonfmu one;
* fmu-manipulation-toolbox's checker finds all 8 native FMUs compliant with their FMI version;
* the plain C host (fmus/host/minimal_host.c) built for FMI 2.0 and for FMI 3.0 runs the paper
  loop of the three native FMUs: FMI 3.0 = FMI 2.0 = the in-process loop, bit for bit;
* fmusim, the Modelica Association's simulator (third_party/fmusim/, built by
  tests/fmus/fmusim_build.py), runs all 8 and writes what FMPy's simulate_fmu gives;
* no Python anywhere: the C host and the native FMUs in a chroot that holds only the host, the
  extracted FMUs and the C runtime, bit for bit the normal run;
* Windows: the C host cross-compiled with mingw-w64 runs the win64 binaries under Wine, within
  1e-9 (relative to each state's range) of the Linux run.

Every long run starts together in one fixture (two cores) and is compared afterwards; a test
whose tool is missing fails, naming what to install (``make test`` installs it).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from quadcosim.fmus.native.build import NATIVE_FMUS, PLATFORM_FOLDERS
from quadcosim.interop import export_ssp
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.parameters import paper_disturbances
from quadcosim.paper.project import load

from ..conftest import copy_archive
from . import native_hosts
from .test_hosts import ECOS_CSV_CONFIG, PAPER, STATE, STEPS, _ecos_command_line, _events

LOOP = ("QuadrotorPlant", "ESSPCController", "HinfAttitudeController")  # the host's order
ALL = sorted(NATIVE_FMUS)
VERSIONS = ("2.0", "3.0")
CASES = [(name, version) for name in ALL for version in VERSIONS]
IDS = [f"{name}-fmi{version[0]}" for name, version in CASES]
FMUSIM_BUILD = Path(__file__).resolve().parent / "fmusim_build.py"
#: fmusim's runs: 1 s at 1 ms; the plant with thrust, a roll moment and a force disturbance
FMUSIM_STOP = 1.0
START_VALUES = {"QuadrotorPlant": {"U1": 7.5, "tau_phi": 1e-3, "dist_fx": 0.2}}


@dataclass
class Run:
    """A finished process: its exit status and what it wrote."""
    returncode: int
    out: str
    err: str

    def check(self, name: str) -> str:
        assert self.returncode == 0, f"{name}: exit {self.returncode}\n{self.err[-3000:]}"
        return self.out


class Started:
    """Processes started together, their output in files (not pipes: none waits for a
    reader), collected at the end. A run whose tool is missing (or does not build) is a
    failed run carrying the message, so that only its own test fails."""

    def __init__(self, folder: Path):
        self.folder, self.processes, self.failed = folder, {}, {}

    def start(self, name: str, args, env, cwd=None) -> None:
        """``args`` a list, or a callable that gives it (and may fail: a missing tool)."""
        if callable(args):
            try:
                args = args()
            except (AssertionError, OSError, subprocess.CalledProcessError) as exc:
                self.failed[name] = Run(127, "", f"{name} cannot start: {exc}")
                return
        stem = self.folder / name.replace(" ", "-")
        out, err = open(f"{stem}.out", "w"), open(f"{stem}.err", "w")
        self.processes[name] = (subprocess.Popen([str(a) for a in args], env=env, cwd=cwd,
                                                 stdout=out, stderr=err, text=True),
                                out, err, stem)

    def add(self, name: str, process: subprocess.Popen) -> None:
        """A process that pipes its (short) output (tests/fmus/conftest.py's start_hostrun)."""
        self.processes[name] = (process, None, None, None)

    def wait(self, name: str) -> Run:
        if name in self.failed:
            return self.failed.pop(name)
        process, out, err, stem = self.processes.pop(name)
        if out is None:
            stdout, stderr = process.communicate(timeout=900)
            return Run(process.returncode, stdout, stderr)
        process.wait(timeout=900)
        out.close()
        err.close()
        return Run(process.returncode, Path(f"{stem}.out").read_text(errors="replace"),
                   Path(f"{stem}.err").read_text(errors="replace"))

    def wait_all(self) -> dict[str, Run]:
        return {name: self.wait(name) for name in [*self.processes, *self.failed]}


@pytest.fixture(scope="module")
def native_extracted(native_fmus, tmp_path_factory) -> dict[tuple[str, str], Path]:
    """(FMU name, FMI version) → the native FMU unzipped into a folder of its own."""
    root = tmp_path_factory.mktemp("native")
    folders = {}
    for (name, version), path in native_fmus.items():
        folders[name, version] = root / f"fmi{version[0]}" / name
        with zipfile.ZipFile(path) as archive:
            archive.extractall(folders[name, version])
    return folders


def native_ssp(native_fmus, version: str, overrides, out: Path, fmi2_ssp: Path | None = None):
    """The paper's SSP with the native FMUs: exported with them (FMI 2.0), or (FMI 3.0, which
    quadcosim's scenario loader does not read) the FMI 2.0 archive with each FMU replaced by
    its FMI 3.0 build: the same names, parameters and connections."""
    if version == "2.0":
        scenario = load(PAPER, overrides, resolver=lambda spec, base, where:
                        native_fmus[spec, "2.0"])
        return export_ssp(scenario, out)
    members = {f"resources/{name}.fmu": native_fmus[name, "3.0"].read_bytes() for name in LOOP}
    assert fmi2_ssp is not None
    with zipfile.ZipFile(fmi2_ssp) as archive:
        assert set(members) <= set(archive.namelist())
    return copy_archive(fmi2_ssp, out, edit=lambda name, data: members.get(name, data))


def loop_arguments(folders, prefix=str) -> list[str]:
    """minimal_host's ``loop`` arguments: the three FMU folders, 40 s, the paper's steps."""
    return ["loop", *(prefix(folders[name]) for name in LOOP), "40",
            *(f"{d.time}:{d.channel}={d.value}" for d in paper_disturbances())]


@pytest.fixture(scope="module")
def minimal_host3(tmp_path_factory) -> Path:
    """fmus/host/minimal_host.c compiled for FMI 3.0 (-DFMI_VERSION=3)."""
    return native_hosts.compile_host(tmp_path_factory.mktemp("host3") / "minimal_host3", "3.0")


@pytest.fixture(scope="module")
def runs(native_fmus, project_fmus, native_extracted, minimal_host, minimal_host3,
         start_hostrun, clean_environment, tmp_path_factory):
    """Every run of this module, started together (module docstring). Returns the finished
    runs by name, and the folder they wrote to."""
    tmp = tmp_path_factory.mktemp("native_hosts")
    started = Started(tmp)
    fmi2 = {name: native_extracted[name, "2.0"] for name in LOOP}
    fmi3 = {name: native_extracted[name, "3.0"] for name in LOOP}
    # Windows first (the longest: a new Wine prefix), then the C hosts on Linux
    prefix = tmp / "wine" / "prefix"
    prefix.parent.mkdir()
    wine_env = native_hosts.wine_environment(prefix)
    started.start("wine", lambda: [
        native_hosts.wine(),
        native_hosts.compile_host(tmp / "minimal_host.exe", "2.0", windows=True),
        *loop_arguments(fmi2, native_hosts.windows_path)], wine_env)
    wine_started = "wine" in started.processes
    started.start("fmusim build", [sys.executable, FMUSIM_BUILD], dict(os.environ))
    started.start("c fmi2", [minimal_host, *loop_arguments(fmi2)], clean_environment(tmp))
    started.start("c fmi3", [minimal_host3, *loop_arguments(fmi3)], clean_environment(tmp))

    def in_chroot():
        chroot = shutil.which("chroot")
        assert chroot, "the chroot test needs chroot (coreutils)"
        assert os.geteuid() == 0, "the chroot test runs as root (as CI does)"
        binaries = [folder / "binaries" / PLATFORM_FOLDERS["2.0", "linux"] / f"{name}.so"
                    for name, folder in fmi2.items()]
        root = native_hosts.chroot_root(tmp / "root", minimal_host, fmi2, binaries)
        return [chroot, root, "/minimal_host",
                *loop_arguments({n: f"/fmus/{n}" for n in LOOP})]

    started.start("chroot", in_chroot, {})
    # libcosim and ecos: the paper SSP with its disturbance steps, pythonfmu and native
    scenario = load(PAPER)
    events = json.dumps(_events(scenario, scenario.base_step))
    ssps = {"python": export_ssp(scenario, tmp / "python.ssp"),
            "fmi2": native_ssp(native_fmus, "2.0", (), tmp / "fmi2.ssp")}
    ssps["fmi3"] = native_ssp(native_fmus, "3.0", (), tmp / "fmi3.ssp", ssps["fmi2"])
    for host, kind in (("libcosim", "python"), ("libcosim", "fmi2"), ("ecos", "python"),
                       ("ecos", "fmi2"), ("ecos", "fmi3")):
        started.add(f"{host} {kind}", start_hostrun(
            ["loop", host, ssps[kind], STEPS, events, tmp / f"{host}-{kind}.npy"],
            tmp / f"{host}-{kind}"))
    started.start("libcosim answers", [sys.executable, native_hosts.__file__, "libcosim",
                                       native_fmus["QuadrotorPlant", "2.0"],
                                       native_fmus["QuadrotorPlant", "3.0"]], dict(os.environ))
    # ecos' command line on the SSPs exported without events: native and pythonfmu
    cli = _ecos_command_line(tmp / "ecos-cli")
    without = {"python": export_ssp(load(PAPER, ("events=[]",)), tmp / "paper-no-events.ssp"),
               "fmi2": native_ssp(native_fmus, "2.0", ("events=[]",),
                                  tmp / "native-no-events.ssp")}
    for kind, ssp in without.items():
        folder = tmp / f"ecos-cli-{kind}"
        folder.mkdir()
        (folder / "plant.xml").write_text(ECOS_CSV_CONFIG)
        env = clean_environment(folder, LD_LIBRARY_PATH=str(Path(sys.prefix) / "lib"),
                                TMPDIR=str(folder))
        started.start(f"ecos cli {kind}", [cli, "simulate", "--path", ssp, "--stopTime", "40",
                                           "--stepSize", "0.001", "--csvConfig", "plant.xml"],
                      env, cwd=folder)
    fmutool = Path(sys.executable).parent / "fmutool"
    for (name, version), path in native_fmus.items():
        started.start(f"fmutool {name} {version}", [fmutool, "-input", path, "-check"],
                      dict(os.environ))
    # fmusim: once built, each native FMU for 1 s
    build = started.wait("fmusim build")
    for (name, version), path in native_fmus.items():
        values = [a for n, v in START_VALUES.get(name, {}).items()
                  for a in ("--start-value", n, repr(v))]
        started.start(f"fmusim {name} {version}", lambda: [
            Path(build.check("fmusim build").strip()), "--interface-type", "cs",
            "--stop-time", FMUSIM_STOP, "--output-interval", "0.001", *values,
            "--output-file", tmp / f"fmusim-{name}-{version}.csv", path],
                      clean_environment(tmp))
    finished = started.wait_all()
    if wine_started:  # end the prefix's server
        subprocess.run([native_hosts.wineserver(), "-k"], env=wine_env, timeout=60)
    return finished, tmp


def states(text: str) -> np.ndarray:
    """minimal_host's printed table (t and the 12 states a row)."""
    return np.loadtxt(text.splitlines())


# -------------------------------------------------------------------- libcosim and ecos

@pytest.mark.parametrize("host, kind", [("libcosim", "fmi2"), ("ecos", "fmi2"),
                                        ("ecos", "fmi3")])
def test_libcosim_and_ecos_run_the_native_ssp_as_the_pythonfmu_one(runs, host, kind):
    """40 s, the paper's disturbance steps (an override manipulator in libcosim, set_real in
    ecospy): the plant's 12 states at every millisecond equal the pythonfmu FMUs' run in the
    same host bit for bit (measured: 0.0)."""
    finished, tmp = runs
    finished[f"{host} python"].check(f"{host} python")
    finished[f"{host} {kind}"].check(f"{host} {kind}")
    python, native = np.load(tmp / f"{host}-python.npy"), np.load(tmp / f"{host}-{kind}.npy")
    assert native.shape == python.shape == (STEPS + 1, 12)
    assert np.abs(native[:, 2]).max() > 4.0  # the helix climbs to z = 5 m
    assert np.abs(native - python).max() == 0.0


def test_libcosim_refuses_fmi_3(runs):
    """libcosim loads FMI 1.0 and 2.0 only (its importer, src/cosim/fmi/importer.cpp): the
    FMI 2.0 plant loads, the FMI 3.0 one is an "Unsupported FMI version" error."""
    finished, _ = runs
    answers = finished["libcosim answers"].check("libcosim answers").splitlines()
    assert answers[0] == "ok"
    assert answers[1].startswith("Unsupported feature: Unsupported FMI version for FMU '")


def test_ecos_command_line_runs_the_native_ssp_with_nothing_but_its_own_needs(runs):
    """``ecos simulate`` (C++, no Python) on the native SSP exported without events, in an
    environment of PATH, HOME, LANG, TMPDIR and the LD_LIBRARY_PATH of ecos' own libtbb: the
    CSV it writes equals, byte for byte, the one of the pythonfmu SSP (6 decimals)."""
    finished, tmp = runs
    for kind in ("python", "fmi2"):
        log = finished[f"ecos cli {kind}"].check(f"ecos cli {kind}")
        log += finished[f"ecos cli {kind}"].err
        assert "100% complete" in log and "error" not in log.lower(), log[-3000:]
    native = (tmp / "ecos-cli-fmi2" / "native-no-events.csv").read_text()
    python = (tmp / "ecos-cli-python" / "paper-no-events.csv").read_text()
    rows = list(csv.DictReader(native.splitlines(), skipinitialspace=True))
    assert len(rows) == STEPS + 1
    assert max(abs(float(r["plant::z[REAL]"])) for r in rows) > 4.0
    assert native == python


# ------------------------------------------------------------------- the checker, fmusim

@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_fmu_manipulation_toolbox_finds_each_native_fmu_compliant(runs, name, version):
    finished, _ = runs
    done = finished[f"fmutool {name} {version}"]
    text = done.out + done.err
    assert done.returncode == 0, text
    assert f"This FMU seems to be compliant with FMI-{version}." in text, text
    assert f"No semantic error against the FMI-{version[0]} standard." in text, text


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_fmusim_simulates_each_native_fmu_as_fmpy_does(runs, native_fmus, name, version):
    """fmusim 0.0.39 (co-simulation, 1 s at 1 ms, the plant with start values for its thrust,
    roll moment and a force disturbance): every value of every row equals FMPy's
    simulate_fmu of the same FMU as fmusim prints it (``%.16g``): no difference beyond
    fmusim's 16 digits."""
    finished, tmp = runs
    done = finished[f"fmusim {name} {version}"]
    assert done.returncode == 0, done.out + done.err
    with open(tmp / f"fmusim-{name}-{version}.csv") as f:
        rows = list(csv.DictReader(f))
    fmpy = simulate_fmu(str(native_fmus[name, version]), stop_time=FMUSIM_STOP,
                        output_interval=1e-3, start_values=START_VALUES.get(name, {}))
    assert len(rows) == len(fmpy) == 1001
    assert list(rows[0]) == list(fmpy.dtype.names)
    different = [(k, c) for k, row in enumerate(rows) for c in fmpy.dtype.names
                 if row[c] != f"{fmpy[c][k]:.16g}"]
    assert different == []
    if name == "QuadrotorPlant":  # it moved: not a table of start values
        assert float(rows[-1]["vx"]) > 0.01 and float(rows[-1]["dphi"]) > 0.01


# ---------------------------------------------------------------- the C host, FMI 2 and 3

@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name, inputs, output, expected", [
    ("QuadrotorPlant", ["U1=7.2594"], "z", 0.5),  # hover thrust m g: z stays at 0.5 m
    ("HinfAttitudeController", [], "kd", (0.5**2 + 2 * 0.05 * 5.0) ** 0.5 / 0.05),
    ("ESSPCController", [], "prediction_time_z", 0.6),
])
def test_each_native_fmu_runs_in_the_c_host_of_its_fmi_version(
        minimal_host, minimal_host3, native_extracted, clean_environment, tmp_path, version,
        name, inputs, output, expected):
    host = minimal_host if version == "2.0" else minimal_host3
    done = subprocess.run([str(host), "fmu", str(native_extracted[name, version]), "0.001",
                           "1000", *inputs, output], env=clean_environment(tmp_path),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    t, value = map(float, done.stdout.splitlines()[-1].split())
    assert t == pytest.approx(1.0)
    assert value == pytest.approx(expected, abs=1e-12)


def test_the_c_host_runs_the_native_paper_loop_in_fmi_2_and_3_exactly(runs):
    """minimal_host.c for FMI 2.0 and for FMI 3.0 (-DFMI_VERSION=3), each on the three native
    FMUs of its version, 40 s with the paper's disturbance steps, no environment set-up: the
    FMI 3.0 run prints the FMI 2.0 run's text (every double to 17 digits), and both equal the
    in-process loop to the last bit."""
    finished, _ = runs
    fmi2, fmi3 = finished["c fmi2"].check("c fmi2"), finished["c fmi3"].check("c fmi3")
    assert fmi3 == fmi2
    ref = simulate(ClosedLoopConfig(stop_time=40.0, disturbances=paper_disturbances()))
    expected = np.column_stack([ref.time] + [ref[f"plant.{s}"] for s in STATE])
    got = states(fmi2)
    assert got.shape == expected.shape == (STEPS + 1, 13)
    assert np.abs(got - expected).max() == 0.0


# --------------------------------------------------------------------- no Python anywhere

def test_no_python_anywhere_the_paper_loop_in_a_chroot_of_the_c_runtime(runs):
    """The C host and the three native FMU folders in a chroot that holds nothing else but
    the libraries ldd lists (the loader, libc, libm): no /usr, no Python, an empty
    environment. The 40 s loop prints the normal run's text, bit for bit."""
    finished, tmp = runs
    root = tmp / "root"
    files = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())
    outside = [f for f in files if not f.startswith("fmus/") and f != "minimal_host"]
    assert {Path(f).name for f in outside} <= {"ld-linux-x86-64.so.2", "libc.so.6",
                                               "libm.so.6", "libdl.so.2"}, outside
    assert not (root / "usr").exists()
    assert not [f for f in files if "python" in f.lower()]
    out = finished["chroot"].check("chroot")
    assert len(out.splitlines()) == STEPS + 1
    assert out == finished["c fmi2"].check("c fmi2")


# ----------------------------------------------------------------------------- Windows

def test_windows_the_c_host_runs_the_win64_binaries_under_wine(runs):
    """minimal_host.c cross-compiled with mingw-w64 (FMI 2.0) runs the paper loop of the
    three native FMUs' binaries/win64 DLLs under Wine, 40 s: within 1e-9 of the Linux run,
    relative to each state's largest magnitude (measured 6.8e-16, 2.5e-16 absolute, from
    t = 1.09 s on: the DLLs carry mingw-w64's libm, whose sin, cos and pow round differently
    from glibc's in the last bit for about 0.1 % of arguments)."""
    finished, _ = runs
    linux = states(finished["c fmi2"].check("c fmi2"))
    windows = states(finished["wine"].check("wine"))
    assert windows.shape == linux.shape == (STEPS + 1, 13)
    assert np.array_equal(windows[:, 0], linux[:, 0])
    difference = np.abs(windows - linux)
    scale = np.abs(linux).max(axis=0)
    relative = (difference / scale).max()
    print(f"Wine vs Linux: max |difference| {difference.max():.3g}, relative {relative:.3g}")
    assert relative < 1e-9
    assert np.abs(windows[:, 3]).max() > 4.0  # the loop ran: z climbs to 5 m

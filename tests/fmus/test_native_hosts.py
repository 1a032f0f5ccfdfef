"""The native FMUs (build/fmus/native/, docs/fmus.md) in the users' world (docs/hosts.md):

* libcosim (libcosimpy 0.0.6) and ecos (ecospy 0.7.2) run the paper loop of the SSP exported
  with the native FMI 2.0 FMUs, with its disturbance steps, as test_hosts.py runs the
  pythonfmu one, and equal that run in the same host bit for bit; ecos also with the native
  FMI 3.0 FMUs; libcosim refuses FMI 3.0 (its importer knows FMI 1.0 and 2.0 only);
* ``ecos simulate`` (no Python) on the native SSP in an environment of nothing but ecos' own
  needs writes the same file as on the pythonfmu one; on the FMI 3.0 SSP the same file again,
  the values of ecospy's run of that SSP as ecos prints them;
* fmu-manipulation-toolbox's checker finds all 8 native FMUs compliant with their FMI version;
* the plain C host (fmus/host/minimal_host.c) built for FMI 2.0 and for FMI 3.0 runs the paper
  loop of the three native FMUs: FMI 3.0 = FMI 2.0 = the in-process loop, bit for bit;
* fmusim, the Modelica Association's simulator (third_party/fmusim/, built by
  tests/fmus/fmusim_build.py), runs all 8 and writes what FMPy's simulate_fmu gives;
* no Python anywhere: the C host and the native FMUs in a chroot that holds only the host, the
  extracted FMUs and the C runtime, bit for bit the normal run;
* Windows: the C host cross-compiled with mingw-w64, for FMI 2.0 and for FMI 3.0, runs the
  win64 (x86_64-windows) binaries under Wine in one prefix: within 1e-9 (relative to each
  state's range) of the Linux run, the FMI 3.0 run printing the FMI 2.0 run's text.

Every process of the module (the hosts, their compilers, Wine's prefix, fmusim's build, the
checker) is a job of one fixture (``Jobs``), started at once or as soon as what it needs has
finished: each loop runs once per session, and every test compares finished runs and what the
fixture computed meanwhile. No run is shortened: every loop is the paper's 40 s with its
disturbance steps (fmusim's runs are 1 s, as they were). The module takes about 14 s on two
cores: 2 s of pytest's start, 11 s of processes that keep both cores busy (about 20 s of CPU
time; ``jobs.log`` in the fixture's folder), 1.5 s of comparisons. A test whose tool is missing
fails, naming what to install (``make test`` installs it).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import time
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
from .conftest import HOSTRUN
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


#: the longest the jobs may take together (s): then the unfinished are killed, their tests fail
TIMEOUT = 600


@dataclass
class Run:
    """A finished process: its exit status and what it wrote."""
    returncode: int
    out: str
    err: str

    def check(self, name: str) -> str:
        assert self.returncode == 0, f"{name}: exit {self.returncode}\n{self.err[-3000:]}"
        return self.out


@dataclass
class Job:
    name: str
    args: object  # the command: a list, or a callable that gives it (and may fail)
    env: dict
    cwd: Path | None
    after: tuple[str, ...]  # the jobs that must have finished, successfully, first


class Jobs:
    """The module's processes, each started as soon as the jobs it needs have finished (all
    at once otherwise: on two cores that measured as fast as two, three or four at a time,
    the work being the same and the cores kept busy to the end), in the order they were added;
    their output goes to files (not pipes: none waits for a reader). A job whose tool is
    missing (its callable fails), or whose prerequisite failed, is a failed run carrying the
    message, so that only its own tests fail. ``jobs.log`` in the folder: each job's start,
    end and CPU time (s)."""

    def __init__(self, folder: Path):
        self.folder, self.t0 = folder, time.monotonic()
        self.queued: list[Job] = []
        self.running: dict[str, tuple] = {}
        self.done: dict[str, Run] = {}
        self.started: set[str] = set()  # the jobs that got a process
        self.times: dict[str, list[float]] = {}
        self.cpu: dict[str, float] = {}

    def add(self, name: str, args, env, cwd=None, after=()) -> None:
        known = {job.name for job in self.queued} | set(self.running) | set(self.done)
        assert name not in known and set(after) <= known, (name, after)
        self.queued.append(Job(name, args, env, cwd, tuple(after)))
        self.pump()

    def pump(self) -> None:
        """Collect the finished jobs, start the ready ones."""
        for name, (process, out, err, stem) in list(self.running.items()):
            pid, status, usage = os.wait4(process.pid, os.WNOHANG)  # its CPU time, for the log
            late = pid == 0 and time.monotonic() - self.t0 > TIMEOUT
            if pid == 0 and not late:
                continue
            if late:
                process.kill()
                pid, status, usage = os.wait4(process.pid, 0)
            process.returncode = os.waitstatus_to_exitcode(status)
            self.cpu[name] = usage.ru_utime + usage.ru_stime
            out.close()
            err.close()
            text = Path(f"{stem}.err").read_text(errors="replace")
            if late:
                text += f"\n{name}: killed, not finished after {TIMEOUT} s"
            self.done[name] = Run(process.returncode,
                                  Path(f"{stem}.out").read_text(errors="replace"), text)
            del self.running[name]
            self.times[name].append(time.monotonic() - self.t0)
        for job in list(self.queued):
            if all(name in self.done for name in job.after):
                self.queued.remove(job)
                self._start(job)

    def _start(self, job: Job) -> None:
        failed = [name for name in job.after if self.done[name].returncode != 0]
        if failed:
            self.done[job.name] = Run(127, "", "".join(
                f"{job.name} cannot start: {name} failed\n{self.done[name].err[-3000:]}"
                for name in failed))
            return
        args = job.args
        if callable(args):
            try:
                args = args()
            except (AssertionError, OSError, subprocess.CalledProcessError) as exc:
                self.done[job.name] = Run(127, "", f"{job.name} cannot start: {exc}")
                return
        stem = self.folder / job.name.replace(" ", "-")
        out, err = open(f"{stem}.out", "w"), open(f"{stem}.err", "w")
        self.times[job.name] = [time.monotonic() - self.t0]
        self.started.add(job.name)
        self.running[job.name] = (subprocess.Popen([str(a) for a in args], env=job.env,
                                                   cwd=job.cwd, stdout=out, stderr=err,
                                                   text=True), out, err, stem)

    def kill(self) -> None:
        """End every running job (the fixture failed before collecting them)."""
        for process, out, err, _ in self.running.values():
            process.kill()
            process.wait()
            out.close()
            err.close()
        self.running.clear()

    def wait_all(self) -> dict[str, Run]:
        while self.queued or self.running:
            self.pump()
            time.sleep(0.005)
        with open(self.folder / "jobs.log", "w") as log:
            log.write("  start     end    wall    cpu  job (s)\n")
            for name, (start, end) in sorted(self.times.items(), key=lambda item: item[1]):
                log.write(f"{start:7.2f} {end:7.2f} {end - start:7.2f} {self.cpu[name]:6.2f}  "
                          f"{name}\n")
            log.write(f"{sum(self.cpu.values()):30.2f}  all\n")
        return self.done


@pytest.fixture(scope="module")
def native_extracted(native_fmus, tmp_path_factory) -> dict[tuple[str, str], Path]:
    """(FMU name, FMI version) → the native FMU unzipped into a folder of its own, once for
    the module: every host that takes an extracted FMU (the C host on Linux, in the chroot and
    under Wine) reads these."""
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


def queue_jobs(jobs: Jobs, tmp: Path, native_fmus, native_extracted, minimal_host,
               clean_environment, wine_env) -> None:
    """Every process of the module, as jobs, in the order they start once ready."""
    fmi2 = {name: native_extracted[name, "2.0"] for name in LOOP}
    fmi3 = {name: native_extracted[name, "3.0"] for name in LOOP}
    # first what the longest chains start with: fmusim's build (4 s when not cached) and
    # Wine's new prefix (2-3 s), which both Windows runs share; the hosts' compilers
    jobs.add("fmusim build", [sys.executable, FMUSIM_BUILD], dict(os.environ))
    jobs.add("wine prefix", lambda: [native_hosts.wine(), "wineboot", "--init"], wine_env)
    hosts = {("2.0", "windows"): tmp / "minimal_host.exe",
             ("3.0", "windows"): tmp / "minimal_host3.exe", ("3.0", "linux"): tmp / "minimal_host3"}
    for (version, system), host in hosts.items():
        jobs.add(f"compile {system} fmi{version[0]}", lambda version=version, host=host,
                 windows=system == "windows": native_hosts.host_command(host, version, windows),
                 dict(os.environ))
    for version, folders in (("2.0", fmi2), ("3.0", fmi3)):
        jobs.add(f"wine fmi{version[0]}", lambda version=version, folders=folders: [
            native_hosts.wine(), hosts[version, "windows"],
            *loop_arguments(folders, native_hosts.windows_path)], wine_env,
                 after=("wine prefix", f"compile windows fmi{version[0]}"))
    # libcosim and ecos: the paper SSP with its disturbance steps, pythonfmu and native; the
    # SSPs exported without events for ecos' command line (and ecospy's FMI 3.0 run of it)
    scenario = load(PAPER)
    events = json.dumps(_events(scenario, scenario.base_step))
    ssps = {"python": export_ssp(scenario, tmp / "python.ssp"),
            "fmi2": native_ssp(native_fmus, "2.0", (), tmp / "fmi2.ssp")}
    ssps["fmi3"] = native_ssp(native_fmus, "3.0", (), tmp / "fmi3.ssp", ssps["fmi2"])
    without = {"python": export_ssp(load(PAPER, ("events=[]",)), tmp / "paper-no-events.ssp"),
               "fmi2": native_ssp(native_fmus, "2.0", ("events=[]",),
                                  tmp / "native-no-events.ssp")}
    without["fmi3"] = native_ssp(native_fmus, "3.0", (), tmp / "native3-no-events.ssp",
                                 without["fmi2"])
    cli = _ecos_command_line(tmp / "ecos-cli")

    def ecos_cli(kind: str) -> None:
        folder = tmp / f"ecos-cli-{kind}"
        folder.mkdir()
        (folder / "plant.xml").write_text(ECOS_CSV_CONFIG)
        env = clean_environment(folder, LD_LIBRARY_PATH=str(Path(sys.prefix) / "lib"),
                                TMPDIR=str(folder))
        jobs.add(f"ecos cli {kind}", [cli, "simulate", "--path", without[kind], "--stopTime",
                                      "40", "--stepSize", "0.001", "--csvConfig", "plant.xml"],
                 env, cwd=folder)

    def hostrun_loop(host: str, kind: str, ssp: Path, events: str) -> None:
        stem = f"{host}-{kind.replace(' ', '-')}"
        (tmp / stem).mkdir()  # its TMPDIR: the hosts extract the FMUs there
        jobs.add(f"{host} {kind}", [sys.executable, HOSTRUN, "loop", host, ssp, STEPS, events,
                                    tmp / f"{stem}.npy"], {**os.environ, "TMPDIR": str(tmp / stem)})

    ecos_cli("python")
    for host, kind in (("ecos", "python"), ("libcosim", "python"), ("libcosim", "fmi2"),
                       ("ecos", "fmi2"), ("ecos", "fmi3")):
        hostrun_loop(host, kind, ssps[kind], events)
    hostrun_loop("ecos", "fmi3 no events", without["fmi3"], "[]")
    ecos_cli("fmi2")
    ecos_cli("fmi3")
    jobs.add("fmutool", [sys.executable, native_hosts.__file__, "fmutool",
                         *native_fmus.values()], dict(os.environ))
    jobs.add("c fmi2", [minimal_host, *loop_arguments(fmi2)], clean_environment(tmp))
    jobs.add("c fmi3", [hosts["3.0", "linux"], *loop_arguments(fmi3)], clean_environment(tmp),
             after=("compile linux fmi3",))

    def in_chroot():
        chroot = shutil.which("chroot")
        assert chroot, "the chroot test needs chroot (coreutils)"
        assert os.geteuid() == 0, "the chroot test runs as root (as CI does)"
        binaries = [folder / "binaries" / PLATFORM_FOLDERS["2.0", "linux"] / f"{name}.so"
                    for name, folder in fmi2.items()]
        root = native_hosts.chroot_root(tmp / "root", minimal_host, fmi2, binaries)
        return [chroot, root, "/minimal_host",
                *loop_arguments({n: f"/fmus/{n}" for n in LOOP})]

    jobs.add("chroot", in_chroot, {})
    jobs.add("libcosim answers", [sys.executable, native_hosts.__file__, "libcosim",
                                  native_fmus["QuadrotorPlant", "2.0"],
                                  native_fmus["QuadrotorPlant", "3.0"]], dict(os.environ))
    # fmusim, once built: each native FMU for 1 s
    for (name, version), path in native_fmus.items():
        values = [a for n, v in START_VALUES.get(name, {}).items()
                  for a in ("--start-value", n, repr(v))]
        jobs.add(f"fmusim {name} {version}", lambda path=path, values=values, name=name,
                 version=version: [
                     Path(jobs.done["fmusim build"].out.strip()), "--interface-type", "cs",
                     "--stop-time", FMUSIM_STOP, "--output-interval", "0.001", *values,
                     "--output-file", tmp / f"fmusim-{name}-{version}.csv", path],
                 clean_environment(tmp), after=("fmusim build",))


def computed_meanwhile(jobs: Jobs, native_fmus) -> dict:
    """What the tests compare the runs with, computed in this process while they run."""
    computed = {}
    for (name, version), path in native_fmus.items():
        computed["fmpy", name, version] = simulate_fmu(
            str(path), stop_time=FMUSIM_STOP, output_interval=1e-3,
            start_values=START_VALUES.get(name, {}))
        jobs.pump()
    reference = simulate(ClosedLoopConfig(stop_time=40.0, disturbances=paper_disturbances()))
    computed["loop"] = np.column_stack([reference.time] + [reference[f"plant.{s}"]
                                                             for s in STATE])
    return computed


@pytest.fixture(scope="module")
def runs(native_fmus, project_fmus, native_extracted, minimal_host, clean_environment,
         tmp_path_factory):
    """Every process of this module (``Jobs``). Returns the finished runs by name,
    the folder they wrote to, and what was computed in this process while they ran: FMPy's
    simulate_fmu of each native FMU for fmusim's test (``"fmpy", name, version``) and the
    in-process paper loop (``"loop"``)."""
    tmp = tmp_path_factory.mktemp("native_hosts")
    jobs = Jobs(tmp)
    prefix = tmp / "wine" / "prefix"  # one new Wine prefix (wineboot), both Windows runs in it
    prefix.parent.mkdir()
    wine_env = native_hosts.wine_environment(prefix)
    try:
        queue_jobs(jobs, tmp, native_fmus, native_extracted, minimal_host, clean_environment,
                   wine_env)
        computed = computed_meanwhile(jobs, native_fmus)
        finished = jobs.wait_all()
    except BaseException:
        jobs.kill()
        raise
    finally:
        if "wine prefix" in jobs.started:  # end the prefix's server
            subprocess.run([native_hosts.wineserver(), "-k"], env=wine_env, timeout=60)
    return finished, tmp, computed


@pytest.fixture(scope="module")
def minimal_host3(runs) -> Path:
    """fmus/host/minimal_host.c compiled for FMI 3.0 (-DFMI_VERSION=3), one of the jobs."""
    finished, tmp, _ = runs
    finished["compile linux fmi3"].check("compile linux fmi3")
    return tmp / "minimal_host3"


def states(runs, name: str) -> np.ndarray:
    """The table that minimal_host's run ``name`` printed (t and the 12 states a row), read
    once for all the tests that compare it."""
    finished, _, computed = runs
    if ("states", name) not in computed:
        computed["states", name] = np.loadtxt(finished[name].check(name).splitlines())
    return computed["states", name]


# -------------------------------------------------------------------- libcosim and ecos

@pytest.mark.parametrize("host, kind", [("libcosim", "fmi2"), ("ecos", "fmi2"),
                                        ("ecos", "fmi3")])
def test_libcosim_and_ecos_run_the_native_ssp_as_the_pythonfmu_one(runs, host, kind):
    """40 s, the paper's disturbance steps (an override manipulator in libcosim, set_real in
    ecospy): the plant's 12 states at every millisecond equal the pythonfmu FMUs' run in the
    same host bit for bit (measured: 0.0)."""
    finished, tmp, _ = runs
    finished[f"{host} python"].check(f"{host} python")
    finished[f"{host} {kind}"].check(f"{host} {kind}")
    python, native = np.load(tmp / f"{host}-python.npy"), np.load(tmp / f"{host}-{kind}.npy")
    assert native.shape == python.shape == (STEPS + 1, 12)
    assert np.abs(native[:, 2]).max() > 4.0  # the helix climbs to z = 5 m
    assert np.abs(native - python).max() == 0.0


def test_libcosim_refuses_fmi_3(runs):
    """libcosim loads FMI 1.0 and 2.0 only (its importer, src/cosim/fmi/importer.cpp): the
    FMI 2.0 plant loads, the FMI 3.0 one is an "Unsupported FMI version" error."""
    finished, _, _ = runs
    answers = finished["libcosim answers"].check("libcosim answers").splitlines()
    assert answers[0] == "ok"
    assert answers[1].startswith("Unsupported feature: Unsupported FMI version for FMU '")


def test_ecos_command_line_runs_the_native_ssp_with_nothing_but_its_own_needs(runs):
    """``ecos simulate`` (C++, no Python) on the native SSP exported without events, in an
    environment of PATH, HOME, LANG, TMPDIR and the LD_LIBRARY_PATH of ecos' own libtbb: the
    CSV it writes equals, byte for byte, the one of the pythonfmu SSP (6 decimals)."""
    finished, tmp, _ = runs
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


def test_ecos_command_line_runs_the_native_fmi_3_ssp_as_ecospy_does(runs):
    """``ecos simulate`` as above on the native FMI 3.0 SSP (the FMI 2.0 one exported without
    events, its FMUs replaced by their FMI 3.0 builds): every value it prints (6 decimals)
    is ecospy's run of the same SSP printed so (measured: all 40 001 rows × 12 states), and
    its CSV is, byte for byte, the FMI 2.0 SSP's (itself the pythonfmu SSP's, above)."""
    finished, tmp, _ = runs
    finished["ecos cli fmi2"].check("ecos cli fmi2")
    log = finished["ecos cli fmi3"].check("ecos cli fmi3") + finished["ecos cli fmi3"].err
    assert "100% complete" in log and "error" not in log.lower(), log[-3000:]
    finished["ecos fmi3 no events"].check("ecos fmi3 no events")
    ecospy = np.load(tmp / "ecos-fmi3-no-events.npy")
    text = (tmp / "ecos-cli-fmi3" / "native3-no-events.csv").read_text()
    rows = list(csv.DictReader(text.splitlines(), skipinitialspace=True))
    assert len(rows) == len(ecospy) == STEPS + 1
    mismatches = [(k, n) for k, r in enumerate(rows) for i, n in enumerate(STATE)
                  if r[f"plant::{n}[REAL]"] != f"{ecospy[k, i]:.6f}"]
    assert mismatches == []
    assert np.abs(ecospy[:, 2]).max() > 4.0  # the helix climbs to z = 5 m: not zeros
    assert text == (tmp / "ecos-cli-fmi2" / "native-no-events.csv").read_text()


# ------------------------------------------------------------------- the checker, fmusim

@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_fmu_manipulation_toolbox_finds_each_native_fmu_compliant(runs, native_fmus, name,
                                                                   version):
    """``fmutool -input FMU -check``: all 8 in one process, the toolbox imported once
    (tests/fmus/native_hosts.py's fmutool_checks)."""
    finished, _, _ = runs
    checks = json.loads(finished["fmutool"].check("fmutool"))
    done = checks[str(native_fmus[name, version])]
    text = done["text"]
    assert done["exit"] == 0, text
    assert f"This FMU seems to be compliant with FMI-{version}." in text, text
    assert f"No semantic error against the FMI-{version[0]} standard." in text, text


@pytest.mark.parametrize("name, version", CASES, ids=IDS)
def test_fmusim_simulates_each_native_fmu_as_fmpy_does(runs, name, version):
    """fmusim 0.0.39 (co-simulation, 1 s at 1 ms, the plant with start values for its thrust,
    roll moment and a force disturbance): every value of every row equals FMPy's
    simulate_fmu of the same FMU (run while the fixture's processes ran) as fmusim prints it
    (``%.16g``): no difference beyond fmusim's 16 digits."""
    finished, tmp, computed = runs
    done = finished[f"fmusim {name} {version}"]
    assert done.returncode == 0, done.out + done.err
    with open(tmp / f"fmusim-{name}-{version}.csv") as f:
        rows = list(csv.DictReader(f))
    fmpy = computed["fmpy", name, version]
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
    finished, _, computed = runs
    fmi2, fmi3 = finished["c fmi2"].check("c fmi2"), finished["c fmi3"].check("c fmi3")
    assert fmi3 == fmi2
    expected = computed["loop"]
    got = states(runs, "c fmi2")
    assert got.shape == expected.shape == (STEPS + 1, 13)
    assert np.abs(got - expected).max() == 0.0


# --------------------------------------------------------------------- no Python anywhere

def test_no_python_anywhere_the_paper_loop_in_a_chroot_of_the_c_runtime(runs):
    """The C host and the three native FMU folders in a chroot that holds nothing else but
    the libraries ldd lists (the loader, libc, libm): no /usr, no Python, an empty
    environment. The 40 s loop prints the normal run's text, bit for bit."""
    finished, tmp, _ = runs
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

def wine_against_linux(runs, version: str) -> None:
    """The Wine run of FMI ``version`` against the Linux one: within 1e-9 of it, relative to
    each state's largest magnitude; prints the largest difference, absolute and relative."""
    tag = f"fmi{version[0]}"
    linux, windows = states(runs, f"c {tag}"), states(runs, f"wine {tag}")
    assert windows.shape == linux.shape == (STEPS + 1, 13)
    assert np.array_equal(windows[:, 0], linux[:, 0])
    difference = np.abs(windows - linux)
    relative = (difference / np.abs(linux).max(axis=0)).max()
    print(f"Wine vs Linux, FMI {version}: max |difference| {difference.max():.3g}, "
          f"relative {relative:.3g}")
    assert relative < 1e-9
    assert np.abs(windows[:, 3]).max() > 4.0  # the loop ran: z climbs to 5 m


def test_windows_the_c_host_runs_the_win64_binaries_under_wine(runs):
    """minimal_host.c cross-compiled with mingw-w64 (FMI 2.0) runs the paper loop of the
    three native FMUs' binaries/win64 DLLs under Wine, 40 s: within 1e-9 of the Linux run,
    relative to each state's largest magnitude (measured 6.8e-16, 2.5e-16 absolute, from
    t = 1.09 s on: the DLLs carry mingw-w64's libm, whose sin, cos and pow round differently
    from glibc's in the last bit for about 0.1 % of arguments)."""
    wine_against_linux(runs, "2.0")


def test_windows_the_fmi_3_c_host_runs_the_x86_64_windows_binaries_under_wine(runs):
    """minimal_host.c cross-compiled with mingw-w64 for FMI 3.0 (-DFMI_VERSION=3) runs the
    paper loop of the three native FMI 3.0 FMUs' binaries/x86_64-windows DLLs under Wine, in
    the FMI 2.0 run's prefix, 40 s: within 1e-9 of the Linux FMI 3.0 run as the FMI 2.0 one is
    of its Linux run (measured the same 6.8e-16 relative, 2.5e-16 absolute), and it prints the
    FMI 2.0 Wine run's text: bit for bit the same numbers (the same kernels and libm in both
    versions' DLLs)."""
    finished, _, _ = runs
    wine_against_linux(runs, "3.0")
    assert finished["wine fmi3"].check("wine fmi3") == finished["wine fmi2"].check("wine fmi2")

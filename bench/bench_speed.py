"""Speed of the paper's 40 s loop, every layer measured in this one run (docs/performance.md).

    python bench/bench_speed.py [--repeat 5] [--no-first-run]      (also: make bench)

Prints, as medians of ``--repeat`` runs, wall and CPU time:

* the in-process loop (``models.closed_loop.simulate``) in pure Python and on the C kernels;
* the co-simulation loop of ``scenarios/paper.toml`` (three FMUs, results.csv and the
  tracking metrics as ``quadcosim run`` writes them) and the whole ``quadcosim run --no-plots``
  process, started as a subprocess;
* µs per macro step: per FMU (its FMI calls: fmi2SetReal + fmi2DoStep + fmi2GetReal), split by
  differential measurements into the shim and pythonfmu's dispatch (the FMI call minus the
  slave's own ``do_step`` run directly in Python), the adapter (``do_step`` minus the model's
  kernel call) and the model's maths (the kernel call; the C alone from the in-process loop);
  and the master's share (recording and results.csv, tracking metrics, the rest);
* the floor of two trivial pythonfmu FMUs (plain pythonfmu, no shim) stepped by the master;
* the ratios between them, the first run after a fresh FMU build, and the machine's load
  (``os.getloadavg``) before and after. The machine may be shared: CPU times are the ones to
  compare; wall times are what a user waits.

Not a timed test: nothing is asserted about speed.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from statistics import median

import numpy as np
from child import run_child

from quadcosim.fmus import hinf_fmu, plant_fmu
from quadcosim.models import kernels
from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
from quadcosim.models.parameters import HinfParameters
from quadcosim.orchestrator import load_scenario
from quadcosim.orchestrator import run as run_scenario
from quadcosim.paper.project import load
from quadcosim.paper.run import run

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper.toml"
STEPS = 40_000  # 40 s at 1 ms
SIMULATED = 40.0


def timed(fn, repeat: int):
    """Median wall and CPU time (s) of ``fn()`` over ``repeat`` calls, and its last result."""
    walls, cpus, result = [], [], None
    for _ in range(repeat):
        cpu, wall = time.process_time(), time.perf_counter()
        result = fn()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return median(walls), median(cpus), result


def per_call(fn, n: int, repeat: int) -> float:
    """Median over ``repeat`` batches of the CPU time of one ``fn()`` (µs)."""
    batches = []
    for _ in range(repeat):
        start = time.thread_time()
        for _ in range(n):
            fn()
        batches.append((time.thread_time() - start) / n)
    return median(batches) * 1e6


def in_process(repeat: int) -> dict:
    out = {}
    for label, compiled in (("pure Python", False), ("compiled", True)):
        wall, cpu, _ = timed(lambda c=compiled: simulate(ClosedLoopConfig(), compiled=c),
                             repeat)
        out[label] = (wall, cpu)
    # the kernels' C alone: H-inf law + plant step per base step, no Python in between
    plant, hinf = kernels.CompiledPlant(), kernels.CompiledHinf(HinfParameters(), 1e-3)
    rows = np.empty((STEPS, kernels.LOOP_ROW))
    held, dist, tau = (ctypes.c_double * 7)(7.26, 0.0, 0.0, 0.5), (ctypes.c_double * 6)(), \
        (ctypes.c_double * 3)()
    out["C"] = per_call(lambda: kernels.closed_loop_run(plant, hinf, held, dist, 0, STEPS, 1e-3,
                                                         rows, tau), 1, repeat) / STEPS
    return out


def cosimulation(repeat: int) -> dict:
    scenario = load(SCENARIO)  # builds the FMUs if needed, outside the timing
    runs = []
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeat):
            cpu = time.process_time()
            result = run(scenario, out=Path(out), plots=False)
            summary = dict(result.summary["run"], cpu_s=time.process_time() - cpu)
            runs.append(summary)
    pick = lambda key: median([r[key] for r in runs])  # noqa: E731
    names = list(runs[0]["fmu_time_s"])
    return {"loop": pick("loop_time_s"), "wall": pick("wall_time_s"), "cpu": pick("cpu_s"),
            "setup": pick("setup_time_s"),
            "fmu": {n: median([r["fmu_time_s"][n] for r in runs]) for n in names},
            "observers": {n: median([r["observer_time_s"][n] for r in runs])
                          for n in runs[0]["observer_time_s"]},
            "master": pick("master_time_s")}


def whole_process(repeat: int) -> tuple[float, float]:
    """Median wall and CPU (the child's user + system, wait4) of ``quadcosim run``."""
    walls, cpus = [], []
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-m", "quadcosim", "run", str(SCENARIO), "--no-plots",
                   "--no-progress", "--out", out]
        for _ in range(repeat):
            wall, usage = run_child(command)
            walls.append(wall)
            cpus.append(usage.ru_utime + usage.ru_stime)
    return median(walls), median(cpus)


def inside_the_fmus(repeat: int) -> dict:
    """µs per call (CPU): each slave's do_step run directly (no FMI), and its kernel call."""
    n = 20_000
    out = {}
    for label, module, name in (("plant", plant_fmu, "QuadrotorPlant"),
                                ("hinf", hinf_fmu, "HinfAttitudeController")):
        slave = getattr(module, name)(instance_name=f"bench-{label}")
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.set_real([slave.vr("U1" if label == "plant" else "psi_ref")], [7.2594])
        slave.exit_initialization_mode()
        clock = [0]

        def step(slave=slave, clock=clock):
            slave.do_step(clock[0] * 1e-3, 1e-3)
            clock[0] += 1

        do_step = per_call(step, n, repeat)
        advance = slave._advance
        kernel = per_call((lambda a=advance: a(1e-3)) if label == "plant" else advance, n,
                          repeat)
        assert slave.failure is None, slave.failure
        out[label] = {"do_step": do_step, "kernel": kernel}
    return out


TRIVIAL = '''
import ctypes as _ctypes

_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))  # pythonfmu 0.7 (fmus/build.py)

from pythonfmu import Fmi2Causality, Fmi2Slave, Real  # noqa: E402


class {name}(Fmi2Slave):
    """Three Real inputs copied to three Real outputs: nothing but the FMI path."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for i in range(3):
            setattr(self, f"u{{i}}", 0.0)
            setattr(self, f"y{{i}}", 0.0)
            self.register_variable(Real(f"u{{i}}", causality=Fmi2Causality.input))
            self.register_variable(Real(f"y{{i}}", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y0, self.y1, self.y2 = self.u0, self.u1, self.u2
        return True
'''


def trivial_pair(repeat: int) -> float:
    """µs per macro step (loop wall time) of two trivial pythonfmu FMUs feeding each other."""
    with tempfile.TemporaryDirectory(prefix="quadcosim-bench-trivial-") as tmp:
        tmp = Path(tmp)
        for name in ("TrivialA", "TrivialB"):
            (tmp / f"{name.lower()}.py").write_text(TRIVIAL.format(name=name))
        code = ("import sys\nfrom pythonfmu.builder import FmuBuilder\n"
                "for s in sys.argv[2:]:\n    FmuBuilder.build_FMU(s, dest=sys.argv[1])\n")
        subprocess.run([sys.executable, "-c", code, str(tmp), str(tmp / "triviala.py"),
                        str(tmp / "trivialb.py")], check=True, cwd=tmp, capture_output=True)
        scenario = tmp / "trivial.toml"
        scenario.write_text(textwrap.dedent(f"""
            name = "trivial"
            stop_time = {SIMULATED}
            step = 0.001
            connections = ["a.y0 -> b.u0", "a.y1 -> b.u1", "a.y2 -> b.u2",
                           "b.y0 -> a.u0", "b.y1 -> a.u1", "b.y2 -> a.u2"]
            [instances.a]
            fmu = "{tmp / 'TrivialA.fmu'}"
            [instances.b]
            fmu = "{tmp / 'TrivialB.fmu'}"
            """))
        loaded = load_scenario(scenario)
        loops = [run_scenario(loaded, write=False).summary["run"]["loop_time_s"]
                 for _ in range(repeat)]
    return median(loops) / STEPS * 1e6


def first_run() -> dict:
    """A fresh build of the FMUs (what the first ``quadcosim run`` after a change of the sources
    does before it runs), and a fresh interpreter's first in-process run against its second."""
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "quadcosim", "build", "--out", out, "--force"],
                       check=True, capture_output=True)
        build = time.perf_counter() - start
    code = textwrap.dedent("""
        import time
        start = time.perf_counter()
        from quadcosim.models import kernels
        from quadcosim.models.closed_loop import ClosedLoopConfig, simulate
        kernels.library()
        loaded = time.perf_counter() - start
        times = []
        for _ in range(2):
            start = time.perf_counter()
            simulate(ClosedLoopConfig())
            times.append(time.perf_counter() - start)
        print(loaded, *times)
        """)
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                          text=True)
    loaded, first, second = map(float, done.stdout.split())
    return {"build": build, "import": loaded, "first": first, "second": second}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of each (median kept)")
    parser.add_argument("--no-first-run", action="store_true",
                        help="skip the fresh FMU build and the fresh interpreter")
    args = parser.parse_args()
    r = args.repeat
    load_before = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load average {load_before[0]:.2f} "
          f"{load_before[1]:.2f} {load_before[2]:.2f} (1, 5, 15 min) before; Python "
          f"{sys.version.split()[0]}; {kernels.status()}; medians of {r}")
    cosim = cosimulation(r)
    whole = whole_process(r)
    inner = inside_the_fmus(r)
    inproc = in_process(r)
    floor = trivial_pair(r)
    first = None if args.no_first_run else first_run()

    def rtf(seconds):
        return SIMULATED / seconds

    print("\nloop of the paper's 40 s            wall s    CPU s   real-time factor (wall)")
    for label, (wall, cpu) in ((f"in-process, {k}", inproc[k]) for k in
                               ("pure Python", "compiled")):
        print(f"  {label:32s} {wall:7.3f}  {cpu:7.3f}   {rtf(wall):7.1f}")
    print(f"  {'co-simulation (3 FMUs), loop':32s} {cosim['loop']:7.3f}  {'':7s}   "
          f"{rtf(cosim['loop']):7.1f}")
    print(f"  {'co-simulation, run() in-process':32s} {cosim['wall']:7.3f}  {cosim['cpu']:7.3f}"
          f"   (setup {cosim['setup']:.3f} s: instantiation of the FMUs)")
    print(f"  {'quadcosim run --no-plots':32s} {whole[0]:7.3f}  {whole[1]:7.3f}   "
          f"(whole process, subprocess)")

    us = lambda seconds: seconds / STEPS * 1e6  # noqa: E731
    fmu_total = sum(cosim["fmu"].values())
    recorder = cosim["observers"].get("TableRecorder", 0.0)
    metrics = cosim["observers"].get("TrackingMetrics", 0.0)
    print("\nµs per macro step (1 ms) of the co-simulation loop")
    print(f"  whole loop                       {us(cosim['loop']):6.2f}")
    for name, seconds in cosim["fmu"].items():
        print(f"  FMU {name:28s} {us(seconds):6.2f}  (its fmi2SetReal + fmi2DoStep + "
              f"fmi2GetReal; the E-SSPC every 200 steps)" if name == "mpc" else
              f"  FMU {name:28s} {us(seconds):6.2f}  (its fmi2SetReal + fmi2DoStep + "
              f"fmi2GetReal)")
        if name in inner:
            i = inner[name]
            print(f"    shim + pythonfmu dispatch      {us(seconds) - i['do_step']:6.2f}"
                  f"  (FMI call minus the slave's do_step)")
            print(f"    adapter (base + {name} adapter) {i['do_step'] - i['kernel']:6.2f}"
                  f"  (do_step minus the kernel call)")
            print(f"    model maths (kernel call)      {i['kernel']:6.2f}  (ctypes call + C)")
    print(f"    C maths alone, H-inf + plant   {inproc['C']:6.2f}  (in-process loop in C)")
    print(f"  master                           {us(cosim['loop'] - fmu_total):6.2f}")
    print(f"    recording + results.csv        {us(recorder):6.2f}")
    print(f"    tracking metrics               {us(metrics):6.2f}")
    rest = cosim["loop"] - fmu_total - recorder - metrics
    print(f"    the rest (step loop, bus, guard) {us(rest):4.2f}")
    print(f"  floor: two trivial pythonfmu FMUs {floor:5.2f}  (plain pythonfmu, no shim: "
          f"master + FMI calls of 2 FMUs)")

    print("\nratios")
    print(f"  in-process pure Python / compiled       "
          f"{inproc['pure Python'][0] / inproc['compiled'][0]:6.1f}")
    print(f"  co-simulation loop / in-process compiled "
          f"{cosim['loop'] / inproc['compiled'][0]:6.1f}")
    print(f"  whole process / co-simulation loop      {whole[0] / cosim['loop']:6.2f}")
    print(f"  co-simulation loop / trivial-pair floor {us(cosim['loop']) / floor:6.2f}")
    if first is not None:
        print(f"\nfirst run: fresh build of the four FMUs {first['build']:.2f} s (once per change "
              f"of the sources); fresh interpreter: imports + kernel library "
              f"{first['import']:.3f} s, first in-process run {first['first']:.3f} s, "
              f"second {first['second']:.3f} s")
    load_after = os.getloadavg()
    print(f"\nload average after: {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}")


if __name__ == "__main__":
    main()

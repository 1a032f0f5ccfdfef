"""Drive the project's FMUs from real FMI hosts, one host per process (docs/hosts.md).

The tests run this file in a subprocess, so that a host that crashes (a segfault in libcosim)
fails one test instead of ending pytest:

``python hostrun.py reload HOST FMU_DIR CYCLES EXPECTED_JSON``
    free and reload: for each of the 6 orders of the three FMUs, CYCLES times, each FMU is
    loaded by HOST (``fmpy``, ``libcosim`` or ``ecos``), instantiated, given the inputs of
    EXPECTED_JSON, stepped once by 1 ms; its outputs are compared with the expected values;
    the instance is freed and its extracted folder removed (by the host; checked). Prints
    ``ok <instantiations>``, exits 1 at the first wrong value or left-over folder.
``python hostrun.py loop HOST SSP STEPS EVENTS_JSON OUT.npy``
    the system of an SSP archive in HOST (``libcosim`` or ``ecos``), STEPS steps of the base
    step that the archive's ``com.opensimulationplatform`` annotation gives (libcosim reads
    it; ecos is given the same), with the events ``[[step, instance, variable, value], …]``
    applied before the step of that index; saves the plant's 12 states at every
    communication point (row k at t = k·h) to OUT.npy.

Hosts: FMPy 0.3 (``fmpy.fmi2.FMU2Slave``), libcosim through libcosimpy 0.0.6, ecos through
ecospy 0.7.2 (whose binaries need ``libtbb.so.12`` of the ``tbb`` package loaded first).
"""

from __future__ import annotations

import ctypes
import itertools
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

STATE = ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi"]
BASE_STEP_NS = 1_000_000  # 1 ms in libcosim's nanoseconds


def load_tbb() -> None:
    """ecospy's binaries need libtbb.so.12, which the ``tbb`` wheel installs in the
    environment's lib/ but nothing puts on the loader's path."""
    ctypes.CDLL(str(Path(sys.prefix) / "lib" / "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)


def quiet_libcosim() -> None:
    """libcosim logs every FMI call at its default level."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)


def extraction_folders() -> list[str]:
    """The folders in this process's temporary directory (TMPDIR, private per test)."""
    return sorted(os.listdir(tempfile.gettempdir()))


class FmpyHost:
    """One FMU loaded with FMPy, extracted by us into a temporary folder."""

    def __init__(self, fmu: Path, name: str, inputs: dict[str, float]):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.folder = extract(str(fmu))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.folder, modelIdentifier=name,
                             instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.fmu.setReal([self.vr[n] for n in inputs], list(inputs.values()))

    def step_and_get(self, names: list[str]) -> list[float]:
        self.fmu.doStep(0.0, 1e-3)
        return self.fmu.getReal([self.vr[n] for n in names])

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        self.fmu.freeLibrary()
        shutil.rmtree(self.folder)


class LibcosimHost:
    """One FMU as the only slave of a libcosim execution (libcosim extracts it)."""

    def __init__(self, fmu: Path, name: str, inputs: dict[str, float]):
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave

        self.execution = CosimExecution.from_step_size(step_size=BASE_STEP_NS)
        self.observer = CosimObserver.create_last_value()
        self.execution.add_observer(self.observer)
        self.slave = self.execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu),
                                                                    instance_name=name))
        self.vr = {v.name.decode(): v.reference
                   for v in self.execution.slave_variables(self.slave)}
        for n, value in inputs.items():
            self.execution.real_initial_value(self.slave, self.vr[n], value)

    def step_and_get(self, names: list[str]) -> list[float]:
        self.execution.step(1)
        return list(self.observer.last_real_values(self.slave, [self.vr[n] for n in names]))

    def free(self) -> None:
        del self.observer, self.execution  # libcosimpy destroys them (and the folder) here


class EcosHost:
    """One FMU as the only model of an ecos simulation (ecos extracts it)."""

    def __init__(self, fmu: Path, name: str, inputs: dict[str, float]):
        from ecospy import EcosSimulation, EcosSimulationStructure

        self.structure = EcosSimulationStructure()
        self.structure.add_model(name, str(fmu))
        self.simulation = EcosSimulation(structure=self.structure, step_size=1e-3)
        self.name = name
        self.simulation.init()
        for n, value in inputs.items():
            self.simulation.set_real(f"{name}::{n}", value)

    def step_and_get(self, names: list[str]) -> list[float]:
        self.simulation.step(1)
        return [self.simulation.get_real(f"{self.name}::{n}") for n in names]

    def free(self) -> None:
        self.simulation.terminate()
        self.simulation.free()
        self.structure.free()


HOSTS = {"fmpy": FmpyHost, "libcosim": LibcosimHost, "ecos": EcosHost}


def reload(host: str, fmu_dir: Path, cycles: int, expected: dict) -> int:
    """The free-and-reload sequences (module docstring); returns the exit code."""
    load = HOSTS[host]
    count = 0
    for order in itertools.permutations(sorted(expected)):
        for cycle in range(cycles):
            for name in order:
                case = expected[name]
                instance = load(fmu_dir / f"{name}.fmu", name, case["inputs"])
                if len(extraction_folders()) != 1:
                    print(f"{order} cycle {cycle} {name}: extracted folders "
                          f"{extraction_folders()}, expected exactly one")
                    return 1
                got = instance.step_and_get(list(case["outputs"]))
                instance.free()
                count += 1
                wrong = {n: (g, e) for (n, e), g in zip(case["outputs"].items(), got)
                         if abs(g - e) > 1e-12 * max(1.0, abs(e))}
                if wrong or extraction_folders():
                    print(f"{order} cycle {cycle} {name}: wrong outputs {wrong} or "
                          f"left-over folders {extraction_folders()}")
                    return 1
    print(f"ok {count}")
    return 0


def libcosim_loop(ssp: str, steps: int, events: list) -> list[list[float]]:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    quiet_libcosim()
    execution = CosimExecution.from_ssp_file(ssp)  # base step from the OSP annotation
    observer = CosimObserver.create_time_series(buffer_size=steps + 10)
    execution.add_observer(observer)
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator)
    index = {i.name.decode(): i.index for i in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
            for name, i in index.items()}
    for n in STATE:
        observer.start_time_series(index["plant"], refs["plant"][n], CosimVariableType.REAL)
    done = 0
    for step, instance, variable, value in sorted(events) + [[steps, None, None, None]]:
        if step > done:
            execution.simulate_until(step * BASE_STEP_NS)
            done = step
        if instance is not None:
            manipulator.slave_real_values(index[instance], [refs[instance][variable]], [value])
    columns = []
    for n in STATE:
        samples, values = [], []
        while len(values) < steps + 1:  # libcosim hands out fewer than asked near the end
            _, numbers, chunk = observer.time_series_real_samples(
                index["plant"], refs["plant"][n], len(values), steps + 1 - len(values))
            samples += numbers
            values += chunk
        assert samples == list(range(steps + 1)), f"libcosim's samples of plant.{n}"
        columns.append(values)
    return [list(row) for row in zip(*columns)]


def ecos_loop(ssp: str, steps: int, events: list) -> list[list[float]]:
    load_tbb()
    from ecospy import EcosSimulation

    simulation = EcosSimulation(ssp_path=ssp, step_size=BASE_STEP_NS * 1e-9)
    simulation.init()
    names = [f"plant::{n}" for n in STATE]
    rows = [[simulation.get_real(n) for n in names]]
    by_step = {}
    for step, instance, variable, value in events:
        by_step.setdefault(step, []).append((f"{instance}::{variable}", value))
    for k in range(steps):
        for identifier, value in by_step.get(k, []):
            simulation.set_real(identifier, value)
        simulation.step(1)
        rows.append([simulation.get_real(n) for n in names])
    simulation.terminate()
    simulation.free()
    return rows


def main(argv: list[str]) -> int:
    if argv[0] == "reload":
        host, fmu_dir, cycles, expected = argv[1:]
        if host == "ecos":
            load_tbb()
        if host == "libcosim":
            quiet_libcosim()
        return reload(host, Path(fmu_dir), int(cycles), json.loads(expected))
    if argv[0] == "loop":
        import numpy as np

        host, ssp, steps, events, out = argv[1:]
        run = {"libcosim": libcosim_loop, "ecos": ecos_loop}[host]
        np.save(out, np.array(run(ssp, int(steps), json.loads(events))))
        return 0
    raise SystemExit(f"unknown command {argv[0]!r}")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""The reference cases: each project FMU driven alone by FMPy, and the paper's co-simulation.

Every case returns a structured array (``time`` first) from the real FMUs; the committed
reference CSVs in this folder were made by ``regenerate.py`` from the same functions. The
references are compared with tolerances (quadcosim's runs are bit-for-bit repeatable on one
machine; another CPU or libm may differ in the last digits), as FMPy's and the Reference-FMUs'
own suites compare their runs with stored results.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STEP, STOP, INTERVAL = 1e-3, 2.0, 0.01


def _input(names, functions) -> np.ndarray:
    """FMPy's input table: one row per base step, the inputs as functions of time."""
    time = np.arange(round(STOP / STEP) + 1) * STEP
    table = np.zeros(time.size, dtype=[("time", "f8")] + [(n, "f8") for n in names])
    table["time"] = time
    for name, function in zip(names, functions):
        table[name] = function(time)
    return table


#: FMU name → (input names, input functions of time): slow sinusoids around hover that
#: exercise every input of the FMU.
FMU_CASES = {
    "QuadrotorPlant": (("U1", "tau_phi", "tau_theta", "tau_psi", "dist_fx", "dist_tau_psi"),
                       (lambda t: 7.2594 * (1.0 + 0.05 * np.sin(3.0 * t)),
                        lambda t: 2e-3 * np.sin(5.0 * t), lambda t: 1.5e-3 * np.cos(4.0 * t),
                        lambda t: 1e-3 * np.ones_like(t), lambda t: 0.05 * (t > 1.0),
                        lambda t: 0.1 * (t > 1.5))),
    "ESSPCController": (("x", "y", "z", "vx", "vy", "vz", "psi"),
                        (lambda t: 0.3 * np.sin(t), lambda t: 0.2 * np.cos(t),
                         lambda t: 0.5 + 0.1 * t, lambda t: 0.3 * np.cos(t),
                         lambda t: -0.2 * np.sin(t), lambda t: 0.1 * np.ones_like(t),
                         lambda t: 0.5 + 0.2 * t)),
    "HinfAttitudeController": (("phi_ref", "theta_ref", "psi_ref", "phi", "theta", "psi",
                                "dphi", "dtheta", "dpsi"),
                               (lambda t: 0.05 * np.sin(2.0 * t), lambda t: 0.04 * np.cos(2 * t),
                                lambda t: 1.0 + 0 * t, lambda t: 0.04 * np.sin(2.0 * t - 0.1),
                                lambda t: 0.03 * np.cos(2.0 * t - 0.1), lambda t: 0.9 + 0.05 * t,
                                lambda t: 0.08 * np.cos(2.0 * t - 0.1),
                                lambda t: -0.06 * np.sin(2.0 * t - 0.1),
                                lambda t: 0.05 + 0 * t)),
}


def fmu_result(name: str, path: Path) -> np.ndarray:
    """FMPy's simulate_fmu of one project FMU with its case's inputs, stepped at 1 ms (FMPy's
    communication step is its output interval), every 10th row kept; FMI 2.0 or 3.0 (a Real
    output is Float64 there)."""
    from fmpy import read_model_description, simulate_fmu

    names, functions = FMU_CASES[name]
    outputs = [v.name for v in read_model_description(str(path)).modelVariables
               if v.causality == "output" and v.type in ("Real", "Float64")]
    result = simulate_fmu(str(path), start_time=0.0, stop_time=STOP, step_size=STEP,
                          output_interval=STEP, input=_input(names, functions), output=outputs)
    return result[::round(INTERVAL / STEP)]


PAPER_EVERY = 100  # the paper run's reference keeps every 100th row (0.1 s)


def paper_result(table_path: Path) -> np.ndarray:
    """Every PAPER_EVERY-th row of a paper run's results.csv, as a structured array."""
    from quadcosim.orchestrator.tables import read_table

    time, columns = read_table(table_path)
    keep = slice(0, None, PAPER_EVERY)
    table = np.zeros(time[keep].size, dtype=[("time", "f8")] + [(n, "f8") for n in columns])
    table["time"] = time[keep]
    for name, values in columns.items():
        table[name] = values[keep]
    return table


def write_reference(path: Path, table: np.ndarray) -> None:
    """A reference CSV: header of names, floats in their shortest exact form."""
    lines = [",".join(table.dtype.names)]
    lines += [",".join(repr(float(v)) for v in row) for row in table.tolist()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_reference(path: Path) -> np.ndarray:
    """A reference CSV as a structured array."""
    with open(path, encoding="utf-8") as f:
        names = f.readline().strip().split(",")
        values = np.loadtxt(f, delimiter=",", ndmin=2)
    table = np.zeros(values.shape[0], dtype=[(n, "f8") for n in names])
    for i, name in enumerate(names):
        table[name] = values[:, i]
    return table

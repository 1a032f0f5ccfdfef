"""``quadcosim inprocess [SCENARIO …]``: the scenarios' models stepped in-process (no FMI).

This is the reference the co-simulation is checked against. A scenario file is read as
``quadcosim run`` reads it (:func:`~.project.load`), and :func:`closed_loop_config` turns the
parameters of its instances into the in-process loop's :class:`ClosedLoopConfig` through the
very functions the FMUs use (each adapter's ``build_model(values)``), so a scenario means the
same thing in both. Default: the paper's scenario and its ±20 % inertia variants
(``scenarios/paper*.toml``). Prints the tracking table and can write the metrics as JSON.

No FMU runs here, so the FMUs' flavour means nothing: ``--fmus`` is refused with a one-line
error (exit 2); a scenario's ``fmus`` field is accepted and only decides which FMUs' model
descriptions the scenario is checked against (every flavour has the same variables).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

#: The packaged scenarios run by default: the paper's, and its ±20 % inertia variants.
DEFAULT_SCENARIOS = ("paper", "paper-inertia-plus20", "paper-inertia-minus20")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                        help="scenario files or packaged scenarios' names (default: the "
                             "paper's scenario and its ±20 %% inertia variants)")
    parser.add_argument("--json", type=Path, metavar="FILE",
                        help="also write the metrics of every case to FILE")
    # no FMU runs here: --fmus is refused with the reason instead of argparse's bare
    # "unrecognized arguments" (hidden from --help, which has nothing to offer for it)
    parser.add_argument("--fmus", help=argparse.SUPPRESS)


def _instance_of(scenario, fmu_name: str) -> str | None:
    """The one instance of a project FMU (None if there is none)."""
    names = [n for n, inst in scenario.instances.items() if inst.fmu.model_name == fmu_name]
    return names[0] if len(names) == 1 else None


def closed_loop_config(scenario):
    """The in-process loop of a scenario of the paper's structure.

    Parameters
    ----------
    scenario : Scenario
        Instances of the project's plant, E-SSPC and H∞ FMUs (and optionally the wind FMU)
        in the roles its ``[metrics]`` table names, connected as the paper's scenario is,
        stepped by Gauss–Seidel; events may only ``set`` the plant's disturbance inputs and
        rotor efficiencies.

    Returns
    -------
    ClosedLoopConfig
        The same models, with the instances' parameters (scenario values over the FMUs' start
        values), built by the FMU adapters' ``build_model``.

    Raises
    ------
    UserError
        A scenario the in-process loop cannot represent, saying what.
    """
    from quadcosim.errors import UserError
    from quadcosim.fmus import esspc_fmu, hinf_fmu, plant_fmu, wind_fmu
    from quadcosim.models.closed_loop import ClosedLoopConfig
    from quadcosim.models.parameters import (
        DISTURBANCE_CHANNELS,
        ROTOR_EFFICIENCY_CHANNELS,
        DisturbanceStep,
        InitialState,
    )

    from .metrics import roles

    r = roles(scenario)
    where = f"{scenario.origin}: in-process"
    expected = {r.plant: "QuadrotorPlant", r.mpc: "ESSPCController",
                r.hinf: "HinfAttitudeController"}
    for name, model in expected.items():
        inst = scenario.instances.get(name)
        if inst is None or inst.fmu.model_name != model:
            raise UserError(f"{where}: instance {name!r} must be the project's {model} FMU")
    wind_name = _instance_of(scenario, "WindDisturbance")
    if set(scenario.instances) - set(expected) - {wind_name}:
        raise UserError(f"{where}: only the plant, the E-SSPC, the H∞ controller and a wind "
                        f"instance can run in-process (instances: "
                        f"{', '.join(scenario.instances)})")
    if scenario.algorithm != "gauss-seidel" or scenario.start_time != 0.0:
        raise UserError(f"{where}: the in-process loop is Gauss–Seidel from t = 0")

    def values(name: str) -> dict:
        inst = scenario.instances[name]
        return {v: inst.value(v) for v in inst.variables}

    plant = plant_fmu.build_model(values(r.plant))
    mpc = esspc_fmu.build_model(values(r.mpc))
    hinf = hinf_fmu.build_model(values(r.hinf))
    if hinf.step != scenario.base_step or scenario.instances[r.plant].step != hinf.step:
        raise UserError(f"{where}: the H∞ sample time and the plant's step must be the base "
                        f"step {scenario.base_step} s")
    if plant.mixer is not None and plant.mixer.efficiency != (1.0, 1.0, 1.0, 1.0):
        raise UserError(f"{where}: rotor efficiencies below 1 from the start are not "
                        f"represented; set them with events")
    disturbances = []
    for event in scenario.events:
        instance, channel = event.variable
        if event.action != "set" or instance != r.plant or channel not in \
                DISTURBANCE_CHANNELS + ROTOR_EFFICIENCY_CHANNELS:
            raise UserError(f"{where}: {event.label}: only 'set' events on the plant's "
                            f"disturbance inputs and rotor efficiencies run in-process")
        disturbances.append(DisturbanceStep(event.time, channel, event.value))
    for channel in DISTURBANCE_CHANNELS:
        start = scenario.instances[r.plant].value(channel)
        if start:
            disturbances.insert(0, DisturbanceStep(0.0, channel, float(start)))
    wind = wind_fmu.build_model(values(wind_name)).params if wind_name else None
    return ClosedLoopConfig(
        plant=plant.params, initial_state=InitialState(*plant.state), esspc=mpc.params,
        hinf=hinf.params, trajectory=mpc.trajectory, disturbances=tuple(disturbances),
        step=scenario.base_step, plant_internal_step=plant.internal_step,
        stop_time=scenario.stop_time,
        rotor_limits=plant.mixer.limits if plant.mixer is not None else None, wind=wind)


@dataclass(frozen=True)
class InprocessRun:
    """One scenario stepped in-process, with its tracking metrics.

    Attributes
    ----------
    config : ClosedLoopConfig
        The closed loop the scenario describes (:func:`closed_loop_config`).
    time : ndarray
        Instants (s).
    columns : dict of str to ndarray
        ``instance.variable`` → values.
    metrics : dict
        The tracking metrics (``quadcosim.models.metrics.tracking_metrics``).
    wall_time_s : float
        The loop's wall time (s).
    """

    config: object
    time: object
    columns: dict
    metrics: dict
    wall_time_s: float


def run_inprocess(scenario) -> InprocessRun:
    """Step a resolved scenario in-process and measure it (``quadcosim inprocess``, and
    ``quadcosim.inprocess``).

    Parameters
    ----------
    scenario : quadcosim.orchestrator.structure.Scenario
        A scenario of the project's FMUs (:func:`closed_loop_config` says which).

    Returns
    -------
    InprocessRun
    """
    from quadcosim.models.closed_loop import simulate
    from quadcosim.models.metrics import tracking_metrics

    from .metrics import disturbance_steps, roles

    config = closed_loop_config(scenario)
    start = time.perf_counter()
    result = simulate(config)
    wall = time.perf_counter() - start
    r = roles(scenario)
    metrics = tracking_metrics(result.time, result.columns, config.trajectory,
                               disturbance_steps(scenario, r.plant), window=r.window,
                               tolerance=r.tolerance)
    return InprocessRun(config, result.time, dict(result.columns), metrics, wall)


def main(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from quadcosim.api import inprocess, load_scenario
    from quadcosim.fileio import check_output_file, write_json_atomic
    from quadcosim.models.metrics import tracking_table

    if args.fmus is not None:
        from quadcosim.errors import UserError

        raise UserError(f"--fmus {args.fmus}: not applicable: quadcosim inprocess steps the "
                        f"models in this process and runs no FMU; quadcosim run --fmus "
                        f"chooses the FMUs of a co-simulation")
    if args.json:
        check_output_file(args.json, "--json")
    cases = {}
    for text in args.scenarios or DEFAULT_SCENARIOS:
        scenario = load_scenario(text)
        if scenario.name in cases:
            raise_duplicate(scenario.name, scenario.structure.origin)
        closed_loop_config(scenario.structure)  # every scenario checked before the first run
        cases[scenario.name] = scenario
    metrics, wall = {}, {}
    for name, scenario in tqdm(cases.items(), desc="in-process runs", unit="run", delay=1.0,
                               file=sys.stderr):
        done = inprocess(scenario)
        metrics[name], wall[name] = done.summary["metrics"], done.summary["wall_time_s"]
    print(tracking_table(metrics))
    print("\nwall time per run: " + ", ".join(f"{k} {v:.2f} s" for k, v in wall.items()))
    if args.json:
        write_json_atomic(args.json, {"metrics": metrics, "wall_time_s": wall})
    return 0


def raise_duplicate(name: str, path: Path) -> None:
    """Two scenarios with one name would share a row of the table: bad input."""
    from quadcosim.errors import UserError

    raise UserError(f"{path}: a second scenario named {name!r} (names label the cases)")

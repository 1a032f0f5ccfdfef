"""The compiled runs of steps (``Execution.run`` → ``FixedStepAlgorithm.run_steps``) against the
same steps taken one by one.

``Execution.run`` hands the steps between manipulator actions to C when every instance is an
FMU and no observer watches single steps. Each test here runs the same scenario three ways
and asks for the same bits, or the same error at the same step with the same rows kept:

* in runs of compiled steps (the default);
* step by step through the compiled ``do_step`` (an observer with ``step_complete`` forces it);
* step by step in Python (without ``Slave.fmi_functions`` nothing is compiled).
"""

from __future__ import annotations

import numpy as np
import pytest

from quadcosim.errors import SimulationError
from quadcosim.orchestrator import load_scenario, run, slave
from quadcosim.orchestrator.algorithm import FixedStepAlgorithm
from quadcosim.orchestrator.execution import BLOCK_ROWS, Execution
from quadcosim.orchestrator.manipulators import Manipulator
from quadcosim.orchestrator.observers import Observer
from quadcosim.orchestrator.slave import Slave
from quadcosim.paper.project import load

from ..conftest import SCENARIOS, assert_same_run, simulate
from .conftest import GAIN_LOOP

WAYS = ["runs", "steps", "python"]


class EveryStep(Observer):
    """Watches each step: the execution then takes the steps one by one."""

    def __init__(self):
        self.steps = 0

    def step_complete(self, k, t, bus):
        self.steps += 1


@pytest.fixture(params=WAYS)
def way(request, monkeypatch):
    if request.param == "python":
        monkeypatch.delattr(Slave, "fmi_functions")
    return request.param


def observers(way: str) -> list[Observer]:
    return [EveryStep()] if way == "steps" else []


# A ramp and a set on master-owned slots, a bias on a connection (a sensor fault: the run
# leaves the compiled steps for the Python loop and comes back after the reset), events off
# the recording grid, and rows recorded every 3rd step.
EVENTS = ('events=['
          '{time = 0.1004, variable = "plant.dist_tau_phi", action = "ramp", value = 0.4, '
          'duration = 0.3}, '
          '{time = 0.25, variable = "plant.dist_tau_psi", action = "set", value = 0.5}, '
          '{time = 0.5, variable = "plant.z", action = "bias", value = 0.01}, '
          '{time = 0.7, variable = "plant.z", action = "reset"}]')
OVERRIDES = ["stop_time=1.2", "record={interval = 0.003}", EVENTS]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_runs_of_steps_give_the_bits_of_single_steps(project_fmus, algorithm, monkeypatch):
    """The paper's loop with every kind of event, both algorithms, three ways: one run."""
    results, runs = {}, {}
    compiled_runs = FixedStepAlgorithm.run_steps
    for way in WAYS:
        calls = runs[way] = []

        def spy(self, k, k_end, *args, calls=calls):
            calls.append(k_end - k)
            return compiled_runs(self, k, k_end, *args)

        with monkeypatch.context() as patch:
            patch.setattr(FixedStepAlgorithm, "run_steps", spy)
            if way == "python":
                patch.delattr(Slave, "fmi_functions")
            results[way] = simulate(SCENARIOS / "paper.toml", OVERRIDES, algorithm,
                                    observers=observers(way))
    # the runs way: 101 steps to the ramp, one at a time while it ramps (to 0.4004 s), 99 to
    # the fault, the fault's 200 steps in the Python loop, 500 from its reset to the stop
    assert runs["runs"] == [101] + [1] * 300 + [99] + [500]
    assert runs["steps"] == runs["python"] == []
    for way in ("steps", "python"):
        assert_same_run(results["runs"], results[way])
        assert results["runs"].summary["run"]["steps"] == results[way].summary["run"]["steps"]
        assert (results["runs"].summary["run"]["applied_events"]
                == results[way].summary["run"]["applied_events"])
    assert results["runs"].time.size == 401
    assert len(results["runs"].summary["run"]["applied_events"]) == 4


def test_manipulators_are_called_where_they_say_they_act(project_fmus):
    """A manipulator without ``next_step`` is called at every point; one that names its
    next step only there (and at t_0); both change the run as they would step by step."""

    class Every(Manipulator):
        def attach(self, execution):
            self.calls = []

        def step_commencing(self, k, t):
            self.calls.append(k)

    class Sparse(Every):
        def attach(self, execution):
            super().attach(execution)
            self.slot = execution.algorithm.bus.index[("plant", "dist_tau_theta")]
            self.bus = execution.algorithm.bus.values

        def step_commencing(self, k, t):
            super().step_commencing(k, t)
            if k == 300:
                self.bus[self.slot] = 0.2

        def next_step(self, k):
            return max(k, 300) if k <= 300 else 10**9

    scenario = load(SCENARIOS / "paper.toml", ["stop_time=0.6"])
    every, sparse = Every(), Sparse()
    batched = run(scenario, write=False, collect=True, manipulators=[every, sparse])
    assert every.calls == list(range(601))
    assert sparse.calls == [0, 300, 600]  # t_0, its step, and the stop time
    stepped_sparse = Sparse()
    stepped = run(scenario, write=False, collect=True, manipulators=[stepped_sparse],
                  observers=[EveryStep()])
    assert stepped_sparse.calls == list(range(601))
    assert_same_run(batched, stepped)
    assert batched["plant.theta"][-1] != run(scenario, write=False, collect=True)["plant.theta"][-1]


def test_divergence_stops_at_the_same_step_with_the_same_rows(write_scenario, way):
    """y = k x overflows at the second step (the test FMUs; see test_master's mock twin)."""
    path = write_scenario(GAIN_LOOP + "    parameters = { k = 1e308 }\n")
    with pytest.raises(SimulationError, match=r"diverged: gain.y = inf at t = 0.01 s") as info:
        run(load_scenario(path), write=False, collect=True, observers=observers(way))
    partial = info.value.result
    assert info.value.time == pytest.approx(0.01)
    assert partial.time.size == 2 and partial["gain.y"][1] == np.inf


@pytest.mark.parametrize("stop", ["0.5", "6.0"])
def test_a_failing_fmu_keeps_every_row_before_its_step(write_scenario, way, stop):
    """The failure at t = 0.49 s (row 49 kept, 50 not) and, with 600 rows, after the first
    full block was handed over: the partial table has all rows before the failing step.
    The FMU fails with fmi2Discard: pythonfmu's fmi2Fatal (mode "raise") leaves the shared
    interpreter damaged, and is tested in a process of its own (test_errors)."""
    fail_at = float(stop) - 0.01
    path = write_scenario(f"""
        stop_time = {float(stop) + 1.0}
        step = 0.01
        [instances.src]
        fmu = "{{failing}}"
        sampled_data = true
        parameters = {{ fail_at = {fail_at}, mode = "discard" }}
        """)
    with pytest.raises(SimulationError, match=f"at t = {fail_at:g} s returned fmi2Discard") \
            as info:
        run(load_scenario(path), write=False, collect=True, observers=observers(way))
    assert not slave.FATAL_IN_PROCESS
    partial = info.value.result
    rows = round(fail_at / 0.01)
    assert rows > BLOCK_ROWS or stop == "0.5"
    assert partial.time.size == rows
    np.testing.assert_allclose(partial.time, np.arange(rows) * 0.01, rtol=0, atol=1e-12)


def test_progress_and_signals_are_seen_at_least_every_block(project_fmus):
    """``advanced`` reaches the stop time, never more than a block of steps apart."""

    class Advances(Observer):
        def started(self, execution):
            self.points = []

        def advanced(self, k, t):
            self.points.append(k)

    watcher = Advances()
    scenario = load(SCENARIOS / "paper.toml", ["stop_time=3.0"])
    run(scenario, write=False, observers=[watcher])
    points = np.array(watcher.points)
    assert points[-1] == scenario.n_steps and np.all(np.diff(points) > 0)
    assert np.diff(np.concatenate([[0], points])).max() <= BLOCK_ROWS
    # the paper's events at 5, 15 and 25 s are outside this run: only the block bounds it
    assert len(points) == -(-scenario.n_steps // BLOCK_ROWS)


def test_a_single_step_is_the_libcosim_contract(project_fmus):
    """``Execution.step`` stays one macro step (manipulators → algorithm → observers)."""
    from quadcosim.orchestrator.slave import Slave as FmuSlave

    scenario = load(SCENARIOS / "paper.toml", ["stop_time=0.2"])
    slaves = {name: FmuSlave(inst) for name, inst in scenario.instances.items()}
    try:
        execution = Execution(scenario, slaves)
        execution.algorithm.initialize()
        execution.start()
        execution.step()
        assert execution.k == 1 and execution.rows == 1
    finally:
        for instance in slaves.values():
            instance.free()

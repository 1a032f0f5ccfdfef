"""The master's algorithms, events and recording, against closed-form recurrences.

Loop: an Euler integrator (continuous: x after doStep(t, h) is x(t + h)) and a sampled-data
gain y = k·u (y computed in doStep(t, h) from u at t), x -> gain.u, gain.y -> int.u. Most
tests step pure-Python mock slaves (tests/orchestrator/mock_slave.py, as libcosim's tests
do); the same loop through real FMUs (tiny pythonfmu FMUs) checks the FMI path.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from quadcosim.errors import SimulationError, UserError
from quadcosim.orchestrator import Manipulator, Observer, load_scenario, run
from quadcosim.orchestrator.algorithm import stepping_order
from quadcosim.orchestrator.manipulators import Manipulation, event_step
from quadcosim.orchestrator.parse import parse_toml
from quadcosim.orchestrator.resolve import resolve_scenario
from quadcosim.orchestrator.structure import Event

from .mock_slave import MockSlaves, mock_resolver

H = 0.01
LOOP = """
    stop_time = 1.0
    step = 0.01
    {extra}
    connections = ["int.x -> gain.u", "gain.y -> int.u"]
    [instances.int]
    fmu = "{integrator}"
    [instances.gain]
    fmu = "{gain}"
    sampled_data = true
    {gain_extra}
    parameters = {{ k = -1.0 }}
    """


def mock_scenario(tmp_path, text: str, overrides=()):
    path = tmp_path / "mock.toml"
    path.write_text(textwrap.dedent(text).replace("{integrator}", "mock:integrator")
                    .replace("{gain}", "mock:gain"))
    return resolve_scenario(parse_toml(path), overrides, mock_resolver)


def loop_text(extra: str = "", gain_extra: str = "", events: str = "") -> str:
    return (LOOP.replace("{extra}", extra).replace("{gain_extra}", gain_extra)
            .replace("{{", "{").replace("}}", "}")) + events


def mock_run(tmp_path, text: str, **options):
    slaves = MockSlaves()
    result = run(mock_scenario(tmp_path, text), write=False, collect=True,
                 slave_factory=slaves, **options)
    return result, slaves.slaves


def euler_loop(n: int = 100, delay: bool = False, hold: int = 1) -> np.ndarray:
    x = np.empty(n + 1)
    x[0], y_previous = 1.0, 0.0
    for k in range(n):
        if delay:  # Jacobi: the integrator steps on the gain's previous output
            x[k + 1] = x[k] + H * y_previous
            y_previous = -x[k]
        else:
            x[k + 1] = x[k] - H * x[k - k % hold]
    return x


def test_gauss_seidel_is_the_exact_discrete_loop(tmp_path):
    result, _ = mock_run(tmp_path, loop_text())
    x = euler_loop()
    assert result.summary["order"] == ["gain", "int"]
    np.testing.assert_allclose(result.time, np.arange(101) * H, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(result["int.x"], x)
    # Row k holds the gain's output computed at t_k; the last row repeats it.
    np.testing.assert_array_equal(result["gain.y"][:-1], -x[:-1])
    assert result["gain.y"][-1] == result["gain.y"][-2]


def test_jacobi_adds_one_step_of_delay(tmp_path):
    result, _ = mock_run(tmp_path, loop_text(extra='algorithm = "jacobi"'))
    x = euler_loop(delay=True)
    np.testing.assert_array_equal(result["int.x"], x)
    np.testing.assert_array_equal(result["gain.y"][:-1], -x[:-1])


def test_multi_rate_holds_the_slow_instance_between_its_steps(tmp_path):
    result, slaves = mock_run(tmp_path, loop_text(gain_extra="step = 0.05"))
    x = euler_loop(hold=5)
    np.testing.assert_array_equal(result["int.x"], x)
    np.testing.assert_array_equal(result["gain.y"][:-1], -x[(np.arange(100) // 5) * 5])
    assert result.summary["run"]["steps"] == {"gain": 20, "int": 100}
    steps = [c for c in slaves["gain"].calls if c[0] == "step"]
    assert [c[1] for c in steps[:3]] == [0.0, 0.05, 0.1] and steps[0][2] == 0.05


def test_the_same_loop_through_real_fmus(write_scenario):
    """Gauss–Seidel and Jacobi through the FMI path (tiny pythonfmu FMUs) equal the mocks."""
    for extra, x in (("", euler_loop()), ('algorithm = "jacobi"', euler_loop(delay=True))):
        result = run(load_scenario(write_scenario(loop_text(extra=extra))), write=False,
                     collect=True)
        np.testing.assert_array_equal(result["int.x"], x)


def test_plain_pythonfmu_fmus_have_their_exit_time_helper_released(write_scenario,
                                                                    project_fmus):
    """A plain pythonfmu 0.7 FMU would free its interpreter helper twice at process exit (a
    use-after-free valgrind shows in ``finalizePythonInterpreter``; it aborted about one test
    session in three): the master releases the helper once the instance exists. The
    project's FMUs do it in their shim, whose binary exports no such function."""
    from quadcosim.orchestrator.slave import Slave

    scenario = load_scenario(write_scenario(loop_text()))
    for name in ("int", "gain"):
        slave = Slave(scenario.instances[name])
        try:
            assert slave.pythonfmu_helper_released, name
            # the instance works on after the release, and another instance can be made
            slave.setup(0.0, 1.0)
            slave.exit_initialization()
            Slave(scenario.instances[name]).free()
        finally:
            slave.free()
    own = load_scenario(write_scenario(f"""
        stop_time = 0.01
        [instances.plant]
        fmu = "{project_fmus['QuadrotorPlant']}"
        """, name="own.toml"))
    slave = Slave(own.instances["plant"])
    try:
        assert not slave.pythonfmu_helper_released
    finally:
        slave.free()


def test_given_order_is_used_and_its_timing_violation_reported(tmp_path):
    result, _ = mock_run(tmp_path, loop_text(extra='order = ["int", "gain"]'))
    assert result.summary["order"] == ["int", "gain"]
    assert any("gain before int" in w or "int before gain" in w
               for w in result.summary["order_warnings"])


def test_algebraic_loop_of_sampled_data_instances_is_reported(tmp_path):
    text = """
        stop_time = 0.1
        step = 0.01
        {algorithm}
        connections = ["a.y -> b.u", "b.y -> a.u"]
        [instances.a]
        fmu = "mock:gain"
        sampled_data = true
        [instances.b]
        fmu = "mock:gain"
        sampled_data = true
        """
    scenario = mock_scenario(tmp_path, text.replace("{algorithm}", ""))
    with pytest.raises(UserError, match="algebraic loop between the sampled-data instances "
                                        "a -> b -> a.*jacobi"):
        stepping_order(scenario)
    result, _ = mock_run(tmp_path, text.replace("{algorithm}", 'algorithm = "jacobi"'))
    assert result.complete


def test_sampled_data_and_step_come_from_the_fmus_annotation(tmp_path):
    """A sampled-data FMU (its SampledData annotation names period parameter T) steps at T
    and is sampled_data without the scenario saying so; contradicting it is an error."""
    text = """
        stop_time = 1.0
        step = 0.01
        connections = ["int.x -> g.u", "g.y -> int.u"]
        [instances.int]
        fmu = "mock:integrator"
        [instances.g]
        fmu = "mock:sampled_gain"
        parameters = { k = -1.0 }
        """
    scenario = mock_scenario(tmp_path, text)
    assert scenario.instances["g"].sampled_data and scenario.instances["g"].step == 0.05
    assert mock_scenario(tmp_path, text, ["g.T=0.1"]).instances["g"].step == 0.1
    with pytest.raises(UserError, match=r"instances.g.sampled_data: false contradicts the FMU, "
                                        r"which declares itself a sampled-data controller"):
        mock_scenario(tmp_path, text.replace('fmu = "mock:sampled_gain"',
                                             'fmu = "mock:sampled_gain"\nsampled_data = false'))
    with pytest.raises(UserError, match=r"instances.g.step: step 0.03 s does not divide the "
                                        r"FMU's T = 0.05 s"):
        mock_scenario(tmp_path, text.replace('fmu = "mock:sampled_gain"',
                                             'fmu = "mock:sampled_gain"\nstep = 0.03'))


EVENTS = """
    [[events]]
    time = 0.3
    variable = "int.x"
    action = "bias"
    value = 0.5
    [[events]]
    time = 0.6
    variable = "int.x"
    action = "reset"
    [[events]]
    time = 0.7
    variable = "gain.k"
    action = "set"
    value = -2.0
    """


def test_sensor_bias_alters_the_connection_and_reset_removes_it(tmp_path):
    result, _ = mock_run(tmp_path, loop_text(events=EVENTS))
    x, k_gain = np.empty(101), -1.0
    x[0] = 1.0
    for k in range(100):
        measured = x[k] + (0.5 if 30 <= k < 60 else 0.0)
        gain = -2.0 if k >= 70 else k_gain
        x[k + 1] = x[k] + H * gain * measured
    np.testing.assert_allclose(result["int.x"], x, rtol=0, atol=1e-15)
    # The recorded output is the true value; the gain saw the biased one.
    assert result["gain.y"][40] == pytest.approx(-(result["int.x"][40] + 0.5), abs=1e-15)
    assert result["gain.k"][69] == -1.0 and result["gain.k"][70] == -2.0  # tunable parameter
    assert [e["event"] for e in result.summary["run"]["applied_events"]] == [
        "events[0] bias int.x", "events[1] reset int.x", "events[2] set gain.k"]


def test_set_and_ramp_on_an_unconnected_input(tmp_path):
    text = """
        stop_time = 1.0
        step = 0.01
        [instances.int]
        fmu = "mock:integrator"
        parameters = { x0 = 0.0, u = 1.0 }
        [[events]]
        time = 0.5
        variable = "int.u"
        action = "set"
        value = 0.0
        [[events]]
        time = 0.5
        variable = "int.u"
        action = "ramp"
        value = 2.0
        duration = 0.2
        label = "rising input"
        """
    result, _ = mock_run(tmp_path, text)
    u = np.where(np.arange(101) < 50, 1.0, 2.0 * np.clip((np.arange(101) - 50) / 20, 0, 1))
    np.testing.assert_allclose(result["int.u"], u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["int.x"][1:], np.cumsum(H * u[:-1]), rtol=0, atol=1e-12)
    assert result.summary["run"]["applied_events"][1]["event"] == "rising input"


def test_manipulation_arithmetic_and_event_grid():
    m = Manipulation()
    m.apply_event(Event(1.0, ("a", "b"), "bias", 0.5), 1.0)
    m.apply_event(Event(2.0, ("a", "b"), "ramp", 1.0, 2.0), 2.0)
    assert m.value(10.0, 3.0) == pytest.approx(11.0)
    m.apply_event(Event(4.0, ("a", "b"), "set", 3.0), 4.0)
    assert m.value(10.0, 5.0) == pytest.approx(4.5)
    m.apply_event(Event(6.0, ("a", "b"), "reset"), 6.0)
    assert not m.active and m.value(10.0, 7.0) == 10.0
    assert event_step(Event(5.0, ("a", "b"), "set", 1.0), 0.0, 0.001) == 5000
    assert event_step(Event(0.0105, ("a", "b"), "set", 1.0), 0.0, 0.001) == 11


def test_step_is_manipulators_then_algorithm_then_observers(tmp_path):
    """A manipulator and an observer added from Python see each step in libcosim's order;
    the manipulator's change reaches the instances of that very step."""
    log: list[tuple] = []

    class Kick(Manipulator):
        def attach(self, execution):
            self.bus = execution.algorithm.bus

        def step_commencing(self, k, t):
            log.append(("manipulator", k))
            if k == 10:
                self.bus.values[self.bus.index[("int", "x")]] += 1.0  # seen by the gain

    class Watch(Observer):
        def step_complete(self, k, t, bus):
            log.append(("observer", k))

        def recorded(self, rows):
            log.append(("rows", rows.shape[0]))

    slaves = MockSlaves()
    scenario = mock_scenario(tmp_path, loop_text())
    result = run(scenario, write=False, collect=True, slave_factory=slaves,
                 manipulators=[Kick()], observers=[Watch()])
    steps = [e for e in log if e[0] != "rows"]
    assert steps[:4] == [("manipulator", 0), ("observer", 0), ("manipulator", 1),
                         ("observer", 1)]
    assert steps[-2:] == [("manipulator", 100), ("observer", 100)]  # the stop time, no step
    assert sum(n for kind, n in log if kind == "rows") == 101
    gain_inputs = [c[3]["u"] for c in slaves.slaves["gain"].calls if c[0] == "step"]
    assert gain_inputs[10] == euler_loop()[10] + 1.0 == result["int.x"][10]  # kicked
    assert all(s.freed for s in slaves.slaves.values())


def test_non_finite_guard_stops_at_the_first_bad_value(tmp_path):
    text = loop_text().replace("parameters = { k = -1.0 }", "parameters = { k = 1e308 }")
    # y = k x overflows at the second step: x(0.01) = 1 + 0.01·1e308, y(0.01) = k·x = inf
    with pytest.raises(SimulationError, match=r"diverged: gain.y = inf at t = 0.01 s") as info:
        mock_run(tmp_path, text)
    assert info.value.instance == "gain" and info.value.time == pytest.approx(0.01)
    partial = info.value.result
    assert not partial.complete and partial.time.size == 2 and partial["gain.y"][1] == np.inf


def test_failing_slave_keeps_the_rows_before_the_failure(tmp_path):
    text = """
        stop_time = 1.0
        step = 0.01
        [instances.src]
        fmu = "mock:failing"
        sampled_data = true
        """
    with pytest.raises(SimulationError, match="mock failure at t = 0.5 s") as info:
        mock_run(tmp_path, text)
    partial = info.value.result
    assert not partial.complete and partial.time[-1] == pytest.approx(0.49)


def test_result_as_structured_array(tmp_path):
    result, _ = mock_run(tmp_path, loop_text())
    table = result.to_structured()
    assert table.dtype.names == ("time", "int.x", "gain.y")
    np.testing.assert_array_equal(table["int.x"], result["int.x"])


def test_compiled_stepper_gives_the_python_loops_bits(project_fmus, monkeypatch):
    """The compiled stepper (instances that are FMUs) and the Python loop (any slave) step
    the paper's loop to the same bits, including a sensor fault that switches a run from the
    first to the second mid-way."""
    from quadcosim.orchestrator.slave import Slave

    from ..conftest import SCENARIOS, assert_same_run, simulate

    overrides = ["stop_time=1.0"]
    faulty = ["stop_time=1.0", 'events=[{time = 0.5, variable = "plant.z", action = "bias", '
                               'value = 0.01}]']
    compiled = simulate(SCENARIOS / "paper.toml", overrides)
    compiled_fault = simulate(SCENARIOS / "paper.toml", faulty)
    monkeypatch.delattr(Slave, "fmi_functions")
    python = simulate(SCENARIOS / "paper.toml", overrides)
    python_fault = simulate(SCENARIOS / "paper.toml", faulty)
    for a, b in ((compiled, python), (compiled_fault, python_fault)):
        assert_same_run(a, b)
        assert a.summary["run"]["steps"] == b.summary["run"]["steps"]
    assert not np.array_equal(compiled["mpc.U1"], compiled_fault["mpc.U1"])


def test_a_scenario_of_unrelated_fmus_runs_without_any_quadrotor_code(write_scenario,
                                                                       tmp_path):
    """The generic master, in a fresh interpreter, runs the two tiny test FMUs to files and
    never imports the quadrotor's packages (models, fmus, paper) nor the applications'."""
    import subprocess
    import sys

    scenario = write_scenario(loop_text())
    code = f"""
import sys
from quadcosim.orchestrator import load_scenario, run
result = run(load_scenario({str(scenario)!r}), out={str(tmp_path / "out")!r})
assert result.complete and result.files == ["results.csv", "summary.json"], result.files
loaded = sorted(m for m in sys.modules if m.startswith("quadcosim."))
print(loaded)
assert not [m for m in loaded if m.split(".")[1] in
            ("models", "fmus", "paper", "analysis", "campaigns", "interop")], loaded
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert "quadcosim.orchestrator.execution" in done.stdout


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_an_interrupted_run_keeps_every_recorded_row_readable(tmp_path, fmt):
    """A SIGINT delivered mid-run (here by the run itself, as the step at t = 0.5 s begins)
    stops it at the next step boundary, t = 0.51 s: exit status Interrupted, every row recorded
    until then (t = 0 … 0.5 s) in the partial table (CSV and Parquet alike),
    summary.partial.json incomplete with the time reached."""
    import json
    import os
    import signal

    from quadcosim.errors import Interrupted
    from quadcosim.orchestrator.tables import read_table

    class SendSigint(Manipulator):
        def step_commencing(self, k, t):
            if k == 50:
                os.kill(os.getpid(), signal.SIGINT)

    text = loop_text(events=f'    [record]\n    format = "{fmt}"\n')
    out = tmp_path / "out"
    with pytest.raises(Interrupted, match=r"interrupted \(SIGINT\) at t = 0.51 s") as info:
        run(mock_scenario(tmp_path, text), out=out, slave_factory=MockSlaves(),
            manipulators=[SendSigint()])
    assert info.value.exit_code == 130
    time, columns = read_table(out / f"results.{fmt}.partial")
    np.testing.assert_allclose(time, np.arange(51) * H, atol=1e-12)
    np.testing.assert_array_equal(columns["int.x"], euler_loop()[:51])
    summary = json.loads((out / "summary.partial.json").read_text())
    assert summary["status"] == "incomplete"
    assert summary["interrupted_at_s"] == pytest.approx(0.51)
    assert not (out / f"results.{fmt}").exists()


def test_a_signal_while_the_files_open_ends_at_the_first_step_with_a_partial_summary(tmp_path):
    """A SIGTERM that arrives while the observers start (the table has just been created) is
    held to the first step boundary: the run stops at t = 0.01 s with the row of t = 0 in
    the partial table and summary.partial.json beside it, never a table alone."""
    import json
    import os
    import signal

    from quadcosim.errors import Interrupted
    from quadcosim.orchestrator.tables import read_table

    class SendSigtermAtStart(Observer):
        def started(self, execution):
            os.kill(os.getpid(), signal.SIGTERM)

    out = tmp_path / "out"
    with pytest.raises(Interrupted, match=r"interrupted \(SIGTERM\) at t = 0.01 s; partial "
                                          r"results in ") as info:
        run(mock_scenario(tmp_path, loop_text()), out=out, slave_factory=MockSlaves(),
            observers=[SendSigtermAtStart()])
    assert info.value.exit_code == 143
    time, columns = read_table(out / "results.csv.partial")
    np.testing.assert_array_equal(time, [0.0])
    np.testing.assert_array_equal(columns["int.x"], euler_loop()[:1])
    summary = json.loads((out / "summary.partial.json").read_text())
    assert summary["status"] == "incomplete"
    assert summary["interrupted_at_s"] == pytest.approx(H)

"""The master's algorithms, events and recording on tiny FMUs, against closed-form recurrences.

Loop: an Euler integrator (continuous: x after doStep(t, h) is x(t + h)) and a sampled-data
gain y = k·u (y computed in doStep(t, h) from u at t), x -> gain.u, gain.y -> int.u.
"""

from __future__ import annotations

import numpy as np
import pytest

from quadcosim.errors import UserError
from quadcosim.orchestrator import load_scenario, run
from quadcosim.orchestrator.algorithm import stepping_order
from quadcosim.orchestrator.events import Manipulation, event_step
from quadcosim.orchestrator.scenario import EventSpec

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


def loop(write_scenario, extra: str = "", gain_extra: str = "", events: str = ""):
    text = LOOP.replace("{extra}", extra).replace("{gain_extra}", gain_extra)
    text = text.replace("{{", "{").replace("}}", "}")
    return write_scenario(text + events)


def test_gauss_seidel_is_the_exact_discrete_loop(write_scenario):
    result = run(loop(write_scenario), write=False)
    x = np.empty(101)
    x[0] = 1.0
    for k in range(100):
        x[k + 1] = x[k] + H * (-1.0 * x[k])
    assert result.summary["order"] == ["gain", "int"]
    np.testing.assert_allclose(result.time, np.arange(101) * H, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(result["int.x"], x)
    # Row k holds the gain's output computed at t_k; the last row repeats it.
    np.testing.assert_array_equal(result["gain.y"][:-1], -x[:-1])
    assert result["gain.y"][-1] == result["gain.y"][-2]


def test_jacobi_adds_one_step_of_delay(write_scenario):
    result = run(loop(write_scenario, extra='algorithm = "jacobi"'), write=False)
    x = np.empty(101)
    x[0], y_previous = 1.0, 0.0  # the gain's output before its first step
    for k in range(100):
        x[k + 1] = x[k] + H * y_previous
        y_previous = -x[k]
    np.testing.assert_array_equal(result["int.x"], x)
    np.testing.assert_array_equal(result["gain.y"][:-1], -x[:-1])


def test_multi_rate_holds_the_slow_instance_between_its_steps(write_scenario):
    result = run(loop(write_scenario, gain_extra="step = 0.05"), write=False)
    x = np.empty(101)
    x[0] = 1.0
    for k in range(100):
        x[k + 1] = x[k] - H * x[k - k % 5]
    np.testing.assert_array_equal(result["int.x"], x)
    np.testing.assert_array_equal(result["gain.y"][:-1], -x[(np.arange(100) // 5) * 5])
    assert result.summary["run"]["steps"] == {"gain": 20, "int": 100}


def test_given_order_is_used_and_its_timing_violation_reported(write_scenario):
    result = run(loop(write_scenario, extra='order = ["int", "gain"]'), write=False)
    assert result.summary["order"] == ["int", "gain"]
    assert any("gain before int" in w or "int before gain" in w
               for w in result.summary["order_warnings"])


def test_algebraic_loop_of_sampled_data_instances_is_reported(write_scenario):
    text = """
        stop_time = 0.1
        step = 0.01
        {algorithm}
        connections = ["a.y -> b.u", "b.y -> a.u"]
        [instances.a]
        fmu = "{gain}"
        sampled_data = true
        [instances.b]
        fmu = "{gain}"
        sampled_data = true
        """
    scenario = load_scenario(write_scenario(text.replace("{algorithm}", "")))
    with pytest.raises(UserError, match="algebraic loop between the sampled-data instances "
                                        "a -> b -> a.*jacobi"):
        stepping_order(scenario)
    jacobi = write_scenario(text.replace("{algorithm}", 'algorithm = "jacobi"'), "j.toml")
    assert run(jacobi, write=False).complete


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


def test_sensor_bias_alters_the_connection_and_reset_removes_it(write_scenario):
    result = run(loop(write_scenario, events=EVENTS), write=False)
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


def test_set_and_ramp_on_an_unconnected_input(write_scenario):
    text = """
        stop_time = 1.0
        step = 0.01
        [instances.int]
        fmu = "{integrator}"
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
        """
    result = run(write_scenario(text), write=False)
    u = np.where(np.arange(101) < 50, 1.0, 2.0 * np.clip((np.arange(101) - 50) / 20, 0, 1))
    np.testing.assert_allclose(result["int.u"], u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["int.x"][1:], np.cumsum(H * u[:-1]), rtol=0, atol=1e-12)


def test_manipulation_arithmetic_and_event_grid():
    m = Manipulation()
    m.apply_event(EventSpec(1.0, ("a", "b"), "bias", 0.5), 1.0)
    m.apply_event(EventSpec(2.0, ("a", "b"), "ramp", 1.0, 2.0), 2.0)
    assert m.value(10.0, 3.0) == pytest.approx(11.0)
    m.apply_event(EventSpec(4.0, ("a", "b"), "set", 3.0), 4.0)
    assert m.value(10.0, 5.0) == pytest.approx(4.5)
    m.apply_event(EventSpec(6.0, ("a", "b"), "reset"), 6.0)
    assert not m.active and m.value(10.0, 7.0) == 10.0
    assert event_step(EventSpec(5.0, ("a", "b"), "set", 1.0), 0.0, 0.001) == 5000
    assert event_step(EventSpec(0.0105, ("a", "b"), "set", 1.0), 0.0, 0.001) == 11


def test_result_as_structured_array(write_scenario):
    result = run(loop(write_scenario), write=False)
    table = result.to_structured()
    assert table.dtype.names == ("time", "int.x", "gain.y")
    np.testing.assert_array_equal(table["int.x"], result["int.x"])

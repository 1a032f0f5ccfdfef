"""Bad input through ``quadcosim run``: one line naming the file and the field or line, exit
code 2, no traceback, nothing overwritten; and an FMU that fails mid-run keeps its partial
results, marked incomplete."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from quadcosim.cli import main as quadcosim
from quadcosim.orchestrator import SimulationError, load_scenario, run
from quadcosim.orchestrator.tables import read_table

from ..conftest import simulate
from .conftest import GAIN_LOOP, REPO

GOOD = GAIN_LOOP


@pytest.fixture
def out_dir(tmp_path):
    """An output folder holding a previous run's files, which bad input must not touch."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("time,old\n0,1\n")
    (out / "summary.json").write_text('{"status": "complete"}\n')
    return out


def run_cli(capsys, scenario, out_dir, *extra) -> tuple[int, str]:
    before = {p.name: p.read_bytes() for p in out_dir.iterdir()}
    code = quadcosim(["run", str(scenario), "--out", str(out_dir), "--no-progress", *extra])
    err = capsys.readouterr().err
    after = {p.name: p.read_bytes() for p in out_dir.iterdir()}
    assert after == before, "bad input must not write or overwrite anything"
    return code, err


@pytest.mark.parametrize("case, text, expected", [
    ("toml syntax", GOOD.replace('step = 0.01', 'step = = 0.01'),
     r"scenario.toml:3: TOML syntax error: .*line 3"),
    ("unknown instance", GOOD.replace('"int.x -> gain.u"', '"intx.x -> gain.u"'),
     r"scenario.toml:4: connections\[0\] 'intx.x -> gain.u': unknown instance 'intx' "
     r"\(instances: int, gain\)"),
    ("unknown variable", GOOD.replace('"int.x -> gain.u"', '"int.xx -> gain.u"'),
     r"scenario.toml:4: connections\[0\] 'int.xx -> gain.u': unknown variable int.xx "
     r"\(valid outputs of int: x\)"),
    ("output to output", GOOD.replace('"int.x -> gain.u"', '"int.x -> gain.y"'),
     r"scenario.toml:4: connections\[0\] 'int.x -> gain.y': destination gain.y is an output, "
     r"expected an input \(inputs of gain: u\)"),
    ("not multiple", GOOD + "    step = 0.015\n",
     r"scenario.toml:\d+: instances.gain.step: step 0.015 s of gain is not an integer multiple "
     r"of the base step 0.01 s"),
    ("subnormal step", GOOD.replace("step = 0.01", "step = 5e-324"),
     r"scenario.toml:2: stop_time: the run has inf base steps of 4.94066e-324 s, more than "
     r"the limit of 1e\+10; shorten stop_time or lengthen step"),
    ("huge instance step", GOOD + "    step = 1e308\n",
     r"scenario.toml:\d+: instances.gain.step: step 1e\+308 s of gain is not an integer "
     r"multiple of the base step 0.01 s"),
    ("stop not multiple", GOOD.replace("stop_time = 1.0", "stop_time = 1.005"),
     r"scenario.toml:2: stop_time: the run length 1.005 s is not an integer multiple"),
    ("unknown field", GOOD.replace("step = 0.01", "step = 0.01\nstepp = 2"),
     r"scenario.toml: stepp|scenario.toml.*Additional properties are not allowed \('stepp'"),
    ("bad type", GOOD.replace("step = 0.01", 'step = "fast"'),
     r"scenario.toml:3: step: 'fast' is not of type 'number'"),
    ("fmu missing", GOOD.replace("{gain}", "missing/Gain.fmu"),
     r"scenario.toml:8: instances.gain.fmu: FMU file not found: .*missing/Gain.fmu"),
    ("not a zip", GOOD.replace("{gain}", "{not_a_zip}"),
     r"scenario.toml:8: instances.gain.fmu: not an FMU \(not a zip archive\)"),
    ("no description", GOOD.replace("{gain}", "{no_description}"),
     r"scenario.toml:8: instances.gain.fmu: not an FMU \(no modelDescription.xml\)"),
    ("unconnected no start", GOOD.replace('"int.x -> gain.u", ', "").replace(
        "{gain}", "{no_start}"),
     r"scenario.toml:7: instances.gain: input u is not connected and has no start value; "
     r"connect it or give instances.gain.parameters.u"),
    ("unknown parameter", GOOD + "    parameters = { kk = 1.0 }\n",
     r"scenario.toml:\d+: instances.gain.parameters.kk: unknown parameter of gain "
     r"\(parameters and inputs: u, k\)"),
    ("non-tunable event", GOOD + """
    [[events]]
    time = 0.5
    variable = "int.x0"
    action = "set"
    value = 1.0
    """, r"scenario.toml:\d+: events\[0\].variable: int.x0 is a fixed parameter; only tunable"),
    ("ramp without duration", GOOD + """
    [[events]]
    time = 0.5
    variable = "gain.k"
    action = "ramp"
    value = 1.0
    """, r"scenario.toml:\d+: events\[0\]: 'duration' is a required property"),
])
def test_bad_input_is_one_line_exit_2_nothing_overwritten(case, text, expected, capsys,
                                                         write_scenario, out_dir):
    code, err = run_cli(capsys, write_scenario(text), out_dir)
    assert code == 2, case
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("quadcosim run: error: ")
    assert re.search(expected, lines[0]), lines[0]


def test_bad_set_and_missing_scenario(capsys, write_scenario, out_dir, tmp_path):
    code, err = run_cli(capsys, write_scenario(GOOD), out_dir, "--set", "gian.k=2")
    assert code == 2 and "--set 'gian.k=2': unknown instance 'gian' (instances: int, gain)" in err
    code, err = run_cli(capsys, tmp_path / "nope.toml", out_dir)
    assert code == 2 and "nope.toml: scenario file not found" in err


@pytest.mark.parametrize("mode", ["raise", "discard"])
def test_fmu_failing_mid_run_keeps_partial_results(mode, capsys, write_scenario, out_dir):
    """``raise``: the slave raises in doStep and pythonfmu returns fmi2Fatal; ``discard``: it
    returns False (fmi2Discard). The fmi2Fatal case runs in its own process, as a user runs
    it: pythonfmu's handling of a Python exception leaves the shared interpreter's heap
    damaged (the process may abort at exit after many more FMU calls), and after fmi2Fatal
    the FMI standard forbids any further call, so the instance is never freed."""
    text = f"""
        stop_time = 1.0
        step = 0.01
        connections = ["src.y -> int.u"]
        [instances.src]
        fmu = "{{failing}}"
        sampled_data = true
        parameters = {{ fail_at = 0.5, mode = "{mode}" }}
        [instances.int]
        fmu = "{{integrator}}"
        """
    scenario = write_scenario(text)
    command = ["run", str(scenario), "--out", str(out_dir), "--no-progress"]
    if mode == "raise":
        done = subprocess.run([sys.executable, "-m", "quadcosim", *command],
                              capture_output=True, text=True, timeout=60)
        code, err = done.returncode, done.stderr
    else:
        code = quadcosim(command)
        err = capsys.readouterr().err
    assert code == 3 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    status = {"raise": "fmi2Fatal", "discard": "fmi2Discard"}[mode]
    assert re.search(rf"QcTestFailing.fmu: instance 'src': fmi2DoStep\(h = 0.01 s\) at "
                     rf"t = 0.5 s returned {status}", err), err
    if mode == "raise":
        assert "injected failure at t = 0.5 s" in err
    assert "partial results in" in err
    # The previous complete run is untouched; the partial table is readable and marked.
    assert (out_dir / "results.csv").read_text() == "time,old\n0,1\n"
    summary = json.loads((out_dir / "summary.partial.json").read_text())
    assert summary["status"] == "incomplete" and "fmi2DoStep" in summary["error"]
    time, columns = read_table(out_dir / "results.csv.partial")
    assert time[-1] == pytest.approx(0.49) and len(time) == 50
    assert columns["src.y"][-1] == pytest.approx(0.5)  # y = t + h after the step at 0.49 s

    if mode == "discard":
        with pytest.raises(SimulationError) as info:
            run(load_scenario(scenario), write=False, collect=True)
        assert not info.value.result.complete and info.value.result.time.size == 50


def test_a_bad_parameter_of_a_project_fmu_names_the_fmus_reason(capsys, project_fmus, out_dir):
    """The FMU's own message (through the status shim) reaches the one-line error."""
    code, err = run_cli(capsys, REPO / "scenarios" / "paper.toml", out_dir, "--set",
                        "plant.Ixx=-0.004", "--set", "stop_time=0.4")
    assert code == 2 and err.count("\n") == 1, err
    assert "instance 'plant': fmi2ExitInitializationMode returned fmi2Error" in err
    assert "parameter 'Ixx' must be a finite number > 0, got -0.004" in err


def test_repeated_runs_reuse_one_extracted_copy_of_each_fmu(project_fmus):
    """Runs in one process (a campaign worker) load each FMU's library once, not once per run."""
    from pathlib import Path

    def loaded_plant_binaries() -> set[str]:
        maps = Path("/proc/self/maps").read_text().splitlines()
        return {line.split()[-1] for line in maps if line.endswith("/QuadrotorPlant.so")}

    scenario = REPO / "scenarios" / "paper.toml"
    simulate(scenario, ["stop_time=0.4"])
    after_first = loaded_plant_binaries()
    for _ in range(3):
        simulate(scenario, ["stop_time=0.4"])
    assert loaded_plant_binaries() == after_first and len(after_first) >= 1
    assert all(Path(p).exists() for p in after_first)  # no loaded library lost its file

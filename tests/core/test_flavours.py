"""The FMUs' flavour (``--fmus pythonfmu|native|native-fmi3``, a scenario's ``fmus``, the API's
``fmus=``) chosen everywhere FMUs are chosen: ``quadcosim run``, ``sweep``, ``export-ssp``,
``quadcosim.simulate`` and ``quadcosim.sweep``; every flavour gives the same bits.

The paper's 40 s run is compared at full length (through the installed command, and through
the API). The matrix of every packaged scenario × every flavour runs each scenario for
:data:`MATRIX_STOP_TIME` s instead of its 40 s (the full matrix would take this file past a
minute), its events moved into that time in proportion, so that every kind of event still
acts: the moment steps, a lost rotor, a ramp. A scenario that loses the vehicle (as
``limits/lost-rotor`` does, at 20.8 s in full, at 5.7 s shortened) must fail the same way
in every flavour: the same FMU, function, instant and message, the same rows before.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import quadcosim
from quadcosim.cli import main
from quadcosim.errors import SimulationError
from quadcosim.orchestrator.execution import RunResult
from quadcosim.orchestrator.parse import toml_literal
from quadcosim.orchestrator.tables import read_table
from quadcosim.paper.catalogue import find, packaged_files
from quadcosim.paper.project import FLAVOURS, load, parse
from quadcosim.paper.run import run

from ..conftest import REPO, SCENARIOS, assert_same_run

#: sha256 of the paper run's results.csv (README, the golden tests).
PAPER_SHA256 = "092776663264a55e467b79d660c7be19f2ad67ef6c5b057f121a39d52650c70f"
#: Stop time of the scenario matrix (s): a multiple of every packaged scenario's steps.
MATRIX_STOP_TIME = 10.0
#: Stop time of the sweep's samples (s).
SWEEP_STOP_TIME = 1.0
#: The installed command, as a user runs it.
QUADCOSIM = str(Path(sys.executable).with_name("quadcosim"))
QUIET = ["--no-progress", "--no-plots", "--no-html"]


def _user_run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([QUADCOSIM, *args], capture_output=True, text=True, cwd=REPO)


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory, project_fmus, native_fmus):
    """``quadcosim run scenarios/paper.toml`` with the default FMUs and with ``--fmus native``,
    as a user runs it: folder by flavour."""
    folders = {}
    for flavour, extra in (("pythonfmu", []), ("native", ["--fmus", "native"])):
        folders[flavour] = tmp_path_factory.mktemp(flavour)
        done = _user_run("run", "scenarios/paper.toml", "--out", str(folders[flavour]),
                         *QUIET, *extra)
        assert done.returncode == 0, done.stderr
        assert done.stderr == ""
        if flavour == "native":
            assert ", native FMUs (FMI 2.0)" in done.stdout.splitlines()[0]
    return folders


def test_the_native_paper_run_is_the_pythonfmu_run_byte_for_byte(paper_runs, native_fmus):
    tables = {flavour: (folder / "results.csv").read_bytes()
              for flavour, folder in paper_runs.items()}
    assert hashlib.sha256(tables["pythonfmu"]).hexdigest() == PAPER_SHA256
    assert tables["native"] == tables["pythonfmu"]
    for flavour, folder in paper_runs.items():
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["fmus"] == flavour
        for name, entry in summary["instances"].items():
            assert (entry["flavour"], entry["fmi_version"]) == (flavour, "2.0"), name
    native = json.loads((paper_runs["native"] / "summary.json").read_text())
    plant = native["instances"]["plant"]["fmu"]
    assert Path(plant) == native_fmus["QuadrotorPlant", "2.0"]


def test_simulate_with_native_fmus_gives_the_commands_bits(paper_runs):
    """``quadcosim.simulate(load_scenario("paper"), fmus="native")``: the 40 s run through the
    native FMUs, equal bit for bit to the pythonfmu command's results.csv."""
    scenario = quadcosim.load_scenario("paper")
    assert scenario.fmus == "pythonfmu"
    result = quadcosim.simulate(scenario, fmus="native")
    assert result.summary["fmus"] == "native" and result.complete
    time, columns = read_table(paper_runs["pythonfmu"] / "results.csv")
    assert_same_run(result, RunResult(True, {}, time=time, columns=columns))
    assert quadcosim.load_scenario("paper", fmus="native-fmi3").fmus == "native-fmi3"


def _matrix_scenarios() -> list[str]:
    return [f.name for f in packaged_files() if f.kind == "scenario"]


def _shortened(name: str) -> list[str]:
    """``--set`` overrides that run the scenario for MATRIX_STOP_TIME with its events (time,
    ramp duration) scaled into that time."""
    document = parse(find(name))
    factor = MATRIX_STOP_TIME / float(document.data["stop_time"])
    events = [{**e, "time": e["time"] * factor,
               **({"duration": e["duration"] * factor} if "duration" in e else {})}
              for e in document.data.get("events", [])]
    return [f"stop_time={MATRIX_STOP_TIME!r}", f"events={toml_literal(events)}"]


@pytest.mark.parametrize("name", _matrix_scenarios())
def test_every_packaged_scenario_gives_the_same_bits_in_every_flavour(name, project_fmus,
                                                                      native_fmus):
    overrides = _shortened(name)
    runs, failures = {}, {}
    for flavour in FLAVOURS:
        scenario = load(find(name), overrides, fmus=flavour)
        try:
            runs[flavour] = run(scenario, write=False, collect=True, plots=False)
        except SimulationError as exc:  # a scenario that loses the vehicle (lost-rotor)
            runs[flavour] = exc.result
            # fmi2DoStep / fmi3DoStep: the same call of either version
            failures[flavour] = (exc.instance, exc.function[len("fmi2"):], exc.time,
                                 str(exc).partition("FMU log: ")[2])
        summary = runs[flavour].summary
        assert summary["fmus"] == flavour
        if flavour not in failures:
            assert len(summary["run"]["applied_events"]) == len(summary["events"])  # all acted
    assert len(failures) in (0, len(FLAVOURS)), failures
    assert len(set(failures.values())) <= 1, failures  # the same failure, at the same step
    assert_same_run(runs["native"], runs["native-fmi3"])  # the same C, FMI 2.0 and 3.0
    if scenario.instances["mpc"].value("constrained"):
        # the constrained E-SSPC's QP: DAQP compiled into the native FMU from its source
        # distribution, the daqp wheel in the pythonfmu one; equal to rounding (docs/fmus.md)
        for column, values in runs["pythonfmu"].columns.items():
            np.testing.assert_allclose(runs["native"][column], values, rtol=1e-9, atol=1e-12,
                                       err_msg=column)
    else:
        assert_same_run(runs["pythonfmu"], runs["native"])


def _scenario_file(folder: Path, flavour_line: str) -> Path:
    path = folder / "flavoured.toml"
    path.write_text(f'extends = {toml_literal(str(SCENARIOS / "paper.toml"))}\n'
                    f'name = "flavoured"\nstop_time = 0.4\n{flavour_line}\n', encoding="utf-8")
    return path


def test_the_scenarios_field_chooses_and_the_option_overrides_it(tmp_path, native_fmus,
                                                                 capsys):
    path = _scenario_file(tmp_path, 'fmus = "native"')
    scenario = load(path)
    assert {Path(i.fmu.path) for i in scenario.instances.values()} == {
        native_fmus[name, "2.0"] for name in ("QuadrotorPlant", "ESSPCController",
                                              "HinfAttitudeController")}
    summaries = {}
    for flavour, extra in (("native", []), ("pythonfmu", ["--fmus", "pythonfmu"]),
                           ("native-fmi3", ["--fmus", "native-fmi3"])):
        out = tmp_path / flavour
        assert main(["run", str(path), "--out", str(out), *QUIET, *extra]) == 0
        summaries[flavour] = json.loads((out / "summary.json").read_text())
        assert (out / "results.csv").read_bytes() == \
            (tmp_path / "native" / "results.csv").read_bytes()
    for flavour, summary in summaries.items():
        assert summary["fmus"] == flavour
        assert {e["fmi_version"] for e in summary["instances"].values()} == \
            {"3.0" if flavour == "native-fmi3" else "2.0"}
    assert capsys.readouterr().err == ""
    # the API: the file's field, and fmus= over it
    assert quadcosim.load_scenario(path).fmus == "native"
    assert quadcosim.load_scenario(path, fmus="pythonfmu").fmus == "pythonfmu"
    assert quadcosim.simulate(path, fmus="native-fmi3").summary["fmus"] == "native-fmi3"


def test_one_list_of_flavours():
    """The command line's and the API's copies (kept free of numpy's import) are the project
    layer's list."""
    from quadcosim import api
    from quadcosim.paper import cli

    assert api.FLAVOURS == cli.FLAVOURS == FLAVOURS == ("pythonfmu", "native", "native-fmi3")


def _one_line_error(capsys, argv) -> str:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1, err
    return err


@pytest.mark.parametrize("command", ["run", "sweep", "export-ssp"])
def test_a_bad_option_value_is_one_line_naming_the_option_and_the_values(capsys, command):
    target = ["--scenario", "scenarios/paper.toml"] if command == "sweep" \
        else ["scenarios/paper.toml"]
    err = _one_line_error(capsys, [command, *target, "--fmus", "fast"])
    assert err.startswith(f"quadcosim {command}: error: argument --fmus: invalid choice: "
                          f"'fast' (choose from 'pythonfmu', 'native', 'native-fmi3')")


def test_bad_values_in_files_and_misplaced_choices_are_one_line(tmp_path, capsys):
    allowed = "expected one of 'pythonfmu', 'native', 'native-fmi3', got"
    path = _scenario_file(tmp_path, 'fmus = "fast"')
    err = _one_line_error(capsys, ["run", str(path), *QUIET])
    assert f"error: {path}:4: fmus: {allowed} 'fast'" in err
    err = _one_line_error(capsys, ["run", str(_scenario_file(tmp_path, "fmus = 2")), *QUIET])
    assert f"{path}:4: fmus: {allowed} 2" in err
    err = _one_line_error(capsys, ["run", "paper", "--set", "fmus=native", *QUIET])
    assert "--set 'fmus=native': the FMUs' flavour is not set with --set; choose it with " \
           "--fmus" in err
    campaign = tmp_path / "campaign.toml"
    campaign.write_text(f'scenario = {toml_literal(str(SCENARIOS / "paper.toml"))}\n'
                        f'samples = 2\nfmus = "fast"\n[parameters."plant.Ixx"]\n'
                        f'distribution = "uniform"\nrelative = 0.1\n', encoding="utf-8")
    err = _one_line_error(capsys, ["sweep", str(campaign)])
    assert f"error: {campaign}: fmus: {allowed} 'fast'" in err
    err = _one_line_error(capsys, ["export-ssp", "paper", "--fmus", "native-fmi3", "-o",
                                   str(tmp_path / "x.ssp")])
    assert "--fmus native-fmi3: an SSP 1.0 archive holds FMI 1.0 and 2.0 FMUs only (FMI 3.0 " \
        "came with SSP 2.0" in err
    err = _one_line_error(capsys, ["inprocess", "paper", "--fmus", "native"])
    assert "--fmus native: not applicable: quadcosim inprocess steps the models" in err
    with pytest.raises(quadcosim.UserError, match=f"fmus: {allowed} 'fast'"):
        quadcosim.simulate("paper", fmus="fast")
    with pytest.raises(quadcosim.UserError, match=f"fmus: {allowed} 'fast'"):
        quadcosim.sweep("paper-inertia", fmus="fast")
    assert not (tmp_path / "x.ssp").exists()


def test_an_ssp_archive_of_fmi_3_fmus_is_refused(tmp_path, capsys):
    """A scenario whose field asks for the FMI 3.0 FMUs: export_ssp names the instance."""
    path = _scenario_file(tmp_path, 'fmus = "native-fmi3"')
    err = _one_line_error(capsys, ["export-ssp", str(path), "-o", str(tmp_path / "x.ssp")])
    assert "export-ssp: instances.plant.fmu: " in err and "is an FMI 3.0 FMU; an SSP 1.0 " \
        "archive holds FMI 1.0 and 2.0 FMUs only" in err
    assert not (tmp_path / "x.ssp").exists()


def test_export_ssp_of_the_native_fmus_runs_with_the_same_bits(tmp_path, native_fmus,
                                                               project_fmus, capsys):
    short = REPO / "tests" / "interop" / "short.toml"
    archive = tmp_path / "short.ssp"
    assert main(["export-ssp", str(short), "-o", str(archive), "--fmus", "native"]) == 0
    with zipfile.ZipFile(archive) as ssp:
        members = {n for n in ssp.namelist() if n.endswith(".fmu")}
        assert members == {f"resources/{name}.fmu" for name in
                           ("QuadrotorPlant", "ESSPCController", "HinfAttitudeController")}
        for member in members:
            name = Path(member).stem
            assert ssp.read(member) == native_fmus[name, "2.0"].read_bytes(), name
    assert main(["run", str(archive), "--out", str(tmp_path / "ssp"), *QUIET]) == 0
    assert main(["run", str(short), "--out", str(tmp_path / "toml"), *QUIET]) == 0
    assert (tmp_path / "ssp" / "results.csv").read_bytes() == \
        (tmp_path / "toml" / "results.csv").read_bytes()
    summary = json.loads((tmp_path / "ssp" / "summary.json").read_text())
    assert summary["fmus"] == "native"
    assert {e["flavour"] for e in summary["instances"].values()} == {"native"}
    # --fmus cannot change an archive's own FMUs: the user is told in one warning line
    done = _user_run("run", str(archive), "--out", str(tmp_path / "again"), *QUIET, "--fmus",
                     "pythonfmu")
    assert done.returncode == 0, done.stderr
    assert done.stderr == f"quadcosim run: warning: fmus = 'pythonfmu': no instance of " \
        f"{archive} names one of the project's FMUs (QuadrotorPlant, HinfAttitudeController, " \
        f"ESSPCController, WindDisturbance), so the flavour changes nothing\n"
    assert json.loads((tmp_path / "again" / "summary.json").read_text())["fmus"] == "native"


def test_a_native_sweep_of_four_samples_records_the_flavour(tmp_path, native_fmus, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--scenario", str(SCENARIOS / "paper.toml"), "--param",
                 "plant.Ixx=uniform(relative=0.2)", "--samples", "4", "--set",
                 f"stop_time={SWEEP_STOP_TIME!r}", "--fmus", "native", "--workers", "1",
                 "--out", str(out), "--no-plots", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "4 ok, 0 failed of 4 (lhs, seed 0)" in printed
    assert "ran 4 samples (native FMUs) on 1 worker in " in printed
    summary = json.loads((out / "campaign.json").read_text())
    assert summary["fmus"] == "native" and summary["run"]["fmus"] == "native"
    worst = summary["worst"]["effort.integral_U1_squared_N2s"][0]["command"]
    assert " --fmus native " in worst
    # the workers were given the native FMUs' bytes
    from quadcosim.campaigns.execute import prepare
    from quadcosim.campaigns.spec import load_campaign

    campaign = tmp_path / "campaign.toml"
    campaign.write_text(f'scenario = {toml_literal(str(SCENARIOS / "paper.toml"))}\n'
                        f'samples = 2\nfmus = "native-fmi3"\n[parameters."plant.Ixx"]\n'
                        f'distribution = "uniform"\nrelative = 0.1\n', encoding="utf-8")
    for chosen, flavour in ((None, "native-fmi3"), ("native", "native")):
        spec = load_campaign(campaign, fmus=chosen)
        assert spec.fmus == flavour
        version = {"native": "2.0", "native-fmi3": "3.0"}[flavour]
        plan = prepare(spec)
        assert set(plan.bundle.values()) == {
            native_fmus[name, version].read_bytes()
            for name in ("QuadrotorPlant", "ESSPCController", "HinfAttitudeController")}

"""SSP export/import: schema validity, TOML → SSP → run equality, FMPy's own SSP simulation,
malformed archives.

The scenario is ``short.toml`` (the paper's, 2 s, three events of different kinds); one run
of it takes well under a second.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadcosim.errors import UserError

from ..conftest import copy_archive

HERE = Path(__file__).parent
SHORT = HERE / "short.toml"


def _edit_ssd(old: str, new: str):
    def edit(name: str, data: bytes) -> bytes:
        if name != "SystemStructure.ssd":
            return data
        text = data.decode()
        assert old in text, old
        return text.replace(old, new, 1).encode()
    return edit


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[str, Path]:
    """The short scenario exported with every connector and with connected inputs only."""
    from quadcosim.interop import export_ssp
    from quadcosim.paper.project import load

    out = tmp_path_factory.mktemp("ssp")
    return {mode: export_ssp(load(SHORT), out / f"short-{mode}.ssp", connectors=mode)
            for mode in ("all", "connected")}


# --------------------------------------------------------------------------- export

def test_exported_ssd_and_ssv_validate_against_fmpy_ssp_schemas(exported):
    import fmpy
    from lxml import etree

    schema_dir = Path(fmpy.__file__).parent / "ssp" / "schema"
    schemas = {kind: etree.XMLSchema(etree.parse(str(schema_dir / name))) for kind, name in
               (("ssd", "SystemStructureDescription.xsd"),
                ("ssv", "SystemStructureParameterValues.xsd"))}
    for archive in exported.values():
        with zipfile.ZipFile(archive) as z:
            names = z.namelist()
            assert "SystemStructure.ssd" in names
            assert {"resources/QuadrotorPlant.fmu", "resources/ESSPCController.fmu",
                    "resources/HinfAttitudeController.fmu"} <= set(names)
            ssvs = [n for n in names if n.endswith(".ssv")]
            assert ssvs == ["resources/mpc.ssv", "resources/hinf.ssv"]
            for name in ["SystemStructure.ssd", *ssvs]:
                root = etree.fromstring(z.read(name))
                kind = name.rsplit(".", 1)[1]
                assert schemas[kind].validate(root), (name, schemas[kind].error_log)


def test_ssd_content_components_bindings_and_annotations(exported):
    from lxml import etree

    from quadcosim.interop.common import NS

    with zipfile.ZipFile(exported["all"]) as z:
        root = etree.fromstring(z.read("SystemStructure.ssd"))
    components = root.findall(".//ssd:Component", NS)
    assert [c.get("name") for c in components] == ["plant", "mpc", "hinf"]
    plant = components[0]
    kinds = {c.get("name"): c.get("kind") for c in plant.findall(".//ssd:Connector", NS)}
    assert kinds["U1"] == "input" and kinds["z"] == "output" and kinds["m"] == "parameter"
    assert plant.find(".//ssd:Connector[@name='tau_phi']/ssc:Real", NS).get("unit") == "N.m"
    assert components[1].find(".//ssd:ParameterBinding", NS).get("source") == \
        "resources/mpc.ssv"
    assert len(root.findall(".//ssd:Connection", NS)) == 25
    experiment = root.find("ssd:DefaultExperiment", NS)
    assert (experiment.get("startTime"), experiment.get("stopTime")) == ("0.0", "2.0")
    steps = {c.get("name"): float(c.get("step")) for c in
             experiment.findall(".//qc:MultiRate/qc:Component", NS)}
    assert steps == {"plant": 0.001, "mpc": 0.2, "hinf": 0.001}
    events = experiment.findall(".//qc:Scenario/qc:Events/qc:Event", NS)
    assert [(e.get("variable"), e.get("action")) for e in events] == [
        ("plant.dist_tau_psi", "set"), ("plant.dist_fx", "ramp"), ("mpc.z", "bias")]
    # connectors='connected' drops exactly the unconnected inputs (the six disturbances).
    with zipfile.ZipFile(exported["connected"]) as z:
        connected = etree.fromstring(z.read("SystemStructure.ssd"))
    names = {c.get("name") for c in connected.findall(
        ".//ssd:Component[@name='plant']//ssd:Connector", NS)}
    assert set(kinds) - names == {f"dist_{n}" for n in
                                  ("fx", "fy", "fz", "tau_phi", "tau_theta", "tau_psi")}


def test_cli_export_is_deterministic(tmp_path, exported, capsys):
    from quadcosim.cli import main

    out = tmp_path / "again.ssp"
    assert main(["export-ssp", str(SHORT), "-o", str(out)]) == 0
    assert "3 components, 25 connections, 3 events" in capsys.readouterr().out
    assert out.read_bytes() == exported["all"].read_bytes()


def test_export_refuses_text_xml_cannot_hold_with_the_field(tmp_path):
    """A control character in the description or in a string parameter: one UserError that
    names the field, and no archive (XML 1.0 cannot hold it)."""
    from quadcosim.interop import export_ssp
    from quadcosim.paper.project import load

    for override, field in (("description=a\x07b", "description"),
                            ("mpc.waypoints_file=way\x01.csv",
                             "instances.mpc.parameters.waypoints_file")):
        out = tmp_path / "refused.ssp"
        with pytest.raises(UserError, match=rf"export-ssp: {re.escape(field)}: .* holds "
                                            r"'\\x0[17]', a character XML 1.0 cannot hold"):
            export_ssp(load(SHORT, [override]), out)
        assert not out.exists()


# --------------------------------------------------------------------------- round trip

def test_round_trip_gives_the_same_scenario_and_the_same_run(exported):
    from quadcosim.interop import scenario_from_ssp
    from quadcosim.paper.project import load
    from quadcosim.paper.run import run

    from_toml = load(SHORT)
    from_ssp = scenario_from_ssp(exported["all"])
    assert from_ssp.origin == exported["all"]
    for f in dataclasses.fields(from_toml):
        if f.name not in ("origin", "instances"):
            assert getattr(from_ssp, f.name) == getattr(from_toml, f.name), f.name
    for name, inst in from_toml.instances.items():
        other = from_ssp.instances[name]
        for f in ("name", "variables", "step", "ratio", "sampled_data", "parameters"):
            assert getattr(other, f) == getattr(inst, f), (name, f)
        assert other.fmu.path.read_bytes() == inst.fmu.path.read_bytes()

    a = run(from_toml, write=False, collect=True)
    b = run(from_ssp, write=False, collect=True)
    assert list(a.columns) == list(b.columns) and np.array_equal(a.time, b.time)
    worst = max(float(np.max(np.abs(a[c] - b[c]))) for c in a.columns)
    assert worst <= 1e-12  # measured: 0.0 (the same FMUs stepped in the same way)
    assert a.summary["metrics"] == b.summary["metrics"]
    assert [e["event"] for e in b.summary["run"]["applied_events"]] == \
        [e["event"] for e in a.summary["run"]["applied_events"]]


def test_quadcosim_run_takes_the_archive_like_the_toml_file(exported, tmp_path):
    from quadcosim.cli import main
    from quadcosim.orchestrator.tables import read_table

    assert main(["run", str(SHORT), "--out", str(tmp_path / "toml"), "--no-progress",
                 "--no-plots"]) == 0
    assert main(["run", str(exported["all"]), "--out", str(tmp_path / "ssp"), "--no-progress",
                 "--no-plots"]) == 0
    t_toml, toml = read_table(tmp_path / "toml" / "results.csv")
    t_ssp, ssp = read_table(tmp_path / "ssp" / "results.csv")
    assert np.array_equal(t_toml, t_ssp) and toml.keys() == ssp.keys()
    assert all(np.array_equal(toml[c], ssp[c]) for c in toml)


def test_import_takes_overrides_like_the_toml_loader(exported):
    from quadcosim.interop import scenario_from_ssp

    scenario = scenario_from_ssp(exported["all"], ["stop_time=1.2", "plant.Ixx=0.0048"],
                                 algorithm="jacobi")
    assert scenario.stop_time == 1.2 and scenario.n_steps == 1200
    assert scenario.instances["plant"].parameters == {"Ixx": 0.0048}
    assert scenario.algorithm == "jacobi"


def test_unknown_annotation_is_a_warning(exported, tmp_path):
    from quadcosim.interop import SSPWarning, scenario_from_ssp

    extra = ('<ssd:Annotations><ssc:Annotation type="com.example.layout">'
             '<x:Layout xmlns:x="urn:example"/></ssc:Annotation></ssd:Annotations>'
             '</ssd:SystemStructureDescription>')
    archive = copy_archive(exported["all"], tmp_path / "annotated.ssp",
                           edit=_edit_ssd("</ssd:SystemStructureDescription>", extra))
    with pytest.warns(SSPWarning, match="ignoring annotation type 'com.example.layout'"):
        scenario = scenario_from_ssp(archive)
    assert len(scenario.events) == 3


def test_archive_without_quadcosim_annotations_still_loads(exported, tmp_path):
    """A plain SSP (another tool's): steps and sampled-data from the FMUs' SampledData
    annotation, no events."""
    from quadcosim.interop import SSPWarning, scenario_from_ssp

    def strip(name, data):
        if name != "SystemStructure.ssd":
            return data
        return re.sub(rb"<ssd:Annotations>.*</ssd:Annotations>", b"", data, flags=re.S)

    archive = copy_archive(exported["all"], tmp_path / "plain.ssp", edit=strip)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scenario = scenario_from_ssp(archive)
    assert any(issubclass(w.category, SSPWarning) and "multirate" in str(w.message)
               for w in caught)
    assert scenario.events == () and scenario.base_step == 0.001
    assert {n: i.step for n, i in scenario.instances.items()} == \
        {"plant": 0.001, "mpc": 0.2, "hinf": 0.001}
    assert {n: i.sampled_data for n, i in scenario.instances.items()} == \
        {"plant": False, "mpc": True, "hinf": True}


# --------------------------------------------------------------------------- FMPy's SSP master

def _fmpy_parameter_set(archive: Path):
    """The archive's component parameter sets as the one hierarchical set FMPy applies.

    FMPy 0.3.32's simulate_ssp reads the ParameterBindings but never applies them: it applies
    only a ``parameter_set`` argument, with names ``component.variable``. Its set_value cannot
    set a String (the E-SSPC's ``trajectory`` is the FMU's default, "helix", anyway) and would
    turn the text "false" into True, so values are passed typed.
    """
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    typed = {"Real": float, "Integer": int, "Boolean": lambda s: s in ("true", "1")}
    merged = ParameterSet(name="all")
    for component in read_ssd(str(archive)).system.elements:
        for binding in component.parameterBindings:
            for parameter_set in binding.parameterValues:
                for p in parameter_set.parameters:
                    if p.type in typed:
                        merged.parameters.append(Parameter(
                            name=f"{component.name}.{p.name}", type=p.type,
                            value=typed[p.type](p.value)))
    return merged


def test_fmpy_ssp_simulation_miswires_unconnected_input_connectors(exported):
    """FMPy 0.3.32 ``get_connections``: an input connector with no connection gets the
    source of the connection found for the previous input; here every plant.dist_* is fed
    hinf.tau_psi. Hence ``--connectors connected`` for FMPy."""
    from fmpy.ssp.simulation import simulate_ssp

    result = simulate_ssp(str(exported["all"]), stop_time=0.01, step_size=0.001,
                          parameter_set=_fmpy_parameter_set(exported["all"]))
    assert np.any(result["hinf.tau_psi"] != 0.0)
    for name in ("dist_fx", "dist_fy", "dist_tau_phi", "dist_tau_psi"):
        assert np.array_equal(result[f"plant.{name}"], result["hinf.tau_psi"])


def test_fmpy_ssp_simulation_against_ours(exported, monkeypatch, capsys):
    """FMPy's simulate_ssp at one step size against our master, difference by difference.

    FMPy's loop (fmpy/ssp/simulation.py): every component doStep(t, h) on its input
    connectors, then every connection is copied — Jacobi; every connector starts at 0.0 and
    the FMUs' initial outputs are never read; no events; row k holds the values after the
    step from t_k (so the plant's belong to t_{k+1}); t += h accumulates, so a 2 s run at
    1 ms takes 2001 steps.
    """
    import fmpy.ssp.simulation as fmpy_ssp

    from quadcosim.interop import scenario_from_ssp
    from quadcosim.paper.run import run

    archive = exported["connected"]
    parameters = _fmpy_parameter_set(archive)
    plain = fmpy_ssp.simulate_ssp(str(archive), stop_time=2.0, step_size=0.001,
                                  parameter_set=parameters)
    assert plain.size == 2001  # t += 0.001 reaches 1.99999999999989 < 2: one extra step

    def ours(algorithm: str, single_rate: bool, events: bool):
        scenario = scenario_from_ssp(archive, algorithm=algorithm)
        changes = {"recording": dataclasses.replace(scenario.recording, every=1)}
        if single_rate:  # every FMU at 1 ms; the E-SSPC still samples at its 0.2 s
            changes["instances"] = {
                name: dataclasses.replace(inst, step=scenario.base_step, ratio=1)
                for name, inst in scenario.instances.items()}
        if not events:
            changes["events"] = ()
        return run(dataclasses.replace(scenario, **changes), write=False, collect=True)

    reference = ours("gauss-seidel", False, True)
    gs_single = ours("gauss-seidel", True, True)
    jacobi_single = ours("jacobi", True, True)
    like_fmpy = ours("jacobi", True, False)
    position = ["plant.x", "plant.y", "plant.z"]
    attitude = ["plant.phi", "plant.theta", "plant.psi"]

    def gap(a, b, names):
        return max(float(np.max(np.abs(a[n] - b[n]))) for n in names)

    def gap_fmpy(names, rows=slice(0, 2000)):
        # FMPy row k (plant after the step from t_k) is our row k + 1.
        return max(float(np.max(np.abs(plain[n][rows] - like_fmpy[n][1:][rows])))
                   for n in names)

    single_rate_effect = gap(gs_single, reference, position + attitude)
    jacobi_effect = gap(jacobi_single, gs_single, position)
    events_effect = gap(like_fmpy, jacobi_single, position)
    init_effect = {"position": gap_fmpy(position), "attitude": gap_fmpy(attitude),
                   "position after 1 s": gap_fmpy(position, slice(1000, 2000))}
    assert single_rate_effect == 0.0  # sampled-data FMU: same samples at any dividing step
    assert 1e-4 < jacobi_effect < 5e-3  # one step of delay (measured 6.0e-4 m)
    assert events_effect > 0.05  # the disturbance steps FMPy does not apply (0.071 m)
    assert init_effect["position"] > 1e-3  # zero initial connector values (0.028 m)

    # Proof that nothing else differs: give FMPy's loop our master's initialisation (every
    # connector starts at the FMUs' initial outputs), and it equals our Jacobi single-rate
    # run without events bit for bit on every plant and controller column.
    captured = {}
    original_connections, original_instantiate = fmpy_ssp.get_connections, \
        fmpy_ssp.instantiate_fmu

    def connections(system, connectors=None):
        captured["pairs"] = original_connections(system, connectors)
        return captured["pairs"]

    def instantiate(component, *args, **kwargs):
        original_instantiate(component, *args, **kwargs)
        for connector in component.connectors:
            if connector.kind == "output":
                connector.value = fmpy_ssp.get_value(component, connector.name)
        for start, end in captured["pairs"]:
            if start.parent is component:
                end.value = start.value

    monkeypatch.setattr(fmpy_ssp, "get_connections", connections)
    monkeypatch.setattr(fmpy_ssp, "instantiate_fmu", instantiate)
    patched = fmpy_ssp.simulate_ssp(str(archive), stop_time=2.0, step_size=0.001,
                                    parameter_set=parameters)
    plant_columns = [n for n in like_fmpy.columns if n.startswith("plant.")
                     and not n.startswith("plant.dist_")]
    controller_columns = [n for n in like_fmpy.columns if not n.startswith("plant.")]
    assert max(float(np.max(np.abs(patched[n][:2000] - like_fmpy[n][1:]))) for n in
               plant_columns) == 0.0
    # Controllers' outputs computed at t_k are in row k of both (FMPy's row 2000 is its
    # extra step beyond the stop time).
    assert max(float(np.max(np.abs(patched[n][:2000] - like_fmpy[n][:2000]))) for n in
               controller_columns) == 0.0
    with capsys.disabled():
        print(f"\nFMPy SSP vs quadcosim (max |error|, 2 s): single rate {single_rate_effect:.1e}"
              f", Jacobi {jacobi_effect:.2e} m, events {events_effect:.3f} m, FMPy's zero "
              f"initial connectors {init_effect}")


# --------------------------------------------------------------------------- bad archives

def _expect_error(path: Path, *fragments: str, capsys=None) -> str:
    """scenario_from_ssp raises one line naming the file and ``fragments``; the CLI exits 2."""
    from quadcosim.cli import main
    from quadcosim.interop import scenario_from_ssp

    with pytest.raises(UserError) as info:
        scenario_from_ssp(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message, message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    if capsys is not None:
        capsys.readouterr()
        assert main(["export-ssp", str(path), "-o", str(path.with_name("out.ssp"))]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("quadcosim export-ssp: error: "), err
        assert not path.with_name("out.ssp").exists()
        out = path.with_name("run-out")
        assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("quadcosim run: error: "), err
        assert "Traceback" not in err and not out.exists()
    return message


def test_not_a_zip(tmp_path, capsys):
    bad = tmp_path / "bad.ssp"
    bad.write_text("<ssd:SystemStructureDescription/>")
    _expect_error(bad, "not an SSP archive (not a zip file)", capsys=capsys)


def test_missing_ssd(exported, tmp_path, capsys):
    bad = copy_archive(exported["all"], tmp_path / "no-ssd.ssp", drop={"SystemStructure.ssd"})
    _expect_error(bad, "no SystemStructure.ssd in the archive", capsys=capsys)


def test_connection_to_a_connector_that_does_not_exist(exported, tmp_path, capsys):
    bad = copy_archive(exported["all"], tmp_path / "bad-connection.ssp", edit=_edit_ssd(
        'endElement="plant" endConnector="U1"', 'endElement="plant" endConnector="U2"'))
    message = _expect_error(bad, "!/SystemStructure.ssd:", "mpc.U1 -> plant.U2",
                            "component 'plant' has no connector 'U2'", capsys=capsys)
    assert re.search(r"SystemStructure\.ssd:\d+: Connection\[\d+\]", message)


def test_connector_that_is_not_an_fmu_variable(exported, tmp_path):
    bad = copy_archive(exported["all"], tmp_path / "bad-connector.ssp", edit=_edit_ssd(
        '<ssd:Connector name="U1" kind="input">', '<ssd:Connector name="U9" kind="input">'))
    _expect_error(bad, "Component 'plant' Connector 'U9'", "has no variable 'U9'")


def test_fmu_missing_from_the_archive(exported, tmp_path, capsys):
    bad = copy_archive(exported["all"], tmp_path / "no-fmu.ssp",
                       drop={"resources/ESSPCController.fmu"})
    _expect_error(bad, "Component 'mpc'", "'resources/ESSPCController.fmu'",
                  "FMU missing from the archive", capsys=capsys)


def test_source_escaping_the_archive(exported, tmp_path, capsys):
    (tmp_path / "inner").mkdir()
    (tmp_path / "x.fmu").write_bytes(b"outside the archive: must never be read")
    bad = copy_archive(exported["all"], tmp_path / "inner" / "slip.ssp", edit=_edit_ssd(
        'source="resources/QuadrotorPlant.fmu"', 'source="../x.fmu"'))
    _expect_error(bad, "Component 'plant'", "'../x.fmu' escapes the archive", capsys=capsys)


def test_member_path_escaping_the_archive(exported, tmp_path, capsys):
    bad = copy_archive(exported["all"], tmp_path / "slip-member.ssp",
                       add={"../x.fmu": b"zip-slip"})
    _expect_error(bad, "!/../x.fmu", "escapes the archive", capsys=capsys)


def test_parameter_set_missing_from_the_archive(exported, tmp_path):
    bad = copy_archive(exported["all"], tmp_path / "no-ssv.ssp", drop={"resources/mpc.ssv"})
    _expect_error(bad, "Component 'mpc' ParameterBinding", "resources/mpc.ssv is missing")


def test_ssd_not_valid_against_the_schema(exported, tmp_path):
    bad = copy_archive(exported["all"], tmp_path / "invalid.ssp", edit=_edit_ssd(
        'kind="input"', 'kind="sideways"'))
    _expect_error(bad, "!/SystemStructure.ssd:", "not valid against the SSP 1.0 schema")

"""Scenario files: schema, extends, --set, defaults; results table and progress bar."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest

from quadcosim.errors import UserError
from quadcosim.orchestrator import load_scenario, run
from quadcosim.orchestrator.resolve import SCHEMA_PATH
from quadcosim.orchestrator.tables import read_table

from .conftest import GAIN_LOOP

BASE = GAIN_LOOP + "    parameters = { k = -1.0 }\n"


def test_schema_is_a_valid_json_schema():
    jsonschema.Draft202012Validator.check_schema(json.loads(SCHEMA_PATH.read_text()))


def test_extends_merges_tables_and_set_overrides(write_scenario):
    write_scenario(BASE, "base.toml")
    child = write_scenario('extends = "base.toml"\nname = "child"\nstop_time = 0.5\n'
                           "[instances.gain.parameters]\nk = -3.0\n", "child.toml")
    scenario = load_scenario(child, ["gain.k=-4", "int.x0=2.5"])
    assert scenario.name == "child" and scenario.n_steps == 50
    assert scenario.instances["gain"].parameters == {"k": -4.0}
    assert scenario.instances["int"].parameters == {"x0": 2.5}
    assert [str(c) for c in scenario.connections] == ["int.x -> gain.u", "gain.y -> int.u"]
    assert scenario.recording.variables == (("int", "x"), ("gain", "y"))


def test_extends_cycle_and_missing_parent(write_scenario):
    write_scenario('extends = "b.toml"\n', "a.toml")
    b = write_scenario('extends = "a.toml"\n', "b.toml")
    with pytest.raises(UserError, match="extends: circular reference"):
        load_scenario(b)
    orphan = write_scenario('extends = "none.toml"\n', "orphan.toml")
    with pytest.raises(UserError, match=r"orphan.toml:1: extends: file not found"):
        load_scenario(orphan)


def test_record_selection_and_interval(write_scenario, tmp_path):
    text = BASE.replace('step = 0.01\n', 'step = 0.01\n    name = "rec"\n') + """
    [record]
    interval = 0.1
    variables = ["int.*"]
    """
    result = run(load_scenario(write_scenario(text)), out=tmp_path / "rec", collect=True)
    assert list(result.columns) == ["int.x"]
    np.testing.assert_allclose(result.time, np.arange(11) * 0.1, atol=1e-12)
    time, columns = read_table(tmp_path / "rec" / "results.csv")
    np.testing.assert_array_equal(time, result.time)
    np.testing.assert_array_equal(columns["int.x"], result["int.x"])
    summary = json.loads((tmp_path / "rec" / "summary.json").read_text())
    assert summary["status"] == "complete" and "metrics" not in summary  # the generic master
    assert summary["run"]["rows"] == 11


def test_recording_a_connected_input_names_its_source(write_scenario):
    text = BASE + '    [record]\n    variables = ["gain.u"]\n'
    with pytest.raises(UserError, match=r"record.variables\[0\] 'gain.u'.*record its source "
                                        r"int.x"):
        load_scenario(write_scenario(text))


def test_parquet_table_equals_the_csv_table(write_scenario, tmp_path):
    csv = run(load_scenario(write_scenario(BASE)), out=tmp_path / "csv", collect=True)
    text = BASE + '    [record]\n    format = "parquet"\n'
    pq = run(load_scenario(write_scenario(text, "pq.toml")), out=tmp_path / "pq")
    time, columns = read_table(tmp_path / "pq" / "results.parquet")
    np.testing.assert_array_equal(time, csv.time)
    for name, values in csv.columns.items():
        np.testing.assert_array_equal(columns[name], values)
    assert pq.complete and not (tmp_path / "pq" / "results.parquet.partial").exists()


def test_progress_bar_runs(write_scenario, capsys):
    assert run(load_scenario(write_scenario(BASE)), write=False, progress=True).complete

"""Failing and crashing samples are recorded with their reason; the campaign goes on;
``resume`` runs only what is missing."""

from __future__ import annotations

import dataclasses
import json

import pytest

from quadcosim.campaigns.execute import prepare, run_campaign
from quadcosim.campaigns.files import TABLE_NAME, read_samples
from quadcosim.campaigns.spec import load_campaign, sample_key
from quadcosim.campaigns.worker import TEST_HOOKS_ENV
from quadcosim.errors import UserError

INERTIA = {"plant.Ixx": {"distribution": "uniform", "relative": 0.2},
           "plant.Izz": {"distribution": "uniform", "relative": 0.2}}


@pytest.fixture(scope="module")
def cluster():
    """One LocalCluster of two workers whose environment enables the test-only hooks."""
    from distributed import LocalCluster

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(TEST_HOOKS_ENV, "1")  # inherited by the worker processes spawned now
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as local:
            yield local.scheduler_address


def campaign(short_scenario, samples=6, seed=5):
    return load_campaign(scenario=short_scenario, parameters=INERTIA, samples=samples,
                         seed=seed)


def test_invalid_parameter_and_killed_worker_are_failed_samples(tmp_path, short_scenario,
                                                               cluster):
    plan = prepare(campaign(short_scenario))
    # sample 1: a negative inertia (rejected by the plant FMU); sample 3 kills its worker
    bad = dict(plan.samples[1].values, **{"plant.Ixx": -0.004})
    plan.samples[1] = dataclasses.replace(plan.samples[1], values=bad,
                                          key=sample_key(1, bad, plan.campaign.seed))
    plan.samples[3] = dataclasses.replace(plan.samples[3], test_action="kill-worker")

    result = run_campaign(plan, tmp_path / "out", scheduler=cluster, allowed_failures=0,
                          progress=False)

    status = {r["sample"]: r["status"] for r in result.rows}
    assert status == {0: "ok", 1: "failed", 2: "ok", 3: "failed", 4: "ok", 5: "ok"}
    reasons = {r["sample"]: r["reason"] for r in result.rows}
    assert "fmi2Error" in reasons[1] and "plant" in reasons[1]
    assert "parameter 'Ixx' must be a finite number > 0, got -0.004" in reasons[1]
    assert reasons[3].startswith("worker died while running the sample")
    assert result.failed == 2 and sorted(result.ran) == list(range(6))
    summary = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert summary["ok"] == 4 and summary["failed"] == 2
    assert {f["sample"] for f in summary["failed_samples"]} == {1, 3}
    assert summary["failed_samples"][0]["command"].startswith("quadcosim run ")
    assert summary["metrics"]["position.rmse_3d_m"]["n"] == 4
    assert {"metrics.png", "metrics_vs_parameters.png", "trajectory_envelope.png"} <= \
        set(summary["files"])


def test_hooks_do_nothing_but_fail_without_the_environment_variable(monkeypatch):
    from quadcosim.campaigns.worker import run_sample

    monkeypatch.delenv(TEST_HOOKS_ENV, raising=False)
    outcome = run_sample({"instances": {}}, {}, {}, [], {"index": 0, "key": "k",
                                                         "test_action": "kill-worker"}, 10.0)
    assert outcome["status"] == "failed" and TEST_HOOKS_ENV in outcome["reason"]


def test_resume_after_interrupt_runs_only_what_is_missing(tmp_path, short_scenario, cluster,
                                                         comparable):
    plan = prepare(campaign(short_scenario, samples=5))
    out = tmp_path / "out"
    written = []

    def interrupt_after_two(row):
        written.append(row)
        if len(written) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(plan, out, scheduler=cluster, progress=False, on_result=interrupt_after_two)
    _, rows = read_samples(out / TABLE_NAME)
    assert comparable(rows) == comparable(written)  # every finished sample is in the table
    with open(out / TABLE_NAME, "a") as f:  # and a row torn by a crash mid-write is harmless
        f.write("4,deadbeef,5,ok,,0.1")

    with pytest.raises(UserError, match="use --resume"):
        run_campaign(plan, out, scheduler=cluster, progress=False)
    with pytest.raises(UserError, match="written by another campaign"):
        run_campaign(prepare(campaign(short_scenario, samples=5, seed=6)), out,
                     scheduler=cluster, progress=False, resume=True)

    resumed = run_campaign(plan, out, scheduler=cluster, progress=False, resume=True,
                           plots=False)
    first = {r["sample"] for r in written}
    assert sorted(resumed.ran) == sorted(set(range(5)) - first)
    assert [r["sample"] for r in resumed.rows] == list(range(5))
    assert all(r["status"] == "ok" for r in resumed.rows)
    assert comparable([r for r in resumed.rows if r["sample"] in first]) == \
        comparable(sorted(written, key=lambda r: r["sample"]))

    again = run_campaign(plan, out, scheduler=cluster, progress=False, resume=True, plots=False)
    assert again.ran == [] and comparable(again.rows) == comparable(resumed.rows)



def test_trajectories_follow_the_metrics_roles_of_renamed_instances(tmp_path, short_scenario,
                                                                    cluster):
    """A scenario whose plant and E-SSPC have other names (``[metrics]`` plant/mpc) gets the
    same decimated trajectory and reference error as the default names."""
    from quadcosim.campaigns.files import TRAJECTORIES_NAME, read_trajectories

    renamed = short_scenario.with_name("renamed.toml")
    text = short_scenario.read_text()
    for old, new in (("plant", "quad"), ("mpc", "ctrl")):
        text = text.replace(f'"{old} ', f'"{new} ').replace(f'"{old}.', f'"{new}.') \
            .replace(f"instances.{old}]", f"instances.{new}]").replace(f"-> {old}", f"-> {new}")
    text = text.replace("[metrics]\n", '[metrics]\nplant = "quad"\nmpc = "ctrl"\n')
    renamed.write_text(text)
    trajectories = {}
    for name, scenario, parameters in (
            ("default", short_scenario, INERTIA),
            ("renamed", renamed, {k.replace("plant.", "quad."): v for k, v in INERTIA.items()})):
        plan = prepare(load_campaign(scenario=scenario, parameters=parameters, samples=2,
                                     seed=5))
        result = run_campaign(plan, tmp_path / name, scheduler=cluster, progress=False,
                              plots=False)
        assert result.failed == 0, [r["reason"] for r in result.rows]
        trajectories[name] = sorted(
            (entry["sample"], {k: entry[k] for k in ("time", "x", "y", "z", "error")})
            for entry in read_trajectories(tmp_path / name / TRAJECTORIES_NAME).values())
    assert len(trajectories["renamed"]) == 2 and trajectories["renamed"][0][1]["error"]
    assert trajectories["renamed"] == trajectories["default"]


def test_an_embedded_cluster_that_cannot_start_is_a_failed_run(monkeypatch):
    """distributed's own failure to start the embedded cluster (on an overloaded machine its
    event loop's thread did not start within 10 s: a bare ``AssertionError``, seen on one
    core) is a failed run, exit 3 with what distributed said, not an internal error."""
    import distributed

    from quadcosim.campaigns.execute import local_cluster
    from quadcosim.errors import SimulationError

    def cannot_start(*args, **kwargs):
        raise AssertionError  # distributed.utils.LoopRunner's bare "assert loop is not None"

    monkeypatch.setattr(distributed, "LocalCluster", cannot_start)
    with pytest.raises(SimulationError, match=r"^the embedded Dask cluster did not start "
                       r"\(AssertionError \(its event loop did not start in time: an "
                       r"overloaded machine\)\)$") as failure:
        with local_cluster(1):
            pass
    assert failure.value.exit_code == 3

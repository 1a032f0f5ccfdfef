"""What runs on a Dask worker: the FMU cache and one sample's co-simulation.

A worker needs no shared filesystem with the driver. The FMUs travel once per worker inside
:class:`FMUCachePlugin` (registered with ``Client.register_plugin``, so the scheduler also
hands it to workers that join or restart later) and are written, named by their SHA-256,
into the worker's own local directory. Each task carries the base scenario as data (its
``extends`` chain already merged) and the sample's ``--set`` overrides; :func:`run_sample`
resolves that data with the instances pointing at the cached FMUs (no file is parsed),
runs it without writing a table and returns the metrics and a decimated trajectory (an
observer keeps it while the run goes). It never raises for a bad sample: the reason is
returned, so one sample cannot stop the campaign.

The embedded cluster's workers are :class:`CampaignWorker`: the worker process's output
(distributed's logging, warnings, anything written to its stdout or stderr) goes to the
campaign's log file, so that nothing a worker says reaches the terminal.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import shutil
import signal
import socket
import tempfile
import time
from pathlib import Path

import numpy as np
from distributed import Worker
from distributed.diagnostics.plugin import WorkerPlugin

from quadcosim.errors import exception_line
from quadcosim.fileio import write_bytes_atomic, write_text_atomic
from quadcosim.models.metrics import reference_positions

from .spec import flatten_metrics

PLUGIN_NAME = "quadcosim-fmu-cache"
CACHE_FOLDER = "quadcosim-fmus"
# Test-only fault injection: a Sample's test_action acts only when this variable is "1" in
# the worker's environment, and test_action can only be set from Python (never from a
# campaign file or the command line).
TEST_HOOKS_ENV = "QUADCOSIM_CAMPAIGN_TEST_HOOKS"
#: Names the file the embedded cluster's worker processes write their output to (set in the
#: worker's environment by ``quadcosim.campaigns.execute.local_cluster``; read by
#: :class:`CampaignWorker`).
OUTPUT_ENV = "QUADCOSIM_CAMPAIGN_WORKER_OUTPUT"
# Trajectories are kept to 1 nm / 1 ns: the spread between samples can be a few µm (the
# paper's ±20 % inertia moves the position by ~10 µm), which a µm grid would hide.
_ROUND_DECIMALS = 9


def sha256(data: bytes) -> str:
    """The SHA-256 of ``data`` as 64 lower-case hex digits (the FMUs' names in the cache).

    Parameters
    ----------
    data : bytes
        File content.
    """
    return hashlib.sha256(data).hexdigest()


def _cache_root(local_directory: str | None = None) -> Path:
    if local_directory is None:
        try:
            from distributed import get_worker

            local_directory = get_worker().local_directory
        except ValueError:  # not on a worker (in-process use)
            local_directory = tempfile.gettempdir()
    return Path(local_directory) / CACHE_FOLDER


def cache_fmus(bundle: dict[str, bytes], local_directory: str | None = None) -> Path:
    """Write the FMUs of ``bundle`` (SHA-256 → bytes) into the cache; return the cache folder.

    An FMU already cached with the right size is not rewritten; a new one is checked
    against its digest and written atomically as ``<digest>.fmu``.

    Parameters
    ----------
    bundle : dict of str to bytes
        SHA-256 hex digest → FMU file content.
    local_directory : str, optional
        Folder the cache folder ``quadcosim-fmus`` is made in; by default the Dask
        worker's local directory, or the system's temporary folder outside a worker.

    Raises
    ------
    ValueError
        An FMU's bytes do not match their digest.
    """
    root = _cache_root(local_directory)
    for digest, data in bundle.items():
        target = root / f"{digest}.fmu"
        if not target.is_file() or target.stat().st_size != len(data):
            if sha256(data) != digest:
                raise ValueError(f"FMU bytes do not match their SHA-256 {digest}")
            write_bytes_atomic(target, data)
    return root


class FMUCachePlugin(WorkerPlugin):
    """Carries the campaign's FMUs to every worker (also ones that join or restart later).

    Parameters
    ----------
    bundle : dict of str to bytes
        SHA-256 hex digest → FMU file content.
    """

    idempotent = False  # a new campaign with other FMUs replaces the previous plugin

    def __init__(self, bundle: dict[str, bytes]):
        self.bundle = bundle

    def setup(self, worker) -> None:
        try:
            cache_fmus(self.bundle, worker.local_directory)
        except OSError as exc:  # a full disk: each sample says so (not a worker traceback)
            _CACHE_FAILURES.append(" ".join(f"{exc.strerror or exc}".split()))


#: Why this worker could not write its FMU cache (the samples report it).
_CACHE_FAILURES: list[str] = []


class CampaignWorker(Worker):
    """The embedded cluster's worker: its process's output goes to the campaign's log file.

    A ``distributed.Worker`` whose construction, in the worker process, first points the
    process's file descriptors 1 and 2 at the file named by :data:`OUTPUT_ENV` (see
    :func:`redirect_output`), before distributed's own code runs there: distributed's log
    records (its handler writes to stderr), Python's warnings and tracebacks, and whatever
    an FMU prints go there instead of the terminal the driver was started from. Without the
    variable it is a plain ``Worker``.

    Parameters
    ----------
    *args, **kwargs
        Those of ``distributed.Worker`` (the nanny passes them).
    """

    def __init__(self, *args, **kwargs):
        path = os.environ.get(OUTPUT_ENV)
        if path:
            redirect_output(path, f"worker {os.getpid()}")
        super().__init__(*args, **kwargs)


def redirect_output(path: str, who: str) -> None:
    """Point this process's stdout and stderr (file descriptors 1 and 2) at ``path``.

    Parameters
    ----------
    path : str
        A file, appended to (created if missing); ``os.devnull`` if it cannot be opened (a
        full disk, a removed folder): the output is lost rather than shown on a terminal.
    who : str
        Put in the format of distributed's log lines (``worker 1234``) so that the lines of
        several processes in one file can be told apart.
    """
    import sys

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    except OSError:
        fd = os.open(os.devnull, os.O_WRONLY)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    form = logging.Formatter(f"%(asctime)s - {who} - %(name)s - %(levelname)s - %(message)s")
    for logger in (logging.getLogger(name) for name in ("distributed", "distributed.client",
                                                          "distributed.gc", "tornado",
                                                          "tornado.application", "bokeh")):
        for handler in logger.handlers:
            if isinstance(handler, logging.StreamHandler) and \
                    not isinstance(handler, logging.FileHandler):
                handler.setFormatter(form)


def _trajectory(decimated, plant: str, trajectory) -> dict:
    """The decimated positions of instance ``plant`` and the 3-D position error (rounded,
    JSON-ready)."""
    if decimated.time.size == 0:
        return {}
    out = {"time": decimated.time, **{a: decimated.columns[f"{plant}.{a}"] for a in "xyz"}}
    if trajectory is not None:
        ref = reference_positions(trajectory, out["time"])
        pos = np.stack([out[a] for a in "xyz"], axis=1)
        out["error"] = np.linalg.norm(pos - ref, axis=1)
    return {k: np.round(v, _ROUND_DECIMALS).tolist() for k, v in out.items()}


def _test_hook(action: str | None) -> None:
    if action is None:
        return
    if os.environ.get(TEST_HOOKS_ENV) != "1":
        raise RuntimeError(f"test hook {action!r} requested but {TEST_HOOKS_ENV} is not 1")
    if action == "kill-worker":
        os.kill(os.getpid(), signal.SIGKILL)  # the worker process dies mid-task
    raise RuntimeError(f"unknown test hook {action!r}")


def run_sample(scenario_data: dict, fmus: dict[str, str], extra_files: dict[str, str],
               overrides: list[str], sample: dict, trajectory_rate_hz: float) -> dict:
    """Co-simulate one sample on this worker.

    Parameters
    ----------
    scenario_data : dict
        The base scenario's table, ``extends`` merged; instance ``fmu`` fields are replaced.
    fmus : dict of str to str
        Instance name → SHA-256 of its FMU (in the cache written by :class:`FMUCachePlugin`).
    extra_files : dict of str to str
        Relative path → text of files the scenario refers to (way-point tables).
    overrides : list of str
        ``--set`` strings: the campaign's fixed ones, then the sample's.
    sample : dict
        ``index``, ``key`` and optionally ``test_action`` of the sample.
    trajectory_rate_hz : float
        Rate of the returned trajectory (Hz).

    Returns
    -------
    dict
        ``index``, ``key``, ``status`` (``ok`` or ``failed``), ``reason``, ``metrics`` (flat
        name → float), ``trajectory`` (lists), ``wall_time_s``, ``worker`` (host:pid).
    """
    start = time.perf_counter()
    result = {"index": sample["index"], "key": sample["key"], "status": "failed",
              "reason": "", "metrics": {}, "trajectory": {},
              "worker": f"{socket.gethostname()}:{os.getpid()}"}
    work = Path(tempfile.mkdtemp(prefix="quadcosim-sample-"))
    try:
        _test_hook(sample.get("test_action"))
        from quadcosim.orchestrator.fmu import PathResolver
        from quadcosim.orchestrator.observers import Decimator
        from quadcosim.orchestrator.parse import ScenarioDocument
        from quadcosim.paper.metrics import reference_trajectory, roles
        from quadcosim.paper.project import resolve
        from quadcosim.paper.run import run

        cache = _cache_root()
        data = {k: v for k, v in scenario_data.items() if k not in ("out", "extends")}
        data["instances"] = {name: dict(spec) for name, spec in data["instances"].items()}
        for name, digest in fmus.items():
            path = cache / f"{digest}.fmu"
            if not path.is_file():
                why = f"writing it failed: {_CACHE_FAILURES[-1]}" if _CACHE_FAILURES else \
                    "FMUCachePlugin not registered?"
                raise FileNotFoundError(f"FMU {digest[:12]}… of {name!r} is not in the worker's "
                                        f"cache {cache} ({why})")
            data["instances"][name]["fmu"] = str(path)
        for rel, text in extra_files.items():
            write_text_atomic(work / rel, text)
        document = ScenarioDocument(data, Path(f"sample {sample['index']}"), work)
        scenario = resolve(document, overrides, resolver=PathResolver())
        metric_roles = roles(scenario)  # the instances the metrics and the trajectory are of
        plant = metric_roles.plant
        dt = scenario.base_step * scenario.recording.every
        decimated = Decimator([f"{plant}.{a}" for a in "xyz"],
                              every=max(1, int(round(1.0 / (trajectory_rate_hz * dt)))))
        outcome = run(scenario, write=False, progress=False, plots=False,
                      observers=[decimated])
        metrics = outcome.summary.get("metrics")
        if metrics is None:
            result["reason"] = f"no metrics: {outcome.summary.get('metrics_skipped')}"
            return result
        flat = flatten_metrics(metrics)
        rmse = flat.get("position.rmse_3d_m", math.nan)  # None: the run does not cover it
        if rmse is not None and not math.isfinite(rmse):
            result["reason"] = "diverged: non-finite position error"
            return result
        result.update(status="ok", metrics=flat, trajectory=_trajectory(
            decimated, plant, reference_trajectory(scenario, metric_roles.mpc)))
    except Exception as exc:  # any failure of this sample is data, not a crash
        result["reason"] = exception_line(exc)
    finally:
        shutil.rmtree(work, ignore_errors=True)
        result["wall_time_s"] = time.perf_counter() - start
    return result

"""Running a campaign on Dask distributed and streaming its table (campaigns.files).

:func:`prepare` reads everything a worker needs into memory (the merged base scenario, the
FMU bytes by SHA-256, referenced data files, the sampling plan). :func:`run_campaign` runs
the samples that the output folder does not hold yet on an embedded ``LocalCluster`` or an
existing scheduler, appends one table row per sample as it finishes
(``distributed.as_completed``), and writes ``campaign.json`` and the plots at the end.

The table (``samples.csv``) is append-only while the campaign runs: each row is one
``write`` followed by ``fsync``, so an interrupted campaign leaves every finished row; a row
torn by a crash mid-write is dropped when the table is read again. At the end the table is
rewritten in sample order through an atomic rename.

Nothing of Dask reaches the terminal: distributed's logging in this process (the embedded
scheduler and nannies, the client) and everything the embedded cluster's worker processes
write go to the campaign's log file, ``campaign.log`` in the output folder. The cluster and
its client are started and shut down with SIGINT/SIGTERM held (``quadcosim.signals.held``),
so a signal never cuts one of those steps in half: the shut-down always runs client, then
workers, then scheduler.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim import signals
from quadcosim.errors import SimulationError, UserError, exception_line

from .files import (
    FIXED_COLUMNS,
    TABLE_NAME,
    TRAJECTORIES_NAME,
    TableAppender,
    append_jsonl,
    read_samples,
    write_table,
)
from .spec import Campaign, Sample
from .worker import OUTPUT_ENV, PLUGIN_NAME, CampaignWorker, FMUCachePlugin, run_sample, sha256

#: Default time allowed to reach an existing scheduler (s); ``--connect-timeout`` changes it.
CONNECT_TIMEOUT_S = 5.0
#: The campaign's log file in its output folder: what Dask says during the calls that run
#: samples (appended to by each one; nothing of it is shown on the terminal).
LOG_NAME = "campaign.log"
#: The loggers whose console output is sent to the log file instead: distributed's and those
#: of the libraries it runs on (distributed's own configuration gives each a stderr handler).
ROUTED_LOGGERS = ("distributed", "tornado", "asyncio", "bokeh")


@dataclass
class Plan:
    """Everything a worker needs for a campaign, in memory (no path is read remotely).

    Attributes
    ----------
    campaign : Campaign
    scenario_data : dict
        The base scenario with ``extends`` merged.
    fmus : dict of str to str
        Instance → SHA-256 of its FMU.
    bundle : dict of str to bytes
        SHA-256 → FMU bytes.
    extra_files : dict of str to str
        Relative path (in the worker's sample folder) → text, for referenced data files.
    samples : list of Sample
    """

    campaign: Campaign
    scenario_data: dict
    fmus: dict[str, str]
    bundle: dict[str, bytes]
    extra_files: dict[str, str]
    samples: list[Sample]

    @property
    def columns(self) -> list[str]:
        """The table's columns: the fixed ones (sample, key, seed, status, reason,
        wall_time_s, worker), the uncertain parameters, then the chosen metrics."""
        return [*FIXED_COLUMNS, *(p.name for p in self.campaign.parameters),
                *self.campaign.metrics]


def prepare(campaign: Campaign) -> Plan:
    """Read the FMUs and the scenario into memory and draw the samples.

    A way-point file an instance refers to (``waypoints_file``) is read too and travels
    as text under ``data/<hash>.csv``, the name the scenario data then refers to.

    Parameters
    ----------
    campaign : Campaign
        A validated campaign (:func:`quadcosim.campaigns.spec.load_campaign`).

    Returns
    -------
    Plan

    Raises
    ------
    UserError
        A way-point file cannot be read (naming the scenario and the instance's field).
    """
    from quadcosim.orchestrator.parse import parse_toml

    data = parse_toml(campaign.scenario_path).data
    fmus, bundle = {}, {}
    for name, inst in campaign.scenario.instances.items():
        content = Path(inst.fmu.path).read_bytes()
        digest = sha256(content)
        fmus[name], bundle[digest] = digest, content
    extra = {}
    for name, inst in campaign.scenario.instances.items():
        ref = inst.parameters.get("waypoints_file")
        if isinstance(ref, str) and ref:
            source = Path(ref) if Path(ref).is_absolute() else campaign.scenario_path.parent / ref
            try:
                text = source.read_text(encoding="utf-8")
            except OSError as exc:
                raise UserError(f"{campaign.scenario_path}: {name}.waypoints_file: {exc}") from None
            rel = f"data/{sha256(text.encode())[:16]}.csv"
            extra[rel] = text
            data["instances"][name].setdefault("parameters", {})["waypoints_file"] = rel
    return Plan(campaign, data, fmus, bundle, extra, campaign.draw())


# --------------------------------------------------------------------------- the table

def table_row(plan: Plan, sample: Sample, result: dict) -> dict:
    """One table row (column → value) from a worker's result.

    Parameters
    ----------
    plan : Plan
        The campaign's plan (its seed and chosen metrics).
    sample : Sample
        The sample the result is for (its index, key and parameter values).
    result : dict
        What :func:`quadcosim.campaigns.worker.run_sample` returned; a metric it lacks
        (a failed sample) is NaN, one its run does not cover None (an empty cell).
    """
    row = {"sample": sample.index, "key": sample.key, "seed": plan.campaign.seed,
           "status": result["status"], "reason": result.get("reason", ""),
           "wall_time_s": float(result.get("wall_time_s", math.nan)),
           "worker": result.get("worker", "")}
    row.update(sample.values)
    for metric in plan.campaign.metrics:
        value = result.get("metrics", {}).get(metric, math.nan)
        row[metric] = None if value is None else float(value)
    return row


@dataclass
class CampaignResult:
    """What :func:`run_campaign` did.

    Attributes
    ----------
    out_dir : Path
    rows : list of dict
        Every row of the final table, in sample order.
    ran : list of int
        Indices of the samples run by this call (not the resumed ones).
    failed : int
        Failed samples in the table.
    wall_time_s : float
        From the first submitted task to the last result (s); 0 if nothing ran.
    workers : int
        Workers of the cluster when the samples were submitted.
    summary : dict
        What ``campaign.json`` holds.
    files : list of str
    """

    out_dir: Path
    rows: list[dict]
    ran: list[int] = field(default_factory=list)
    failed: int = 0
    wall_time_s: float = 0.0
    workers: int = 0
    summary: dict = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


class _LogFileHandler(logging.StreamHandler):
    """Log records appended to the campaign's log file; a failed write (a full disk) is
    dropped silently, never reported on stderr as logging does by default."""

    def handleError(self, record) -> None:
        pass


def _routed_loggers() -> list[logging.Logger]:
    names = set(ROUTED_LOGGERS)
    names.update(name for name in logging.root.manager.loggerDict
                 if name.startswith(tuple(f"{n}." for n in ROUTED_LOGGERS)))
    return [logging.getLogger(name) for name in sorted(names)]


@contextlib.contextmanager
def logging_to(path: str | Path | None):
    """Within the block, distributed's logging in this process goes to ``path``, not stderr.

    A context manager. The console handlers (``StreamHandler`` that is not a
    ``FileHandler``) of the loggers of distributed, tornado, asyncio and bokeh are muted
    for the block, and a handler appending to ``path`` is added: to those top-level loggers
    and to the ones below them that do not propagate (distributed's configuration gives
    ``distributed.client`` its own handler). Levels are the loggers' own (distributed's
    configuration: INFO for ``distributed``). Everything is put back at the end.

    Parameters
    ----------
    path : str or Path, optional
        The log file, appended to; None: the records are dropped. A file that cannot be
        opened or written (a full disk) loses records silently: logging here never fails
        the campaign nor writes to stderr.
    """
    loggers = _routed_loggers()
    muted = {}  # handler -> its level (distributed gives one handler to several loggers)
    for logger in loggers:
        for handler in logger.handlers:
            if isinstance(handler, logging.StreamHandler) and handler not in muted and \
                    not isinstance(handler, logging.FileHandler):
                muted[handler] = handler.level
                handler.setLevel(logging.CRITICAL + 1)
    stream = None
    if path is not None:
        with contextlib.suppress(OSError):
            stream = open(path, "a", encoding="utf-8", errors="backslashreplace")
    added = []
    if stream is not None:
        handler = _LogFileHandler(stream)
        handler.setFormatter(logging.Formatter(
            f"%(asctime)s - driver {os.getpid()} - %(name)s - %(levelname)s - %(message)s"))
        for logger in loggers:
            if logger.name in ROUTED_LOGGERS or not logger.propagate:
                logger.addHandler(handler)
                added.append(logger)
    try:
        yield
    finally:
        for logger in added:
            logger.removeHandler(handler)
        if stream is not None:
            with contextlib.suppress(OSError):
                stream.close()
        for handler, level in muted.items():
            handler.setLevel(level)


@contextlib.contextmanager
def local_cluster(n_workers: int | None = None, allowed_failures: int = 0,
                  log_file: str | Path | None = None):
    """An embedded ``LocalCluster`` of worker processes, one thread each, on this machine only.

    A context manager: the cluster is closed when the block ends.

    Parameters
    ----------
    n_workers : int, optional
        Default: the number of CPUs of this machine.
    allowed_failures : int
        How many times a task may be on a worker that dies before it is reported failed
        (``KilledWorker``); 0: a sample that kills its worker fails at once instead of
        killing the next one too.
    log_file : str or Path, optional
        Where the cluster's output goes: distributed's logging in this process (scheduler,
        nannies) while the cluster lives, and everything the worker processes write (their
        logging, warnings, tracebacks, stdout and stderr). Appended to. Default: dropped.

    Notes
    -----
    distributed always opens an HTTP server beside the scheduler and each worker (it cannot
    be turned off); here they listen on loopback, on ports the system chooses, and serve no
    route (no dashboard, no metrics), so nothing about the campaign is visible through them.

    The scheduler and the nannies run in this process (on distributed's event-loop thread);
    each worker is a process of its own. A worker process writes to the terminal it was
    started from unless told otherwise: the workers are
    :class:`~quadcosim.campaigns.worker.CampaignWorker`, which points the process's stdout
    and stderr at ``log_file`` before distributed's worker code runs. distributed logs an
    ERROR with a traceback when a worker closes while its heartbeat waits for the
    scheduler's answer (frequent when the driver is busy); that record, like every other,
    lands in the log file.

    The cluster is started, and later closed, with SIGINT and SIGTERM held
    (:func:`quadcosim.signals.held`; a signal that came is raised as ``Interrupted`` once
    the step is over). distributed runs those steps on its event-loop thread while this
    thread waits; an exception raised in the waiting thread would let the step go on behind
    the caller's back: a cluster starting after the command had given up on it, or the
    scheduler closed by the interpreter's exit before its workers. Held, the close always
    goes workers first (each closed and its process joined, killed after 4 s), then the
    scheduler.

    The worker processes ignore SIGINT and SIGTERM: this process stops them (and they exit
    when it dies, through distributed's parent-alive pipe). A Ctrl-C reaches every process
    of the terminal's group, and a worker that took it would print a traceback and be
    restarted while the campaign shuts down. Workers are forked by multiprocessing's fork
    server, started here with both signals ignored (an ignored signal stays ignored through
    fork and exec; a handler does not), so every worker, also one restarted later, ignores
    them from its first instruction.
    """
    import functools

    import dask
    from distributed import LocalCluster, Nanny

    output = str(log_file) if log_file is not None else os.devnull
    cluster = None
    with dask.config.set({"distributed.scheduler.http.routes": [],
                          "distributed.worker.http.routes": [],
                          "distributed.worker.multiprocessing-method": "forkserver"}), \
            logging_to(log_file):
        try:
            with signals.held():
                _start_fork_server_ignoring_signals()
                # dashboard=False: no dashboard even where bokeh is installed (the scheduler
                # would serve it, or its "install bokeh" page); a worker without a dashboard
                # address has none and binds its HTTP server to its own host, loopback.
                # silence_logs=False: distributed leaves the handlers' levels alone (it
                # would set this process's stderr handler to that level while the cluster
                # lives); logging_to and CampaignWorker route the records instead.
                try:
                    cluster = LocalCluster(
                        n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1,
                        processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                        worker_class=functools.partial(Nanny, worker_class=CampaignWorker),
                        silence_logs=False, env={OUTPUT_ENV: output},
                        scheduler_kwargs={"allowed_failures": allowed_failures,
                                          "dashboard": False})
                except Exception as exc:
                    # distributed's own failures to start (on a machine so loaded that its
                    # event loop's thread does not start within 10 s, a bare AssertionError)
                    # are the machine's, not a bug of ours: exit 3 with what it said
                    reason = exception_line(exc).rstrip(":")
                    if isinstance(exc, AssertionError) and not str(exc):
                        reason += " (its event loop did not start in time: an overloaded " \
                                  "machine)"
                    raise SimulationError(f"the embedded Dask cluster did not start "
                                          f"({reason})") from exc
            yield cluster
        finally:
            if cluster is not None:
                with signals.held():
                    cluster.close()


def _start_fork_server_ignoring_signals() -> None:
    """Start multiprocessing's fork server with SIGINT and SIGTERM ignored (it and the
    processes it forks keep that).

    While it starts, this thread also blocks both signals: one sent then stays pending and
    is taken by this process's handler once the server runs, instead of being lost to the
    moment's SIG_IGN. multiprocessing's resource tracker, which the fork server needs, is
    started first: its own start unblocks the two signals.
    """
    import multiprocessing.forkserver
    import multiprocessing.resource_tracker
    import signal
    import threading

    from distributed.utils import get_mp_context

    get_mp_context()  # distributed's preload of the fork server
    multiprocessing.resource_tracker.ensure_running()
    if threading.current_thread() is not threading.main_thread():
        multiprocessing.forkserver.ensure_running()
        return
    numbers = (signal.SIGINT, signal.SIGTERM)
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, numbers)
    try:
        previous = {s: signal.signal(s, signal.SIG_IGN) for s in numbers}
        try:
            multiprocessing.forkserver.ensure_running()
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def scheduler_security(address: str, tls: dict | None = None):
    """The ``distributed.Security`` to connect to ``address``, checked; warns when open.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` or ``tls://HOST:PORT``.
    tls : dict, optional
        ``ca_file``, ``cert``, ``key`` (PEM files) for a ``tls://`` scheduler; default the
        ``distributed.comm.tls.*`` settings of the dask configuration.

    Returns
    -------
    distributed.Security or None
        None for ``tcp://``.

    Raises
    ------
    UserError
        Another scheme, a missing host or port, or TLS files that are missing.

    Warns
    -----
    CampaignSecurityWarning
        A ``tcp://`` address that is not on this machine: dask's protocol is neither
        authenticated nor encrypted, and whoever reaches the scheduler runs code as the
        campaign's user (docs/reliability.md).
    """
    import ipaddress
    import warnings
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError as exc:
        raise UserError(f"--scheduler {address!r}: {exc}") from None
    if parts.scheme not in ("tcp", "tls") or not parts.hostname or port is None:
        raise UserError(f"--scheduler {address!r}: expected tcp://HOST:PORT or "
                        f"tls://HOST:PORT (a dask scheduler's address)")
    if parts.scheme == "tcp":
        host = parts.hostname
        try:
            loopback = ipaddress.ip_address(host).is_loopback
        except ValueError:
            loopback = host == "localhost"
        if not loopback:
            warnings.warn(f"--scheduler {address}: dask's tcp:// protocol is neither "
                          f"authenticated nor encrypted; anyone who reaches {host}:{port} "
                          f"can run code as this campaign's user (use tls://, "
                          f"docs/reliability.md)", CampaignSecurityWarning, stacklevel=2)
        return None
    from distributed.security import Security

    files = {k: v for k, v in (tls or {}).items() if v is not None}
    for name, path in files.items():
        if not Path(path).is_file():
            raise UserError(f"--tls-{name.replace('_', '-')} {path}: no such file")
    try:
        security = Security(tls_ca_file=files.get("ca_file"), tls_client_cert=files.get("cert"),
                            tls_client_key=files.get("key"), require_encryption=True) \
            if files else Security(require_encryption=True)  # distributed.comm.tls.* config
        context = security.get_connection_args("client").get("ssl_context")
    except (OSError, ValueError) as exc:  # ssl.SSLError is an OSError
        raise UserError(f"--scheduler {address}: the TLS files cannot be used "
                        f"({' '.join(str(exc).split())})") from None
    if context is None:
        raise UserError(f"--scheduler {address}: dask's TLS is mutual: give --tls-ca-file and "
                        f"--tls-cert (and --tls-key unless the certificate file holds the key), "
                        f"or dask's distributed.comm.tls settings")
    return security


class CampaignSecurityWarning(UserWarning):
    """A campaign connects to a scheduler over an unauthenticated network protocol."""


def _failure_reason(exc: BaseException) -> str:
    from distributed.scheduler import KilledWorker

    if isinstance(exc, KilledWorker):
        return (f"worker died while running the sample (killed or crashed; "
                f"{exc.allowed_failures + 1} attempt(s))")
    return exception_line(exc)


def _attribute_crashes(dask_scheduler, allowed_failures: int) -> None:
    """Make a worker death count against the one sample that caused it.

    ``allowed_failures`` is how often a task may be on a dying worker before it is
    ``KilledWorker``. A worker-saturation of 1 sends a single-threaded worker only the task
    it runs (dask's default 1.1 also queues a second one there, which would die with it).
    """
    dask_scheduler.allowed_failures = allowed_failures
    dask_scheduler.WORKER_SATURATION = 1.0


def run_campaign(plan: Plan, out_dir: str | Path, *, scheduler: str | None = None,
                 client=None, connect_timeout: float = CONNECT_TIMEOUT_S, tls: dict | None = None,
                 n_workers: int | None = None, allowed_failures: int | None = None,
                 resume: bool = False, force: bool = False, retry_failed: bool = False,
                 progress: bool = True, plots: bool = True, report: bool = True,
                 on_result=None) -> CampaignResult:
    """Run the samples of ``plan`` that ``out_dir`` does not hold yet.

    Parameters
    ----------
    plan : Plan
    out_dir : str or Path
        Output folder: ``samples.csv``, ``trajectories.jsonl``, ``campaign.json``, plots, and
        ``campaign.log`` (:data:`LOG_NAME`): what Dask logged while this call ran samples
        (this process's distributed loggers, and all the output of the embedded cluster's
        worker processes), appended to.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:PORT`` or ``tls://HOST:PORT``);
        default an embedded ``LocalCluster`` of ``n_workers`` processes.
    client : distributed.Client, optional
        A connected client of the caller's, used as it is (its scheduler, workers and
        security) and left open; instead of ``scheduler``.
    connect_timeout : float
        Time allowed to reach ``scheduler`` and to see its first worker (s).
    tls : dict, optional
        ``ca_file``, ``cert``, ``key`` for a ``tls://`` scheduler (see
        :func:`scheduler_security`).
    n_workers : int, optional
        Workers of the embedded cluster (default: the CPU count).
    allowed_failures : int, optional
        Worker deaths a task may cause before it is reported failed; default 0 for the
        embedded cluster, the scheduler's setting for an existing one.
    resume : bool
        Keep the rows of an existing table and run only the missing samples.
    force : bool
        Start over, discarding an existing table (and its trajectories and summary) once
        the new run has a worker: a run that cannot start leaves them as they were.
    retry_failed : bool
        With ``resume``, run the failed samples again too.
    progress : bool
        tqdm progress bar on stderr (done, failed, ETA).
    plots, report : bool
        Write the plots / ``campaign.json`` at the end.
    on_result : callable, optional
        Called with each table row as it is written (tests use it to interrupt).

    Returns
    -------
    CampaignResult
    """
    from quadcosim.fileio import check_output_folder
    from quadcosim.orchestrator.execution import locked_output_folder

    out_dir = Path(out_dir)
    check_output_folder(out_dir)
    if client is not None:
        if scheduler is not None:
            raise UserError("scheduler and client exclude each other")
        scheduler = client.scheduler.address  # for the log; the client is used as it is
    security = scheduler_security(scheduler, tls) if scheduler is not None and client is None \
        else None
    with locked_output_folder(out_dir):
        return _run_campaign_in(plan, out_dir, scheduler, security, connect_timeout,
                                n_workers, allowed_failures, resume, force, retry_failed,
                                progress, plots, report, on_result, client)


def _run_campaign_in(plan, out_dir, scheduler, security, connect_timeout, n_workers,
                     allowed_failures, resume, force, retry_failed, progress, plots, report,
                     on_result, client) -> CampaignResult:
    table_path = out_dir / TABLE_NAME
    traj_path = out_dir / TRAJECTORIES_NAME
    if table_path.is_file() and not (resume or force):
        raise UserError(f"{table_path}: a campaign table exists; use --resume to finish it or "
                        f"--force to start over")
    # --force: the earlier files are removed once the new run has workers (_run_samples)
    discard = [table_path, traj_path, out_dir / "campaign.json"] if force and not resume \
        else []

    columns = plan.columns
    done: dict[int, dict] = {}
    if table_path.is_file() and not discard:
        existing_columns, rows = read_samples(table_path)
        if existing_columns and existing_columns != columns:
            raise UserError(f"{table_path}: its columns differ from this campaign's (other "
                            f"parameters or metrics); use another --out or --force")
        by_index = {s.index: s for s in plan.samples}
        for row in rows:
            sample = by_index.get(row["sample"])
            if sample is None or sample.key != row["key"]:
                raise UserError(f"{table_path}: sample {row['sample']} was written by another "
                                f"campaign (other seed, parameters or size); use another "
                                f"--out or --force")
            if retry_failed and row["status"] != "ok":
                continue
            done[row["sample"]] = row
        if retry_failed and len(done) < len(rows):
            # drop the failed rows now so that the re-run rows replace them
            write_table(table_path, columns, sorted(done.values(), key=lambda r: r["sample"]))
    todo = [s for s in plan.samples if s.index not in done]

    try:
        return _run_and_report(plan, out_dir, table_path, traj_path, columns, todo, done,
                               scheduler, security, connect_timeout, n_workers,
                               allowed_failures, progress, plots, report, on_result, discard,
                               client)
    except OSError as exc:  # what was written stays, and --resume goes on from it
        if exc.errno is not None:  # a file: a full disk, a quota
            what = f"cannot write the campaign's files ({exc.strerror or exc})"
        else:  # distributed's CommClosedError and the like
            what = f"lost the scheduler ({exception_line(exc)})"
        raise SimulationError(f"{out_dir}: {what}; the finished samples are in {table_path}, "
                              f"quadcosim sweep --resume goes on") from None


def _run_and_report(plan, out_dir, table_path, traj_path, columns, todo, done, scheduler,
                    security, connect_timeout, n_workers, allowed_failures, progress, plots,
                    report, on_result, discard, client) -> CampaignResult:
    result = CampaignResult(out_dir, [])
    if todo:
        _run_samples(plan, todo, table_path, traj_path, columns, result, scheduler=scheduler,
                     security=security, connect_timeout=connect_timeout,
                     n_workers=n_workers, allowed_failures=allowed_failures,
                     progress=progress, already=len(done),
                     already_failed=sum(r["status"] != "ok" for r in done.values()),
                     on_result=on_result, discard=discard, client=client)

    _, rows = read_samples(table_path) if table_path.is_file() else ([], [])
    latest = {}
    for row in rows:  # a re-run sample's newest row wins
        latest[row["sample"]] = row
    result.rows = [latest[i] for i in sorted(latest)]
    result.failed = sum(r["status"] != "ok" for r in result.rows)
    # the finished table, in sample order, replaces the append-only one atomically
    write_table(table_path, columns, result.rows)
    result.files.append(TABLE_NAME)
    if traj_path.is_file():
        result.files.append(TRAJECTORIES_NAME)
    if report:
        from .report import write_campaign_report

        result.summary, files = write_campaign_report(plan, result, plots=plots)
        result.files += files
    if (out_dir / LOG_NAME).is_file():
        result.files.append(LOG_NAME)
    return result


def _unregister_plugin(client) -> None:
    """Remove the campaign's FMU plugin from a scheduler that is not ours (its workers keep
    the FMUs they extracted; workers joining later no longer get this campaign's)."""
    with contextlib.suppress(Exception):  # a lost scheduler: nothing left to clean
        client.unregister_worker_plugin(PLUGIN_NAME)


def _run_samples(plan: Plan, todo: list[Sample], table_path: Path, traj_path: Path,
                 columns: list[str], result: CampaignResult, *, scheduler, security,
                 connect_timeout, n_workers, allowed_failures, progress, already,
                 already_failed, on_result, discard=(), client=None) -> None:
    from distributed import Client, as_completed
    from tqdm import tqdm

    campaign = plan.campaign
    futures: list = []
    log_file = table_path.parent / LOG_NAME
    _log_header(log_file, f"{campaign.name}: {len(todo)} samples to run on "
                          f"{scheduler or 'the embedded cluster'}")
    # Everything started here is stopped on the way out, however the loop ends (a failure,
    # Ctrl-C): callbacks run last-registered first (the client, then the cluster: its
    # workers, then its scheduler), with SIGINT/SIGTERM held until all have run.
    with _HeldExitStack() as stack:
        cluster = None
        if client is not None:  # the caller's: used as it is, and left open
            stack.enter_context(logging_to(log_file))
        elif scheduler is None:
            cluster = stack.enter_context(local_cluster(
                n_workers, 0 if allowed_failures is None else allowed_failures, log_file))
            with signals.held():  # a Client() cut short would go on connecting
                client = Client(cluster)
                stack.callback(client.close)
        else:
            stack.enter_context(logging_to(log_file))
            try:
                _handshake(scheduler, connect_timeout, security)
                client = Client(scheduler, timeout=connect_timeout, security=security)
            except Exception as exc:
                reason = exception_line(exc).rstrip(":")
                what = f"cannot connect within {connect_timeout:g} s" if isinstance(
                    exc, (OSError, TimeoutError)) else \
                    "what answers there does not speak dask's protocol"  # a MemoryError …
                raise SimulationError(f"--scheduler {scheduler}: {what} ({reason})") from None
            stack.callback(client.close)
        stack.callback(_cancel_unfinished, futures)
        if scheduler is None or allowed_failures is not None:
            client.run_on_scheduler(_attribute_crashes,
                                    allowed_failures=0 if allowed_failures is None
                                    else allowed_failures)
        wait = max(connect_timeout, 30.0) if cluster is not None else connect_timeout
        try:
            client.wait_for_workers(1, timeout=wait)
        except TimeoutError:
            raise SimulationError(f"--scheduler {scheduler or 'embedded cluster'}: no worker "
                                  f"within {wait:g} s") from None
        for path in discard:  # --force: the old files go only once the new run can start
            path.unlink(missing_ok=True)
        appender = TableAppender(table_path, columns)
        stack.callback(appender.close)
        bar = tqdm(total=len(plan.samples), initial=already, desc=campaign.name,
                   unit="sample", disable=not progress, dynamic_ncols=True)
        stack.callback(bar.close)
        failed = already_failed
        bar.set_postfix(failed=failed)
        result.workers = len(client.scheduler_info(n_workers=-1)["workers"])
        client.register_plugin(FMUCachePlugin(plan.bundle), name=PLUGIN_NAME)
        if cluster is None:  # a scheduler that outlives the campaign: take the plugin back
            stack.callback(_unregister_plugin, client)
        by_key = {}
        start = time.perf_counter()
        run_id = uuid.uuid4().hex[:8]
        pending = iter(todo)

        def submit_next() -> bool:
            sample = next(pending, None)
            if sample is None:
                return False
            task = {"index": sample.index, "key": sample.key}
            if sample.test_action is not None:
                task["test_action"] = sample.test_action
            overrides = [*campaign.overrides, *campaign.sample_overrides(sample)]
            future = client.submit(run_sample, plan.scenario_data, plan.fmus,
                                   plan.extra_files, overrides, task,
                                   campaign.trajectory_rate_hz,
                                   key=f"quadcosim-sample-{sample.index}-{run_id}",
                                   retries=0)
            by_key[future.key] = sample
            futures.append(future)
            running.add(future)
            return True

        # At most one sample per worker thread is in flight, so that a worker never holds a
        # second sample that would die with it if the first one crashes it (dask queues
        # only "root-ish" task groups on the scheduler; these one-task groups would all be
        # sent to the workers at once). The window follows workers that leave or join.
        running = as_completed()
        finished = 0

        def fill() -> None:
            window = max(1, sum(client.nthreads().values()))
            while len(futures) - finished < window and submit_next():
                pass

        fill()
        for future in running:
            finished += 1
            fill()
            sample = by_key[future.key]
            if future.status == "finished":
                outcome = future.result()
            else:
                try:
                    exc = future.exception()
                except BaseException as error:  # cancelled
                    exc = error
                outcome = {"status": "failed", "reason": _failure_reason(exc)}
            future.release()
            row = table_row(plan, sample, outcome)
            if outcome.get("trajectory"):
                append_jsonl(traj_path, {"sample": sample.index, "key": sample.key,
                                         **outcome["trajectory"]})
            appender.append(row)  # the row last: it marks the sample finished
            result.ran.append(sample.index)
            failed += row["status"] != "ok"
            bar.update(1)
            bar.set_postfix(failed=failed)
            if on_result is not None:
                on_result(row)
        result.wall_time_s = time.perf_counter() - start


class _HeldExitStack(contextlib.ExitStack):
    """An ``ExitStack`` whose unwinding runs with SIGINT/SIGTERM held
    (:func:`quadcosim.signals.held`): every callback runs, in order, whatever the moment of
    a signal, which is raised once they all have."""

    def __exit__(self, *exc_info):
        with signals.held():
            return super().__exit__(*exc_info)


def _log_header(path: Path, text: str) -> None:
    """One line in the campaign's log file that starts a call's records (best effort: a
    full disk must not stop the campaign)."""
    line = f"==== {time.strftime('%Y-%m-%d %H:%M:%S')} quadcosim sweep (pid {os.getpid()}): " \
           f"{text}\n"
    with contextlib.suppress(OSError), open(path, "a", encoding="utf-8") as f:
        f.write(line)


def _handshake(address: str, timeout: float, security) -> None:
    """Connect to ``address`` and complete dask's handshake within ``timeout`` s, or raise.

    distributed bounds only the TCP connection by its timeout, not the handshake that
    follows: a server that accepts and never answers (any non-dask service) would keep
    ``Client`` waiting for ever.
    """
    import asyncio

    from distributed.comm import connect

    arguments = security.get_connection_args("client") if security is not None else {}

    async def shake() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=timeout, **arguments),
                                      timeout)
        await comm.close()

    asyncio.run(shake())


def _cancel_unfinished(futures: list) -> None:
    for future in futures:
        if not future.done():
            future.cancel()

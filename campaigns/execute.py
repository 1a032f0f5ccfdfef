"""Running a campaign on Dask distributed and streaming its table.

:func:`prepare` reads everything a worker needs into memory (the merged base scenario, the
FMU bytes by SHA-256, referenced data files, the sampling plan). :func:`run_campaign` runs
the samples that the output folder does not hold yet on an embedded ``LocalCluster`` or an
existing scheduler, appends one table row per sample as it finishes
(``distributed.as_completed``), and writes ``campaign.json`` and the plots at the end.

The table (``samples.csv``) is append-only while the campaign runs: each row is one
``write`` followed by ``fsync``, so an interrupted campaign leaves every finished row; a row
torn by a crash mid-write is dropped when the table is read again. At the end the table is
rewritten in sample order through an atomic rename.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim.errors import UserError
from quadcosim.fileio import write_text_atomic

from .spec import Campaign, Sample
from .worker import PLUGIN_NAME, FMUCachePlugin, run_sample, sha256

TABLE_NAME = "samples.csv"
TRAJECTORIES_NAME = "trajectories.jsonl"
FIXED_COLUMNS = ("sample", "key", "seed", "status", "reason", "wall_time_s", "worker")
CONNECT_TIMEOUT_S = 30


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
        return [*FIXED_COLUMNS, *(p.name for p in self.campaign.parameters),
                *self.campaign.metrics]


def prepare(campaign: Campaign) -> Plan:
    """Read the FMUs and the scenario into memory and draw the samples."""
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

def _format(value) -> str:
    if isinstance(value, float):
        return repr(value)  # exact round trip
    return "" if value is None else str(value)


def table_row(plan: Plan, sample: Sample, result: dict) -> dict:
    """One table row (column → value) from a worker's result."""
    row = {"sample": sample.index, "key": sample.key, "seed": plan.campaign.seed,
           "status": result["status"], "reason": result.get("reason", ""),
           "wall_time_s": float(result.get("wall_time_s", math.nan)),
           "worker": result.get("worker", "")}
    row.update(sample.values)
    for metric in plan.campaign.metrics:
        row[metric] = float(result.get("metrics", {}).get(metric, math.nan))
    return row


def _csv_line(columns: list[str], row: dict) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([_format(row.get(c)) for c in columns])
    return buffer.getvalue()


def _parse(value: str, column: str):
    if column in ("sample", "seed"):
        return int(value)
    if column in ("key", "status", "reason", "worker"):
        return value
    return float(value) if value != "" else math.nan


def read_samples(path: Path) -> tuple[list[str], list[dict]]:
    """Columns and rows of a campaign table; a torn last row (no newline) is dropped."""
    text = Path(path).read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    try:
        columns = next(reader)
    except StopIteration:
        return [], []
    rows = []
    for fields in reader:
        if len(fields) != len(columns):
            continue  # a torn row
        rows.append({c: _parse(v, c) for c, v in zip(columns, fields)})
    return columns, rows


class TableAppender:
    """Appends rows to the CSV table; each row is one write, flushed and fsynced."""

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.columns = Path(path), columns
        if not self.path.is_file():
            write_text_atomic(self.path, _csv_line(columns, dict(zip(columns, columns))))
        else:
            self._repair()
        self.file = open(self.path, "a", encoding="utf-8")  # kept open: one row per write

    def _repair(self) -> None:
        """Cut a torn last line so that the next row starts on a line of its own."""
        with open(self.path, "rb+") as f:
            data = f.read()
            if data and not data.endswith(b"\n"):
                f.truncate(data.rfind(b"\n") + 1)

    def append(self, row: dict) -> None:
        self.file.write(_csv_line(self.columns, row))
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        self.file.close()


def append_jsonl(path: Path, obj: dict) -> None:
    line = json.dumps(obj, allow_nan=True) + "\n"
    with open(path, "a", encoding="utf-8") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def read_trajectories(path: Path) -> dict[str, dict]:
    """Sample key → decimated trajectory (last entry wins; a torn last line is skipped)."""
    out: dict[str, dict] = {}
    if not Path(path).is_file():
        return out
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        out[entry["key"]] = entry
    return out


# --------------------------------------------------------------------------- the cluster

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


def local_cluster(n_workers: int | None = None, allowed_failures: int = 0):
    """An embedded ``LocalCluster`` of worker processes, one thread each.

    Parameters
    ----------
    n_workers : int, optional
        Default: the number of CPUs of this machine.
    allowed_failures : int
        How many times a task may be on a worker that dies before it is reported failed
        (``KilledWorker``); 0: a sample that kills its worker fails at once instead of
        killing the next one too.
    """
    from distributed import LocalCluster

    return LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1,
                        processes=True, dashboard_address=None,
                        scheduler_kwargs={"allowed_failures": allowed_failures})


def _failure_reason(exc: BaseException) -> str:
    from distributed.scheduler import KilledWorker

    if isinstance(exc, KilledWorker):
        return (f"worker died while running the sample (killed or crashed; "
                f"{exc.allowed_failures + 1} attempt(s))")
    return " ".join(f"{type(exc).__name__}: {exc}".split())


def _attribute_crashes(dask_scheduler, allowed_failures: int) -> None:
    """Make a worker death count against the one sample that caused it.

    ``allowed_failures`` is how often a task may be on a dying worker before it is
    ``KilledWorker``. A worker-saturation of 1 sends a single-threaded worker only the task
    it runs (dask's default 1.1 also queues a second one there, which would die with it).
    """
    dask_scheduler.allowed_failures = allowed_failures
    dask_scheduler.WORKER_SATURATION = 1.0


def run_campaign(plan: Plan, out_dir: str | Path, *, scheduler: str | None = None,
                 n_workers: int | None = None, allowed_failures: int | None = None,
                 resume: bool = False, force: bool = False, retry_failed: bool = False,
                 progress: bool = True, plots: bool = True, report: bool = True,
                 on_result=None) -> CampaignResult:
    """Run the samples of ``plan`` that ``out_dir`` does not hold yet.

    Parameters
    ----------
    plan : Plan
    out_dir : str or Path
        Output folder: ``samples.csv``, ``trajectories.jsonl``, ``campaign.json``, plots.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:PORT``); default an embedded
        ``LocalCluster`` of ``n_workers`` processes.
    n_workers : int, optional
        Workers of the embedded cluster (default: the CPU count).
    allowed_failures : int, optional
        Worker deaths a task may cause before it is reported failed; default 0 for the
        embedded cluster, the scheduler's setting for an existing one.
    resume : bool
        Keep the rows of an existing table and run only the missing samples.
    force : bool
        Start over, discarding an existing table.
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
    out_dir = Path(out_dir)
    table_path = out_dir / TABLE_NAME
    traj_path = out_dir / TRAJECTORIES_NAME
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: exists and is not a folder")
    if table_path.is_file() and not (resume or force):
        raise UserError(f"{table_path}: a campaign table exists; use --resume to finish it or "
                        f"--force to start over")
    if force and not resume:
        table_path.unlink(missing_ok=True)
        traj_path.unlink(missing_ok=True)
        for stale in ("campaign.json",):
            (out_dir / stale).unlink(missing_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)

    columns = plan.columns
    done: dict[int, dict] = {}
    if table_path.is_file():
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
            write_text_atomic(table_path, "".join(
                [_csv_line(columns, dict(zip(columns, columns)))]
                + [_csv_line(columns, r) for r in sorted(done.values(),
                                                         key=lambda r: r["sample"])]))
    todo = [s for s in plan.samples if s.index not in done]

    result = CampaignResult(out_dir, [])
    if todo:
        _run_samples(plan, todo, table_path, traj_path, columns, result, scheduler=scheduler,
                     n_workers=n_workers, allowed_failures=allowed_failures,
                     progress=progress, already=len(done),
                     already_failed=sum(r["status"] != "ok" for r in done.values()),
                     on_result=on_result)

    _, rows = read_samples(table_path) if table_path.is_file() else ([], [])
    latest = {}
    for row in rows:  # a re-run sample's newest row wins
        latest[row["sample"]] = row
    result.rows = [latest[i] for i in sorted(latest)]
    result.failed = sum(r["status"] != "ok" for r in result.rows)
    # the finished table, in sample order, replaces the append-only one atomically
    write_text_atomic(table_path, "".join([_csv_line(columns, dict(zip(columns, columns)))]
                                          + [_csv_line(columns, r) for r in result.rows]))
    result.files.append(TABLE_NAME)
    if traj_path.is_file():
        result.files.append(TRAJECTORIES_NAME)
    if report:
        from .report import write_report

        result.summary, files = write_report(plan, result, plots=plots)
        result.files += files
    return result


def _run_samples(plan: Plan, todo: list[Sample], table_path: Path, traj_path: Path,
                 columns: list[str], result: CampaignResult, *, scheduler, n_workers,
                 allowed_failures, progress, already, already_failed, on_result) -> None:
    from distributed import Client, as_completed
    from tqdm import tqdm

    campaign = plan.campaign
    cluster = None
    if scheduler is None:
        cluster = local_cluster(n_workers, 0 if allowed_failures is None else allowed_failures)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except OSError as exc:
            raise UserError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    if scheduler is None or allowed_failures is not None:
        client.run_on_scheduler(_attribute_crashes,
                                allowed_failures=0 if allowed_failures is None
                                else allowed_failures)
    appender = TableAppender(table_path, columns)
    bar = tqdm(total=len(plan.samples), initial=already, desc=campaign.name, unit="sample",
               disable=not progress, dynamic_ncols=True)
    failed = already_failed
    bar.set_postfix(failed=failed)
    futures = []
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        result.workers = len(client.scheduler_info(n_workers=-1)["workers"])
        client.register_plugin(FMUCachePlugin(plan.bundle), name=PLUGIN_NAME)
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
    finally:
        bar.close()
        appender.close()
        for future in futures:
            if not future.done():
                future.cancel()
        client.close()
        if cluster is not None:
            cluster.close()

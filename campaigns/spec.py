"""Campaign specification: what is sampled, how, and which metrics are kept.

A campaign is a base scenario, a set of uncertain parameters with distributions, a sampling
plan (Latin hypercube or Monte Carlo, seeded) and the tracking metrics to collect. It comes
from a TOML campaign file (format in ``docs/campaigns.md``) and/or command-line options;
:func:`load_campaign` validates it against the base scenario (which it loads, so the FMUs'
model descriptions are checked) and every problem is a one-line :class:`UserError` naming the
file and the field.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadcosim.errors import UserError
from quadcosim.models.metrics import CHANNEL_AXIS
from quadcosim.orchestrator.parse import parse_toml, read_toml_file, toml_literal, with_overrides

SAMPLING_METHODS = ("lhs", "monte-carlo")
DISTRIBUTIONS = {
    # kind -> accepted keys; exactly one of the alternatives in each tuple group is needed
    "uniform": ("low", "high", "relative", "delta"),
    "normal": ("mean", "std", "relative_std"),
}
EVENT_FIELDS = ("time", "value", "duration")
DEFAULT_SEED = 0
#: Largest campaign (the sampling plan is drawn in memory: 10⁶ samples of 10 parameters is
#: 80 MB).
MAX_SAMPLES = 10**6
DEFAULT_TRAJECTORY_RATE_HZ = 10.0
_EVENT_NAME = re.compile(r"^events\[(\d+)\]\.(\w+)$")
_CLI_DISTRIBUTION = re.compile(r"^\s*(\w+)\s*\((.*)\)\s*$")

# Keys of quadcosim.models.metrics.tracking_metrics, flattened as "<group>.<key>"; a test
# checks this list against a real run so that it cannot drift silently.
POSITION_KEYS = ("rmse_3d_m", "max_3d_m", "rmse_x_m", "max_x_m", "rmse_y_m", "max_y_m",
                 "rmse_z_m", "max_z_m", "final_error_m")
ATTITUDE_KEYS = ("max_abs_error_after_2s_rad", "steady_state_error_phi_rad",
                 "steady_state_error_theta_rad", "steady_state_error_psi_rad",
                 # derived by the campaign: the largest disturbance peak of the run
                 "peak_error_rad", "peak_error_deg")
EFFORT_KEYS = ("integral_U1_squared_N2s", "integral_tau_squared_N2m2s")
DISTURBANCE_KEYS = ("start_s", "value", "peak_rad", "peak_deg", "time_of_peak_s",
                    "time_within_tolerance_s", "settling_time_2pct_s", "steady_state_error_rad")


@dataclass(frozen=True)
class UncertainParameter:
    """One sampled quantity.

    Attributes
    ----------
    name : str
        ``instance.parameter`` (e.g. ``plant.Ixx``) or ``events[i].time|value|duration``
        (``i`` in the order of the base scenario's ``events`` array after ``extends``).
    distribution : str
        ``uniform`` or ``normal``.
    low, high : float
        Bounds of a uniform distribution (SI units of the parameter).
    mean, std : float
        Mean and standard deviation of a normal distribution (SI units).
    nominal : float
        The base scenario's value.
    """

    name: str
    distribution: str
    nominal: float
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    std: float = math.nan

    def transform(self, u: np.ndarray) -> np.ndarray:
        """Map uniform variates ``u`` in (0, 1) to this distribution (inverse CDF)."""
        if self.distribution == "uniform":
            return self.low + (self.high - self.low) * u
        from scipy.stats import norm

        return self.mean + self.std * norm.ppf(u)

    def describe(self) -> dict:
        """JSON-ready description: name, distribution, nominal value and the distribution's
        own parameters (low and high, or mean and std; SI units of the parameter)."""
        out = {"name": self.name, "distribution": self.distribution, "nominal": self.nominal}
        if self.distribution == "uniform":
            out.update(low=self.low, high=self.high)
        else:
            out.update(mean=self.mean, std=self.std)
        return out


@dataclass(frozen=True)
class Sample:
    """One point of the campaign: its index, parameter values and identity.

    Attributes
    ----------
    index : int
        0-based position in the sampling plan.
    values : dict of str to float
        Parameter name → sampled value (SI units).
    key : str
        Identity (SHA-256 prefix of index, values and seed): ``--resume`` skips a sample only
        if the table holds a row with the same key.
    test_action : str or None
        Test-only fault injection (see ``worker.TEST_HOOKS_ENV``); never set from a file or
        the command line.
    """

    index: int
    values: dict
    key: str
    test_action: str | None = None


@dataclass
class Campaign:
    """A validated campaign.

    Attributes
    ----------
    name : str
        Campaign name (default output folder ``results/campaigns/<name>/``).
    scenario_path : Path
        The base scenario file.
    overrides : list of str
        ``--set`` overrides applied to the base scenario in every sample.
    parameters : list of UncertainParameter
    samples : int
        Number of samples.
    sampling : str
        ``lhs`` or ``monte-carlo``.
    seed : int
    metrics : list of str
        Flattened metric names collected in the table (see :func:`metric_catalogue`).
    trajectory_rate_hz : float
        Rate at which each sample's position trajectory is kept for the envelope plot (Hz).
    out : Path or None
        Output folder from the file.
    source : str
        Where the campaign came from (file name or ``command line``), for messages.
    scenario : Scenario
        The loaded base scenario (``quadcosim.orchestrator.Scenario``), overrides applied.
    events : list of dict
        The base scenario's ``events`` array as written (file order, after ``extends`` and
        the overrides), which :func:`sample_overrides` rewrites for sampled event fields.
    unavailable : dict of str to str
        Metric of ``metrics`` → why no run of the campaign can measure it (its window lies
        outside the runs, :func:`unavailable_metrics`); only a default metric can be here,
        a requested one is refused at load.
    fmus : str or None
        The FMUs' flavour the campaign chose (``--fmus``, else the file's ``fmus``), one of
        ``quadcosim.paper.project.FLAVOURS``; None leaves it to the base scenario. Every
        sample runs the FMUs :attr:`scenario` was resolved with (their bytes travel to the
        workers).
    """

    name: str
    scenario_path: Path
    overrides: list[str]
    parameters: list[UncertainParameter]
    samples: int
    sampling: str
    seed: int
    metrics: list[str]
    trajectory_rate_hz: float = DEFAULT_TRAJECTORY_RATE_HZ
    out: Path | None = None
    source: str = "command line"
    scenario: object = field(default=None, repr=False)  # the loaded base Scenario
    events: list = field(default_factory=list, repr=False)  # base events, file order
    unavailable: dict = field(default_factory=dict)
    fmus: str | None = None

    def draw(self) -> list[Sample]:
        """The sampling plan: ``samples`` points, reproducible from ``seed``."""
        return draw_samples(self.parameters, self.samples, self.sampling, self.seed)

    def sample_overrides(self, sample: Sample) -> list[str]:
        """``--set`` strings that turn the base scenario into this sample."""
        return sample_overrides(sample.values, self.events)


# --------------------------------------------------------------------------- sampling

def sample_key(index: int, values: dict, seed: int) -> str:
    """Identity of a sample: SHA-256 (16 hex digits) of index, exact values and seed.

    Parameters
    ----------
    index : int
        0-based position in the sampling plan.
    values : dict of str to float
        Parameter name → sampled value; hashed exactly (``float.hex``), in name order.
    seed : int
        Seed of the sampling plan.
    """
    text = json.dumps({"index": index, "seed": seed,
                       "values": {k: float(v).hex() for k, v in sorted(values.items())}},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def draw_samples(parameters: list[UncertainParameter], n: int, method: str,
                 seed: int) -> list[Sample]:
    """Draw ``n`` samples of ``parameters``.

    Parameters
    ----------
    parameters : list of UncertainParameter
    n : int
        Number of samples (> 0).
    method : str
        ``lhs`` (scrambled Latin hypercube, :class:`scipy.stats.qmc.LatinHypercube`) or
        ``monte-carlo`` (independent uniform variates of :func:`numpy.random.default_rng`).
    seed : int
        Seed of the generator: the same seed gives the same samples, bit for bit.

    Returns
    -------
    list of Sample
    """
    d = len(parameters)
    rng = np.random.default_rng(seed)
    if d == 0:
        u = np.empty((n, 0))
    elif method == "lhs":
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=d, rng=rng).random(n)
    else:
        u = rng.random((n, d))
    # keep the normal's inverse CDF finite
    u = np.clip(u, 1e-12, 1.0 - 1e-12)
    columns = [p.transform(u[:, j]) for j, p in enumerate(parameters)]
    samples = []
    for i in range(n):
        values = {p.name: float(columns[j][i]) for j, p in enumerate(parameters)}
        samples.append(Sample(i, values, sample_key(i, values, seed)))
    return samples


# --------------------------------------------------------------------------- overrides

def sample_overrides(values: dict, events: list[dict]) -> list[str]:
    """``--set`` strings for sampled ``values``.

    Instance parameters become ``inst.var=value``; sampled event fields rewrite the whole
    ``events`` array (``events=[{...}, ...]``), the only way ``--set`` can change an event.

    Parameters
    ----------
    values : dict of str to float
        Parameter name (``inst.var`` or ``events[i].field``) → sampled value (SI units).
    events : list of dict
        The base scenario's ``events`` array (:attr:`Campaign.events`).

    Returns
    -------
    list of str
        The instance overrides in the order of ``values``, then the ``events`` override if
        an event field is sampled.
    """
    overrides, new_events = [], None
    for name, value in values.items():
        match = _EVENT_NAME.match(name)
        if match:
            if new_events is None:
                new_events = [dict(e) for e in events]
            new_events[int(match.group(1))][match.group(2)] = float(value)
        else:
            overrides.append(f"{name}={toml_literal(float(value))}")
    if new_events is not None:
        overrides.append(f"events={toml_literal(new_events)}")
    return overrides


# --------------------------------------------------------------------------- metrics

def disturbance_labels(events: list, stop_time: float = math.inf) -> list[str]:
    """Labels ``phi``, ``psi``, ``phi#2`` … of the disturbance steps that the tracking
    metrics report (``set`` events on ``plant.dist_tau_*``), in time order.

    Parameters
    ----------
    events : sequence of Event
        A resolved scenario's events (``quadcosim.orchestrator.structure.Event``).
    stop_time : float
        Events at or after it are not counted (s). The catalogue counts every step: the
        metrics of one after the run's end are reported unavailable.

    Returns
    -------
    list of str
        The axis of each step; its second and later steps get ``#2``, ``#3`` …
    """
    steps = sorted((e for e in events if e.action == "set" and e.variable[0] == "plant"
                    and e.variable[1] in CHANNEL_AXIS and e.time < stop_time),
                   key=lambda e: e.time)
    labels, seen = [], {}
    for e in steps:
        axis = CHANNEL_AXIS[e.variable[1]]
        seen[axis] = seen.get(axis, 0) + 1
        labels.append(axis if seen[axis] == 1 else f"{axis}#{seen[axis]}")
    return labels


def metric_catalogue(scenario) -> list[str]:
    """Every flattened metric name a run of ``scenario`` (a loaded Scenario) can give.

    Parameters
    ----------
    scenario : Scenario
        The base scenario; its moment-disturbance events add the ``disturbance.<label>.*``
        names (:func:`disturbance_labels`), also of a step after the run's end (whose
        metrics the run cannot measure: :func:`unavailable_metrics`).

    Returns
    -------
    list of str
        ``position.*``, ``attitude.*``, ``effort.*`` and ``disturbance.<label>.*`` names.
    """
    names = [f"position.{k}" for k in POSITION_KEYS]
    names += [f"attitude.{k}" for k in ATTITUDE_KEYS]
    names += [f"effort.{k}" for k in EFFORT_KEYS]
    for label in disturbance_labels(scenario.events):
        names += [f"disturbance.{label}.{k}" for k in DISTURBANCE_KEYS]
    return names


def default_metrics(scenario) -> list[str]:
    """The headline metrics: position RMSE and maximum, attitude peaks, settling, effort.

    Parameters
    ----------
    scenario : Scenario
        The base scenario; each of its moment-disturbance steps adds its peak (deg) and
        2 % settling time (s). A metric the runs cannot cover stays in the set and is
        reported unavailable (:func:`unavailable_metrics`).

    Returns
    -------
    list of str
        Flattened metric names, a subset of :func:`metric_catalogue`.
    """
    names = ["position.rmse_3d_m", "position.max_3d_m", "attitude.peak_error_deg"]
    for label in disturbance_labels(scenario.events):
        names += [f"disturbance.{label}.peak_deg", f"disturbance.{label}.settling_time_2pct_s"]
    names += [f"effort.{k}" for k in EFFORT_KEYS]
    return names


def flatten_metrics(metrics: dict) -> dict[str, float | None]:
    """``tracking_metrics`` output as flat ``group.key`` → float (see :func:`metric_catalogue`).

    Parameters
    ----------
    metrics : dict
        The dict of ``quadcosim.models.metrics.tracking_metrics``.

    Returns
    -------
    dict of str to float or None
        The numbers of the ``position``, ``attitude`` and ``effort`` groups, each
        disturbance response as ``disturbance.<label>.<key>``, and the derived
        ``attitude.peak_error_rad`` / ``_deg`` (the largest response peak). None: a metric
        the run does not cover (its window, or no measured response for the peak).
    """
    def number(value) -> bool:
        return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool))

    flat: dict[str, float | None] = {}
    for group in ("position", "attitude", "effort"):
        for key, value in metrics.get(group, {}).items():
            if number(value):
                flat[f"{group}.{key}"] = None if value is None else float(value)
    seen: dict[str, int] = {}
    peaks = []
    for response in metrics.get("disturbance_responses", []):
        axis = response["axis"]
        seen[axis] = seen.get(axis, 0) + 1
        label = axis if seen[axis] == 1 else f"{axis}#{seen[axis]}"
        for key in DISTURBANCE_KEYS:
            value = response[key]
            flat[f"disturbance.{label}.{key}"] = None if value is None else float(value)
        if response["peak_rad"] is not None:
            peaks.append(float(response["peak_rad"]))
    peak = max(peaks) if peaks else None
    flat["attitude.peak_error_rad"] = peak
    flat["attitude.peak_error_deg"] = None if peak is None else math.degrees(peak)
    return flat


def unavailable_metrics(scenario, events: list[dict] | None = None,
                        parameters: list[UncertainParameter] = ()) -> dict[str, str]:
    """The metrics no run of a campaign can measure, and why: their window lies outside
    the runs (docs/campaigns.md).

    Parameters
    ----------
    scenario : Scenario
        The base scenario (overrides applied): its start and stop time, its ``[metrics]``
        window and its moment-disturbance steps.
    events : list of dict, optional
        Its ``events`` array in file order (:attr:`Campaign.events`), needed to see which
        step times are sampled; default: the resolved events, none sampled.
    parameters : list of UncertainParameter
        The uncertain parameters: a step whose ``events[i].time`` is sampled is measurable
        when its range (uniform: [low, high]; normal: unbounded) meets the run.

    Returns
    -------
    dict of str to str
        Flattened metric name (of :func:`metric_catalogue`) → one sentence naming the
        run's end (or start) and the window it does not cover.
    """
    from quadcosim.models import metrics as batch
    from quadcosim.models.parameters import DisturbanceStep
    from quadcosim.paper.metrics import roles

    start, stop = scenario.start_time, scenario.time_at(scenario.n_steps)
    gaps: dict[str, str] = {}
    window = roles(scenario).window
    if batch.window_gap(start, stop, window):
        gaps.update(dict.fromkeys((f"position.{k}" for k in batch.POSITION_KEYS),
                                  batch.window_gap(start, stop, window)))
    if batch.settled_gap(start, stop):
        gaps["attitude.max_abs_error_after_2s_rad"] = batch.settled_gap(start, stop)
    if batch.tail_gap(start, stop):
        gaps.update(dict.fromkeys((f"attitude.{k}" for k in batch.STEADY_STATE_KEYS),
                                  batch.tail_gap(start, stop)))
    if events is None:
        events = [{"time": e.time, "variable": ".".join(e.variable), "action": e.action,
                   "value": e.value} for e in scenario.events]
    ranges = {}
    for p in parameters:
        match = _EVENT_NAME.match(p.name)
        if match and match.group(2) == "time":
            ranges[int(match.group(1))] = (p.low, p.high) if p.distribution == "uniform" \
                else (-math.inf, math.inf)
    steps = sorted(((float(e.get("time", 0.0)), i, e) for i, e in enumerate(events)
                    if e.get("action") == "set" and isinstance(e.get("variable"), str)
                    and e["variable"].partition(".")[0] == "plant"
                    and e["variable"].partition(".")[2] in CHANNEL_AXIS),
                   key=lambda item: item[0])
    seen: dict[str, int] = {}
    measurable = 0
    for time, index, e in steps:
        channel = e["variable"].partition(".")[2]
        axis = CHANNEL_AXIS[channel]
        seen[axis] = seen.get(axis, 0) + 1
        label = axis if seen[axis] == 1 else f"{axis}#{seen[axis]}"
        if index in ranges:
            low, high = ranges[index]
            gap = "" if high >= start and low < stop else \
                (f"the run [{start:g}, {stop:g}] s never holds the response to the {channel} "
                 f"step, whose time is sampled in [{low:g}, {high:g}] s")
        else:
            gap = batch.step_gap(start, stop, DisturbanceStep(time, channel, 0.0))
        if gap:
            gaps.update(dict.fromkeys((f"disturbance.{label}.{k}"
                                       for k in batch.RESPONSE_KEYS), gap))
        else:
            measurable += 1
    if not measurable:
        why = "no moment disturbance step (a set event on plant.dist_tau_*) is inside the " \
            f"run [{start:g}, {stop:g}] s" if steps else \
            "the scenario has no moment disturbance step (a set event on plant.dist_tau_*)"
        gaps.update({"attitude.peak_error_rad": why, "attitude.peak_error_deg": why})
    return gaps


# --------------------------------------------------------------------------- loading

def _number(value, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise UserError(f"{where}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise UserError(f"{where}: expected a number > 0, got {value!r}")
    return float(value)


def parse_distribution_option(text: str) -> tuple[str, dict]:
    """``NAME=KIND(key=value, ...)`` of ``--param`` → (name, spec table).

    Parameters
    ----------
    text : str
        The option's value, e.g. ``plant.Ixx=uniform(relative=0.2)``.

    Returns
    -------
    name : str
        The parameter name (``plant.Ixx``).
    spec : dict
        ``{"distribution": KIND, key: float, ...}``, as a campaign file's table; checked
        later by :func:`load_campaign`.

    Raises
    ------
    UserError
        The text is not of that form or a value is not a number.
    """
    name, sep, rest = text.partition("=")
    match = _CLI_DISTRIBUTION.match(rest) if sep else None
    if not name.strip() or match is None:
        raise UserError(f"--param {text!r}: expected NAME=KIND(key=value, ...), e.g. "
                        f"plant.Ixx=uniform(relative=0.2) or plant.m=normal(std=0.02)")
    spec: dict = {"distribution": match.group(1)}
    for item in filter(None, (s.strip() for s in match.group(2).split(","))):
        key, eq, value = item.partition("=")
        try:
            spec[key.strip()] = float(value) if eq else None
        except ValueError:
            raise UserError(f"--param {text!r}: {key.strip()}: expected a number, got "
                            f"{value.strip()!r}") from None
        if not eq:
            raise UserError(f"--param {text!r}: expected key=value, got {item!r}")
    return name.strip(), spec


def _nominal(name: str, scenario, events: list[dict], where: str) -> float:
    match = _EVENT_NAME.match(name)
    if match:
        index, fld = int(match.group(1)), match.group(2)
        if index >= len(events):
            raise UserError(f"{where}: the base scenario has {len(events)} events "
                            f"(events[0] … events[{len(events) - 1}])")
        if fld not in EVENT_FIELDS:
            raise UserError(f"{where}: unknown event field {fld!r} (expected one of: "
                            f"{', '.join(EVENT_FIELDS)})")
        return float(events[index].get(fld, 0.0))
    inst_name, dot, var_name = name.partition(".")
    if not dot or inst_name not in scenario.instances:
        raise UserError(f"{where}: unknown parameter {name!r}: expected instance.parameter "
                        f"(instances: {', '.join(scenario.instances)}) or events[i].time|value")
    inst = scenario.instances[inst_name]
    var = inst.variables.get(var_name)
    settable = [v.name for v in inst.variables.values() if v.type == "Real"
                and v.causality in ("parameter", "input") and v.variability != "constant"
                and (inst_name, v.name) not in scenario.connected_inputs]
    if var is None or var.name not in settable:
        raise UserError(f"{where}: {name!r} is not a Real parameter or unconnected input of "
                        f"{inst_name} (sampleable: {', '.join(settable)})")
    return float(inst.parameters.get(var_name, var.start))


def _parameter(name: str, spec, nominal: float, where: str) -> UncertainParameter:
    if not isinstance(spec, dict):
        raise UserError(f"{where}: expected a table with 'distribution' and its parameters")
    kind = spec.get("distribution")
    if not isinstance(kind, str) or kind not in DISTRIBUTIONS:
        raise UserError(f"{where}.distribution: expected one of {', '.join(DISTRIBUTIONS)}, "
                        f"got {kind!r}")
    unknown = sorted(set(spec) - {"distribution", *DISTRIBUTIONS[kind]})
    if unknown:
        raise UserError(f"{where}: unknown key {unknown[0]!r} for a {kind} distribution "
                        f"(expected: {', '.join(DISTRIBUTIONS[kind])})")
    if kind == "uniform":
        given = [k for k in ("relative", "delta") if k in spec]
        bounds = [k for k in ("low", "high") if k in spec]
        if len(given) + (1 if bounds else 0) != 1 or (bounds and len(bounds) != 2):
            raise UserError(f"{where}: a uniform distribution needs either low and high, or "
                            f"relative (nominal·(1 ± r)), or delta (nominal ± d)")
        if "relative" in spec:
            r = _number(spec["relative"], f"{where}.relative", positive=True)
            if nominal == 0:
                raise UserError(f"{where}.relative: the nominal value is 0; give low and high")
            low, high = sorted((nominal * (1 - r), nominal * (1 + r)))
        elif "delta" in spec:
            d = _number(spec["delta"], f"{where}.delta", positive=True)
            low, high = nominal - d, nominal + d
        else:
            low = _number(spec["low"], f"{where}.low")
            high = _number(spec["high"], f"{where}.high")
            if not low < high:
                raise UserError(f"{where}: expected low < high, got low = {low}, high = {high}")
        return UncertainParameter(name, kind, nominal, low=low, high=high)
    mean = _number(spec.get("mean", nominal), f"{where}.mean")
    if ("std" in spec) == ("relative_std" in spec):
        raise UserError(f"{where}: a normal distribution needs exactly one of std or "
                        f"relative_std")
    if "std" in spec:
        std = _number(spec["std"], f"{where}.std", positive=True)
    else:
        std = abs(mean) * _number(spec["relative_std"], f"{where}.relative_std", positive=True)
        if std == 0:
            raise UserError(f"{where}.relative_std: the mean is 0; give std")
    return UncertainParameter(name, kind, nominal, mean=mean, std=std)


def _merged_events(scenario_path: Path, overrides: list[str]) -> list[dict]:
    """The base scenario's ``events`` array (file order) after ``extends`` and ``--set``."""
    data = with_overrides(parse_toml(scenario_path), overrides).data
    return [dict(e) for e in data.get("events", [])]


def load_campaign(path: str | Path | None = None, *, scenario: str | Path | None = None,
                  parameters: dict | None = None, samples: int | None = None,
                  sampling: str | None = None, seed: int | None = None,
                  metrics: list[str] | None = None, overrides: list[str] | None = None,
                  name: str | None = None, fmus: str | None = None) -> Campaign:
    """Read and validate a campaign from a file and/or explicit values (which win).

    Parameters
    ----------
    path : str or Path, optional
        Campaign TOML file (docs/campaigns.md).
    scenario : str or Path, optional
        Base scenario file (relative to the working directory).
    parameters : dict, optional
        Name → distribution table, added to (and replacing) the file's.
    samples, sampling, seed, metrics, overrides, name
        As in the file; ``overrides`` are appended to the file's.
    fmus : str, optional
        The FMUs' flavour (``pythonfmu``, ``native``, ``native-fmi3``); default the file's
        ``fmus``, else the base scenario's, else ``pythonfmu``.

    Returns
    -------
    Campaign
        With the base scenario loaded (FMUs built when needed) and every name checked.

    Raises
    ------
    UserError
        One line naming the file (or ``command line``) and the field.
    """
    data: dict = {}
    source = "command line"
    base_dir = Path.cwd()
    if path is not None:
        path = Path(path)
        data, _ = read_toml_file(path, "campaign")
        source = str(path)
        base_dir = path.parent
    allowed = {"name", "description", "scenario", "overrides", "samples", "sampling", "seed",
               "metrics", "parameters", "trajectory_rate_hz", "out", "fmus"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise UserError(f"{source}: {unknown[0]}: unknown field (expected one of: "
                        f"{', '.join(sorted(allowed))})")

    if scenario is not None:
        scenario_path = Path(scenario)
    elif "scenario" in data:
        if not isinstance(data["scenario"], str):
            raise UserError(f"{source}: scenario: expected a file name (relative to the "
                            f"campaign file)")
        scenario_path = Path(os.path.normpath(base_dir / data["scenario"]))
    else:
        raise UserError(f"{source}: scenario: no base scenario (give 'scenario' in the "
                        f"campaign file or --scenario)")
    if not scenario_path.is_file():
        raise UserError(f"{source}: scenario: file not found: {scenario_path}")
    if scenario_path.suffix.lower() != ".toml":
        raise UserError(f"{source}: scenario: {scenario_path}: a campaign's base scenario must "
                        f"be a TOML scenario file (docs/scenarios.md)")

    file_overrides = data.get("overrides", [])
    if not isinstance(file_overrides, list) or not all(isinstance(o, str)
                                                       for o in file_overrides):
        raise UserError(f"{source}: overrides: expected an array of 'inst.var=value' strings")
    all_overrides = [*file_overrides, *(overrides or [])]

    n = samples if samples is not None else data.get("samples")
    if n is None:
        raise UserError(f"{source}: samples: the number of samples is missing")
    if isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= MAX_SAMPLES:
        raise UserError(f"{source}: samples: expected an integer from 1 to {MAX_SAMPLES}, "
                        f"got {n!r}")
    method = sampling if sampling is not None else data.get("sampling", "lhs")
    if method not in SAMPLING_METHODS:
        raise UserError(f"{source}: sampling: expected one of {', '.join(SAMPLING_METHODS)}, "
                        f"got {method!r}")
    the_seed = seed if seed is not None else data.get("seed", DEFAULT_SEED)
    if isinstance(the_seed, bool) or not isinstance(the_seed, int) or the_seed < 0:
        raise UserError(f"{source}: seed: expected an integer >= 0, got {the_seed!r}")
    rate = data.get("trajectory_rate_hz", DEFAULT_TRAJECTORY_RATE_HZ)
    rate = _number(rate, f"{source}: trajectory_rate_hz", positive=True)

    from quadcosim.paper.project import check_flavour, load

    flavour = check_flavour(fmus, "fmus") if fmus is not None else \
        check_flavour(data["fmus"], f"{source}: fmus") if "fmus" in data else None
    base = load(scenario_path, all_overrides, fmus=flavour)
    events = _merged_events(scenario_path, all_overrides)

    specs = data.get("parameters", {})
    if not isinstance(specs, dict):
        raise UserError(f"{source}: parameters: expected a table of name = {{distribution…}}, "
                        f"got {specs!r}")
    specs = dict(specs)
    specs.update(parameters or {})
    uncertain = []
    for pname, spec in specs.items():
        where = f"{source}: parameters.{pname}" if pname not in (parameters or {}) \
            else f"--param {pname}"
        nominal = _nominal(pname, base, events, where)
        uncertain.append(_parameter(pname, spec, nominal, where))
    if not uncertain:
        raise UserError(f"{source}: parameters: no uncertain parameter (add a "
                        f"[parameters.\"plant.Ixx\"] table or --param)")

    catalogue = metric_catalogue(base)
    requested = metrics if metrics else data.get("metrics")
    chosen = requested if requested is not None else default_metrics(base)
    if not isinstance(chosen, list) or not chosen:
        raise UserError(f"{source}: metrics: expected a non-empty array of metric names")
    gaps = unavailable_metrics(base, events, uncertain)
    for index, metric in enumerate(chosen):
        if metric not in catalogue:
            raise UserError(f"{source}: metrics[{index}]: unknown metric {metric!r} "
                            f"(available: {', '.join(catalogue)})")
        if requested is not None and metric in gaps:
            where = "--metric" if metrics else f"{source}: metrics[{index}]"
            raise UserError(f"{where}: {metric} is not measured by the runs of "
                            f"{scenario_path}: {gaps[metric]}")

    campaign_name = name or data.get("name") or (path.stem if path else scenario_path.stem)
    if not isinstance(campaign_name, str) or not re.match(r"^[A-Za-z0-9_.+-]+$",
                                                          campaign_name):
        raise UserError(f"{source}: name: expected letters, digits, _ . + -, got "
                        f"{campaign_name!r}")
    out = Path(data["out"]) if isinstance(data.get("out"), str) else None
    return Campaign(name=campaign_name, scenario_path=scenario_path, overrides=all_overrides,
                    parameters=uncertain, samples=n, sampling=method, seed=the_seed,
                    metrics=list(chosen), trajectory_rate_hz=rate, out=out, source=source,
                    scenario=base, events=events,
                    unavailable={m: gaps[m] for m in chosen if m in gaps}, fmus=flavour)

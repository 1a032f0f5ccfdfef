"""Generated bad input: every case ends in exit 0, 2 or 3 with at most three lines on stderr,
never a traceback, and never changes a complete earlier run.

Three families, each derandomized (hypothesis with a fixed seed, no example database), so
that CI tries the same cases every time:

- scenario files and ``--set`` values (:func:`scenario_cases`), mutated from the paper's
  loop cut to 0.04 s: wrong types, NaN and infinities, huge numbers, missing fields,
  unicode, deep nesting, ``extends`` chains, events, ``record``, ``[metrics]``, text damage;
- campaign files and ``quadcosim sweep`` options (:func:`campaign_cases`), run on one
  shared Dask cluster so that a valid case costs a second, not a cluster start;
- SSP archives (:func:`ssp_cases`): XML edits of the system structure and the parameter
  sets, and zip-level damage (truncation, bad CRC, lying or huge sizes, missing and escaping
  members, unsupported compression, encryption flags).

Every command runs in this process through ``quadcosim.cli.main`` (its stderr captured at
the file-descriptor level). Each test counts its cases and asserts the count, and reports
every failing case at once (no shrinking: the counts are what the tests promise).

Values that would make a *valid* run long are kept out of the generators (a run length and
a step always give either fewer than 10⁵ steps or an error), and so are the FMU parameters
whose huge values make the FMUs themselves run for hours (``internal_step`` below 10⁻⁵ s,
prediction horizons above 10): see docs/reliability.md, "Limits".
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import shutil
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from quadcosim.orchestrator.execution import STALE_FILES
from quadcosim.orchestrator.tables import read_table

from ..conftest import copy_archive
from .conftest import (
    SHORT_SCENARIO,
    EarlierResult,
    Outcome,
    Raw,
    Tally,
    cli,
    literal,
    problems,
    snapshot,
    toml_text,
    write_toml,
)

#: The numbers of cases each test must try (issue 14).
SCENARIO_CASES, CAMPAIGN_CASES, SSP_CASES = 1000, 300, 300


def generated(max_examples: int):
    """Derandomized hypothesis settings: only generation, no database, no deadline."""
    return settings(max_examples=max_examples, derandomize=True, database=None,
                    deadline=None, phases=[Phase.generate], print_blob=False,
                    suppress_health_check=list(HealthCheck))


# --------------------------------------------------------------------------- values

NASTY_STRINGS = ["", " ", "abc", "nan", "inf", "1e3", "0x10", "π", "日本語", "\u202e", "\u0000",
                 "\x7f", "a" * 5000, "../../etc/passwd", "/", ".", "QuadrotorPlant",
                 "plant.x", "plant", "mpc.U1 -> plant.U1", "->", "a -> b -> c", "\ud800x",
                 "emoji 🚁", "line\nbreak", "'quote\"", "\\", "$HOME", "%s%n"]


def deep_list(depth: int) -> Raw:
    return Raw("[" * depth + "1" + "]" * depth)


def deep_table(depth: int) -> Raw:
    return Raw("{x = " * depth + "1" + "}" * depth)


NASTY_VALUES = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308, -1e308, 5e-324, 1e12,
                1e-12, 1.5, 0, 1, -1, 2**31, 2**63 - 1, 2**64, 10**30, True, False, [], {},
                [1, 2], [math.nan], ["a"], {"a": 1}, {"fmu": "QuadrotorPlant"},
                deep_list(60), deep_table(60), deep_list(3000), deep_table(3000),
                list(range(2000)), {str(i): i for i in range(500)}]

weird_value = st.one_of(
    st.sampled_from(NASTY_VALUES),
    st.sampled_from(NASTY_STRINGS),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-2**70, max_value=2**70),
    st.text(max_size=20),
    st.lists(st.one_of(st.floats(), st.text(max_size=5), st.integers()), max_size=4),
    st.dictionaries(st.text(max_size=6), st.one_of(st.floats(), st.text(max_size=5)),
                    max_size=3),
)

# A run length (stop_time − start_time) from these and a base step from STEP_VALUES always
# give fewer than 10⁵ steps or an error (a step of 10⁻¹⁵ s makes ≥ 10¹² steps: refused).
STOP_VALUES = [0.04, 0.02, 0.03, 0.05, 0.041, 0.06, 1e12, 1e300, 0.0, -0.04, math.nan,
               math.inf, -math.inf, 5e-324, "0.04", True, [0.04], {"s": 1}]
START_VALUES = [0.0, 0, 0.02, 0.04, 0.05, 1e12, -1.0, math.nan, math.inf, "0", None]
STEP_VALUES = [0.001, 0.002, 0.0005, 0.004, 0.02, 0.04, 0.2, 0.003, 0.0, -0.001, 1e-15,
               1e-300, 5e-324, 1e300, math.nan, math.inf, -math.inf, "0.001", False, [0.001]]
#: FMU parameters that bound the FMUs' own work: kept to values that end quickly.
SAFE_PARAMETER_VALUES = {
    "internal_step": [0.001, 0.0005, 1e-4, 0.0, -1.0, math.nan, math.inf, 1e300, "x"],
    "N2_z": [3, 2, 1, 0, -1, 10, 1.5, "3", True, math.nan],
    "Nu_z": [3, 2, 1, 0, -1, 4, 1.5, "3", True],
    "N2_xy": [3, 2, 1, 0, -1, 10, 1.5, "3", math.inf],
    "Nu_xy": [3, 1, 0, -1, 4, 2.5],
}
TIME_FIELDS = {"stop_time": STOP_VALUES, "start_time": START_VALUES, "step": STEP_VALUES,
               "interval": STEP_VALUES, "sample_time": STEP_VALUES}

PARAMETER_NAMES = {
    "plant": ["m", "g", "l", "Ixx", "Iyy", "Izz", "x0", "z0", "psi0", "internal_step",
              "rotor_mode", "thrust_min", "thrust_max", "rotor_efficiency_1", "dist_fx",
              "dist_tau_phi", "U1", "x", "nope"],
    "mpc": ["sample_time", "N2_z", "Nu_z", "N2_xy", "Nu_xy", "Qz_1", "Rz", "Rxy_1", "m",
            "max_tilt", "constrained", "U1_min", "U1_max", "trajectory", "traj_radius",
            "traj_omega", "traj_yaw", "waypoints_file", "z", "U1"],
    "hinf": ["sample_time", "w1", "w2", "w3", "wu", "Ixx", "ref_filter_omega",
             "ref_filter_zeta", "phi_ref", "tau_phi"],
}
#: Where a scenario's ``out`` may point in these cases: inside the working folder only.
OUT_VALUES = ["results/x", "sub/run", "afile", "afile/x", "", ".", "π-dir", "sub", "a" * 300,
              "deep/" * 30 + "x", 5, True, ["x"]]
TRAJECTORIES = ["helix", "waypoints", "circle", "", "π", "HELIX"]
WAYPOINT_FILES = ["waypoints.csv", "garbage.csv", "missing.csv", "empty.csv", ".", "/",
                  "sub", "waypoints.csv\u0000", "huge-line.csv"]
FMU_SPECS = ["QuadrotorPlant", "ESSPCController", "HinfAttitudeController", "not-an-fmu.fmu",
             "no-description.fmu", "missing.fmu", "sub", "empty.fmu", "/", "", "π.fmu",
             "../short/short.toml", "QuadrotorPlant.fmu"]
EVENT_VARIABLES = ["plant.dist_tau_psi", "plant.dist_fx", "mpc.z", "plant.x", "plant.U1",
                   "mpc.U1", "hinf.w1", "plant.m", "nope.x", "plant", "plant.", "π.x",
                   "mpc.sample_time", "hinf.phi_ref"]
EVENT_ACTIONS = ["set", "bias", "ramp", "reset", "explode", "", None]


#: Values that a run accepts (or that make it diverge), by parameter name: most mutations
#: stay plausible, so that the cases reach the run and its failures, not only the checks.
PLAUSIBLE_PARAMETERS = {
    "m": [0.74, 0.5, 2.0, 1e-300, 1e-3], "g": [9.81, 0.0, -9.81, 1e6], "l": [0.21, 0.1],
    "Ixx": [0.004, 0.0048, 1e-9, 10.0], "Iyy": [0.004, 1e-9], "Izz": [0.0084, 1e-12],
    "x0": [0.0, 0.5, 1e6, -1e300], "z0": [0.5, 0.0, -1.0], "psi0": [0.5, 3.0, 1e3],
    "rotor_mode": [True, False], "thrust_min": [0.0, 1.0], "thrust_max": [4.0, 0.1, 1e300],
    "rotor_efficiency_1": [1.0, 0.5, 0.0], "dist_fx": [0.0, 1.0, 1e300],
    "dist_tau_phi": [0.0, 1.0, 1e200], "Qz_1": [1.0, 1e-6, 1e12], "Rz": [0.01, 1e-300, 0.0],
    "Rxy_1": [90.0, 1e-9], "max_tilt": [1.5, 0.1, 1.57079], "constrained": [True, False],
    "U1_min": [0.0, 5.0], "U1_max": [16.0, 1.0], "traj_radius": [0.5, 0.0, 1e6],
    "traj_omega": [0.5, 1e3], "traj_yaw": [1.047, -7.0], "w1": [0.05, 1e-9, 1e300],
    "w2": [0.5, 1e9], "w3": [5.0, 0.0], "wu": [0.7, 1e-12], "ref_filter_omega": [20.0, 1e5],
    "ref_filter_zeta": [1.0, 0.0, -1.0], "sample_time": [0.02, 0.001, 0.004, 0.2],
}


def plausible(path: tuple) -> st.SearchStrategy:
    """A valid or nearly valid value for ``path`` (the base value, its neighbours)."""
    last = path[-1] if path else None
    base = SHORT_SCENARIO
    for part in path:
        base = base[part] if isinstance(base, (dict, list)) and (
            part in base if isinstance(base, dict) else isinstance(part, int)
            and part < len(base)) else None
    pool = list(PLAUSIBLE_PARAMETERS.get(last, []))
    if isinstance(base, bool):
        pool += [base, not base]
    elif isinstance(base, (int, float)):
        pool += [base, base * 0.5, base * 2, base * 10, -base]
    elif base is not None:
        pool.append(base)
    return st.sampled_from(pool) if pool else weird_value


def values_for(path: tuple) -> st.SearchStrategy:
    """The values a mutation may put at ``path``: bounded ones where a value sets the
    amount of work, plausible ones twice as often as anything."""
    last = path[-1] if path else None
    if path[:1] == ("instances",) and last == "step":
        return st.sampled_from(STEP_VALUES)
    if last in TIME_FIELDS and (len(path) == 1 or last in ("interval", "sample_time")):
        return st.sampled_from(TIME_FIELDS[last])
    if last in SAFE_PARAMETER_VALUES:
        return st.sampled_from(SAFE_PARAMETER_VALUES[last])
    if path == ("out",):
        return st.sampled_from(OUT_VALUES)
    special = {"trajectory": TRAJECTORIES, "waypoints_file": WAYPOINT_FILES, "fmu": FMU_SPECS,
               "variable": EVENT_VARIABLES, "action": EVENT_ACTIONS}.get(last)
    if special is not None:
        return st.one_of(st.sampled_from(special), st.sampled_from(special), weird_value)
    if last == "time" and path[:1] == ("events",):
        return st.one_of(st.sampled_from([0.0, 0.01, 0.039, 0.04, 1e300, -1.0, math.nan]),
                         weird_value)
    return st.one_of(plausible(path), plausible(path), weird_value)


def paths_of(data, prefix: tuple = ()) -> list[tuple]:
    """Every table key and array index path of a scenario table."""
    found = []
    if isinstance(data, dict):
        for key, value in data.items():
            found.append((*prefix, key))
            found += paths_of(value, (*prefix, key))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            found.append((*prefix, index))
            found += paths_of(value, (*prefix, index))
    return found


# Fields the base scenario leaves out (defaults), so that mutations can add them.
OPTIONAL_PATHS = [("start_time",), ("description",), ("order",), ("out",), ("extends",),
                  ("record", "variables"), ("record", "format"), ("record", "plots"),
                  ("metrics", "enabled"), ("metrics", "plant"), ("metrics", "mpc"),
                  ("metrics", "hinf"), ("metrics", "tolerance"), ("metrics", "window"),
                  ("instances", "plant", "sampled_data"), ("instances", "plant", "parameters"),
                  ("events", 0, "label"), ("events", 0, "duration"), ("unknown_field",),
                  ("instances", "extra"), ("instances", "π"), ("record", "oops")]
OPTIONAL_PATHS += [("instances", inst, "parameters", name)
                   for inst, names in PARAMETER_NAMES.items() for name in names]
BASE_PATHS = paths_of(SHORT_SCENARIO) + OPTIONAL_PATHS


@st.composite
def mutation(draw):
    """One edit of a scenario table: ``(kind, path, value)``."""
    kind = draw(st.sampled_from(["set", "set", "set", "delete", "event", "record",
                                 "variables", "diverge", "valid-event"]))
    if kind == "diverge":  # a disturbance that drives the plant to infinity
        return ("append", ("events",), {
            "time": draw(st.sampled_from([0.0, 0.01, 0.03])),
            "variable": draw(st.sampled_from(["plant.dist_fx", "plant.dist_tau_phi",
                                              "plant.dist_fz", "mpc.z", "hinf.phi"])),
            "action": draw(st.sampled_from(["set", "bias"])),
            "value": draw(st.sampled_from([1e300, -1e308, 1e30, 1e154, 1e10]))})
    if kind == "valid-event":
        return ("append", ("events",), {
            "time": draw(st.sampled_from([0.0, 0.005, 0.02, 0.035, 0.04, 0.05])),
            "variable": draw(st.sampled_from(["plant.dist_tau_phi", "plant.dist_fy",
                                              "mpc.x", "hinf.w1", "plant.U1"])),
            "action": draw(st.sampled_from(["set", "bias", "reset"])),
            "value": draw(st.sampled_from([0.1, -0.5, 2.0]))})
    if kind == "event":
        event = {"time": draw(values_for(("events", 0, "time"))),
                 "variable": draw(values_for(("variable",))),
                 "action": draw(values_for(("action",)))}
        for key in ("value", "duration", "label", "extra"):
            if draw(st.booleans()):
                event[key] = draw(weird_value if key != "duration" else
                                  st.sampled_from([0.01, 0.0, -1.0, math.nan, 1e300, "x"]))
        return ("append", ("events",), event)
    if kind == "record":
        return ("set", ("record",), draw(st.fixed_dictionaries(
            {}, optional={"interval": st.sampled_from(STEP_VALUES),
                          "format": st.sampled_from(["csv", "parquet", "xlsx", "", 1]),
                          "plots": st.sampled_from([True, False, "yes"]),
                          "variables": st.lists(st.sampled_from(
                              ["plant.*", "plant.x", "mpc.U1", "plant.U1", "hinf.*", "*",
                               "nope.x", "plant.dist_fx", "mpc.nope", ""]), max_size=3)})))
    if kind == "variables":
        return ("set", ("record", "variables"), draw(st.lists(
            st.sampled_from(["plant.*", "plant.x", "mpc.z", "plant.U1", "x", "π.*", "hinf.*"]),
            min_size=0, max_size=4)))
    path = draw(st.sampled_from(BASE_PATHS))
    if kind == "delete":
        return ("delete", path, None)
    return ("set", path, draw(values_for(path)))


def apply(data: dict, edit) -> None:
    """Apply one mutation in place (a path through a non-table is replaced by tables).

    The value is copied: a drawn value may be an object of the strategies themselves (a
    table of SHORT_SCENARIO, a list of the value pools), and a later edit must not change
    it, or the next cases would be drawn from changed pools (hypothesis then reports an
    inconsistent data generation, and the cases of a test depend on the tests before it).
    """
    kind, path, value = edit
    value = copy.deepcopy(value)
    target = data
    for part in path[:-1]:
        if isinstance(target, list):
            if not isinstance(part, int) or not target:
                return
            target = target[min(part, len(target) - 1)]
            continue
        if not isinstance(target, dict):
            return
        nxt = target.get(part)
        if not isinstance(nxt, (dict, list)):
            nxt = target[part] = [{}] if isinstance(part, int) else {}
        target = nxt
    last = path[-1]
    if isinstance(target, list):
        if isinstance(last, int) and target:
            index = min(last, len(target) - 1)
            if kind == "delete":
                del target[index]
            else:
                target[index] = value
        return
    if not isinstance(target, dict):
        return
    if kind == "delete":
        target.pop(last, None)
    elif kind == "append":
        if not isinstance(target.get(last), list):
            target[last] = []
        target[last].append(value)
    else:
        target[last] = value


# --------------------------------------------------------------------------- scenario cases

@dataclass
class ScenarioCase:
    edits: list
    layout: str
    damage: tuple | None
    overrides: list[str]
    out: str
    options: list[str] = field(default_factory=list)


LAYOUTS = ["single"] * 8 + ["extends"] * 3 + ["chain"] * 2 + [
    "missing-parent", "circular", "self", "parent-is-folder", "parent-is-garbage",
    "extends-not-string"]
OUT_CHOICES = ["earlier"] * 6 + ["fresh"] * 3 + ["file", "under-file", "none", "dot-field"]
SET_NAMES = ["stop_time", "start_time", "step", "name", "algorithm", "out", "record",
             "events", "metrics", "instances", "connections", "order", "description",
             "extends", "plant.m", "plant.Ixx", "plant.x0", "plant.internal_step",
             "plant.rotor_mode", "plant.dist_fx", "plant.U1", "plant.x", "mpc.sample_time",
             "mpc.trajectory", "mpc.waypoints_file", "mpc.N2_z", "mpc.constrained",
             "hinf.w1", "hinf.sample_time", "nope.x", "plant.", ".m", "", "a.b.c", "π.x",
             "plant.π", "record.interval"]
SET_TEXTS = ["nan", "inf", "-inf", "1e400", "1e308", "-1e308", "0", "-1", "1e12",
             "2147483648", "9" * 40, "true", '"abc"', "abc", "[1,2]", "[", "{a=1}", "{", '""',
             '"\\u0000"', "'π'", '"日本"', "[[[[[[1]]]]]]", "{x={y={z=1}}}", "1.5", "0.04",
             "0.02", "0.001", "= =", "'", '"waypoints"', '"waypoints.csv"', "1_000", "0b101",
             "[" * 3000 + "]" * 3000, "{a=" * 3000 + "1" + "}" * 3000]


def set_value_text(name: str) -> st.SearchStrategy:
    """``--set`` value texts; bounded ones for the fields that set the amount of work."""
    last = name.rpartition(".")[2]
    from quadcosim.orchestrator.parse import toml_literal

    if name == "out":
        pool = OUT_VALUES
    elif last in TIME_FIELDS:
        pool = TIME_FIELDS[last]
    elif last in SAFE_PARAMETER_VALUES:
        pool = SAFE_PARAMETER_VALUES[last]
    else:
        likely = [toml_literal(v) for v in PLAUSIBLE_PARAMETERS.get(last, [])]
        return st.one_of(*[st.sampled_from(likely)] * (3 if likely else 0),
                         st.sampled_from(SET_TEXTS), st.text(max_size=12),
                         weird_value.map(lambda v: literal(v) if len(str(v)) < 300 else "[]"))
    return st.sampled_from([toml_literal(v) if v is not None else "" for v in pool]
                           + ["abc", "", "[0.04]"])





@st.composite
def set_override(draw) -> str:
    name = draw(st.one_of(st.sampled_from(SET_NAMES), st.sampled_from(SET_NAMES),
                          st.text(max_size=8)))
    if draw(st.sampled_from([False] * 9 + [True])):
        return name  # no '='
    return f"{name}={draw(set_value_text(name))}"


@st.composite
def scenario_cases(draw) -> ScenarioCase:
    if draw(st.sampled_from([True] + [False] * 49)):
        # a valid scenario whose event drives the plant to infinity: the run fails in the
        # loop (exit 3), which the mutations below reach only now and then
        return ScenarioCase([("append", ("events",), {
            "time": 0.01, "variable": "plant.dist_tau_phi", "action": "set", "value": 1e300})],
            "single", None, [], draw(st.sampled_from(["earlier", "fresh"])), ["--no-plots"])
    edits = draw(st.lists(mutation(), min_size=0, max_size=draw(st.sampled_from([1, 1, 2, 4]))))
    damage = draw(st.one_of(
        st.none(), st.none(), st.none(), st.none(),
        st.tuples(st.sampled_from(["truncate", "insert", "duplicate", "bom", "latin1",
                                   "crlf", "nul"]),
                  st.floats(0, 1), st.binary(min_size=1, max_size=6))))
    overrides = draw(st.lists(set_override(), max_size=draw(st.sampled_from([0, 0, 1, 3]))))
    options = []
    if draw(st.sampled_from([False] * 9 + [True])):
        options += ["--algorithm", draw(st.sampled_from(["jacobi", "gauss-seidel", "x", ""]))]
    if draw(st.sampled_from([True] * 39 + [False])):  # the figures cost ~1 s a run
        options.append("--no-plots")
    return ScenarioCase(edits, draw(st.sampled_from(LAYOUTS)), damage, overrides,
                        draw(st.sampled_from(OUT_CHOICES)), options)


def damaged(text: str, damage) -> bytes:
    data = text.encode("utf-8", "surrogatepass")
    if damage is None:
        return data
    kind, where, extra = damage
    at = int(where * len(data))
    if kind == "truncate":
        return data[:at]
    if kind == "insert":
        return data[:at] + extra + data[at:]
    if kind == "duplicate":
        lines = data.splitlines(keepends=True)
        return data + lines[min(int(where * len(lines)), len(lines) - 1)] if lines else data
    if kind == "bom":
        return b"\xef\xbb\xbf" + data
    if kind == "latin1":
        return data + "\n# caf\xe9\n".encode("latin-1")
    if kind == "crlf":
        return data.replace(b"\n", b"\r\n")
    return data[:at] + b"\x00" + data[at:]


@pytest.fixture
def workdir(tmp_path, monkeypatch, short_dir) -> Path:
    """The working folder of the generated cases, with the files mutations point at."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    (work / "not-an-fmu.fmu").write_text("this is not an FMU\n")
    (work / "empty.fmu").write_bytes(b"")
    with zipfile.ZipFile(work / "no-description.fmu", "w") as z:
        z.writestr("readme.txt", "a zip without modelDescription.xml")
    (work / "sub").mkdir()
    (work / "afile").write_text("a file where a folder is expected\n")
    (work / "waypoints.csv").write_text("t,x,y,z\n0,0,0,0.5\n0.02,0.01,0,0.6\n1,0.1,0,1\n")
    (work / "garbage.csv").write_bytes(b"\xff\xfe not,a\ntable,\x00\n")
    (work / "empty.csv").write_text("")
    (work / "huge-line.csv").write_text("t,x,y,z\n" + "1," * 200000 + "\n")
    (work / "garbage.toml").write_bytes(b"\x00\x01\x02 [[[")
    (work / "base.toml").write_text(toml_text(SHORT_SCENARIO))
    return work


def write_case(work: Path, number: int, case: ScenarioCase) -> Path:
    """The case's scenario file (and its parents) in a folder of its own."""
    folder = work / f"case-{number}"
    folder.mkdir()
    data = copy.deepcopy(SHORT_SCENARIO)
    for edit in case.edits:
        apply(data, edit)
    if case.layout != "single":
        data.pop("extends", None)
    if case.out == "dot-field":
        data["out"] = f"field-{number}"
    if case.layout == "extends":
        data = {"extends": "../base.toml", **data}
    elif case.layout == "chain":
        write_toml(folder / "middle.toml", {"extends": "../base.toml",
                                            "description": "a middle link"})
        data = {"extends": "middle.toml", **data}
    elif case.layout == "missing-parent":
        data = {"extends": "nope.toml", **data}
    elif case.layout == "circular":
        write_toml(folder / "other.toml", {"extends": "scenario.toml"})
        data = {"extends": "other.toml", **data}
    elif case.layout == "self":
        data = {"extends": "scenario.toml", **data}
    elif case.layout == "parent-is-folder":
        data = {"extends": "../sub", **data}
    elif case.layout == "parent-is-garbage":
        data = {"extends": "../garbage.toml", **data}
    elif case.layout == "extends-not-string":
        data = {"extends": 5, **data}
    # FMU files and data files named relative to the scenario: the mutations name them
    # relative to the working folder, so the case folder links them.
    for name in ("not-an-fmu.fmu", "empty.fmu", "no-description.fmu", "waypoints.csv",
                 "garbage.csv", "empty.csv", "huge-line.csv"):
        (folder / name).symlink_to(work / name)
    path = folder / "scenario.toml"
    path.write_bytes(damaged(toml_text(data), case.damage))
    return path


def test_generated_scenarios(workdir, capfd):
    """≥ 1,000 mutated scenario files and --set values (exit 0/2/3, ≤ 3 lines, earlier
    results intact)."""
    from quadcosim.orchestrator import slave

    earlier = workdir / "earlier"
    first = cli(["run", workdir / "base.toml", "--out", earlier, "--no-plots"], capfd)
    assert first.code == 0, first.stderr
    result = EarlierResult(earlier)
    assert set(result.reference) == {"results.csv", "summary.json"}
    tally = Tally("scenario cases")
    numbers = itertools.count()

    @generated(max_examples=SCENARIO_CASES)
    @given(case=scenario_cases())
    def check(case: ScenarioCase):
        number = next(numbers)
        path = write_case(workdir, number, case)
        argv = ["run", path]
        for item in case.overrides:
            argv += ["--set", item]
        out = {"earlier": earlier, "fresh": workdir / f"fresh-{number}",
               "file": workdir / "afile", "under-file": workdir / "afile" / "run",
               "none": None, "dot-field": None}[case.out]
        if out is not None:
            argv += ["--out", out]
        before = snapshot(earlier)
        outcome = cli(argv + case.options + ["--no-progress"], capfd)
        found = run_problems(outcome, out, result, before)
        if slave.FATAL_IN_PROCESS:
            found.append("an FMU returned fmi2Fatal: the in-process cases cannot go on")
        tally.add(outcome, found, case,
                  f"exit {outcome.code}{'' if '--no-plots' in case.options else ' plots'}")
        if slave.FATAL_IN_PROCESS:
            raise AssertionError(tally.failures[-1])
        if outcome.seconds > 5:
            print(f"slow case ({outcome.seconds:.1f} s): {case}")
        shutil.rmtree(workdir / f"fresh-{number}", ignore_errors=True)

    check()
    tally.check(SCENARIO_CASES)
    assert [p.name for p in workdir.parent.iterdir()] == ["work"]  # nothing outside


def run_problems(outcome: Outcome, out: Path | None, result: EarlierResult,
                 before: dict[str, str]) -> list[str]:
    """What is wrong after a ``quadcosim run`` case whose output folder was ``out`` (None:
    the scenario's own); ``result``: the complete earlier run, ``before``: its folder's
    snapshot just before the case."""
    found = problems(outcome)
    if out == result.folder and outcome.code == 0:
        found += completed_run_problems(result.folder)
        result.accept()
    else:  # untouched; exactly so when the case did not reach its run or ran elsewhere
        found += result.check(before if outcome.code == 2 or out != result.folder else None)
    if out is not None and outcome.code == 3:
        found += partial_run_problems(out)
    return found


def completed_run_problems(folder: Path) -> list[str]:
    """A run that says it completed into ``folder``: its table and summary agree."""
    found = []
    summary = json.loads((folder / "summary.json").read_text())
    if summary.get("status") != "complete":
        found.append(f"summary.json status {summary.get('status')!r}")
    if any((folder / name).exists() for name in STALE_FILES):
        found.append("partial files left beside a complete run")
    table = folder / next((f for f in summary.get("files", []) if f.startswith("results.")),
                          "results.csv")
    time, _ = read_table(table)
    if time.size != summary["run"]["rows"] or not (time[1:] > time[:-1]).all():
        found.append(f"{table.name}: {time.size} rows, not increasing or not the summary's "
                     f"{summary['run']['rows']}")
    return found


def partial_run_problems(folder: Path) -> list[str]:
    """A failed run's partial files, when it left any: readable, and marked incomplete."""
    found = []
    summary_path = Path(folder) / "summary.partial.json"
    if summary_path.is_file():
        summary = json.loads(summary_path.read_text())
        if summary.get("status") != "incomplete" or not summary.get("error"):
            found.append(f"summary.partial.json: status {summary.get('status')!r}")
    for name in ("results.csv.partial", "results.parquet.partial"):
        if (Path(folder) / name).is_file():
            time, _ = read_table(Path(folder) / name)
            if not (time[1:] > time[:-1]).all():
                found.append(f"{name}: time not increasing")
    return found


# --------------------------------------------------------------------------- campaign cases

BASE_CAMPAIGN = {
    "name": "gen", "scenario": "base.toml", "samples": 2, "seed": 1, "sampling": "lhs",
    "metrics": ["position.rmse_3d_m", "position.max_3d_m"],
    "parameters": {"plant.Ixx": {"distribution": "uniform", "relative": 0.2}},
}
#: Sample counts: a valid one is small (a case runs in about a second on the shared cluster).
SAMPLE_COUNTS = [1, 2, 3, 0, -1, 10**6 + 1, 10**12, 2**70, 1.5, "3", True, math.nan, [2]]
SEEDS = [0, 1, 7, 2**32, 2**63, 2**70, -1, 1.5, "x", True]
SAMPLEABLE = ["plant.Ixx", "plant.Izz", "plant.m", "plant.x0", "plant.dist_fx", "mpc.Qz_1",
              "hinf.w1", "events[0].time", "events[1].value", "events[2].duration",
              "events[9].time", "events[0].label", "plant.U1", "plant.rotor_mode",
              "mpc.trajectory", "nope.x", "plant", "π.x", "", "mpc.N2_z"]
DISTRIBUTION_NUMBERS = [0.2, 0.01, 0.0, -1.0, math.nan, math.inf, 1e300, "x", True, [1]]


@st.composite
def distribution(draw):
    kind = draw(st.sampled_from(["uniform", "uniform", "normal", "gamma", "", 3]))
    keys = draw(st.sampled_from([["relative"], ["delta"], ["low", "high"], ["std"],
                                 ["relative_std"], ["mean", "std"], [], ["relative", "low"],
                                 ["oops"]]))
    spec = {"distribution": kind}
    for key in keys:
        spec[key] = draw(st.sampled_from(DISTRIBUTION_NUMBERS))
    if keys == ["low", "high"] and draw(st.booleans()):
        spec.update(low=0.003, high=0.005)
    return spec


def campaign_values_for(path: tuple) -> st.SearchStrategy:
    """Values for a campaign field: valid ones twice as often as the others."""
    last = path[-1] if path else None
    pools = {"samples": ([1, 2, 3], SAMPLE_COUNTS), "seed": ([0, 7, 2**32], SEEDS),
             "sampling": (["lhs", "monte-carlo"], ["sobol", "", 1]),
             "scenario": (["base.toml"], ["missing.toml", "sub", "garbage.toml", "afile", "",
                                          5, "not-an-fmu.fmu"]),
             "trajectory_rate_hz": ([10.0, 1.0, 1e3, 1e-300],
                                    [0.0, -1.0, math.nan, math.inf, 1e300, "x"]),
             "out": (["results/x", "sub/c"], OUT_VALUES),
             "name": (["gen", "ok-name_2"], ["π", "a/b", "", "x" * 300, 5])}
    if last in pools and len(path) == 1:
        valid, other = pools[last]
        return st.one_of(st.sampled_from(valid), st.sampled_from(valid),
                         st.sampled_from(other))
    if path == ("metrics",):
        return st.one_of(st.lists(st.sampled_from(
            ["position.rmse_3d_m", "attitude.peak_error_deg", "effort.integral_U1_squared_N2s",
             "disturbance.psi.peak_deg", "rmse", "", "position.max_3d_m"]), max_size=3),
            weird_value)
    if path == ("parameters",):
        return st.one_of(st.dictionaries(st.sampled_from(SAMPLEABLE), distribution(),
                                         max_size=3), weird_value)
    if path[:1] == ("parameters",):
        return st.one_of(distribution(), distribution(), weird_value)
    if path == ("overrides",):
        return st.one_of(st.lists(set_override(), max_size=2), weird_value)
    return st.one_of(plausible(path), weird_value)


CAMPAIGN_PATHS = paths_of(BASE_CAMPAIGN) + [
    ("overrides",), ("trajectory_rate_hz",), ("out",), ("description",), ("unknown",),
    ("parameters", "plant.m"), ("parameters", "events[0].time"), ("parameters", "nope")]


@st.composite
def campaign_mutation(draw):
    path = draw(st.sampled_from(CAMPAIGN_PATHS))
    if draw(st.sampled_from([False] * 4 + [True])):
        return ("delete", path, None)
    return ("set", path, draw(campaign_values_for(path)))


#: What is in the output folder before a case: a finished campaign, nothing, or a table that
#: is not one (``--resume`` must refuse it in one line).
TABLES = {
    "random-bytes": b"\x00\xff\xfe garbage \x01\n\x02",
    "foreign-csv": b"a,b,c\n1,2,3\n",
    "header-only": None,  # filled in with the campaign's own header
    "wrong-columns": b"sample,key,seed,status,reason,wall_time_s,worker,x\n0,k,1,ok,,1,w,2\n",
    "bad-integer": b"sample,key,seed,status,reason,wall_time_s,worker\nzero,k,1,ok,,1,w\n",
    "huge-field": b"sample,key,seed,status,reason,wall_time_s,worker\n0,"
                  + b"k" * 200000 + b",1,ok,,1,w\n",
    "torn-row": b"sample,key,seed,status,reason,wall_time_s,worker\n0,abc,1,o",
    "unterminated-quote": b'sample,key,seed,status,reason,wall_time_s,worker\n0,"k,1\n',
    "bom": b"\xef\xbb\xbfsample,key,seed,status,reason,wall_time_s,worker\n",
    "empty": b"",
    "folder": None,  # samples.csv is a folder
    "latin1": "sample,key,seed,status,reason,wall_time_s,worker\n0,k,1,ok,caf\xe9,1,w\n"
              .encode("latin-1"),
}


@dataclass
class CampaignCase:
    edits: list
    options: list[str]
    out: str
    table: str | None
    scheduler: str


SCHEDULERS = ["shared"] * 24 + ["tcp://127.0.0.1:1", "silent", "junk"] * 2 + [
    "embedded", "http://127.0.0.1:8786", "tcp://127.0.0.1:1",
                                "tls://127.0.0.1:1", "garbage", "tcp://[::1", "tcp://h:99999",
                                "tcp://", "udp://127.0.0.1:8786", "tcp://10.255.255.1:8786"]


#: sweep options: (option, valid values, other values)
SWEEP_OPTIONS = [
    ("--samples", ["1", "2"], ["0", "-3", "x", "1000001"]),
    ("--seed", ["3", "0"], ["-1", "x", str(2**70)]),
    ("--sampling", ["lhs", "monte-carlo"], ["sobol"]),
    ("--metric", ["position.rmse_3d_m", "effort.integral_U1_squared_N2s"], ["nope", ""]),
    ("--param", ["plant.Izz=uniform(relative=0.1)", "plant.m=normal(std=0.01)",
                 "events[0].time=uniform(low=0,high=0.03)"],
     ["plant.Ixx=uniform(low=nan,high=1)", "x", "plant.Ixx=", "=uniform()",
      "plant.Ixx=uniform(relative)", "plant.Ixx=uniform(relative=1e400)"]),
    ("--allowed-failures", ["0", "1"], ["-1", "x"]),
    ("--connect-timeout", ["5"], ["0", "-1", "nan", "inf", "1e9"]),
    ("--workers", [], ["1", "0", "-1"]),  # with --scheduler, any --workers is refused
    ("--tls-ca-file", [], ["missing.pem", "afile"]),
]


@st.composite
def campaign_cases(draw) -> CampaignCase:
    edits = draw(st.lists(campaign_mutation(), max_size=draw(st.sampled_from([0, 0, 1, 1, 2]))))
    options: list[str] = []
    for option, valid, other in SWEEP_OPTIONS:
        if draw(st.sampled_from([False] * 9 + [True])):
            options += [option, draw(st.sampled_from(valid * 2 + other))]
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 2]))):
        options += ["--set", draw(set_override())]
    out = draw(st.sampled_from(["earlier"] * 3 + ["fresh"] * 5 + ["file", "under-file",
                                                                   "none"]))
    flags = draw(st.sampled_from(
        [[]] * 6 + [["--resume"]] * (3 if out == "earlier" else 1)
        + [["--force"]] * (2 if out == "earlier" else 1)
        + [["--resume", "--retry-failed"], ["--retry-failed"], ["--resume", "--force"]]))
    options += flags
    table = draw(st.sampled_from([None] * 4 + sorted(TABLES)))
    if draw(st.sampled_from([True] * 29 + [False])):
        options.append("--no-plots")
    if draw(st.sampled_from([True] * 39 + [False])):
        options = ["--from-file", *options]  # the campaign file (else command line only)
    return CampaignCase(edits, options, out, table, draw(st.sampled_from(SCHEDULERS)))


@pytest.fixture(scope="module")
def impostors():
    """Two TCP servers that are not dask schedulers: one accepts and never answers, one
    answers with bytes that are not dask's protocol (an HTTP server, say)."""
    import socket
    import threading

    servers, stop = [], threading.Event()

    def serve(listener: socket.socket, reply: bytes) -> None:
        listener.settimeout(0.2)
        held = []
        while not stop.is_set():
            try:
                conn, _ = listener.accept()
            except OSError:
                continue
            if reply:
                conn.sendall(reply)
            held.append(conn)
        for conn in held:
            conn.close()

    addresses = {}
    for name, reply in (("silent", b""), ("junk", b"HTTP/1.0 400 Bad Request\r\n\r\n" * 4)):
        listener = socket.create_server(("127.0.0.1", 0))
        servers.append(threading.Thread(target=serve, args=(listener, reply), daemon=True))
        servers[-1].start()
        addresses[name] = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    yield addresses
    stop.set()
    for thread in servers:
        thread.join()


@pytest.fixture(scope="module")
def shared_scheduler():
    """One Dask cluster for every campaign case (a case connects as ``--scheduler``)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None, host="127.0.0.1") as cluster:
        yield cluster.scheduler_address


def test_generated_campaigns(workdir, capfd, shared_scheduler, impostors):
    """≥ 300 mutated campaign files and sweep options (exit 0/2/3, ≤ 3 lines, earlier
    campaign intact)."""
    from quadcosim.campaigns.files import read_samples

    earlier = workdir / "earlier"
    write_toml(workdir / "campaign.toml", BASE_CAMPAIGN)
    first = cli(["sweep", workdir / "campaign.toml", "--out", earlier, "--scheduler",
                 shared_scheduler, "--no-plots", "--no-progress"], capfd)
    assert first.code == 0, first.stderr
    result = EarlierResult(earlier)
    assert {"samples.csv", "campaign.json"} <= set(result.reference)
    header = (earlier / "samples.csv").read_bytes().split(b"\n", 1)[0] + b"\n"
    tally = Tally("campaign cases")
    numbers = itertools.count()

    @generated(max_examples=CAMPAIGN_CASES)
    @given(case=campaign_cases())
    def check(case: CampaignCase):
        number = next(numbers)
        folder = workdir / f"campaign-{number}"
        folder.mkdir()
        data = copy.deepcopy(BASE_CAMPAIGN)
        for edit in case.edits:
            apply(data, edit)
        if isinstance(data.get("scenario"), str):
            data["scenario"] = f"../{data['scenario']}"
        write_toml(folder / "campaign.toml", data)
        out = {"earlier": earlier, "fresh": workdir / f"fresh-{number}",
               "file": workdir / "afile", "under-file": workdir / "afile" / "c",
               "none": None}[case.out]
        if case.table is not None and case.out == "fresh":
            out.mkdir(parents=True, exist_ok=True)
            if case.table == "folder":
                (out / "samples.csv").mkdir()
            else:
                (out / "samples.csv").write_bytes(TABLES[case.table] or header)
        options = list(case.options)
        argv = ["sweep"]
        if options[:1] == ["--from-file"]:
            argv.append(folder / "campaign.toml")
            options = options[1:]
        else:
            argv += ["--scenario", workdir / "base.toml"]
        argv += options
        if out is not None:
            argv += ["--out", out]
        if case.scheduler == "shared":
            argv += ["--scheduler", shared_scheduler]
        elif case.scheduler != "embedded":
            argv += ["--scheduler", impostors.get(case.scheduler, case.scheduler)]
            if "--connect-timeout" not in options:
                argv += ["--connect-timeout", "0.5"]
        before = snapshot(earlier)
        outcome = cli(argv + ["--no-progress"], capfd)
        found = problems(outcome)
        if outcome.code == 0 and out is not None:
            columns, rows = read_samples(out / "samples.csv")
            indices = sorted(r["sample"] for r in rows)
            if indices != list(range(len(indices))) or not indices:
                found.append(f"samples.csv holds samples {indices}, not each once")
            if out == earlier:
                result.accept()
        else:
            found += result.check(before if outcome.code == 2 or out != earlier else None)
        tally.add(outcome, found, case)
        if outcome.seconds > 10:
            print(f"slow campaign case ({outcome.seconds:.1f} s): {case}")
        shutil.rmtree(workdir / f"fresh-{number}", ignore_errors=True)

    check()
    tally.check(CAMPAIGN_CASES)


# --------------------------------------------------------------------------- SSP cases

SSD = "SystemStructure.ssd"
ATTRIBUTE_VALUES = ["NaN", "INF", "-INF", "nan", "1e12", "1e400", "-1", "0", "", "abc", "0.04",
                    "0.02", "0.001", "5e-324", "π", "../evil.fmu", "/abs/x.fmu",
                    "http://example.invalid/x.fmu", "resources/missing.fmu",
                    "resources/QuadrotorPlant.fmu", "resources/mpc.ssv", "resources/%2e%2e/x",
                    "file:///etc/passwd", "input", "output", "parameter", "true", "1", "csv",
                    "parquet", "xlsx", "set", "ramp", "bias", "plant.dist_fx", "nope.x",
                    "plant", "a" * 5000, "2", "application/x-ssp-parameter-set", "x.y.z",
                    "1e300", "-1e300", "1e-300", "1e154"]
#: Attributes worth aiming at (besides any attribute of any element).
ATTRIBUTES = ["stopTime", "startTime", "baseStep", "step", "ratio", "sampledData", "source",
              "name", "kind", "type", "time", "variable", "action", "value", "duration",
              "interval", "format", "plots", "out", "version", "algorithm", "order",
              "startElement", "startConnector", "endElement", "endConnector", "prefix",
              "sourceBase"]
METRICS_TEXTS = ['{"window": [0.0, 0.04]}', '{"window": [0.04, 0.0]}', "{not json",
                 '{"window": [NaN, 1]}', "[" * 5000 + "]" * 5000, '{"x": 1e999}',
                 '{"enabled": false}', '"text"', '{"plant": 5}', "null"]
ZIP_DAMAGE = ["drop-ssd", "drop-ssv", "drop-fmu", "escaping-member", "duplicate-member",
              "truncate", "bad-crc", "huge-declared", "lying-size", "unknown-method",
              "encrypted", "fmu-garbage", "fmu-empty", "fmu-no-description", "fmu-truncated",
              "not-a-zip", "empty-file", "huge-ssd"]


@st.composite
def xml_edit(draw):
    """One edit of an XML member: (member, kind, target index, name, value)."""
    member = draw(st.sampled_from([SSD] * 4 + ["resources/mpc.ssv", "resources/hinf.ssv"]))
    kind = draw(st.sampled_from(["attribute"] * 4 + ["delete", "duplicate", "unknown-child",
                                                     "out", "metrics", "truncate",
                                                     "entities", "garbage-bytes"]
                                + ["diverge"] * 2))
    return (member, kind, draw(st.integers(0, 10**6)),
            draw(st.one_of(st.sampled_from(ATTRIBUTES), st.text(min_size=1, max_size=5,
                           alphabet="abcxyz"))),
            draw(st.one_of(st.sampled_from(ATTRIBUTE_VALUES), st.text(max_size=10))))


@dataclass
class SspCase:
    edits: list
    damage: tuple | None
    out: str
    options: list[str]


@st.composite
def ssp_cases(draw) -> SspCase:
    out = draw(st.sampled_from(["earlier"] * 3 + ["fresh"] * 2 + ["none"] * 2))
    if draw(st.sampled_from([True] + [False] * 19)):
        # an archive that is valid but drives the plant to infinity: the run fails in the
        # loop (exit 3); among the mutations below that is rare (a diverging event alone)
        return SspCase([(SSD, "diverge-surely", 0, "time", "0.01")], None, out, ["--no-plots"])
    edits = draw(st.lists(xml_edit(), max_size=draw(st.sampled_from([0, 0, 1, 1, 2, 3]))))
    damage = draw(st.sampled_from([None] * 24 + ZIP_DAMAGE))
    damage = None if damage is None else (damage, draw(st.integers(0, 10**6)))
    options = []
    for _ in range(draw(st.sampled_from([0, 0, 0, 1]))):
        options += ["--set", draw(set_override())]
    if draw(st.sampled_from([True] * 29 + [False])):
        options.append("--no-plots")
    if draw(st.sampled_from([False] * 9 + [True])):
        options = ["--export", *options]  # re-export the archive instead of running it
    return SspCase(edits, damage, out, options)


def _seeded(seed: int):
    import random

    return random.Random(seed)


def edited_xml(data: bytes, kind: str, seed: int, name: str, value: str, outside: Path,
               ) -> bytes:
    """An XML member with one edit (lxml, or its text for damage lxml cannot express)."""
    from lxml import etree

    rng = _seeded(seed)
    if kind == "truncate":
        return data[:rng.randrange(len(data))]
    if kind == "garbage-bytes":
        at = rng.randrange(len(data))
        return data[:at] + bytes(rng.randrange(256) for _ in range(8)) + data[at:]
    if kind == "entities":  # billion laughs, an external entity: neither may be resolved
        head, _, body = data.partition(b"?>")
        lol = "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10 if i else "lol"}">'
                      for i in range(9))
        root = body.split(b"<", 2)[1].split()[0].decode()
        doctype = (f'<!DOCTYPE {root} [{lol}<!ENTITY ext SYSTEM "file:///etc/passwd">]>')
        body = body.replace(b'version="1.0"', b'version="1.0" note="&l8;&ext;"', 1)
        return head + b"?>" + doctype.encode() + body
    try:  # an earlier edit may have left text that is no XML: that damage stays
        root = etree.fromstring(data, etree.XMLParser(resolve_entities=False))
    except etree.XMLSyntaxError:
        return data
    elements = list(root.iter())
    target = elements[seed % len(elements)]
    if kind == "attribute":
        attribute = name if rng.random() < 0.7 else (list(target.attrib) or [name])[
            rng.randrange(max(1, len(target.attrib)))]
        try:
            target.set(attribute, value)
        except ValueError:  # a value XML cannot hold (control characters)
            target.set(attribute, "x")
    elif kind == "delete" and target is not root:
        target.getparent().remove(target)
    elif kind == "duplicate" and target is not root:
        target.addnext(copy.deepcopy(target))
    elif kind == "unknown-child":
        etree.SubElement(target, f"{{{target.nsmap.get(target.prefix, '')}}}Unknown"
                         if target.prefix else "Unknown", attrib={"a": "1"})
    elif kind == "out":
        scenario = next((e for e in elements if e.tag.endswith("}Scenario")), None)
        if scenario is not None:
            scenario.set("out", rng.choice([str(outside), "../outside", "~/outside",
                                            "sub/ok", "", "/", "../../.."]))
    elif kind in ("diverge", "diverge-surely"):  # an event that drives the plant to infinity
        event = next((e for e in elements if e.tag.endswith("}Event")), None)
        if event is not None:
            surely = kind == "diverge-surely"  # a moment of 1e300 N·m: non-finite at once
            event.attrib.update({"time": "0.01", "action": "set",
                                 "variable": "plant.dist_tau_phi" if surely else rng.choice(
                                     ["plant.dist_tau_phi", "plant.dist_fz", "hinf.phi"]),
                                 "value": "1e300" if surely else rng.choice(["1e300", "1e30"])})
    elif kind == "metrics":
        scenario = next((e for e in elements if e.tag.endswith("}Scenario")), None)
        if scenario is not None:
            metrics = next((e for e in scenario if e.tag.endswith("}Metrics")), None)
            if metrics is None:
                metrics = etree.SubElement(scenario, scenario.tag.replace("Scenario",
                                                                          "Metrics"))
            metrics.text = rng.choice(METRICS_TEXTS)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def _central_entry(data: bytes, member: str) -> int:
    """Offset of a member's central directory record."""
    at = data.rfind(b"PK\x05\x06")
    start = int.from_bytes(data[at + 16:at + 20], "little")
    while data[start:start + 4] == b"PK\x01\x02":
        length = int.from_bytes(data[start + 28:start + 30], "little")
        if data[start + 46:start + 46 + length].decode("utf-8", "replace") == member:
            return start
        start += 46 + length + int.from_bytes(data[start + 30:start + 32], "little") + \
            int.from_bytes(data[start + 32:start + 34], "little")
    raise KeyError(member)


def damaged_archive(data: bytes, kind: str, seed: int, huge_ssd: bytes) -> bytes:
    """An archive with one zip-level damage (the archive's bytes in, bytes out)."""
    import io

    rng = _seeded(seed)
    names = zipfile.ZipFile(io.BytesIO(data)).namelist()
    fmus = [n for n in names if n.endswith(".fmu")]
    if kind == "truncate":
        return data[:rng.randrange(len(data))]
    if kind == "not-a-zip":
        return bytes(rng.randrange(256) for _ in range(200))
    if kind == "empty-file":
        return b""
    if kind in ("bad-crc", "huge-declared", "lying-size", "unknown-method", "encrypted"):
        member = rng.choice([SSD, *fmus, "resources/mpc.ssv"])
        info = zipfile.ZipFile(io.BytesIO(data)).getinfo(member)
        data = bytearray(data)
        central = _central_entry(bytes(data), member)
        if kind == "bad-crc":  # a byte of the member's data changed
            local = info.header_offset
            skip = 30 + int.from_bytes(data[local + 26:local + 28], "little") + \
                int.from_bytes(data[local + 28:local + 30], "little")
            at = local + skip + rng.randrange(max(1, info.compress_size))
            data[at] ^= 0x5A
        elif kind == "huge-declared":
            data[central + 24:central + 28] = (0xFFFF_FFF0).to_bytes(4, "little")
        elif kind == "lying-size":  # declares fewer bytes than the member holds
            data[central + 24:central + 28] = (max(1, info.file_size // 3)).to_bytes(
                4, "little")
        elif kind == "unknown-method":
            for at in (central + 10, info.header_offset + 8):
                data[at:at + 2] = (99).to_bytes(2, "little")
        else:
            data[central + 8] |= 0x01
        return bytes(data)
    source = zipfile.ZipFile(io.BytesIO(data))
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as target:
        dropped = {"drop-ssd": SSD, "drop-ssv": "resources/hinf.ssv",
                   "drop-fmu": rng.choice(fmus)}.get(kind)
        replaced = rng.choice(fmus)
        for item in source.infolist():
            if item.filename == dropped:
                continue
            content = source.read(item.filename)
            if item.filename == replaced:
                content = {"fmu-garbage": b"\x00garbage" * 100, "fmu-empty": b"",
                           "fmu-truncated": content[:len(content) // 2]}.get(kind, content)
                if kind == "fmu-no-description":
                    inner = io.BytesIO()
                    with zipfile.ZipFile(inner, "w") as z:
                        z.writestr("readme.txt", "no modelDescription.xml")
                    content = inner.getvalue()
            if kind == "huge-ssd" and item.filename == SSD:
                content = huge_ssd
            target.writestr(item, content)
        if kind == "escaping-member":
            target.writestr(rng.choice(["../evil.txt", "/abs.txt", "C:\\evil.txt",
                                        "a\\..\\..\\b.txt", "resources/../../x.txt"]), "x")
        if kind == "duplicate-member":
            with warnings.catch_warnings():  # zipfile warns, and writes it
                warnings.simplefilter("ignore")
                target.writestr(SSD, b"<not-the-first/>")
    return buffer.getvalue()


@pytest.fixture
def ssp_base(workdir, capfd) -> Path:
    """The short scenario exported as an SSP archive."""
    archive = workdir / "base.ssp"
    outcome = cli(["export-ssp", workdir / "base.toml", "-o", archive], capfd)
    assert outcome.code == 0, outcome.stderr
    return archive


def test_generated_ssp_archives(workdir, capfd, ssp_base, tmp_path_factory, monkeypatch):
    """≥ 300 mutated SSP archives (XML and zip members): exit 0/2/3, ≤ 3 lines, earlier
    results intact, no output outside the working folder."""
    import tempfile

    # The archives extract into a temporary folder of this test's own: the cleanup below
    # then cannot touch the extraction folder of another process's run.
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path_factory.mktemp("ssp-temp")))
    earlier = workdir / "earlier"
    first = cli(["run", ssp_base, "--out", earlier, "--no-plots", "--no-progress"], capfd)
    assert first.code == 0, first.stderr
    result = EarlierResult(earlier)
    huge_ssd = zipfile.ZipFile(ssp_base).read(SSD).replace(
        b"<ssd:System ", b"<!--" + b" " * (17 * 2**20) + b"--><ssd:System ", 1)
    tally = Tally("SSP cases")
    numbers = itertools.count()
    temp = Path(tempfile.gettempdir())

    @generated(max_examples=SSP_CASES)
    @given(case=ssp_cases())
    def check(case: SspCase):
        number = next(numbers)
        outside = workdir.parent / f"outside-{number}"
        members = {}
        with zipfile.ZipFile(ssp_base) as z:
            for name in z.namelist():
                members[name] = z.read(name)
        for member, kind, seed, name, value in case.edits:
            members[member] = edited_xml(members[member], kind, seed, name, value, outside)
        buffer_path = copy_archive(ssp_base, workdir / f"case-{number}.ssp",
                                   edit=lambda name, _: members[name])
        if case.damage is not None:
            buffer_path.write_bytes(damaged_archive(buffer_path.read_bytes(), *case.damage,
                                                    huge_ssd))
        options = list(case.options)
        if options[:1] == ["--export"]:
            argv = ["export-ssp", buffer_path, "-o", workdir / f"again-{number}.ssp",
                    *options[1:]]
            argv = [a for a in argv if a != "--no-plots"]
            out = None
        else:
            out = {"earlier": earlier, "fresh": workdir / f"fresh-{number}",
                   "none": None}[case.out]
            argv = ["run", buffer_path, *options, "--no-progress"] + \
                (["--out", out] if out is not None else [])
        before = snapshot(earlier)
        extracted = set(temp.glob("quadcosim-ssp-*"))
        outcome = cli(argv, capfd)
        found = run_problems(outcome, out, result, before)
        if outside.exists() or any(p.name != "work" for p in workdir.parent.iterdir()):
            found.append("the archive wrote outside the working folder")
        tally.add(outcome, found, case)
        for folder in set(temp.glob("quadcosim-ssp-*")) - extracted:
            shutil.rmtree(folder, ignore_errors=True)  # (else removed at exit only)
        for path in (buffer_path, workdir / f"again-{number}.ssp"):
            path.unlink(missing_ok=True)
        shutil.rmtree(workdir / f"fresh-{number}", ignore_errors=True)

    check()
    tally.check(SSP_CASES)

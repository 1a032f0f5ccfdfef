"""Operating points where a margin is undefined: ``quadcosim report`` writes Markdown, HTML and
JSON without error, shows ``none`` / ``∞`` / ``> bound`` with the reason, and writes ``null``
with a ``…_reason`` in strict JSON (docs/analysis.md, "Undefined values").

Reached by the command's own inputs:

* ``--thrust 0.1`` (1/73 of hover): the x–y loop's gain margin lies beyond the gain scan
  (``> 80 dB``), and its gain crossover is one ``control.stability_margins`` misses (the
  report ended in a TypeError there before);
* a scenario with ``N2_z = Nu_z = 1`` (no position gain: a closed-loop pole at z = 1) and a
  variant whose plant inertia is 50 times the controller's (an unstable attitude loop).

Not reachable by any scenario input (docs/analysis.md): a stable loop without a gain
crossover. It is tested on constructed loops, directly and through the report (the loops as
closed given the phase margins of constructed loops).
"""

from __future__ import annotations

import contextlib
import html
import io
import json
import math

import control
import numpy as np
import pytest

from quadcosim.analysis import enhanced
from quadcosim.analysis import esspc_loops as es
from quadcosim.analysis.margins import (
    MARGINAL_RADIUS,
    Value,
    gain_margin_values,
    instability,
    json_ready,
    phase_margin_values,
    worst,
)
from quadcosim.cli import main
from quadcosim.models.parameters import ESSPCParameters

from ..conftest import SCENARIOS

PAPER = ESSPCParameters()

#: Constructed discrete loops without a gain crossover: |L| ≤ 0.4 and |L| ≥ 10/3 on the
#: unit circle.
SMALL_GAIN = control.ss([[0.5]], [[1.0]], [[0.2]], [[0.0]], dt=0.2)
LARGE_GAIN = control.ss([[-0.5]], [[1.0]], [[5.0]], [[0.0]], dt=0.2)

BOUNDARY = ("closed loop on the stability boundary, a pole at |z| = 1 to within "
            f"{MARGINAL_RADIUS:g}")
UNSTABLE_ATTITUDE = "loop unstable, a pole at Re s = 0.16 1/s ≥ 0"
BEYOND_SCAN = "stable for every loop gain up to 10000 (80 dB), the end of the scan"
SMALL = "no gain crossover, |L| < 1 at every frequency up to π/T"
LARGE = "no gain crossover, |L| > 1 at every frequency up to π/T"


def _strict(text: str):
    """json.loads that refuses NaN and Infinity."""
    def refuse(constant):
        raise AssertionError(f"report.json holds {constant}")
    return json.loads(text, parse_constant=refuse)


def _report(out, argv) -> dict:
    """``quadcosim report ARGV`` in Markdown and in HTML: exit codes, stdout, the texts."""
    result = {}
    for fmt in ("md", "html"):
        stdout = io.StringIO()
        with contextlib.redirect_stdout(stdout):
            result[f"{fmt}_code"] = main(["report", *argv, "--format", fmt, "--out",
                                          str(out / fmt), "--no-progress"])
        result[f"{fmt}_stdout"] = stdout.getvalue()
        result[fmt] = (out / fmt / f"report.{fmt}").read_text(encoding="utf-8")
        result[f"{fmt}_json"] = (out / fmt / "report.json").read_text(encoding="utf-8")
    result["json"] = _strict(result["md_json"])
    return result


@pytest.fixture(scope="module")
def low_thrust(tmp_path_factory):
    """``--thrust 0.1``, the loops as closed given the phase margins of constructed loops
    (x–y: small gain, height: large gain)."""
    seen = []

    def constructed(L, *args, **kwargs):
        seen.append(L.nstates)  # the x–y loop as closed has 4 states, the height loop 2
        return phase_margin_values(SMALL_GAIN if L.nstates == 4 else LARGE_GAIN)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(enhanced, "phase_margin_values", constructed)
        result = _report(tmp_path_factory.mktemp("low-thrust"), ["--thrust", "0.1"])
    assert seen == [4, 2, 4, 2]  # x–y then height, in each of the two runs
    return result


@pytest.fixture(scope="module")
def unstable(tmp_path_factory):
    """A one-sample height horizon (a pole at z = 1) and a plant inertia ×50."""
    folder = tmp_path_factory.mktemp("unstable")
    paper = (SCENARIOS / "paper.toml").as_posix()
    scenario = folder / "height-horizon-1.toml"
    scenario.write_text(f'extends = "{paper}"\nname = "height-horizon-1"\n'
                        "[instances.mpc.parameters]\nN2_z = 1\nNu_z = 1\n")
    heavy = folder / "inertia-x50.toml"
    heavy.write_text(f'extends = "{paper}"\nname = "inertia-x50"\n'
                     "[instances.plant.parameters]\nIxx = 0.2\nIyy = 0.2\nIzz = 0.42\n")
    return _report(folder / "out", [str(scenario), str(heavy)])


def _rows(text: str, first_cell: str, kind: str) -> list[list[str]]:
    """The cells of the Markdown or HTML table rows that start with ``first_cell``."""
    rows = []
    for line in text.splitlines():
        if kind == "md" and line.startswith(f"| {first_cell} |"):
            rows.append([c.strip().replace("\\|", "|")
                         for c in line.strip("|").split(" | ")])
        elif kind == "html" and line.startswith(f"<tr><td>{html.escape(first_cell)}</td>"):
            rows.append([html.unescape(c.split(">", 1)[1]) for c in
                         line.removeprefix("<tr>").removesuffix("</td></tr>").split("</td>")])
    return rows


def _verdicts(result: dict) -> dict[str, tuple[str, str]]:
    return {v["loop"]: (v["verdict"], v["value"]) for v in result["json"]["verdicts"]}


# -- through the command ---------------------------------------------------------------------

@pytest.mark.parametrize("case", ["low_thrust", "unstable"])
def test_the_report_is_written_in_every_format(case, request):
    """Exit 0 (a FAIL verdict is a finding, not an error), both JSON files strict and equal,
    stdout lists the verdicts."""
    result = request.getfixturevalue(case)
    assert result["md_code"] == result["html_code"] == 0
    assert _strict(result["html_json"]) == result["json"]
    assert "NaN" not in result["md_json"] and "Infinity" not in result["md_json"]
    assert result["md"].startswith("# Linear stability report")
    assert result["html"].rstrip().endswith("</body></html>")
    verdicts = result["json"]["verdicts"]
    assert "FAIL" in {v["verdict"] for v in verdicts}
    assert result["md_stdout"].count("FAIL") == sum(v["verdict"] == "FAIL" for v in verdicts)


def test_low_thrust_gain_margin_beyond_the_scan(low_thrust):
    """The x–y loop at U1 = 0.1 N: GM > 80 dB (passes GM ≥ 6 dB), PM 0.8° at the crossover
    control.stability_margins misses (fails PM ≥ 30°)."""
    verdict, value = _verdicts(low_thrust)["E-SSPC xy"]
    assert verdict == "FAIL"
    assert value.startswith(f"ρ = 1.0000 (run worst 0.9291), GM > 80.0 dB ({BEYOND_SCAN}), "
                            "PM 0.8°, Ms ")
    for kind in ("md", "html"):
        assert f"FAIL  E-SSPC xy: {value}\n" in low_thrust[f"{kind}_stdout"]
        (verdict_row,) = _rows(low_thrust[kind], "E-SSPC xy", kind)
        assert verdict_row[1:] == ["FAIL", "controllable; spectral radius < 1 at the operating "
                                   "point and along the run; GM ≥ 6 dB, PM ≥ 30°, Ms ≤ 2", value]
        loop_row = _rows(low_thrust[kind], "xy", kind)[0]
        assert loop_row[6:8] == [f"> 80.00 dB ({BEYOND_SCAN})", "0.8° at 0.011 rad/s"]
    assert f"<td>&gt; 80.00 dB ({BEYOND_SCAN})</td>" in low_thrust["html"]
    loop = low_thrust["json"]["esspc"]["loops"]["xy"]
    assert loop["instability"] is None
    for margin in loop["margins"]:
        assert margin["gain_margin_upper"] is None
        assert margin["gain_margin_upper_reason"] == f"above 10000: {BEYOND_SCAN}"
        assert margin["gain_margin_upper_db"] is None
        assert margin["gain_margin_upper_db_reason"] == f"above 80: {BEYOND_SCAN}"
        assert margin["phase_margin_deg"] == pytest.approx(0.84, abs=0.01)
        assert margin["phase_margin_deg_reason"] is None
    assert all(loop["step_info"][f"{k}_reason"] is None for k in es.STEP_INFO_KEYS)


def test_no_gain_crossover_through_the_report(low_thrust):
    """The loops as closed with the phase margins of constructed loops: no crossover and
    |L| < 1 is PM ∞ (PASS), no crossover and |L| > 1 is PM none (FAIL)."""
    verdicts = _verdicts(low_thrust)
    xy = verdicts["paper x–y loop as closed (ZOH plant, reference filter)"]
    height = verdicts["paper height loop as closed (ZOH plant, reference filter)"]
    assert xy == ("PASS", f"ρ = 0.9225 (rate -0.404 1/s), GM 22.1 dB, PM ∞ ({SMALL}), Ms 1.36")
    assert height == ("FAIL", f"ρ = 0.9333 (rate -0.345 1/s), GM 6.4 dB, PM none ({LARGE}), "
                              "Ms 1.92")
    for kind in ("md", "html"):
        xy_row, height_row = (_rows(low_thrust[kind], name, kind)[-1] for name in ("xy",
                                                                                  "height"))
        assert xy_row[3:6] == ["22.1", f"∞ ({SMALL})", f"none ({SMALL})"]
        assert height_row[3:6] == ["6.4", f"none ({LARGE})", f"none ({LARGE})"]
        assert height_row[-1] == "none (computed for the x–y loop only)"
    loops = low_thrust["json"]["loops_as_closed"]["loops"]
    assert (loops["xy"]["phase_margin_deg"], loops["xy"]["phase_margin_deg_reason"]) == \
        (None, f"infinite: {SMALL}")
    assert (loops["height"]["phase_margin_deg"], loops["height"]["phase_margin_deg_reason"]) \
        == (None, LARGE)
    for name, reason in (("xy", SMALL), ("height", LARGE)):
        assert (loops[name]["crossover_rad_s"], loops[name]["crossover_rad_s_reason"]) == \
            (None, reason)
    assert (loops["height"]["kick_peak_m"], loops["height"]["kick_peak_m_reason"]) == \
        (None, "computed for the x–y loop only")


def test_unstable_height_loop(unstable):
    """N2_z = Nu_z = 1: the height loop has a pole at z = 1, at the operating point, along the
    run and as closed; FAIL with the reason, margins none, Ms ∞."""
    verdicts = _verdicts(unstable)
    assert verdicts["E-SSPC height"] == (
        "FAIL", f"ρ = 1.0000 (run worst 1.0000), GM none, PM none, Ms ∞; at the operating "
                f"point: {BOUNDARY}; along the run: {BOUNDARY}")
    assert verdicts["paper height loop as closed (ZOH plant, reference filter)"] == (
        "FAIL", f"ρ = 1.0000 (rate 0.000 1/s), GM none, PM none, Ms ∞: {BOUNDARY}")
    assert verdicts["E-SSPC xy"][0] == "PASS"
    for kind in ("md", "html"):
        loop_row, *pole_rows, step_row, closed_row = _rows(unstable[kind], "height", kind)
        assert loop_row[6:] == [f"none ({BOUNDARY})", f"none ({BOUNDARY})", f"∞ ({BOUNDARY})"]
        assert [row[1:3] for row in pole_rows] == [["1.0000", "1.00000"],
                                                   ["0.1204", "0.12042"]]
        assert pole_rows[0][3:] == ["0.0000", "0.0000",
                                    "none (pole at z = 1, ω_n = 0: no damping ratio)"]
        assert step_row[1:] == [f"none ({BOUNDARY})"] * 3
        assert closed_row[3:] == [f"none ({BOUNDARY})"] * 3 + [f"∞ ({BOUNDARY})"] \
            + [f"none ({BOUNDARY})", "none (computed for the x–y loop only)"]
    loop = unstable["json"]["esspc"]["loops"]["height"]
    assert loop["instability"] == BOUNDARY
    (margin,) = loop["margins"]
    for key in ("gain_margin_upper", "gain_margin_upper_db", "gain_margin_lower",
                "phase_margin_deg", "gain_crossover_rad_s", "stability_margin"):
        assert (margin[key], margin[f"{key}_reason"]) == (None, BOUNDARY)
    assert (loop["sensitivity_peak"], loop["sensitivity_peak_reason"]) == \
        (None, f"infinite: {BOUNDARY}")
    for key in es.STEP_INFO_KEYS:
        assert (loop["step_info"][key], loop["step_info"][f"{key}_reason"]) == (None, BOUNDARY)
    closed = unstable["json"]["loops_as_closed"]["loops"]["height"]
    assert closed["instability"] == BOUNDARY
    assert (closed["steady_error_per_unit_disturbance_m"],
            closed["steady_error_per_unit_disturbance_m_reason"]) == (None, BOUNDARY)


def test_unstable_attitude_loop(unstable):
    """Plant inertia ×50: the continuous attitude loop is unstable (norms ∞, FAIL with the
    reason) and the sampled one unstable at every step (none, FAIL)."""
    label = "inertia +4900%"
    verdicts = _verdicts(unstable)
    assert verdicts["H∞ attitude (continuous)"] == (
        "FAIL", f"slowest Re s = 0.160 1/s; ‖T_zω‖∞ = 1.0000 (nominal), ∞ ({label}); "
                f"{label}: {UNSTABLE_ATTITUDE}")
    never = "unstable at every step scanned, already at h = 0.01 ms"
    assert verdicts["H∞ attitude (sampled)"] == (
        "FAIL", f"h = 1 ms, largest stable 3.791 ms (nominal), none ({never}) ({label})")
    for kind in ("md", "html"):
        (row,) = _rows(unstable[kind], label, kind)
        assert row[2:] == [f"∞ ({UNSTABLE_ATTITUDE})", f"none ({UNSTABLE_ATTITUDE})",
                           f"∞ ({UNSTABLE_ATTITUDE})", f"none ({never})"]
    case = unstable["json"]["attitude"]["cases"][1]
    assert case["label"] == label and case["instability"] == UNSTABLE_ATTITUDE
    assert (case["hinf_norm_omega_to_z"], case["hinf_norm_omega_to_z_reason"]) == \
        (None, f"infinite: {UNSTABLE_ATTITUDE}")
    assert (case["hinf_peak_frequency_rad_s"], case["hinf_peak_frequency_rad_s_reason"]) == \
        (None, UNSTABLE_ATTITUDE)
    sampled = unstable["json"]["attitude"]["sampled"]["largest_stable_step_s"]
    assert (sampled[label], sampled[f"{label}_reason"]) == (None, never)
    assert sampled["nominal"] == pytest.approx(3.7913e-3, abs=1e-7)
    assert sampled["nominal_reason"] is None


def _keys(obj, path=""):
    """Every key path of a JSON value (list items by position)."""
    if isinstance(obj, dict):
        return {p for k, v in obj.items() for p in {f"{path}/{k}"} | _keys(v, f"{path}/{k}")}
    if isinstance(obj, list):
        return {p for i, v in enumerate(obj) for p in _keys(v, f"{path}[{i}]")}
    return set()


def test_no_key_is_missing_where_a_value_is_undefined(low_thrust, unstable):
    """A stable and an unstable loop, a stable and an unstable attitude case have the same
    keys; every ``…_reason`` is beside its value."""
    low, bad = low_thrust["json"], unstable["json"]
    assert _keys(bad["esspc"]["loops"]["height"]) == _keys(low["esspc"]["loops"]["height"])
    assert _keys(bad["loops_as_closed"]["loops"]) == _keys(low["loops_as_closed"]["loops"])
    assert _keys(bad["attitude"]["cases"][1]) == _keys(low["attitude"]["cases"][1])
    for data in (low, bad):
        keys = _keys(data)
        reasons = {k for k in keys if k.endswith("_reason")}
        assert reasons and all(k.removesuffix("_reason") in keys for k in reasons)


# -- the functions, on constructed loops -------------------------------------------------------

def test_phase_margin_without_gain_crossover():
    """Small gain: PM ∞, no crossover frequency; |L| > 1 everywhere: both none; a loop with a
    crossover: the number control.stability_margins finds."""
    pm, w = phase_margin_values(SMALL_GAIN)
    assert (pm.defined, pm.above, pm.reason) == (False, math.inf, SMALL)
    assert (w.defined, w.above, w.reason) == (False, None, SMALL)
    assert pm.text(".1f", "°") == f"∞ ({SMALL})" and pm.at_least(30.0)
    pm, w = phase_margin_values(LARGE_GAIN)
    assert pm.text(".1f", "°") == f"none ({LARGE})" and not pm.at_least(30.0)
    assert not w.defined
    crossing = control.ss([[0.5]], [[1.0]], [[1.2]], [[0.0]], dt=0.2)
    pm, w = phase_margin_values(crossing)
    _, expected_pm, _, _, expected_w, _ = control.stability_margins(crossing)
    assert pm.number == pytest.approx(expected_pm, abs=1e-6)
    assert w.number == pytest.approx(expected_w, rel=1e-6)


def test_low_thrust_phase_margin_against_a_frequency_sweep():
    """control.stability_margins finds no crossover of the x–y loop at U1 = 0.5 N (the old
    TypeError); the grid fallback finds the one a dense sweep shows."""
    analysis = es.analyse_loop("xy", PAPER, es.OperatingPoint(0.5))
    L = es._loop_transfer_at_input(analysis.plant, analysis.gain, 0)
    assert not math.isfinite(control.stability_margins(L)[1])
    T = analysis.plant.dt
    w = np.geomspace(1e-3, math.pi / T, 200001)
    response = np.asarray(L(np.exp(1j * w * T))).ravel()
    crossing = np.argmin(np.abs(np.abs(response) - 1.0))
    margin = analysis.margins[0]
    assert margin["gain_crossover_rad_s"].number == pytest.approx(w[crossing], rel=1e-4)
    assert margin["phase_margin_deg"].number == pytest.approx(
        180 + np.angle(response[crossing], deg=True), abs=0.01)
    assert margin["gain_margin_upper"].number == pytest.approx(1 / abs(response[-1]), rel=1e-6)
    assert analysis.step["info"]["SettlingTime"].defined


def test_gain_margin_beyond_the_scan_and_the_verdict_rules():
    upper, upper_db, lower = gain_margin_values(0.0, math.inf)
    assert upper_db.text(".1f", " dB") == f"> 80.0 dB ({BEYOND_SCAN})"
    assert upper_db.at_least(6.0) and not upper_db.at_least(100.0)
    assert upper.json_reason == f"above 10000: {BEYOND_SCAN}" and lower.number == 0.0
    infinite, none = Value.unbounded("u"), Value.none("n")
    assert infinite.at_least(1e300) and not infinite.at_most(2.0)
    assert not none.at_least(-1e300) and not none.at_most(1e300)
    assert worst([Value(3.0), infinite, none, Value(1.0)]) is none
    assert worst([Value(3.0), Value.beyond(80.0, "b"), Value(1.0)]).number == 1.0
    assert Value.of(math.nan, "r").text() == "none (r)"
    assert Value.of(math.inf, "r").text() == "∞ (r)"
    assert Value.of(-math.inf, "r").above is None
    assert Value(2.0).scaled(-1.0).number == -2.0
    with pytest.raises(ValueError):
        Value(math.nan)
    with pytest.raises(ValueError):
        Value(None)
    with pytest.raises(ValueError):
        Value.beyond(80.0, "b").scaled(-1.0)


def test_instability_threshold():
    assert instability(1.0 - 2 * MARGINAL_RADIUS) is None
    assert instability(1.0 - 0.5 * MARGINAL_RADIUS) == BOUNDARY
    assert instability(1.0) == BOUNDARY
    assert instability(1.25) == "closed loop unstable, ρ = 1.2500 > 1"


def test_json_ready_writes_null_and_the_reason():
    data = {"a": Value(1.5), "b": Value.none("why"), "c": [{"d": Value.unbounded("u")}],
            "e": {"f": Value.beyond(0.1, "scan")}, "g": np.float64(2.0), "h": np.arange(2)}
    assert json_ready(data) == {"a": 1.5, "a_reason": None, "b": None, "b_reason": "why",
                                "c": [{"d": None, "d_reason": "infinite: u"}],
                                "e": {"f": None, "f_reason": "above 0.1: scan"}, "g": 2.0,
                                "h": [0, 1]}
    json.dumps(json_ready(data), allow_nan=False)
    with pytest.raises(TypeError):
        json_ready([Value(1.0)])

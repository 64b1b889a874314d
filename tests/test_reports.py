"""Report writers on a synthetic run: closed-form traces, passing/failing/errored/baseline verdicts."""

from __future__ import annotations

import hashlib
import json
import math
import re
import textwrap
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pytest

from slopeland.verification.cosim.trace import Trace
from slopeland.verification.jsondata import dumps_outline
from slopeland.verification.monitors.results import RunResults, ScenarioResult
from slopeland.verification.monitors.verdict import Verdict
from slopeland.verification.reports import exit_code, write_reports
from slopeland.verification.reports.html import write_html
from slopeland.verification.reports.junit import write_junit
from slopeland.verification.reports.model import build_view, compact_margin, format_margin, rollup
from slopeland.verification.reports.plots import PANELS, panel_of, plot_signals
from slopeland.verification.reports.results_json import collect_provenance, results_json_text, write_results_json
from slopeland.verification.reports.terminal import verdict_table

THETA = -0.2  # divergence setpoint [1/s]
H0 = 3.0  # initial height [m]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class Req:
    id: str
    title: str
    text: str
    rationale: str
    severity: str
    applies_to: tuple[str, ...]
    unit: str
    check_summary: str


REQS = (
    Req(
        "R-TRACK",
        "Divergence tracking",
        "y1 tracks the setpoint.",
        "Paper Fig. 2.",
        "must",
        ("all",),
        "1/s",
        "always abs(track_error) <= 0.05",
    ),
    Req(
        "R-VZ",
        "Soft touchdown",
        "Touchdown vertical speed at most 0.5 m/s.",
        "Skid limit.",
        "must",
        ("all",),
        "m/s",
        "at touchdown abs(vZ) <= 0.5",
    ),
    Req(
        "R-ROLL",
        "Slope alignment",
        "Roll within 3 deg of the slope.",
        "Both feet down.",
        "should",
        ("slope",),
        "deg",
        "at touchdown abs(roll_error_deg) <= 3",
    ),
)
VZ_REASON = "vZ at touchdown -0.8 m/s < -0.5 m/s"
ROLL_REASON = "roll error 5 deg exceeds 3 deg at touchdown"
PID_REASON = "PID baseline hits at -0.9 m/s"
ERROR = "FMU doStep failed at t = 3.2 s"


def _trace(scenario: dict, alpha_deg: float = 0.0, controller_columns: bool = True) -> Trace:
    """Exponential descent h = H0 exp(THETA t), so the divergence hdot/h equals THETA exactly."""
    t = np.arange(0.0, 10.0, 0.01)
    h = H0 * np.exp(THETA * t)
    alpha = np.radians(alpha_deg)
    t_roll = 6.0
    phi = np.where(t > t_roll, alpha * (1 - np.exp(-(t - t_roll) / 0.5)), 0.0)
    cols = {"t": t, "h": h, "hdot": THETA * h, "vZ": THETA * h, "setpoint": np.full_like(t, THETA)}
    cols |= {"meas_div_L": np.full_like(t, THETA - 0.01), "meas_div_R": np.full_like(t, THETA + 0.01)}
    cols |= {"phi": phi, "alpha": np.full_like(t, alpha), "u1": 9.81 + 0 * t, "u2": 0.01 * np.sin(t)}
    cols |= {"u1_applied": cols["u1"], "u2_applied": cols["u2"]}
    if controller_columns:
        cols |= {"y1": np.full_like(t, THETA), "y2": np.full_like(t, 0.02)}
    events = {
        "roll_engaged": t_roll if alpha_deg else None,
        "drift_engaged": None,
        "touchdown": 9.5,
        "end": 9.99,
    }
    metrics = {
        "end_reason": "touchdown",
        "touchdown": True,
        "vz_touchdown": np.float64(-0.8),
        "rmse_y2": math.nan,
        "wall_s": 0.5,
        "steps": 1000,
    }
    return Trace(cols, events, metrics, scenario)


def _verdict(req: Req, scenario_id: str, margin: float | None, reason: str = "ok", t: float | None = 9.5) -> Verdict:
    return Verdict(req.id, scenario_id, margin is not None and margin >= 0, margin, req.unit, t, reason, req.severity)


def _scenario(sid: str, tags: list[str]) -> dict:
    return {"id": sid, "tags": tags, "controller": {"name": "indi", "epsilon_y_per_s": 0.05}, "seed": 7}


def _run() -> RunResults:
    """indi_flat passes (roll n/a), indi_slope_20 fails must R-VZ and should R-ROLL, pid_slope_20 (baseline) fails
    R-VZ, indi_slope_30 errs."""
    track, vz, roll = REQS
    flat, slope = _scenario("indi_flat", ["paper"]), _scenario("indi_slope_20", ["paper", "slope"])
    pid, steep = _scenario("pid_slope_20", ["baseline", "slope"]), _scenario("indi_slope_30", ["slope"])
    return RunResults(
        [
            ScenarioResult(
                "indi_flat",
                flat,
                _trace(flat),
                [_verdict(track, "indi_flat", 0.04), _verdict(vz, "indi_flat", 0.2)],
            ),
            ScenarioResult(
                "indi_slope_20",
                slope,
                _trace(slope, 20.0, controller_columns=False),
                [
                    _verdict(track, "indi_slope_20", 0.03),
                    _verdict(vz, "indi_slope_20", -0.3, VZ_REASON),
                    _verdict(roll, "indi_slope_20", -2.0, ROLL_REASON, t=9.4),
                ],
            ),
            ScenarioResult(
                "pid_slope_20",
                pid,
                _trace(pid, 20.0),
                [
                    _verdict(track, "pid_slope_20", 0.01),
                    _verdict(vz, "pid_slope_20", -0.4, PID_REASON),
                    _verdict(roll, "pid_slope_20", 1.0),
                ],
            ),
            ScenarioResult("indi_slope_30", steep, None, [], ERROR),
        ],
        provenance={"seeds": {"indi_flat": 7}},
        timings_s={"simulation": 1.5, "monitors": 0.25},
    )


def _key(scenario_id: str) -> str:
    """The documented key, computed here: S and the first three base-32 digits (Crockford's alphabet, least
    significant first) of the id's SHA-256 read as one big-endian number."""
    number = int(hashlib.sha256(scenario_id.encode()).hexdigest(), 16)
    return "S" + "".join("0123456789ABCDEFGHJKMNPQRSTVWXYZ"[(number >> (5 * i)) & 31] for i in range(3))


KEYS = {sid: _key(sid) for sid in ("indi_flat", "indi_slope_20", "pid_slope_20", "indi_slope_30")}
"""The keys of _run()'s scenarios."""

# cells of _run(): (requirement, scenario key) -> status
EXPECTED = {
    ("R-TRACK", KEYS["indi_flat"]): "PASS",
    ("R-VZ", KEYS["indi_flat"]): "PASS",
    ("R-ROLL", KEYS["indi_flat"]): "n/a",
    ("R-TRACK", KEYS["indi_slope_20"]): "PASS",
    ("R-VZ", KEYS["indi_slope_20"]): "FAIL",
    ("R-ROLL", KEYS["indi_slope_20"]): "FAIL",
    ("R-TRACK", KEYS["pid_slope_20"]): "PASS",
    ("R-VZ", KEYS["pid_slope_20"]): "FAIL",
    ("R-ROLL", KEYS["pid_slope_20"]): "PASS",
    ("R-TRACK", KEYS["indi_slope_30"]): "ERR",
    ("R-VZ", KEYS["indi_slope_30"]): "ERR",
    ("R-ROLL", KEYS["indi_slope_30"]): "ERR",
}


def _count(status: str) -> int:
    return sum(s == status for s in EXPECTED.values())


def test_view_cells_match_expectation():
    view = build_view(_run(), REQS)
    cells = {(r, view.keys[s]): c.status for (r, s), c in view.cells.items()}
    assert cells == EXPECTED


def _with(results: RunResults, index: int, **changes) -> RunResults:
    s = results.scenarios[index]
    fields = {
        "scenario_id": s.scenario_id,
        "scenario": s.scenario,
        "trace": s.trace,
        "verdicts": s.verdicts,
        "error": s.error,
    } | changes
    scenarios = list(results.scenarios)
    scenarios[index] = ScenarioResult(**fields)
    return RunResults(scenarios)


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        pytest.param({}, 1, id="must-fail-and-errored"),
        pytest.param({1: {"verdicts": []}, 3: {"error": None}}, 0, id="only-baseline-fails"),
        pytest.param({1: {"verdicts": []}}, 1, id="errored-non-baseline"),
        pytest.param({3: {"error": None}}, 1, id="must-fails-non-baseline"),
        pytest.param(
            {1: {"verdicts": [_verdict(REQS[2], "indi_slope_20", -2.0)]}, 3: {"error": None}},
            0,
            id="should-fails-only",
        ),
        pytest.param({1: {"verdicts": []}, 3: {"scenario": {"tags": ["baseline"]}}}, 0, id="errored-baseline"),
    ],
)
def test_exit_code(changes, expected):
    results = _run()
    for index, change in changes.items():
        results = _with(results, index, **change)
    assert exit_code(results) == expected


BASELINE_KEYS = {KEYS["pid_slope_20"]}
SEVERITY = {r.id: r.severity for r in REQS}


def _junit(tmp_path, strict: bool) -> dict[str, ET.Element]:
    path = write_junit(tmp_path / "junit.xml", _run(), REQS, strict=strict)
    return {s.get("name"): s for s in ET.parse(path).getroot().findall("testsuite")}


def _child(case: ET.Element) -> str | None:
    found = [c.tag for c in case if c.tag in ("failure", "error", "skipped")]
    assert len(found) <= 1
    return found[0] if found else None


def test_junit_strict_writes_every_fail_and_err(tmp_path):
    root = ET.parse(write_junit(tmp_path / "j.xml", _run(), REQS, strict=True)).getroot()
    totals = {"tests": len(EXPECTED), "failures": _count("FAIL"), "errors": _count("ERR"), "skipped": _count("n/a")}
    assert {k: int(root.get(k)) for k in totals} == totals
    keys = KEYS
    element = {"FAIL": "failure", "ERR": "error", "n/a": "skipped", "PASS": None}
    for name, suite in _junit(tmp_path, strict=True).items():
        for case in suite.findall("testcase"):
            assert _child(case) == element[EXPECTED[case.get("name"), keys[name]]]


def test_junit_fails_only_what_gates(tmp_path):
    """Gating = a must requirement on a non-baseline scenario; other FAIL/ERR cells pass with properties."""
    suites = _junit(tmp_path, strict=False)
    keys = KEYS
    seen = {"failure": 0, "error": 0}
    for name, suite in suites.items():
        for case in suite.findall("testcase"):
            status = EXPECTED[case.get("name"), keys[name]]
            gating = SEVERITY[case.get("name")] == "must" and keys[name] not in BASELINE_KEYS
            props = {p.get("name"): p.get("value") for p in case.findall("properties/property")}
            if status in ("FAIL", "ERR") and gating:
                assert _child(case) == ("failure" if status == "FAIL" else "error")
                seen[_child(case)] += 1
                assert props["gating"] == "true"
            elif status in ("FAIL", "ERR"):
                assert _child(case) is None, (name, case.get("name"))
                assert props["gating"] == "false" and props["verdict"] == status
            elif status == "n/a":
                assert _child(case) == "skipped"
            else:
                assert _child(case) is None and props["gating"] == "false"
    assert seen == {"failure": 1, "error": 2}  # R-VZ on indi_slope_20; R-TRACK and R-VZ of the errored indi_slope_30
    roll = suites["indi_slope_20"].find("testcase[@name='R-ROLL']")
    props = {p.get("name"): p.get("value") for p in roll.findall("properties/property")}
    assert float(props["margin"]) == -2.0 and props["severity"] == "should"
    root = ET.parse(tmp_path / "junit.xml").getroot()
    assert int(root.get("failures")) == 1 and int(root.get("errors")) == 2


def test_junit_parses_and_counts(tmp_path):
    suites = _junit(tmp_path, strict=True)
    assert list(suites) == ["indi_flat", "indi_slope_20", "pid_slope_20", "indi_slope_30"]
    baseline = {name: s.find("properties/property[@name='baseline']").get("value") for name, s in suites.items()}
    assert baseline == {
        "indi_flat": "false",
        "indi_slope_20": "false",
        "pid_slope_20": "true",
        "indi_slope_30": "false",
    }
    for suite in suites.values():
        cases = suite.findall("testcase")
        assert [c.get("name") for c in cases] == ["R-TRACK", "R-VZ", "R-ROLL"]
        assert {c.get("classname") for c in cases} == {suite.get("name")}
        assert int(suite.get("tests")) == 3
    failure = suites["indi_slope_20"].find("testcase[@name='R-VZ']/failure")
    message = failure.get("message")
    assert "-0.3" in message and "m/s" in message and "9.5 s" in message and VZ_REASON in message
    assert failure.get("type") == "must"
    assert "t_worst_s: 9.5" in failure.text
    error = suites["indi_slope_30"].find("testcase[@name='R-VZ']/error")
    assert ERROR in error.get("message")
    assert suites["indi_flat"].find("testcase[@name='R-ROLL']/skipped") is not None


def _reject_constant(name: str):
    raise AssertionError(f"non-finite number {name} in JSON")


def test_results_json_round_trips_without_nan(tmp_path):
    results = _run()
    results.scenarios[0].verdicts.append(_verdict(REQS[2], "indi_flat", math.inf))
    path = write_results_json(tmp_path / "results.json", results, REQS)
    doc = json.loads(path.read_text(), parse_constant=_reject_constant)
    assert doc["schema_version"] == "1.4" and doc["kind"] == "verify"
    assert doc["summary"]["exit_code"] == 1
    assert doc["summary"]["gating_failures"] == [{"requirement_id": "R-VZ", "scenario_id": "indi_slope_20"}]
    assert doc["summary"]["errored_gating_scenarios"] == ["indi_slope_30"]
    assert [r["id"] for r in doc["requirements"]] == ["R-TRACK", "R-VZ", "R-ROLL"]
    assert doc["requirements"][0]["check"] == REQS[0].check_summary
    scenarios = {s["id"]: s for s in doc["scenarios"]}
    assert [s["baseline"] for s in scenarios.values()] == [False, False, True, False]
    assert scenarios["indi_flat"]["metrics"]["rmse_y2"] is None
    assert scenarios["indi_flat"]["metrics"]["vz_touchdown"] == -0.8
    assert scenarios["indi_flat"]["verdicts"][-1]["margin"] is None
    assert scenarios["indi_slope_30"]["error"] == ERROR and scenarios["indi_slope_30"]["metrics"] is None
    assert scenarios["indi_slope_20"]["verdicts"][1] == results.scenarios[1].verdicts[1].to_dict()
    assert doc["timings_s"] == {"simulation": 1.5, "monitors": 0.25}
    lines = path.read_text().splitlines()
    for scenario in doc["scenarios"]:  # one line per scenario: a diff of two runs names the scenarios that moved
        assert lines.count("    " + json.dumps(scenario) + ",") + lines.count("    " + json.dumps(scenario)) == 1


def test_outline_json_is_the_document_with_two_levels_one_item_per_line():
    doc = {"a": 1, "rows": [{"x": [1, 2.5], "y": None}, {"x": []}, "s"], "e": {}, "l": [], "m": {"k": {"z": -0.0}}}
    text = dumps_outline(doc)
    assert json.loads(text) == doc and text == dumps_outline(json.loads(text))
    assert text.splitlines() == ['{', '  "a": 1,', '  "rows": [', '    {"x": [1, 2.5], "y": null},', '    {"x": []},',
                                 '    "s"', '  ],', '  "e": {},', '  "l": [],', '  "m": {', '    "k": {"z": -0.0}',
                                 '  }', '}']  # fmt: skip
    assert dumps_outline({"bad": math.nan}) == '{\n  "bad": null\n}'  # non-finite: null, as every JSON writer


def test_collect_provenance_hashes_fmu(tmp_path):
    fmu = tmp_path / "plant.fmu"
    fmu.write_bytes(b"abc")
    prov = collect_provenance(["slopeland", "verify", "x.toml"], fmu, seeds={"a": 1})
    assert prov["fmu_sha256"] == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    assert prov["command_line"] == ["slopeland", "verify", "x.toml"] and prov["seeds"] == {"a": 1}
    assert prov["packages"]["numpy"] == np.__version__
    assert prov["git_commit"] is None or re.fullmatch(r"[0-9a-f]{40}", prov["git_commit"])
    assert collect_provenance([], None)["fmu_sha256"] is None


def test_write_reports_outputs(tmp_path):
    results = _run()
    paths = write_reports(tmp_path / "out", results, REQS).paths
    plots = {k: p for k, p in paths.items() if k.startswith("plot:")}
    assert set(plots) == {"plot:indi_flat", "plot:indi_slope_20", "plot:pid_slope_20"}
    assert all(p.read_bytes()[:8] == PNG_MAGIC for p in plots.values())
    assert {"plots", "reports", "simulation", "monitors"} <= set(results.timings_s)
    doc = json.loads(paths["json"].read_text())
    assert "plots" in doc["timings_s"]
    html = paths["html"].read_text()
    failures = html[html.index("id='failed-requirements'") : html.index("id='scenarios'")]
    for reason in (VZ_REASON, ROLL_REASON, PID_REASON):
        assert reason.replace("<", "&lt;") in failures
    assert ERROR in html
    assert f"vZ = {THETA * H0 * math.exp(THETA * 9.5):.6g}" in html  # signal value at t_worst_s
    assert (tmp_path / "out" / "plots" / f"{KEYS['indi_slope_20']}_indi_slope_20.png").is_file()
    assert "src='plots/" not in html and html.count("<img src='data:image/png;base64,") == 3  # inlined, one each
    assert re.search(r"Exit 1</strong>", html)
    assert html.count("id='fail-") == _count("FAIL") + _count("ERR")


def test_verdict_table_layout():
    text = verdict_table(_run(), REQS, colour=False)
    lines = text.splitlines()
    assert "\033[" not in text
    assert max(map(len, lines)) <= 120
    header = next(line for line in lines if line.startswith("requirement"))
    assert header.split("|")[1].split() == [KEYS["indi_flat"], KEYS["indi_slope_20"], KEYS["pid_slope_20"] + "*",
                                            KEYS["indi_slope_30"]]  # fmt: skip
    row = next(line for line in lines if line.startswith("R-VZ"))
    assert row.split("|")[1].split() == ["PASS", "+0.20", "FAIL", "-0.30", "FAIL", "-0.40", "ERR"]
    assert any(KEYS["pid_slope_20"] + "*" in line and "pid_slope_20" in line for line in lines)
    assert lines[-1].startswith("Exit 1")
    assert f"{_count('FAIL')} FAIL" in lines[-2] and "2 gating" in lines[-2]


def test_verdict_table_wraps_many_scenarios():
    base = _run().scenarios[0]
    many = [
        ScenarioResult(
            f"indi_flat_setpoint_{i:02d}",
            base.scenario,
            base.trace,
            [_verdict(REQS[1], f"indi_flat_setpoint_{i:02d}", -12.345)],
        )
        for i in range(16)
    ]
    lines = verdict_table(RunResults(many), REQS, colour=True).splitlines()
    assert max(len(re.sub(r"\033\[\d+m", "", line)) for line in lines) <= 120
    headers = [line for line in lines if line.startswith("requirement")]
    assert len(headers) > 1
    assert sum(len(h.split("|")[1].split()) for h in headers) == 16
    assert "\033[31mFAIL -12.35" in "\n".join(lines)


@pytest.mark.parametrize(
    ("margin", "text"),
    [
        (0.123, "+0.12"),
        (-0.3, "-0.30"),
        (0.0, "+0.00"),
        (-12.345, "-12.35"),
        (1234.0, "+1234"),
        (4e-4, "+0.0004"),
        (0.0099, "+0.01"),  # (rounds up: one format from 0.0001 to 100, no "+1e-02" beside "+0.02")
        (-0.0023, "-0.002"),
        (4e-5, "+4e-05"),
    ],
)
def test_format_margin(margin, text):
    assert format_margin(margin) == text


@pytest.mark.parametrize(("margin", "text"), [(0.49, "+.49"), (-1.7, "-1.7"), (12.0, "+12"), (-2000.0, "-2e3"),
                                              (-0.0023, "-2e-3"), (0.0049, "+5e-3"), (0.0, "+.00")])  # fmt: skip
def test_compact_margin_never_reads_zero_for_a_nonzero_margin(margin, text):
    assert compact_margin(margin) == text


def test_the_gating_line_never_breaks_a_requirement_id():
    """Wrapped at 40 columns, every requirement ID stays on one line (textwrap breaks at hyphens by default)."""
    base = _run().scenarios[0]
    reqs = [Req(f"LND-ACT-00{k}", "t", "t", "r", "must", ("all",), "N", "c") for k in range(1, 4)]
    many = [ScenarioResult(f"flat-{i}", base.scenario, base.trace, [_verdict(r, f"flat-{i}", -1.0) for r in reqs])
            for i in range(3)]  # fmt: skip
    broken_by_default = 0
    for width in range(30, 70):
        text = verdict_table(RunResults(many), reqs, width=width, colour=False)
        gating = text[text.index("Gating:") : text.index("\nSummary:")]
        assert not re.search(r"-\n", gating), (width, gating)  # no line ends inside an ID
        joined = " ".join(line.strip() for line in gating.splitlines())
        broken_by_default += any(line.endswith("-") for line in textwrap.wrap(joined, width))
    assert broken_by_default  # (textwrap's default would have broken one at some of these widths)


def test_plot_signals_recompute_outputs_from_divergences():
    trace = _trace({}, 20.0, controller_columns=False)
    cols = plot_signals(trace)
    np.testing.assert_allclose(cols["y1"], THETA)
    np.testing.assert_allclose(cols["y2"], 0.02)
    np.testing.assert_allclose(cols["alpha_deg"], 20.0)


@pytest.mark.parametrize(
    ("hint", "reason", "panel_signal"),
    [
        ("at touchdown abs(roll_error_deg) <= 3", "", "roll_error_deg"),
        ("", "u2 saturated for 0.4 s", "u2"),
        ("always abs(track_error) <= 0.05", "u1 high", "y1"),
        ("", "lateral drift too large", None),
        ("", "vz_touchdown = -0.8 m/s, limit |vz_touchdown| <= 0.5 m/s", "vZ"),
        ("", "lateral drift y_drift = 0.7 m", "drift_m"),
    ],
)
def test_panel_of(hint, reason, panel_signal):
    index = panel_of(Verdict("R", "s", False, -1.0, "", 1.0, reason, "must"), hint)
    assert (None if index is None else PANELS[index].series[0].signal) == panel_signal


def test_the_rollup_gives_each_requirement_one_status_the_same_everywhere(tmp_path):
    """_run() by hand: R-TRACK passes where it ran but indi_slope_30 errored (not evaluable), R-VZ and R-ROLL fail
    on indi_slope_20; on the baseline pid_slope_20 apart: R-VZ fails, the others hold. results.json, the terminal
    and the page agree."""
    results = _run()
    view = build_view(results, REQS)
    expected = {"R-TRACK": ("not evaluable", "verified"), "R-VZ": ("failed", "failed"),
                "R-ROLL": ("failed", "verified")}  # fmt: skip
    assert {rid: (s["status"], s["baseline_status"]) for rid, s in rollup(view).items()} == expected
    doc = json.loads(results_json_text(tmp_path / "results.json", results, REQS))
    baseline = {"verified": 2, "failed": 1, "not evaluable": 0, "not exercised": 0}
    assert doc["summary"]["rollup"] == {"requirements": 3, "verified": 0, "failed": 2, "not evaluable": 1,
                                        "not exercised": 0, "baseline": baseline}  # fmt: skip
    assert doc["summary"]["requirement_status"]["R-TRACK"]["status"] == "not evaluable"
    table = verdict_table(results, REQS, colour=False)
    assert "Requirements (non-baseline scenarios): 0 of 3 verified, 2 failed, 1 not evaluable, 0 not exercised" in table
    page = write_html(tmp_path / "report.html", results, REQS, {}).read_text()
    counts = dict(re.findall(r"data-rollup='([a-z ]+)'[^>]*>(\d+)", page))
    assert counts == {"verified": "0", "failed": "2", "not evaluable": "1", "not exercised": "0"}


def test_an_errored_run_leaves_a_requirement_it_does_not_apply_to_unexercised():
    """Only indi_flat (flat, paper) and indi_slope_30 (errored, slope): R-ROLL (slope only) is not evaluable
    through indi_slope_30; with it tagged otherwise it is not exercised (ERR cells of requirements a run's tags
    exclude do not count)."""
    flat, errored = _run().scenarios[0], _run().scenarios[3]
    statuses = rollup(build_view(RunResults([flat, errored]), REQS))
    assert statuses["R-ROLL"]["status"] == "not evaluable"
    retagged = ScenarioResult(errored.scenario_id, {**errored.scenario, "tags": ["paper"]}, None, [], ERROR)
    statuses = rollup(build_view(RunResults([flat, retagged]), REQS))
    assert statuses["R-ROLL"] == {"status": "not exercised", "baseline_status": "not exercised"}


def test_a_failed_requirement_draws_its_limits_on_the_panel_of_its_signal(tmp_path):
    """LND-TD-001 failing: the vZ panel carries dashed lines at -0.5 and +0.5 m/s (and the cross at the worst
    instant); a passing landing draws no limit line."""
    from slopeland.verification.monitors.checked import checked_signals
    from slopeland.verification.monitors.requirements import BUILTIN, load_requirements
    from slopeland.verification.reports.plots import ScenarioPlotter

    (td1,) = [r for r in load_requirements(BUILTIN) if r.id == "LND-TD-001"]
    trace = _trace({"id": "s"})
    failed = Verdict("LND-TD-001", "s", False, -0.3, "m/s", 9.5, "vz_touchdown = -0.8 m/s", "must")
    plotter = ScenarioPlotter()
    cols = plot_signals(trace)
    artists = plotter._mark([failed], cols, {}, {"LND-TD-001": checked_signals(td1)})
    levels = sorted(a.get_ydata()[0] for a in artists if hasattr(a, "get_linestyle") and a.get_linestyle() == "--")
    assert levels == [-0.5, 0.5]
    assert plotter._mark([], cols, {}, {"LND-TD-001": checked_signals(td1)}) == []
    assert plotter.plot(trace, tmp_path / "p.png", [failed], checks={"LND-TD-001": checked_signals(td1)}).is_file()


def test_each_failure_row_opens_its_recording_at_the_worst_instant(tmp_path):
    (tmp_path / "recordings").mkdir()
    (tmp_path / "recordings" / "indi_slope_20.rrd").write_bytes(b"")  # (pid_slope_20 has none)
    page = write_html(tmp_path / "report.html", _run(), REQS, {}).read_text()
    command = "<code class='cmd'>slopeland view recordings/indi_slope_20.rrd <span class='nw'>--at {}</span></code>"
    assert page.count(command.format("9.5")) == 1  # R-VZ
    assert page.count(command.format("9.4")) == 1  # R-ROLL
    # pid_slope_20's R-VZ failure and the three requirements of the errored indi_slope_30: no recording
    assert page.count("<span class='muted'>no recording</span>") == 4


def _legends_over_the_axes(fig) -> list[str]:
    """The legends of ``fig`` (drawn) whose box overlaps an axes' box: where a legend would cover data."""
    renderer = fig.canvas.get_renderer()
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    boxes = [ax.get_window_extent(renderer) for ax in fig.axes if ax.get_visible()]
    return [str(legend.get_window_extent(renderer)) for legend in legends
            if any(legend.get_window_extent(renderer).overlaps(box) for box in boxes)]  # fmt: skip


@pytest.mark.parametrize("failing", [1, 12, 30])
def test_legends_cover_no_data_in_the_overlays_and_the_scenario_plot(tmp_path, failing):
    """Every legend box of an overlay (1, 12, 30 failing landings, two panels) and of the scenario plot lies
    clear of every panel's box."""
    from slopeland.verification.monitors.checked import checked_signals
    from slopeland.verification.monitors.requirements import BUILTIN, load_requirements
    from slopeland.verification.reports.plots import ScenarioPlotter
    from slopeland.verification.reports.requirement_plots import requirement_figure

    by_id = {r.id: r for r in load_requirements(BUILTIN)}
    checks = [*checked_signals(by_id["LND-TD-001"]), *checked_signals(by_id["LND-TRK-001"])]
    rows = [(f"S{k:03d} flight-{k}", _trace({"id": f"flight-{k}"}),
             Verdict("LND-TD-001", f"flight-{k}", False, -0.3, "m/s", 9.5, "too fast", "must"))
            for k in range(failing)]  # fmt: skip
    fig = requirement_figure("LND-TD-001", checks, rows)
    fig.canvas.draw()
    assert len(fig.axes) == 2 and _legends_over_the_axes(fig) == []
    plotter = ScenarioPlotter()
    plotter.plot(_trace({"id": "s"}, alpha_deg=20.0), tmp_path / "s.png")
    assert plotter._fig.legends and _legends_over_the_axes(plotter._fig) == []


@pytest.mark.parametrize("failing", [3, 30])
def test_an_overlay_keeps_its_legend_inside_the_figure_at_any_count(tmp_path, failing):
    """LND-TD-001 failed by 3 and by 30 landings without touchdown (up to FULL_LABELS_MAX named by key and id,
    beyond by key only): every legend entry is drawn inside the PNG, its right-hand and bottom edges background."""
    from PIL import Image

    from slopeland.verification.monitors.checked import checked_signals
    from slopeland.verification.monitors.requirements import BUILTIN, load_requirements
    from slopeland.verification.reports.requirement_plots import plot_requirement

    (td1,) = [r for r in load_requirements(BUILTIN) if r.id == "LND-TD-001"]
    rows = []
    for k in range(failing):
        trace = _trace({"id": f"dispersed-{k:05d}"})
        trace.events["touchdown"] = None
        verdict = Verdict("LND-TD-001", f"dispersed-{k:05d}", False, None, "m/s", None, "no touchdown", "must")
        rows.append((f"S{k + 1:02d} dispersed-{k:05d}", trace, verdict))
    png = np.asarray(Image.open(plot_requirement(tmp_path / "o.png", "LND-TD-001", checked_signals(td1), rows)))
    background = png[0, 0]
    assert (png[:, -3:] == background).all() and (png[-3:, :] == background).all()

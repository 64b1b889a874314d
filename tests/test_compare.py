"""``slopeland compare`` and ``verify --against`` on real verify runs; campaign pass rates against scipy's Wilson.

The expected new and fixed failures are computed here from the two results.json files (cells matched by
requirement and scenario id), not by the code under test. The two runs fly the same scenarios in opposite
order (so the positional S-keys differ) with different requirement sets: NEW loosens LND-TD-001 (its failures
are fixed) and adds a requirement that fails everywhere (new failures, a requirement added).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from conftest import Cli, slopeland_in_process

from slopeland.verification.monitors.requirements import default_requirements_path
from slopeland.verification.reports.compare import RunDoc, compare_runs, comparison_text

FLAT = """
[[scenario]]
id = "flat-indi"
h0_m = 4.0
tags = ["horizontal", "indi"]
controller = { name = "indi" }
"""
SLOPE = """
[[scenario]]
id = "slope20-indi"
slope_deg = 20.0
h0_m = 4.0
tags = ["sloped", "indi"]
controller = { name = "indi" }
"""
EXTRA = """
[EXTRA-001]
title = "Touchdown at once"
text = "Touch down within a millisecond (fails on every landing)."
rationale = "A requirement that fails, to be new in NEW."
severity = "must"
applies_to = ["all"]
unit = "s"
metric = "t_touchdown"
op = "<="
threshold = 0.001
"""


def cells(results: Path) -> set[tuple[str, str]]:
    """Every (requirement, scenario) pair of a results.json."""
    return {(rid, s["id"]) for s in json.loads(results.read_text())["scenarios"] for rid in s["cells"]}


def failing(results: Path) -> dict[tuple[str, str], bool]:
    """(requirement, scenario) -> gating, for every FAIL/ERR cell of a results.json."""
    doc = json.loads(results.read_text())
    must = {r["id"]: r["severity"] == "must" for r in doc["requirements"]}
    return {(rid, s["id"]): must[rid] and not s["baseline"] for s in doc["scenarios"]
            for rid, status in s["cells"].items() if status in ("FAIL", "ERR")}  # fmt: skip


pytestmark = pytest.mark.xdist_group("compare")
"""Under pytest-xdist every test of this file runs on one worker: its module-scoped runs fly once."""


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("compare")
    (tmp / "base.toml").write_text(FLAT + SLOPE)
    (tmp / "new.toml").write_text(SLOPE + FLAT)
    landing = (default_requirements_path() / "landing.toml").read_text()
    loose = landing.replace(
        'metric = "vz_touchdown"\nop = "abs<="\nthreshold = 0.5',
        'metric = "vz_touchdown"\nop = "abs<="\nthreshold = 50.0',
    )
    assert loose != landing
    (tmp / "loose.toml").write_text(loose)
    (tmp / "extra.toml").write_text(EXTRA)
    fast = ("--no-plots", "--no-rrd", "--jobs", "2")
    base = slopeland_in_process("verify", "--scenarios", str(tmp / "base.toml"), "--out", str(tmp / "base"), *fast)
    assert base.returncode in (0, 1), base.stderr
    new = slopeland_in_process("verify", "--scenarios", tmp / "new.toml", "--requirements", tmp / "loose.toml",
                               "--requirements", tmp / "extra.toml", "--out", tmp / "new", *fast)  # fmt: skip
    assert new.returncode in (0, 1), new.stderr
    return tmp / "base" / "results.json", tmp / "new" / "results.json"


def test_compare_lists_exactly_the_new_and_fixed_failures(
    slopeland: Cli, runs: tuple[Path, Path], tmp_path: Path
) -> None:
    base, new = runs
    before, after = failing(base), failing(new)
    expected_new = sorted(set(after) - set(before))
    expected_fixed = sorted(k for k in before if k in cells(new) and k not in after)
    assert any(r == "EXTRA-001" for r, _ in expected_new) and any(r == "LND-TD-001" for r, _ in expected_fixed)
    proc = slopeland("compare", str(base), str(new), "--out", str(tmp_path))
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert sorted((c["requirement_id"], c["scenario_id"]) for c in doc["new_failures"]) == expected_new
    assert sorted((c["requirement_id"], c["scenario_id"]) for c in doc["fixed_failures"]) == expected_fixed
    assert doc["requirements_added"] == ["EXTRA-001"] and doc["scenarios_added"] == doc["scenarios_removed"] == []
    assert proc.returncode == (1 if any(after[k] for k in expected_new) else 0) == 1, proc.stdout + proc.stderr
    assert "EXTRA-001" in proc.stdout and (tmp_path / "compare.html").read_text().count("<tr>") >= len(expected_new)


def test_compare_with_itself_is_empty_and_exit_0(slopeland: Cli, runs: tuple[Path, Path]) -> None:
    base, _ = runs
    proc = slopeland("compare", str(base), str(base))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "new failures (0): none" in proc.stdout and "fixed failures (0): none" in proc.stdout


def test_verify_against_exits_with_the_comparison(slopeland: Cli, runs: tuple[Path, Path], tmp_path: Path) -> None:
    base, _ = runs
    spec = tmp_path / "s.toml"
    spec.write_text(FLAT)
    extra = tmp_path / "extra.toml"
    extra.write_text(EXTRA)
    proc = slopeland("verify", "--scenarios", str(spec), "--requirements", "builtin", "--requirements", str(extra),
                     "--against", str(base), "--out", str(tmp_path / "out"), "--no-plots", "--no-rrd")  # fmt: skip
    assert proc.returncode == 1, proc.stdout + proc.stderr  # EXTRA-001 fails on flat-indi: new and gating
    doc = json.loads((tmp_path / "out" / "compare.json").read_text())
    assert [(c["requirement_id"], c["scenario_id"]) for c in doc["new_failures"]] == [("EXTRA-001", "flat-indi")]
    assert doc["scenarios_removed"] == ["slope20-indi"]
    reports = next(line for line in proc.stdout.splitlines() if line.startswith("reports: "))
    assert "compare.html" in reports and "compare.json" in reports  # the run says where its comparison is
    page = (tmp_path / "out" / "report.html").read_text()
    assert "<a href='compare.html'>compare.html</a>" in page and "1 new failure(s), 0 fixed" in page
    changed = re.findall(r"<td class='cell [^']* changed'[^>]*title='([^']*)'", page)
    assert len(changed) == 1 and "EXTRA-001 on flat-indi" in changed[0] and "new failure against BASE" in changed[0]


def test_compare_reads_a_schema_1_1_results_file(slopeland: Cli, runs: tuple[Path, Path], tmp_path: Path) -> None:
    """A results.json of slopeland before schema 1.2 (no plant_warnings, conformance, flown parameters, none of
    1.3's requirement excludes, and 1.4's keys by position)."""
    base, new = runs
    old = json.loads(base.read_text())
    assert old["schema_version"] == "1.4"
    old["schema_version"] = "1.1"
    for key in ("plant_warnings", "conformance"):
        del old[key]
    for requirement in old["requirements"]:
        del requirement["excludes"]
    for position, scenario in enumerate(old["scenarios"], start=1):
        del scenario["scenario"]["plant_parameters_flown"]
        scenario["key"] = f"S{position:02d}"
    (tmp_path / "old.json").write_text(json.dumps(old))
    mixed = slopeland("compare", str(tmp_path / "old.json"), str(base))
    assert mixed.returncode == 0 and "new failures (0): none" in mixed.stdout, mixed.stdout + mixed.stderr
    expected = slopeland("compare", str(base), str(new))
    got = slopeland("compare", str(tmp_path / "old.json"), str(new))

    def pairs(text: str) -> str:  # (the signals and the settings behind them: the old file kept neither beside it)
        return text.split("signals of the changed pairs")[0]

    assert pairs(got.stdout) == pairs(expected.stdout.replace(str(base), str(tmp_path / "old.json")))
    assert got.stdout.splitlines()[-1] == expected.stdout.splitlines()[-1]


@pytest.mark.parametrize(
    ("content", "message"),
    [("{not json", "not valid JSON"), ('{"a": 1}', "not a slopeland results.json"),
     ('{"schema_version": "2.0", "scenarios": []}', "schema_version 2.0 is not supported")],
    ids=["not-json", "not-results", "schema"],
)  # fmt: skip
def test_bad_input_is_one_line_exit_2(
    slopeland: Cli, runs: tuple[Path, Path], tmp_path: Path, content: str, message: str
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    proc = slopeland("compare", str(runs[0]), str(bad))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and message in lines[0] and str(bad) in lines[0]


def _wilson(k: int, n: int) -> tuple[float, float]:
    from scipy.stats import binomtest  # (1.8 s to import: only on the worker that needs it, not at collection)

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return ci.low, ci.high


@pytest.mark.parametrize(("base", "new", "flagged"), [((90, 100), (50, 100), True), ((90, 100), (84, 100), False),
                                                      ((50, 100), (90, 100), True)])  # fmt: skip
def test_campaign_rates_are_flagged_when_the_wilson_intervals_do_not_overlap(base, new, flagged) -> None:
    from slopeland.verification.campaign.wilson import wilson_interval

    req = {"R-1": {"id": "R-1", "severity": "must"}}
    result = compare_runs(RunDoc("a", "campaign", req, [], rates={"R-1": base}),
                          RunDoc("b", "campaign", req, [], rates={"R-1": new}), interval=wilson_interval)  # fmt: skip
    (rate,) = result.rates
    lo_b, hi_b = _wilson(*base)
    lo_n, hi_n = _wilson(*new)
    assert rate.flagged == flagged == (hi_n < lo_b or lo_n > hi_b)
    assert result.exit_code == (1 if hi_n < lo_b else 0)
    assert rate.delta_pp == pytest.approx(new[0] - base[0])  # (of 100: points are landings)
    assert rate.direction == ("down" if hi_n < lo_b else "up" if lo_n > hi_b else "same")
    assert f"{rate.delta_pp:+.1f} pp, {rate.direction}" in comparison_text(result)


def test_two_campaigns_of_different_specs_are_refused_and_of_one_spec_compared_draw_by_draw() -> None:
    """Landings are matched by draw index, so the draws must be the same spec's: another spec identity is one line."""
    from slopeland.errors import ConfigError
    from slopeland.verification.campaign.wilson import wilson_interval

    req = {"R-1": {"id": "R-1", "severity": "must"}}
    a = RunDoc(
        "a.json", "campaign", req, [], rates={"R-1": (1, 100)}, campaign={"name": "d", "spec_identity": "0" * 64}
    )
    b = RunDoc(
        "b.json", "campaign", req, [], rates={"R-1": (100, 100)}, campaign={"name": "e", "spec_identity": "1" * 64}
    )
    with pytest.raises(ConfigError, match=r"^b.json: campaign e \(spec identity 111111111111\) is not the campaign d"):
        compare_runs(a, b, interval=wilson_interval)
    same = RunDoc("c.json", "campaign", req, [], rates={"R-1": (100, 100)}, campaign=a.campaign)
    (rate,) = compare_runs(a, same, interval=wilson_interval).rates
    assert rate.direction == "up" and rate.delta_pp == pytest.approx(99.0)


def test_a_fixed_failure_is_listed_once_and_the_page_gives_each_change_its_delta(tmp_path: Path) -> None:
    """BASE fails R-1 on s by -0.3, NEW passes it by +0.2: a fixed failure only (it was also listed as a margin
    change), and compare.html's row gives the delta +0.50; a pair that moved beyond tolerance but kept passing is
    a margin change with its delta."""
    from slopeland.verification.campaign.wilson import wilson_interval
    from slopeland.verification.reports.compare import Pair
    from slopeland.verification.reports.compare_html import write_comparison

    req = {"R-1": {"id": "R-1", "severity": "must", "threshold": 1.0}}
    base = RunDoc("a", "verify", req, ["s", "t"], pairs={("R-1", "s"): Pair("FAIL", -0.3, "m", True, "low"),
                                                          ("R-1", "t"): Pair("PASS", 0.9, "m", True, "")})  # fmt: skip
    new = RunDoc("b", "verify", req, ["s", "t"], pairs={("R-1", "s"): Pair("PASS", 0.2, "m", True, ""),
                                                         ("R-1", "t"): Pair("PASS", 0.4, "m", True, "")})  # fmt: skip
    result = compare_runs(base, new, interval=wilson_interval)
    assert [c.scenario_id for c in result.fixed_failures] == ["s"]
    assert [c.scenario_id for c in result.margin_changes] == ["t"]
    page = write_comparison(tmp_path, result)[1].read_text()
    assert "<th>delta</th>" in page and "<td class='num'>+0.50</td>" in page and "<td class='num'>-0.50</td>" in page


def _interpolated(t: list[float], x: list[float], at: float) -> float:
    """Linear interpolation by hand (an implementation independent of numpy.interp)."""
    import bisect

    j = bisect.bisect_right(t, at)
    if j == 0:
        return x[0]
    if j == len(t):
        return x[-1]
    w = (at - t[j - 1]) / (t[j] - t[j - 1])
    return x[j - 1] + w * (x[j] - x[j - 1])


def _largest_difference(base_trace: Path, new_trace: Path, signal: str) -> float:
    from slopeland.verification.cosim.trace import Trace, signal_columns

    a = signal_columns(Trace.from_parquet(base_trace).columns)
    b = signal_columns(Trace.from_parquet(new_trace).columns)
    tb, xb = b["t"].tolist(), b[signal].tolist()
    end = min(a["t"][-1], tb[-1])
    return max(abs(_interpolated(tb, xb, ta) - xa) for ta, xa in zip(a["t"].tolist(), a[signal].tolist(), strict=True)
               if ta <= end + 1e-12)  # fmt: skip


@pytest.fixture(scope="module")
def gains(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same landing flown by the paper's INDI with its default k1 and with k1 = 3 /s (``--against`` the first)."""
    tmp = tmp_path_factory.mktemp("gains")
    (tmp / "base.toml").write_text(SLOPE.replace("slope_deg = 20.0", "slope_deg = 10.0"))
    (tmp / "new.toml").write_text(SLOPE.replace("slope_deg = 20.0", "slope_deg = 10.0").replace(
        'controller = { name = "indi" }', 'controller = { name = "indi", k1_per_s = 3.0 }'))  # fmt: skip
    for side, against in (("base", ()), ("new", ("--against", tmp / "base" / "results.json"))):
        done = slopeland_in_process("verify", "--scenarios", tmp / f"{side}.toml", "--out", tmp / side, "--no-plots",
                                    "--no-rrd", "--jobs", "1", *against)  # fmt: skip
        assert done.returncode in (0, 1), done.stderr
    return tmp / "base" / "results.json", tmp / "new" / "results.json"


def test_two_controllers_compare_signal_by_signal_with_the_largest_difference(slopeland: Cli, gains, tmp_path) -> None:
    base, new = gains
    done = slopeland("compare", base, new, "--out", tmp_path / "cmp")
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    changed = {(c["requirement_id"], c["scenario_id"]) for k in ("new_failures", "fixed_failures", "margin_changes")
               for c in doc[k]}  # fmt: skip
    assert ("LND-TD-001", "slope20-indi") in changed, done.stdout
    signals = {(d["requirement_id"], d["signal"]): d for d in doc["signals"]}
    assert {rid for rid, _ in signals} == {rid for rid, _ in changed}  # every changed pair's signals compared
    vz = signals["LND-TD-001", "vZ"]  # |vz_touchdown| <= 0.5 reads vZ
    trace = "traces/slope20-indi.parquet"
    assert vz["max_abs_diff"] == pytest.approx(_largest_difference(base.parent / trace, new.parent / trace, "vZ"),
                                               rel=1e-12)  # fmt: skip
    assert vz["within"] is False and (tmp_path / "cmp" / vz["plot"]).is_file()
    assert {"what": "scenario slope20-indi: controller_resolved.k1_per_s", "base": 1.0, "new": 3.0} in \
        doc["configuration"]  # fmt: skip
    assert "largest |NEW - BASE|" in done.stdout and "controller_resolved.k1_per_s: 1.0 -> 3.0" in done.stdout
    page = (tmp_path / "cmp" / "compare.html").read_text()
    assert "Signals of the changed pairs" in page and page.count("<img ") == len({d["plot"] for d in doc["signals"]})
    loose = slopeland("compare", base, new, "--signal-atol", "vZ=100")  # (no --out: the terminal says it)
    assert loose.returncode == done.returncode
    lines = [x.split() for x in loose.stdout.splitlines() if x.startswith("  LND-TD-001")]
    assert [x[-1] for x in lines if x[2] == "vZ"] == ["within"]


def test_identical_traces_are_within_and_a_missing_trace_is_said(slopeland: Cli, gains, tmp_path) -> None:
    import shutil

    base, new = gains
    copy = tmp_path / "copy"
    shutil.copytree(new.parent, copy)
    same = slopeland("compare", new, copy / "results.json")  # the same landings: nothing changed
    assert "signals of the changed pairs" not in same.stdout and same.returncode == 0
    (copy / "traces" / "slope20-indi.parquet").unlink()
    done = slopeland("compare", base, copy / "results.json", "--out", tmp_path / "cmp")
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert doc["signals"] == [] and {m["missing"] for m in doc["signals_missing"]} == {"NEW"}
    assert "no signal comparison: NEW kept no trace" in done.stdout


@pytest.mark.parametrize("value", ["-1", "nan", "vZ=", "=1", "v Z=1", "vZ=x"])
def test_a_bad_signal_tolerance_is_one_line_exit_2(slopeland: Cli, gains, value: str) -> None:
    base, new = gains
    done = slopeland("compare", base, new, f"--signal-atol={value}")
    assert done.returncode == 2 and done.stderr.strip().count("\n") == 0 and "--signal-atol" in done.stderr


def test_verify_against_draws_the_signal_overlays_it_claims(gains) -> None:
    out = gains[1].parent  # (NEW was flown with --against BASE)
    doc = json.loads((out / "compare.json").read_text())
    plots = sorted({d["plot"] for d in doc["signals"] if d["plot"]})
    assert plots and all((out / p).is_file() for p in plots)
    assert set(plots) <= set(json.loads((out / "outputs.json").read_text())["written"])  # slopeland's own files

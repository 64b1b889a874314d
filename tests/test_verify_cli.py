"""`slopeland verify` end to end: exit codes, baseline handling, output files, bad input."""

from __future__ import annotations

import json
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import Cli

FLAT = """
[[scenario]]
id = "flat-indi"
setpoint_per_s = -0.2
h0_m = 4.0
tags = ["horizontal", "indi"]
controller = { name = "indi" }
"""
SLOPE_INDI = """
[[scenario]]
id = "slope20-indi"
slope_deg = 20.0
h0_m = 4.0
tags = ["sloped", "indi"]
controller = { name = "indi" }
"""
SLOPE_BASELINE = """
[[scenario]]
id = "slope20-pid"
slope_deg = 20.0
h0_m = 4.0
tags = ["sloped", "pid", "baseline"]
controller = { name = "pid" }
"""


def verify(slopeland: Cli, tmp_path: Path, scenarios: str, *extra: str) -> tuple[subprocess.CompletedProcess, Path]:
    """``slopeland verify`` of ``scenarios`` (TOML text) in this process (conftest.py's fixture)."""
    spec = tmp_path / "scenarios.toml"
    spec.write_text(scenarios)
    out = tmp_path / "out"
    return slopeland("verify", "--scenarios", spec, "--out", out, *extra), out


def gating_from_json(out: Path) -> list[tuple[str, str]]:
    """Failed must verdicts on non-baseline scenarios, recomputed from results.json."""
    results = json.loads((out / "results.json").read_text())
    return [
        (v["requirement_id"], s["id"])
        for s in results["scenarios"]
        if not s["baseline"]
        for v in s["verdicts"]
        if v["severity"] == "must" and not v["passed"]
    ]


def test_passing_set_exits_0_and_writes_every_output(slopeland: Cli, tmp_path: Path) -> None:
    proc, out = verify(slopeland, tmp_path, FLAT + SLOPE_BASELINE, "--jobs", "2")
    assert gating_from_json(out) == []
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("junit.xml", "results.json", "report.html"):
        assert (out / name).is_file(), name
    for sid in ("flat-indi", "slope20-pid"):
        assert (out / "traces" / f"{sid}.parquet").is_file()
        assert (out / "recordings" / f"{sid}.rrd").is_file()
    docs = (Path(__file__).resolve().parents[1] / "docs" / "recordings.md").read_text()
    (glob,) = re.findall(r"slopeland view out/verify/(\S+)", docs)  # the documented command finds them all
    assert sorted(out.glob(glob)) == sorted(
        out / s["recording"] for s in json.loads((out / "results.json").read_text())["scenarios"]
    )
    assert list((out / "plots").glob("*.png"))
    page = (out / "report.html").read_text()
    assert "<img src='data:image/png;base64," in page and "<img src='plots/" not in page  # self-contained
    suites = ET.parse(out / "junit.xml").getroot().iter("testsuite")
    cases = [c for s in suites for c in s.iter("testcase") if c.find("skipped") is None]  # (n/a: no verdict)
    results = json.loads((out / "results.json").read_text())
    assert len(cases) == sum(len(s["verdicts"]) for s in results["scenarios"])
    assert results["provenance"]["fmu_sha256"]
    # the baseline scenario fails must requirements (hard touchdown on the slope) without setting the exit code
    baseline = next(s for s in results["scenarios"] if s["id"] == "slope20-pid")
    assert any(v["severity"] == "must" and not v["passed"] for v in baseline["verdicts"])


def test_failing_must_requirement_exits_1(slopeland: Cli, tmp_path: Path) -> None:
    proc, out = verify(slopeland, tmp_path, FLAT + SLOPE_INDI, "--jobs", "1", "--no-plots", "--no-rrd")
    failures = gating_from_json(out)
    assert failures, "the paper's drift law lands hard on a 20 deg slope"
    assert proc.returncode == 1
    assert all(sid == "slope20-indi" for _, sid in failures)
    table = proc.stdout
    assert "slope20-indi" in table and "FAIL" in table


@pytest.mark.parametrize(
    ("scenarios", "requirements", "message"),
    [
        ("[[scenario]]\nid = 'x'\nslope_deg = 95.0\n", None, "slope_deg"),
        ("[[scenario]]\nid = 'x'\ncontroller = { name = 'indi', k9 = 1 }\n", None, "k9"),
        ("[[scenario]]\nid = 'x'\ncontroller = { name = 'nosuch' }\n", None, "nosuch"),
        (
            FLAT,
            "[R-1]\ntitle='t'\ntext='t'\nrationale='r'\nseverity='must'\napplies_to=['nosuchtag']\n"
            "unit='m'\nmetric='y_drift'\nop='abs<='\nthreshold=1.0\n",
            "nosuchtag",
        ),
        (
            FLAT,
            "[R-1]\ntitle='t'\ntext='t'\nrationale='r'\nseverity='must'\napplies_to=['all']\n"
            "unit='m'\nformula='always (vzz <= 1)'\n",
            "vzz",
        ),
        (FLAT, "[R-1\n", "TOML"),
    ],
    ids=["slope-range", "unknown-controller-key", "unknown-controller", "unknown-tag", "unknown-signal", "toml"],
)
def test_bad_input_exits_2_with_one_line(
    slopeland: Cli, tmp_path: Path, scenarios: str, requirements: str | None, message: str
) -> None:
    extra: list[str] = []
    if requirements is not None:
        req = tmp_path / "reqs.toml"
        req.write_text(requirements)
        extra = ["--requirements", str(req)]
    proc, out = verify(slopeland, tmp_path, scenarios, *extra)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert message in lines[0]
    assert not (out / "results.json").exists()

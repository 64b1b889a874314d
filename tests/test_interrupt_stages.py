"""SIGTERM at each named stage of verify, campaign and falsify ends with partial reports and exit 143.

The commands stop at a stage through the test hook ``SLOPELAND_TEST_PAUSE_AT`` (they write
``SLOPELAND_TEST_PAUSE_FILE`` on arrival and wait there): the signal lands at a known instant, never after a sleep.
The promise tested: after the output folder is owned, an interrupt at any instant leaves the partial reports of
what finished, no traceback, the lock released, and nothing outside the folder.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SET = "".join(
    f'[[scenario]]\nid = "s{i}"\nh0_m = 2.0\nduration_s = 2.0\ncontroller = {{ name = "indi" }}\n' for i in range(3)
)
CAMPAIGN = """[campaign]
name = "stages"
samples = 4
seed = 3
time_limit_s = 60.0
[output]
keep_worst = 1
keep_failures = 0
recordings = false
[base]
h0_m = 2.0
duration_s = 2.0
[[dispersion]]
field = "slope_deg"
kind = "uniform"
low = 0.0
high = 5.0
"""
FALSIFY = (
    CAMPAIGN
    + """[falsify]
budget = 6
optimizer = "random"
stop = "budget"
"""
)
WAIT_S = 120.0
"""How long a command may take to reach its stage: a command that never arrives is a hang (the test fails), not a
timing oracle."""


def _command(kind: str, folder: Path) -> list[str]:
    if kind == "verify":
        (folder / "set.toml").write_text(SET)
        return ["verify", "--scenarios", "set.toml", "--jobs", "1", "--no-plots", "--no-rrd", "--out", "out"]
    if kind == "campaign":
        (folder / "c.toml").write_text(CAMPAIGN)
        return ["campaign", "c.toml", "--jobs", "1", "--no-rrd", "--out", "out"]  # plots: of a partial campaign too
    (folder / "f.toml").write_text(FALSIFY)
    return ["falsify", "f.toml", "--only", "LND-TD-001", "--jobs", "1", "--no-plots", "--no-rrd", "--out", "out"]


def _partial(kind: str, out: Path) -> bool:
    """What the command's partial outputs say: ``partial``/``interrupted`` set in its summary file."""
    if kind == "verify":
        return json.loads((out / "results.json").read_text())["partial"] is True
    if kind == "campaign":
        return json.loads((out / "summary.json").read_text())["partial"] is True
    return json.loads((out / "falsify.json").read_text())["interrupted"] == "SIGTERM"


STAGES = [("verify", s) for s in ("owned", "planned", "flying", "reports")] + [
    ("campaign", s) for s in ("owned", "planned", "flying", "tail", "reports")
] + [("falsify", s) for s in ("owned", "planned", "flying", "tail")]  # fmt: skip


@pytest.mark.parametrize(("kind", "stage"), STAGES, ids=[f"{k}-{s}" for k, s in STAGES])
def test_sigterm_at_each_named_stage_writes_partial_reports(tmp_path: Path, kind: str, stage: str):
    marker = tmp_path / "paused"
    env = {**os.environ, "SLOPELAND_TEST_PAUSE_AT": stage, "SLOPELAND_TEST_PAUSE_FILE": str(marker),
           "TMPDIR": str(tmp_path)}  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-m", "slopeland.verification.cli", *_command(kind, tmp_path)],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    deadline = time.monotonic() + WAIT_S
    while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    if not marker.exists():
        proc.kill()
        stdout, stderr = proc.communicate()
        pytest.fail(f"{kind} never reached stage {stage!r} (exit {proc.returncode}):\n{stdout}\n{stderr}")
    os.killpg(proc.pid, signal.SIGTERM)  # as a terminal or a batch system would: the whole process group
    stdout, stderr = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 143, (stdout, stderr)
    assert "Traceback" not in stderr, stderr
    assert _partial(kind, tmp_path / "out"), stdout
    assert not (tmp_path / "out" / ".slopeland.lock").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["out", "paused", next(p.name for p in tmp_path.iterdir() if p.suffix == ".toml")]
    )  # nothing else written, TMPDIR left empty

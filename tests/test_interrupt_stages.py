"""SIGTERM at each named stage of verify, campaign and falsify ends with partial reports and exit 143.

The commands stop at a stage through the test hook ``SLOPELAND_TEST_PAUSE_AT`` (tests/falsify_support.py): the
signal lands at a known instant, never after a sleep, and goes to the whole process group. The promise tested: after
the output folder is owned, an interrupt at any instant leaves the partial reports of what finished, no traceback,
the lock released, and nothing outside the folder. Each run is small (three or four landings of 2 s, one
requirement); a campaign's partial reports are drawn with plots at the owned, planned and flying stages, the stages
past its sweep fly without (the same path). falsify's ``flying`` stage is held by
test_falsify.py::test_sigterm_writes_a_partial_summary_exits_143_and_resumes (the same promise, the signal sent to the
command alone with its worker alive, and the search resumed to the uninterrupted records)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from falsify_support import MARKER, signal_at_stage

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
ONLY = ["--only", "LND-DRF-001"]
"""One built-in requirement: every command's report (and a campaign's figures) is drawn for it alone."""
WITHOUT_PLOTS = {"tail", "reports"}
"""The campaign stages past the sweep: the same signal path with or without plots, flown without."""
SERIAL = {"campaign", "falsify"}
"""The commands flown in their own process (``--serial``): campaign and falsify end through the same engine and
interrupt guard as verify, which has no ``--serial`` and flies on a worker (``--jobs 1``), so the signal also lands
with a live worker in the process group at verify's ``flying`` stage. falsify's SIGTERM to the command alone, with
its worker alive, is test_falsify.py::test_sigterm_writes_a_partial_summary_exits_143_and_resumes."""


def _command(kind: str, stage: str, folder: Path) -> list[str]:
    where = ["--serial"] if kind in SERIAL else ["--jobs", "1"]
    shared = [*ONLY, *where, "--no-rrd", "--out", "out"]
    if kind == "verify":
        (folder / "set.toml").write_text(SET)
        return ["verify", "--scenarios", "set.toml", *shared, "--no-plots"]
    if kind == "campaign":
        (folder / "c.toml").write_text(CAMPAIGN)
        return ["campaign", "c.toml", *shared, *(["--no-plots"] if stage in WITHOUT_PLOTS else [])]
    (folder / "f.toml").write_text(FALSIFY)
    return ["falsify", "f.toml", *shared, "--no-plots"]


def _partial(kind: str, out: Path) -> bool:
    """What the command's partial outputs say: ``partial``/``interrupted`` set in its summary file."""
    if kind == "verify":
        return json.loads((out / "results.json").read_text())["partial"] is True
    if kind == "campaign":
        return json.loads((out / "summary.json").read_text())["partial"] is True
    return json.loads((out / "falsify.json").read_text())["interrupted"] == "SIGTERM"


STAGES = [("verify", s) for s in ("owned", "planned", "flying", "reports")] + [
    ("campaign", s) for s in ("owned", "planned", "flying", "tail", "reports")
] + [("falsify", s) for s in ("owned", "planned", "tail")]  # fmt: skip


@pytest.mark.parametrize(("kind", "stage"), STAGES, ids=[f"{k}-{s}" for k, s in STAGES])
def test_sigterm_at_each_named_stage_writes_partial_reports(tmp_path: Path, kind: str, stage: str):
    args = _command(kind, stage, tmp_path)
    inputs = sorted(p.name for p in tmp_path.iterdir())
    ended = signal_at_stage(args, tmp_path, stage)
    assert ended.returncode == 143, (ended.stdout, ended.stderr)
    assert "Traceback" not in ended.stderr, ended.stderr
    assert _partial(kind, tmp_path / "out"), ended.stdout
    assert not (tmp_path / "out" / ".slopeland.lock").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*inputs, "out", MARKER])  # TMPDIR left empty

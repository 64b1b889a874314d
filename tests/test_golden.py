"""The golden baseline (tests/golden/, tests/golden_support.py): `make verify` and a 60-landing `dispersed`
campaign give the verdicts, margins, metrics and traces recorded there. A change that moves them on purpose
regenerates the files (``python tests/golden_support.py --write``) in its own commit, saying what moved and why."""

from __future__ import annotations

import json

import pytest
from golden_support import RUNS, differences, load_golden, normalise, normalise_junit, snapshot

pytestmark = pytest.mark.xdist_group("default-verify")


@pytest.mark.parametrize("name", sorted(RUNS))
def test_run_matches_the_golden_baseline(name, tmp_path, default_verify):
    golden = load_golden(name)
    if name == "verify":  # the session's one `make verify` run (conftest.py), flown as run_verify flies it
        code, out = default_verify
        snap = {"exit_code": code, **snapshot(out)}
    else:
        snap = RUNS[name](tmp_path / name)
    actual = json.loads(json.dumps(snap))  # the file's JSON form (tuples as lists)
    diff = differences(golden, actual)
    assert not diff, f"{name} moved from tests/golden/{name}.json:\n" + "\n".join(diff)
    assert golden["traces"], "the golden run kept no trace"


def test_the_normaliser_drops_machine_values_and_paths_only(tmp_path):
    doc = {
        "provenance": {"git_commit": "abc"},
        "timings_s": {"total": 1.0},
        "campaign": {"fmu_sha256": "f00", "requirements_sha256": "keep", "spec_path": f"{tmp_path}/spec.toml"},
        "scenarios": [{"metrics": {"wall_s": 0.02, "vz_touchdown": -0.21}}],
    }
    assert normalise(doc, tmp_path) == {
        "campaign": {"fmu_sha256": "<build>", "requirements_sha256": "keep", "spec_path": "<out>/spec.toml"},
        "scenarios": [{"metrics": {"vz_touchdown": -0.21}}],
    }
    assert normalise_junit('<testcase name="x" time="0.01" value="a"/>', tmp_path) == '<testcase name="x" value="a"/>'


def test_differences_name_every_moved_value():
    base = {"scenarios": [{"id": "a", "metrics": {"vz": -0.2}}, {"id": "b"}], "summary": {"exit_code": 1}}
    moved = json.loads(json.dumps(base))
    moved["scenarios"][0]["metrics"]["vz"] = -0.2000001
    moved["summary"]["exit_code"] = 0
    moved["summary"]["new_key"] = 1
    assert differences(base, moved) == [
        ".scenarios[0].metrics.vz: '-0.2' != '-0.2000001'",
        ".summary.exit_code: '1' != '0'",
        ".summary.new_key: new",
    ]
    assert differences(base, base) == []

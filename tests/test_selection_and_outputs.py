"""Selecting what to verify (``--only``, ``--tags``, ``-k``) and the output folder's manifest (never two runs mixed)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from conftest import Cli

from slopeland.errors import ConfigError
from slopeland.verification.monitors.selection import keyword_matcher, split_list
from slopeland.verification.outdir import LOCK_NAME
from slopeland.verification.reports.manifest import MANIFEST_NAME, OutputFolder

IDS = ["paper-slope20-indi", "paper-slope20-indi-driftoff", "paper-flat-sp0.1-pid", "sense-noise-slope20-indi"]


@pytest.mark.parametrize(
    ("expression", "selected"),
    [
        ("slope20", {0, 1, 3}),
        ("SLOPE20 and not driftoff", {0, 3}),
        ("pid or noise", {2, 3}),
        ("not (paper and slope20)", {2, 3}),
        ("paper and (pid or driftoff)", {1, 2}),
        ("sp0.1-pid", {2}),
    ],
)
def test_keyword_expressions_match_substrings_of_scenario_ids(expression: str, selected: set[int]) -> None:
    match = keyword_matcher(expression)
    assert {i for i, sid in enumerate(IDS) if match(sid)} == selected


@pytest.mark.parametrize("expression", ["", "slope and", "(slope", "slope)", "not", "and slope", "a b"])
def test_malformed_keyword_expressions_are_bad_input(expression: str) -> None:
    with pytest.raises(ConfigError, match="-k"):
        keyword_matcher(expression)


def test_list_options_split_on_commas_and_repeats() -> None:
    assert split_list(["LND-TD-001,LND-TD-002", " LND-DRF-001 "]) == ("LND-TD-001", "LND-TD-002", "LND-DRF-001")
    assert split_list(None) == ()


def test_the_manifest_deletes_exactly_what_slopeland_wrote(tmp_path: Path) -> None:
    out = tmp_path / "out"
    (out / "traces").mkdir(parents=True)
    for name in ("results.json", "traces/a.parquet", "traces/b.parquet", "notes.txt", "traces/mine.parquet"):
        (out / name).write_text("x")
    first = OutputFolder.open(out)
    first.record([out / "results.json", out / "traces/a.parquet", "traces/b.parquet", "/etc/passwd"])
    assert json.loads((out / MANIFEST_NAME).read_text())["written"] == [
        "results.json",
        "traces/a.parquet",
        "traces/b.parquet",
    ]  # fmt: skip (not the file outside)
    second = OutputFolder.open(out)
    second.clear()
    left = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
    assert left == sorted([MANIFEST_NAME, "notes.txt", "traces", "traces/mine.parquet"])  # another's trace stays


def test_a_foreign_folder_is_refused_unless_overwrite_and_then_nothing_of_it_is_deleted(tmp_path: Path) -> None:
    out = tmp_path / "mine"
    (out / "plots").mkdir(parents=True)
    (out / "thesis.tex").write_text("x")
    (out / "plots" / "S01_x.png").write_text("holiday")
    with pytest.raises(ConfigError, match=r"not empty.*--overwrite"):
        OutputFolder.open(out).claim(["results.json"], survey=True)
    with pytest.raises(ConfigError, match=r"holds 1 file\(s\) slopeland did not write where this run writes: "
                       r"plots/S01_x\.png; .* --overwrite"):  # fmt: skip
        OutputFolder.open(out).claim(["plots/S01_x.png"])
    folder = OutputFolder.open(out, overwrite=True)
    folder.claim(["results.json", "plots/S01_x.png"], survey=True)
    assert folder.foreign == ["plots/S01_x.png", "thesis.tex"] and folder.replaced == ["plots/S01_x.png"]
    folder.clear()
    assert sorted(p.name for p in out.rglob("*")) == sorted([MANIFEST_NAME, "S01_x.png", "plots", "thesis.tex"])
    assert (out / "plots" / "S01_x.png").read_text() == "holiday"


FLAT = """
[[scenario]]
id = "flat-indi"
h0_m = 3.0
tags = ["horizontal", "indi"]
controller = { name = "indi" }
"""
SLOPE = """
[[scenario]]
id = "slope20-indi"
slope_deg = 20.0
h0_m = 3.0
tags = ["sloped", "indi"]
controller = { name = "indi" }
"""


def verify(slopeland: Cli, spec: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    """``slopeland verify`` in this process (conftest.py's fixture), two worker processes."""
    return slopeland("verify", "--scenarios", spec, "--out", out, "--jobs", "2", *extra)


def test_rerun_into_the_same_out_leaves_no_file_of_the_earlier_run(slopeland: Cli, tmp_path: Path) -> None:
    spec = tmp_path / "set.toml"
    spec.write_text(FLAT + SLOPE)
    out = tmp_path / "out"
    first = verify(slopeland, spec, out)
    assert first.returncode in (0, 1), first.stderr
    assert (out / "traces" / "slope20-indi.parquet").is_file() and (out / "recordings" / "slope20-indi.rrd").is_file()
    (out / "my-notes.txt").write_text("kept")
    # the second run draws and records nothing: every plot and recording of the first must still go
    second = verify(slopeland, spec, out, "-k", "flat", "--only", "LND-TD-001,LND-TD-005", "--no-plots", "--no-rrd")
    assert second.returncode in (0, 1), second.stderr
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert not [f for f in files if "slope20" in f], files
    assert "my-notes.txt" in files
    listed = set(json.loads((out / MANIFEST_NAME).read_text())["written"])
    assert listed == set(files) - {"my-notes.txt", MANIFEST_NAME} and LOCK_NAME not in files  # no lock left
    doc = json.loads((out / "results.json").read_text())
    assert [s["id"] for s in doc["scenarios"]] == ["flat-indi"]
    assert [r["id"] for r in doc["requirements"]] == ["LND-TD-001", "LND-TD-005"]
    assert {v["requirement_id"] for v in doc["scenarios"][0]["verdicts"]} == {"LND-TD-001", "LND-TD-005"}


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (("-k", "nosuchscenario"), "nothing to verify"),
        (("--tags", "sloped", "-k", "flat"), "nothing to verify"),
        (("--only", "LND-TD-999"), "unknown requirement 'LND-TD-999'"),
        (("--tags", "slopedd"), "no scenario has tag 'slopedd' (did you mean 'sloped'?)"),
        (("-k", "flat and"), "-k 'flat and'"),
    ],
    ids=["k-empty", "tags-and-k-empty", "unknown-id", "unknown-tag", "bad-expression"],
)
def test_selection_errors_exit_2_with_one_line(
    slopeland: Cli, tmp_path: Path, extra: tuple[str, ...], message: str
) -> None:
    spec = tmp_path / "set.toml"
    spec.write_text(FLAT + SLOPE)
    proc = verify(slopeland, spec, tmp_path / "out", *extra)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and message in lines[0], proc.stderr
    assert not (tmp_path / "out" / "results.json").exists()


def test_a_foreign_out_folder_is_refused_before_anything_flies(slopeland: Cli, tmp_path: Path) -> None:
    spec = tmp_path / "set.toml"
    spec.write_text(FLAT)
    out = tmp_path / "out"
    out.mkdir()
    (out / "thesis.tex").write_text("x")
    proc = verify(slopeland, spec, out)
    assert proc.returncode == 2 and "--overwrite" in proc.stderr and not (out / "results.json").exists()

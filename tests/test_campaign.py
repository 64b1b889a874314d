"""Campaigns end to end: identical results on every executor, faults contained, resume after SIGKILL, outputs."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from faultlander2d import build_faultlander2d
from faultplant import MASS_ABORT, MASS_FMI_ERROR, MASS_HANG, MASS_OK, MASS_SEGFAULT, build_faultplant

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.campaign.spec import load_campaign
from slopeland.verification.campaign.store import read_records
from slopeland.verification.cli import main
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.engine import TIMING_FIELDS, Keep, LandingTask, Plan, RunInputs, fly, validated
from slopeland.verification.engine.fly import fly_batch, fly_one
from slopeland.verification.executors import DaskExecutor, PebbleExecutor, SerialExecutor
from slopeland.verification.monitors.requirements import default_requirements_path
from slopeland.verification.run import RunOptions, scenario_from_args

SMALL = """
[campaign]
name = "small"
samples = {samples}
seed = 11
time_limit_s = 30.0

[output]
keep_worst = 1
keep_failures = 2
recordings = false

[base]
setpoint_per_s = -0.3
duration_s = 20.0
tags = ["indi"]

[[dispersion]]
field = "slope_deg"
kind = "uniform"
low = 0.0
high = 10.0

[[dispersion]]
field = "h0_m"
kind = "uniform"
low = 2.0
high = 4.0

[[dispersion]]
field = "plant.m"
kind = "normal"
apply = "factor"
mean = 1.0
std = 0.1

[[dispersion]]
field = "plant.tau_u1"
kind = "uniform"
low = 0.005
high = 0.04

[[dispersion]]
field = "sensors.div_noise_std_per_s"
kind = "choice"
values = [0.0, 0.0, 0.02]

[[dispersion]]
field = "sensors.camera_delay_s"
kind = "uniform"
low = 0.0
high = 0.05
"""

FAULTS = f"""
[campaign]
name = "faults"
samples = 2
seed = 5
time_limit_s = 1.5

[output]
keep_worst = 1
keep_failures = 1
recordings = false

[base]
h0_m = 2.0
duration_s = 1.0
tags = ["indi"]

[[dispersion]]
field = "plant.m"
kind = "grid"
values = [{MASS_OK}, {MASS_FMI_ERROR}, {MASS_SEGFAULT}, {MASS_HANG}, {MASS_ABORT}]

[[dispersion]]
field = "slope_deg"
kind = "uniform"
low = 0.0
high = 5.0
"""
FAULT_ERRORS = {  # grid position -> how the record's error starts
    0: None,
    1: "FMI error: doStep at t = 0.05 s returned Error",
    2: "worker crashed (signal 11, SIGSEGV)",
    3: "timed out: exceeded the time limit of 1.5 s",
    4: "worker crashed (signal 6, SIGABRT)",
}


def write_spec(folder: Path, text: str, name: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.toml"
    path.write_text(textwrap.dedent(text))
    return path


def comparable(records) -> dict[int, dict]:
    """Records by index without the fields that measure the machine (wall_s)."""
    out = {}
    for r in records.values() if isinstance(records, dict) else records:
        r = dict(r)
        if r["metrics"] is not None:
            r["metrics"] = {k: v for k, v in r["metrics"].items() if k not in TIMING_FIELDS}
        out[r["index"]] = r
    return out


def sweep(spec, executor, fmu: Path, indices=None, close: bool = True) -> dict[int, dict]:
    indices = list(range(spec.total) if indices is None else indices)
    inputs = RunInputs.of(fmu, None, (str(default_requirements_path()),))
    try:
        landings = fly(Plan(validated((k, spec.scenario_data(k)) for k in indices), inputs), executor)
    finally:
        if close:
            executor.close()
    records = [{**x.record, "values": spec.values(x.index)} for x in landings]
    assert sorted(r["index"] for r in records) == indices
    return comparable(records)


pytestmark = pytest.mark.xdist_group("campaign")
"""Under pytest-xdist every test of this file runs on one worker: its module-scoped runs fly once."""


DASK_LIMIT_S = 3.0
"""Per landing on the Dask workers: the hanging plant hangs until it, every other landing of this file returns
within a few tenths of a second (the item's clock starts in the worker's child, forked from a fork server that has
imported everything a landing needs), so a loaded machine has ten times that before a return could look like a
hang."""


@pytest.fixture(scope="module")
def dask_executor():
    # one LocalCluster for the module; the limit tells the hanging plant from a landing (hang versus return)
    executor = DaskExecutor(local_workers=2, timeout_s=DASK_LIMIT_S)
    yield executor
    executor.close()


@pytest.fixture(scope="module")
def fault_fmu(tmp_path_factory) -> Path:
    return build_faultplant(tmp_path_factory.mktemp("faultplant"))


@pytest.fixture(scope="module")
def small_spec(tmp_path_factory):
    return load_campaign(write_spec(tmp_path_factory.mktemp("spec"), SMALL.format(samples=12), "small"))


@pytest.fixture(scope="module")
def serial_records(small_spec):
    return sweep(small_spec, SerialExecutor(), ensure_fmu(3))


def test_results_are_identical_on_every_executor(small_spec, serial_records, dask_executor):
    fmu = ensure_fmu(3)
    assert {r["error"] for r in serial_records.values()} == {None}
    assert sweep(small_spec, PebbleExecutor(2, timeout_s=60.0), fmu) == serial_records
    assert sweep(small_spec, dask_executor, fmu, close=False) == serial_records


def test_shipped_files_replace_paths_the_workers_cannot_see(small_spec, serial_records, dask_executor, tmp_path):
    """A remote cluster's view: the task paths do not exist on the workers, the inputs travel as bytes."""
    fmu = tmp_path / "Lander2D.fmu"
    fmu.write_bytes(ensure_fmu(3).read_bytes())
    reqs = tmp_path / "reqs"
    reqs.mkdir()
    for spec_file in default_requirements_path().glob("*.toml"):
        (reqs / spec_file.name).write_bytes(spec_file.read_bytes())
    inputs = RunInputs.of(fmu, None, (str(reqs),)).shipped()
    fmu.unlink()
    shutil.rmtree(reqs)
    indices = [0, 5, 11]
    tasks = [(k, LandingTask(k, small_spec.scenario(k), Keep(), inputs)) for k in indices]
    records = [outcome.value.record for outcome in dask_executor.run(fly_one, tasks)]
    assert all(outcome_error is None for outcome_error in (r["error"] for r in records))
    got = comparable([{**r, "values": small_spec.values(r["index"])} for r in records])
    assert got == {k: serial_records[k] for k in indices}


@pytest.mark.parametrize("k", [0, 7], ids=str)
def test_replay_command_reproduces_scenario_k(small_spec, serial_records, k):
    trace = run_scenario(scenario_from_args(RunOptions(campaign=small_spec.source, index=k)), get_plant(ensure_fmu(3)))
    metrics = {n: v for n, v in json.loads(json.dumps(trace.metrics)).items() if n not in TIMING_FIELDS}
    assert {n: (None if v != v else v) for n, v in metrics.items()} == serial_records[k]["metrics"]


def test_faults_inside_batches_cost_only_their_own_landings(tmp_path):
    """FaultLander2D (the built-in plant with injected faults) flies in batches: the batches that crash are flown
    again one landing at a time, so each landing's record is what it is when every landing flies alone."""
    spec = write_spec(tmp_path, FAULTS, "faults")
    plant = build_faultlander2d(tmp_path / "fmu")
    out = tmp_path / "out"
    main(["campaign", str(spec), "--plant", str(plant), "--out", str(out), "--jobs", "2", "--no-plots", "--batch", "5"])
    records = read_records(out / "results.jsonl")
    assert sorted(records) == list(range(10))
    for k, r in records.items():
        expected = FAULT_ERRORS[k % 5]
        if expected is None:  # as it flies alone
            assert r["error"] is None and r["metrics"]["steps"] == 100
            alone = run_scenario(load_campaign(spec).scenario(k), get_plant(plant))
            assert r["metrics"]["y_drift"] == alone.metrics["y_drift"]
        else:
            assert r["error"].startswith(expected), (k, r["error"])


def test_a_batch_with_an_fmi_error_ends_that_landing_alone(tmp_path):
    """No crash: the batch goes on without the landing whose instance returned an error; every record is the one
    of its landing flown alone."""
    plant = build_faultlander2d(tmp_path / "fmu")
    spec = load_campaign(write_spec(tmp_path, FAULTS.replace(
        f"{MASS_SEGFAULT}, {MASS_HANG}, {MASS_ABORT}", f"{MASS_OK}, {MASS_OK}, {MASS_OK}"), "errors"))  # fmt: skip
    inputs = RunInputs.of(plant, None, (str(default_requirements_path()),))
    tasks = tuple(LandingTask(k, spec.scenario(k), Keep(), inputs) for k in range(spec.total))
    batched = fly_batch(tasks)
    alone = [fly_one(task) for task in tasks]
    assert [x.record["error"] for x in batched].count(None) == 8
    assert comparable(x.record for x in batched) == comparable(x.record for x in alone)


def test_faulting_plant_errors_are_recorded_and_the_campaign_completes(tmp_path, fault_fmu):
    spec = write_spec(tmp_path, FAULTS, "faults")
    out = tmp_path / "out"
    code = main(["campaign", str(spec), "--plant", str(fault_fmu), "--out", str(out), "--jobs", "2", "--no-plots"])
    assert code == 1  # the completed landings do not meet the requirements in 1 s, and errored ones count
    records = read_records(out / "results.jsonl")
    assert sorted(records) == list(range(10))
    for k, r in records.items():
        expected = FAULT_ERRORS[k % 5]
        if expected is None:
            assert r["error"] is None and r["metrics"]["steps"] == 100
        else:
            assert r["error"].startswith(expected), r["error"]
            assert (r["metrics"] is None) == (k % 5 != 1)  # an FMI error ends a run that did start
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["completed"], summary["errored"]) == (2, 8)
    assert summary["error_kinds"] == {"FMI error": 2, "timed out": 2, "worker crashed": 4}
    assert summary["resimulation_mismatches"] == []
    replay = next(e["replay"] for e in summary["errors"] if e["index"] == 2)
    assert replay.endswith(f"--index 2 --plant {fault_fmu}")
    junit = ET.parse(out / "junit.xml").getroot()
    must = sum(r["severity"] == "must" for r in json.loads((out / "results.json").read_text())["requirements"])
    assert (
        len(junit.findall("testsuite")) == 10 and int(junit.get("errors")) == 8 * must
    )  # the errored runs' gating cells


def test_dask_contains_the_same_faults(tmp_path, fault_fmu, dask_executor):
    spec = load_campaign(write_spec(tmp_path, FAULTS, "faults"))
    on_dask = sweep(spec, dask_executor, fault_fmu, close=False)
    for k, r in on_dask.items():
        expected = FAULT_ERRORS[k % 5]
        expected = None if expected is None else expected.replace("1.5", f"{DASK_LIMIT_S:g}")
        assert r["error"] is None if expected is None else r["error"].startswith(expected), k
    fine = [k for k in range(spec.total) if FAULT_ERRORS[k % 5] is None]
    assert {k: on_dask[k] for k in fine} == sweep(spec, SerialExecutor(), fault_fmu, fine)


def test_resume_after_sigkill_matches_an_uninterrupted_run(tmp_path):
    spec_path = write_spec(tmp_path, SMALL.format(samples=16), "resumable")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "slopeland.verification.cli", "campaign", str(spec_path), "--out", str(out),
           "--jobs", "1", "--no-plots"]  # fmt: skip
    tmpdir = tmp_path / "tmp"  # what the SIGKILLed run cannot clean up stays here
    tmpdir.mkdir()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                            env={**os.environ, "TMPDIR": str(tmpdir)})  # fmt: skip
    results = out / "results.jsonl"
    deadline = time.monotonic() + 60.0
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if results.exists() and results.read_bytes().count(b"\n") >= 4:
                break
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its worker processes, mid-sweep
        proc.wait()
    before = read_records(results)
    assert 4 <= len(before) < 16, "the campaign was not interrupted mid-way"
    assert main(["campaign", str(spec_path), "--out", str(out), "--resume", "--jobs", "2", "--no-plots"]) in (0, 1)
    lines = [json.loads(line) for line in results.read_text().splitlines()]
    assert sorted(r["index"] for r in lines) == list(range(16))  # nothing run twice, nothing skipped
    reference = sweep(load_campaign(spec_path), SerialExecutor(), ensure_fmu(3))
    assert comparable(lines) == reference
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenarios"] == 16 and summary["resimulation_mismatches"] == []


def test_resume_refuses_a_changed_campaign(tmp_path, small_spec):
    out = tmp_path / "out"
    spec_path = write_spec(tmp_path, SMALL.format(samples=2), "two")
    assert main(["campaign", str(spec_path), "--out", str(out), "--serial", "--no-plots"]) in (0, 1)
    write_spec(tmp_path, SMALL.format(samples=2).replace("seed = 11", "seed = 12"), "two")
    assert main(["campaign", str(spec_path), "--out", str(out), "--resume", "--serial"]) == 2
    assert main(["campaign", str(spec_path), "--out", str(out), "--serial"]) == 2  # results exist: no --resume


def test_only_selects_the_requirements_checked_and_a_resume_keeps_the_selection(tmp_path, capsys):
    """``--only A,B`` (and a repeated ``--only``): the campaign checks exactly those requirements, on every record
    and in every report; an unknown id is one line and exit 2; a resume with another selection is refused."""
    spec_path = write_spec(tmp_path, SMALL.format(samples=2), "only")
    out = tmp_path / "out"
    argv = ["campaign", str(spec_path), "--out", str(out), "--serial", "--no-plots", "--no-rrd"]
    assert main([*argv, "--only", "LND-TD-001", "--only", "LND-TD-003"]) in (0, 1)
    records = read_records(out / "results.jsonl")
    assert len(records) == 2
    for record in records.values():
        assert sorted(v["requirement_id"] for v in record["verdicts"]) == ["LND-TD-001", "LND-TD-003"]
    assert [r["id"] for r in json.loads((out / "results.json").read_text())["requirements"]] == [
        "LND-TD-001",
        "LND-TD-003",
    ]
    capsys.readouterr()
    assert main([*argv, "--resume", "--only", "LND-TD-001"]) == 2
    assert "cannot resume: only differs" in capsys.readouterr().err
    assert main([*argv, "--overwrite", "--only", "LND-TD-999"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown requirement 'LND-TD-999'" in err[0]


def test_a_campaign_with_plots_draws_every_figure_on_its_workers(tmp_path):
    """Plots on (the default): a histogram and a sensitivity plot per requirement, an overlay per failed
    requirement over the re-simulated traces, a plot per kept scenario, each a PNG, the summary's figures
    embedded in campaign.html; drawn by the sweep's workers while the reports are written beside them."""
    only = ["LND-DRF-001", "LND-TD-001", "LND-TD-003"]
    spec_path = write_spec(tmp_path, SMALL.format(samples=4), "figures")
    out = tmp_path / "out"
    argv = ["campaign", str(spec_path), "--out", str(out), "--jobs", "2", "--no-rrd", "--only", ",".join(only)]
    assert main(argv) in (0, 1)
    records = read_records(out / "results.jsonl")
    failed = sorted({v["requirement_id"] for r in records.values() for v in r["verdicts"] if not v["passed"]})
    assert failed, "the spec's landings must fail a requirement for an overlay to exist"
    for kind in ("histograms", "sensitivity"):
        assert sorted(p.stem for p in (out / kind).glob("*.png")) == only, kind
    plots = out / "report" / "plots"
    assert sorted(p.stem.removeprefix("requirement_") for p in plots.glob("requirement_*.png")) == failed
    kept = json.loads((out / "summary.json").read_text())["resimulated"]
    scenario_plots = {p.name for p in plots.glob("*.png") if not p.name.startswith("requirement_")}
    assert scenario_plots == {f"{k}_small-{k:05d}.png" for k in kept} and kept  # named by draw index and id
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in out.rglob("*.png"))
    assert "data:image/png;base64," in (out / "campaign.html").read_text()

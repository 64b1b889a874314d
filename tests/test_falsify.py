"""slopeland falsify end to end: identical records on every executor, resume after SIGKILL and SIGTERM (the child
stopped between generations by the pause hook, tests/falsify_support.py), bit-for-bit replay of every falsifying
case, errored landings, enumerated points, bad input (one line, exit 2). The searches fly a short landing."""

from __future__ import annotations

import json
import re
import shlex
import signal
import textwrap
from pathlib import Path

import pytest
from falsify_support import MARKER, signal_at_stage
from faultplant import MASS_FMI_ERROR, MASS_OK, build_faultplant

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.campaign.store import read_records
from slopeland.verification.campaign.wilson import wilson_interval
from slopeland.verification.cli import main
from slopeland.verification.cosim.scenario import load_scenario
from slopeland.verification.engine import TIMING_FIELDS, fly_and_check
from slopeland.verification.falsify.command import falsified_for_exit
from slopeland.verification.falsify.noise import noise_label
from slopeland.verification.falsify.objective import ERRORED_FIRST
from slopeland.verification.falsify.outputs import summary_text
from slopeland.verification.falsify.store import record_key
from slopeland.verification.jsondata import plain
from slopeland.verification.monitors.requirements import default_requirements_path
from slopeland.verification.monitors.sources import BUILTIN_FILES
from slopeland.verification.outdir import owned_folder

DISPERSIONS = """
[[dispersion]]
field = "slope_deg"
kind = "uniform"
low = 0.0
high = 10.0

[[dispersion]]
field = "plant.m"
kind = "normal"
apply = "factor"
mean = 1.0
std = 0.1

[[dispersion]]
field = "sensors.camera_delay_s"
kind = "uniform"
low = 0.0
high = 0.05
"""
SPEC = (
    """
[campaign]
name = "fsmall"
seed = 3
time_limit_s = 30.0

[base]
setpoint_per_s = -0.3
duration_s = 12.0
h0_m = 2.0
tags = ["indi"]
"""
    + DISPERSIONS
)
SHORT = (
    """
[campaign]
name = "fshort"
seed = 3
time_limit_s = 30.0

[base]
setpoint_per_s = -0.5
duration_s = 6.0
h0_m = 0.3
tags = ["indi"]
limits = { max_abs_phi_deg = 5.0 }
"""
    + DISPERSIONS
)
"""The searches' spec: :data:`SPEC`'s dispersions over a short landing (INDI from 0.3 m at -0.5 1/s, about 2 s to
touchdown); a roll beyond 5 deg ends the flight (an envelope exit: not evaluable, the worst case of a search that
meets one, as the reference search does once)."""
BUDGET = 20
"""The search of the executor, summary and resume tests: CMA-ES in generations of :data:`POPSIZE`, the third one
cut short by the budget."""
POPSIZE = 7
"""pycma's default population for the spec's three searched dimensions, 4 + floor(3 ln 3)."""


def write(folder: Path, text: str, name: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def lines(out: Path) -> list[dict]:
    """results.jsonl in file order, without the fields that measure the machine."""
    out_lines = []
    for line in (out / "results.jsonl").read_text().splitlines():
        record = json.loads(line)
        if record["metrics"] is not None:
            record["metrics"] = {k: v for k, v in record["metrics"].items() if k not in TIMING_FIELDS}
        out_lines.append(record)
    return out_lines


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    return write(tmp_path_factory.mktemp("fspec"), SPEC, "fsmall.toml")


@pytest.fixture(scope="module")
def short_spec(tmp_path_factory) -> Path:
    return write(tmp_path_factory.mktemp("fshort"), SHORT, "fshort.toml")


@pytest.fixture(scope="module")
def search(short_spec) -> list[str]:
    """The search: soft touchdown (LND-TD-001) of the short landing, which fails in about two thirds of it; CMA-ES,
    whose generations the executor and resume tests count (the default's are tested in test_falsify_space.py)."""
    return [
        str(short_spec),
        "--optimizer",
        "cma",
        "--only",
        "LND-TD-001",
        "--budget",
        str(BUDGET),
        "--stop",
        "budget",
        "--no-plots",
        "--no-rrd",
    ]


SERIAL_RUN = pytest.mark.xdist_group("falsify_serial_run")
"""The tests reading :func:`serial_run`: on one xdist worker, so the reference search is flown once."""


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory, search) -> Path:
    out = tmp_path_factory.mktemp("serial") / "out"
    assert main(["falsify", *search, "--serial", "--out", str(out)]) in (0, 1)
    return out


@SERIAL_RUN
def test_a_search_gives_identical_records_on_every_executor(search, serial_run, tmp_path):
    reference = lines(serial_run)
    assert [r["n"] for r in reference] == list(range(1, BUDGET + 1))  # written in ask order
    assert [r["generation"] for r in reference] == [1] * POPSIZE + [2] * POPSIZE + [3] * (BUDGET - 2 * POPSIZE)
    assert len({tuple(r["normalised"]) for r in reference}) == BUDGET
    for flags in (["--jobs", "2"], ["--dask-local", "2"]):
        out = tmp_path / flags[0].strip("-")
        assert main(["falsify", *search, *flags, "--out", str(out)]) in (0, 1)
        assert lines(out) == reference, flags
        doc = json.loads((out / "falsify.json").read_text())
        assert doc["executor"]["workers"] == 2


@SERIAL_RUN
def test_counts_and_summary_follow_the_records(serial_run):
    records = lines(serial_run)
    doc = json.loads((serial_run / "falsify.json").read_text())
    entry = doc["requirements"]["LND-TD-001"]
    falsifying = [r["n"] for r in records if r["error"] is None and not r["verdicts"][2]["passed"]]
    assert [v["requirement_id"] for v in records[0]["verdicts"]][2] == "LND-TD-001"
    assert entry["falsified"] == bool(falsifying)
    assert entry["simulations_to_falsify"] == (falsifying[0] if falsifying else None)
    assert entry["simulations_used"] == BUDGET and entry["errored"] == 0
    objectives = [r["objective"] for r in records]
    assert entry["best_objective"] == min(objectives)
    best = records[objectives.index(min(objectives))]
    assert entry["best_values"] == best["values"] and entry["best_margin"] == best["verdicts"][2]["margin"]
    running = [min(objectives[: n + 1]) for n in range(BUDGET)]
    assert all(running[int(n) - 1] == b for n, b in entry["convergence"])
    assert entry["convergence"][-1][0] == BUDGET
    assert doc["optimizer"]["name"] == "cma" and doc["optimizer"]["settings"]["sigma0"] == 0.3
    assert doc["budget"] == BUDGET and doc["stop"] == "budget" and doc["search_space"]["points"] == 1


@SERIAL_RUN
def test_sigkill_mid_way_then_resume_ends_with_the_same_records(search, serial_run, tmp_path):
    out = tmp_path / "killed"
    ended = signal_at_stage(["falsify", *search, "--serial", "--out", str(out)], tmp_path, "flying:2",
                            signal.SIGKILL)  # fmt: skip
    assert ended.returncode == -signal.SIGKILL
    before = read_records(out / "results.jsonl", key=record_key)
    assert len(before) == 2 * POPSIZE < BUDGET, "two generations on disk, each record flushed as written"
    assert main(["falsify", *search, "--serial", "--out", str(out)]) == 2  # results exist: no --resume
    assert main(["falsify", *search, "--serial", "--out", str(out), "--resume"]) in (0, 1)
    assert lines(out) == lines(serial_run)
    resumed = json.loads((out / "falsify.json").read_text())["requirements"]["LND-TD-001"]
    reference = json.loads((serial_run / "falsify.json").read_text())["requirements"]["LND-TD-001"]
    assert resumed["best_objective"] == reference["best_objective"]
    assert resumed["simulations_to_falsify"] == reference["simulations_to_falsify"]


@SERIAL_RUN
def test_sigterm_writes_a_partial_summary_exits_143_and_resumes(search, serial_run, tmp_path):
    """SIGTERM to the command alone (its workers are its to stop) after the first generation; also falsify's
    ``flying`` stage of test_interrupt_stages.py (no traceback, the lock released, nothing outside the folder)."""
    out = tmp_path / "terminated"
    ended = signal_at_stage(["falsify", *search, "--jobs", "1", "--out", str(out)], tmp_path, "flying",
                            group=False)  # fmt: skip
    assert ended.returncode == 143, ended.stderr
    assert "interrupted (SIGTERM)" in ended.stderr and "--resume" in ended.stderr and "Traceback" not in ended.stderr
    assert not (out / ".slopeland.lock").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([MARKER, out.name])  # TMPDIR left empty
    doc = json.loads((out / "falsify.json").read_text())
    written = lines(out)
    assert doc["interrupted"] == "SIGTERM" and len(written) == POPSIZE
    assert doc["requirements"]["LND-TD-001"]["simulations_used"] == len(written)
    assert written == lines(serial_run)[: len(written)]
    assert main(["falsify", *search, "--serial", "--out", str(out), "--resume"]) in (0, 1)
    assert lines(out) == lines(serial_run)


@SERIAL_RUN
def test_the_budget_may_grow_on_resume(search, serial_run, tmp_path):
    grown = tmp_path / "grown"
    grown.mkdir()
    for name in ("manifest.json", "results.jsonl"):
        (grown / name).write_bytes((serial_run / name).read_bytes())
    bigger = [w if w != str(BUDGET) else str(BUDGET + 5) for w in search]
    assert main(["falsify", *bigger, "--serial", "--out", str(grown), "--resume"]) in (0, 1)
    fresh = tmp_path / "fresh"
    assert main(["falsify", *bigger, "--serial", "--out", str(fresh)]) in (0, 1)
    assert lines(grown)[:BUDGET] == lines(serial_run) and lines(grown) == lines(fresh)
    assert len(lines(fresh)) == BUDGET + 5


@SERIAL_RUN
def test_resume_refuses_a_regenerated_candidate_that_differs(search, serial_run, tmp_path, capsys):
    out = tmp_path / "tampered"
    out.mkdir()
    for name in ("manifest.json", "results.jsonl"):
        (out / name).write_bytes((serial_run / name).read_bytes())
    text = (out / "results.jsonl").read_text().splitlines()
    record = json.loads(text[4])
    record["normalised"][0] = 0.123
    text[4] = json.dumps(record)
    (out / "results.jsonl").write_text("\n".join(text) + "\n")
    assert main(["falsify", *search, "--serial", "--out", str(out), "--resume"]) == 2
    assert "cannot resume: candidate 5 of search LND-TD-001 is [" in capsys.readouterr().err
    assert main(["falsify", *search, "--serial", "--out", str(out), "--resume", "--seed", "9"]) == 2
    assert "cannot resume: seed differs" in capsys.readouterr().err


@SERIAL_RUN
def test_resume_refuses_a_store_of_the_ungraded_duration_margins(search, serial_run, tmp_path, capsys):
    """A store made when duration checks scored the time budget left [s] (objective margin-floor/1): its
    objectives are another function of the same landings, so a resume would mix the two."""
    out = tmp_path / "old-objective"
    out.mkdir()
    for name in ("manifest.json", "results.jsonl"):
        (out / name).write_bytes((serial_run / name).read_bytes())
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["objective_version"] == "margin-floor/2"
    (out / "manifest.json").write_text(json.dumps({**manifest, "objective_version": "margin-floor/1"}))
    assert main(["falsify", *search, "--serial", "--out", str(out), "--resume"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "cannot resume: objective_version differs from this falsification's ('margin-floor/1' on disk" in line


def test_every_falsifying_case_replays_bit_for_bit(short_spec, tmp_path, capsys):
    out = tmp_path / "replay"
    code = main(["falsify", str(short_spec), "--only", "LND-TD-001,LND-TD-003", "--budget", "12",
                 "--optimizer", "random", "--seed", "3", "--jobs", "2", "--out", str(out)])  # fmt: skip
    doc = json.loads((out / "falsify.json").read_text())
    falsified = {rid: e for rid, e in doc["requirements"].items() if e["falsified"]}
    assert code == (1 if falsified else 0) and len(falsified) == 2, "the small search should falsify both"
    records = {r["n"] for r in lines(out)}
    assert records
    by_key = read_records(out / "results.jsonl", key=record_key)
    for rid, entry in falsified.items():
        toml = Path(entry["scenario_toml"])
        assert toml == out / "falsifying" / f"{rid}.toml"
        for suffix in (".parquet", ".png", ".rrd"):
            assert toml.with_suffix(suffix).stat().st_size > 0
        files = [default_requirements_path() / name for name in BUILTIN_FILES]  # the built-in set, file by file
        flags = " ".join(f"--requirements {f}" for f in files)
        assert entry["replay"]["command"] == f"slopeland run {toml.resolve()} --check {flags}"
        stored = by_key[(rid, entry["falsifying_simulation"])]
        scenario = load_scenario(toml)
        assert scenario.seed == doc["noise_seed"] and list(scenario.tags) == ["indi"]
        trace, verdicts = fly_and_check(scenario, ensure_fmu(3), None, tuple(map(str, files)))
        untimed = {k: v for k, v in plain(trace.metrics).items() if k not in TIMING_FIELDS}
        assert untimed == {k: v for k, v in stored["metrics"].items() if k not in TIMING_FIELDS}  # every metric
        assert plain(trace.events) == stored["events"]
        replayed = next(plain(v.to_dict()) for v in verdicts if v.requirement_id == rid)
        assert replayed == next(v for v in stored["verdicts"] if v["requirement_id"] == rid)
        assert entry["replay"]["reproduced"] is True
        capsys.readouterr()
        replay_words = shlex.split(entry["replay"]["command"])[1:]  # the command itself: the must fails, exit 1
        assert main([*replay_words, "--json"]) == 1
        failing = [line for line in capsys.readouterr().err.splitlines() if rid in line and "FAIL" in line]
        assert failing, f"the replay's verdict table shows {rid} failing"
        recheck = entry["noise_recheck"]  # the spec draws no noise: no re-check flights, and the case is robust
        assert recheck["seeds"] == [] and recheck["still_failing"] is None and entry["label"] == "robust"
    assert (out / "convergence.png").stat().st_size > 0


FAULTS = f"""
[campaign]
name = "ffault"
seed = 1
time_limit_s = 10.0

[base]
h0_m = 2.0
duration_s = 1.0
tags = ["indi"]

[[dispersion]]
field = "plant.m"
kind = "choice"
values = [{MASS_OK}, {MASS_FMI_ERROR}]

[[dispersion]]
field = "slope_deg"
kind = "uniform"
low = 0.0
high = 5.0
"""


def test_errored_landings_are_counted_apart_and_score_the_worst_seen(tmp_path):
    fmu = build_faultplant(tmp_path / "fmu")
    spec = write(tmp_path, FAULTS, "ffault.toml")
    out = tmp_path / "out"
    args = ["--plant", str(fmu), "--only", "LND-ATT-001", "--budget", "24", "--stop", "budget", "--optimizer", "random"]
    assert main(["falsify", str(spec), *args, "--jobs", "2", "--no-plots", "--no-rrd", "--out", str(out)]) in (0, 1)
    records = lines(out)
    errored = [r for r in records if r["error"] is not None]
    assert errored and len(errored) < len(records)
    assert all(r["error"].startswith("FMI error") and r["values"]["plant.m"] == MASS_FMI_ERROR for r in errored)
    for i, r in enumerate(records):
        if r["error"] is not None:
            earlier = [x["objective"] for x in records[:i]]
            assert r["objective"] == (max(earlier) if earlier else ERRORED_FIRST) and r["falsified"] is False
    entry = json.loads((out / "falsify.json").read_text())["requirements"]["LND-ATT-001"]
    assert entry["errored"] == len(errored) and entry["simulations_used"] == 24
    assert [e["n"] for e in entry["errors"]] == [r["n"] for r in errored]


def test_enumerated_points_split_the_budget_and_sum_the_simulations(tmp_path):
    spec = write(tmp_path, SPEC + '\n[[dispersion]]\nfield = "setpoint_per_s"\nkind = "grid"\nvalues = [-0.2, -0.3]\n',
                 "grid.toml")  # fmt: skip
    out = tmp_path / "out"
    assert main(["falsify", str(spec), "--only", "LND-TD-005", "--budget", "7", "--stop", "budget", "--optimizer",
                 "random", "--serial", "--no-plots", "--no-rrd", "--out", str(out)]) in (0, 1)  # fmt: skip
    records = lines(out)
    assert [(r["search"], r["n"]) for r in records] == [("LND-TD-005.p0", n) for n in range(1, 5)] + [
        ("LND-TD-005.p1", n) for n in range(1, 4)]  # fmt: skip
    assert {r["values"]["setpoint_per_s"] for r in records[:4]} == {-0.2}
    assert {r["values"]["setpoint_per_s"] for r in records[4:]} == {-0.3}
    assert json.loads((out / "falsify.json").read_text())["requirements"]["LND-TD-005"]["simulations_used"] == 7


NA_REQS = """
[T-PID-001]
title = "PID only"
text = "t"
rationale = "r"
severity = "must"
applies_to = ["pid"]
unit = "m/s"
metric = "vz_touchdown"
op = "abs<="
threshold = 0.5
"""


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--only", "LND-NOPE-001"], "--only: unknown requirement ID 'LND-NOPE-001'"),
        (["--budget", "0"], "--budget: must be an integer >= 1 (got 0)"),
        (["--budget", "1.5"], "--budget: must be an integer >= 1 (got '1.5')"),
        (["--requirements", "{na}"], "[T-PID-001]: cannot be falsified: n/a for this spec"),
        (["--spec-zero"], "no dispersion with a positive width to search"),
    ],
    ids=["unknown-id", "budget-0", "budget-float", "not-applicable", "zero-width"],
)
def test_bad_input_exits_2_with_one_line(spec, tmp_path, capsys, args, message):
    na = write(tmp_path, NA_REQS, "na.toml")
    target = str(spec)
    if args == ["--spec-zero"]:
        target = str(write(tmp_path, SPEC.replace("high = 10.0", "high = 0.0").replace("high = 0.05", "high = 0.0")
                           .replace("std = 0.1", "std = 0.0"), "zero.toml"))  # fmt: skip
        args = []
    args = [a.replace("{na}", str(na)) for a in args]
    assert main(["falsify", target, *args, "--serial", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "out").exists()


def test_a_locked_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "locked"
    with owned_folder(out, "slopeland campaign held-by-a-test"):  # the built-in campaign, by its name
        assert main(["falsify", "dispersed", "--only", "LND-TD-001", "--serial", "--out", str(out)]) == 2
    assert "in use by another slopeland run" in capsys.readouterr().err


def test_falsify_table_gives_the_defaults_and_flags_override_it(spec, tmp_path):
    reqs = tmp_path / "reqs"
    reqs.mkdir()
    (reqs / "landing.toml").write_bytes((default_requirements_path() / "landing.toml").read_bytes())
    table = '\n[falsify]\nrequirements = "reqs"\nbudget = 5\noptimizer = "random"\nstop = "budget"\nnoise_seed = 99\n'
    with_table = write(tmp_path, spec.read_text() + table, "table.toml")
    out = tmp_path / "out"
    assert main(["falsify", str(with_table), "--only", "LND-TD-005", "--serial", "--no-plots", "--no-rrd",
                 "--out", str(out)]) in (0, 1)  # fmt: skip
    doc = json.loads((out / "falsify.json").read_text())
    assert (doc["budget"], doc["optimizer"]["name"], doc["stop"], doc["noise_seed"]) == (5, "random", "budget", 99)
    assert doc["requirements"]["LND-TD-005"]["simulations_used"] == 5
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["noise_seed"] == 99 and list(json.loads(manifest["requirements_sha256"])) == ["landing.toml"]
    out2 = tmp_path / "out2"
    assert main(["falsify", str(with_table), "--only", "LND-TD-005", "--budget", "3", "--optimizer", "cma",
                 "--serial", "--no-plots", "--no-rrd", "--out", str(out2)]) in (0, 1)  # fmt: skip
    doc = json.loads((out2 / "falsify.json").read_text())
    assert (doc["budget"], doc["optimizer"]["name"]) == (3, "cma")


def test_campaign_accepts_and_ignores_the_falsify_table(spec, tmp_path):
    with_table = write(tmp_path, spec.read_text() + '\n[falsify]\nbudget = 7\noptimizer = "de"\n', "table.toml")
    runs = []
    for path, name in ((spec, "plain"), (with_table, "table")):
        out = tmp_path / name
        assert main(["campaign", str(path), "--samples", "3", "--serial", "--no-plots", "--no-rrd", "--out",
                     str(out)]) in (0, 1)  # fmt: skip
        runs.append(lines(out))
        assert json.loads((out / "summary.json").read_text())["scenarios"] == 3
    assert runs[0] == runs[1]


def test_combined_minimises_the_smallest_scaled_margin(spec, tmp_path):
    out = tmp_path / "combined"
    args = ["--combined", "--only", "LND-TD-001,LND-TD-005", "--budget", "10", "--stop", "budget"]
    args += ["--optimizer", "random"]
    assert main(["falsify", str(spec), *args, "--serial", "--no-plots", "--no-rrd", "--out", str(out)]) in (0, 1)
    doc = json.loads((out / "falsify.json").read_text())
    assert doc["combined"]["requirements"] == ["LND-TD-001", "LND-TD-005"]
    assert doc["combined"]["scales"] == [0.5, 60.0]  # the metric checks' thresholds
    records = lines(out)
    assert [r["search"] for r in records] == ["combined"] * 10
    for r in records:
        by_id = {v["requirement_id"]: v for v in r["verdicts"]}
        expected = []
        for rid, scale in (("LND-TD-001", 0.5), ("LND-TD-005", 60.0)):
            m = by_id[rid]["margin"]
            expected.append(m / scale if m is not None else -1e6 - 1.0 / (1.0 + r["events"]["end"]))
        assert r["objective"] == min(expected)
        assert r["falsified"] == (not by_id["LND-TD-001"]["passed"] or not by_id["LND-TD-005"]["passed"])
    assert doc["combined"]["best_objective"] == min(r["objective"] for r in records)
    assert set(doc["requirements"]) == {"LND-TD-001", "LND-TD-005"}


def test_psy_taliro_dual_annealing_runs_one_candidate_per_generation(spec, tmp_path):
    pytest.importorskip("staliro", reason="PSY-TaLiRo is an optional extra (slopeland[falsify-extra])")
    from slopeland.verification.falsify.command import FalsifyOptions, falsify_command
    from slopeland.verification.options import Where

    out = tmp_path / "staliro"
    opts = FalsifyOptions(spec=str(spec), only=("LND-TD-005",), budget=6, optimizer="staliro", stop="budget",
                          where=Where(serial=True), plots=False, recordings=False, out=out)  # fmt: skip
    assert falsify_command(opts, ensure_fmu(3), ["test"]) in (0, 1)
    records = lines(out)
    assert [(r["n"], r["generation"]) for r in records] == [(n, n) for n in range(1, 7)]
    assert json.loads((out / "falsify.json").read_text())["optimizer"]["library"] == "psy-taliro"


NOISY = SHORT.replace('limits = { max_abs_phi_deg = 5.0 }\n', 'limits = { max_abs_phi_deg = 5.0 }\n'
                      'sensors = { div_noise_std_per_s = 0.05 }\n')  # fmt: skip
""":data:`SHORT` with divergence noise: LND-TD-002's first falsification there fails on 13 of 20 other seeds."""


def test_a_seed_specific_falsification_is_labelled_and_robust_only_exits_0(tmp_path, capsys):
    spec = write(tmp_path, NOISY, "fnoisy.toml")
    out = tmp_path / "noisy"
    code = main(["falsify", str(spec), "--only", "LND-TD-002", "--budget", "12", "--optimizer", "random", "--seed",
                 "3", "--no-plots", "--no-rrd", "--robust-only", "--out", str(out)])  # fmt: skip
    entry = json.loads((out / "falsify.json").read_text())["requirements"]["LND-TD-002"]
    recheck = entry["noise_recheck"]
    assert entry["falsified"] and entry["replay"]["reproduced"] and len(recheck["seeds"]) == 20
    failing, flown = recheck["still_failing"], 20 - recheck["errored"]
    assert (
        recheck["failure_rate_ci95"] == list(wilson_interval(failing, flown)) and recheck["failure_rate_ci95"][0] <= 0.5
    )
    assert entry["label"] == "seed-specific" and code == 0
    err = capsys.readouterr().err
    assert "only seed-specific falsifications (1): exit 0 with --robust-only" in err
    assert falsified_for_exit([entry], robust_only=False)  # without the flag the same case sets exit 1


@pytest.mark.parametrize(("failing", "flown", "label"), [(20, 20, "robust"), (15, 20, "robust"),
                                                         (14, 20, "seed-specific"), (11, 20, "seed-specific"),
                                                         (0, 0, "seed-specific")])  # fmt: skip
def test_the_label_is_robust_when_the_failure_rate_is_above_one_half_at_95_percent(failing, flown, label):
    """Wilson 95 % lower bounds: 15/20 0.531, 14/20 0.481; nothing flown (every re-check errored): no evidence."""
    assert noise_label(failing, flown) == (label, wilson_interval(failing, flown))


def test_the_summary_names_only_the_outputs_made_and_margins_with_their_unit(tmp_path):
    """An unfalsified search wrote no falsifying/ folder: the outputs line does not name one; margins carry units."""
    entry = {"unit": "m/s", "falsified": False, "not_evaluable": None, "simulations_to_falsify": None,
             "simulations_used": 30, "errored": 0, "best_margin": 0.125, "replay": None, "closest": None}  # fmt: skip
    text = summary_text({"requirements": {"LND-TD-001": entry}}, tmp_path)
    assert "+0.125 m/s" in text and text.splitlines()[-1] == f"outputs: {tmp_path}/falsify.json, results.jsonl"
    (tmp_path / "falsifying").mkdir()
    (tmp_path / "convergence.png").write_bytes(b"")
    assert summary_text({"requirements": {"LND-TD-001": entry}}, tmp_path).endswith("convergence.png, falsifying/")


def test_an_unfalsified_search_leaves_its_closest_approach_replayable_bit_for_bit(short_spec, tmp_path, capsys):
    """closest/<ID>.toml is the candidate of lowest objective: flown again it gives the stored best margin."""
    out = tmp_path / "closest"
    code = main(["falsify", str(short_spec), "--only", "LND-ATT-001", "--budget", "6", "--optimizer", "random",
                 "--seed", "1", "--no-rrd", "--serial", "--out", str(out)])  # fmt: skip
    entry = json.loads((out / "falsify.json").read_text())["requirements"]["LND-ATT-001"]
    assert code == 0 and not entry["falsified"] and not (out / "falsifying").exists()
    closest = entry["closest"]
    assert closest["scenario_toml"] == str(out / "closest" / "LND-ATT-001.toml") and closest["unit"] == "deg"
    assert closest["margin"] == entry["best_margin"] > 0 and closest["simulation"] == entry["best_simulation"]
    files = tuple(str(default_requirements_path() / name) for name in BUILTIN_FILES)
    _, verdicts = fly_and_check(load_scenario(closest["scenario_toml"]), ensure_fmu(3), None, files)
    assert next(v.margin for v in verdicts if v.requirement_id == "LND-ATT-001") == entry["best_margin"]
    printed = capsys.readouterr().out
    assert f"closest approach (simulation {closest['simulation']}): {closest['replay']}" in printed
    assert (out / "convergence.png").stat().st_size > 0


def _searches(out: Path) -> list[str]:
    """The search of every record of the store, in file order."""
    return [json.loads(line)["search"] for line in (out / "results.jsonl").read_text().splitlines()]


def test_runs_give_each_seeds_count_and_the_statistics_over_them_and_grow_on_resume(short_spec, tmp_path, capsys):
    """``--runs 3`` searches seeds 0, 1, 2: each run's simulations to falsify is what a single run with that seed
    gives, the rate and its Wilson interval, median and mean are over them, run 0 is the entry itself; a
    ``--resume`` with ``--runs 3`` of a ``--runs 2`` store flies only the third run and ends the same."""
    base = [str(short_spec), "--only", "LND-TD-003", "--budget", "8", "--serial", "--no-plots", "--no-rrd"]
    singles = []
    for seed in range(3):
        main(["falsify", *base, "--seed", str(seed), "--out", str(tmp_path / f"s{seed}")])
        singles.append(json.loads((tmp_path / f"s{seed}" / "falsify.json").read_text())["requirements"]["LND-TD-003"])
    counts = [e["simulations_to_falsify"] for e in singles]
    main(["falsify", *base, "--runs", "3", "--out", str(tmp_path / "runs")])
    doc = json.loads((tmp_path / "runs" / "falsify.json").read_text())
    entry, runs = doc["requirements"]["LND-TD-003"], doc["requirements"]["LND-TD-003"]["runs"]
    falsified = [n for n in counts if n is not None]
    assert doc["runs"] == 3 and runs["seeds"] == [0, 1, 2] and runs["simulations_to_falsify"] == counts
    assert entry["simulations_to_falsify"] == counts[0]
    assert runs["falsified"] == len(falsified) and runs["wilson95"] == list(wilson_interval(len(falsified), 3))
    ordered = sorted(falsified)
    middle = (ordered[(len(ordered) - 1) // 2] + ordered[len(ordered) // 2]) / 2 if ordered else None
    assert runs["median_simulations_to_falsify"] == middle
    assert runs["mean_simulations_to_falsify"] == (pytest.approx(sum(falsified) / len(falsified)) if falsified
                                                   else None)  # fmt: skip
    assert "LND-TD-003" in capsys.readouterr().out.split("rate (Wilson 95 %)")[-1]  # the runs' table
    main(["falsify", *base, "--runs", "2", "--out", str(tmp_path / "grown")])
    searched = _searches(tmp_path / "grown")
    assert "LND-TD-003.s1" in searched and "LND-TD-003.s2" not in searched
    main(["falsify", *base, "--runs", "3", "--resume", "--out", str(tmp_path / "grown")])
    grown = json.loads((tmp_path / "grown" / "falsify.json").read_text())["requirements"]["LND-TD-003"]["runs"]
    more = _searches(tmp_path / "grown")[len(searched) :]
    assert grown == runs and more and set(more) == {"LND-TD-003.s2"}  # only the new run flew


def test_seed_from_a_campaign_flies_its_worst_landings_first(short_spec, tmp_path, capsys):
    """``--seed-from``: the search's first generation is the campaign's 8 worst landings for the target (worst
    first: not evaluable, then the lowest margin), flying their values; another spec's campaign, or a method that
    does not start from given landings, is one line and exit 2."""
    camp = tmp_path / "camp"
    assert main(["campaign", str(short_spec), "--samples", "24", "--serial", "--no-plots", "--no-rrd", "--out",
                 str(camp)]) in (0, 1)  # fmt: skip
    records = [json.loads(line) for line in (camp / "results.jsonl").read_text().splitlines()]
    margin = {r["index"]: next(v["margin"] for v in r["verdicts"] if v["requirement_id"] == "LND-TD-003")
              for r in records if r["error"] is None}  # fmt: skip
    worst = sorted(margin, key=lambda k: (margin[k] is not None, margin[k] or 0.0, k))[:8]
    out = tmp_path / "seeded"
    args = ["--only", "LND-TD-003", "--budget", "12", "--stop", "budget", "--serial", "--no-plots", "--no-rrd"]
    assert main(["falsify", str(short_spec), *args, "--seed-from", str(camp), "--out", str(out)]) in (0, 1)
    flown = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    by_index = {r["index"]: r for r in records}
    assert [r["generation"] for r in flown[:9]] == [1] * 8 + [2]
    for candidate, k in zip(flown[:8], worst, strict=True):
        assert candidate["values"] == pytest.approx(by_index[k]["values"], rel=1e-12)
    other = write(tmp_path / "other", SHORT.replace('name = "fshort"', 'name = "fother"'), "fother.toml")
    for spec, extra, message in ((other, [], r"--seed-from .*camp: a campaign of another spec"),
                                 (short_spec, ["--optimizer", "de"], r"--seed-from: --optimizer de does not start "
                                                                     r"from given landings")):  # fmt: skip
        capsys.readouterr()
        code = main(["falsify", str(spec), "--only", "LND-TD-003", "--serial", "--seed-from", str(camp), *extra,
                     "--out", str(tmp_path / "refused")])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 2 and re.search(message, err) and "Traceback" not in err, err

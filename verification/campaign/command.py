"""``slopeland campaign``: a Monte Carlo campaign, swept on an executor, streamed to disk, summarised.

Stages: preflight (spec, requirements, plant binding, controllers: bad input ends with exit code 2 before
anything flies) -> sweep (workers return metrics and verdicts only; each record is appended to
``results.jsonl`` as it arrives, so a killed campaign resumes with ``--resume``) -> re-simulation of the failures
and worst margins by index, locally, with traces, plots and recordings (``report/``) -> summary (pass rates
with Wilson 95 % intervals, margin histograms, worst scenarios with their replay commands) and the JUnit /
JSON outputs of ``slopeland verify`` over every scenario. Exit code as ``slopeland verify``: 0 when every must
requirement holds on every scenario (all of which completed), 1 otherwise, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.verification.campaign.bundle import FileBundle
from slopeland.verification.campaign.spec import CampaignSpec, load_campaign, with_samples
from slopeland.verification.campaign.store import CampaignStore
from slopeland.verification.campaign.worker import SweepTask, errored_record, sweep_one
from slopeland.verification.executors import Executor, PebbleExecutor, make_executor
from slopeland.verification.monitors.results import RunResults, ScenarioResult

__all__ = ["campaign_command", "records_to_results", "replay_command", "run_sweep"]

TIMING_FIELDS = ("wall_s",)
"""Metrics that measure the machine, not the landing (excluded when runs are compared)."""


def replay_command(spec_path: str | Path, index: int, plant: Path | None = None, mapping: Path | None = None,
                   fmi: int = 3) -> str:  # fmt: skip
    """The command that flies scenario ``index`` of the campaign again, alone."""
    words = ["slopeland", "run", "--campaign", str(Path(spec_path).resolve()), "--index", str(index)]
    if plant is not None:
        words += ["--plant", str(Path(plant).resolve())]
    elif fmi != 3:
        words += ["--fmi", str(fmi)]
    if mapping is not None:
        words += ["--map", str(Path(mapping).resolve())]
    return shlex.join(words)


def _tasks(spec: CampaignSpec, indices: Iterable[int], fmu: Path, mapping: Path | None, req: Path,
           files: FileBundle | None):  # fmt: skip
    for k in indices:
        yield k, SweepTask(k, spec.scenario_data(k), str(fmu), str(mapping) if mapping else None, str(req), files)


def run_sweep(spec: CampaignSpec, executor: Executor, indices: Iterable[int], fmu_path: Path,
              map_path: Path | None, requirements_path: Path,
              on_record: Callable[[dict[str, Any]], None], *, ship_files: bool = False) -> None:  # fmt: skip
    """Fly ``indices`` of ``spec`` on ``executor``; call ``on_record`` with each record as it completes.

    ``ship_files``: send the FMU, mapping and requirement files with the tasks (workers on other machines).
    """
    files = FileBundle.collect(fmu_path, map_path, requirements_path) if ship_files else None
    tasks = _tasks(spec, indices, fmu_path, map_path, requirements_path, files)
    for outcome in executor.run(sweep_one, tasks):
        k = outcome.index
        record = outcome.value if outcome.error is None else errored_record(k, spec.scenario_id(k), outcome.error)
        record["values"] = spec.values(k)
        on_record(record)


def records_to_results(records: Iterable[Mapping[str, Any]], spec: CampaignSpec) -> RunResults:
    """Records as verify's :class:`RunResults` (metrics and verdicts, no trace columns) for JUnit/JSON."""
    from slopeland.verification.cosim.trace import Trace
    from slopeland.verification.monitors.verdict import Verdict

    out = []
    for r in records:
        data = spec.scenario_data(r["index"])
        trace = None
        if r["metrics"] is not None:
            trace = Trace({"t": np.empty(0)}, dict(r["events"] or {}), dict(r["metrics"]), data)
        verdicts = [Verdict(**v) for v in r["verdicts"]]
        out.append(ScenarioResult(r["id"], data, trace, verdicts, error=r["error"]))
    return RunResults(out)


def _requirements_sha(path: Path) -> str:
    from slopeland.verification.reports.results_json import sha256_file

    files = sorted(path.rglob("*.toml")) if path.is_dir() else [path]
    return json.dumps({f.relative_to(path).as_posix() if path.is_dir() else f.name: sha256_file(f) for f in files})


def _preflight(spec: CampaignSpec, requirements: list, fmu_path: Path, map_path: Path | None) -> None:
    from slopeland.errors import ConfigError
    from slopeland.verification.verify import _preflight as verify_preflight

    scenarios = []
    for k in range(min(spec.total, 64)):  # enough draws to meet every controller of a choice dispersion
        try:
            scenarios.append(spec.scenario(k))
        except ConfigError:
            continue  # an invalid draw is that scenario's error, recorded in the sweep
    if not scenarios:
        spec.scenario(0)  # raises with the reason
    verify_preflight(scenarios, requirements, fmu_path, map_path)


def _resimulate(spec: CampaignSpec, indices: list[int], out: Path, fmu_path: Path, map_path: Path | None,
                req_path: Path, recordings: bool, jobs: int, timeout_s: float) -> list[ScenarioResult]:  # fmt: skip
    """Fly the kept scenarios again, locally, writing traces and recordings; crashes are contained as in the sweep."""
    from slopeland.verification.verify import Task, verify_one

    if not indices:
        return []
    tasks = [
        (k, Task(spec.scenario_data(k), f"{spec.source} [scenario {k}]", str(fmu_path),
                 str(map_path) if map_path else None, str(req_path), str(out), recordings))
        for k in indices
    ]  # fmt: skip
    results: dict[int, ScenarioResult] = {}
    with PebbleExecutor(min(jobs, len(tasks)), timeout_s) as pool:
        for outcome in pool.run(verify_one, tasks):
            k = outcome.index
            if outcome.error is None:
                results[k] = outcome.value[0]
            else:
                data = spec.scenario_data(k)
                results[k] = ScenarioResult(data["id"], data, None, [], error=outcome.error)
    return [results[k] for k in indices]


def _mismatches(records: Mapping[int, Mapping[str, Any]], kept: list[ScenarioResult], indices: list[int]) -> list[int]:
    """Indices whose re-simulation disagrees with the sweep (metrics or verdicts; timings excluded)."""
    from slopeland.verification.jsondata import plain

    bad = []
    for k, result in zip(indices, kept, strict=True):
        if result.trace is None:
            continue
        sweep = records[k]
        metrics = {n: v for n, v in plain(result.trace.metrics).items() if n not in TIMING_FIELDS}
        expected = {n: v for n, v in (sweep["metrics"] or {}).items() if n not in TIMING_FIELDS}
        if metrics != expected or [plain(v.to_dict()) for v in result.verdicts] != sweep["verdicts"]:
            bad.append(k)
    return bad


def campaign_command(args: argparse.Namespace, fmu_path: Path, argv: list[str]) -> int:
    """Run (or resume) a campaign and write every output; return the exit code."""
    from slopeland.verification.campaign.summary import (
        select_kept,
        summarize_records,
        write_campaign_html,
        write_histograms,
    )
    from slopeland.verification.jsondata import dumps
    from slopeland.verification.monitors.requirements import load_requirements
    from slopeland.verification.progress import Progress
    from slopeland.verification.reports import write_reports
    from slopeland.verification.reports.junit import write_junit
    from slopeland.verification.reports.model import exit_code
    from slopeland.verification.reports.results_json import collect_provenance, sha256_file, write_results_json
    from slopeland.verification.verify import default_requirements_path

    wall0 = time.perf_counter()
    spec = load_campaign(args.spec)
    if args.samples:
        spec = with_samples(spec, args.samples)
    req_path = Path(args.requirements or spec.requirements or default_requirements_path())
    requirements = load_requirements(req_path)
    _preflight(spec, requirements, fmu_path, args.map)
    timeout_s = args.timeout if args.timeout else spec.time_limit_s
    out = Path(args.out or Path("out/campaign") / spec.name)
    store = CampaignStore(out)
    manifest = {
        "name": spec.name,
        "spec_path": str(Path(spec.source).resolve()),
        "spec_identity": spec.identity(),
        "seed": spec.seed,
        "samples": spec.samples,
        "total": spec.total,
        "fmu_path": str(fmu_path),
        "fmu_sha256": sha256_file(fmu_path),
        "map_sha256": sha256_file(args.map) if args.map else None,
        "requirements_sha256": _requirements_sha(req_path),
    }
    done = store.open(manifest, resume=args.resume)
    todo = [k for k in range(spec.total) if k not in done]
    stale = sorted(k for k in done if k >= spec.total)
    print(f"campaign {spec.name}: {spec.total} scenarios, {len(done) - len(stale)} already done, {len(todo)} to run")
    executor = make_executor(
        jobs=args.jobs, scheduler=args.scheduler, dask_local=args.dask_local, serial=args.serial, timeout_s=timeout_s
    )
    if not executor.crash_safe:
        print(f"note: the {executor.name} executor is not crash-safe and has no time limit", file=sys.stderr)
    sweep0 = time.perf_counter()
    progress = Progress(len(todo), label="landings")
    errored = 0

    def on_record(record: dict[str, Any]) -> None:
        nonlocal errored
        store.append(record)
        errored += record["error"] is not None
        failed = record["error"] is not None or any(not v["passed"] for v in record["verdicts"])
        progress.update(failed, f"{errored} errored" if errored else "")

    try:
        with executor:
            # a remote scheduler's workers do not see this machine's files: the inputs travel with the tasks
            run_sweep(spec, executor, todo, fmu_path, args.map, req_path, on_record, ship_files=bool(args.scheduler))
    finally:
        progress.close()
        store.close()
    sweep_s = time.perf_counter() - sweep0
    by_index = {k: r for k, r in store.records().items() if k < spec.total}
    records = [by_index[k] for k in sorted(by_index)]

    def replay(k: int) -> str:
        return replay_command(spec.source, k, args.plant, args.map, args.fmi)

    summary = summarize_records(records, requirements, replay, worst_n=max(spec.keep_worst, 5))
    kept_idx = select_kept(records, spec.keep_worst, spec.keep_failures)
    resim0 = time.perf_counter()
    jobs = args.jobs or os.cpu_count() or 1  # re-simulation runs here, where the report is written
    kept = _resimulate(
        spec, kept_idx, out / "report", fmu_path, args.map, req_path, spec.recordings and not args.no_rrd, jobs,
        timeout_s,
    )  # fmt: skip
    summary["resimulated"] = kept_idx
    summary["resimulation_mismatches"] = _mismatches(by_index, kept, kept_idx)
    resim_s = time.perf_counter() - resim0

    provenance = collect_provenance(argv, fmu_path, seeds={"campaign": spec.seed})
    report_link = None
    if kept:
        kept_results = RunResults(kept, provenance=provenance)
        write_reports(out / "report", kept_results, requirements, plots=not args.no_plots)
        report_link = "report/report.html"
    results = records_to_results(records, spec)
    results.provenance = provenance
    results.timings_s.update(sweep=sweep_s, resimulation=resim_s)
    write_junit(out / "junit.xml", results, requirements)
    write_results_json(out / "results.json", results, requirements)
    histograms = {} if args.no_plots else write_histograms(out / "histograms", records, summary)
    meta = {"name": spec.name, "description": spec.description, "executor": executor.name,
            "workers": executor.workers}  # fmt: skip
    write_campaign_html(out / "campaign.html", summary, meta, histograms, report_link)
    summary_doc = {
        "campaign": manifest,
        "executor": {"name": executor.name, "workers": executor.workers, "time_limit_s": timeout_s},
        "timings_s": {"sweep": sweep_s, "resimulation": resim_s, "total": time.perf_counter() - wall0},
        "throughput_landings_per_s": len(todo) / sweep_s if sweep_s > 0 and todo else None,
        **summary,
        "provenance": provenance,
    }
    (out / "summary.json").write_text(dumps(summary_doc, indent=2) + "\n")
    print(_summary_text(summary, sweep_s, len(todo), executor))
    print(f"outputs: {out}/campaign.html, summary.json, junit.xml, results.json, results.jsonl"
          + (f"; failures and worst cases in {out}/report/" if kept else ""))  # fmt: skip
    return exit_code(results)


def _summary_text(summary: Mapping[str, Any], sweep_s: float, flown: int, executor: Executor) -> str:
    rate = f"{flown / sweep_s:.1f} landings/s" if sweep_s > 0 and flown else "nothing to fly"
    lines = [
        f"\n{summary['scenarios']} scenarios ({summary['completed']} completed, {summary['errored']} errored); "
        f"sweep {sweep_s:.1f} s on {executor.workers} {executor.name} worker(s), {rate}",
        f"{'requirement':<14} {'sev':<6} {'passed':>11} {'rate':>7}  {'Wilson 95 %':<17} worst (index, margin)",
    ]
    for row in summary["requirements"]:
        lo, hi = row["wilson95"]
        rate_s = "n/a" if row["pass_rate"] is None else f"{100 * row['pass_rate']:.1f}%"
        worst = row["worst"][0] if row["worst"] else None
        worst_s = (
            ""
            if worst is None
            else f"#{worst['index']} " + ("n/a" if worst["margin"] is None else f"{worst['margin']:+.4g} {row['unit']}")
        )
        lines.append(
            f"{row['id']:<14} {row['severity']:<6} {row['passed']:>5}/{row['scenarios']:<5} {rate_s:>7}  "
            f"[{100 * lo:5.1f}, {100 * hi:5.1f}] %  {worst_s}"
        )
    if summary["errors"]:
        lines.append("errored: " + ", ".join(f"{k} {n}" for k, n in summary["error_kinds"].items()))
        first = summary["errors"][0]
        lines.append(f"  e.g. #{first['index']}: {first['error'][:160]}")
    if summary.get("resimulation_mismatches"):
        lines.append(f"WARNING: re-simulation differs from the sweep for {summary['resimulation_mismatches']}")
    worst_any = [(row["id"], row["worst"][0]) for row in summary["requirements"] if row["worst"]]
    if worst_any:
        rid, w = min(worst_any, key=lambda p: -np.inf if p[1]["margin"] is None else p[1]["margin"])
        lines.append(f"replay the worst case ({rid}): {w['replay']}")
    return "\n".join(lines)

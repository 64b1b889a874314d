"""``results.json``: the whole run as plain data (schema: docs/reports.md), and its provenance."""

from __future__ import annotations

import importlib.metadata
import platform
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ..cosim.archive import sha256_file
from ..jsondata import dumps_outline
from ..monitors.results import RunResults
from ..outdir import write_text
from .model import ReportView, build_view, not_exercised, rollup, rollup_counts, summarize

SCHEMA_VERSION = "1.4"
"""Version of the results.json layout; the major number changes when a field is removed or changes meaning.
1.2 added ``plant_warnings``, ``conformance`` and each scenario's ``scenario.plant_parameters_flown``; 1.3 each
requirement's ``excludes``, the end reason ``abort``, ``summary.requirement_status`` and ``summary.rollup``
(:func:`~.model.rollup`), ``provenance.campaign`` for campaigns, and duration checks' margins in their condition's unit
(:data:`~slopeland.verification.monitors.requirements.MARGINS_VERSION` 2; ``compare`` does not take the
difference of margins in two units)."""

PACKAGES = ("slopeland", "fmpy", "numpy", "rerun-sdk", "control", "scipy", "pyarrow", "matplotlib")
"""Distributions whose versions provenance records."""

_REPO_DIR = Path(__file__).resolve().parent


def _summary(results: RunResults, view: ReportView) -> dict[str, Any]:
    """results.json's ``summary``: exit code, counts, gating failures, what was not exercised, the roll-up."""
    summary = summarize(results, view)
    statuses = rollup(view)
    return {
        "exit_code": summary.exit_code,
        "counts": {
            "scenarios": summary.scenarios,
            "baseline_scenarios": summary.baseline_scenarios,
            "errored_scenarios": len(summary.errored_scenarios),
            "requirements": len(view.requirements),
            "cells": dict(summary.counts),
            "gating_failures": len(summary.gating_failures),
        },
        "gating_failures": [
            {"requirement_id": v.requirement_id, "scenario_id": v.scenario_id} for v in summary.gating_failures
        ],
        "errored_gating_scenarios": list(summary.errored_gating_scenarios),
        "not_exercised": not_exercised(view),
        "requirement_status": statuses,
        "rollup": {
            "requirements": len(statuses),
            **rollup_counts(statuses),
            "baseline": rollup_counts(statuses, "baseline_status"),
        },
    }


def write_results_json(path: str | Path, results: RunResults, requirements_meta: Sequence[Any], *,
                       view: ReportView | None = None) -> Path:  # fmt: skip
    """Write ``results`` as JSON (:func:`results_json_text`) into ``path``."""
    return write_text(path, results_json_text(path, results, requirements_meta, view=view))


def results_json_text(path: str | Path, results: RunResults, requirements_meta: Sequence[Any], *,
                      view: ReportView | None = None) -> str:  # fmt: skip
    """``results`` as the JSON text of ``path`` (the trace and recording files named relative to its folder); NaN
    and infinities become null, numpy values plain numbers.

    ``view``: the :class:`ReportView` of ``results`` and ``requirements_meta`` when already built.
    """
    view = build_view(results, requirements_meta) if view is None else view
    out = Path(path).parent
    doc = {
        "schema_version": SCHEMA_VERSION,
        "kind": results.kind,
        "partial": results.partial is not None,
        "partial_reason": results.partial,
        "provenance": results.provenance,
        "timings_s": results.timings_s,
        "plant_warnings": list(results.plant_warnings),
        "conformance": results.conformance,
        "summary": _summary(results, view),
        "requirements": [asdict(r) for r in view.requirements],
        "scenarios": [
            {
                "id": s.scenario_id,
                "key": view.keys[s.scenario_id],
                "tags": list(s.tags),
                "baseline": s.baseline,
                "scenario": s.scenario,
                "error": s.error,
                "metrics": None if s.trace is None else s.trace.metrics,
                "events": None if s.trace is None else s.trace.events,
                "cells": {r.id: view.cell(r.id, s.scenario_id).status for r in view.requirements},
                "verdicts": [v.to_dict() for v in s.verdicts],
                "replay": results.replay.get(s.scenario_id),
                **artefacts(out, s.scenario_id),
            }
            for s in view.scenarios
        ],
    }
    return dumps_outline(doc) + "\n"


ARTEFACTS = {"trace": "traces/{}.parquet", "recording": "recordings/{}.rrd"}
"""Per-scenario files the workers write into the output folder, by kind (``{}`` = scenario id)."""


def artefacts(out: str | Path, scenario_id: str) -> dict[str, str | None]:
    """The trace and recording of a scenario as paths relative to ``out`` (None where the file does not exist)."""
    found = {}
    for name, pattern in ARTEFACTS.items():
        rel = pattern.format(scenario_id)
        found[name] = rel if (Path(out) / rel).is_file() else None
    return found


def collect_provenance(argv: Sequence[str], fmu_path: str | Path | None, *, fmu_sha256: str | None = None,
                       seeds: Mapping[str, int] | None = None) -> dict[str, Any]:  # fmt: skip
    """Where a run came from: git commit and dirty flag, package versions, platform, FMU hash (``fmu_sha256``, the
    run's inputs' hash; hashed here when not given), seeds, argv."""
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain") if commit is not None else None
    return {
        "schema_version": SCHEMA_VERSION,
        "git_commit": commit,
        "git_dirty": None if status is None else bool(status),
        "packages": {name: _version(name) for name in PACKAGES},
        "python": platform.python_version(),
        "platform": platform.platform(),
        "fmu_path": None if fmu_path is None else str(fmu_path),
        "fmu_sha256": fmu_sha256 or (None if fmu_path is None else sha256_file(fmu_path)),
        "seeds": dict(seeds or {}),
        "command_line": list(argv),
        "timestamp_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def _git(*args: str) -> str | None:
    """Output of a read-only git command in the source tree, or None without git or outside a repository."""
    try:
        done = subprocess.run(
            ["git", "-C", str(_REPO_DIR), *args], capture_output=True, text=True, timeout=5, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip()


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None

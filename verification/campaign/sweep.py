"""Stage 2 of ``slopeland campaign``: every scenario not yet done flown through the engine, each record appended to
``results.jsonl`` as it arrives (a killed campaign resumes with ``--resume``); records as the reports' results."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Mapping
from typing import Any

from ..engine import Keep, Landing, Plan, fly, scenario_result, validated
from ..executors import Executor, pause_at
from ..monitors.results import RunResults
from .prepare import Prepared
from .spec import CampaignSpec

__all__ = ["records_to_results", "sweep"]


def sweep(prep: Prepared, executor: Executor, *, ship_files: bool) -> None:
    """Fly every scenario not yet done on ``executor``, streaming records to the store with a progress line; the
    sweep's wall time goes into ``prep.timings_s["sweep"]`` (also when an interrupt stops it: it propagates, and
    what finished is already in the store). Draws are validated here, one at a time as the workers take them."""
    from ..progress import Progress, verdict_flags

    spec, todo = prep.spec, prep.todo
    stale = sorted(k for k in prep.done if k >= spec.total)
    print(f"campaign {spec.name}: {spec.total} scenarios, {len(prep.done) - len(stale)} already done, "
          f"{len(todo)} to run")  # fmt: skip
    if not executor.crash_safe:
        print(f"note: the {executor.name} executor is not crash-safe and has no time limit", file=sys.stderr)
    start = time.perf_counter()
    progress = Progress(len(todo), label="landings")
    inputs = prep.checked.inputs.shipped() if ship_files else prep.checked.inputs

    def on_landing(landing: Landing) -> None:
        record = landing.record
        record["values"] = spec.values(landing.index)
        prep.store.append(record)
        progress.update(verdict_flags(landing.failed_severities, landing.error is not None))
        pause_at("flying")

    try:
        fly(
            Plan(validated((k, spec.scenario_data(k)) for k in todo), inputs, Keep(only=prep.checked.only), len(todo)),
            executor,
            on_landing,
        )
    finally:
        progress.close()
        prep.store.close()
        prep.timings_s["sweep"] = time.perf_counter() - start


def records_to_results(records: Iterable[Mapping[str, Any]], spec: CampaignSpec) -> RunResults:
    """Records as verify's :class:`RunResults` (metrics and verdicts, no trace columns) for JUnit/JSON; the plant
    parameters flown relabelled with the spec's dispersions as their sources."""
    from ..cosim.flown import with_dispersion_sources

    dispersed = [d.field for d in spec.dispersions]
    out = []
    for r in records:
        flown = r.get("parameters_flown")
        flown = None if flown is None else with_dispersion_sources(flown, dispersed)
        out.append(scenario_result(r, spec.scenario_data(r["index"]), flown=flown))
    return RunResults(out, kind="campaign")

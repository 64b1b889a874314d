"""The failed requirements' overlays of a run's flown scenarios (``plots/requirement_<id>.png``,
:func:`~slopeland.verification.reports.overlays`), each a :class:`~slopeland.verification.engine.Figure` a worker
draws from the traces the landings wrote (``traces/<id>.parquet``): the parent sends file names and verdicts,
never traces. Verify draws them for its folder, a campaign for its re-simulated ``report/``."""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..monitors.sources import RequirementSources
from ..reports import checks_of, overlays
from ..reports.model import ReportView
from ..reports.results_json import ARTEFACTS
from .figures import Figure
from .fly import cached_requirements

if TYPE_CHECKING:
    from ..cosim.trace import Trace
    from ..executors import Executor

__all__ = ["draw_overlays", "overlay", "overlay_figures"]


def overlay_figures(view: ReportView, requirements: list, report_dir: Path,
                    sources: RequirementSources) -> list[Figure]:  # fmt: skip
    """One figure per failed requirement with checked signals (``overlay <id>``), from the view of the run whose
    traces are in ``report_dir``."""
    figures = []
    for requirement_id, (path, title, failing) in overlays(view, checks_of(requirements), report_dir / "plots").items():
        entries = [(label, str(report_dir / ARTEFACTS["trace"].format(verdict.scenario_id)), verdict.to_dict())
                   for label, _, verdict in failing]  # fmt: skip
        figures.append(Figure(f"overlay {requirement_id}", path, overlay, (title, requirement_id, entries, sources),
                              cost=1.0 + 0.1 * len(entries)))  # fmt: skip
    return figures


def draw_overlays(view: ReportView, requirements: list, folder: Path, sources: RequirementSources,
                  executor: Executor) -> tuple[dict[str, Path], float]:  # fmt: skip
    """The overlay of every failed requirement of the run ``view`` shows (its traces in ``folder``) drawn on
    ``executor``'s workers: requirement id -> PNG (one that failed to draw is left out, with a warning line), and
    the seconds that took."""
    from .run import draw

    start = time.perf_counter()
    figures = overlay_figures(view, requirements, folder, sources)
    drawn = {name.split(" ", 1)[1]: path for name, path in draw(figures, executor).items()}
    return drawn, time.perf_counter() - start


def overlay(path: Path, title: str, requirement_id: str, failing: list[tuple[str, str, dict[str, Any]]],
            sources: RequirementSources) -> Path:  # fmt: skip
    """Draw requirement ``requirement_id``'s overlay (``failing``: label, trace file, verdict as a dict) into
    ``path``; the requirement (its checked signals) loaded once per worker from ``sources``."""
    from ..monitors.checked import checked_signals
    from ..monitors.verdict import Verdict
    from ..reports.requirement_plots import plot_requirement

    (requirement,) = [r for r in cached_requirements(sources) if r.id == requirement_id]
    traces = [(label, _trace(file, _stamp(file)), Verdict(**verdict)) for label, file, verdict in failing]
    return plot_requirement(path, title, checked_signals(requirement), traces)


def _stamp(file: str) -> tuple[int, int]:
    status = os.stat(file)
    return status.st_mtime_ns, status.st_size


@functools.lru_cache(maxsize=64)
def _trace(file: str, stamp: tuple[int, int]) -> Trace:
    """A re-simulated trace, read once per worker (a scenario failing many requirements is in many overlays:
    the dispersed campaign's 15 overlays show 32 traces 435 times); ``stamp`` (modification time, size) keys it
    to the file's content."""
    from ..cosim.trace import Trace

    return Trace.from_parquet(file)

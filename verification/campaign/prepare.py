"""Stage 1 of ``slopeland campaign``: everything checked before the folder is owned (:func:`check_inputs`: spec,
requirements, plant binding, controllers; bad input is exit 2 with nothing flown), then in the owned folder the
store opened fresh or resumed (:func:`open_store`)."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..engine import PlantCheck, RunInputs
from ..monitors.requirements import BUILTIN, MARGINS_VERSION, as_sources
from ..options import param
from ..reports.manifest import OutputFolder
from ..reports.model import safe_name
from .spec import CampaignSpec, load_campaign, with_samples
from .store import CampaignStore

if TYPE_CHECKING:
    from .command import CampaignOptions

__all__ = ["CAMPAIGN_FILES", "REPORT_FILES", "Checked", "Prepared", "campaign_files", "check_inputs", "open_store"]

CAMPAIGN_FILES = ("summary.json", "campaign.html", "junit.xml", "results.json")
"""The files of a campaign's folder beside its store, histograms, sensitivity plots and ``report/``."""
REPORT_FILES = ("report/report.html", "report/results.json", "report/junit.xml")
"""The re-simulated scenarios' reports (when the spec keeps any)."""
PREFLIGHT_DRAWS = 64
"""Draws the preflight looks at: enough to meet every controller of a choice dispersion."""


@dataclass(frozen=True)
class Checked:
    """A campaign checked and ready to own its folder: the spec, its requirements, the run's inputs, the time
    limit per landing and what the preflight found about the plant."""

    spec: CampaignSpec
    requirements: list
    inputs: RunInputs
    timeout_s: float
    plant: PlantCheck
    only: tuple[str, ...] = ()
    """``--only``: the requirement ids checked (empty: every requirement of the sources)."""


@dataclass
class Prepared:
    """A campaign in its owned folder: what was checked, the opened store and the landings already done."""

    checked: Checked
    folder: OutputFolder
    store: CampaignStore
    manifest: dict[str, Any]
    done: dict[int, dict[str, Any]]
    kept: list[int] = field(default_factory=list)
    """The indices re-simulated into ``report/``."""
    plot_names: dict[str, str] = field(default_factory=dict)
    """The re-simulated scenarios' plot paths in ``report/`` by scenario id (``plots/<key>_<id>.png``)."""
    timings_s: dict[str, float] = field(default_factory=dict)
    """Wall time of the stages: ``sweep``, ``resimulation``, ``plots``, ``reports``, ``total``."""

    @property
    def spec(self) -> CampaignSpec:
        return self.checked.spec

    @property
    def out(self) -> Path:
        return self.folder.root

    @property
    def todo(self) -> list[int]:
        return [k for k in range(self.spec.total) if k not in self.done]


def check_inputs(opts: CampaignOptions, fmu_path: Path) -> Checked:
    """Load and check the spec, its requirements and the plant before anything is owned or flown (raises
    SlopelandError on bad input). Precedence of the time limit and the requirements: flag > spec > default."""
    from slopeland.errors import ConfigError

    from ..engine import check_pairs, preflight
    from ..monitors.requirements import load_requirements
    from ..monitors.selection import Selection

    spec = load_campaign(opts.spec)
    if opts.samples is not None:
        spec = with_samples(spec, opts.samples)
    sources = as_sources(param("requirements", opts.requirements or None, {"requirements": spec.requirements},
                               defaults={"requirements": BUILTIN}))  # fmt: skip
    requirements = Selection(opts.only).requirements(load_requirements(sources))  # an unknown id: one line
    timeout_s = param("timeout_s", opts.timeout_s, defaults={"timeout_s": spec.time_limit_s})  # (120 s unset)
    scenarios = []
    for k in range(min(spec.total, PREFLIGHT_DRAWS)):
        try:
            scenarios.append(spec.scenario(k))
        except ConfigError:
            continue  # an invalid draw is that scenario's error, recorded in the sweep
    if not scenarios:
        spec.scenario(0)  # raises with the reason
    plant = preflight(
        scenarios, requirements, fmu_path, opts.map_path, timeout_s=timeout_s, signals=spec.dispersed_signals
    )
    check_pairs(requirements, scenarios, sources)
    inputs = RunInputs.of(fmu_path, opts.map_path, sources, plant=opts.plant, fmi=opts.fmi)
    return Checked(spec, requirements, inputs, timeout_s, plant, tuple(r.id for r in requirements) if opts.only else ())


def campaign_files(checked: Checked, plots: bool) -> list[str]:
    """Every file the campaign writes whose name is known before it flies (the kept scenarios' are not)."""
    images = [f"{kind}/{safe_name(r.id)}.png" for r in checked.requirements for kind in ("histograms", "sensitivity")]
    kept = REPORT_FILES if checked.spec.keep_worst or checked.spec.keep_failures else ()
    return [*CAMPAIGN_FILES, *kept, *(images if plots else [])]


def _manifest(spec: CampaignSpec, inputs: RunInputs, only: tuple[str, ...]) -> dict[str, Any]:
    """What the campaign in the folder is (a resume must match it; ``only``: a ``--only`` selection, a key only
    when given, so a store of before it resumes as it did)."""
    return ({"only": list(only)} if only else {}) | {
        "name": spec.name,
        "spec_path": str(Path(spec.source).resolve()),
        "spec_identity": spec.identity(),
        "seed": spec.seed,
        "samples": spec.samples,
        "total": spec.total,
        "fmu_path": str(inputs.fmu_path),
        "fmu_sha256": inputs.fmu_sha256,
        "map_sha256": inputs.map_sha256,
        "requirements_sha256": inputs.requirements_sha256,
        "margins_version": MARGINS_VERSION,
    }


def _shown(indices: Iterable[int]) -> str:
    indices = list(indices)
    return ", ".join(map(str, indices[:5])) + (", ..." if len(indices) > 5 else "")


def open_store(checked: Checked, opts: CampaignOptions, folder: OutputFolder) -> Prepared:
    """In the owned folder: claim the campaign's files, open its store fresh or resumed (raises SlopelandError
    when the folder holds another campaign or files of others); one line each for repaired records."""
    store = CampaignStore(folder.root)
    if opts.resume and store.holds_own_manifest():
        folder.adopt(store.files)
    folder.claim([*store.files, *campaign_files(checked, opts.plots)])
    manifest = _manifest(checked.spec, checked.inputs, checked.only)
    done = store.open(manifest, resume=opts.resume, retry_errors=opts.retry_errors)
    if store.duplicates:
        print(f"note: {store.results_path}: {len(store.duplicates)} indices appeared more than once "
              f"({_shown(store.duplicates)}); kept one record of each", file=sys.stderr)  # fmt: skip
    if store.retried:
        print(f"note: running {len(store.retried)} recorded scenarios again ({_shown(store.retried)})",
              file=sys.stderr)  # fmt: skip
    return Prepared(checked, folder, store, manifest, done)

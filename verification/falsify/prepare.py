"""Everything ``slopeland falsify`` checks before its folder is owned: the spec and its ``[falsify]`` defaults (flag >
spec > default), the requirements and the selection, the plant and the controllers; a :class:`Falsification`."""

from __future__ import annotations

import re
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from slopeland.errors import ConfigError

from ..campaign.spec import CampaignSpec, load_campaign, seed_value
from ..engine import RunInputs, tags_known_everywhere
from ..monitors.requirements import BUILTIN, Requirement, applicable, as_sources
from ..options import DEFAULT_OPTIMIZER, OPTIMIZERS, STOP_RULES, param
from ..validation import Fields
from .objective import OBJECTIVE_VERSION, Target
from .space import SearchSpace, search_space

if TYPE_CHECKING:
    from ..cosim.scenario import Scenario
    from .command import FalsifyOptions

__all__ = ["DEFAULTS", "Falsification", "default_noise_seed", "manifest", "prepare", "refusal"]

DEFAULTS: dict[str, Any] = {"budget": 300, "optimizer": DEFAULT_OPTIMIZER, "stop": "first", "seed": 0,
                            "requirements": BUILTIN, "noise_seed": None, "runs": 1}  # fmt: skip
"""Defaults when neither a flag nor the spec says otherwise (the noise seed's: :func:`default_noise_seed`)."""


@dataclass
class Falsification:
    """A falsification ready to run: what is searched, for which requirements, with which settings."""

    spec: CampaignSpec
    space: SearchSpace
    requirements: list[Requirement]
    selected: list[Requirement]
    targets: list[Target]
    inputs: RunInputs
    budget: int
    """Simulations per requirement and run."""
    optimizer: str
    seed: int
    noise_seed: int
    stop: str
    out: Path
    timeout_s: float
    runs: int = 1
    """Independent searches per target, seeds ``seed`` .. ``seed + runs - 1`` (:mod:`.runs`)."""
    seed_from: Path | None = None
    starts: dict[tuple[str, int], np.ndarray] = field(default_factory=dict)
    """(target name, point index) -> the campaign landings its searches start from (``--seed-from``)."""
    manifest: dict[str, Any] = field(default_factory=dict)
    plant_warnings: tuple[str, ...] = ()
    """What the preflight found about the plant (falsify.json and the summary carry it)."""


def default_noise_seed(spec: CampaignSpec) -> int:
    """The sensor seed every candidate flies with unless ``[falsify] noise_seed`` says otherwise."""
    sequence = np.random.SeedSequence([spec.seed, zlib.crc32(b"falsify-noise")])
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


def _count(flag: str, value: Any) -> int:
    """``--budget`` or ``--runs`` as an integer >= 1 (the flag arrives as text: '1.5' or 'ten' is one clear
    line)."""
    if isinstance(value, str):
        if not re.fullmatch(r"[+-]?\d+", value.strip()):
            raise ConfigError(f"{flag}: must be an integer >= 1 (got {value!r})")
        value = int(value)
    return Fields().integer(flag, value, ge=1)


def refusal(requirement: Requirement, tags: tuple[str, ...], signals: frozenset[str] | None) -> str | None:
    """Why a selected requirement cannot be searched for this spec (None: it can).

    One condition per reason: n/a for the spec's tags; unverifiable when the spec's controller lacks a signal
    the requirement reads (``signals``: the controller's signal names; None when a user's controller could not
    be made to tell them), so no landing could falsify it.
    """
    if not applicable(requirement, tags):
        excludes = f", excludes {list(requirement.excludes)}" if requirement.excludes else ""
        return (f"n/a for this spec: applies to {list(requirement.applies_to)}{excludes}, its scenarios are tagged "
                f"{list(tags)}")  # fmt: skip
    missing = sorted(requirement.controller_signals - signals) if signals is not None else []
    if missing:
        return f"unverifiable: the spec's controller has no signal {', '.join(missing)}"
    return None


def _select(requirements: list[Requirement], only: tuple[str, ...], tags: tuple[str, ...],
            signals: frozenset[str] | None) -> list[Requirement]:  # fmt: skip
    """The requirements ``--only`` names, each refused when it cannot be searched; without ``--only`` every
    requirement that can be (the others are named in one note; none left is refused)."""
    by_id = {r.id: r for r in requirements}
    refused: dict[str, str] = {}
    for rid in only or by_id:
        if rid not in by_id:
            raise ConfigError(f"--only: unknown requirement ID {rid!r} (known: {', '.join(by_id)})")
        why = refusal(by_id[rid], tags, signals)
        if why:
            refused[rid] = why
    kept = [by_id[rid] for rid in dict.fromkeys(only or by_id) if rid not in refused]
    if refused and (only or not kept):
        rid, why = next(iter(refused.items()))
        raise ConfigError(f"{by_id[rid].source} [{rid}]: cannot be falsified: {why}")
    noted = {rid: why for rid, why in refused.items() if not _for_other_kinds(by_id[rid], tags)}
    if noted:
        print(f"note: not searched ({len(noted)}): " + "; ".join(f"{rid} {why}" for rid, why in noted.items()),
              file=sys.stderr)  # fmt: skip
    return kept


def _for_other_kinds(requirement: Requirement, tags: tuple[str, ...]) -> bool:
    """Whether ``requirement`` applies only to the scenarios of built-in controllers the spec does not fly (as
    requirements/estimation.toml's to ``indi-flow``) or beyond the envelope (requirements/envelope.toml's): not
    worth a note."""
    return not applicable(requirement, tags) and set(requirement.applies_to) <= tags_known_everywhere()


def _method(fields: Fields, opts: FalsifyOptions, settings: dict[str, Any]) -> tuple[str, str]:
    """The search method and stop rule (flag > spec > default), each one of the registry's; a method whose
    library is missing is refused here, before anything flies."""
    from .optimisers import method_missing

    optimizer = fields.choice("--optimizer", param("optimizer", opts.optimizer, settings, defaults=DEFAULTS),
                              OPTIMIZERS)  # fmt: skip
    missing = method_missing(optimizer)
    if missing:
        raise ConfigError(f"--optimizer {optimizer}: {missing}")
    return optimizer, fields.choice("--stop", param("stop", opts.stop, settings, defaults=DEFAULTS), STOP_RULES)


def prepare(opts: FalsifyOptions, fmu_path: Path) -> Falsification:
    """Load and check everything; raises SlopelandError on bad input (nothing flies)."""
    from ..engine import preflight
    from ..monitors.requirements import load_requirements

    spec = load_campaign(opts.spec)
    settings, space, fields = dict(spec.falsify), search_space(spec), Fields()
    optimizer, stop = _method(fields, opts, settings)
    seed = seed_value(fields, "--seed", param("seed", opts.search_seed, settings, defaults=DEFAULTS))
    runs = _count("--runs", param("runs", opts.runs, settings, defaults=DEFAULTS))
    if seed + runs > 2**32:
        raise ConfigError(f"--runs: the seeds {seed}..{seed + runs - 1} must stay below 2**32")
    sources = as_sources(param("requirements", opts.requirements or None, settings,
                               {"requirements": spec.requirements}, defaults=DEFAULTS))  # fmt: skip
    requirements = load_requirements(sources)
    centres = _centre_scenarios(space)
    timeout_s = param("timeout_s", opts.timeout_s, defaults={"timeout_s": spec.time_limit_s})
    selected = _select(requirements, opts.only, tuple(spec.base.get("tags", ())), _signals(centres, timeout_s))
    targets = [Target.combined(selected)] if opts.combined else [Target.single(r) for r in selected]
    starts = _starts(opts.seed_from, spec, space, targets, optimizer)
    plant = preflight(
        centres, requirements, fmu_path, opts.map_path, timeout_s=timeout_s, signals=spec.dispersed_signals
    )
    return Falsification(
        spec=spec, space=space, requirements=requirements, selected=selected, targets=targets,
        inputs=RunInputs.of(fmu_path, opts.map_path, sources, plant=opts.plant, fmi=opts.fmi),
        budget=_count("--budget", param("budget", opts.budget, settings, defaults=DEFAULTS)), optimizer=optimizer,
        seed=seed, runs=runs,
        noise_seed=param("noise_seed", None, settings, defaults={"noise_seed": default_noise_seed(spec)}),
        stop=stop, out=Path(opts.out or Path("out/falsify") / spec.name), timeout_s=timeout_s,
        seed_from=opts.seed_from, starts=starts, plant_warnings=plant.warnings,
    )  # fmt: skip


def _starts(folder: Path | None, spec: CampaignSpec, space: SearchSpace, targets: list[Target],
            optimizer: str) -> dict[tuple[str, int], np.ndarray]:  # fmt: skip
    """The campaign landings the searches start from (none without ``--seed-from``); refused for a method that
    does not start from given landings."""
    if folder is None:
        return {}
    from .optimisers import check_starts
    from .seeding import campaign_starts

    check_starts(optimizer)
    return campaign_starts(Path(folder), spec, space, targets)


def _centre_scenarios(space: SearchSpace) -> list[Scenario]:
    """The box centre on every enumerated point: what preflight and the signal check look at."""
    from ..cosim.scenario import validate_scenario

    centre = [0.5] * space.d
    return [validate_scenario(space.scenario(centre, point, "preflight", 0), f"{space.spec.source} [centre]")
            for point in space.points]  # fmt: skip


def _signals(scenarios: list[Scenario], timeout_s: float) -> frozenset[str] | None:
    """The signal names every candidate's controller has (those of each centre scenario's controller; a user's
    made in a supervised child), None when a user's controller could not be made there."""
    from ..engine import controller_signals

    made = controller_signals(scenarios, timeout_s)
    return None if None in made else frozenset.intersection(*map(frozenset, made))


def manifest(plan: Falsification, combined: bool) -> dict[str, Any]:
    """What the store's records depend on (a resume must match it; the budget may differ)."""
    from .optimisers import describe

    return {
        "name": plan.spec.name,
        "spec_path": str(Path(plan.spec.source).resolve()),
        "spec_identity": plan.spec.identity(),
        "requirement_ids": [r.id for r in plan.selected],
        "requirements_sha256": plan.inputs.requirements_sha256,
        "combined": combined,
        "optimizer": describe(plan.optimizer),
        "seed": plan.seed,
        "noise_seed": plan.noise_seed,
        "objective_version": OBJECTIVE_VERSION,
        "fmu_sha256": plan.inputs.fmu_sha256,
        "map_sha256": plan.inputs.map_sha256,
        "budget": plan.budget,
        "runs": plan.runs,
        "seed_from": None if plan.seed_from is None else str(Path(plan.seed_from).resolve()),
    }

"""``slopeland falsify``: search a campaign spec's scenario space for landings that break the selected requirements.

Stages: :func:`prepare` (spec, ``[falsify]`` defaults, requirements, selection and preflight; bad input raises
before anything flies), :func:`run_searches` (one search per requirement, or one ``--combined`` search, on each
enumerated point, the budget split evenly over the points), then :mod:`.outputs` (noise re-check, falsifying
scenarios with replay, ``falsify.json``, ``convergence.png``). Exit code: 0 nothing falsified within the budget,
1 a selected requirement falsified or every landing errored (nothing was verified), 2 bad input, 130 / 143
interrupted (partial outputs written).
"""

from __future__ import annotations

import re
import shlex
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from slopeland.errors import ConfigError
from slopeland.verification.campaign.command import RunInputs, worker_counts
from slopeland.verification.campaign.spec import FALSIFY_STOPS, CampaignSpec, load_campaign, seed_value
from slopeland.verification.executors import Executor, Interrupted
from slopeland.verification.falsify.objective import OBJECTIVE_VERSION, Target
from slopeland.verification.falsify.optimisers import OPTIMIZERS, describe
from slopeland.verification.falsify.search import Search, SearchContext
from slopeland.verification.falsify.space import SearchSpace, search_space
from slopeland.verification.falsify.store import FalsifyStore
from slopeland.verification.monitors.requirements import BUILTIN, Requirement, applicable, as_sources
from slopeland.verification.validation import Fields

if TYPE_CHECKING:
    from slopeland.verification.cosim.scenario import Scenario

__all__ = ["DEFAULTS", "FalsifyOptions", "Plan", "falsify_command", "prepare", "refusal", "run_searches"]

DEFAULTS: dict[str, Any] = {"budget": 300, "optimizer": "cma", "stop": "first", "seed": 0}
"""Defaults when neither a flag nor the spec's ``[falsify]`` table says otherwise."""


@dataclass(frozen=True)
class FalsifyOptions:
    """What ``slopeland falsify`` was asked to do (the CLI's flags, typed); None = not given."""

    spec: str
    only: str | None = None
    requirements: tuple[str, ...] | None = None
    budget: str | int | None = None
    optimizer: str | None = None
    seed: int | None = None
    stop: str | None = None
    combined: bool = False
    jobs: int = 0
    scheduler: str | None = None
    dask_local: int | None = None
    serial: bool = False
    timeout_s: float | None = None
    plant: Path | None = None
    map_path: Path | None = None
    fmi: int = 3
    plots: bool = True
    recordings: bool = True
    out: Path | None = None
    resume: bool = False
    overwrite: bool = False


@dataclass
class Plan:
    """A falsification ready to run: what is searched, for which requirements, with which settings."""

    spec: CampaignSpec
    space: SearchSpace
    requirements: list[Requirement]
    selected: list[Requirement]
    targets: list[Target]
    inputs: RunInputs
    budget: int
    optimizer: str
    seed: int
    noise_seed: int
    stop: str
    out: Path
    timeout_s: float
    manifest: dict[str, Any] = field(default_factory=dict)
    plant_warnings: tuple[str, ...] = ()
    """What the preflight found about the plant (falsify.json and the summary carry it)."""


def default_noise_seed(spec: CampaignSpec) -> int:
    """The sensor seed every candidate flies with unless ``[falsify] noise_seed`` says otherwise."""
    sequence = np.random.SeedSequence([spec.seed, zlib.crc32(b"falsify-noise")])
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


def _budget(value: Any) -> int:
    """``--budget`` as an integer >= 1 (the flag arrives as text: '1.5' or 'ten' is one clear line)."""
    if isinstance(value, str):
        if not re.fullmatch(r"[+-]?\d+", value.strip()):
            raise ConfigError(f"--budget: must be an integer >= 1 (got {value!r})")
        value = int(value)
    return Fields().integer("--budget", value, ge=1)


def refusal(requirement: Requirement, tags: tuple[str, ...], signals: frozenset[str] | None) -> str | None:
    """Why a selected requirement cannot be searched for this spec (None: it can).

    One condition per reason: n/a for the spec's tags; unverifiable when the spec's controller lacks a signal
    the requirement reads (``signals``: the controller's signal names; None when a user's controller could not
    be made to tell them), so no landing could falsify it.
    """
    if not applicable(requirement, tags):
        return f"n/a for this spec: applies to {list(requirement.applies_to)}, its scenarios are tagged {list(tags)}"
    missing = sorted(requirement.controller_signals - signals) if signals is not None else []
    if missing:
        return f"unverifiable: the spec's controller has no signal {', '.join(missing)}"
    return None


def _select(requirements: list[Requirement], only: str | None, tags: tuple[str, ...],
            signals: frozenset[str] | None) -> list[Requirement]:  # fmt: skip
    """The requirements ``--only`` names, each refused when it cannot be searched; without ``--only`` every
    requirement that can be (the others are named in one note; none left is refused)."""
    by_id = {r.id: r for r in requirements}
    ids = list(by_id) if only is None else [i.strip() for i in only.split(",") if i.strip()]
    if not ids:
        raise ConfigError(f"--only: no requirement ID given (got {only!r})")
    refused: dict[str, str] = {}
    for rid in ids:
        if rid not in by_id:
            raise ConfigError(f"--only: unknown requirement ID {rid!r} (known: {', '.join(by_id)})")
        why = refusal(by_id[rid], tags, signals)
        if why:
            refused[rid] = why
    kept = [by_id[rid] for rid in dict.fromkeys(ids) if rid not in refused]
    if refused and (only is not None or not kept):
        rid, why = next(iter(refused.items()))
        raise ConfigError(f"{by_id[rid].source} [{rid}]: cannot be falsified: {why}")
    if refused:
        print(f"note: not searched ({len(refused)}): " + "; ".join(f"{rid} {why}" for rid, why in refused.items()),
              file=sys.stderr)  # fmt: skip
    return kept


def prepare(opts: FalsifyOptions, fmu_path: Path) -> Plan:
    """Load and check everything; raises SlopelandError on bad input (nothing flies)."""
    from slopeland.verification.monitors.requirements import load_requirements
    from slopeland.verification.pipeline import preflight

    spec = load_campaign(opts.spec)
    settings = {**DEFAULTS, **spec.falsify}
    space = search_space(spec)
    fields = Fields()
    optimizer = fields.choice("--optimizer", opts.optimizer or settings["optimizer"], OPTIMIZERS)  # CLI: not staliro
    stop = fields.choice("--stop", opts.stop or settings["stop"], FALSIFY_STOPS)
    seed = seed_value(fields, "--seed", settings["seed"] if opts.seed is None else opts.seed)
    sources = as_sources(opts.requirements or settings.get("requirements") or spec.requirements or BUILTIN)
    requirements = load_requirements(sources)
    tags = tuple(spec.base.get("tags", ()))
    centres = _centre_scenarios(space)
    timeout_s = opts.timeout_s or spec.time_limit_s
    selected = _select(requirements, opts.only, tags, _controller_signals(centres, timeout_s))
    targets = [Target.combined(selected)] if opts.combined else [Target.single(r) for r in selected]
    inputs = RunInputs(fmu_path, opts.map_path, sources)
    plant = preflight(centres, requirements, inputs.fmu_path, inputs.map_path, timeout_s=timeout_s)
    return Plan(spec=spec, space=space, requirements=requirements, selected=selected, targets=targets,
                inputs=inputs, budget=_budget(opts.budget if opts.budget is not None else settings["budget"]),
                optimizer=optimizer, seed=seed, noise_seed=settings.get("noise_seed", default_noise_seed(spec)),
                stop=stop, out=Path(opts.out or Path("out/falsify") / spec.name), timeout_s=timeout_s,
                plant_warnings=plant.warnings)  # fmt: skip


def _centre_scenarios(space: SearchSpace) -> list[Scenario]:
    """The box centre on every enumerated point: what preflight and the signal check look at."""
    from slopeland.verification.cosim.scenario import validate_scenario

    centre = [0.5] * space.d
    return [validate_scenario(space.scenario(centre, point, "preflight", 0), f"{space.spec.source} [centre]")
            for point in space.points]  # fmt: skip


def _controller_signals(scenarios: list[Scenario], timeout_s: float) -> frozenset[str] | None:
    """The signal names every candidate's controller has (those of each centre scenario's controller; a user's
    made in a supervised child), None when a user's controller could not be made there."""
    from slopeland.verification.pipeline import controller_signals

    made = controller_signals(scenarios, timeout_s)
    return None if None in made else frozenset.intersection(*map(frozenset, made))


def manifest(plan: Plan, combined: bool) -> dict[str, Any]:
    """What the store's records depend on (a resume must match it; the budget may differ)."""
    from slopeland.verification.campaign.command import requirements_sha
    from slopeland.verification.cosim.archive import sha256_file

    return {
        "name": plan.spec.name,
        "spec_path": str(Path(plan.spec.source).resolve()),
        "spec_identity": plan.spec.identity(),
        "requirement_ids": [r.id for r in plan.selected],
        "requirements_sha256": requirements_sha(plan.inputs.requirements),
        "combined": combined,
        "optimizer": describe(plan.optimizer),
        "seed": plan.seed,
        "noise_seed": plan.noise_seed,
        "objective_version": OBJECTIVE_VERSION,
        "fmu_sha256": sha256_file(plan.inputs.fmu_path),
        "map_sha256": sha256_file(plan.inputs.map_path) if plan.inputs.map_path else None,
        "budget": plan.budget,
    }


def point_budgets(budget: int, points: int) -> list[int]:
    """The budget split evenly over the enumerated points (the first ones get the remainder)."""
    return [budget // points + (1 if e < budget % points else 0) for e in range(points)]


def run_searches(plan: Plan, ctx: SearchContext, out: dict[str, list[Search]] | None = None) -> dict[str, list[Search]]:
    """Every search of the plan, in order: per target, the enumerated points one after another.

    With ``--stop first`` a target's remaining points are skipped once one of its searches falsified. Searches are
    added to ``out`` as they start, so an interrupted run still holds what was done.
    """
    points = len(plan.space.points)
    out = {} if out is None else out
    for target in plan.targets:
        out[target.name] = searches = []
        for e, budget in enumerate(point_budgets(plan.budget, points)):
            search = Search(ctx, target, e, budget, target.name if points == 1 else f"{target.name}.p{e}")
            searches.append(search)
            if search.run().first_falsifying is not None and ctx.stop_first:
                break
    return out


LOG_STEPS = 10
"""Off a terminal (a CI log, a pipe), a search writes a line each tenth of its budget, and at its end."""


def _progress_line(search: Search) -> None:
    """The search's progress on stderr after each generation: redrawn in place on a terminal (a new line at the
    search's end); otherwise one line per :data:`LOG_STEPS`-th of the budget crossed, and the last."""
    best = min(search.scores) if search.scores else float("nan")
    found = f", falsified at {search.first_falsifying}" if search.first_falsifying else ""
    line = (f"  {search.name}: {search.used}/{search.budget} landings, generation {search.generations}, "
            f"best objective {best:+.4g}{found}")  # fmt: skip
    done = search.used >= search.budget or (search.ctx.stop_first and search.first_falsifying is not None)
    if sys.stderr.isatty():
        print("\r" + line.ljust(100), end="\n" if done else "", file=sys.stderr, flush=True)
        return
    step = max(1, search.budget // LOG_STEPS)
    last = search.used - search.generation_size  # landings before this generation
    if done or search.used // step > last // step:
        print(line, file=sys.stderr)


def falsify_command(opts: FalsifyOptions, fmu_path: Path, argv: list[str]) -> int:
    """Run (or resume) a falsification and write its outputs; return the exit code."""
    from slopeland.verification.executors import make_executor
    from slopeland.verification.falsify.outputs import NOISE_RECHECK_SEEDS, falsify_files, write_outputs, written_files
    from slopeland.verification.reports.manifest import owned_output

    start = time.perf_counter()
    plan = prepare(opts, fmu_path)
    with owned_output(plan.out, shlex.join(argv), overwrite=opts.overwrite) as folder:
        plan.out = folder.root
        store = FalsifyStore(plan.out)
        if opts.resume and store.holds_own_manifest():
            folder.adopt(store.files)
        folder.claim([*store.files, *falsify_files(plan)])
        plan.manifest = manifest(plan, opts.combined)
        stored = store.open(plan.manifest, resume=opts.resume)
        landings = max(plan.budget * len(plan.targets), NOISE_RECHECK_SEEDS)
        executor = make_executor(**worker_counts(opts, landings), scheduler=opts.scheduler, serial=opts.serial,
                                 timeout_s=plan.timeout_s)  # fmt: skip
        ctx = SearchContext(plan.space, plan.inputs, executor, store, stored, plan.optimizer, plan.seed,
                            plan.noise_seed, plan.stop == "first", ship_files=bool(opts.scheduler),
                            on_generation=_progress_line)  # fmt: skip
        _print_plan(plan, executor)
        searches: dict[str, list[Search]] = {}
        try:
            with executor:
                run_searches(plan, ctx, searches)
                doc = write_outputs(plan, opts, searches, executor, argv, time.perf_counter() - start)
        except Interrupted as exc:  # the partial summary (no re-flights); the store holds every finished landing
            store.close()
            write_outputs(
                plan, opts, searches, executor, argv, time.perf_counter() - start, interrupted=exc.signal_name
            )
            folder.record([*store.files, "falsify.json"])
            print(f"slopeland: interrupted ({exc}); partial falsify.json written, every finished landing is in "
                  f"{store.results_path}: continue with --resume", file=sys.stderr)  # fmt: skip
            return exc.exit_code  # stop_on_signals (slopeland.verification.cli.main) raised it
        finally:
            store.close()
        folder.record([*store.files, *written_files(doc, opts)])
    entries = doc["requirements"].values()
    nothing_flew = all(e["simulations_used"] == e["errored"] for e in entries)  # not one landing to judge by
    if nothing_flew:
        print("slopeland: every landing of the search errored: nothing was verified (see falsify.json)",
              file=sys.stderr)  # fmt: skip
    return 1 if nothing_flew or any(e["falsified"] for e in entries) else 0


def _print_plan(plan: Plan, executor: Executor) -> None:
    space = plan.space
    print(f"falsify {plan.spec.name}: {space.d} searched dimensions "
          f"({', '.join(d.field for d in space.dimensions)}), {len(space.points)} enumerated point(s), "
          f"fixed: {', '.join(space.fixed) or 'none'}")  # fmt: skip
    print(f"  optimizer {plan.optimizer} {describe(plan.optimizer)['settings']}; seed {plan.seed}, noise seed "
          f"{plan.noise_seed}, budget {plan.budget} per target, stop {plan.stop}; targets "
          f"{', '.join(t.name for t in plan.targets)}; {executor.workers} {executor.name} worker(s)")  # fmt: skip

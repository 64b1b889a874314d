"""``slopeland falsify``: search a campaign spec's scenario space for landings that break the selected requirements.

Stages: options -> :func:`~.prepare.prepare` (spec, ``[falsify]`` defaults, requirements, selection and preflight;
bad input raises before anything flies) -> the owned folder and its store -> :func:`.runs.run_searches` (one search per
requirement, or one ``--combined`` search, on each enumerated point, the budget split evenly over the points,
every generation flown on the engine) -> :mod:`.outputs` (falsifying scenarios replayed on the engine with their
trace, plot and recording, the noise re-check, ``falsify.json``, ``convergence.png``). Exit code: 0 nothing
falsified within the budget (or, with ``--robust-only``, only seed-specific falsifications), 1 a selected
requirement falsified or every landing errored (nothing was verified),
2 bad input, 130 / 143 interrupted at any instant after the folder is owned (partial outputs written).
"""

from __future__ import annotations

import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..engine import executor_for, owned_run
from ..executors import Executor, Interrupted, pause_at
from ..options import SpecOptions
from ..reports.manifest import OutputFolder
from .prepare import Falsification, manifest, prepare
from .runs import run_searches, search_other_runs
from .search import Search, SearchContext
from .store import FalsifyStore

__all__ = ["FalsifyOptions", "falsify_command"]

LOG_STEPS = 10
"""Off a terminal (a CI log, a pipe), a search writes a line each tenth of its budget, and at its end."""


@dataclass(frozen=True, kw_only=True)
class FalsifyOptions(SpecOptions):
    """What ``slopeland falsify`` was asked to do beyond the shared options (the CLI's flags, typed)."""

    budget: str | int | None = None
    optimizer: str | None = None
    search_seed: int | None = None
    """``--seed``: the optimiser's seed (``run --seed`` is a scenario's sensor seed: another field)."""
    stop: str | None = None
    combined: bool = False
    robust_only: bool = False
    """``--robust-only``: exit 0 when every falsification found is seed-specific (:mod:`.noise`)."""
    runs: str | int | None = None
    """``--runs``: independent searches per target (:mod:`.runs`)."""
    seed_from: Path | None = None
    """``--seed-from``: a campaign folder of the spec whose worst landings start the searches (:mod:`.seeding`)."""


@dataclass
class _Falsify:
    """One falsification run and what it has done so far (the partial outputs read it after an interrupt)."""

    opts: FalsifyOptions
    plan: Falsification
    argv: list[str]
    start: float
    store: FalsifyStore | None = None
    searches: dict[str, list[Search]] = field(default_factory=dict)
    other_runs: list[dict[str, list[Search]]] = field(default_factory=list)
    """Runs 1 .. N - 1 of ``--runs N`` (:mod:`.runs`)."""
    executor: dict[str, Any] = field(default_factory=lambda: {"name": "processes", "workers": 0})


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
    else:
        step = max(1, search.budget // LOG_STEPS)
        last = search.used - search.generation_size  # landings before this generation
        if done or search.used // step > last // step:
            print(line, file=sys.stderr)
    pause_at("flying")


def falsify_command(opts: FalsifyOptions, fmu_path: Path, argv: list[str]) -> int:
    """Run (or resume) a falsification and write its outputs; return the exit code."""
    start = time.perf_counter()
    run = _Falsify(opts, prepare(opts, fmu_path), argv, start)
    return owned_run(run.plan.out, shlex.join(argv), lambda folder: _fly(run, folder),
                     lambda folder, exc: _stopped(run, folder, exc), overwrite=opts.overwrite)  # fmt: skip


def _open(run: _Falsify, folder: OutputFolder) -> dict:
    """The store in the owned folder, fresh or resumed (its files claimed); the stored records by key."""
    from .outputs import falsify_files

    plan = run.plan
    plan.out = folder.root
    run.store = store = FalsifyStore(plan.out)
    if run.opts.resume and store.holds_own_manifest():
        folder.adopt(store.files)
    folder.claim([*store.files, *falsify_files(plan)])
    plan.manifest = manifest(plan, run.opts.combined)
    return store.open(plan.manifest, resume=run.opts.resume)


def _fly(run: _Falsify, folder: OutputFolder) -> int:
    """Every search on one executor, then the outputs with the falsifying cases replayed on it."""
    from .noise import NOISE_RECHECK_SEEDS
    from .outputs import write_outputs, written_files

    plan, opts = run.plan, run.opts
    stored = _open(run, folder)
    pause_at("planned")
    landings = max(plan.budget * len(plan.targets) * plan.runs, NOISE_RECHECK_SEEDS)
    try:
        with executor_for(opts.where, landings, plan.timeout_s, plots=False) as executor:  # plots: by the parent
            run.executor = {"name": executor.name, "workers": executor.workers}
            ctx = SearchContext(plan.space, plan.inputs, executor, run.store, stored, plan.optimizer, plan.seed,
                                plan.noise_seed, plan.stop == "first", ship_files=bool(opts.where.scheduler),
                                on_generation=_progress_line, starts=plan.starts)  # fmt: skip
            _print_plan(plan, executor)
            run_searches(plan, ctx, run.searches)
            search_other_runs(plan, ctx, run.other_runs)
            run.store.close()
            pause_at("tail")
            doc = write_outputs(plan, opts, run.searches, run.executor, run.argv, time.perf_counter() - run.start,
                                executor=executor, other_runs=run.other_runs)  # fmt: skip
    finally:
        run.store.close()
    folder.record([*run.store.files, *written_files(doc, opts)])
    entries = doc["requirements"].values()
    nothing_flew = all(e["simulations_used"] == e["errored"] for e in entries)  # not one landing to judge by
    if nothing_flew:
        print("slopeland: every landing of the search errored: nothing was verified (see falsify.json)",
              file=sys.stderr)  # fmt: skip
    return 1 if nothing_flew or falsified_for_exit(entries, opts.robust_only) else 0


def falsified_for_exit(entries: Any, robust_only: bool) -> bool:
    """Whether a falsification sets the exit code: any, or with ``robust_only`` any not seed-specific (said so
    when that leaves none)."""
    from .noise import SEED_SPECIFIC

    falsified = [e for e in entries if e["falsified"]]
    counted = [e for e in falsified if not (robust_only and e["label"] == SEED_SPECIFIC)]
    if falsified and not counted:
        print(f"slopeland: only seed-specific falsifications ({len(falsified)}): exit 0 with --robust-only",
              file=sys.stderr)  # fmt: skip
    return bool(counted)


def _stopped(run: _Falsify, folder: OutputFolder, exc: Interrupted) -> int:
    """The partial summary of what was flown (no re-flights); the store holds every finished landing."""
    from .outputs import write_outputs, written_files

    if run.store is None:
        _open(run, folder)
    run.store.close()
    doc = write_outputs(run.plan, run.opts, run.searches, run.executor, run.argv, time.perf_counter() - run.start,
                        interrupted=exc.signal_name, other_runs=run.other_runs)  # fmt: skip
    folder.record([*run.store.files, *written_files(doc, run.opts)])
    print(f"slopeland: interrupted ({exc}); partial falsify.json written, every finished landing is in "
          f"{run.store.results_path}: continue with --resume", file=sys.stderr)  # fmt: skip
    return exc.exit_code


def _print_plan(plan: Falsification, executor: Executor) -> None:
    from .optimisers import describe

    space = plan.space
    print(f"falsify {plan.spec.name}: {space.d} searched dimensions "
          f"({', '.join(d.field for d in space.dimensions)}), {len(space.points)} enumerated point(s), "
          f"fixed: {', '.join(space.fixed) or 'none'}")  # fmt: skip
    print(f"  optimizer {plan.optimizer} {describe(plan.optimizer)['settings']}; seed {plan.seed}, noise seed "
          f"{plan.noise_seed}, budget {plan.budget} per target, stop {plan.stop}"
          f"{f', {plan.runs} runs (seeds {plan.seed}-{plan.seed + plan.runs - 1})' if plan.runs > 1 else ''}; targets "
          f"{', '.join(t.name for t in plan.targets)}; {executor.workers} {executor.name} worker(s)")  # fmt: skip

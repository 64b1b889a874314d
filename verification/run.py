"""``slopeland run``: fly one landing from a scenario file and/or flags, print its summary, save its trace.

The scenario, plant binding and output paths are checked in this process (bad input: exit code 2, nothing
flown; ``--out`` is locked and its files claimed, see :mod:`~slopeland.verification.reports.manifest`); the
landing itself flies in a supervised child process with a wall-clock limit (``--timeout``, default
:data:`~slopeland.verification.executors.DEFAULT_TIME_LIMIT_S`), which also imports and makes a user's
``module:Class`` controller, so a crashing or hanging FMU or a failing controller (also one that exits or
hangs while it is made) ends the command with one line and exit code 1, never a dead or stuck terminal.
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .cosim.scenario import Scenario, load_scenario, validate_scenario
from .engine import Landing, RunInputs
from .executors import DEFAULT_TIME_LIMIT_S
from .options import Options, param
from .reports.landing import RUN_FILES, json_metrics, save_trace, summary_text

if TYPE_CHECKING:
    from .engine import PlantCheck
    from .monitors.results import ScenarioResult
    from .reports.manifest import OutputFolder

#: Flags of ``slopeland run`` that override scenario keys.
_FLAG_KEYS = {
    "setpoint": "setpoint_per_s",
    "slope": "slope_deg",
    "h0": "h0_m",
    "duration": "duration_s",
    "step": "step_s",
    "seed": "seed",
}


@dataclass(frozen=True, kw_only=True)
class RunOptions(Options):
    """What ``slopeland run`` was asked to do beyond the shared options (the CLI's flags, typed); None = not given."""

    scenario: Path | None = None
    controller: str | None = None
    setpoint: float | None = None
    slope: float | None = None
    h0: float | None = None
    duration: float | None = None
    step: float | None = None
    seed: int | None = None
    campaign: str | None = None
    index: int | None = None
    json: bool = False
    rrd: Path | None = None
    check: bool = False


def scenario_from_args(args: RunOptions) -> Scenario:
    """The scenario of a ``run``: the file's (if given) with flag overrides applied, then validated."""
    source = str(args.scenario) if args.scenario else "command line"
    raw: dict[str, Any] = dict(load_scenario(args.scenario).data) if args.scenario else {"id": "run"}
    if args.campaign is not None or args.index is not None:
        source, raw = _campaign_scenario(args)
    for flag, key in _FLAG_KEYS.items():
        value = getattr(args, flag)
        if value is not None:
            raw[key] = value
    if args.controller:
        controller = dict(raw.get("controller", {}))
        if controller.get("name", args.controller) != args.controller:
            controller = {}  # another controller's settings do not apply
        controller["name"] = args.controller
        raw["controller"] = controller
    return validate_scenario(raw, source)


def _campaign_scenario(args: RunOptions) -> tuple[str, dict[str, Any]]:
    """Scenario ``--index`` of ``--campaign`` as plain data (exactly what the campaign's worker flew)."""
    from slopeland.errors import ConfigError

    from .campaign.spec import load_campaign

    if args.campaign is None or args.index is None:
        raise ConfigError("--campaign and --index go together (slopeland run --campaign SPEC --index K)")
    if args.scenario:
        raise ConfigError("give either a scenario file or --campaign SPEC --index K, not both")
    spec = load_campaign(args.campaign)
    if args.index < 0:
        raise ConfigError(f"--index: must be >= 0 (got {args.index})")
    return f"{spec.source} [scenario {args.index}]", spec.scenario_data(args.index)


def _check_inputs(opts: RunOptions, scenario: Scenario, plant_path: Path) -> tuple[RunInputs, PlantCheck]:
    """Plant binding (the FMU probed once in a child), parameters, the controller's and the requirements' signals
    of ``--check`` (a user's controller made in a supervised child) and the ``--rrd`` path, before anything flies
    (raises SlopelandError); the run's inputs and what the preflight found about the plant."""
    from .engine import cached_requirements, preflight
    from .monitors.sources import BUILTIN, as_sources
    from .outdir import prepare_file

    sources = as_sources(opts.requirements or BUILTIN) if opts.check else ()
    requirements = cached_requirements(sources)
    if opts.only:
        from .monitors.selection import Selection

        requirements = Selection(opts.only).requirements(requirements)  # an unknown id: one line
    # one run checked alone: other tags do not apply
    plant = preflight([scenario], requirements, plant_path, opts.map_path, check_tags=False, timeout_s=_timeout(opts))
    if opts.rrd:
        prepare_file(opts.rrd, "--rrd")
    return RunInputs.of(plant_path, opts.map_path, sources, plant=opts.plant, fmi=opts.fmi), plant


def _timeout(opts: RunOptions) -> float:
    return param("timeout_s", opts.timeout_s, defaults={"timeout_s": DEFAULT_TIME_LIMIT_S})


def run_command(opts: RunOptions, plant_path: Path, command: str = "slopeland run") -> int:
    """Run one landing; exit 0 when it flew (whatever its outcome), 1 when it could not, 2 on bad input.

    With ``check`` the requirements (``only`` those) are evaluated on the run, their verdict table printed (and
    logged into the recording), and the exit code is verify's for this one scenario: 1 when a "must" requirement
    fails. ``--out`` is owned by this run (locked, :data:`RUN_FILES` claimed before it flies).
    """
    from .engine import Keep, Plan, fly_alone

    scenario = scenario_from_args(opts)
    inputs, plant = _check_inputs(opts, scenario, plant_path)
    with contextlib.ExitStack() as stack:
        folder = None
        if opts.out:
            from .reports.manifest import owned_output

            folder = stack.enter_context(owned_output(opts.out, command, overwrite=opts.overwrite))
            folder.claim(RUN_FILES)
        landing = fly_alone(Plan.of([scenario], inputs, Keep(trace=True, only=opts.only)), _timeout(opts))
        if landing.trace is None:
            print(f"slopeland: error: scenario {scenario.id} did not complete: {landing.error}", file=sys.stderr)
            return 1
        return _outputs(opts, landing, scenario, (plant_path, plant), inputs, folder)


def _outputs(opts: RunOptions, landing: Landing, scenario: Scenario, plant: tuple[Path, PlantCheck],
             inputs: RunInputs, folder: OutputFolder | None) -> int:  # fmt: skip
    """The verdicts, the files asked for, the summary; the exit code. ``plant``: the FMU flown and what the
    preflight found about it."""
    from .engine import cached_requirements, scenario_result

    plant_path, check = plant
    result = scenario_result(landing.record, scenario.data, landing.trace)
    trace, verdicts = landing.trace, result.verdicts
    requirements = [r for r in cached_requirements(inputs.requirements) if not opts.only or r.id in opts.only]
    if folder is not None:
        save_trace(trace, folder.root)
        folder.record(RUN_FILES)
    if opts.rrd:
        from .recording import record_trace

        record_trace(opts.rrd, trace, verdicts, requirements)
    if opts.json:
        print(json_metrics({**trace.metrics, "plant": check.plant, "plant_warnings": list(check.warnings),
                            "plant_parameters_flown": trace.scenario.get("plant_parameters_flown")}))  # fmt: skip
    else:
        print(summary_text(trace, plant_path))
        if folder is not None:
            print(f"  trace written to {folder.root}/", file=sys.stdout)
    if not opts.check:
        return 0
    return _verdicts_report(requirements, result, to_stderr=opts.json)


def _verdicts_report(requirements: list, result: ScenarioResult, *, to_stderr: bool) -> int:
    """Print the verdict table of the one run (on stderr beside ``--json``); return verify's exit code."""
    from .monitors.results import RunResults
    from .reports.model import exit_code
    from .reports.terminal import verdict_table

    results = RunResults([result])
    print("\n" + verdict_table(results, requirements), file=sys.stderr if to_stderr else sys.stdout)
    return exit_code(results)

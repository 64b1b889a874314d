"""``slopeland run``: fly one landing from a scenario file and/or flags, print its summary, save its trace.

The scenario, plant binding and output paths are checked in this process (bad input: exit code 2, nothing
flown); the landing itself flies in a supervised child process with a wall-clock limit (``--timeout``, default
:data:`~slopeland.verification.executors.DEFAULT_TIME_LIMIT_S`), so a crashing or hanging FMU or a failing
controller ends the command with one line and exit code 1, never a dead or stuck terminal.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slopeland.errors import SlopelandError
from slopeland.verification.cosim.scenario import Scenario, load_scenario, validate_scenario
from slopeland.verification.cosim.trace import Trace
from slopeland.verification.executors import DEFAULT_TIME_LIMIT_S
from slopeland.verification.jsondata import dumps

if TYPE_CHECKING:
    from slopeland.verification.pipeline import PlantCheck

#: Flags of ``slopeland run`` that override scenario keys.
_FLAG_KEYS = {
    "setpoint": "setpoint_per_s",
    "slope": "slope_deg",
    "h0": "h0_m",
    "duration": "duration_s",
    "step": "step_s",
    "seed": "seed",
}


@dataclass(frozen=True)
class RunOptions:
    """What ``slopeland run`` was asked to do (the CLI's flags, typed); None = not given."""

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
    map_path: Path | None = None
    out: Path | None = None
    json: bool = False
    rrd: Path | None = None
    timeout_s: float = DEFAULT_TIME_LIMIT_S
    check: bool = False
    requirements: tuple[Path | str, ...] = ()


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
    from slopeland.verification.campaign.spec import load_campaign

    if args.campaign is None or args.index is None:
        raise ConfigError("--campaign and --index go together (slopeland run --campaign SPEC --index K)")
    if args.scenario:
        raise ConfigError("give either a scenario file or --campaign SPEC --index K, not both")
    spec = load_campaign(args.campaign)
    if args.index < 0:
        raise ConfigError(f"--index: must be >= 0 (got {args.index})")
    return f"{spec.source} [scenario {args.index}]", spec.scenario_data(args.index)


def json_metrics(metrics: dict[str, Any]) -> str:
    """One JSON object; non-finite floats become null (never NaN)."""
    return dumps(metrics)


def _fmt(value: Any, unit: str = "", digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}f}{unit}"
    return f"{value}{unit}"


def summary_text(trace: Trace, plant: Path) -> str:
    """The human summary of one landing."""
    m = trace.metrics
    info = trace.info
    lines = [
        f"scenario {info.scenario_id}: controller {info.controller_name}, setpoint {info.setpoint_per_s:g} 1/s, "
        f"slope {m['alpha_deg']:.1f} deg, plant {plant.name}",
        f"  {info.oracle}",
        f"  end: {m['end_reason']}" + (f" ({m['end_detail']})" if m.get("end_detail") else ""),
        f"  touchdown at t = {_fmt(m['t_touchdown'], ' s')}: vz {_fmt(m['vz_touchdown'], ' m/s')}, "
        f"vy {_fmt(m['vy_touchdown'], ' m/s')}, phi {_fmt(m['phi_touchdown_deg'], ' deg', 2)} "
        f"(error {_fmt(m['roll_error_touchdown_deg'], ' deg', 2)}), other foot {_fmt(m['other_foot_gap_m'], ' m')}",
        f"  drift {_fmt(m['y_drift'], ' m')}; RMSE y1 {_fmt(m['rmse_div'], ' 1/s', 4)}, "
        f"y2 {_fmt(m['rmse_y2'], ' 1/s', 4)}; roll engaged at t = {_fmt(m['t_roll_engaged'], ' s')} "
        f"(h = {_fmt(m['h_roll_engaged_m'], ' m')})",
        f"  {m['steps']} steps in {m['wall_s'] * 1e3:.1f} ms",
    ]
    own = [f"{name} = {'?' if e['value'] is None else format(e['value'], 'g')} ({e['source']})"
           for name, e in (trace.scenario.get("plant_parameters_flown") or {}).items()
           if e["source"] not in ("scenario", "default")]  # fmt: skip
    if own:
        lines.insert(3, f"  parameters the scenario does not set: {', '.join(own)}")
    return "\n".join(lines)


def save_trace(trace: Trace, out_dir: Path) -> None:
    """Write trace.parquet, trace.csv and metrics.json into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    trace.to_parquet(out_dir / "trace.parquet")
    trace.to_csv(out_dir / "trace.csv")
    (out_dir / "metrics.json").write_text(json_metrics(trace.metrics) + "\n")


def _fly_child(job: tuple[dict[str, Any], str, str, str | None]) -> Trace | SlopelandError:
    """In the supervised child: validate the scenario again, bind and instantiate the plant, fly. An FMU that
    cannot be loaded or instantiated is bad input (returned, not raised, so the parent knows it apart)."""
    from slopeland.verification.cosim.plant import get_plant
    from slopeland.verification.cosim.runner import run_scenario

    data, source, fmu_path, map_path = job
    try:
        plant = get_plant(fmu_path, map_path)
    except SlopelandError as exc:
        return exc
    return run_scenario(validate_scenario(data, source), plant)


def fly_supervised(scenario: Scenario, plant_path: Path, map_path: Path | None, timeout_s: float) -> Trace | str:
    """The landing flown in a supervised child process: its trace, or why it has none (crash, time limit,
    controller error); raises SlopelandError when the FMU cannot be loaded (bad input)."""
    from slopeland.verification.executors import PebbleExecutor

    job = (scenario.data, f"scenario {scenario.id}", str(plant_path), str(map_path) if map_path else None)
    # "fork": pebble starts a pool's first workers before its threads, so this one child (never replaced) is a
    # copy of this single-threaded process with everything imported: no fork server to start (~1.5 s)
    with PebbleExecutor(1, timeout_s, context="fork") as pool:
        (outcome,) = pool.run(_fly_child, [(0, job)])
    if isinstance(outcome.value, SlopelandError):
        raise outcome.value
    return outcome.value if outcome.error is None else outcome.error


def _check_inputs(opts: RunOptions, scenario: Scenario, plant_path: Path) -> tuple[list | None, PlantCheck]:
    """Plant binding (the FMU checked once in a child), parameters, controller, the requirements of ``--check``
    and the output paths, before anything flies (raises SlopelandError); the requirements (or None) and what
    the preflight found about the plant."""
    from slopeland.verification.monitors.requirements import BUILTIN, as_sources, load_requirements
    from slopeland.verification.outdir import prepare_file, prepare_folder
    from slopeland.verification.pipeline import preflight

    requirements = load_requirements(as_sources(opts.requirements or BUILTIN)) if opts.check else None
    # also makes the controller (a user's class checked); one run checked alone: other tags do not apply
    plant = preflight([scenario], requirements or [], plant_path, opts.map_path, check_tags=False)
    if opts.out:
        prepare_folder(opts.out, "--out")
    if opts.rrd:
        prepare_file(opts.rrd, "--rrd")
    return requirements, plant


def run_command(opts: RunOptions, plant_path: Path) -> int:
    """Run one landing; exit 0 when it flew (whatever its outcome), 1 when it could not, 2 on bad input.

    With ``check`` the requirements are evaluated on the run, their verdict table printed (and logged into the
    recording), and the exit code is verify's for this one scenario: 1 when a "must" requirement fails.
    """
    from slopeland.verification.monitors.requirements import evaluate_all

    scenario = scenario_from_args(opts)
    requirements, plant = _check_inputs(opts, scenario, plant_path)
    trace = fly_supervised(scenario, plant_path, opts.map_path, opts.timeout_s)
    if isinstance(trace, str):
        print(f"slopeland: error: scenario {scenario.id} did not complete: {trace}", file=sys.stderr)
        return 1
    verdicts = [] if requirements is None else evaluate_all(requirements, trace, scenario.id, scenario.tags)
    if opts.out:
        save_trace(trace, opts.out)
    if opts.rrd:
        from slopeland.verification.recording import record_trace

        record_trace(opts.rrd, trace, verdicts, requirements or ())
    if opts.json:
        print(dumps({**trace.metrics, "plant": plant.plant, "plant_warnings": list(plant.warnings),
                     "plant_parameters_flown": trace.scenario.get("plant_parameters_flown")}))  # fmt: skip
    else:
        print(summary_text(trace, plant_path))
        if opts.out:
            print(f"  trace written to {opts.out}/", file=sys.stdout)
    if requirements is None:
        return 0
    return _verdicts_report(requirements, trace, scenario, verdicts, to_stderr=opts.json)


def _verdicts_report(requirements: list, trace: Trace, scenario: Scenario, verdicts: list, *, to_stderr: bool) -> int:
    """Print the verdict table of the one run (on stderr beside ``--json``); return verify's exit code."""
    from slopeland.verification.monitors.results import RunResults, ScenarioResult
    from slopeland.verification.pipeline import run_error
    from slopeland.verification.reports.model import exit_code
    from slopeland.verification.reports.terminal import verdict_table

    results = RunResults([ScenarioResult(scenario.id, trace.scenario, trace, verdicts, error=run_error(trace))])
    print("\n" + verdict_table(results, requirements), file=sys.stderr if to_stderr else sys.stdout)
    return exit_code(results)

"""The ``slopeland`` command line: one argparse ``main()``, lazy imports per command, thin delegation.

Each command turns its flags into the typed options of the command function it calls (no argparse Namespace
past this module). Bad input of any kind (files, FMUs, mappings, scenarios, specs, values, flags) ends with one
line on stderr naming what is wrong and exit code 2, never a traceback. SIGINT and SIGTERM end any command
the same way (workers stopped, temporary folders removed, exit 130 / 143); ``verify`` and ``campaign`` first
write the reports of what finished, marked partial.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from slopeland.errors import EXIT_BAD_INPUT, EXIT_OK

from .executors import DEFAULT_TIME_LIMIT_S, stop_on_signals
from .options import DEFAULT_OPTIMIZER, OPTIMIZERS, STOP_RULES


class _Parser(argparse.ArgumentParser):
    """argparse with its own errors on one line too (no usage block), exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


AddParser = Callable[..., argparse.ArgumentParser]
"""``add_parser`` of the sub-command action: adds one command's parser."""


def _add_plant_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plant", metavar="FMU", type=Path, help="plant FMU (default: the built-in Lander2D)")
    p.add_argument("--map", metavar="FILE", type=Path, help="variable mapping TOML for an external plant FMU")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=3, help="FMI version of the built-in plant (default 3)")


def _add_fmu(add: AddParser) -> None:
    fmu = add("fmu", help="build or check plant FMUs").add_subparsers(dest="fmu_command", required=True)
    build = fmu.add_parser("build", help="build Lander2D.fmu (FMI 3.0) and Lander2D_fmi2.fmu (FMI 2.0)")
    build.add_argument("--out", type=Path, help="output folder (default $SLOPELAND_BUILD_DIR or build/fmus/)")
    build.add_argument("--force", action="store_true", help="rebuild even when the sources did not change")
    check = fmu.add_parser("check", help="check an FMU (and mapping) against the plant contract")
    check.add_argument("path", type=Path, metavar="PATH")
    check.add_argument("--map", metavar="FILE", type=Path)
    check.add_argument("--json", action="store_true", help="print the report as one JSON object")
    check.add_argument("--scenario", metavar="FILE", type=Path,
                       help="fly the conformance manoeuvres from this scenario's start values")  # fmt: skip


def _add_overwrite(p: argparse.ArgumentParser) -> None:
    p.add_argument("--overwrite", action="store_true",
                   help="replace files slopeland did not write where this run writes (others are left)")  # fmt: skip


def _add_requirements(p: argparse.ArgumentParser, default: str = "built-in") -> None:
    p.add_argument("--requirements", action="append", metavar="PATH",
                   help=f"requirement specs: a TOML file, a folder of them, or 'builtin'; repeat to combine "
                        f"(default: {default})")  # fmt: skip


def _add_only(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--only", action="append", metavar="REQ-ID[,..]",
                   help=f"{what} only these requirements (comma-separated, or repeat the flag)")  # fmt: skip


def _add_run(add: AddParser) -> None:
    run = add("run", help="fly one landing and print its summary")
    run.add_argument("scenario", nargs="?", type=Path, help="scenario TOML file (flags override its values)")
    run.add_argument("--controller", help="indi, pid, indi-soft, or module:Class")
    run.add_argument("--setpoint", type=float, help="divergence setpoint theta* [1/s], negative")
    run.add_argument("--slope", type=float, help="terrain slope [deg]")
    run.add_argument("--h0", type=float, help="initial height above the terrain [m]")
    run.add_argument("--duration", type=float, help="time limit [s]")
    run.add_argument("--step", type=float, help="control/communication step [s]")
    run.add_argument("--seed", type=int, help="random seed of the sensor layer")
    _add_plant_options(run)
    run.add_argument("--out", type=Path, help="write trace.parquet, trace.csv and metrics.json here")
    run.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    run.add_argument("--rrd", type=Path, metavar="PATH", help="write a Rerun recording of the landing")
    run.add_argument("--campaign", metavar="SPEC", help="fly scenario --index of this campaign spec (file or name)")
    run.add_argument("--index", type=int, metavar="K", help="scenario index in --campaign")
    run.add_argument("--check", action="store_true", help="evaluate the requirements on the run, print the verdicts")
    _add_requirements(run)
    _add_only(run, "with --check, evaluate")
    _add_timeout(run)
    _add_overwrite(run)


def _add_timeout(p: argparse.ArgumentParser) -> None:
    p.add_argument("--timeout", type=float, metavar="S", default=DEFAULT_TIME_LIMIT_S,
                   help=f"wall-clock limit per scenario [s] (default {DEFAULT_TIME_LIMIT_S:g})")  # fmt: skip


def _add_verify(add: AddParser) -> None:
    verify = add("verify", help="verify landing requirements over a scenario set")
    _add_requirements(verify)
    verify.add_argument("--scenarios", type=Path, metavar="FILE", help="scenario set TOML (default: built-in)")
    _add_only(verify, "verify")
    verify.add_argument("--tags", action="append", metavar="TAG[,..]", help="only scenarios with any of these tags")
    verify.add_argument("-k", dest="keyword", metavar="EXPR",
                        help="only scenarios whose id matches: words (substrings) with and, or, not, ( )")  # fmt: skip
    _add_plant_options(verify)
    verify.add_argument("--jobs", type=int, help="worker processes (default: one per core)")
    _add_batch(verify)
    _add_timeout(verify)
    verify.add_argument("--out", type=Path, default=Path("out/verify"), help="output folder (default out/verify)")
    verify.add_argument("--no-plots", action="store_true", help="skip the per-scenario PNG plots")
    verify.add_argument("--no-rrd", action="store_true", help="skip the Rerun recordings")
    verify.add_argument("--against", type=Path, metavar="RESULTS", help="compare with this results.json; exit with it")
    verify.add_argument("--junit-strict", action="store_true", help="JUnit: every FAIL a failure, every ERR an error")
    verify.add_argument("--overwrite", action="store_true",
                        help="write into a non-empty --out without a manifest, replacing files slopeland did not write "
                             "where this run writes (every other file is left, listed as foreign)")  # fmt: skip


def _add_compare(add: AddParser) -> None:
    cmp = add("compare", help="compare two runs (results.json or a campaign's summary.json)")
    cmp.add_argument("base", type=Path, metavar="BASE")
    cmp.add_argument("new", type=Path, metavar="NEW")
    cmp.add_argument("--out", type=Path, help="write compare.json and compare.html here")
    cmp.add_argument("--tolerance", type=float, metavar="X",
                     help="margin tolerance as a fraction of each requirement's threshold (default 0.05)")  # fmt: skip
    cmp.add_argument(
        "--signal-atol",
        action="append",
        metavar="[SIGNAL=]X",
        help="absolute tolerance of the changed pairs' signals (default 0; repeat SIGNAL=X per signal)",
    )
    cmp.add_argument(
        "--signal-rtol",
        action="append",
        metavar="[SIGNAL=]X",
        help="relative tolerance, a fraction of |BASE| (default 0.01; repeat SIGNAL=X per signal)",
    )
    _add_overwrite(cmp)


def _add_batch(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--batch",
        type=int,
        metavar="K",
        help="landings of one group flown in lockstep per batch (default: 64 when every worker gets two "
        "batches, else 1: one at a time)",
    )


def _add_executor(p: argparse.ArgumentParser) -> None:
    """Where the landings of a campaign or a falsification run (one of four, default local processes)."""
    _add_batch(p)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address, tcp://HOST:PORT")
    where.add_argument("--dask-local", type=int, metavar="N", help="start a Dask LocalCluster of N workers")
    where.add_argument("--serial", action="store_true", help="run in this process (not crash-safe, no time limit)")


def _add_campaign(add: AddParser) -> None:
    camp = add("campaign", help="run a Monte Carlo campaign (dispersed landings) and summarise it")
    camp.add_argument("spec", metavar="SPEC", help="campaign spec TOML, or a built-in campaign name (dispersed)")
    camp.add_argument("--out", type=Path, help="output folder (default out/campaign/<name>)")
    _add_executor(camp)
    camp.add_argument("--resume", action="store_true", help="continue the campaign already in --out")
    camp.add_argument("--retry-errors", action="store_true",
                      help="with --resume: run errored scenarios again (crashes, time limits, FMI errors)")  # fmt: skip
    camp.add_argument("--samples", type=int, help="override the spec's sample count (scenario k is unchanged)")
    camp.add_argument("--timeout", type=float, metavar="S", help="per-scenario time limit [s] (default: the spec's)")
    _add_requirements(camp, "the spec's, else built-in")
    _add_only(camp, "check")
    camp.add_argument("--junit-strict", action="store_true", help="JUnit: every FAIL a failure, every ERR an error")
    _add_plant_options(camp)
    camp.add_argument("--no-plots", action="store_true", help="skip histograms and plots")
    camp.add_argument("--no-rrd", action="store_true", help="skip the Rerun recordings of kept scenarios")
    _add_overwrite(camp)


def _add_falsify(add: AddParser) -> None:
    fal = add("falsify", help="search a campaign spec's scenario space for landings that break requirements")
    fal.add_argument("spec", metavar="SPEC", help="campaign spec TOML, or a built-in campaign name (dispersed)")
    _add_only(fal, "search")
    _add_requirements(fal, "the spec's [falsify] or [campaign] ones, else built-in")
    fal.add_argument("--budget", metavar="N", help="simulations per requirement (default: spec, else 300)")
    fal.add_argument("--runs", metavar="N", help="independent searches per requirement, seeds S..S+N-1, with the "
                                                 "falsification rate and simulations to falsify over them (default: "
                                                 "spec, else 1)")  # fmt: skip
    fal.add_argument(
        "--seed-from",
        metavar="CAMPAIGN_OUT",
        type=Path,
        help="start each search from the worst landings of this campaign folder of the same spec",
    )
    fal.add_argument(
        "--optimizer", choices=tuple(OPTIMIZERS), help=f"search method (default: spec, else {DEFAULT_OPTIMIZER})"
    )
    fal.add_argument("--seed", type=int, metavar="S", help="seed of the optimiser or random search (default 0)")
    fal.add_argument("--stop", choices=tuple(STOP_RULES),
                     help="stop at the first falsification (default) or spend the whole budget")  # fmt: skip
    fal.add_argument("--combined", action="store_true", help="one search minimising min_i(margin_i / scale_i)")
    fal.add_argument("--robust-only", action="store_true",
                     help="exit 0 when every falsification found is seed-specific (fails on at most about half "
                          "of 20 other sensor seeds)")  # fmt: skip
    _add_executor(fal)
    fal.add_argument("--timeout", type=float, metavar="S", help="per-landing time limit [s] (default: the spec's)")
    _add_plant_options(fal)
    fal.add_argument("--no-plots", action="store_true", help="skip convergence.png and the falsifying plots")
    fal.add_argument("--no-rrd", action="store_true", help="skip the Rerun recordings of the falsifying landings")
    fal.add_argument("--out", type=Path, help="output folder (default out/falsify/<name>)")
    fal.add_argument("--resume", action="store_true", help="continue the falsification already in --out")
    _add_overwrite(fal)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="slopeland",
        description="FMU co-simulation and requirements verification of optical-flow landing controllers.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add_command in (_add_fmu, _add_run, _add_verify, _add_compare, _add_campaign, _add_falsify):
        add_command(sub.add_parser)
    paper = sub.add_parser("paper", help="reproduce the seed paper's tables and figures beside its numbers")
    _add_plant_options(paper)
    paper.add_argument("--out", type=Path, default=Path("out/paper"), help="output folder (default out/paper)")
    _add_overwrite(paper)
    view = sub.add_parser("view", help="open Rerun recordings in the Rerun viewer")
    view.add_argument("paths", nargs="+", type=Path, metavar="PATH")
    view.add_argument("--at", type=float, metavar="T_S", dest="at_s",
                      help="open with the time cursor at T_S seconds of sim_time (paused), e.g. a failure's "
                           "worst instant; the viewer stays open and the command returns")  # fmt: skip
    ctrl = sub.add_parser("controller", help="controller tools").add_subparsers(dest="ctrl_command", required=True)
    ctrl.add_parser("tune-pid", help="re-derive the PID baseline gains with python-control and print the report")
    return parser


def plant_path(args: argparse.Namespace) -> Path:
    """The plant FMU a command uses: ``--plant`` or the built-in Lander2D (built when missing or outdated)."""
    if args.plant is not None:
        return args.plant
    from ..fmus.build import ensure_fmu

    return ensure_fmu(args.fmi)


def check_values(args: argparse.Namespace) -> None:
    """Every numeric flag within its range (raises ConfigError, one line): counts >= 1, ``--index`` >= 0,
    time limits finite and > 0, a ``--scheduler`` address of the form PROTOCOL://HOST:PORT."""
    from .validation import Fields

    fields = Fields()
    for flag in ("jobs", "dask_local", "samples", "batch"):
        if getattr(args, flag, None) is not None:
            fields.integer(f"--{flag.replace('_', '-')}", getattr(args, flag), ge=1)
    if getattr(args, "index", None) is not None:
        fields.integer("--index", args.index, ge=0)
    if getattr(args, "timeout", None) is not None:
        fields.number("--timeout", args.timeout, gt=0.0, unit="s")
    if getattr(args, "at_s", None) is not None:
        fields.number("--at", args.at_s, ge=0.0, unit="s")
    if getattr(args, "scheduler", None) is not None:
        from .executors import check_scheduler_address

        check_scheduler_address(args.scheduler)
    if getattr(args, "retry_errors", False) and not args.resume:
        raise fields.fail("--retry-errors", "goes with --resume (it retries the errored scenarios of a campaign)")


def _cmd_fmu(args: argparse.Namespace, argv: list[str]) -> int:
    if args.fmu_command == "build":
        from ..fmus.build import build_fmus
        from .outdir import prepare_folder

        if args.out is not None:
            prepare_folder(args.out)

        for version, path in sorted(build_fmus(args.out, force=args.force).items(), reverse=True):
            print(f"FMI {version}.0: {path}")
        return EXIT_OK
    from slopeland.errors import FMUError

    from .cosim.check import check_plant
    from .cosim.problems import check_command, problem_text
    from .jsondata import dumps

    result = check_plant(args.path, args.map, args.scenario)
    print(dumps(result.to_json(), indent=2) if args.json else result.text())
    if result.problems:
        if args.json:  # the problems are in the JSON: the error only says so
            raise FMUError(f'{args.path}: not usable as a plant: {len(result.problems)} problem(s), see "problems"')
        problems = [p.removeprefix(f"{args.path}: ") for p in result.problems]
        hint = check_command(args.path, args.map)
        raise FMUError(problem_text(f"{args.path}: not usable as a plant", problems, hint))
    return EXIT_OK


def _shared(args: argparse.Namespace) -> dict[str, Any]:
    """The shared options (:class:`~slopeland.verification.options.Options`) from the flags a command has."""
    from .monitors.selection import split_list

    shared = {"plant": args.plant, "fmi": args.fmi, "map_path": args.map, "out": args.out,
              "overwrite": args.overwrite, "requirements": tuple(getattr(args, "requirements", None) or ()),
              "only": split_list(getattr(args, "only", None), "--only"),
              "timeout_s": getattr(args, "timeout", None)}  # fmt: skip
    if hasattr(args, "no_plots"):  # a command flying many landings
        from .options import Where

        shared |= {"plots": not args.no_plots, "recordings": not args.no_rrd,
                   "where": Where(args.jobs or 0, getattr(args, "scheduler", None), getattr(args, "dask_local", None),
                                  getattr(args, "serial", False), args.batch)}  # fmt: skip
    return shared


def _cmd_run(args: argparse.Namespace, argv: list[str]) -> int:
    from .run import RunOptions, run_command

    flags = ("scenario", "controller", "setpoint", "slope", "h0", "duration", "step", "seed", "campaign", "index",
             "json", "rrd", "check")  # fmt: skip
    opts = RunOptions(**_shared(args), **{name: getattr(args, name) for name in flags})
    return run_command(opts, plant_path(args), shlex.join(argv))


def _cmd_verify(args: argparse.Namespace, argv: list[str]) -> int:
    from .monitors.selection import split_list
    from .verify import VerifyOptions, verify_command

    opts = VerifyOptions(**_shared(args), scenarios=args.scenarios, tags=split_list(args.tags, "--tags"),
                         keyword=args.keyword, against=args.against, junit_strict=args.junit_strict)  # fmt: skip
    return verify_command(opts, plant_path(args), argv)


def _cmd_campaign(args: argparse.Namespace, argv: list[str]) -> int:
    from .campaign.command import CampaignOptions, campaign_command

    opts = CampaignOptions(**_shared(args), spec=args.spec, resume=args.resume, retry_errors=args.retry_errors,
                           samples=args.samples, junit_strict=args.junit_strict)  # fmt: skip
    return campaign_command(opts, plant_path(args), argv)


def _cmd_compare(args: argparse.Namespace, argv: list[str]) -> int:
    from .compare import CompareOptions, compare_command

    return compare_command(CompareOptions(args.base, args.new, args.out, args.tolerance, args.overwrite,
                                          tuple(args.signal_atol or ()), tuple(args.signal_rtol or ())),
                           shlex.join(argv))  # fmt: skip


def _cmd_falsify(args: argparse.Namespace, argv: list[str]) -> int:
    from .falsify.command import FalsifyOptions, falsify_command

    opts = FalsifyOptions(**_shared(args), spec=args.spec, resume=args.resume, budget=args.budget,
                          optimizer=args.optimizer, search_seed=args.seed, stop=args.stop,
                          combined=args.combined, robust_only=args.robust_only, runs=args.runs,
                          seed_from=args.seed_from)  # fmt: skip
    return falsify_command(opts, plant_path(args), argv)


def _cmd_paper(args: argparse.Namespace, argv: list[str]) -> int:
    from .paper.command import PaperOptions, paper_command

    return paper_command(PaperOptions(**_shared(args)), plant_path(args), argv)


def _cmd_view(args: argparse.Namespace, argv: list[str]) -> int:
    from .recording.viewer import view

    return view(list(args.paths), args.at_s)


def _cmd_controller(args: argparse.Namespace, argv: list[str]) -> int:
    from ..controller.pid_tuning import tuning_report

    print(tuning_report())
    return EXIT_OK


_COMMANDS = {
    "fmu": _cmd_fmu,
    "run": _cmd_run,
    "verify": _cmd_verify,
    "compare": _cmd_compare,
    "paper": _cmd_paper,
    "campaign": _cmd_campaign,
    "falsify": _cmd_falsify,
    "view": _cmd_view,
    "controller": _cmd_controller,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``slopeland`` console script; ``argv`` defaults to the process's arguments."""
    from slopeland.errors import SlopelandError

    words = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(words)
    try:
        check_values(args)
        with stop_on_signals():  # SIGTERM unwinds like Ctrl-C: workers stopped, scratch folders removed
            return _COMMANDS[args.command](args, ["slopeland", *words])
    except SlopelandError as exc:
        print(f"slopeland: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:  # Interrupted (SIGINT/SIGTERM) carries its signal; a bare Ctrl-C is SIGINT
        name, code = getattr(exc, "signal_name", "SIGINT"), getattr(exc, "exit_code", 130)
        print(f"slopeland: interrupted ({name})", file=sys.stderr)
        return code
    except BrokenPipeError:  # output piped into e.g. `head`
        sys.stderr.close()
        return EXIT_OK
    except OSError as exc:  # a full disk or a file-size limit where no writer named its folder
        from .outdir import disk_full, write_error

        if not disk_full(exc):
            raise
        print(f"slopeland: error: {write_error(exc, exc.filename or 'output')}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())

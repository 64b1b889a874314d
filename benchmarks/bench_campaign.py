"""Benchmark: campaign throughput per executor and the time of a 1,000-landing campaign, its tail as ratios.

Throughput is measured on the default 100 Hz landing (flat terrain, setpoint -0.2 1/s, 10 m, ideal sensors:
about 2,400 control steps, each a full sweep task: run, requirement monitors, a record back to the parent) in
landings per second, after a warm-up batch that starts the workers and loads the FMU in each (so pool start-up
is not counted). Speed-ups are relative to one local worker process. Target (issue 8): >= 1.7x with 2 workers
on 2 cores.

The 1,000-landing campaign is the built-in ``dispersed`` spec run end to end through the CLI (``slopeland
campaign dispersed --jobs 2 --no-rrd``: sweep, re-simulation of failures and worst cases with their plots,
the figures, the reports) on a pseudo-terminal, as a user sees it. From the campaign's own ``summary.json``
(``timings_s``) it prints each stage of the tail (re-simulation, plots, reports) as a ratio to the sweep of the
same run, and the tail's share of the whole; from the terminal, the longest stretch without output. Targets
(issue 21): the tail at most 40 % of the end-to-end time, no silent stretch over 5 s (and 20 s end to end on
the quiet reference machine, where the sweep took 10.8 s).

Run: ``.venv/bin/python benchmarks/bench_campaign.py [--landings N] [--skip-1000]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.campaign.spec import load_campaign
from slopeland.verification.engine import Plan, RunInputs, fly, validated
from slopeland.verification.executors import DaskExecutor, Executor, PebbleExecutor, SerialExecutor
from slopeland.verification.monitors.requirements import default_requirements_path

NOMINAL = """
[campaign]
name = "nominal"
samples = {samples}
seed = 1

[base]
setpoint_per_s = -0.2
h0_m = 10.0
step_s = 0.01
"""


def throughput(executor: Executor, spec, fmu: Path, landings: int) -> float:
    """Landings per second over ``landings`` scenarios, after a warm-up batch of one per worker."""
    inputs = RunInputs.of(fmu, None, (str(default_requirements_path()),))

    def plan(indices: range) -> Plan:
        return Plan(validated((k, spec.scenario_data(k)) for k in indices), inputs)

    with executor:
        sink = fly(plan(range(executor.workers * 8)), executor)  # warm-up
        start = time.perf_counter()
        sink += fly(plan(range(100, 100 + landings)), executor)
        elapsed = time.perf_counter() - start
    assert all(x.error is None for x in sink)
    return landings / elapsed


TAIL = (("resimulation", "re-simulation"), ("plots", "plots"), ("reports", "reports"))
"""The tail's stages in ``summary.json``'s ``timings_s``, with their names on the timing line."""


def on_terminal(cmd: list[str]) -> tuple[float, float]:
    """Run ``cmd`` with its output on a pseudo-terminal; its wall time and the longest time without output [s]."""
    import pty
    import select

    parent, child = pty.openpty()
    start = last = time.perf_counter()
    silent = 0.0
    with subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=child, stderr=child) as proc:
        os.close(child)
        while True:
            ready, _, _ = select.select([parent], [], [], 1.0)
            now = time.perf_counter()
            if ready:
                try:
                    if not os.read(parent, 65536):
                        break
                except OSError:  # the child closed the terminal
                    break
                silent, last = max(silent, now - last), now
            elif proc.poll() is not None:
                break
    os.close(parent)
    end = time.perf_counter()
    return end - start, max(silent, end - last)


def campaign_1000(out: Path) -> tuple[float, float, dict[str, float]]:
    """``slopeland campaign dispersed --jobs 2 --no-rrd`` (1,000 landings) end to end on a terminal: its wall
    time [s], the longest stretch without output [s] and its own stage timings (``summary.json``)."""
    cmd = [sys.executable, "-m", "slopeland.verification.cli", "campaign", "dispersed", "--out", str(out),
           "--jobs", "2", "--no-rrd"]  # fmt: skip
    wall, silent = on_terminal(cmd)
    return wall, silent, json.loads((out / "summary.json").read_text())["timings_s"]


def print_campaign(wall: float, silent: float, timings: dict[str, float]) -> None:
    sweep = timings.get("sweep", 0.0)
    tail = sum(timings.get(key, 0.0) for key, _ in TAIL)
    print(f"\n1,000-landing campaign (slopeland campaign dispersed --jobs 2 --no-rrd, end to end): {wall:.1f} s "
          f"(its own timing line: {timings.get('total', 0.0):.1f} s)")  # fmt: skip
    print(f"{'stage':<16}{'s':>8}{'/ sweep':>9}{'/ total':>9}")
    for key, label in (("sweep", "sweep"), *TAIL):
        value = timings.get(key, 0.0)
        print(f"{label:<16}{value:>8.1f}{value / sweep if sweep else 0.0:>9.2f}{value / wall:>8.0%} ")
    print(f"{'tail':<16}{tail:>8.1f}{tail / sweep if sweep else 0.0:>9.2f}{tail / wall:>8.0%}  (target <= 40 %)")
    print(f"longest stretch without output on the terminal: {silent:.1f} s (target <= 5 s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--landings", type=int, default=60, help="timed landings per executor (default 60)")
    parser.add_argument("--skip-1000", action="store_true", help="skip the 1,000-landing campaign")
    args = parser.parse_args()
    fmu = ensure_fmu(3)
    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / "nominal.toml"
        spec_path.write_text(textwrap.dedent(NOMINAL.format(samples=100 + args.landings)))
        spec = load_campaign(spec_path)
        rows = [
            ("serial (in process)", 1, throughput(SerialExecutor(), spec, fmu, args.landings)),
            ("processes, 1 worker", 1, throughput(PebbleExecutor(1, 60.0), spec, fmu, args.landings)),
            ("processes, 2 workers", 2, throughput(PebbleExecutor(2, 60.0), spec, fmu, args.landings)),
            ("Dask LocalCluster, 2 workers", 2, throughput(DaskExecutor(None, 2, 60.0), spec, fmu, args.landings)),
        ]
        one = rows[1][2]
        print(f"default 100 Hz landing ({args.landings} timed landings each; {os.cpu_count()} cores)")
        print(f"{'executor':30s} {'workers':>7} {'landings/s':>11} {'per core':>9} {'speed-up':>9}")
        for name, workers, rate in rows:
            print(f"{name:30s} {workers:>7d} {rate:>11.1f} {rate / workers:>9.1f} {rate / one:>8.2f}x")
        if not args.skip_1000:
            print_campaign(*campaign_1000(Path(tmp) / "dispersed"))


if __name__ == "__main__":
    main()

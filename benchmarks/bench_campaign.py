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

Batched lockstep landings (issue 22, docs/batching.md): the campaign's worker function in this process on the
first 256 ``dispersed`` draws (INDI), one at a time and in batches of K = 16, 64, 256, and on the first 256
``dispersed-soft`` and ``dispersed-flow`` draws (``indi-soft``, ``indi-flow``) at K = 1 and 64, as landing-steps
per second and per landing-step as a ratio to the C harness's set + doStep + get 17 (``bench_fmu_step.py``'s
loop, FMI 3, in the same run); and the sweeps of the three 1,000-landing campaigns on 2 workers with
``--batch 1`` and with the default batches.

Run: ``.venv/bin/python benchmarks/bench_campaign.py [--landings N] [--batched N] [--skip-1000]``.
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


BATCH_SIZES = (1, 16, 64, 256)
SWEPT = ("dispersed", "dispersed-soft", "dispersed-flow")
"""The campaigns whose sweeps are timed with --batch 1 and the default batches (INDI, indi-soft, indi-flow)."""


def batched_closed_loop(
    campaign: str, landings: int, sizes: tuple[int, ...] = BATCH_SIZES
) -> dict[int, tuple[float, int]]:
    """The worker function of a campaign sweep in this process on the first ``landings`` draws of ``campaign``
    (their sensor noise, delays and dispersions, each flown, checked and recorded), in batches of K slots refilled
    from items as large as the engine makes them for one worker (K = 1: one landing at a time, ``fly_one``):
    K -> (seconds, landing-steps flown)."""
    from slopeland.verification.campaign.spec import resolve_spec_path
    from slopeland.verification.engine import Keep, LandingTask
    from slopeland.verification.engine.fly import fly_batch, fly_one
    from slopeland.verification.engine.run import item_size
    from slopeland.verification.executors import SerialExecutor

    spec = load_campaign(resolve_spec_path(campaign))
    inputs = RunInputs.of(ensure_fmu(3), None, (str(default_requirements_path()),))
    tasks = [LandingTask(k, spec.scenario(k), Keep(), inputs) for k in range(landings)]
    fly_batch(tuple(tasks[: max(sizes)]))  # warm-up: every plant instance made, the monitors imported
    out = {}
    for k in sizes:
        start = time.perf_counter()
        if k == 1:
            records = [fly_one(task).record for task in tasks]
        else:
            size = item_size(k, SerialExecutor(), landings)  # K slots refilled from items of this many, as the engine
            records = [x.record for j in range(0, landings, size) for x in fly_batch(tuple(tasks[j : j + size]), k)]
        out[k] = (time.perf_counter() - start, sum(r["metrics"]["steps"] for r in records))
    return out


def print_batched(campaign: str, costs: dict[int, tuple[float, int]], floor_us: float, landings: int) -> None:
    print(f"\nbatched lockstep, in this process ({landings} {campaign} draws flown, checked and recorded; the C "
          f"harness's set + doStep + get 17 = {floor_us:.2f} us, FMI 3)")  # fmt: skip
    print(f"{'K':>5}{'s':>8}{'landing-steps/s':>17}{'us/landing-step':>17}{'/ C harness':>13}{'/ K = 1':>9}")
    one = costs[1][0]
    for k, (seconds, steps) in costs.items():
        us = 1e6 * seconds / steps
        print(f"{k:>5}{seconds:>8.2f}{steps / seconds:>17,.0f}{us:>17.1f}{us / floor_us:>13.1f}{one / seconds:>8.2f}x")


def sweep_seconds(campaign: str, out: Path, batch: int | None) -> float:
    """The sweep of ``slopeland campaign CAMPAIGN --jobs 2 --no-plots --no-rrd`` (``--batch``) [s]."""
    cmd = [sys.executable, "-m", "slopeland.verification.cli", "campaign", campaign, "--out", str(out), "--jobs",
           "2", "--no-plots", "--no-rrd", *(["--batch", str(batch)] if batch else [])]  # fmt: skip
    subprocess.run(cmd, capture_output=True, check=False)
    return json.loads((out / "summary.json").read_text())["timings_s"]["sweep"]


def c_floor_us() -> float:
    """The C harness's set + doStep + get 17 outputs of the FMI 3 plant [us] (bench_fmu_step.py's loop)."""
    import shutil

    import fmpy
    from bench_fmu_step import time_c_loops

    unzip = fmpy.extract(str(ensure_fmu(3)))
    work = Path(tempfile.mkdtemp(prefix="bench_campaign_"))
    try:
        return time_c_loops({3: unzip}, work, 200_000, 5, 0.01)["io", 3][0]
    finally:
        shutil.rmtree(work, ignore_errors=True)
        shutil.rmtree(unzip, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--landings", type=int, default=60, help="timed landings per executor (default 60)")
    parser.add_argument("--skip-1000", action="store_true", help="skip the 1,000-landing campaigns")
    parser.add_argument("--batched", type=int, default=256, help="dispersed draws of the batched rows (default 256)")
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
        floor_us = c_floor_us()
        print_batched("dispersed", batched_closed_loop("dispersed", args.batched), floor_us, args.batched)
        for campaign in SWEPT[1:]:
            print_batched(campaign, batched_closed_loop(campaign, args.batched, (1, 64)), floor_us, args.batched)
        if not args.skip_1000:
            for campaign in SWEPT:
                one, batched = (sweep_seconds(campaign, Path(tmp) / f"sweep-{campaign}-{b}", b) for b in (1, None))
                print(f"\nsweep of slopeland campaign {campaign} (1,000 landings, 2 workers, --no-plots --no-rrd): "
                      f"--batch 1 {one:.1f} s, default batches {batched:.1f} s ({one / batched:.2f}x)")  # fmt: skip
            print_campaign(*campaign_1000(Path(tmp) / "dispersed"))


if __name__ == "__main__":
    main()

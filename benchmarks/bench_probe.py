"""Benchmark: what checking a plant before the first landing costs, cold and warm, against the bare probe load.

In one run, per FMI version of the built-in Lander2D (median of ``--repeat`` runs each):

- bare probe load: what the preflight did before issue 19, the FMU loaded, instantiated, initialised and freed in
  a forked supervised child (no manoeuvre): the baseline;
- ``fmu check`` cold: binding, the conformance manoeuvres flown in the supervised child, the report cached
  (an empty ``SLOPELAND_CACHE_DIR`` each time);
- ``fmu check`` warm: the same with the cache filled: no child at all;
- the preflight of every command (``engine.preflight`` on the default scenario set), cold and warm;
- ``slopeland fmu check`` as a command (a new process: interpreter start-up and imports included), cold and warm.

Run: ``.venv/bin/python benchmarks/bench_probe.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from slopeland.errors import SlopelandError
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim import probe
from slopeland.verification.cosim.check import check_plant
from slopeland.verification.cosim.fmi import FMUInstance
from slopeland.verification.cosim.mapping import INPUTS, bind_plant


def _bare_load(args) -> str | None:
    """In the child: instantiate, initialise with the FMU's start values, read, free (the pre-issue probe)."""
    identity, input_vrs, read_vrs = args
    try:
        instance = FMUInstance(identity, input_vrs, read_vrs, instance_name="probe")
        try:
            instance.begin({}, 0.0)
            instance.end_initialization()
            instance.read()
            instance.terminate()
        finally:
            instance.free()
    except SlopelandError as exc:
        return str(exc)
    return None


def bare_probe(fmu: Path) -> None:
    from slopeland.verification.executors import PebbleExecutor

    binding = bind_plant(fmu)
    reads = tuple(b.value_reference for b in binding.bindings.values() if not b.boolean and b.contract not in INPUTS)
    with PebbleExecutor(1, 60.0, context="fork") as pool:
        (outcome,) = list(pool.run(_bare_load, [(0, (binding.identity, binding.input_vrs, reads))]))
    assert outcome.error is None and outcome.value is None, outcome


def timed(fn: Callable[[], None], repeat: int, *, before: Callable[[], None] = lambda: None) -> float:
    """Median wall time of ``fn`` [s] over ``repeat`` runs, ``before`` run untimed before each."""
    times = []
    for _ in range(repeat):
        before()
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    from slopeland.verification.cosim.scenario import load_scenario_set
    from slopeland.verification.engine import default_scenarios_path, preflight
    from slopeland.verification.monitors.requirements import BUILTIN, load_requirements

    cache = Path(tempfile.mkdtemp(prefix="bench-probe-"))
    os.environ["SLOPELAND_CACHE_DIR"] = str(cache)
    scenarios, requirements = load_scenario_set(default_scenarios_path()), load_requirements(BUILTIN)

    def cold() -> None:
        shutil.rmtree(cache, ignore_errors=True)
        probe._REPORTS.clear()

    def warm() -> None:
        probe._REPORTS.clear()  # the process memo off: the cache file is what a new command reads

    def command(fmu: Path) -> Callable[[], None]:
        return lambda: subprocess.run([sys.executable, "-m", "slopeland.verification.cli", "fmu", "check", str(fmu)],
                                      check=True, capture_output=True)  # fmt: skip

    print(f"plant check before the first landing, median of {args.repeat} [ms]\n")
    print(f"{'what':<52}{'FMI 2':>10}{'FMI 3':>10}")
    rows: dict[str, list[float]] = {}
    for version in (2, 3):
        fmu = ensure_fmu(version)
        check_plant(fmu)  # imports and the extraction folder once, outside the timings
        cases = {
            "bare probe load (before issue 19; baseline)": (lambda f=fmu: bare_probe(f), lambda: None),
            "fmu check, cold cache (manoeuvres in the child)": (lambda f=fmu: check_plant(f), cold),
            "fmu check, warm cache (no child)": (lambda f=fmu: check_plant(f), warm),
            "preflight of verify (25 scenarios), cold cache": (
                lambda f=fmu: preflight(scenarios, requirements, f, None, quiet=True), cold),
            "preflight of verify (25 scenarios), warm cache": (
                lambda f=fmu: preflight(scenarios, requirements, f, None, quiet=True), warm),
            "`slopeland fmu check` process, cold cache": (command(fmu), cold),
            "`slopeland fmu check` process, warm cache": (command(fmu), lambda: None),
        }  # fmt: skip
        for name, (fn, before) in cases.items():
            rows.setdefault(name, []).append(timed(fn, args.repeat, before=before) * 1e3)
    for name, (ms2, ms3) in rows.items():
        print(f"{name:<52}{ms2:>10.1f}{ms3:>10.1f}")
    shutil.rmtree(cache, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

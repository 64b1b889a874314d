"""Benchmark: the start-up of ``slopeland run --json`` (the default landing) against a bare ``import numpy``.

In one run, each a new process, median of ``--repeat`` (default 5) runs:

- ``python -c "import numpy"``: the baseline (an interpreter that imports numpy and exits);
- ``slopeland run --json`` with a warm probe cache (the plant's conformance report cached: no probe child);
- the same with a cold cache (an empty ``SLOPELAND_CACHE_DIR`` each time: the manoeuvres flown in a child).

Each ``run`` is counted without the landing itself: its own ``wall_s`` (printed in the JSON) is subtracted, so
what is left is interpreter start-up, imports, checks, the supervised child and the output. Targets (issue 21):
at most 4x the baseline warm and 8x cold. The runs of the three cases are interleaved (numpy, warm, cold, numpy,
...), so a load that comes and goes on the machine hits all three alike.

Run: ``.venv/bin/python benchmarks/bench_startup.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGETS = {"warm": 4.0, "cold": 8.0}
"""Most start-up of ``run --json`` (without the landing) as a multiple of ``import numpy`` (issue 21)."""


def _timed(cmd: list[str], env: dict[str, str]) -> tuple[float, str]:
    """Wall time of one process [s] and its stdout."""
    start = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return time.perf_counter() - start, done.stdout


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    from slopeland.fmus.build import ensure_fmu

    ensure_fmu(3)  # built before anything is timed
    scratch = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    warm_env = {**os.environ, "SLOPELAND_CACHE_DIR": str(scratch / "warm")}
    cold_env = {**os.environ, "SLOPELAND_CACHE_DIR": str(scratch / "cold")}
    numpy_cmd = [sys.executable, "-c", "import numpy"]
    run_cmd = [sys.executable, "-m", "slopeland.verification.cli", "run", "--json"]
    _timed(run_cmd, warm_env)  # fills the warm cache (and the bytecode caches)
    times: dict[str, list[float]] = {"numpy": [], "warm": [], "cold": [], "landing": []}
    try:
        for _ in range(args.repeat):
            times["numpy"].append(_timed(numpy_cmd, dict(os.environ))[0])
            for case, env in (("warm", warm_env), ("cold", cold_env)):
                shutil.rmtree(scratch / "cold", ignore_errors=True)
                wall, out = _timed(run_cmd, env)
                landing_s = json.loads(out)["wall_s"]
                times["landing"].append(landing_s)
                times[case].append(wall - landing_s)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    numpy_s = statistics.median(times["numpy"])
    print(f"start-up of `slopeland run --json` (default landing), median of {args.repeat} [ms]; "
          f"{os.cpu_count()} cores\n")  # fmt: skip
    print(f"{'what':<58}{'ms':>9}{'ratio':>8}{'target':>8}")
    baseline = 'python -c "import numpy" (baseline)'
    print(f"{baseline:<58}{numpy_s * 1e3:>9.1f}{1.0:>7.2f}x")
    for case in ("warm", "cold"):
        label = f"slopeland run --json, {case} probe cache, minus the landing"
        median = statistics.median(times[case])
        print(f"{label:<58}{median * 1e3:>9.1f}{median / numpy_s:>7.2f}x{TARGETS[case]:>7.0f}x")
    print(f"{'(the landing itself, its wall_s)':<58}{statistics.median(times['landing']) * 1e3:>9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""A fast start: ``slopeland run --json`` imports only what one landing needs (issue 21).

What a fresh interpreter has imported is a property of that process, so this is the one subprocess: it runs the
CLI in-process (``main(["run", "--json"])``) and reports its ``sys.modules``. The time it takes is measured by
benchmarks/bench_startup.py, never asserted here.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

from slopeland.fmus.build import ensure_fmu

#: Libraries a default ``run --json`` must not import (they serve plots, recordings, clusters, Parquet files, the
#: temporal monitors, pools, tuning and falsification; the landing needs none of them).
NOT_FOR_ONE_LANDING = ("matplotlib", "rerun", "dask", "distributed", "pyarrow", "scipy", "pebble", "control", "cma")
#: slopeland's own modules a run that checks no requirement and writes no file does not need.
NOT_OWN = ("slopeland.verification.monitors.stl", "slopeland.verification.monitors.requirements",
           "slopeland.verification.reports.plots", "slopeland.verification.recording")  # fmt: skip

_PROBE = """
import contextlib, io, json, sys
from slopeland.verification.cli import main
with contextlib.redirect_stdout(io.StringIO()) as out:
    code = main(["run", "--json"])
print(json.dumps({"code": code, "metrics": json.loads(out.getvalue()), "modules": sorted(sys.modules)}))
"""


def _run_modules() -> dict:
    ensure_fmu(3)
    done = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120,
                          check=True)  # fmt: skip
    return json.loads(done.stdout)


def test_run_json_imports_no_plotting_recording_cluster_or_parquet_library():
    result = _run_modules()
    assert result["code"] == 0 and result["metrics"]["touchdown"] is True  # it did fly the default landing
    modules = set(result["modules"])
    tops = {m.split(".")[0] for m in modules}
    assert not tops & set(NOT_FOR_ONE_LANDING), sorted(tops & set(NOT_FOR_ONE_LANDING))
    assert not modules & set(NOT_OWN), sorted(modules & set(NOT_OWN))
    assert {"numpy", "fmpy"} <= tops  # (the guard sees the imports at all)
    assert all(importlib.util.find_spec(name) is not None for name in (*NOT_FOR_ONE_LANDING, *NOT_OWN))  # real names

"""The golden baseline: `make verify` and a 60-landing `dispersed` campaign, normalised, against tests/golden/.

Holds no tests itself (tests/test_golden.py compares; ``python tests/golden_support.py --write`` regenerates).

What is kept is what a run *means*: verdicts, margins, metrics, events, scenario data, summary counts, a SHA-256
of the JUnit file and of every trace's columns. What is dropped is what measures the machine or names where it ran:
``provenance``, ``timings_s``, ``wall_s`` (and JUnit ``time``), the campaign's executor and throughput, the
built FMU's hash (the compiled binary differs with the build folder), and absolute paths (the checkout and the
output folder become ``<repo>`` and ``<out>``). A change that moves these numbers on purpose regenerates the files
in its own commit and says which numbers moved and why.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import re
import sys
from pathlib import Path
from typing import Any

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
REPO_DIR = Path(__file__).resolve().parent.parent
CAMPAIGN_SAMPLES = 60

#: Keys whose values measure the machine or the build, not the landing: dropped wherever they appear.
DROPPED_KEYS = frozenset({"provenance", "timings_s", "wall_s", "throughput_landings_per_s", "executor"})
#: Keys whose values are hashes of build outputs: replaced by a placeholder.
BUILD_HASH_KEYS = frozenset({"fmu_sha256"})
_JUNIT_TIME = re.compile(r' time="[^"]*"')


def normalise(doc: Any, out_dir: str | Path) -> Any:
    """``doc`` (a results.json / summary.json document) without machine-dependent values (module docstring)."""
    out, repo = str(Path(out_dir).resolve()), str(REPO_DIR)

    def walk(value: Any) -> Any:
        if isinstance(value, dict):
            return {
                k: ("<build>" if k in BUILD_HASH_KEYS and v is not None else walk(v))
                for k, v in value.items()
                if k not in DROPPED_KEYS
            }
        if isinstance(value, list):
            return [walk(v) for v in value]
        if isinstance(value, str):
            return value.replace(out, "<out>").replace(repo, "<repo>")
        return value

    return walk(doc)


def normalise_junit(text: str, out_dir: str | Path) -> str:
    """JUnit XML without ``time`` attributes and absolute paths."""
    return _JUNIT_TIME.sub("", text).replace(str(Path(out_dir).resolve()), "<out>").replace(str(REPO_DIR), "<repo>")


def trace_digest(path: str | Path) -> str:
    """SHA-256 over a trace's columns (name, then float64 bytes, in name order) and its events and metrics
    without ``wall_s``: the content of the Parquet file, not its encoding."""
    import numpy as np

    from slopeland.verification.cosim.trace import Trace

    trace = Trace.from_parquet(path)
    digest = hashlib.sha256()
    for name in sorted(trace.columns):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(trace.columns[name], dtype=np.float64).tobytes())
    metrics = {k: v for k, v in trace.metrics.items() if k not in DROPPED_KEYS}
    digest.update(json.dumps([trace.events, metrics], sort_keys=True, default=repr).encode())
    return digest.hexdigest()


def snapshot(out_dir: str | Path, report_dir: str = "") -> dict[str, Any]:
    """The normalised outputs of one run in ``out_dir`` (``report_dir``: where its traces are, relative)."""
    out = Path(out_dir)
    traces = sorted((out / report_dir / "traces").glob("*.parquet"))
    snap: dict[str, Any] = {
        "results": normalise(json.loads((out / "results.json").read_text()), out),
        "junit_sha256": hashlib.sha256(normalise_junit((out / "junit.xml").read_text(), out).encode()).hexdigest(),
        "traces": {p.stem: trace_digest(p) for p in traces},
    }
    if (out / "summary.json").is_file():
        snap["summary"] = normalise(json.loads((out / "summary.json").read_text()), out)
    return snap


def _cli(argv: list[str]) -> int:
    """``slopeland ARGV`` in this process, its output swallowed; its exit code."""
    from slopeland.verification.cli import main

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            return main(argv) or 0
        except SystemExit as exc:  # argparse and main() end with sys.exit
            return int(exc.code or 0)


def run_verify(out: Path) -> dict[str, Any]:
    """`make verify`'s run (the default set and requirements) into ``out``, normalised. Plots and recordings are
    left out: they change no verdict, metric or trace."""
    code = _cli(["verify", "--out", str(out), "--no-plots", "--no-rrd"])
    return {"exit_code": code, **snapshot(out)}


def run_campaign(out: Path) -> dict[str, Any]:
    """The first 60 landings of the `dispersed` campaign into ``out``, normalised."""
    argv = ["campaign", "dispersed", "--samples", str(CAMPAIGN_SAMPLES), "--out", str(out), "--no-plots", "--no-rrd"]
    code = _cli(argv)
    return {"exit_code": code, **snapshot(out, "report")}


RUNS = {"verify": run_verify, "campaign60": run_campaign}


def golden_path(name: str) -> Path:
    return GOLDEN_DIR / f"{name}.json"


def load_golden(name: str) -> dict[str, Any]:
    return json.loads(golden_path(name).read_text())


def differences(expected: Any, actual: Any, limit: int = 20) -> list[str]:
    """Where two normalised documents differ, as ``path: expected != actual`` lines in document order (at most
    ``limit``)."""
    found: list[str] = []
    _MISSING = object()
    stack: list[tuple[str, Any, Any]] = [("", expected, actual)]
    while stack and len(found) < limit:
        where, a, b = stack.pop()
        if a is _MISSING or b is _MISSING:
            found.append(f"{where}: {'new' if a is _MISSING else 'missing'}")
        elif isinstance(a, dict) and isinstance(b, dict):
            keys = [*a, *(k for k in b if k not in a)]
            stack.extend((f"{where}.{k}", a.get(k, _MISSING), b.get(k, _MISSING)) for k in reversed(keys))
        elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
            stack.extend((f"{where}[{i}]", a[i], b[i]) for i in reversed(range(len(a))))
        elif a != b:
            found.append(f"{where}: {str(a)[:120]!r} != {str(b)[:120]!r}")
    return found


def main(argv: list[str]) -> int:
    """``--write``: fly both runs and write tests/golden/; else compare and print the differences."""
    import tempfile

    write = "--write" in argv
    status = 0
    for name, run in RUNS.items():
        with tempfile.TemporaryDirectory() as tmp:
            snap = run(Path(tmp) / name)
        if write:
            GOLDEN_DIR.mkdir(exist_ok=True)
            golden_path(name).write_text(json.dumps(snap, indent=1, sort_keys=True) + "\n")
            print(f"wrote {golden_path(name)}")
        else:
            diff = differences(load_golden(name), json.loads(json.dumps(snap)))
            print(f"{name}: " + ("unchanged" if not diff else "\n  " + "\n  ".join(diff)))
            status |= bool(diff)
    return status


if __name__ == "__main__":
    sys.path.insert(0, str(REPO_DIR))
    sys.exit(main(sys.argv[1:]))

"""Hostile and faulty inputs as a user meets them: the ``slopeland`` CLI in a subprocess (issue 13).

Every test builds its inputs small (an archive "bomb" is a zip whose directory lies, a few kilobytes), runs the CLI
with TMPDIR set to an empty folder, its address space limited to :data:`MEMORY_LIMIT_BYTES` and a wall-clock
timeout, and asserts one of three outcomes:

- bad input: exit code 2, exactly one line on stderr, no traceback;
- a faulty FMU or controller: contained, its scenario reported errored with the reason (``verify`` and
  ``campaign`` exit 1, ``run`` exit 1 with one line);
- an interrupt: the reports of what finished, marked partial, exit 130/143;

and, every time, that nothing was written outside the output folder (a listing of the sandbox before and after)
and nothing was left in TMPDIR.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest import Cli
from faultplant import MASS_ABORT, MASS_HANG, MASS_OK, MASS_SEGFAULT, build_faultplant
from hostile_inputs import copy_fmu, declare_size, replace_model_description

from slopeland.fmus.build import ensure_fmu

TESTS_DIR = Path(__file__).resolve().parent
MEMORY_LIMIT_BYTES = 1024**3
"""Address-space limit of every slopeland process started here (``verify`` and ``run`` need ~600 MB)."""
TRACEBACK = "Traceback (most recent call last)"
HEAVY_IMPORTS = pytest.mark.xdist_group("hostile-heavy-imports")
"""Tests whose commands import, in this process, the CMA-ES optimiser (with SciPy's stats) or the paper's figures
(matplotlib), seconds each: on one xdist worker, so each import happens once."""


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))


def _listing(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


@dataclass
class Sandbox:
    """A folder for one test: inputs, outputs and an empty TMPDIR for the slopeland processes it starts."""

    root: Path
    env: dict[str, str] = field(default_factory=dict)

    @property
    def tmpdir(self) -> Path:
        return self.root / "tmp"

    def write(self, name: str, content: str | bytes) -> Path:
        path = self.root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return path

    def _env(self, extra: dict[str, str] | None) -> dict[str, str]:
        return {**os.environ, "PYTHONPATH": str(TESTS_DIR), "TMPDIR": str(self.tmpdir), **self.env, **(extra or {})}

    def command(self, *args: str | Path) -> list[str]:
        return [sys.executable, "-m", "slopeland.verification.cli", *map(str, args)]

    def run(self, *args: str | Path, outputs: tuple[str, ...] = (), timeout: float = 120.0,
            env: dict[str, str] | None = None) -> subprocess.CompletedProcess:  # fmt: skip
        """Run slopeland; assert it wrote only below ``outputs`` (names in the sandbox) and left TMPDIR empty."""
        before = _listing(self.root)
        proc = subprocess.run(self.command(*args), capture_output=True, text=True, env=self._env(env),
                              timeout=timeout, preexec_fn=_limit_memory, cwd=self.root, check=False)  # fmt: skip
        self.assert_contained(before, outputs)
        return proc

    def run_here(self, slopeland: Cli, *args: str | Path, outputs: tuple[str, ...] = (),
                 env: dict[str, str] | None = None) -> subprocess.CompletedProcess:  # fmt: skip
        """:meth:`run` in this process (with the ``inproc`` fixture: its working directory and TMPDIR)."""
        before = _listing(self.root)
        proc = slopeland(*args, env={**self.env, **(env or {})})
        self.assert_contained(before, outputs)
        return proc

    def start(self, *args: str | Path, env: dict[str, str] | None = None) -> subprocess.Popen:
        """Start slopeland in its own process group (signals go to it and its workers, as from a terminal)."""
        return subprocess.Popen(self.command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=self._env(env), preexec_fn=_limit_memory, cwd=self.root,
                                start_new_session=True)  # fmt: skip

    def run_in_one_process(self, commands: dict[str, tuple[Path, list, tuple[str, ...]]],
                           limit: Callable[[], None] = _limit_memory,
                           timeout: float = 120.0) -> dict[str, subprocess.CompletedProcess]:  # fmt: skip
        """:meth:`run` of several commands (name: (working directory, argv, outputs: names there)), one after
        another in ONE process with the resource ``limit`` (``hostile_support.py``): each checked as :meth:`run`
        checks one (written only below its outputs, TMPDIR left empty)."""
        scratch = self.root.parent / "one-process"  # the process's own files, outside the sandbox
        scratch.mkdir()
        (scratch / "request.json").write_text(json.dumps([{"cwd": str(cwd), "argv": list(map(str, argv))}
                                                          for cwd, argv, _ in commands.values()]))  # fmt: skip
        before = _listing(self.root)
        helper = subprocess.run([sys.executable, TESTS_DIR / "hostile_support.py", scratch / "request.json",
                                 scratch / "results.json", self.root], capture_output=True, text=True,
                                env=self._env(None), timeout=timeout, preexec_fn=limit, cwd=self.root,
                                check=False)  # fmt: skip
        assert helper.returncode == 0, helper.stderr
        done, allowed = {}, []
        outcomes = json.loads((scratch / "results.json").read_text())
        for (name, (cwd, argv, outputs)), outcome in zip(commands.items(), outcomes, strict=True):
            mine = [cwd / output for output in outputs]
            new = [p for p in map(Path, outcome["new"]) if not any(p.is_relative_to(m) for m in mine)]
            assert new == [] and outcome["tmpdir"] == [], (name, new, outcome["tmpdir"])
            done[name] = subprocess.CompletedProcess(argv, outcome["returncode"], outcome["stdout"], outcome["stderr"])
            allowed += [str(m.relative_to(self.root)) for m in mine]
        self.assert_contained(before, tuple(allowed))
        return done

    def assert_contained(self, before: set[Path], outputs: tuple[str, ...]) -> None:
        allowed = [self.root / name for name in outputs]
        new = sorted(p for p in _listing(self.root) - before if not any(p.is_relative_to(a) for a in allowed))
        assert new == [], f"written outside {outputs}: {new}"
        assert list(self.tmpdir.iterdir()) == [], f"left in TMPDIR: {list(self.tmpdir.iterdir())}"


@pytest.fixture
def box(tmp_path: Path) -> Sandbox:
    sandbox = Sandbox(tmp_path / "box")
    sandbox.tmpdir.mkdir(parents=True)
    return sandbox


@pytest.fixture(scope="module")
def fault_fmu(tmp_path_factory) -> Path:
    return build_faultplant(tmp_path_factory.mktemp("faultplant"))


def one_error_line(proc: subprocess.CompletedProcess, pattern: str, code: int = 2) -> str:
    """The single stderr line of a failed command, checked: exit code, no traceback, the pattern."""
    import re

    assert TRACEBACK not in proc.stderr, proc.stderr
    lines = proc.stderr.splitlines()
    assert proc.returncode == code and len(lines) == 1, (proc.returncode, proc.stderr)
    assert re.match(r"slopeland( \w+)?: error: ", lines[0]) and re.search(pattern, lines[0]), lines[0]
    return lines[0]


# ------------------------------------------------------------------------------------------------ bad input
NOT_UTF8 = b'id = "x"\ndescription = "caf\xe9"\n'
SET = '[[scenario]]\nid = "{id}"\nh0_m = 2.0\nduration_s = 1.0\n'
SPEC = """[campaign]
name = "hostile"
samples = {samples}
seed = 3
time_limit_s = 30.0
[output]
keep_worst = 0
keep_failures = 0
recordings = false
[base]
h0_m = 2.0
duration_s = 1.0
{base}
[[dispersion]]
field = "slope_deg"
kind = "uniform"
low = 0.0
high = 5.0
"""
REQUIREMENT = """[X-NEST-001]
title = "t"
text = "t"
rationale = "r"
severity = "must"
applies_to = ["all"]
unit = "m"
formula = "{formula}"
"""


def _fifo(box: Sandbox, name: str) -> Path:
    os.mkfifo(box.root / name)
    return box.root / name


def _fmu_with_md(box: Sandbox, xml: bytes) -> Path:
    return replace_model_description(ensure_fmu(2), box.root / "md.fmu", xml)


def _bomb(box: Sandbox) -> Path:
    return declare_size(copy_fmu(ensure_fmu(2), box.root / "bomb.fmu"), "sources/lander2d.c", 0xFFFFFF00)


def _slip(box: Sandbox) -> Path:
    return copy_fmu(ensure_fmu(2), box.root / "slip.fmu", extra=[("../../../escaped.txt", b"x")])


def _with_env(box: Sandbox, name: str, value: str, argv: list) -> list:
    box.env[name] = value
    return argv


Case = Callable[[Sandbox], list]
BAD_INPUT: dict[str, tuple[Case, str]] = {
    # the one reading path: encoding, file kind, readability
    "non-utf8-scenario": (lambda b: ["run", b.write("s.toml", NOT_UTF8)], r"s\.toml: not UTF-8 text \(byte 0xe9"),
    "non-utf8-set": (lambda b: ["verify", "--scenarios", b.write("set.toml", NOT_UTF8), "--out", "out"],
                     r"set\.toml: not UTF-8 text"),
    "non-utf8-requirements": (lambda b: ["verify", "--requirements", b.write("r.toml", NOT_UTF8), "--out", "out"],
                              r"r\.toml: not UTF-8 text"),
    "non-utf8-mapping": (lambda b: ["run", "--map", b.write("m.toml", NOT_UTF8)], r"m\.toml: not UTF-8 text"),
    "non-utf8-spec": (lambda b: ["campaign", b.write("c.toml", NOT_UTF8), "--out", "out"], r"c\.toml: not UTF-8"),
    "directory-scenario": (lambda b: ["run", b.write("d.toml/x", "") and b.root / "d.toml"],
                           r"d\.toml: is a directory, expected a file"),
    "fifo-set": (lambda b: ["verify", "--scenarios", _fifo(b, "f.toml"), "--out", "out"],
                 r"f\.toml: not a regular file \(a FIFO"),
    "fifo-mapping": (lambda b: ["run", "--map", _fifo(b, "m.toml")], r"m\.toml: not a regular file"),
    "proc-self-mem": (lambda b: ["run", "/proc/self/mem"], r"/proc/self/mem: cannot read: Input/output error"),
    # FMUs
    "directory-fmu": (lambda b: ["run", "--plant", b.write("p.fmu/x", "") and b.root / "p.fmu"],
                      r"p\.fmu: is a directory, give the \.fmu archive itself"),
    "fifo-fmu": (lambda b: ["fmu", "check", _fifo(b, "p.fmu")], r"p\.fmu: not a regular file"),
    "no-fmi-version": (lambda b: ["run", "--plant", _fmu_with_md(b, b"<fmiModelDescription modelName='x'/>")],
                       r"md\.fmu: modelDescription\.xml has no fmiVersion attribute"),
    "fmi-1": (lambda b: ["run", "--plant", _fmu_with_md(b, b"<fmiModelDescription fmiVersion='1.0'/>")],
              r"md\.fmu: FMI 1\.0 is not supported"),
    "archive-bomb": (lambda b: ["run", "--plant", _bomb(b)], r"bomb\.fmu: \d+ bytes uncompressed, more than the limit"),
    "zip-slip": (lambda b: ["fmu", "check", _slip(b)], r"slip\.fmu: refused archive member '\.\./\.\./\.\./escaped"),
    "mapping-typo": (lambda b: ["run", "--map", b.write("m.toml", 'u1 = { nme = "u1" }\n')],
                     r"m\.toml: u1\.nme: unknown key \(did you mean 'name'\? allowed: name, scale, offset, unit, "
                     r"fixed\)"),
    # names that would become paths outside --out
    "absolute-id": (lambda b: ["verify", "--scenarios", b.write("s.toml", SET.format(id=b.root / "abs")),
                               "--out", "out"], r"id: must be a name without '/'"),
    "dotdot-id": (lambda b: ["verify", "--scenarios", b.write("s.toml", SET.format(id="../../../escaped")),
                             "--out", "out"], r"id: must be a name without '/'"),
    # sizes checked before allocating
    "tiny-step": (lambda b: ["run", "--step", "1e-7"], r"duration_s / step_s = 120 / 1e-07 = 1\.2e\+09 control steps"),
    "huge-duration": (lambda b: ["run", "--duration", "1e300"], r"more than the limit of 10000000"),
    "huge-samples-spec": (lambda b: ["campaign", b.write("c.toml", SPEC.format(samples=10**12, base="")),
                                     "--out", "out"], r"= 1000000000000 scenarios, more than the limit of 10000000"),
    "huge-samples-flag": (lambda b: ["campaign", b.write("c.toml", SPEC.format(samples=2, base="")), "--samples",
                                     str(10**12), "--out", "out"], r"more than the limit of 10000000"),
    "bad-env-limit": (lambda b: _with_env(b, "SLOPELAND_MAX_STEPS", "lots", ["run", "--duration", "1"]),
                      r"SLOPELAND_MAX_STEPS: must be a positive integer \(got 'lots'\)"),
    # STL
    "stl-nesting": (lambda b: ["verify", "--requirements",
                               b.write("r.toml", REQUIREMENT.format(formula="(" * 100 + "h >= 0" + ")" * 100)),
                               "--out", "out"], r"r\.toml \[X-NEST-001\]: formula '\(.*\.\.\..*': nested deeper than"),
    # command-line values
    "timeout-nan-run": (lambda b: ["run", "--timeout", "nan"], r"--timeout: must be a finite number \(got nan\)"),
    "timeout-inf-verify": (lambda b: ["verify", "--timeout", "inf"], r"--timeout: must be a finite number"),
    "timeout-zero-verify": (lambda b: ["verify", "--timeout", "0"], r"--timeout: must be > 0 \(got 0 s\)"),
    "timeout-negative-campaign": (lambda b: ["campaign", "dispersed", "--timeout", "-1"], r"--timeout: must be > 0"),
    "jobs-negative-campaign": (lambda b: ["campaign", "dispersed", "--jobs", "-3"],
                               r"--jobs: must be an integer >= 1 \(got -3\)"),
    "jobs-negative-verify": (lambda b: ["verify", "--jobs", "-1"], r"--jobs: must be an integer >= 1 \(got -1\)"),
    "jobs-zero-verify": (lambda b: ["verify", "--jobs", "0"], r"--jobs: must be an integer >= 1 \(got 0\)"),
    "dask-local-zero": (lambda b: ["campaign", "dispersed", "--dask-local", "0"], r"--dask-local: must be an integer"),
    "runs-zero": (lambda b: ["falsify", "dispersed", "--runs", "0"], r"--runs: must be an integer >= 1 \(got 0\)"),
    "runs-text": (lambda b: ["falsify", "dispersed", "--runs", "ten"],
                  r"--runs: must be an integer >= 1 \(got 'ten'\)"),
    "seed-from-missing": (lambda b: ["falsify", "dispersed", "--seed-from", str(b.root / "nowhere")],
                          r"nowhere/campaign\.json: campaign manifest not found"),
    "seed-from-not-object": (lambda b: ["falsify", "dispersed", "--seed-from",
                                        str(b.write("camp/campaign.json", "[1, 2]").parent)],
                             r"--seed-from .*camp: campaign\.json is not a campaign manifest"),
    "seed-from-binary": (lambda b: ["falsify", "dispersed", "--seed-from",
                                    str(b.write("bin/campaign.json", NOT_UTF8).parent)],
                         r"bin/campaign\.json: not UTF-8"),
    "samples-zero": (lambda b: ["campaign", "dispersed", "--samples", "0"], r"--samples: must be an integer >= 1"),
    "index-negative": (lambda b: ["run", "--campaign", "dispersed", "--index", "-1"], r"--index: must be an integer"),
    "scheduler-malformed": (lambda b: ["campaign", "dispersed", "--scheduler", "tcp://host"],
                            r"--scheduler: 'tcp://host' is not a Dask scheduler address"),
    "retry-errors-alone": (lambda b: ["campaign", "dispersed", "--retry-errors"], r"--retry-errors: goes with"),
    # output paths
    "out-is-a-file-verify": (lambda b: ["verify", "--scenarios", b.write("s.toml", SET.format(id="a")), "--out",
                                        b.write("out", "")], r"--out \S*out: exists and is not a folder"),
    "out-is-a-file-campaign": (lambda b: ["campaign", b.write("c.toml", SPEC.format(samples=2, base="")), "--out",
                                          b.write("out", "")], r"--out \S*out: exists and is not a folder"),
    "out-is-a-file-run": (lambda b: ["run", "--duration", "0.1", "--out", b.write("out", "")],
                          r"--out \S*out: exists and is not a folder"),
    "rrd-is-a-folder": (lambda b: ["run", "--duration", "0.1", "--rrd", b.write("rec/x", "") and "rec"],
                        r"--rrd rec: is a folder; give a file name"),
    "out-is-a-file-paper": (lambda b: ["paper", "--out", b.write("out", "")], r"--out \S*out: exists and is not"),
    "out-is-a-file-fmu-build": (lambda b: ["fmu", "build", "--out", b.write("out", "")], r"--out \S*out: exists"),
    "flag-type": (lambda b: ["verify", "--jobs", "many"],
                  r"^slopeland verify: error: argument --jobs: invalid int value: 'many' \(see slopeland verify"),
}  # fmt: skip


IN_A_PROCESS = ("fifo-set", "fifo-mapping", "fifo-fmu", "archive-bomb", "tiny-step", "huge-duration",
                "huge-samples-spec", "huge-samples-flag")  # fmt: skip
"""Cases run in a process of their own (all in one, each in its own folder): a FIFO read would block (the process's
timeout turns a hang into a failure), and sizes must be refused before allocating (its address-space limit turns
an allocation into a failure)."""


def _assert_bad_input(proc: subprocess.CompletedProcess, pattern: str, root: Path) -> None:
    one_error_line(proc, pattern)
    assert proc.stdout == ""
    assert not (root / "escaped.txt").exists() and not (root / "out").is_dir()


def test_bad_input_that_could_block_or_allocate_is_one_line_exit_2_in_a_process(box):
    cases = {case: Sandbox(box.root / case) for case in IN_A_PROCESS}  # a folder each
    for sandbox in cases.values():
        sandbox.root.mkdir()
    commands = {case: (sandbox.root, BAD_INPUT[case][0](sandbox), ()) for case, sandbox in cases.items()}
    # a FIFO read would block: the timeout turns that into a failure
    for case, proc in box.run_in_one_process(commands, timeout=60).items():
        _assert_bad_input(proc, BAD_INPUT[case][1], cases[case].root)


@pytest.mark.parametrize("case", [pytest.param(c, marks=HEAVY_IMPORTS) if c == "out-is-a-file-paper" else c
                                  for c in BAD_INPUT if c not in IN_A_PROCESS])  # fmt: skip
def test_bad_input_is_one_line_exit_2_and_nothing_written(inproc, slopeland, case):
    build, pattern = BAD_INPUT[case]
    argv = build(inproc)
    before = _listing(inproc.root)
    proc = slopeland(*argv, env=inproc.env)
    inproc.assert_contained(before, ())
    _assert_bad_input(proc, pattern, inproc.root)


# ------------------------------------------------------------------------------------------------ faulty FMUs
@pytest.mark.parametrize(
    ("mass", "limit_s", "reason"),
    [(MASS_SEGFAULT, "60", r"worker crashed \(signal 11, SIGSEGV\)"),
     (MASS_ABORT, "60", r"worker crashed \(signal 6, SIGABRT\)"),
     (MASS_HANG, "1", r"timed out: exceeded the time limit of 1 s \(worker killed\)")],
    ids=["segfault", "abort", "hang"],
)  # fmt: skip
def test_run_contains_a_crashing_or_hanging_fmu_in_one_line(inproc, slopeland, fault_fmu, mass, limit_s, reason):
    # a crash ends at once: its limit (60 s) never decides the outcome; only the hang meets its limit (1 s)
    scenario = inproc.write("s.toml", f"id = 'f'\nh0_m = 2.0\nduration_s = 1.0\n[plant]\nm = {mass}\n")
    proc = inproc.run_here(slopeland, "run", scenario, "--plant", fault_fmu, "--timeout", limit_s, "--out", "out",
                           outputs=("out",))  # fmt: skip
    one_error_line(proc, rf"^slopeland: error: scenario f did not complete: {reason}$", code=1)
    assert not (inproc.root / "out" / "trace.parquet").exists()  # a hang unkilled: the test never returns


def _set(*entries: tuple[str, float, str]) -> str:
    """A scenario set: (id, plant mass, controller) per scenario."""
    return "".join(
        f'[[scenario]]\nid = "{sid}"\nh0_m = 2.0\nduration_s = 1.0\ncontroller = {{ name = "{ctrl}" }}\n'
        f"[scenario.plant]\nm = {mass}\n"
        for sid, mass, ctrl in entries
    )


def _results(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def test_verify_with_one_job_contains_a_segfault_and_a_hang_as_err(inproc, slopeland, fault_fmu):
    scenarios = inproc.write("set.toml", _set(("seg", MASS_SEGFAULT, "indi"), ("hang", MASS_HANG, "indi"),
                                              ("fine", MASS_OK, "indi")))  # fmt: skip
    # (no recordings: the limit covers the item's outputs too, and a fresh worker's first Rerun import takes ~1 s)
    proc = inproc.run_here(slopeland, "verify", "--scenarios", scenarios, "--plant", fault_fmu, "--jobs", "1",
                           "--timeout", "1", "--out", "out", "--no-plots", "--no-rrd", outputs=("out",))  # fmt: skip
    assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
    errors = {s["id"]: s["error"] for s in _results(inproc.root / "out")["scenarios"]}
    assert errors["seg"] == "worker crashed (signal 11, SIGSEGV)"
    assert errors["hang"] == "timed out: exceeded the time limit of 1 s (worker killed)"
    assert errors["fine"] is None and "ERR" in proc.stdout


def test_verify_contains_a_segfault_in_a_set_of_one_scenario(inproc, slopeland, fault_fmu):
    scenarios = inproc.write("set.toml", _set(("only", MASS_SEGFAULT, "indi")))
    proc = inproc.run_here(slopeland, "verify", "--scenarios", scenarios, "--plant", fault_fmu, "--out", "out",
                           "--no-plots", "--no-rrd", outputs=("out",))  # fmt: skip
    assert proc.returncode == 1 and TRACEBACK not in proc.stderr
    assert _results(inproc.root / "out")["scenarios"][0]["error"] == "worker crashed (signal 11, SIGSEGV)"


# ------------------------------------------------------------------------------------------------ faulty controllers
CONTROLLER_FAULTS = {
    "RaisesAtThree": r"step\(\) at t = 0\.03 s raised ZeroDivisionError: float division by zero",
    "ReturnsOneNumber": r"step\(\) at t = 0 s returned 1\.0, expected a tuple \(u1_N, u2_Nm\) of two numbers",
    "ShortSignals": r"signal_values\(\) at t = 0 s returned 1 values for 2 signal_names \(numbers\)",
}


@pytest.mark.parametrize("cls", list(CONTROLLER_FAULTS))
def test_run_reports_a_failing_controller_in_one_line(inproc, slopeland, cls):
    _controller_modules(inproc)
    proc = inproc.run_here(slopeland, "run", "--controller", f"ctrls:{cls}", "--duration", "0.5")
    one_error_line(proc, rf"scenario run did not complete: controller 'ctrls:{cls}': {CONTROLLER_FAULTS[cls]}$", 1)


def test_verify_and_campaign_report_failing_controllers_as_errored(inproc, slopeland):
    _controller_modules(inproc)
    entries = [(cls, MASS_OK, f"ctrls:{cls}") for cls in CONTROLLER_FAULTS]
    requirements = inproc.write("r.toml", REQUIREMENT.format(formula="always (h >= -1)"))  # signals any controller has
    proc = inproc.run_here(slopeland, "verify", "--scenarios", inproc.write("set.toml", _set(*entries)),
                           "--requirements", requirements, "--jobs", "1", "--out", "out", "--no-plots", "--no-rrd",
                           outputs=("out",))  # fmt: skip
    assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
    for s in _results(inproc.root / "out")["scenarios"]:
        assert s["error"].startswith(f"controller 'ctrls:{s['id']}': ") and set(s["cells"].values()) == {"ERR"}
    spec = inproc.write("c.toml", SPEC.format(samples=2, base='controller = { name = "ctrls:RaisesAtThree" }'))
    for executor in (["--serial"], ["--jobs", "1"]):
        out = f"camp{len(executor)}"
        proc = inproc.run_here(slopeland, "campaign", spec, *executor, "--requirements", requirements, "--out", out,
                               "--no-plots", outputs=(out,))  # fmt: skip
        assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
        records = [json.loads(line) for line in (inproc.root / out / "results.jsonl").read_text().splitlines()]
        assert [r["error"].split(": ")[1] for r in records] == ["step() at t = 0.03 s raised ZeroDivisionError"] * 2


# ------------------------------------------------------------------------------------------------ one owner per folder
def _wait_for(predicate: Callable[[], bool], proc: subprocess.Popen, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert proc.poll() is None, f"exited early ({proc.returncode}): {proc.communicate()}"
        assert time.monotonic() < deadline, f"no {what} within {timeout_s} s"
        time.sleep(0.05)


def _holder(out: Path) -> Callable[[], bool]:
    return lambda: (out / ".slopeland.lock").is_file() and (out / ".slopeland.lock").stat().st_size > 0


def _paused(stage: str, marker: Path) -> dict[str, str]:
    """The environment that stops a command at ``stage`` (the test hook; it writes ``marker`` on arrival)."""
    return {"SLOPELAND_TEST_PAUSE_AT": stage, "SLOPELAND_TEST_PAUSE_FILE": str(marker)}


# ------------------------------------------------------------------------------------------------ campaign store
def test_resume_retries_a_worker_killed_from_outside_and_keeps_crashes_unless_asked(inproc, slopeland, fault_fmu):
    grid = f'[[dispersion]]\nfield = "plant.m"\nkind = "grid"\nvalues = [{MASS_OK}, {MASS_SEGFAULT}]\n'
    spec = inproc.write("c.toml", SPEC.format(samples=1, base='controller = { name = "hostile_support:KilledOnce" }')
                        + grid)  # fmt: skip

    def campaign(*flags: str) -> subprocess.CompletedProcess:
        proc = inproc.run_here(slopeland, "campaign", spec, "--plant", fault_fmu, "--jobs", "1", "--out", "out",
                               "--no-plots", *flags, outputs=("out",))  # fmt: skip
        assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
        return proc

    def records() -> dict[int, dict]:
        results = inproc.root / "out" / "results.jsonl"
        return {r["index"]: r for r in map(json.loads, results.read_text().splitlines())}

    campaign()  # scenario 0's worker is SIGKILLed (KilledOnce), scenario 1's plant segfaults
    first = records()
    assert first[0]["retry"] is True and first[0]["error"].startswith("worker killed from outside (signal 9, SIGKILL")
    crashed = "worker (controller 'hostile_support:KilledOnce' or the plant FMU) crashed (signal 11, SIGSEGV)"
    assert first[1]["error"] == f"{crashed} during the landing" and "retry" not in first[1]
    resumed = campaign("--resume")
    assert (
        "note: running 1 recorded scenarios again (0)" in resumed.stderr
        and "1 already done, 1 to run" in resumed.stdout
    )
    assert records()[0]["error"] is None and records()[1] == first[1]
    retried = campaign("--resume", "--retry-errors")  # without the flag the SIGSEGV stays (test_campaign_store.py)
    assert (
        "note: running 1 recorded scenarios again (1)" in retried.stderr
        and "1 already done, 1 to run" in retried.stdout
    )
    assert sorted(records()) == [0, 1]


def test_resume_reports_duplicated_indices_and_keeps_one(inproc, slopeland):
    spec = inproc.write("c.toml", SPEC.format(samples=3, base=""))
    assert inproc.run_here(
        slopeland, "campaign", spec, "--serial", "--out", "out", "--no-plots", outputs=("out",)
    ).returncode in (0, 1)
    results = inproc.root / "out" / "results.jsonl"
    lines = results.read_text().splitlines()
    results.write_text("\n".join([*lines, lines[0], lines[2], lines[0]]) + "\n")  # what two concurrent resumes left
    proc = inproc.run_here(
        slopeland, "campaign", spec, "--serial", "--out", "out", "--resume", "--no-plots", outputs=("out",)
    )
    assert (
        "note: " in proc.stderr and "2 indices appeared more than once (0, 2); kept one record of each" in proc.stderr
    )
    assert "3 already done, 0 to run" in proc.stdout
    assert results.read_text().splitlines() == lines
    assert json.loads((inproc.root / "out" / "summary.json").read_text())["scenarios"] == 3


# ------------------------------------------------------------------------------------------------ interrupts
def _interrupt_when(proc: subprocess.Popen, ready: Callable[[], bool], signum: int) -> tuple[str, str]:
    _wait_for(ready, proc, "progress")
    os.killpg(proc.pid, signum)  # like Ctrl-C (SIGINT) in a terminal: the whole process group
    return proc.communicate(timeout=60)


def test_sigint_during_verify_writes_the_partial_reports_and_exits_130(box, fault_fmu):
    entries = [(f"ok{i}", MASS_OK, "indi") for i in range(3)] + [("hang", MASS_HANG, "indi"), ("never", MASS_OK, "pid")]
    scenarios = box.write("set.toml", _set(*entries))
    before = _listing(box.root)
    paused = box.root.parent / "paused"  # the run stops when its third result has arrived (no sleeping)
    # --no-rrd: this test is about the interrupt; under the address-space limit Rerun's batcher thread failed to
    # spawn (os error 11) in 3 of about 8 runs on a loaded machine, a recording defect of its own (docs/security.md)
    proc = box.start("verify", "--scenarios", scenarios, "--plant", fault_fmu, "--jobs", "1", "--timeout", "100",
                     "--out", "out", "--no-plots", "--no-rrd", env=_paused("flying:3", paused))  # fmt: skip
    stdout, stderr = _interrupt_when(proc, paused.exists, signal.SIGINT)
    assert proc.returncode == 130 and TRACEBACK not in stderr, stderr
    results = _results(box.root / "out")
    assert results["partial"] is True and [s["id"] for s in results["scenarios"]] == ["ok0", "ok1", "ok2"]
    assert (
        results["partial_reason"] == "interrupted by SIGINT after 3 of 5 scenarios; the reports cover the finished ones"
    )
    assert f"PARTIAL: {results['partial_reason']}" in stdout
    assert "<strong>PARTIAL</strong>: interrupted by SIGINT" in (box.root / "out" / "report.html").read_text()
    assert (box.root / "out" / "junit.xml").is_file()
    box.assert_contained(before, ("out",))


def test_sigterm_before_any_scenario_finished_still_writes_empty_partial_reports(box, fault_fmu):
    scenarios = box.write("set.toml", _set(("hang", MASS_HANG, "indi")))
    before = _listing(box.root)
    proc = box.start("verify", "--scenarios", scenarios, "--plant", fault_fmu, "--out", "out", "--no-plots")
    stdout, stderr = _interrupt_when(proc, _holder(box.root / "out"), signal.SIGTERM)  # workers may be starting
    assert proc.returncode == 143 and TRACEBACK not in stderr, stderr
    results = _results(box.root / "out")
    assert results["partial"] is True and results["scenarios"] == []
    assert "PARTIAL: interrupted by SIGTERM after 0 of 1 scenarios" in stdout
    box.assert_contained(before, ("out",))


INTERRUPTED_SAMPLES = 12
"""Landings of the interrupted campaign (SIGTERM once 3 are recorded)."""


def test_sigterm_during_a_dask_campaign_writes_a_partial_summary_leaves_tmpdir_empty_and_resume_completes_it(
    inproc, slopeland
):
    """SIGTERM once 3 landings are recorded (the pause hook): the partial summary and pages, exit 143, nothing
    written outside the folder and nothing left in TMPDIR (the LocalCluster's worker keeps its TMPDIR, its fork
    server's pymp-* and scratch, inside the executor's scratch folder, which the stopped campaign removes). The
    same signal with local workers: tests/test_interrupt_stages.py (campaign at each stage). The resume (local
    workers) completes the campaign."""
    spec = inproc.write("c.toml", SPEC.format(samples=INTERRUPTED_SAMPLES, base=""))
    before = _listing(inproc.root)
    paused = inproc.root.parent / "paused"  # the run stops when its third record is written (no sleeping)
    proc = inproc.start("campaign", spec, "--dask-local", "1", "--out", "out", "--no-plots",
                        env=_paused("flying:3", paused))  # fmt: skip
    stdout, stderr = _interrupt_when(proc, paused.exists, signal.SIGTERM)
    assert proc.returncode == 143 and TRACEBACK not in stderr, stderr
    summary = json.loads((inproc.root / "out" / "summary.json").read_text())
    done = summary["scenarios"]
    assert summary["partial"] is True and 3 <= done < INTERRUPTED_SAMPLES and summary["resimulated"] == []
    assert summary["partial_reason"] == (
        f"interrupted by SIGTERM with {done} of {INTERRUPTED_SAMPLES} scenarios done; continue with --resume"
    )
    assert json.loads((inproc.root / "out" / "results.json").read_text())["partial"] is True
    assert "PARTIAL" in (inproc.root / "out" / "campaign.html").read_text() and "PARTIAL: " in stdout
    inproc.assert_contained(before, ("out",))
    resumed = inproc.run_here(slopeland, "campaign", spec, "--jobs", "2", "--out", "out", "--resume", "--no-plots",
                              outputs=("out",))  # fmt: skip
    assert resumed.returncode in (0, 1), resumed.stderr
    summary = json.loads((inproc.root / "out" / "summary.json").read_text())
    assert summary["partial"] is False and summary["scenarios"] == INTERRUPTED_SAMPLES
    results = (inproc.root / "out" / "results.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["index"] for line in results) == list(range(INTERRUPTED_SAMPLES))


# ================================================================================================ issue 20
# In process (slopeland.verification.cli.main, output captured) unless the guarantee is about processes.
@pytest.fixture
def inproc(box: Sandbox, monkeypatch: pytest.MonkeyPatch) -> Iterator[Sandbox]:
    """``box`` for in-process runs: its folder the working directory, its (empty) TMPDIR this process's."""
    import faulthandler
    import multiprocessing.util
    import tempfile

    multiprocessing.util.get_temp_dir()  # this process's own, made (once) before TMPDIR moves
    monkeypatch.setattr(tempfile, "tempdir", str(box.tmpdir))
    monkeypatch.chdir(box.root)
    enabled = faulthandler.is_enabled()
    faulthandler.disable()  # pytest's: a child forked from here that crashes would print its stack (not ours)
    yield box
    if enabled:
        faulthandler.enable(file=sys.__stderr__)


def cli(capsys: pytest.CaptureFixture, *args: str | Path) -> tuple[int, str, str]:
    """``slopeland ARGS`` in this process: (exit code, stdout, stderr)."""
    from slopeland.verification.cli import main

    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def one_line(code: int, err: str, pattern: str, expected: int = 2) -> str:
    """The one stderr line of a refused or failed command (no traceback), matching ``pattern``."""
    import re

    lines = err.splitlines()
    assert TRACEBACK not in err and code == expected and len(lines) == 1, (code, err)
    assert re.search(pattern, lines[0]), lines[0]
    return lines[0]


REQ_ANY = REQUIREMENT.format(formula="always (h >= -1)").replace("X-NEST-001", "X-ANY-001")
"""A requirement every controller can be checked on."""
KEEP_NONE = SPEC.format(samples=2, base="")
COMPARED = {"schema_version": "1.1", "kind": "verify", "requirements": [{"id": "R", "severity": "must"}],
            "scenarios": [{"id": "s", "baseline": False, "error": None, "cells": {"R": "PASS"},
                           "verdicts": [{"requirement_id": "R", "margin": 0.5, "unit": "m"}]}]}  # fmt: skip
WRITES = {
    "verify": ("report.html", "results.json", "junit.xml"),
    "campaign": ("summary.json", "campaign.html"),
    "falsify": ("falsify.json",),
    "run": ("trace.csv", "metrics.json"),
    "compare": ("compare.html", "compare.json"),
    "paper": ("paper.md", "paper.json"),
}
"""Per command, files it writes: in the user's folder they are links to the victim's files."""


def _command(box: Sandbox, command: str, out: Path) -> list:
    requirements = box.write("r.toml", REQ_ANY)
    if command == "verify":
        return ["verify", "--scenarios", box.write("s.toml", SET.format(id="one")), "--requirements", requirements,
                "--no-rrd", "--no-plots", "--jobs", "1", "--out", out]  # fmt: skip
    if command == "campaign":
        return ["campaign", box.write("c.toml", KEEP_NONE), "--requirements", requirements, "--jobs", "1",
                "--no-plots", "--out", out]  # fmt: skip
    if command == "falsify":
        return ["falsify", box.write("c.toml", KEEP_NONE), "--requirements", requirements, "--only", "X-ANY-001",
                "--budget", "2", "--serial", "--no-plots", "--no-rrd", "--out", out]  # fmt: skip
    if command == "run":
        return ["run", "--duration", "0.3", "--out", out]
    if command == "compare":
        base = box.write("base.json", json.dumps(COMPARED))
        return ["compare", base, base, "--out", out]
    return ["paper", "--out", out]


@HEAVY_IMPORTS
@pytest.mark.parametrize("command", list(WRITES))
def test_commands_into_a_users_folder_leave_every_file_of_theirs_and_write_through_no_link(inproc, capsys, command):
    """The user's folder: files matching every slopeland layout pattern, links to a victim folder outside at the
    names the command writes. Without --overwrite the command is refused before anything flies, listing the
    names; with it, exactly those links are replaced (by files), and every user file and every victim file is
    byte-identical afterwards. (paper flies for a minute: its --overwrite run is tests/test_paper.py's CLI test.)"""
    from hostile_inputs import USER_FILES, snapshot, user_folder

    out = user_folder(inproc.root / "mine", inproc.root.parent / "victim", WRITES[command])
    victim, argv = snapshot(inproc.root.parent / "victim"), _command(inproc, command, out)
    before, listing = snapshot(out), _listing(inproc.root)
    code, _, err = cli(capsys, *argv)
    names = ", ".join(sorted(WRITES[command]))
    one_line(code, err, rf"holds (\d+ file\(s\) slopeland did not write where this run writes: {names}|.*no "
                        r"outputs\.json of an earlier slopeland run .*--overwrite)")  # fmt: skip
    assert snapshot(out) == before and snapshot(inproc.root.parent / "victim") == victim
    inproc.assert_contained(listing, ())
    if command == "paper":
        return
    code, _, err = cli(capsys, *argv, "--overwrite")
    assert code in (0, 1) and TRACEBACK not in err, err
    after = snapshot(out)
    assert {name: after.get(name) for name in USER_FILES} == USER_FILES and after["shortcut"] == before["shortcut"]
    assert snapshot(inproc.root.parent / "victim") == victim
    for name in WRITES[command]:
        assert not (out / name).is_symlink() and (out / name).is_file(), name
    manifest = json.loads((out / "outputs.json").read_text())
    assert set(WRITES[command]) <= set(manifest["written"]) and not set(USER_FILES) & set(manifest["written"])
    if command == "verify":  # the files it left are listed as foreign: in the manifest, on the page, in one line
        assert set(USER_FILES) | {"shortcut"} <= set(manifest["foreign"])
        assert "Foreign files" in (out / "report.html").read_text() and "left in place" in err
    inproc.assert_contained(listing, ("mine",))


def test_run_and_paper_refuse_same_named_user_files_before_flying(inproc, capsys):
    (inproc.root / "out").mkdir()
    (inproc.root / "out" / "trace.csv").write_text("my own data")
    code, out, err = cli(capsys, "run", "--duration", "0.3", "--out", "out")
    one_line(code, err, r"out: holds 1 file\(s\) slopeland did not write where this run writes: trace\.csv")
    assert out == "" and (inproc.root / "out" / "trace.csv").read_text() == "my own data"


def test_a_linked_lock_or_folder_in_out_is_refused_and_nothing_is_written_through_it(inproc, capsys):
    victim = inproc.root.parent / "victim"
    victim.mkdir()
    (victim / "precious").write_text("keep me")
    out = inproc.root / "out"
    out.mkdir()
    (out / ".slopeland.lock").symlink_to(victim / "precious")
    argv = _command(inproc, "verify", out)
    one_line(*cli(capsys, *argv)[::2], r"\.slopeland\.lock: is a symbolic link; slopeland does not write through")
    assert (victim / "precious").read_text() == "keep me"
    (out / ".slopeland.lock").unlink()
    (out / "traces").symlink_to(victim, target_is_directory=True)
    one_line(*cli(capsys, *argv[:-1], out, "--overwrite")[::2], r"out/traces: is a symbolic link")
    assert sorted(p.name for p in victim.iterdir()) == ["precious"] and not (out / ".slopeland.lock").exists()


@pytest.mark.parametrize("command", ["verify", "campaign", "falsify"])
def test_out_at_the_root_or_the_home_folder_is_refused(inproc, capsys, monkeypatch, command):
    home = inproc.root / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    before = sorted(os.listdir("/"))
    for target, what in (("/", "the file-system root"), (str(home), "your home folder")):
        for extra in ((), ("--overwrite",)):
            code, _, err = cli(capsys, *_command(inproc, command, Path(target)), *extra)
            one_line(code, err, rf"--out {target}: is {what}; give a folder of its own")
    assert sorted(os.listdir("/")) == before and os.listdir(home) == []


def test_out_given_as_a_link_is_the_real_folder_reported_and_locked(inproc, capsys):
    real = inproc.root / "data" / "run1"
    real.mkdir(parents=True)
    (inproc.root / "latest").symlink_to(real, target_is_directory=True)
    code, out, err = cli(capsys, *_command(inproc, "verify", inproc.root / "latest"))
    assert code in (0, 1) and TRACEBACK not in err, err
    assert f"reports: {real}/report.html" in out and (real / "results.json").is_file()
    assert sorted(p.name for p in inproc.root.iterdir() if p.name.startswith(".")) == []  # no lock beside the link


def test_a_refused_run_leaves_no_lock_behind(inproc, capsys):
    (inproc.root / "mine").mkdir()
    (inproc.root / "mine" / "thesis.tex").write_text("x")
    code, _, err = cli(capsys, *_command(inproc, "verify", inproc.root / "mine"))
    one_line(code, err, r"folder is not empty and holds no outputs\.json .*thesis\.tex.*--overwrite")
    assert sorted(p.name for p in (inproc.root / "mine").iterdir()) == ["thesis.tex"]


# ------------------------------------------------------------------------------------------------ user controllers
IMPORT_FAULTS = {
    "exit_at_import": "import sys\nsys.exit(0)\n",
    "os_exit_at_import": "import os\nos._exit(0)\n",
    "segv_at_import": "import ctypes\nctypes.string_at(0)\n",
    "raise_at_import": "raise RuntimeError('no licence')\n",
}
CONTROLLERS = """
import ctypes, os, sys, time
from slopeland.controller import IndiController


class ExitInInit(IndiController):
    def __init__(self):
        sys.exit(0)


class OsExitInInit(IndiController):
    def __init__(self):
        os._exit(0)


class SegvInInit(IndiController):
    def __init__(self):
        ctypes.string_at(0)


class HangInInit(IndiController):
    def __init__(self):
        time.sleep(600)


class RaiseInInit(IndiController):
    def __init__(self):
        raise RuntimeError("no licence")


class KeyboardInterruptInStep(IndiController):
    def step(self, t_s, measurements):
        raise KeyboardInterrupt


class SysExitInStep(IndiController):
    def step(self, t_s, measurements):
        sys.exit(0)


class OsExitInStep(IndiController):
    def step(self, t_s, measurements):
        if t_s > 0.1:
            os._exit(0)
        return super().step(t_s, measurements)


class RaisesAtThree(IndiController):
    def step(self, t_s, measurements):
        if t_s > 0.025:  # the fourth step: a bug divides by zero
            return 1.0 / 0.0, 0.0
        return super().step(t_s, measurements)


class ReturnsOneNumber(IndiController):
    def step(self, t_s, measurements):
        return 1.0


class ShortSignals(IndiController):
    def __init__(self):
        super().__init__()
        self.signal_names = ("k", "extra")

    def signal_values(self):
        return (0.0,)
"""
CONTROLLER_ENDS = {
    "exit_at_import:C": "controller 'exit_at_import:C' exited with status 0 at import",
    "os_exit_at_import:C": "controller 'os_exit_at_import:C' exited with status 0 at import",
    "segv_at_import:C": "controller 'segv_at_import:C' crashed (signal 11, SIGSEGV) at import",
    "raise_at_import:C": "controller: importing 'raise_at_import' for 'raise_at_import:C' raised RuntimeError: no "
                         "licence",
    "ctrls:Missing": "controller: module 'ctrls' has no class 'Missing'",
    "ctrls:ExitInInit": "controller 'ctrls:ExitInInit' exited with status 0 during construction",
    "ctrls:OsExitInInit": "controller 'ctrls:OsExitInInit' exited with status 0 during construction",
    "ctrls:SegvInInit": "controller 'ctrls:SegvInInit' crashed (signal 11, SIGSEGV) during construction",
    "ctrls:HangInInit": "controller 'ctrls:HangInInit' timed out during construction: exceeded the time limit of 2 s "
                        "(worker killed)",
    "ctrls:RaiseInInit": "controller: 'ctrls:RaiseInInit'() raised RuntimeError: no licence",
    "ctrls:KeyboardInterruptInStep": "controller 'ctrls:KeyboardInterruptInStep': step() at t = 0 s raised "
                                     "KeyboardInterrupt",
    "ctrls:SysExitInStep": "controller 'ctrls:SysExitInStep': step() at t = 0 s exited with status 0",
    "ctrls:OsExitInStep": "worker (controller 'ctrls:OsExitInStep' or the plant FMU) exited with status 0 during the "
                          "landing",
}  # fmt: skip
"""A user's controller that ends badly, and the reason its scenario is ERR with."""
HANG = "ctrls:HangInInit"


def _controller_modules(box: Sandbox) -> None:
    for name, text in IMPORT_FAULTS.items():
        box.write(f"{name}.py", text + "class C:\n    pass\n")
    box.write("ctrls.py", CONTROLLERS)


def test_user_controllers_that_exit_crash_hang_or_raise_are_their_scenarios_err(inproc, capsys):
    """Imported, made and stepped only in supervised children: however the user's code ends (also sys.exit(0),
    os._exit(0) or a segfault at import or in the constructor), its scenario is ERR with the reason in words,
    the others fly, and verify exits 1 - nothing is taken for verified, the command never dies or hangs."""
    _controller_modules(inproc)
    requirements = inproc.write("r.toml", REQ_ANY)
    # the hang alone under a 2 s limit; everything else under 60 s, which only a hang could meet (a loaded
    # machine never turns another ending into a time-out), on one worker: with two, a segfault during
    # construction was twice reported as "exited with status 0" while the other worker exited 0 (the pool's
    # attribution of two simultaneous deaths, an open defect noted in the tracker, not this test's guarantee)
    others = [(name.replace(":", "-"), MASS_OK, name) for name in CONTROLLER_ENDS if name != HANG]
    runs = {"out": ("60", inproc.write("set.toml", _set(*others, ("fine", MASS_OK, "indi")))),
            "hang": ("2", inproc.write("hang.toml", _set((HANG.replace(":", "-"), MASS_OK, HANG))))}  # fmt: skip
    before = _listing(inproc.root)
    errors = {}
    for out, (limit, scenarios) in runs.items():
        code, _out, err = cli(capsys, "verify", "--scenarios", scenarios, "--requirements", requirements, "--jobs",
                              "1", "--timeout", limit, "--no-plots", "--no-rrd", "--out", out)  # fmt: skip
        assert code == 1 and TRACEBACK not in err, err
        errors |= {s["id"]: s["error"] for s in _results(inproc.root / out)["scenarios"]}
    assert errors == {name.replace(":", "-"): reason for name, reason in CONTROLLER_ENDS.items()} | {"fine": None}
    inproc.assert_contained(before, tuple(runs))


@pytest.mark.parametrize(
    ("controller", "code", "reason"),
    [("exit_at_import:C", 1, r"scenario run did not complete: controller 'exit_at_import:C' exited with status 0 at "
                             "import$"),
     ("ctrls:SegvInInit", 1, r"controller 'ctrls:SegvInInit' crashed \(signal 11, SIGSEGV\) during construction$"),
     ("ctrls:HangInInit", 1, r"controller 'ctrls:HangInInit' timed out during construction: exceeded the time limit "
                             r"of 1 s"),
     ("ctrls:SysExitInStep", 1, r"step\(\) at t = 0 s exited with status 0$"),
     ("raise_at_import:C", 1, r"importing 'raise_at_import' for 'raise_at_import:C' raised RuntimeError: no licence"),
     (":C", 2, r"controller: ':C' is not 'module:Class' \(a dotted module name, a colon, a class name\)"),
     ("nowhere:C", 2, r"cannot import module 'nowhere' for 'nowhere:C' \(no module named 'nowhere'")],
    ids=["exit-at-import", "segv-constructing", "hang-constructing", "exit-in-step", "raise-at-import", "no-module",
         "missing-module"],
)  # fmt: skip
def test_run_with_a_user_controller_that_ends_badly_is_one_line(inproc, capsys, controller, code, reason):
    """``run`` makes the user's controller inside its flight's child, within ``--timeout`` (a hanging constructor
    returns after it); a name that cannot be a module or names none is bad input before anything runs."""
    _controller_modules(inproc)
    result = cli(capsys, "run", "--controller", controller, "--duration", "0.3", "--timeout", "1")
    one_line(result[0], result[2], reason, code)
    assert result[1] == ""


def test_a_keyboard_interrupt_of_a_controller_is_its_error_not_a_ctrl_c(inproc, capsys):
    """The campaign records every landing (exit 1, summary written), not an interrupted run (130, nothing)."""
    _controller_modules(inproc)
    base = 'controller = { name = "ctrls:KeyboardInterruptInStep" }'
    spec = inproc.write("c.toml", SPEC.format(samples=3, base=base))
    code, _out, err = cli(capsys, "campaign", spec, "--requirements", inproc.write("r.toml", REQ_ANY), "--jobs", "2",
                         "--no-plots", "--out", "out")  # fmt: skip
    assert code == 1 and "interrupted" not in err and TRACEBACK not in err, err
    records = [json.loads(line) for line in (inproc.root / "out" / "results.jsonl").read_text().splitlines()]
    assert sorted(r["index"] for r in records) == [0, 1, 2]
    assert {r["error"] for r in records} == {CONTROLLER_ENDS["ctrls:KeyboardInterruptInStep"]}
    assert json.loads((inproc.root / "out" / "summary.json").read_text())["partial"] is False


@HEAVY_IMPORTS
def test_a_run_where_nothing_flew_never_exits_0(inproc, capsys):
    """Every scenario baseline (not gating) and errored: still exit 1; a falsification whose every landing
    errored: exit 1 with a line saying nothing was verified."""
    _controller_modules(inproc)
    requirements = inproc.write("r.toml", REQ_ANY)
    scenarios = inproc.write("set.toml", _set(("a", MASS_OK, "ctrls:RaiseInInit")).replace(
        'h0_m = 2.0', 'h0_m = 2.0\ntags = ["baseline"]'))  # fmt: skip
    code, _, err = cli(capsys, "verify", "--scenarios", scenarios, "--requirements", requirements, "--no-plots",
                       "--no-rrd", "--out", "v")  # fmt: skip
    assert code == 1 and _results(inproc.root / "v")["scenarios"][0]["baseline"] is True, err
    spec = inproc.write("c.toml", SPEC.format(samples=2, base='controller = { name = "ctrls:RaiseInInit" }'))
    code, _out, err = cli(capsys, "falsify", spec, "--requirements", requirements, "--budget", "2", "--serial",
                         "--no-plots", "--no-rrd", "--out", "f")  # fmt: skip
    assert code == 1 and "every landing of the search errored: nothing was verified" in err, err


def test_a_worker_that_exits_0_mid_landing_is_reported_at_once(inproc, slopeland, fault_fmu):
    """The pool ignores a worker exiting with status 0 (an FMU calling exit(0)): the parent notices it by the pid
    and reports it at once, not after the time limit (300 s here: the test would hang that long, then fail)."""
    from faultplant import MASS_EXIT

    _controller_modules(inproc)  # a controller that exits 0 while it is made: in the preflight's child, then flying
    scenarios = inproc.write("set.toml", _set(("quits", MASS_EXIT, "indi"), ("made", MASS_OK, "ctrls:OsExitInInit"),
                                              ("fine", MASS_OK, "indi")))  # fmt: skip
    proc = inproc.run_here(slopeland, "verify", "--scenarios", scenarios, "--plant", fault_fmu, "--requirements",
                           inproc.write("r.toml", REQ_ANY), "--jobs", "1", "--timeout", "300", "--no-plots",
                           "--no-rrd", "--out", "out", outputs=("out",))  # fmt: skip
    assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
    errors = {s["id"]: s["error"] for s in _results(inproc.root / "out")["scenarios"]}
    made = "controller 'ctrls:OsExitInInit' exited with status 0 during construction"
    assert errors == {"quits": "worker exited with status 0", "made": made, "fine": None}


# ------------------------------------------------------------------------------------------------ bounded readers
DEEP = 100
"""Nesting past the limit (64), far below Python's recursion limit: a refusal, not a RecursionError."""


def _deep_toml(kind: str) -> str:
    if kind == "arrays":
        return '[[scenario]]\nid = "a"\ndescription = ' + "[" * DEEP + "]" * DEEP + "\n"
    if kind == "inline":
        return '[[scenario]]\nid = "a"\nplant = ' + "{ a = " * DEEP + "1" + " }" * DEEP + "\n"
    return '[[scenario]]\nid = "a"\n' + ".".join(["x"] * 50_000) + " = 1\n"  # dotted keys: a table per part


def _campaign_folder(box: Sandbox, capsys) -> Path:
    """A finished campaign of two scenarios in ``box/out``; returns its spec."""
    spec = box.write("c.toml", KEEP_NONE)
    assert cli(capsys, "campaign", spec, "--requirements", box.write("r.toml", REQ_ANY), "--jobs", "1", "--no-plots",
               "--out", "out")[0] in (0, 1)  # fmt: skip
    return spec


DEEP_INPUTS = {
    "set-arrays": (lambda b: ["verify", "--scenarios", b.write("s.toml", _deep_toml("arrays"))], r"s\.toml: line 3"),
    "set-inline-tables": (lambda b: ["verify", "--scenarios", b.write("s.toml", _deep_toml("inline"))],
                          r"s\.toml: line 3"),
    "set-dotted-keys": (lambda b: ["verify", "--scenarios", b.write("s.toml", _deep_toml("dotted"))], r"s\.toml"),
    "requirements": (lambda b: ["verify", "--requirements", b.write("r.toml", REQ_ANY + "x = " + "[" * DEEP
                                                                  + "]" * DEEP)], r"r\.toml: line 9"),
    "mapping": (lambda b: ["run", "--map", b.write("m.toml", "u1 = " + "{a=" * DEEP + "1" + "}" * DEEP)], r"m\.toml"),
    "campaign-spec": (lambda b: ["campaign", b.write("c.toml", KEEP_NONE + "[x]\ny = " + "[" * DEEP + "]" * DEEP)],
                      r"c\.toml: line \d+"),
    "against": (lambda b: ["verify", "--against", b.write("a.json", "[" * DEEP + "]" * DEEP)], r"a\.json"),
    "compare": (lambda b: ["compare", b.write("a.json", '{"a":' * DEEP + "1" + "}" * DEEP), b.root / "a.json"],
                r"a\.json"),
    "outputs-json": (lambda b: ["verify", "--scenarios", b.write("s.toml", SET.format(id="a")), "--out",
                                b.write("out/outputs.json", "[" * DEEP + "]" * DEEP) and "out"], r"outputs\.json"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(DEEP_INPUTS), ids=list(DEEP_INPUTS))
def test_deeply_nested_toml_and_json_inputs_are_one_line(inproc, capsys, case):
    build, where = DEEP_INPUTS[case]
    argv = build(inproc)
    code, out, err = cli(capsys, *argv)
    one_line(code, err, rf"{where}.*nested deeper than 64 levels of arrays and tables \(SLOPELAND_MAX_NESTING_DEPTH\)")
    assert out == ""


def _sparse(box: Sandbox, name: str) -> Path:
    path = box.root / name
    with open(path, "wb") as f:
        f.truncate(5 * 1024**3)  # 5 GB that take no disk
    return path


DEVICES = {
    "against-dev-zero": (lambda b: ["verify", "--against", "/dev/zero"], r"/dev/zero: not a regular file"),
    "against-sparse": (lambda b: ["verify", "--against", _sparse(b, "big.json")],
                       r"big\.json: 5368709120 bytes, larger than the 1073741824-byte input limit "
                       r"\(SLOPELAND_MAX_RESULTS_BYTES\)"),
    "compare-dev-zero": (lambda b: ["compare", "/dev/zero", "/dev/zero"], r"/dev/zero: not a regular file"),
    "compare-fifo": (lambda b: ["compare", _fifo(b, "f.json"), _fifo(b, "g.json")], r"f\.json: not a regular file"),
    "compare-sparse": (lambda b: ["compare", _sparse(b, "big.json"), _sparse(b, "big.json")], r"big\.json: 5368709120"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(DEVICES), ids=list(DEVICES))
def test_devices_fifos_and_huge_files_as_results_are_refused_unread(inproc, capsys, case):
    """Checked on the open descriptor before a byte is read: never a MemoryError, never a hang on a FIFO."""
    build, pattern = DEVICES[case]
    code, _out, err = cli(capsys, *build(inproc))
    one_line(code, err, pattern)


STORE_DAMAGE = {
    "missing-field": (lambda r: {k: v for k, v in r.items() if k != "verdicts"}, r"line 2: not a campaign record "
                      r"\(verdicts: missing\)"),
    "index-a-string": (lambda r: {**r, "index": "1"}, r"line 2: .*index: must be an integer >= 0 \(got '1'\)"),
    "index-negative": (lambda r: {**r, "index": -4}, r"line 2: .*index: must be an integer >= 0 \(got '-4'\)"),
    "metrics-a-list": (lambda r: {**r, "metrics": [1]}, r"line 2: .*metrics: must be an object or null"),
    "verdict-passed-text": (lambda r: {**r, "verdicts": [{**r["verdicts"][0], "passed": "yes"}]},
                            r"line 2: .*verdicts\[0\]\.passed: must be true or false"),
    "verdict-extra-field": (lambda r: {**r, "verdicts": [{**r["verdicts"][0], "colour": "red"}]},
                            r"line 2: .*verdicts\[0\]\.colour: unknown field"),
    "not-an-object": (lambda r: [r], r"line 2: not a campaign record \(the record is not an object\)"),
    "nested": (lambda r: {**r, "metrics": {"x": json.loads("[" * DEEP + "]" * DEEP)}}, r"line 2: .*nested deeper"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(STORE_DAMAGE), ids=list(STORE_DAMAGE))
def test_a_damaged_store_record_on_resume_names_the_file_and_line(inproc, capsys, case):
    spec = _campaign_folder(inproc, capsys)
    results = inproc.root / "out" / "results.jsonl"
    first, second = [json.loads(line) for line in results.read_text().splitlines()]
    damage, pattern = STORE_DAMAGE[case]
    results.write_text(json.dumps(first) + "\n" + json.dumps(damage(second)) + "\n")
    code, _out, err = cli(capsys, "campaign", spec, "--requirements", inproc.root / "r.toml", "--resume", "--no-plots",
                         "--out", "out")  # fmt: skip
    one_line(code, err, rf"out/results\.jsonl: {pattern}")


def test_a_store_that_is_a_link_a_device_or_huge_is_refused_on_resume(inproc, capsys):
    spec = _campaign_folder(inproc, capsys)
    results = inproc.root / "out" / "results.jsonl"
    resume = ("campaign", spec, "--requirements", inproc.root / "r.toml", "--resume", "--no-plots", "--out", "out")
    results.unlink()
    results.symlink_to("/dev/zero")  # not the file slopeland wrote: refused as someone else's, or read as a link
    one_line(*cli(capsys, *resume)[::2], r"did not write where this run writes: results\.jsonl")
    code, _, err = cli(capsys, *resume, "--overwrite")  # a note (replacing it), then the store refuses the link
    one_line(code, err.splitlines()[-1], r"results\.jsonl: is a symbolic link; slopeland does not")
    results.unlink()
    _sparse(inproc, "out/results.jsonl")
    one_line(*cli(capsys, *resume)[::2], r"results\.jsonl: 5368709120 bytes, larger than the 1073741824-byte")
    results.unlink()
    (inproc.root / "out" / "campaign.json").write_text("[1, 2]")
    one_line(*cli(capsys, *resume)[::2], r"campaign\.json: not a campaign manifest")


PARSED_INPUTS = {
    "scenario-not-a-table": (lambda b: ["verify", "--scenarios", b.write("s.toml", "scenario = [1, 2]\n")],
                             r"s\.toml \[\[scenario\]\] #1: must be a table \(got int\)"),
    "scenarios-not-a-list": (lambda b: ["verify", "--scenarios", b.write("s.toml", "scenario = 5\n")],
                             r"s\.toml: needs at least one \[\[scenario\]\] table"),
    "stl-infinite-literal": (lambda b: ["verify", "--requirements", b.write("r.toml", REQUIREMENT.format(
                             formula="h >= 1e999"))], r"formula 'h >= 1e999': number 1e999 is too large"),
    "only-empty": (lambda b: ["verify", "--only", ""], r"--only: names nothing \(got ''\); leave it out"),
    "tags-empty": (lambda b: ["verify", "--tags", ",,"], r"--tags: names nothing \(got ',,'\)"),
    "keyword-empty": (lambda b: ["verify", "-k", ""], r"-k '': expected a word"),
    "falsify-only-empty": (lambda b: ["falsify", b.write("c.toml", KEEP_NONE), "--only", ""],
                           r"--only: names nothing \(got ''\); leave it out"),  # the one --only of every command
    "against-a-campaign": (lambda b: ["verify", "--against", b.write("summary.json", json.dumps(
                           {"all_must_passed": True, "requirements": []}))],
                           r"--against \S*summary\.json: a campaign run; verify compares with a verify run's"),
    "rrd-dev-full": (lambda b: ["run", "--duration", "0.2", "--rrd", "/dev/full"],
                     r"--rrd /dev/full: not a regular file \(a device, FIFO or socket is never written to\)"),
    "build-folder-unwritable": (lambda b: _with_env(b, "SLOPELAND_BUILD_DIR", str(b.write("f", "") / "fmus"),
                                                    ["run", "--duration", "0.2"]),
                                r"build folder \S*f/fmus: cannot build the built-in FMU there \(Not a directory\)"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(PARSED_INPUTS), ids=list(PARSED_INPUTS))
def test_inputs_are_checked_before_the_first_landing(inproc, capsys, monkeypatch, case):
    """Each refused in one line before anything flies: no output folder, nothing written."""
    build, pattern = PARSED_INPUTS[case]
    argv = build(inproc)
    for name, value in inproc.env.items():
        monkeypatch.setenv(name, value)
    before = _listing(inproc.root)
    code, _out, err = cli(capsys, *argv, *(["--out", "out"] if argv[0] in ("verify", "falsify") else []))
    one_line(code, err, pattern)
    inproc.assert_contained(before, ())


# ------------------------------------------------------------------------------------------------ disks and processes
FILE_SIZE_LIMIT = 64 * 1024
"""``ulimit -f`` of the file-size test [bytes]: above every file a worker extracts or the stores start with."""


SAMPLES = 48
"""Landings of the file-size test's campaign: their records (~1.8 kB each, 86 kB in all) outgrow the limit."""


def _limit_file_size() -> None:
    _limit_memory()
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_SIZE_LIMIT, FILE_SIZE_LIMIT))


def test_a_file_size_limit_ends_run_campaign_and_falsify_in_one_line_and_resume_continues(inproc, slopeland):
    """EFBIG (as ENOSPC and EDQUOT): one line naming the folder, exit 2, what was computed kept; the resume
    (the limit gone) continues from the records on disk. The three commands run in one process under the limit."""
    spec = inproc.write("c.toml", SPEC.format(samples=SAMPLES, base=""))
    requirements = inproc.write("r.toml", REQ_ANY)
    commands = {
        "run": ["run", "--duration", "4", "--out", "run"],  # a trace of ~60 kB/s
        "campaign": ["campaign", spec, "--requirements", requirements, "--jobs", "2", "--no-plots", "--out", "camp"],
        "falsify": ["falsify", spec, "--requirements", requirements, "--budget", "60", "--stop", "budget",
                    "--optimizer", "random", "--jobs", "2", "--no-plots", "--no-rrd", "--out", "fal"],
    }  # fmt: skip
    limited = inproc.run_in_one_process({name: (inproc.root, argv, (argv[-1],)) for name, argv in commands.items()},
                                        limit=_limit_file_size, timeout=300)  # fmt: skip
    for name, proc in limited.items():
        last = proc.stderr.splitlines()[-1]
        assert proc.returncode == 2 and TRACEBACK not in proc.stderr, (name, proc.stderr)
        assert last.startswith(f"slopeland: error: {inproc.root / commands[name][-1]}: cannot write: a file-size "
                               "limit was reached (ulimit -f) (File too large)"), (name, last)  # fmt: skip
    kept = (inproc.root / "camp" / "results.jsonl").read_bytes()
    done = kept.count(b"\n")  # complete records; a line cut off by the limit is dropped on resume
    assert 0 < done < SAMPLES
    resumed = inproc.run_here(slopeland, *commands["campaign"], "--resume", outputs=("camp",))
    assert resumed.returncode in (0, 1) and TRACEBACK not in resumed.stderr, resumed.stderr
    assert f"{SAMPLES} scenarios, {done} already done, {SAMPLES - done} to run" in resumed.stdout
    records = [json.loads(line) for line in (inproc.root / "camp" / "results.jsonl").read_text().splitlines()]
    assert sorted(r["index"] for r in records) == list(range(SAMPLES))
    assert (inproc.root / "camp" / "results.jsonl").read_bytes().startswith(kept[: kept.rfind(b"\n") + 1])


def test_a_tiny_timeout_is_enforced_also_when_the_landing_beats_the_pool(inproc, capsys):
    """The pool checks its time limits a few times a second; the item's own measured time is checked too."""
    code, _out, err = cli(capsys, "verify", "--scenarios", inproc.write("s.toml", SET.format(id="quick")),
                         "--requirements", inproc.write("r.toml", REQ_ANY), "--timeout", "1e-9", "--no-plots",
                         "--no-rrd", "--out", "out")  # fmt: skip
    assert code == 1 and TRACEBACK not in err, err
    assert _results(inproc.root / "out")["scenarios"][0]["error"] == (
        "timed out: exceeded the time limit of 1e-09 s (worker killed)"
    )


def test_jobs_are_capped_at_the_scenarios_and_at_the_documented_maximum(inproc, capsys, monkeypatch):
    from slopeland.verification.engine import MAX_JOBS_PER_CORE

    spec = inproc.write("c.toml", SPEC.format(samples=2, base=""))
    requirements = inproc.write("r.toml", REQ_ANY)
    code, _, err = cli(capsys, "campaign", spec, "--requirements", requirements, "--jobs", "24", "--no-plots",
                       "--out", "a")  # fmt: skip
    assert code in (0, 1) and json.loads((inproc.root / "a" / "summary.json").read_text())["executor"]["workers"] == 2
    monkeypatch.setattr(os, "cpu_count", lambda: 1)  # the maximum of one core: 4 workers on any machine
    limit = MAX_JOBS_PER_CORE * 1
    code, _, err = cli(capsys, "campaign", spec, "--requirements", requirements, "--jobs", "1000000",
                       "--samples", str(limit + 1), "--no-plots", "--out", "b")  # fmt: skip
    assert f"note: --jobs 1000000 capped at {limit} worker processes ({MAX_JOBS_PER_CORE} per core" in err, err
    assert json.loads((inproc.root / "b" / "summary.json").read_text())["executor"]["workers"] == limit
    monkeypatch.setenv("SLOPELAND_MAX_JOBS", "1")
    code, _out, err = cli(capsys, "campaign", spec, "--requirements", requirements, "--jobs", "2", "--no-plots",
                         "--out", "c")  # fmt: skip
    assert json.loads((inproc.root / "c" / "summary.json").read_text())["executor"]["workers"] == 1


def _descendants(pid: int) -> set[int]:
    """Every process whose chain of parents leads to ``pid`` (from /proc)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat_text = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parents[int(entry)] = int(stat_text.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


WORKERS_GONE_S = 60.0
"""How long the workers of a SIGKILLed run may take to go (they hang in the FMU's C code: only the watch ends them)."""


def _refused_while_held(box: Sandbox, slopeland: Cli, holder: int) -> None:
    """A verify and a campaign --resume into ``out``, which the verify ``holder`` (its pid) holds, stop at once with
    one line naming it, the folder byte-identical."""
    from hostile_inputs import snapshot

    held = rf"out: in use by another slopeland run \(pid {holder}, 'slopeland verify --scenarios .*hang\.toml .*"
    held += r"--out out', started .*\); wait for it to finish"
    claimed = snapshot(box.root / "out")
    spec = box.write("c.toml", SPEC.format(samples=2, base=""))
    for argv in (["verify", "--scenarios", box.root / "hang.toml", "--out", "out"],
                 ["campaign", spec, "--out", "out", "--resume"]):  # fmt: skip
        one_error_line(box.run_here(slopeland, *argv, outputs=("out",)), held)
        assert snapshot(box.root / "out") == claimed


def test_a_sigkilled_run_holds_its_folder_until_then_and_its_workers_flying_a_hung_fmu_die_with_it(
    inproc, slopeland, fault_fmu
):
    """A verify flying two hung FMUs holds its folder (:func:`_refused_while_held`). kill -9 of slopeland alone
    (not its process group): its fork server and workers go (waited for up to :data:`WORKERS_GONE_S`: workers
    that outlive the run never go, a hang, not a timing oracle), and the folder is free: the next run flies."""
    scenarios = inproc.write("hang.toml", _set(("hang1", MASS_HANG, "indi"), ("hang2", MASS_HANG, "indi")))
    holder_tmp = inproc.root.parent / "killed-tmp"  # a SIGKILLed run cannot remove its scratch folder
    holder_tmp.mkdir()
    proc = inproc.start("verify", "--scenarios", scenarios, "--plant", fault_fmu, "--jobs", "2", "--timeout", "300",
                        "--no-plots", "--no-rrd", "--out", "out", env={"TMPDIR": str(holder_tmp)})  # fmt: skip
    try:
        _wait_for(lambda: len(list(holder_tmp.glob("slopeland-run-*/item-*"))) >= 2, proc, "two workers flying")
        _refused_while_held(inproc, slopeland, proc.pid)
        workers = _descendants(proc.pid)
        assert len(workers) >= 3, workers  # the fork server and two workers (at least)
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate()
        deadline = time.monotonic() + WORKERS_GONE_S
        while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert [pid for pid in workers if _alive(pid)] == []
    finally:
        os.killpg(proc.pid, signal.SIGKILL) if proc.poll() is None else None
    fine = inproc.write("fine.toml", _set(("fine", MASS_OK, "indi")))
    after = inproc.run_here(slopeland, "verify", "--scenarios", fine, "--out", "out", "--no-plots", "--no-rrd",
                            outputs=("out",))  # fmt: skip
    assert after.returncode in (0, 1) and TRACEBACK not in after.stderr, after.stderr
    assert [s["id"] for s in _results(inproc.root / "out")["scenarios"]] == ["fine"]


# ------------------------------------------------------------------------------------------------ reports and specs
CODE_POINTS = {
    "c0-control": ("\x01\x08\x0b\x0c\x1f", True),
    "tab-newline-return": ("\t\n\r", False),
    "ascii": ("plain-id_1.0", False),
    "del-and-c1": ("\x7f\x85\x9f", False),  # allowed by XML 1.0 (discouraged, not forbidden)
    "bmp": ("é ü 中 \u2028", False),
    "lone-surrogates": ("\ud800\udfff", True),
    "private-use": ("\ue000\uf8ff", False),
    "bmp-nonchars": ("\ufffe\uffff", True),
    "fffd": ("\ufffd", False),
    "astral": ("\U0001f600\U00010000\U0010ffff", False),
    "astral-nonchars": ("\U0001fffe\U0010fffe", False),  # allowed by the XML 1.0 Char production
}
"""Character classes of Unicode: (characters, whether XML 1.0 forbids them)."""


def test_junit_is_well_formed_for_every_code_point_class(tmp_path):
    """Ids, tags and reasons with every class of code point: the file parses, allowed characters survive as
    they are, forbidden ones are written as \\uXXXX."""
    from types import SimpleNamespace

    from slopeland.verification.monitors.results import RunResults, ScenarioResult
    from slopeland.verification.reports.junit import write_junit

    requirement = SimpleNamespace(id="R-1", title="t", text="t", rationale="r", severity="must", applies_to=("all",),
                                  unit="m", check_summary="h >= 0")  # fmt: skip
    results = RunResults([ScenarioResult(f"s-{name}-{chars}", {"tags": [f"tag{chars}"]}, None, [],
                                         error=f"reason {chars}")
                          for name, (chars, _) in CODE_POINTS.items()])  # fmt: skip
    root = ET.parse(write_junit(tmp_path / "junit.xml", results, [requirement])).getroot()  # expat: well-formed
    suites = {suite.get("name"): suite for suite in root.iter("testsuite")}
    for name, (chars, forbidden) in CODE_POINTS.items():
        written = "".join(f"\\u{ord(c):04x}" for c in chars) if forbidden else chars
        suite = suites[f"s-{name}-{written}"]
        tags = suite.find("properties/property[@name='tags']").get("value")
        assert tags == f"tag{written}", name
        assert suite.find("testcase/error").get("message") == f"scenario did not complete: reason {written}"


def test_an_stl_formula_of_200000_terms_is_refused_before_it_is_built(tmp_path):
    """3.2 MB, under the 4 MiB input limit: refused by the term limit while being read (it took 323 s to
    evaluate on one scenario); 10,000 terms still parse."""
    from slopeland.errors import SpecError
    from slopeland.verification.monitors.requirements import load_requirements
    from slopeland.verification.monitors.stl import MAX_TERMS, parse

    chain = " and ".join(f"(h >= 0.{k % 10})" for k in range(200_000))  # an and chain of 200,000 terms
    path = tmp_path / "r.toml"
    path.write_text(REQUIREMENT.format(formula=chain))
    assert 3_000_000 < path.stat().st_size < 4 * 1024**2
    with pytest.raises(SpecError, match=r"more than 10000 terms \(numbers and signal names; SLOPELAND_MAX_STL_TERMS"):
        load_requirements((str(path),))
    assert len(parse(" and ".join(["(h >= 0)"] * (MAX_TERMS // 2))).signals) == 1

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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from faultplant import MASS_ABORT, MASS_HANG, MASS_OK, MASS_SEGFAULT, build_faultplant
from hostile_inputs import copy_fmu, declare_size, replace_model_description

from slopeland.controller import IndiController
from slopeland.fmus.build import ensure_fmu

TESTS_DIR = Path(__file__).resolve().parent
MEMORY_LIMIT_BYTES = 1024**3
"""Address-space limit of every slopeland process started here (``verify`` and ``run`` need ~600 MB)."""
TRACEBACK = "Traceback (most recent call last)"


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

    def start(self, *args: str | Path, env: dict[str, str] | None = None) -> subprocess.Popen:
        """Start slopeland in its own process group (signals go to it and its workers, as from a terminal)."""
        return subprocess.Popen(self.command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=self._env(env), preexec_fn=_limit_memory, cwd=self.root,
                                start_new_session=True)  # fmt: skip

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
    # user controllers that are broken before they fly
    "controller-signal-names": (lambda b: ["run", "--controller", "test_runner:SignalNamesNotATuple"],
                                r"signal_names must be a tuple of signal names"),
    "controller-constructor": (lambda b: ["run", "--controller", "test_hostile:BrokenConstructor"],
                               r"'test_hostile:BrokenConstructor'\(\) raised RuntimeError: no licence"),
}  # fmt: skip


class BrokenConstructor:
    """A user's controller class whose constructor fails."""

    def __init__(self) -> None:
        raise RuntimeError("no licence")


@pytest.mark.parametrize("case", list(BAD_INPUT), ids=list(BAD_INPUT))
def test_bad_input_is_one_line_exit_2_and_nothing_written(box, case):
    build, pattern = BAD_INPUT[case]
    argv = build(box)
    start = time.monotonic()
    proc = box.run(*argv, timeout=60)  # a FIFO read would block: the timeout turns that into a failure
    one_error_line(proc, pattern)
    assert proc.stdout == "" and time.monotonic() - start < 60
    assert not (box.root / "escaped.txt").exists() and not (box.root / "out").is_dir()


# ------------------------------------------------------------------------------------------------ faulty FMUs
@pytest.mark.parametrize(
    ("mass", "reason"),
    [(MASS_SEGFAULT, r"worker crashed \(signal 11, SIGSEGV\)"), (MASS_ABORT, r"worker crashed \(signal 6, SIGABRT\)"),
     (MASS_HANG, r"timed out: exceeded the time limit of 1 s \(worker killed\)")],
    ids=["segfault", "abort", "hang"],
)  # fmt: skip
def test_run_contains_a_crashing_or_hanging_fmu_in_one_line(box, fault_fmu, mass, reason):
    scenario = box.write("s.toml", f"id = 'f'\nh0_m = 2.0\nduration_s = 1.0\n[plant]\nm = {mass}\n")
    start = time.monotonic()
    proc = box.run("run", scenario, "--plant", fault_fmu, "--timeout", "1", "--out", "out", outputs=("out",))
    one_error_line(proc, rf"^slopeland: error: scenario f did not complete: {reason}$", code=1)
    assert time.monotonic() - start < 30 and not (box.root / "out" / "trace.parquet").exists()


def _set(*entries: tuple[str, float, str]) -> str:
    """A scenario set: (id, plant mass, controller) per scenario."""
    return "".join(
        f'[[scenario]]\nid = "{sid}"\nh0_m = 2.0\nduration_s = 1.0\ncontroller = {{ name = "{ctrl}" }}\n'
        f"[scenario.plant]\nm = {mass}\n"
        for sid, mass, ctrl in entries
    )


def _results(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def test_verify_with_one_job_contains_a_segfault_and_a_hang_as_err(box, fault_fmu):
    scenarios = box.write("set.toml", _set(("seg", MASS_SEGFAULT, "indi"), ("hang", MASS_HANG, "indi"),
                                           ("fine", MASS_OK, "indi")))  # fmt: skip
    # --no-rrd: the replacement worker of "fine" would import rerun within its 1 s (marginal on a loaded machine)
    proc = box.run("verify", "--scenarios", scenarios, "--plant", fault_fmu, "--jobs", "1", "--timeout", "1",
                   "--out", "out", "--no-plots", "--no-rrd", outputs=("out",))  # fmt: skip
    assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
    errors = {s["id"]: s["error"] for s in _results(box.root / "out")["scenarios"]}
    assert errors["seg"] == "worker crashed (signal 11, SIGSEGV)"
    assert errors["hang"] == "timed out: exceeded the time limit of 1 s (worker killed)"
    assert errors["fine"] is None and "ERR" in proc.stdout


def test_verify_contains_a_segfault_in_a_set_of_one_scenario(box, fault_fmu):
    scenarios = box.write("set.toml", _set(("only", MASS_SEGFAULT, "indi")))
    proc = box.run("verify", "--scenarios", scenarios, "--plant", fault_fmu, "--out", "out", "--no-plots",
                   "--no-rrd", outputs=("out",))  # fmt: skip
    assert proc.returncode == 1 and TRACEBACK not in proc.stderr
    assert _results(box.root / "out")["scenarios"][0]["error"] == "worker crashed (signal 11, SIGSEGV)"


# ------------------------------------------------------------------------------------------------ faulty controllers
CONTROLLER_FAULTS = {
    "RaisesAtThree": r"step\(\) at t = 0\.03 s raised ZeroDivisionError: float division by zero",
    "ReturnsOneNumber": r"step\(\) at t = 0 s returned 1\.0, expected a tuple \(u1_N, u2_Nm\) of two numbers",
    "ShortSignals": r"signal_values\(\) at t = 0 s returned 1 values for 2 signal_names \(numbers\)",
}


@pytest.mark.parametrize("cls", list(CONTROLLER_FAULTS))
def test_run_reports_a_failing_controller_in_one_line(box, cls):
    proc = box.run("run", "--controller", f"test_runner:{cls}", "--duration", "0.5")
    one_error_line(
        proc, rf"scenario run did not complete: controller 'test_runner:{cls}': {CONTROLLER_FAULTS[cls]}$", 1
    )


def test_verify_and_campaign_report_failing_controllers_as_errored(box):
    entries = [(cls, MASS_OK, f"test_runner:{cls}") for cls in CONTROLLER_FAULTS]
    requirements = box.write("r.toml", REQUIREMENT.format(formula="always (h >= -1)"))  # signals any controller has
    proc = box.run("verify", "--scenarios", box.write("set.toml", _set(*entries)), "--requirements", requirements,
                   "--jobs", "1", "--out", "out", "--no-plots", "--no-rrd", outputs=("out",))  # fmt: skip
    assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
    for s in _results(box.root / "out")["scenarios"]:
        assert s["error"].startswith(f"controller 'test_runner:{s['id']}': ") and set(s["cells"].values()) == {"ERR"}
    spec = box.write("c.toml", SPEC.format(samples=2, base='controller = { name = "test_runner:RaisesAtThree" }'))
    for executor in (["--serial"], ["--jobs", "1"]):
        out = f"camp{len(executor)}"
        proc = box.run("campaign", spec, *executor, "--requirements", requirements, "--out", out, "--no-plots",
                       outputs=(out,))  # fmt: skip
        assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
        records = [json.loads(line) for line in (box.root / out / "results.jsonl").read_text().splitlines()]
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


def test_a_second_run_into_a_held_folder_stops_and_sigkill_releases_it(box, fault_fmu):
    hang = box.write("hang.toml", _set(("hang", MASS_HANG, "indi")))
    holder_tmp = box.root.parent / "holder-tmp"  # what a SIGKILLed run leaves behind stays out of the sandbox
    holder_tmp.mkdir()
    holder = box.start("verify", "--scenarios", hang, "--plant", fault_fmu, "--timeout", "100", "--out", "out",
                       env={"TMPDIR": str(holder_tmp)})  # fmt: skip
    try:
        _wait_for(_holder(box.root / "out"), holder, "lock")
        second = box.run("verify", "--scenarios", hang, "--plant", fault_fmu, "--out", "out", outputs=("out",))
        held = rf"out: in use by another slopeland run \(pid {holder.pid}, 'slopeland verify --scenarios .*hang\.toml "
        one_error_line(second, held + r".*--out out', started .*\); wait for it to finish")
    finally:
        os.killpg(holder.pid, signal.SIGKILL)  # the holder and its workers, as kill -9 or the OOM killer would
        holder.communicate()
    fine = box.write("fine.toml", _set(("fine", MASS_OK, "indi")))
    third = box.run("verify", "--scenarios", fine, "--plant", fault_fmu, "--out", "out", "--no-plots", "--no-rrd",
                    outputs=("out",))  # fmt: skip
    assert third.returncode in (0, 1) and TRACEBACK not in third.stderr, third.stderr
    assert [s["id"] for s in _results(box.root / "out")["scenarios"]] == ["fine"]


def test_a_campaign_into_a_folder_another_run_holds_stops_before_touching_it(box):
    from slopeland.verification.outdir import owned_folder

    spec = box.write("c.toml", SPEC.format(samples=2, base=""))
    with owned_folder(box.root / "out", command="slopeland campaign c.toml --resume"):
        before = (box.root / "out" / ".slopeland.lock").read_text()
        proc = box.run("campaign", spec, "--out", "out", "--resume", outputs=("out",))
        one_error_line(proc, rf"out: in use by another slopeland run \(pid {os.getpid()}, 'slopeland campaign c\.toml")
        assert sorted(p.name for p in (box.root / "out").iterdir()) == [".slopeland.lock"]
        assert (box.root / "out" / ".slopeland.lock").read_text() == before


# ------------------------------------------------------------------------------------------------ campaign store
class KilledOnce(IndiController):
    """INDI, except that the first landing started while $KILL_MARK does not exist SIGKILLs its own process (what
    the out-of-memory killer does to a worker) after creating the mark."""

    def reset(self, t0_s, measurements):
        mark = Path(os.environ["KILL_MARK"])
        if not mark.exists():
            mark.write_text("killed")
            os.kill(os.getpid(), signal.SIGKILL)
        super().reset(t0_s, measurements)


def test_resume_retries_a_worker_killed_from_outside_and_keeps_crashes_unless_asked(box, fault_fmu):
    grid = f'[[dispersion]]\nfield = "plant.m"\nkind = "grid"\nvalues = [{MASS_OK}, {MASS_SEGFAULT}]\n'
    spec = box.write("c.toml", SPEC.format(samples=1, base='controller = { name = "test_hostile:KilledOnce" }') + grid)
    env = {"KILL_MARK": str(box.root / "out" / "killed.mark")}

    def campaign(*flags: str) -> subprocess.CompletedProcess:
        proc = box.run("campaign", spec, "--plant", fault_fmu, "--jobs", "1", "--out", "out", "--no-plots", *flags,
                       env=env, outputs=("out",))  # fmt: skip
        assert proc.returncode == 1 and TRACEBACK not in proc.stderr, proc.stderr
        return proc

    def records() -> dict[int, dict]:
        return {r["index"]: r for r in map(json.loads, (box.root / "out" / "results.jsonl").read_text().splitlines())}

    campaign()  # scenario 0's worker is SIGKILLed (KilledOnce), scenario 1's plant segfaults
    first = records()
    assert first[0]["retry"] is True and first[0]["error"].startswith("worker killed from outside (signal 9, SIGKILL")
    assert first[1]["error"] == "worker crashed (signal 11, SIGSEGV)" and "retry" not in first[1]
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


def test_resume_reports_duplicated_indices_and_keeps_one(box):
    spec = box.write("c.toml", SPEC.format(samples=3, base=""))
    assert box.run("campaign", spec, "--serial", "--out", "out", "--no-plots", outputs=("out",)).returncode in (0, 1)
    results = box.root / "out" / "results.jsonl"
    lines = results.read_text().splitlines()
    results.write_text("\n".join([*lines, lines[0], lines[2], lines[0]]) + "\n")  # what two concurrent resumes left
    proc = box.run("campaign", spec, "--serial", "--out", "out", "--resume", "--no-plots", outputs=("out",))
    assert (
        "note: " in proc.stderr and "2 indices appeared more than once (0, 2); kept one record of each" in proc.stderr
    )
    assert "3 already done, 0 to run" in proc.stdout
    assert results.read_text().splitlines() == lines
    assert json.loads((box.root / "out" / "summary.json").read_text())["scenarios"] == 3


# ------------------------------------------------------------------------------------------------ interrupts
def _interrupt_when(proc: subprocess.Popen, ready: Callable[[], bool], signum: int) -> tuple[str, str]:
    _wait_for(ready, proc, "progress")
    os.killpg(proc.pid, signum)  # like Ctrl-C (SIGINT) in a terminal: the whole process group
    return proc.communicate(timeout=60)


def test_sigint_during_verify_writes_the_partial_reports_and_exits_130(box, fault_fmu):
    entries = [(f"ok{i}", MASS_OK, "indi") for i in range(3)] + [("hang", MASS_HANG, "indi"), ("never", MASS_OK, "pid")]
    scenarios = box.write("set.toml", _set(*entries))
    before = _listing(box.root)
    proc = box.start("verify", "--scenarios", scenarios, "--plant", fault_fmu, "--jobs", "1", "--timeout", "100",
                     "--out", "out", "--no-plots")  # fmt: skip
    traces = box.root / "out" / "traces"

    def three_done() -> bool:  # a trace is written just before its result travels: give the result a moment
        return traces.is_dir() and len(list(traces.iterdir())) >= 3 and time.sleep(1.0) is None

    stdout, stderr = _interrupt_when(proc, three_done, signal.SIGINT)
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


def test_sigterm_during_a_campaign_writes_a_partial_summary_and_resume_completes_it(box):
    spec = box.write("c.toml", SPEC.format(samples=40, base=""))
    before = _listing(box.root)
    proc = box.start("campaign", spec, "--jobs", "1", "--out", "out", "--no-plots")
    results = box.root / "out" / "results.jsonl"
    stdout, stderr = _interrupt_when(proc, lambda: results.is_file() and results.read_bytes().count(b"\n") >= 3,
                                     signal.SIGTERM)  # fmt: skip
    assert proc.returncode == 143 and TRACEBACK not in stderr, stderr
    summary = json.loads((box.root / "out" / "summary.json").read_text())
    done = summary["scenarios"]
    assert summary["partial"] is True and 3 <= done < 40 and summary["resimulated"] == []
    assert (
        summary["partial_reason"] == f"interrupted by SIGTERM with {done} of 40 scenarios done; continue with --resume"
    )
    assert json.loads((box.root / "out" / "results.json").read_text())["partial"] is True
    assert "PARTIAL" in (box.root / "out" / "campaign.html").read_text() and "PARTIAL: " in stdout
    box.assert_contained(before, ("out",))
    resumed = box.run("campaign", spec, "--jobs", "2", "--out", "out", "--resume", "--no-plots", outputs=("out",))
    assert resumed.returncode in (0, 1), resumed.stderr
    summary = json.loads((box.root / "out" / "summary.json").read_text())
    assert summary["partial"] is False and summary["scenarios"] == 40
    assert sorted(json.loads(line)["index"] for line in results.read_text().splitlines()) == list(range(40))

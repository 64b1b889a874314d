"""``slopeland run`` and ``slopeland fmu check`` as a user runs them: output, files, bad input.

Bad input of every kind must give exactly one line on stderr, exit code 2 and no traceback. The commands run in
this process (the ``slopeland`` fixture of conftest.py: exit code and output as a terminal sees them); the console
script itself starts in a subprocess once (``test_run_help_starts_without_the_heavy_libraries``).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import fmpy
import pytest
from altplant import MAPPING, build_altplant, model_exchange_only, other_platform

from slopeland.fmus.build import ensure_fmu
from slopeland.fmus.variables import PARAMETER_DEFAULTS
from slopeland.verification.cosim.conformance import ROW_NAMES
from slopeland.verification.cosim.mapping import CONTRACT_NAMES
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario
from slopeland.verification.cosim.trace import Trace

TESTS_DIR = Path(__file__).resolve().parent
_SCRIPT = Path(sys.executable).parent / "slopeland"
COMMAND = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "slopeland.verification.cli"]
REQUIRED_KEYS = {"end_reason", "touchdown", "t_touchdown", "vz_touchdown", "vy_touchdown", "phi_touchdown_deg",
                 "alpha_deg", "y_drift", "rmse_div", "rmse_y2", "steps", "wall_s"}  # fmt: skip


def strict_json(text: str) -> dict:
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c} in output"))


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """The built-in FMUs, the alt plant, and broken FMUs made from them."""
    d = tmp_path_factory.mktemp("fmus")
    fmi2 = ensure_fmu(2)
    good = fmi2.read_bytes()
    (d / "text.fmu").write_text("this is not a zip archive\n")
    (d / "truncated.fmu").write_bytes(good[: len(good) // 2])
    with zipfile.ZipFile(d / "badxml.fmu", "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription fmiVersion='2.0' <<")
    with zipfile.ZipFile(fmi2) as zin, zipfile.ZipFile(d / "badbinary.fmu", "w") as zout:
        for info in zin.infolist():
            data = b"\x7fELF garbage" if info.filename.endswith(".so") else zin.read(info.filename)
            zout.writestr(info.filename, data)
    with zipfile.ZipFile(d / "nomd.fmu", "w") as z:
        z.writestr("binaries/linux64/x.so", b"")
    return {
        "fmi3": ensure_fmu(3),
        "fmi2": fmi2,
        "alt": build_altplant(d / "alt"),
        "text": d / "text.fmu",
        "truncated": d / "truncated.fmu",
        "badxml": d / "badxml.fmu",
        "badbinary": d / "badbinary.fmu",
        "nomd": d / "nomd.fmu",
        "me": model_exchange_only(fmi2, d / "me.fmu"),
        "darwin": other_platform(fmi2, d / "darwin.fmu"),
        "darwin3": other_platform(ensure_fmu(3), d / "darwin3.fmu", "x86_64-windows"),
    }


def bad_map(tmp_path: Path) -> Path:
    text = MAPPING.read_text().replace('Z = "pos_z"', 'Z = "altitude"').replace('u2 = "torque_Nm"', 'u2 = "vel_y"')
    path = tmp_path / "bad_map.toml"
    path.write_text(text)
    return path


# (id, argv builder, regex the one error line must match)
BAD_INPUTS = [
    ("non-zip", lambda f, t: ["run", "--plant", f["text"]], r"text\.fmu: not an FMU \(not a zip archive\)"),
    ("truncated-zip", lambda f, t: ["run", "--plant", f["truncated"]], r"truncated\.fmu: not an FMU"),
    ("bad-xml", lambda f, t: ["run", "--plant", f["badxml"]], r"badxml\.fmu: unreadable modelDescription\.xml"),
    ("no-md", lambda f, t: ["run", "--plant", f["nomd"]], r"nomd\.fmu: not an FMU \(no modelDescription\.xml\)"),
    ("bad-binary", lambda f, t: ["run", "--plant", f["badbinary"]], r"badbinary\.fmu: cannot load/instantiate"),
    ("missing-fmu", lambda f, t: ["run", "--plant", t / "nope.fmu"], r"nope\.fmu: FMU file not found"),
    ("me-only", lambda f, t: ["run", "--plant", f["me"]], r"me\.fmu: model exchange only; .*co-simulation"),
    ("me-only-check", lambda f, t: ["fmu", "check", f["me"]], r"me\.fmu: model exchange only"),
    ("other-platform", lambda f, t: ["run", "--plant", f["darwin"]],
     r"darwin\.fmu: no binary for this platform \(binaries/linux64/Lander2D\.so\); it has: darwin64"),
    ("other-platform-fmi3", lambda f, t: ["fmu", "check", f["darwin3"]],
     r"darwin3\.fmu: no binary for this platform \(binaries/x86_64-linux/Lander2D\.so\); it has: x86_64-windows"),
    ("no-map", lambda f, t: ["run", "--plant", f["alt"]], r"required contract variables not mapped: u1, u2, Y"),
    ("missing-map", lambda f, t: ["run", "--plant", f["alt"], "--map", t / "none.toml"],
     r"none\.toml: mapping file not found"),
    ("h0-zero", lambda f, t: ["run", "--h0", "0"], r"command line: h0_m: must be in \(0, inf\) \(got 0\)"),
    ("h0-negative", lambda f, t: ["run", "--h0", "-2"], r"h0_m: must be in \(0, inf\) \(got -2\)"),
    ("m-zero-toml", lambda f, t: ["run", write(t, "[plant]\nm = 0\n")], r"sc\.toml: plant\.m: must be in \(0, inf\)"),
    ("slope-89", lambda f, t: ["run", "--slope", "89"], r"slope_deg: must be in \(-89, 89\) \(got 89\)"),
    ("slope-minus-90", lambda f, t: ["run", "--slope", "-90"], r"slope_deg: must be in \(-89, 89\) \(got -90\)"),
    ("step-zero", lambda f, t: ["run", "--step", "0"], r"step_s: must be in \(0, inf\) \(got 0\)"),
    ("setpoint-positive", lambda f, t: ["run", "--setpoint", "0.2"], r"setpoint_per_s: must be in \(-inf, 0\)"),
    ("unknown-controller", lambda f, t: ["run", "--controller", "lqr"], r"unknown controller 'lqr' \(known: indi, pid"),
    ("unknown-module", lambda f, t: ["run", "--controller", "no_such_mod:X"], r"cannot import module 'no_such_mod'"),
    ("unknown-key", lambda f, t: ["run", write(t, "slope = 20\n")], r"sc\.toml: slope: unknown key \(allowed:"),
    ("unknown-ctrl-key", lambda f, t: ["run", write(t, '[controller]\nname = "indi"\nkp = 1\n')],
     r"controller: unknown key 'kp' \(allowed: "),
    ("toml-syntax", lambda f, t: ["run", write(t, "slope_deg = [\n")], r"sc\.toml: TOML syntax error"),
    ("missing-scenario", lambda f, t: ["run", t / "absent.toml"], r"absent\.toml: file not found"),
    ("unreachable-param", lambda f, t: ["run", write(t, "[plant]\ntau_u2 = 0.1\n"), "--plant", f["alt"],
                                        "--map", MAPPING], r"cannot take plant\.tau_u2 \(needs tau_u2\)"),
]  # fmt: skip


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sc.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("argv", "match"), [b[1:] for b in BAD_INPUTS], ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_is_one_line_exit_2_no_traceback(slopeland, fmus, tmp_path, argv, match):
    words = argv(fmus, tmp_path)
    proc = slopeland(*words)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    # `fmu check` prints its contract table (without the problems: they are the error) before the error line
    assert proc.stdout == "" or (words[:2] == ["fmu", "check"] and "contract satisfied" not in proc.stdout)
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("slopeland: error: ")
    assert re.search(match, lines[0]), lines[0]


@pytest.mark.parametrize("command", ["run", "fmu check"])
def test_a_mapping_with_two_problems_is_one_line_each_printed_once(fmus, tmp_path, capsys, command):
    from slopeland.verification.cli import main

    words = ["run", "--plant", str(fmus["alt"])] if command == "run" else ["fmu", "check", str(fmus["alt"])]
    assert main([*words, "--map", str(bad_map(tmp_path))]) == 2
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert re.fullmatch(r"slopeland: error: .*AltLander\.fmu: (does not fit the plant contract with mapping|not usable "
                        r"as a plant).*: 2 problems", lines[0]), lines[0]  # fmt: skip
    assert lines[1:] == ["  - u2 -> 'vel_y' has causality output, needs input",
                         "  - Z -> 'altitude' is not a variable of the FMU (slopeland fmu check lists the FMU's "
                         "variables)"]  # fmt: skip
    assert "altitude" not in out  # each problem once: in the error, not in the table too


def test_run_json_flags_and_saved_files(slopeland, fmus, tmp_path):
    out = tmp_path / "out"
    proc = slopeland("run", "--controller", "indi", "--setpoint", "-0.2", "--slope", "20", "--plant", fmus["fmi2"],
                     "--out", out, "--json")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.strip().splitlines()) == 1
    m = strict_json(proc.stdout)
    assert set(m) >= REQUIRED_KEYS
    assert m["end_reason"] == "touchdown" and m["touchdown"] is True and m["alpha_deg"] == pytest.approx(20.0)
    # the same landing in this process (FMI 3 plant) agrees: the flags reached the scenario
    ref = run_scenario(validate_scenario({"slope_deg": 20, "setpoint_per_s": -0.2}), get_plant(fmus["fmi3"]))
    for key in REQUIRED_KEYS - {"wall_s"}:
        assert m[key] == ref.metrics[key], key
    run_keys = {"plant", "plant_warnings", "plant_parameters_flown"}  # --json adds what flew beside the metrics
    assert strict_json((out / "metrics.json").read_text()) == {k: v for k, v in m.items() if k not in run_keys}
    assert m["plant"] == {"fmu": str(fmus["fmi2"]), "map": None, "fmi_version": 2, "model_identifier": "Lander2D"}
    assert m["plant_warnings"] == [] and m["plant_parameters_flown"]["alpha"]["source"] == "scenario"
    trace = Trace.from_parquet(out / "trace.parquet")
    assert len(trace) == m["steps"] + 1 and trace.metrics["t_touchdown"] == m["t_touchdown"]
    header = (out / "trace.csv").read_text().splitlines()[0].split(",")
    assert header == list(trace.columns)


def test_run_json_time_limit_has_nulls(slopeland, fmus):
    proc = slopeland("run", "--json", "--duration", "0.3", "--plant", fmus["fmi3"])
    assert proc.returncode == 0, proc.stderr
    m = strict_json(proc.stdout)
    assert m["end_reason"] == "time_limit" and m["steps"] == 30
    for key in ("t_touchdown", "vz_touchdown", "vy_touchdown", "phi_touchdown_deg", "y_drift", "rmse_div",
                "rmse_y2"):  # fmt: skip
        assert m[key] is None, key


def test_scenario_file_with_flag_overrides(slopeland, fmus, tmp_path):
    path = tmp_path / "case.toml"
    path.write_text('slope_deg = 30\nduration_s = 0.5\n[controller]\nname = "pid"\n')
    proc = slopeland("run", path, "--slope", "10", "--json", "--plant", fmus["fmi3"])
    assert proc.returncode == 0, proc.stderr
    m = strict_json(proc.stdout)
    assert m["alpha_deg"] == pytest.approx(10.0) and m["steps"] == 50


def test_run_with_a_user_controller_class(slopeland, fmus):
    proc = slopeland("run", "--controller", "test_runner:MaxRoll", "--json", "--plant", fmus["fmi3"])
    assert proc.returncode == 0, proc.stderr
    assert strict_json(proc.stdout)["end_reason"] == "envelope"


def test_run_alt_plant_through_its_mapping(slopeland, fmus):
    args = ["run", "--json", "--slope", "20", "--setpoint", "-0.2"]
    alt = strict_json(slopeland(*args, "--plant", fmus["alt"], "--map", MAPPING).stdout)
    ref = strict_json(slopeland(*args, "--plant", fmus["fmi3"]).stdout)
    assert alt["end_reason"] == ref["end_reason"] == "touchdown"
    assert abs(alt["vz_touchdown"] - ref["vz_touchdown"]) < 1e-3
    assert abs(alt["vy_touchdown"] - ref["vy_touchdown"]) < 1e-3


def test_human_summary(slopeland, fmus):
    proc = slopeland("run", "--slope", "10", "--plant", fmus["fmi3"])
    assert proc.returncode == 0, proc.stderr
    assert "end: touchdown" in proc.stdout and "scenario run: controller indi" in proc.stdout


def test_fmu_check_prints_the_binding(slopeland, fmus):
    proc = slopeland("fmu", "check", fmus["alt"], "--map", MAPPING)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].endswith("FMI 2.0 co-simulation, model AltLander")
    md = fmpy.read_model_description(str(fmus["alt"]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with open(MAPPING, "rb") as f:
        mapping = tomllib.load(f)
    rows = {x.split()[0]: x for x in lines[1 : 1 + len(CONTRACT_NAMES)]}
    assert sorted(rows) == sorted(CONTRACT_NAMES) and lines[-1] == "contract satisfied"
    for contract, entry in mapping.items():
        name = entry if isinstance(entry, str) else entry["name"]
        arrow = "->" if contract in ("u1", "u2") else "<->" if contract in PARAMETER_DEFAULTS else "<-"
        assert f" {arrow} {name} [vr {vr[name]}]" in rows[contract]
        read, written = "read: contract = FMU x 0.0174533 + 0", "set: FMU = contract x 57.2958 + 0"
        assert (read in rows[contract]) == isinstance(entry, dict)
        assert (written in rows[contract]) == (isinstance(entry, dict) and arrow == "<->")
        assert f"unit {md_units(md)[name]}" in rows[contract] and "automatic" not in rows[contract]
    unbound = [n for n in CONTRACT_NAMES if n not in mapping]
    assert all("not bound: " in rows[n] for n in unbound)
    assert "computed from the states" in rows["div_L"] and "touchdown detected" in rows["contact"]
    assert "scenario keys plant.tau_u1 will be refused" in rows["tau_u1"]


def test_fmu_check_builtin_binds_every_contract_name_to_itself(slopeland, fmus):
    proc = slopeland("fmu", "check", fmus["fmi3"])
    assert proc.returncode == 0, proc.stderr
    md = fmpy.read_model_description(str(fmus["fmi3"]))
    names = [v.name for v in md.modelVariables if v.causality in ("input", "parameter", "output")]
    body = proc.stdout.splitlines()[1 : 1 + len(CONTRACT_NAMES)]
    assert sorted(x.split()[0] for x in body) == sorted(names) == sorted(CONTRACT_NAMES)
    assert all(re.search(rf" (->|<-|<->) {x.split()[0]} \[vr ", x) and x.endswith(", automatic") for x in body)
    lines = proc.stdout.splitlines()
    start = next(i for i, x in enumerate(lines) if x.startswith("conformance manoeuvres"))
    rows = [x.split() for x in lines[start + 1 :] if x.startswith("  ") and x.split()[0] in ROW_NAMES]
    assert [r[:2] for r in rows] == [[name, "pass"] for name in ROW_NAMES]  # every conformance row passes
    assert proc.stdout.splitlines()[-1] == "contract satisfied"


def md_units(md) -> dict[str, str]:
    """Variable name -> declared unit (independent of slopeland's own reading)."""
    return {v.name: v.unit or (v.declaredType.unit if v.declaredType else None) for v in md.modelVariables}


HEAVY = ("numpy", "scipy", "matplotlib", "fmpy", "rerun", "pyarrow", "dask", "distributed", "control", "pebble")
"""Libraries a command imports only where it uses them: ``run --help`` needs none of them (start-up)."""


def test_run_help_starts_without_the_heavy_libraries():
    """The console script in its own process: ``--help`` exits 0 with the usage, having imported none of
    :data:`HEAVY` (Python's own import log, ``-X importtime``; not a wall-clock limit)."""
    env = {**os.environ, "PYTHONPROFILEIMPORTTIME": "1"}
    proc = subprocess.run([*COMMAND, "run", "--help"], capture_output=True, text=True, env=env, timeout=60, check=False)
    assert proc.returncode == 0 and "--controller" in proc.stdout, proc.stderr
    imported = {line.rsplit("|", 1)[1].strip().split(".")[0] for line in proc.stderr.splitlines()
                if line.startswith("import time:") and "|" in line}  # fmt: skip
    assert "slopeland" in imported and "argparse" in imported  # the log is read
    assert sorted(imported & set(HEAVY)) == []


MINE = """
[MINE-001]
title = "Lands within 30 s"
text = "Touch down within 30 s."
rationale = "A user's own requirement beside the built-in set."
severity = "must"
applies_to = ["all"]
unit = "s"
metric = "t_touchdown"
op = "<="
threshold = 30.0

[MINE-002]
title = "Impossible"
text = "Touch down within 1 ms."
rationale = "Fails on every landing."
severity = "must"
applies_to = ["sloped"]
unit = "s"
metric = "t_touchdown"
op = "<="
threshold = 0.001
"""


def _verdict_rows(stdout: str) -> dict[str, list[str]]:
    return {line.split()[0]: line.split("|")[1].split() for line in stdout.splitlines()
            if "|" in line and not line.startswith("requirement")}  # fmt: skip


def test_run_check_exits_with_the_verdict_of_the_must_requirements(slopeland, fmus, tmp_path):
    from slopeland.verification.monitors.requirements import default_requirements_path

    mine = tmp_path / "mine.toml"
    mine.write_text(MINE)
    proc = slopeland("run", "--h0", "4", "--check", "--requirements", "builtin", "--requirements", mine)
    rows = _verdict_rows(proc.stdout)
    specs = tomllib.loads(MINE)
    for builtin in default_requirements_path().glob("*.toml"):  # builtin = every file of the folder
        specs |= tomllib.loads(builtin.read_text())
    assert set(rows) == set(specs) and rows["MINE-002"] == ["n/a"]  # MINE-002 applies to "sloped" scenarios only
    must_failed = [rid for rid, cells in rows.items() if cells[0] == "FAIL" and specs[rid]["severity"] == "must"]
    assert proc.returncode == (1 if must_failed else 0), proc.stdout + proc.stderr
    assert rows["MINE-001"][0] == "PASS"


def test_run_check_logs_the_verdicts_into_the_recording(slopeland, fmus, tmp_path):
    import rerun as rr

    mine = tmp_path / "mine.toml"
    mine.write_text(MINE)
    rrd = tmp_path / "run.rrd"
    scenario = tmp_path / "slope.toml"
    scenario.write_text('id = "slope"\nslope_deg = 20.0\nh0_m = 4.0\ntags = ["sloped"]\n')
    proc = slopeland("run", scenario, "--check", "--requirements", mine, "--rrd", rrd)
    assert proc.returncode == 1, proc.stdout + proc.stderr  # MINE-002 (must) cannot hold
    assert _verdict_rows(proc.stdout)["MINE-002"][0] == "FAIL"
    chunks = rr.chunk.RrdReader(rrd).stream().filter(content="/events/verdicts").to_chunks()
    texts = sorted(t[0] for c in chunks for t in c.to_record_batch().column("TextLog:text").to_pylist())
    assert len(texts) == 2 and texts[0].startswith("FAIL MINE-002 (must)") and texts[1].startswith("PASS MINE-001")

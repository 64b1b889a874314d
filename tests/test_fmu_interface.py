"""FMI interface of the Lander2D FMUs: contract tables, validation, shipped sources and build, parameter and
input checks, instances, reset and FMU state."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu_support import (
    FMI_VERSIONS,
    PARAMETERS,
    REAL_OUTPUTS,
    ExtractedFMU,
    extracted,
    fmi_id,
    open_lander,
    parameters,
)

from slopeland.fmus import build
from slopeland.fmus.variables import PARAMETER_DEFAULTS, VARIABLES

HEADER = Path(build.SOURCE_DIR) / "lander2d.h"
DEG = math.pi / 180.0
FMI_ERROR = 3


@pytest.fixture(params=FMI_VERSIONS, ids=fmi_id)
def version(request) -> int:
    return request.param


def free_fall_matches_closed_form(fmu: ExtractedFMU) -> None:
    """A short free fall through ``fmu``: Z(t) = Z0 - g t^2 / 2 (exact for RK4)."""
    p = parameters(Z0=7.0, g=9.81)
    with open_lander(fmu.version, fmu=fmu) as lander:
        lander.initialize(p)
        lander.step(0.01, 50)
        assert lander["Z"] == pytest.approx(7.0 - 0.5 * 9.81 * 0.5**2, abs=1e-12)


# ---- contract tables ----------------------------------------------------------------------------------------


def header_value_references() -> dict[str, int]:
    """``VR_NAME = N`` of the C enum, keyed by contract name (matched case-insensitively; time is FMI 3 only)."""
    by_lower = {v.name.lower(): v.name for v in VARIABLES} | {"time": "time"}
    assert len(by_lower) == len(VARIABLES) + 1, "contract names must differ in more than case"
    enum = re.search(r"typedef enum \{(.*?)\} ValueReference;", HEADER.read_text(), re.S).group(1)
    return {by_lower[name.lower()]: int(vr) for name, vr in re.findall(r"\bVR_(\w+)\s*=\s*(\d+)", enum)}


def test_value_references_agree_between_header_table_and_model_descriptions(version):
    header = header_value_references()
    table = {v.name: v.value_reference for v in VARIABLES}
    described = {v.name: v.valueReference for v in extracted(version).model_description.modelVariables}
    assert header == table | {"time": 0}
    assert described == (table | {"time": 0} if version == 3 else table)


def test_model_description_start_values_are_the_c_defaults(version):
    md = extracted(version).model_description
    with_start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert with_start == PARAMETER_DEFAULTS | dict.fromkeys(("u1", "u2", "F_dist_Y", "F_dist_Z", "M_dist"), 0.0)
    with open_lander(version) as lander:
        lander.enter_initialization()
        reported = dict(zip(with_start, lander.get(*with_start), strict=True))
    assert reported == with_start


def test_model_description_causalities_units_and_types_follow_the_table(version):
    md = extracted(version).model_description
    described = {v.name: (v.causality, v.unit, v.type == "Boolean") for v in md.modelVariables if v.name != "time"}
    assert described == {v.name: (v.causality, v.unit or None, v.boolean) for v in VARIABLES}


# ---- the FMU files ------------------------------------------------------------------------------------------


def test_fmpy_validation_reports_no_problems(version):
    assert validate_fmu(str(build.ensure_fmu(version))) == []


def declared_sources(md) -> set[str]:
    """The C files the model description (FMI 2 SourceFiles) or buildDescription.xml (FMI 3) lists."""
    return {f for config in md.buildConfigurations for s in config.sourceFileSets for f in s.sourceFiles}


def test_fmu_ships_complete_sources(version):
    path = build.ensure_fmu(version)
    with zipfile.ZipFile(path) as z:
        shipped = {n.removeprefix("sources/"): z.read(n).decode() for n in z.namelist() if n.startswith("sources/")}
        binaries = [n for n in z.namelist() if n.startswith("binaries/")]
    declared = declared_sources(fmpy.read_model_description(str(path)))
    assert declared == {"lander2d.c", f"fmi{version}_glue.c"}
    assert {n for n in shipped if n.endswith(".c")} == declared
    for name, text in shipped.items():  # the standard's own headers (fmi3Functions.h, ...) come from the importer
        includes = {i for i in re.findall(r'#include "([^"]+)"', text) if not re.fullmatch(r"fmi[23]\w*\.h", i)}
        missing = includes - set(shipped)
        assert not missing, f"{name} includes unshipped {missing}"
    assert ("buildDescription.xml" in shipped) == (version == 3)
    assert binaries == [f"binaries/{'x86_64-linux' if version == 3 else 'linux64'}/Lander2D.so"]


def compile_fmi2_sources(unzip_dir: Path) -> None:
    """Compile the sources the FMI 2 model description lists, as an importer without CMake would."""
    sources = unzip_dir / "sources"
    files = [str(sources / f) for f in declared_sources(fmpy.read_model_description(str(unzip_dir)))]
    out = unzip_dir / "binaries" / "linux64" / "Lander2D.so"
    out.parent.mkdir(parents=True)
    headers = Path(fmpy.__file__).parent / "c-code"
    cmd = ["gcc", "-std=c99", "-O2", "-fPIC", "-shared", f"-I{headers}", f"-I{sources}", *files, "-o", str(out)]
    subprocess.run([*cmd, "-lm"], check=True, capture_output=True)


def build_fmi3_with_fmpy(unzip_dir: Path) -> None:
    """FMPy's CMake build from sources/buildDescription.xml."""
    if shutil.which("cmake") is None:
        pytest.skip("cmake not installed")
    from fmpy.build import build_platform_binary

    build_platform_binary(unzip_dir)


@pytest.mark.skipif(sys.platform != "linux", reason="Linux binaries only")
def test_fmu_builds_and_runs_from_its_shipped_sources(version, tmp_path):
    unzip_dir = tmp_path / "fmu"
    with zipfile.ZipFile(build.ensure_fmu(version)) as z:
        z.extractall(unzip_dir, [n for n in z.namelist() if not n.startswith("binaries/")])
    (build_fmi3_with_fmpy if version == 3 else compile_fmi2_sources)(unzip_dir)
    free_fall_matches_closed_form(ExtractedFMU.from_dir(version, unzip_dir))


def run_cli(*args: str) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("slopeland")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "slopeland.verification.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def cli_build_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fmus")
    proc = run_cli("fmu", "build", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out


def test_cli_build_writes_both_fmus_with_stamps(cli_build_dir):
    for name in build.FMU_NAMES.values():
        assert zipfile.is_zipfile(cli_build_dir / name)
        assert (cli_build_dir / f"{name}.sha256").read_text().strip() == build.sources_hash()


def inodes(directory: Path) -> dict[str, int]:
    return {name: (directory / name).stat().st_ino for name in build.FMU_NAMES.values()}


def test_rebuild_is_skipped_when_sources_are_unchanged(cli_build_dir):
    before = inodes(cli_build_dir)
    build.build_fmus(cli_build_dir)
    assert inodes(cli_build_dir) == before


def test_forced_and_stale_builds_rebuild(cli_build_dir):
    before = inodes(cli_build_dir)
    build.build_fmus(cli_build_dir, force=True)
    forced = inodes(cli_build_dir)
    assert all(forced[n] != before[n] for n in forced)
    stamp = cli_build_dir / f"{build.FMU_NAMES[2]}.sha256"
    stamp.write_text("0" * 64 + "\n")
    build.build_fmus(cli_build_dir)
    rebuilt = inodes(cli_build_dir)
    assert rebuilt[build.FMU_NAMES[2]] != forced[build.FMU_NAMES[2]]
    assert rebuilt[build.FMU_NAMES[3]] == forced[build.FMU_NAMES[3]]
    assert stamp.read_text().strip() == build.sources_hash()


# ---- parameter and input checks -------------------------------------------------------------------------

BAD_PARAMETERS = {
    "m=0": ("m", 0.0),
    "m<0": ("m", -0.7),
    "m=nan": ("m", math.nan),
    "Ixx=0": ("Ixx", 0.0),
    "Ixx<0": ("Ixx", -0.01),
    "alpha=89deg": ("alpha", 89 * DEG),
    "alpha=-90deg": ("alpha", -90 * DEG),
    "alpha=nan": ("alpha", math.nan),
    "internal_step=0": ("internal_step", 0.0),
    "internal_step<0": ("internal_step", -1e-3),
    "internal_step=inf": ("internal_step", math.inf),
    "h_contact=0": ("h_contact", 0.0),
    "h_contact<0": ("h_contact", -0.1),
    "Z0=nan": ("Z0", math.nan),
    "vY0=inf": ("vY0", math.inf),
}


def first_parameter_named(message: str) -> str | None:
    """The first parameter name the message mentions as a word (units such as m, g are words too, so only
    the first counts: the messages lead with the offending parameter)."""
    words = re.findall(r"[A-Za-z_][A-Za-z0-9_]*", message)
    return next((w for w in words if w in PARAMETERS), None)


@pytest.mark.parametrize("case", BAD_PARAMETERS.values(), ids=BAD_PARAMETERS)
def test_bad_parameter_is_rejected_at_exit_initialization(version, case):
    name, value = case
    with open_lander(version) as lander:
        with pytest.raises(FMICallException, match="ExitInitializationMode") as raised:
            lander.initialize(parameters(**{name: value}))
        assert raised.value.status == FMI_ERROR
        errors = [text for status, text in lander.messages if status == FMI_ERROR]
    assert len(errors) == 1, lander.messages
    assert first_parameter_named(errors[0]) == name, errors[0]


@pytest.mark.parametrize("alpha_deg", [88.9, -88.9])
def test_steep_slope_just_inside_the_limit_is_accepted(version, alpha_deg):
    with open_lander(version) as lander:
        lander.initialize(parameters(alpha=alpha_deg * DEG, Z0=10.0))
        lander.step(0.01)
        assert lander.messages == []


@pytest.mark.parametrize("stage", ["initialization", "step"])
@pytest.mark.parametrize("name", ["u1", "u2"])
def test_nan_input_is_rejected_when_set(version, name, stage):
    with open_lander(version) as lander:
        if stage == "initialization":
            lander.enter_initialization()
        else:
            lander.initialize(parameters())
        with pytest.raises(FMICallException) as raised:
            lander.set(**{name: math.nan})
        assert raised.value.status == FMI_ERROR
        assert len(lander.messages) == 1 and re.search(rf"\b{name}\b", lander.messages[0][1])
        assert lander[name] == 0.0  # the rejected value was not stored


# ---- instances, reset, FMU state ---------------------------------------------------------------------------


def test_two_instances_are_independent(version):
    p_a, p_b = parameters(Z0=10.0, g=3.721), parameters(Z0=5.0, g=1.62, phi0=0.2)
    with open_lander(version, "a") as a, open_lander(version, "b") as b:
        a.initialize(p_a)
        b.initialize(p_b, u1=1.0)
        for _ in range(40):
            a.step(0.01)
            b.step(0.02)
        with pytest.raises(FMICallException):
            b.set(u1=math.nan)
        a.step(0.01, 10)
        assert a["Z"] == pytest.approx(10.0 - 0.5 * 3.721 * 0.5**2, abs=1e-12)
        assert b["phi"] == 0.2 and b.time == pytest.approx(0.8)
        assert a.messages == [] and len(b.messages) == 1


def recorded_run(lander, p: dict[str, float]) -> np.ndarray:
    lander.initialize(p, u1=3.0, u2=0.01)
    return lander.trajectory(0.05, 60, (*REAL_OUTPUTS, "t_contact"))


def test_reset_restores_defaults_and_reproduces_a_run(version):
    p = parameters(alpha=10 * DEG, phi0=0.05, Z0=2.0, tau_u1=0.1, g=9.81)
    with open_lander(version) as lander:
        first = recorded_run(lander, p)
        assert lander.contact
        lander.reset()
        lander.enter_initialization()
        assert dict(zip(PARAMETERS, lander.get(*PARAMETERS), strict=True)) == PARAMETER_DEFAULTS
        lander.reset()
        second = recorded_run(lander, p)
    np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize("serialized", [False, True], ids=["state", "serialized"])
def test_fmu_state_round_trip_rewinds_through_touchdown(version, serialized):
    p = parameters(Z0=1.0, vZ0=-0.5, tau_u1=0.1)
    with open_lander(version) as lander:
        lander.initialize(p, u1=0.5)
        lander.step(0.01, 10)
        t_saved, saved_outputs = lander.time, lander.outputs()
        state = lander.slave.getFMUState()
        if serialized:
            state = lander.slave.deserializeFMUState(lander.slave.serializeFMUState(state))
        ahead = lander.trajectory(0.01, 80, (*REAL_OUTPUTS, "t_contact"))
        assert lander.contact
        lander.slave.setFMUState(state)
        lander.time = t_saved
        assert not lander.contact
        np.testing.assert_array_equal(lander.outputs(), saved_outputs)
        again = lander.trajectory(0.01, 80, (*REAL_OUTPUTS, "t_contact"))
        lander.slave.freeFMUState(state)
    np.testing.assert_array_equal(again, ahead)

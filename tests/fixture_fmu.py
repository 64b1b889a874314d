"""Compile a test-fixture C plant (tests/fixtures/*) into an FMI 2.0 co-simulation FMU with gcc and FMPy's headers."""

from __future__ import annotations

import os
import subprocess
import zipfile
from collections.abc import Sequence
from pathlib import Path

import fmpy

from slopeland.fmus.build import platform_binary_dir

FIXTURES = Path(__file__).resolve().parent / "fixtures"
SHARED_SOURCES = (FIXTURES / "fmi2_unsupported.inc",)


def build_fixture_fmu(
    source: Path, model_description: Path, model_identifier: str, out_dir: Path, defines: Sequence[str] = ()
) -> Path:
    """Compile ``source`` (warnings are errors) and zip ``out_dir/<model_identifier>.fmu``; return its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    so_path = out_dir / f"{model_identifier}.so"
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    cmd = [os.environ.get("CC", "gcc"), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
           f"-I{headers}", f"-I{FIXTURES}", *defines, str(source), "-o", str(so_path), "-lm"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {source.name} failed:\n{proc.stderr}")
    fmu_path = out_dir / f"{model_identifier}.fmu"
    with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(model_description, "modelDescription.xml")
        z.write(so_path, f"binaries/{platform_binary_dir(2)}/{model_identifier}.so")
        for file in (source, *SHARED_SOURCES):
            z.write(file, f"sources/{file.name}")
    so_path.unlink()
    return fmu_path

"""Build the FaultLander test plant (tests/fixtures/faultplant) into an FMI 2.0 co-simulation FMU.

FaultLander has the plant contract's own names (binds without a mapping file) and injects a fault chosen by its
mass parameter ``m`` from t = 0.05 s on: fmi2Error (1 <= m < 2), SIGSEGV (2 <= m < 3), a hang (3 <= m < 4),
abort (m >= 4); below 1 kg it is an ordinary planar lander. See faultplant.c.
"""

from __future__ import annotations

import os
import platform
import subprocess
import zipfile
from pathlib import Path

import fmpy

FIXTURE_DIR = Path(__file__).resolve().parent / "fixtures" / "faultplant"
SOURCE = FIXTURE_DIR / "faultplant.c"
MODEL_DESCRIPTION = FIXTURE_DIR / "modelDescription.xml"
MODEL_IDENTIFIER = "FaultLander"

#: Plant mass [kg] selecting each behaviour of FaultLander.
MASS_OK, MASS_FMI_ERROR, MASS_SEGFAULT, MASS_HANG, MASS_ABORT = 0.7, 1.5, 2.5, 3.5, 4.5


def _fmi2_binary_dir() -> str:
    return {"x86_64": "linux64", "aarch64": "aarch64-linux"}.get(platform.machine(), platform.machine() + "-linux")


def build_faultplant(out_dir: Path) -> Path:
    """Compile faultplant.c with gcc against FMPy's FMI headers and zip ``out_dir/FaultLander.fmu``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    so_path = out_dir / f"{MODEL_IDENTIFIER}.so"
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    cmd = [os.environ.get("CC", "gcc"), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
           f"-I{headers}", str(SOURCE), "-o", str(so_path), "-lm"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {SOURCE.name} failed:\n{proc.stderr}")
    fmu_path = out_dir / f"{MODEL_IDENTIFIER}.fmu"
    with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(MODEL_DESCRIPTION, "modelDescription.xml")
        z.write(so_path, f"binaries/{_fmi2_binary_dir()}/{MODEL_IDENTIFIER}.so")
        z.write(SOURCE, "sources/faultplant.c")
    so_path.unlink()
    return fmu_path

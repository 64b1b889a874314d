"""Build the AltLander test plant (tests/fixtures/altplant) into an FMI 2.0 co-simulation FMU, and FMU doctoring.

AltLander is an independent implementation of the paper's planar lander with its own names, units (degrees) and
integrator, states only (no divergences, no contact); slopeland flies it through ``altplant_map.toml``.
The other helpers make broken FMUs from a good one for the bad-input tests (ME-only, another platform).
"""

from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy

FIXTURE_DIR = Path(__file__).resolve().parent / "fixtures" / "altplant"
SOURCE = FIXTURE_DIR / "altplant.c"
MODEL_DESCRIPTION = FIXTURE_DIR / "modelDescription.xml"
MAPPING = FIXTURE_DIR / "altplant_map.toml"
MODEL_IDENTIFIER = "AltLander"


def _fmi2_binary_dir() -> str:
    return {"x86_64": "linux64", "aarch64": "aarch64-linux"}.get(platform.machine(), platform.machine() + "-linux")


def build_altplant(out_dir: Path, nan_from_s: float | None = None) -> Path:
    """Compile altplant.c with gcc against FMPy's FMI headers and zip ``out_dir/AltLander.fmu``; return its path.

    ``nan_from_s``: build the fault-injection variant whose ``pos_z`` output is NaN from that time on.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    defines = [] if nan_from_s is None else [f"-DALT_NAN_FROM_S={nan_from_s!r}"]
    so_path = out_dir / f"{MODEL_IDENTIFIER}.so"
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    cmd = [os.environ.get("CC", "gcc"), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
           f"-I{headers}", *defines, str(SOURCE), "-o", str(so_path), "-lm"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {SOURCE.name} failed:\n{proc.stderr}")
    fmu_path = out_dir / f"{MODEL_IDENTIFIER}.fmu"
    with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(MODEL_DESCRIPTION, "modelDescription.xml")
        z.write(so_path, f"binaries/{_fmi2_binary_dir()}/{MODEL_IDENTIFIER}.so")
        z.write(SOURCE, "sources/altplant.c")
    so_path.unlink()
    return fmu_path


def _rewrite(src: Path, dst: Path, edit) -> Path:
    """Copy an FMU entry by entry; ``edit(name, data)`` returns (new name, new data) or None to drop the entry."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            result = edit(info.filename, zin.read(info.filename))
            if result is not None:
                zout.writestr(result[0], result[1])
    return dst


def model_exchange_only(src: Path, dst: Path) -> Path:
    """A copy of ``src`` whose model description declares ModelExchange instead of CoSimulation."""

    def edit(name: str, data: bytes):
        if name == "modelDescription.xml":
            text = data.decode()
            text = re.sub(r"<CoSimulation\b", "<ModelExchange", text)
            text = text.replace("</CoSimulation>", "</ModelExchange>")
            return name, text.encode()
        return name, data

    return _rewrite(src, dst, edit)


def other_platform(src: Path, dst: Path, platform_dir: str = "darwin64") -> Path:
    """A copy of ``src`` with its binaries moved to another platform's folder (and sources dropped)."""

    def edit(name: str, data: bytes):
        if name.startswith("sources/"):
            return None
        if name.startswith("binaries/"):
            parts = name.split("/")
            return "/".join([parts[0], platform_dir, *parts[2:]]), data
        return name, data

    return _rewrite(src, dst, edit)


def copy_fmu(src: Path, dst: Path) -> Path:
    shutil.copyfile(src, dst)
    return dst

"""Build the AltLander test plant (tests/fixtures/altplant) into an FMI 2.0 co-simulation FMU, and FMU doctoring.

AltLander is an independent implementation of the paper's planar lander with its own names, units (degrees) and
integrator, states only (no divergences, no contact); slopeland flies it through ``altplant_map.toml``.
The other helpers make broken FMUs from a good one for the bad-input tests (ME-only, another platform).
"""

from __future__ import annotations

import re
import shutil
import zipfile
from pathlib import Path

from fixture_fmu import build_fixture_fmu

FIXTURE_DIR = Path(__file__).resolve().parent / "fixtures" / "altplant"
SOURCE = FIXTURE_DIR / "altplant.c"
MODEL_DESCRIPTION = FIXTURE_DIR / "modelDescription.xml"
MAPPING = FIXTURE_DIR / "altplant_map.toml"
MODEL_IDENTIFIER = "AltLander"


def build_altplant(out_dir: Path, nan_from_s: float | None = None) -> Path:
    """Build ``out_dir/AltLander.fmu``; return its path.

    ``nan_from_s``: build the fault-injection variant whose ``pos_z`` output is NaN from that time on.
    """
    defines = [] if nan_from_s is None else [f"-DALT_NAN_FROM_S={nan_from_s!r}"]
    return build_fixture_fmu(SOURCE, MODEL_DESCRIPTION, MODEL_IDENTIFIER, out_dir, defines)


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

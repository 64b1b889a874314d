"""Build the AltLander test plant (tests/fixtures/altplant) into an FMI 2.0 or 3.0 co-simulation FMU, and FMU doctoring.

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
from hostile_inputs import copy_fmu

FIXTURE_DIR = Path(__file__).resolve().parent / "fixtures" / "altplant"
SOURCE = FIXTURE_DIR / "altplant.c"
MODEL_DESCRIPTION = FIXTURE_DIR / "modelDescription.xml"
MAPPING = FIXTURE_DIR / "altplant_map.toml"
MODEL_IDENTIFIER = "AltLander"


#: ``init_outputs`` modes of AltLander: outputs read during initialisation.
FROM_PARAMETERS, STALE_DEFAULTS, ZEROS = 0, 1, 2


def build_altplant(out_dir: Path, nan_from_s: float | None = None, *, init_outputs: int = FROM_PARAMETERS,
                   omit_do_step: bool = False, fmi_version: int = 2) -> Path:  # fmt: skip
    """Build ``out_dir/AltLander.fmu`` (FMI ``fmi_version``); return its path.

    ``nan_from_s``: the fault-injection variant whose ``pos_z`` output is NaN from that time on;
    ``init_outputs``: what its outputs read during initialisation (computed only on leaving it for
    STALE_DEFAULTS and ZEROS); ``omit_do_step``: a binary without fmi2DoStep (cannot be loaded).
    """
    defines = [] if nan_from_s is None else [f"-DALT_NAN_FROM_S={nan_from_s!r}"]
    defines += [f"-DALT_INIT_OUTPUTS={init_outputs}"] + (["-DALT_OMIT_DOSTEP"] if omit_do_step else [])
    return build_fixture_fmu(SOURCE, MODEL_DESCRIPTION, MODEL_IDENTIFIER, out_dir, defines, fmi_version)


def model_exchange_only(src: Path, dst: Path) -> Path:
    """A copy of ``src`` whose model description declares ModelExchange instead of CoSimulation."""

    def edit(name: str, data: bytes):
        if name == "modelDescription.xml":
            text = data.decode()
            text = re.sub(r"<CoSimulation\b", "<ModelExchange", text)
            text = text.replace("</CoSimulation>", "</ModelExchange>")
            return name, text.encode()
        return name, data

    return copy_fmu(src, dst, edit)


def other_platform(src: Path, dst: Path, platform_dir: str = "darwin64") -> Path:
    """A copy of ``src`` with its binaries moved to another platform's folder (and sources dropped)."""

    def edit(name: str, data: bytes):
        if name.startswith("sources/"):
            return None
        if name.startswith("binaries/"):
            parts = name.split("/")
            return "/".join([parts[0], platform_dir, *parts[2:]]), data
        return name, data

    return copy_fmu(src, dst, edit)


def with_model_description(src: Path, dst: Path, edit_text) -> Path:
    """A copy of ``src`` whose modelDescription.xml text is ``edit_text(text)``."""

    def edit(name: str, data: bytes):
        return (name, edit_text(data.decode()).encode()) if name == "modelDescription.xml" else (name, data)

    return copy_fmu(src, dst, edit)


def corrupt_binary(src: Path, dst: Path) -> Path:
    """A copy of ``src`` whose binary member's stored bytes are damaged (its CRC-32 no longer matches)."""
    shutil.copyfile(src, dst)
    with zipfile.ZipFile(dst) as z:
        info = next(i for i in z.infolist() if i.filename.startswith("binaries/"))
    with open(dst, "r+b") as f:
        f.seek(info.header_offset + 26)
        name_len, extra_len = (int.from_bytes(f.read(2), "little") for _ in range(2))
        data_at = info.header_offset + 30 + name_len + extra_len
        f.seek(data_at + info.compress_size // 2)
        chunk = f.read(16)
        f.seek(data_at + info.compress_size // 2)
        f.write(bytes(b ^ 0xFF for b in chunk))
    return dst


def wrong_elf_class(src: Path, dst: Path) -> Path:
    """A copy of ``src`` whose shared library claims to be 32-bit (ELF class byte flipped): dlopen refuses it."""

    def edit(name: str, data: bytes):
        if name.startswith("binaries/") and data[:4] == b"\x7fELF":
            return name, data[:4] + bytes([1 if data[4] == 2 else 2]) + data[5:]
        return name, data

    return copy_fmu(src, dst, edit)

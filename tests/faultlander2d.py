"""Build FaultLander2D (tests/fixtures/faultlander2d): the built-in Lander2D FMI 2.0 FMU whose fmi2DoStep injects
the fault its plant mass ``m`` selects (the codes of :mod:`faultplant`), so that faults strike inside batches:
the plant binds as the built-in one does (every contract output, contact values) and its landings fly in lockstep.

The plant's own sources are compiled unchanged; ``objcopy --redefine-sym`` renames their fmi2DoStep, which the
fixture's fault_step.c calls when no fault strikes. Built once per content into ``build/test-fmus/``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy
from fixture_fmu import CACHE

from slopeland.fmus import modeldescription
from slopeland.fmus.build import SOURCE_DIR, platform_binary_dir
from slopeland.fmus.variables import BY_NAME, MODEL_IDENTIFIER

WRAPPER = Path(__file__).resolve().parent / "fixtures" / "faultlander2d" / "fault_step.c"


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd[0]} failed:\n{proc.stderr}")


def build_faultlander2d(out_dir: Path) -> Path:
    """``out_dir/Lander2D.fmu`` (FMI 2.0) with the injected faults; its path."""
    sources = [SOURCE_DIR / name for name in modeldescription.C_SOURCES[2]]
    md = modeldescription.model_description_fmi2()
    key = hashlib.sha256(b"".join(p.read_bytes() for p in (*sources, WRAPPER)) + md.encode()).hexdigest()[:24]
    cached = CACHE / f"faultlander2d-{key}" / f"{MODEL_IDENTIFIER}.fmu"
    if not cached.is_file():
        cached.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cached.parent) as tmp:
            cc, headers = os.environ.get("CC", "gcc"), Path(fmpy.__file__).resolve().parent / "c-code"
            flags = ["-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", f"-I{headers}", f"-I{SOURCE_DIR}"]
            objects = []
            for source in sources:
                obj = Path(tmp) / f"{source.stem}.o"
                _run([cc, *flags, "-c", str(source), "-o", str(obj)])
                objects.append(str(obj))
            _run(["objcopy", "--redefine-sym", "fmi2DoStep=lander2d_fmi2DoStep", objects[-1]])
            wrapper = Path(tmp) / "fault_step.o"
            _run([cc, *flags, f"-DVR_MASS={BY_NAME['m'].value_reference}", "-c", str(WRAPPER), "-o", str(wrapper)])
            so = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
            _run([cc, "-shared", *objects, str(wrapper), "-o", str(so), "-lm"])
            fmu = Path(tmp) / "fmu.zip"
            with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", md)
                z.write(so, f"binaries/{platform_binary_dir(2)}/{MODEL_IDENTIFIER}.so")
            os.replace(fmu, cached)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{MODEL_IDENTIFIER}.fmu"
    shutil.copyfile(cached, path)
    return path

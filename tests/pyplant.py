"""Package PyLander (tests/fixtures/pyplant/pylander.py) into an FMI 2.0 co-simulation FMU with pythonfmu.

Built once per content of the source and the pythonfmu version into ``build/test-fmus/`` (as
:mod:`fixture_fmu` does for the C fixtures).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pythonfmu
from fixture_fmu import CACHE

SOURCE = Path(__file__).resolve().parent / "fixtures" / "pyplant" / "pylander.py"


def build_pyplant(out_dir: Path) -> Path:
    """``out_dir/PyLander.fmu``, built by ``pythonfmu build`` (the package must be installed: the test extra)."""
    key = hashlib.sha256(SOURCE.read_bytes() + pythonfmu.__version__.encode()).hexdigest()[:24]
    cached = CACHE / f"pythonfmu-{key}" / "PyLander.fmu"
    if not cached.is_file():
        cached.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cached.parent) as tmp:
            cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(SOURCE), "-d", tmp]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                raise RuntimeError(f"pythonfmu build failed:\n{proc.stdout}\n{proc.stderr}")
            os.replace(Path(tmp) / "PyLander.fmu", cached)
    out_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(cached, out_dir / "PyLander.fmu")
    return out_dir / "PyLander.fmu"

"""Build the Lander2D FMUs (FMI 3.0 and FMI 2.0 co-simulation) from the C sources shipped in this package.

Compiles with the system C compiler (``$CC``, else ``cc``) and the FMI headers FMPy ships; no network.
Built FMUs are cached in the build directory and rebuilt only when the sources change: each FMU has a stamp
file ``<name>.fmu.sha256`` holding the hash of every input of the build. Writes are atomic (temporary file +
rename) and serialised by a file lock, so parallel processes never see a half-written FMU.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import platform
import tempfile
from contextlib import contextmanager
from pathlib import Path

from slopeland.errors import FMUError

from .variables import MODEL_IDENTIFIER

PACKAGE_DIR = Path(__file__).resolve().parent
SOURCE_DIR = PACKAGE_DIR / "src"
SOURCE_FILES = ("lander2d.h", "glue.h", "lander2d.c", "fmi2_glue.c", "fmi3_glue.c")
HEADERS = ("lander2d.h", "glue.h")
FMU_NAMES = {3: "Lander2D.fmu", 2: "Lander2D_fmi2.fmu"}
#: Platform folder names FMPy loads on Linux, per FMI version.
_BINARY_DIRS = {
    "x86_64": {3: "x86_64-linux", 2: "linux64"},
    "aarch64": {3: "aarch64-linux", 2: "aarch64-linux"},
}


def default_build_dir() -> Path:
    """``$SLOPELAND_BUILD_DIR``, else ``build/fmus/`` in the source checkout, else a per-user cache folder."""
    env = os.environ.get("SLOPELAND_BUILD_DIR")
    if env:
        return Path(env)
    repo = PACKAGE_DIR.parent
    if (repo / "pyproject.toml").is_file() and (repo / "fmus").resolve() == PACKAGE_DIR:
        return repo / "build" / "fmus"
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "slopeland" / "fmus"


def _fmi_header_dir() -> Path:
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def compiler() -> str:
    """The C compiler builds use: ``$CC``, else ``cc``."""
    return os.environ.get("CC", "cc")


def sources_hash() -> str:
    """SHA-256 over everything that determines the built FMUs (C sources, description generators, compiler)."""
    digest = hashlib.sha256()
    for name in SOURCE_FILES:
        digest.update((SOURCE_DIR / name).read_bytes())
    for module in ("modeldescription.py", "variables.py", "build.py"):
        digest.update((PACKAGE_DIR / module).read_bytes())
    digest.update(compiler().encode())
    return digest.hexdigest()


def platform_binary_dir(fmi_version: int) -> str:
    """The ``binaries/`` folder FMPy loads an FMI ``fmi_version`` binary from on this machine (Linux names)."""
    machine = platform.machine()
    known = _BINARY_DIRS.get(machine)
    return known[fmi_version] if known else f"{machine}-linux"


def _binary_dir(fmi_version: int) -> str:
    if platform.system() != "Linux" or platform.machine() not in _BINARY_DIRS:
        raise FMUError(
            f"building the Lander2D binary is supported on Linux x86_64/aarch64, not {platform.system()} "
            f"{platform.machine()}; compile the FMU's sources/ folder with your FMI tool instead"
        )
    return platform_binary_dir(fmi_version)


def _compile(fmi_version: int, out_so: Path) -> None:
    from . import modeldescription  # (the build's modules: only when a build is due)

    sources = [SOURCE_DIR / name for name in modeldescription.C_SOURCES[fmi_version]]
    compile_shared(sources, out_so, f"the FMI {fmi_version} binary")


def compile_shared(sources: list[Path], out_so: Path, what: str) -> None:
    """Compile C ``sources`` into the shared library ``out_so`` with the system compiler, the FMI headers FMPy
    ships and the sources' own folder on the include path (symbols hidden unless marked); FMUError naming
    ``what`` when the compiler is missing or fails."""
    import subprocess

    cmd = [
        compiler(),
        "-std=c99",
        "-O2",
        "-fPIC",
        "-shared",
        "-fvisibility=hidden",
        f"-I{_fmi_header_dir()}",
        *sorted({f"-I{Path(s).parent}" for s in sources}),
        *map(str, sources),
        "-o",
        str(out_so),
        "-lm",
    ]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except FileNotFoundError as exc:
        raise FMUError(f"C compiler '{compiler()}' not found (set $CC): {exc}") from None
    if proc.returncode != 0:
        tail = "; ".join(proc.stderr.strip().splitlines()[-5:])
        raise FMUError(f"compiling {what} failed: {tail}")


def _package(fmi_version: int, so_path: Path, fmu_path: Path) -> None:
    import zipfile

    from . import modeldescription

    md = modeldescription.model_description_fmi3() if fmi_version == 3 else modeldescription.model_description_fmi2()
    with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", md)
        z.write(so_path, f"binaries/{_binary_dir(fmi_version)}/{MODEL_IDENTIFIER}.so")
        for name in (*modeldescription.C_SOURCES[fmi_version], *HEADERS):
            z.write(SOURCE_DIR / name, f"sources/{name}")
        if fmi_version == 3:
            z.writestr("sources/buildDescription.xml", modeldescription.build_description_fmi3())


@contextmanager
def build_lock(directory: Path):
    """Hold the build folder's file lock (``directory`` created): one builder at a time across processes."""
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _stamp(fmu_path: Path) -> Path:
    return fmu_path.with_name(fmu_path.name + ".sha256")


def _is_current(fmu_path: Path, digest: str) -> bool:
    stamp = _stamp(fmu_path)
    return fmu_path.is_file() and stamp.is_file() and stamp.read_text().strip() == digest


def _build_one(fmi_version: int, out_dir: Path, digest: str) -> Path:
    fmu_path = out_dir / FMU_NAMES[fmi_version]
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        so_path = Path(tmp) / f"{MODEL_IDENTIFIER}.so"
        tmp_fmu = Path(tmp) / FMU_NAMES[fmi_version]
        _compile(fmi_version, so_path)
        _package(fmi_version, so_path, tmp_fmu)
        os.replace(tmp_fmu, fmu_path)
    tmp_stamp = _stamp(fmu_path).with_suffix(".tmp")
    tmp_stamp.write_text(digest + "\n")
    os.replace(tmp_stamp, _stamp(fmu_path))
    return fmu_path


def build_fmus(out_dir: Path | None = None, *, force: bool = False) -> dict[int, Path]:
    """Build (when missing, outdated, or ``force``) both FMUs into ``out_dir``; return {fmi_version: path}."""
    out_dir = Path(out_dir) if out_dir is not None else default_build_dir()
    digest = sources_hash()
    paths: dict[int, Path] = {}
    try:
        with build_lock(out_dir):
            for version in (3, 2):
                path = out_dir / FMU_NAMES[version]
                current = not force and _is_current(path, digest)
                paths[version] = path if current else _build_one(version, out_dir, digest)
    except OSError as exc:  # an unwritable, full or missing build folder: one line, never a traceback
        raise FMUError(
            f"build folder {out_dir}: cannot build the built-in FMU there ({exc.strerror or exc}); set "
            "SLOPELAND_BUILD_DIR to a writable folder or pass --plant"
        ) from None
    return paths


def ensure_fmu(fmi_version: int = 3, out_dir: Path | None = None) -> Path:
    """Path to the built-in plant FMU of ``fmi_version``, building both FMUs first if needed."""
    return build_fmus(out_dir)[fmi_version]

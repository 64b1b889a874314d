"""Compile a test-fixture C plant (tests/fixtures/*) into an FMI 2.0 or FMI 3.0 co-simulation FMU with gcc and
FMPy's headers.

Every fixture is written against FMI 2.0; its FMI 3.0 FMU adds ``fixtures/fmi3_shim.c`` (the FMI 3 functions over
the fixture's FMI 2 ones, in the same library) and the model description converted by
:func:`fmi3_model_description`. Built FMUs are kept in ``build/test-fmus/<key>/`` of the checkout, keyed by a
SHA-256 of everything that goes into them, so a test session compiles each variant at most once (and later
sessions not at all).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Sequence
from pathlib import Path

import fmpy

from slopeland.fmus.build import platform_binary_dir

FIXTURES = Path(__file__).resolve().parent / "fixtures"
SHARED_SOURCES = (FIXTURES / "fmi2_unsupported.inc",)
FMI3_SHIM = FIXTURES / "fmi3_shim.c"
CACHE = Path(__file__).resolve().parent.parent / "build" / "test-fmus"
FMI_VERSIONS = (2, 3)


def fmi3_model_description(fmi2_xml: str) -> str:
    """An FMI 2.0 co-simulation model description rewritten as FMI 3.0: ``guid`` becomes the instantiation token,
    each ScalarVariable a Float64 or Boolean element (Booleans discrete), the model structure by value reference,
    and the independent variable ``time`` added (vr 0)."""
    root = ET.fromstring(fmi2_xml)
    out = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": root.get("modelName", ""), "instantiationToken": root.get("guid", ""),
        "description": root.get("description", ""), "generationTool": root.get("generationTool", ""),
    })  # fmt: skip
    cs = root.find("CoSimulation")
    ET.SubElement(out, "CoSimulation", {"modelIdentifier": cs.get("modelIdentifier"),
                                        "canHandleVariableCommunicationStepSize": "true"})  # fmt: skip
    for name in ("UnitDefinitions", "DefaultExperiment"):
        if root.find(name) is not None:
            out.append(root.find(name))
    variables = ET.SubElement(out, "ModelVariables")
    ET.SubElement(variables, "Float64", {"name": "time", "valueReference": "0", "causality": "independent",
                                         "variability": "continuous"})  # fmt: skip
    refs = []
    for sv in root.find("ModelVariables"):
        typed = next(iter(sv))
        attrs = {k: v for k, v in sv.attrib.items()}
        attrs.update({k: v for k, v in typed.attrib.items() if k in ("unit", "start", "declaredType")})
        kind = "Boolean" if typed.tag == "Boolean" else "Float64"
        if kind == "Boolean":
            attrs["variability"] = "discrete"
            if "start" in attrs:
                attrs["start"] = "true" if attrs["start"] in ("true", "1") else "false"
        ET.SubElement(variables, kind, attrs)
        refs.append(sv.get("valueReference"))
    structure = ET.SubElement(out, "ModelStructure")
    old = root.find("ModelStructure")
    for section, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for unknown in old.find(section) if old is not None and old.find(section) is not None else ():
            ET.SubElement(structure, tag, {"valueReference": refs[int(unknown.get("index")) - 1]})
    return ET.tostring(out, encoding="unicode", xml_declaration=True)


def _key(parts: Sequence[bytes | str]) -> str:
    digest = hashlib.sha256()
    for part in parts:
        digest.update(part if isinstance(part, bytes) else part.encode())
        digest.update(b"\0")
    return digest.hexdigest()[:24]


def _compile(sources: Sequence[Path], defines: Sequence[str], so_path: Path) -> None:
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    cmd = [os.environ.get("CC", "gcc"), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
           f"-I{headers}", f"-I{FIXTURES}", *defines, *map(str, sources), "-o", str(so_path), "-lm"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {sources[0].name} failed:\n{proc.stderr}")


def build_fixture_fmu(source: Path, model_description: Path | str, model_identifier: str, out_dir: Path,
                      defines: Sequence[str] = (), fmi_version: int = 2) -> Path:  # fmt: skip
    """``out_dir/<model_identifier>.fmu`` compiled from ``source`` (warnings are errors) for ``fmi_version``;
    ``model_description``: the FMI 2.0 description (a file, or its text). Built once per content (:data:`CACHE`)."""
    md2 = model_description if isinstance(model_description, str) else model_description.read_text()
    md = md2 if fmi_version == 2 else fmi3_model_description(md2)
    sources = [source, *([FMI3_SHIM] if fmi_version == 3 else [])]
    inputs = [md, model_identifier, str(fmi_version), *defines, *(p.read_bytes() for p in (*sources, *SHARED_SOURCES))]
    cached = CACHE / _key(inputs) / f"{model_identifier}.fmu"
    if not cached.is_file():
        cached.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cached.parent) as tmp:
            so_path = Path(tmp) / f"{model_identifier}.so"
            _compile(sources, defines, so_path)
            fmu_tmp = Path(tmp) / "fmu.zip"
            with zipfile.ZipFile(fmu_tmp, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", md)
                z.write(so_path, f"binaries/{platform_binary_dir(fmi_version)}/{model_identifier}.so")
                for file in (*sources, *SHARED_SOURCES):
                    z.write(file, f"sources/{file.name}")
            os.replace(fmu_tmp, cached)  # atomic: a concurrent session sees a whole FMU or none
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu_path = out_dir / f"{model_identifier}.fmu"
    shutil.copyfile(cached, fmu_path)
    return fmu_path

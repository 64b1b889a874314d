"""Generate the FMI 3.0 and FMI 2.0 model descriptions (and the FMI 3 build description) of Lander2D."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from slopeland import __version__

from .variables import (
    DEG_DISPLAY,
    INSTANTIATION_TOKEN,
    MODEL_IDENTIFIER,
    RAD_TO_DEG,
    UNITS,
    VARIABLES,
    Variable,
)

DESCRIPTION = (
    "Planar lander over flat sloped terrain with two downward cameras (Ho and Zhou, IAC 2025): "
    "eq:dynamics integrated by fixed-step RK4, exact camera geometry, ideal local flow divergences, "
    "actuator lag and saturation, touchdown located inside the step and latched."
)
C_SOURCES = {3: ("lander2d.c", "fmi3_glue.c"), 2: ("lander2d.c", "fmi2_glue.c")}


def _unit_definitions(parent: ET.Element) -> None:
    defs = ET.SubElement(parent, "UnitDefinitions")
    for name, base in UNITS.items():
        unit = ET.SubElement(defs, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in base.items()})
        if name in DEG_DISPLAY:
            ET.SubElement(unit, "DisplayUnit", name=DEG_DISPLAY[name], factor=repr(RAD_TO_DEG))


def _log_categories(parent: ET.Element) -> None:
    cats = ET.SubElement(parent, "LogCategories")
    ET.SubElement(cats, "Category", name="logEvents", description="Touchdown and other events")
    ET.SubElement(cats, "Category", name="logStatusError", description="Errors and warnings")


def _common_sections(root: ET.Element) -> None:
    """Unit definitions, log categories and the default experiment (same for FMI 2 and FMI 3)."""
    _unit_definitions(root)
    _log_categories(root)
    ET.SubElement(root, "DefaultExperiment", startTime="0", stopTime="60", stepSize="0.01")


def _variability(v: Variable) -> str:
    if v.causality == "parameter":
        return "fixed"
    return "discrete" if v.discrete else "continuous"


def _real_attributes(v: Variable) -> dict[str, str]:
    attrs: dict[str, str] = {}
    if v.unit:
        attrs["unit"] = v.unit
        if v.display_deg:
            attrs["displayUnit"] = DEG_DISPLAY[v.unit]
    if v.start is not None:
        attrs["start"] = repr(v.start)
    return attrs


def _serialize(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def model_description_fmi3() -> str:
    """The FMI 3.0 modelDescription.xml text."""
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="3.0",
        modelName=MODEL_IDENTIFIER,
        description=DESCRIPTION,
        instantiationToken=INSTANTIATION_TOKEN,
        generationTool=f"slopeland {__version__}",
        variableNamingConvention="flat",
    )
    ET.SubElement(
        root,
        "CoSimulation",
        modelIdentifier=MODEL_IDENTIFIER,
        canHandleVariableCommunicationStepSize="true",
        canGetAndSetFMUState="true",
        canSerializeFMUState="true",
        hasEventMode="false",
        providesIntermediateUpdate="false",
    )
    _common_sections(root)
    mv = ET.SubElement(root, "ModelVariables")
    ET.SubElement(
        mv,
        "Float64",
        name="time",
        valueReference="0",
        causality="independent",
        variability="continuous",
        unit="s",
        description="Simulation time",
    )
    for v in VARIABLES:
        common = {
            "name": v.name,
            "valueReference": str(v.value_reference),
            "causality": v.causality,
            "variability": _variability(v),
            "description": v.description,
        }
        if v.boolean:
            ET.SubElement(mv, "Boolean", common)
        else:
            ET.SubElement(mv, "Float64", {**common, **_real_attributes(v)})
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in VARIABLES if v.causality == "output"]
    for v in outputs:
        ET.SubElement(ms, "Output", valueReference=str(v.value_reference))
    for v in outputs:
        ET.SubElement(ms, "InitialUnknown", valueReference=str(v.value_reference))
    return _serialize(root)


def model_description_fmi2() -> str:
    """The FMI 2.0 modelDescription.xml text."""
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="2.0",
        modelName=MODEL_IDENTIFIER,
        description=DESCRIPTION,
        guid=INSTANTIATION_TOKEN,
        generationTool=f"slopeland {__version__}",
        variableNamingConvention="flat",
        numberOfEventIndicators="0",
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        modelIdentifier=MODEL_IDENTIFIER,
        canHandleVariableCommunicationStepSize="true",
        canGetAndSetFMUstate="true",
        canSerializeFMUstate="true",
        canNotUseMemoryManagementFunctions="true",
    )
    files = ET.SubElement(cs, "SourceFiles")
    for name in C_SOURCES[2]:
        ET.SubElement(files, "File", name=name)
    _common_sections(root)
    mv = ET.SubElement(root, "ModelVariables")
    for v in VARIABLES:
        sv = ET.SubElement(
            mv,
            "ScalarVariable",
            name=v.name,
            valueReference=str(v.value_reference),
            causality=v.causality,
            variability=_variability(v),
            description=v.description,
        )
        if v.boolean:
            ET.SubElement(sv, "Boolean")
        else:
            ET.SubElement(sv, "Real", _real_attributes(v))
    ms = ET.SubElement(root, "ModelStructure")
    indices = [str(i + 1) for i, v in enumerate(VARIABLES) if v.causality == "output"]
    out_el = ET.SubElement(ms, "Outputs")
    for i in indices:
        ET.SubElement(out_el, "Unknown", index=i)
    init_el = ET.SubElement(ms, "InitialUnknowns")
    for i in indices:
        ET.SubElement(init_el, "Unknown", index=i)
    return _serialize(root)


def build_description_fmi3() -> str:
    """sources/buildDescription.xml for FMI 3 importers that compile from source."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=MODEL_IDENTIFIER)
    fileset = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in C_SOURCES[3]:
        ET.SubElement(fileset, "SourceFile", name=name)
    return _serialize(root)

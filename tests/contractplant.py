"""Build ContractLander variants (tests/fixtures/contractplant) into FMI 2.0 or 3.0 co-simulation FMUs.

ContractLander has the plant contract's own names (it binds without a mapping file, but for ``fixed``); each
variant (:data:`VARIANTS`) is a set of compile-time options of contractplant.c and a model description
generated here: which outputs it exposes (contact flag, contact-instant values) and which units it declares.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fixture_fmu import build_fixture_fmu

FIXTURE_DIR = Path(__file__).resolve().parent / "fixtures" / "contractplant"
SOURCE = FIXTURE_DIR / "contractplant.c"
MODEL_IDENTIFIER = "ContractLander"
GUID = "{8d3f0a61-2c4b-4e7a-9f15-6b0e2d9c7a43}"

UNITS = {"N": 'kg="1" m="1" s="-2"', "mN": 'kg="1" m="1" s="-2" factor="0.001"', "N.m": 'kg="1" m="2" s="-2"',
         "N.mm": 'kg="1" m="2" s="-2" factor="0.001"', "kg": 'kg="1"', "kg.m2": 'kg="1" m="2"',
         "m/s2": 'm="1" s="-2"', "m": 'm="1"', "rad": 'rad="1"', "m/s": 'm="1" s="-1"',
         "rad/s": 'rad="1" s="-1"', "s": 's="1"'}  # fmt: skip
#: (name, value reference, causality, unit, start) of every variable ContractLander may expose.
INPUTS = (("u1", 1, "N", 0.0), ("u2", 2, "N.m", 0.0))
PARAMETERS = (("m", 10, "kg", 0.7), ("Ixx", 11, "kg.m2", 0.01), ("g", 12, "m/s2", 3.721), ("b_c", 13, "m", 0.15),
              ("alpha", 14, "rad", 0.0), ("Y0", 15, "m", 0.0), ("Z0", 16, "m", 10.0), ("phi0", 17, "rad", 0.0),
              ("vY0", 18, "m/s", 0.0), ("vZ0", 19, "m/s", 0.0), ("omega0", 20, "rad/s", 0.0),
              ("u1_max", 23, "N", 8.0), ("u2_max", 24, "N.m", 0.2), ("h_contact", 25, "m", 0.1))  # fmt: skip
STATES = (("Y", 30, "m"), ("Z", 31, "m"), ("phi", 32, "rad"), ("vY", 33, "m/s"), ("vZ", 34, "m/s"),
          ("omega", 35, "rad/s"))  # fmt: skip
CONTACT_VALUES = (("t_contact", 47, "s"), *((f"{n}_contact", vr + 18, u) for n, vr, u in STATES))


@dataclass(frozen=True)
class Variant:
    """One ContractLander: compile-time defines, what it reports of contact, units it declares otherwise."""

    defines: tuple[str, ...] = ()
    contact: str = "none"
    """"none" (cases a, d), "flag" (c) or "values" (b: the flag and every contact-instant value)."""
    units: dict[str, str | None] = field(default_factory=dict)
    """Declared units that differ from the contract's (None: no unit declared)."""
    fixed_mass: bool = False
    """The mass is a constant of the plant (a local variable ``m``), bound by ``m = { fixed = true }``."""


VARIANTS = {
    "through": Variant(),
    "values": Variant(("-DCL_GROUND=1",), "values"),
    "flag": Variant(("-DCL_GROUND=1",), "flag"),
    "holds": Variant(("-DCL_GROUND=1",)),
    "holds_high": Variant(("-DCL_GROUND=1", "-DCL_GROUND_GAP_M=0.005")),
    "latched": Variant(("-DCL_GROUND=1", "-DCL_LATCH_M=0.9"), "flag"),
    "flipped": Variant(("-DCL_THRUST_SIGN=-1.0",)),
    "roll_deg": Variant(("-DCL_PHI_OUT=57.29577951308232",), units={"phi": None}),
    "milli": Variant(("-DCL_U1_PER_N=1000.0", "-DCL_U2_PER_NM=1000.0"), units={"u1": "mN", "u2": "N.mm"}),
    "values_milli": Variant(
        ("-DCL_GROUND=1", "-DCL_U1_PER_N=1000.0", "-DCL_U2_PER_NM=1000.0"), "values", units={"u1": "mN", "u2": "N.mm"}
    ),
    "fixed": Variant(("-DCL_FIXED_MASS=0.7",), fixed_mass=True),
}
"""The variants: one per contact case (a: through, b: values, c: flag, d: holds; holds_high: its ground 5 mm
above the contract's terrain) and the faulty or unusual plants of the plant-contract tests (values_milli: case
(b) with inputs in mN and N.mm, for the batched path's conversions)."""
FIXED_MAPPING = "m = { fixed = true }\n"
"""The mapping of the ``fixed`` variant."""


def _variable(index: int, name: str, vr: int, causality: str, unit: str | None, start: float | None, *,
              variability: str = "continuous", initial: str = "") -> str:  # fmt: skip
    unit_attr = f' unit="{unit}"' if unit else ""
    start_attr = f' start="{start!r}"' if start is not None else ""
    init_attr = f' initial="{initial}"' if initial else ""
    return (f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
            f'variability="{variability}"{init_attr}><Real{unit_attr}{start_attr}/></ScalarVariable>'
            f"<!-- {index} -->")  # fmt: skip


def model_description(variant: Variant) -> str:
    """The FMI 2.0 model description of ``variant``."""
    unit = {**{n: u for n, _, u, _ in (*INPUTS, *PARAMETERS)}, **{n: u for n, _, u in (*STATES, *CONTACT_VALUES)},
            **variant.units}  # fmt: skip
    rows: list[str] = []
    outputs: list[int] = []
    for name, vr, _, start in INPUTS:
        rows.append(_variable(len(rows) + 1, name, vr, "input", unit[name], start))
    for name, vr, _, start in PARAMETERS:
        if name == "m" and variant.fixed_mass:
            rows.append(_variable(len(rows) + 1, name, vr, "local", unit[name], start, variability="constant"))
        else:
            rows.append(
                _variable(len(rows) + 1, name, vr, "parameter", unit[name], start, variability="fixed", initial="exact")
            )
    exposed = [*STATES, *(CONTACT_VALUES if variant.contact == "values" else ())]
    for name, vr, _ in exposed:
        rows.append(_variable(len(rows) + 1, name, vr, "output", unit[name], None, initial="calculated",
                              variability="discrete" if name.endswith("contact") else "continuous"))  # fmt: skip
        outputs.append(len(rows))
    if variant.contact != "none":
        rows.append(f'    <ScalarVariable name="contact" valueReference="60" causality="output" variability="discrete" '
                    f'initial="calculated"><Boolean/></ScalarVariable><!-- {len(rows) + 1} -->')  # fmt: skip
        outputs.append(len(rows))
    units = "\n".join(f'    <Unit name="{n}"><BaseUnit {b}/></Unit>' for n, b in UNITS.items())
    unknowns = "\n".join(f'      <Unknown index="{i}"/>' for i in outputs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ContractLander" guid="{GUID}"
  description="Planar lander for the plant-contract tests (see contractplant.c)" generationTool="slopeland tests"
  variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions>
{units}
  </UnitDefinitions>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
    <InitialUnknowns>
{unknowns}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def build_contractplant(out_dir: Path, variant: str, fmi_version: int = 2) -> Path:
    """Build ``out_dir/ContractLander.fmu`` of ``variant`` (a key of :data:`VARIANTS`); return its path."""
    v = VARIANTS[variant]
    return build_fixture_fmu(SOURCE, model_description(v), MODEL_IDENTIFIER, out_dir, v.defines, fmi_version)

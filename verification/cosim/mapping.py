"""Bind a plant FMU to the plant contract: which FMU variable plays which contract role, with unit conversion.

A mapping file (TOML) maps contract names to the FMU's own variable names, flat, one key per contract name::

    u1 = "thrust"                                        # same unit as the contract
    phi = { name = "roll_deg", scale = 0.0174532925199 } # contract value = FMU value * scale + offset
    m = "mass"

Required: inputs ``u1``, ``u2`` and the six states ``Y``, ``Z``, ``phi``, ``vY``, ``vZ``, ``omega``.
Optional: parameters (``m``, ``Ixx``, ``g``, initial state, ...), geometry/divergence outputs, applied inputs,
``contact`` (Boolean or Real) and the ``*_contact`` outputs. Without a mapping file, every contract name the FMU
has is bound to the variable of the same name (the built-in Lander2D binds everything this way).
The binding is checked against the model description before any run: wrong or missing variables, wrong
causality or a non-co-simulation FMU give one error listing what is missing and what the FMU offers.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slopeland.errors import FMUError
from slopeland.fmus.build import platform_binary_dir
from slopeland.fmus.variables import VARIABLES
from slopeland.verification.cosim.fmi import FMUIdentity
from slopeland.verification.validation import Fields, read_toml

INPUTS = ("u1", "u2")
STATES = ("Y", "Z", "phi", "vY", "vZ", "omega")
GEOMETRY = ("h", "h_L", "h_R", "hdot", "hdot_L", "hdot_R", "div_L", "div_R", "ventral_flow")
APPLIED = ("u1_applied", "u2_applied")
CONTACT_VALUES = (
    "t_contact",
    "Y_contact",
    "Z_contact",
    "phi_contact",
    "vY_contact",
    "vZ_contact",
    "omega_contact",
)
#: Every Real output of the contract, in trace order.
REAL_OUTPUTS = (*STATES, *GEOMETRY, *APPLIED)
#: Position of each Real output in a contract row (the plant's read buffer, a trace's plant columns).
ROW_INDEX = {name: i for i, name in enumerate(REAL_OUTPUTS)}
PARAMETERS = tuple(v.name for v in VARIABLES if v.causality == "parameter")
CONTRACT_NAMES = (*INPUTS, *REAL_OUTPUTS, *CONTACT_VALUES, "contact", *PARAMETERS)

_READABLE = {"output", "local"}
_CAUSALITY = {"input": {"input"}, "parameter": {"parameter"}}


@dataclass(frozen=True)
class Binding:
    """One contract name bound to one FMU variable: contract = fmu * scale + offset."""

    contract: str
    fmu_name: str
    value_reference: int
    scale: float = 1.0
    offset: float = 0.0
    boolean: bool = False

    def to_fmu(self, contract_value: float) -> float:
        return (contract_value - self.offset) / self.scale

    def is_identity(self) -> bool:
        return self.scale == 1.0 and self.offset == 0.0


@dataclass(frozen=True)
class PlantBinding:
    """The checked binding of one FMU to the plant contract."""

    fmu_path: Path
    fmi_version: int
    model_identifier: str
    token: str
    bindings: dict[str, Binding]
    offered: tuple[str, ...] = field(repr=False)

    def has(self, contract: str) -> bool:
        return contract in self.bindings

    @property
    def identity(self) -> FMUIdentity:
        """What the FMI adapter needs to load this FMU."""
        return FMUIdentity(self.fmu_path, self.fmi_version, self.model_identifier, self.token)

    @property
    def real_outputs(self) -> tuple[str, ...]:
        """Contract Real outputs the FMU provides itself, in trace order."""
        return tuple(n for n in REAL_OUTPUTS if n in self.bindings)

    @property
    def derived_geometry(self) -> bool:
        """True when the runner computes camera geometry and divergences from the states (FMU lacks some)."""
        return not all(n in self.bindings for n in GEOMETRY)

    @property
    def has_contact(self) -> bool:
        return "contact" in self.bindings

    def describe(self) -> str:
        """Multi-line human summary of the binding (for ``slopeland fmu check``)."""
        lines = [f"{self.fmu_path}: FMI {self.fmi_version}.0 co-simulation, model {self.model_identifier}"]
        for name in CONTRACT_NAMES:
            b = self.bindings.get(name)
            if b is None:
                continue
            conv = "" if b.is_identity() else f" (x {b.scale:g} + {b.offset:g})"
            lines.append(f"  {name:14s} <- {b.fmu_name} [vr {b.value_reference}]{conv}")
        if self.derived_geometry:
            lines.append("  camera geometry and divergences: computed by the runner from the states (exact eq:height)")
        if not self.has_contact:
            lines.append("  touchdown: detected by the runner from the foot heights, interpolated between steps")
        missing_applied = [n for n in APPLIED if n not in self.bindings]
        if missing_applied:
            lines.append(f"  {', '.join(missing_applied)}: not provided; taken equal to the commands")
        return "\n".join(lines)


def _read_description(fmu_path: Path):
    from fmpy import read_model_description

    from slopeland.verification.cosim.archive import check_archive, fmi_version, one_line

    names = check_archive(fmu_path)  # a regular file, a zip within the size limits, with a modelDescription.xml
    version = fmi_version(fmu_path)
    try:
        md = read_model_description(str(fmu_path), validate=False)
    except Exception as exc:  # FMPy raises bare Exceptions for malformed XML
        raise FMUError(f"{fmu_path}: unreadable modelDescription.xml: {one_line(exc)}") from None
    if md.coSimulation is None:
        raise FMUError(f"{fmu_path}: model exchange only; slopeland needs a co-simulation FMU")
    ident = md.coSimulation.modelIdentifier
    binary = f"binaries/{platform_binary_dir(version)}/{ident}.so"
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise FMUError(
            f"{fmu_path}: no binary for this platform ({binary}); it has: {', '.join(have) or 'none'}"
            + (
                " (sources/ present: compile it with `python -m fmpy compile`)"
                if any(n.startswith("sources/") for n in names)
                else ""
            )
        )
    return md, version


def _parse_entry(fields: Fields, contract: str, entry: Any) -> tuple[str, float, float]:
    if isinstance(entry, str):
        return entry, 1.0, 0.0
    if not isinstance(entry, Mapping):
        raise fields.fail(contract, f"expected a variable name or a table (got {entry!r})")
    extra = sorted(set(entry) - {"name", "scale", "offset"})
    if extra:
        close = difflib.get_close_matches(extra[0], ("name", "scale", "offset"), n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise fields.fail(f"{contract}.{extra[0]}", f"unknown key ({hint}allowed: name, scale, offset)")
    if not isinstance(entry.get("name"), str):
        raise fields.fail(contract, 'expected "name" or { name = ..., scale = ..., offset = ... }')
    entry_fields = fields.sub(f"{contract}.")
    scale = entry_fields.number("scale", entry.get("scale", 1.0))
    offset = entry_fields.number("offset", entry.get("offset", 0.0))
    if scale == 0:
        raise entry_fields.fail("scale", "must not be 0")
    return entry["name"], scale, offset


def load_mapping_file(path: str | Path) -> dict[str, tuple[str, float, float]]:
    """Read a mapping TOML file into {contract name: (fmu name, scale, offset)}."""
    raw = read_toml(path, kind="mapping file")
    fields = Fields(str(path))
    unknown = sorted(set(raw) - set(CONTRACT_NAMES))
    if unknown:
        close = difflib.get_close_matches(unknown[0], CONTRACT_NAMES, n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise fields.fail(unknown[0], f"unknown contract name ({hint}contract: {', '.join(CONTRACT_NAMES)})")
    return {k: _parse_entry(fields, k, v) for k, v in raw.items()}


def _role(contract: str) -> str:
    if contract in INPUTS:
        return "input"
    if contract in PARAMETERS:
        return "parameter"
    return "output"


def bind_plant(fmu_path: str | Path, mapping_path: str | Path | None = None) -> PlantBinding:
    """Check an FMU (and optional mapping file) against the plant contract; raise FMUError listing problems."""
    fmu_path = Path(fmu_path)
    md, version = _read_description(fmu_path)
    variables = {v.name: v for v in md.modelVariables}
    offered = tuple(f"{v.name} ({v.causality})" for v in md.modelVariables)
    if mapping_path is not None:
        requested = load_mapping_file(mapping_path)
    else:
        requested = {name: (name, 1.0, 0.0) for name in CONTRACT_NAMES if name in variables}
    problems: list[str] = []
    bindings: dict[str, Binding] = {}
    for contract, (fmu_name, scale, offset) in requested.items():
        var = variables.get(fmu_name)
        role = _role(contract)
        if var is None:
            problems.append(f"{contract} -> '{fmu_name}' is not a variable of the FMU")
            continue
        allowed = _CAUSALITY.get(role, _READABLE)
        if var.causality not in allowed:
            problems.append(
                f"{contract} -> '{fmu_name}' has causality {var.causality}, needs {'/'.join(sorted(allowed))}"
            )
            continue
        is_bool = var.type == "Boolean"
        if is_bool and contract != "contact":
            problems.append(f"{contract} -> '{fmu_name}' is Boolean, needs a Real/Float64 variable")
            continue
        if not is_bool and var.type not in ("Real", "Float64"):
            problems.append(f"{contract} -> '{fmu_name}' has type {var.type}, needs Real/Float64")
            continue
        bindings[contract] = Binding(contract, fmu_name, var.valueReference, scale, offset, is_bool)
    missing = [n for n in (*INPUTS, *STATES) if n not in bindings and n not in requested]
    if missing:
        problems.append(f"required contract variables not mapped: {', '.join(missing)}")
    if problems:
        raise FMUError(
            f"{fmu_path}: does not fit the plant contract"
            + (f" with mapping {mapping_path}" if mapping_path else "")
            + ": "
            + "; ".join(problems)
            + f". The FMU offers: {', '.join(offered)}"
        )
    return PlantBinding(fmu_path, version, md.coSimulation.modelIdentifier,
                        md.instantiationToken if version == 3 else md.guid, bindings, offered)  # fmt: skip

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
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slopeland.errors import FMUError
from slopeland.fmus.build import platform_binary_dir
from slopeland.fmus.variables import BY_NAME, VARIABLES
from slopeland.verification.cosim.fmi import FMUIdentity
from slopeland.verification.cosim.units import KNOWN_UNITS, Unit, fmu_units, resolve_unit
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
    """One contract name bound to one FMU variable: contract = fmu * scale + offset.

    ``automatic``: bound because the FMU has a variable of the contract's name (no mapping entry);
    ``unit``: the FMU variable's unit as declared (or as the mapping states it), None when it declares none.
    """

    contract: str
    fmu_name: str
    value_reference: int
    scale: float = 1.0
    offset: float = 0.0
    boolean: bool = False
    automatic: bool = False
    unit: str | None = None

    def to_fmu(self, contract_value: float) -> float:
        return (contract_value - self.offset) / self.scale

    def is_identity(self) -> bool:
        return self.scale == 1.0 and self.offset == 0.0


@dataclass(frozen=True)
class PlantBinding:
    """The checked binding of one FMU to the plant contract (``notes``: warnings such as undeclared units).

    ``identity``: what the FMI adapter needs to load the FMU (archive, FMI version, model identifier, token).
    """

    identity: FMUIdentity
    bindings: dict[str, Binding]
    offered: tuple[str, ...] = field(repr=False)
    notes: tuple[str, ...] = ()

    def has(self, contract: str) -> bool:
        return contract in self.bindings

    @property
    def fmu_path(self) -> Path:
        """The FMU archive (``identity.path``)."""
        return self.identity.path

    @property
    def input_vrs(self) -> tuple[int, int]:
        """Value references of the inputs (u1, u2), in the order the FMI adapter sets them."""
        return self.bindings["u1"].value_reference, self.bindings["u2"].value_reference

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

    @property
    def runner_parameters(self) -> set[str]:
        """Contract parameters the runner honours itself when the plant lacks them: the slope and the camera
        offset when it models the terrain alone (no geometry output and no contact from the FMU), the contact
        height when it locates the touchdown."""
        terrain = {"alpha", "b_c"} if not any(n in self.bindings for n in (*GEOMETRY, "contact")) else set()
        return terrain | ({"h_contact"} if not self.has_contact else set())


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


@dataclass(frozen=True)
class MappingEntry:
    """One line of a mapping file: the FMU variable for a contract name, its conversion, or an opt-out.

    ``scale``/``offset``/``unit`` are None when the file does not state them; ``name`` is None for ``x = false``
    (the contract name is not bound even when the FMU has a variable of that name).
    """

    name: str | None
    scale: float | None = None
    offset: float | None = None
    unit: str | None = None


_ENTRY_KEYS = ("name", "scale", "offset", "unit")


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    """The hint "did you mean 'x'? " naming the closest of ``choices`` to ``word``, or "" when none is close."""
    close = difflib.get_close_matches(word, choices, n=1)
    return f"did you mean '{close[0]}'? " if close else ""


def _parse_entry(fields: Fields, contract: str, entry: Any) -> MappingEntry:
    if entry is False:
        return MappingEntry(None)
    if isinstance(entry, str):
        return MappingEntry(entry)
    if not isinstance(entry, Mapping):
        raise fields.fail(contract, f"expected a variable name, a table or false (got {entry!r})")
    extra = sorted(set(entry) - set(_ENTRY_KEYS))
    if extra:
        hint = _did_you_mean(extra[0], _ENTRY_KEYS)
        raise fields.fail(f"{contract}.{extra[0]}", f"unknown key ({hint}allowed: {', '.join(_ENTRY_KEYS)})")
    if not isinstance(entry.get("name"), str):
        raise fields.fail(contract, 'expected "name", false or { name = ..., scale = ..., offset = ..., unit = ... }')
    entry_fields = fields.sub(f"{contract}.")
    scale = None if "scale" not in entry else entry_fields.number("scale", entry["scale"])
    if scale == 0:
        raise entry_fields.fail("scale", "must not be 0")
    offset = None if "offset" not in entry else entry_fields.number("offset", entry["offset"])
    unit = None if "unit" not in entry else entry_fields.string("unit", entry["unit"])
    return MappingEntry(entry["name"], scale, offset, unit)


def load_mapping_file(path: str | Path) -> dict[str, MappingEntry]:
    """Read a mapping TOML file into {contract name: entry}."""
    raw = read_toml(path, kind="mapping file")
    fields = Fields(str(path))
    unknown = sorted(set(raw) - set(CONTRACT_NAMES))
    if unknown:
        hint = _did_you_mean(unknown[0], CONTRACT_NAMES)
        raise fields.fail(unknown[0], f"unknown contract name ({hint}contract: {', '.join(CONTRACT_NAMES)})")
    return {k: _parse_entry(fields, k, v) for k, v in raw.items()}


def _role(contract: str) -> str:
    if contract in INPUTS:
        return "input"
    if contract in PARAMETERS:
        return "parameter"
    return "output"


def _type_problem(contract: str, var: Any) -> str | None:
    """Why ``var`` cannot play ``contract`` (causality, type), or None."""
    allowed = _CAUSALITY.get(_role(contract), _READABLE)
    if var.causality not in allowed:
        return f"{contract} -> '{var.name}' has causality {var.causality}, needs {'/'.join(sorted(allowed))}"
    is_bool = var.type == "Boolean"
    if is_bool and contract != "contact":
        return f"{contract} -> '{var.name}' is Boolean, needs a Real/Float64 variable"
    if not is_bool and var.type not in ("Real", "Float64"):
        return f"{contract} -> '{var.name}' has type {var.type}, needs Real/Float64"
    return None


def declared_unit(var: Any) -> str | None:
    """The unit an FMU variable declares (its own or its declared type's), None when none."""
    unit = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
    return unit or None


def _conversion(
    contract: str, var: Any, entry: MappingEntry, units: Mapping[str, Unit]
) -> tuple[float, float, str | None]:
    """(scale, offset, note) converting ``var`` into the contract's unit; raises ValueError(problem) when refused.

    The FMU's unit is the one the mapping states, else the one it declares. Its conversion factor to the
    contract's unit comes from the base-unit exponents and factors; a stated scale/offset must equal it.
    """
    where = f"{contract} -> '{var.name}'"
    declared, stated = declared_unit(var), entry.unit
    contract_unit = KNOWN_UNITS[BY_NAME[contract].unit or "1"]
    if stated is not None and declared is not None:
        a, b = resolve_unit(stated, units), resolve_unit(declared, units)
        if a is None or b is None or a.exponents != b.exponents or not _close(a.factor, b.factor):
            raise ValueError(f"{where}: the mapping says unit '{stated}' but the FMU declares '{declared}'")
    name = stated or declared
    scale, offset = entry.scale, entry.offset
    if name is None:
        note = f"{where}: no unit declared; taken as {contract_unit.name}" + (f" x {scale:g}" if scale else "")
        return (1.0 if scale is None else scale), (0.0 if offset is None else offset), note
    unit = resolve_unit(name, units)
    if unit is None:
        raise ValueError(f"{where}: unknown unit '{name}' (define it in the FMU or use a known one)")
    if not unit.converts_to(contract_unit):
        raise ValueError(f"{where}: unit '{name}' ({unit.dimension()}) does not convert to the contract's "
                         f"'{contract_unit.name}' ({contract_unit.dimension()})")  # fmt: skip
    factor, shift = unit.conversion_to(contract_unit)
    if stated is not None and scale is None and offset is None:
        return factor, shift, None  # the mapping states the unit: slopeland derives the factor
    given = (1.0 if scale is None else scale, 0.0 if offset is None else offset)
    if not (_close(given[0], factor) and _close(given[1], shift)):
        raise ValueError(f"{where}: declared unit '{name}' needs scale {factor!r}, offset {shift!r} to give "
                         f"{contract_unit.name}, the mapping has scale {given[0]!r}, offset {given[1]!r} "
                         f"(set them, or state unit = \"{name}\")")  # fmt: skip
    return given[0], given[1], None


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _requested(
    mapping: Mapping[str, MappingEntry], variables: Mapping[str, Any]
) -> dict[str, tuple[MappingEntry, bool]]:
    """Contract name -> (entry, automatic): the mapping's entries, plus every contract name the FMU has itself."""
    out = {name: (entry, False) for name, entry in mapping.items() if entry.name is not None}
    for name in CONTRACT_NAMES:
        var = variables.get(name)
        if name not in mapping and var is not None and _type_problem(name, var) is None:
            out[name] = (MappingEntry(name), True)
    return out


def bind_plant(fmu_path: str | Path, mapping_path: str | Path | None = None) -> PlantBinding:
    """Check an FMU (and optional mapping file) against the plant contract; raise FMUError listing problems."""
    binding, problems = inspect_binding(fmu_path, mapping_path)
    if problems:
        raise FMUError(
            f"{fmu_path}: does not fit the plant contract"
            + (f" with mapping {mapping_path}" if mapping_path else "")
            + ": "
            + "; ".join(problems)
            + f". The FMU offers: {', '.join(binding.offered)}"
        )
    return binding


def inspect_binding(fmu_path: str | Path, mapping_path: str | Path | None = None) -> tuple[PlantBinding, list[str]]:
    """The binding of an FMU (and optional mapping) to the contract, and every problem found (empty: usable).

    Bad files (no FMU, unreadable mapping) still raise; contract problems are returned so ``fmu check`` can
    show the whole table beside them.
    """
    fmu_path = Path(fmu_path)
    md, version = _read_description(fmu_path)
    variables = {v.name: v for v in md.modelVariables}
    mapping = load_mapping_file(mapping_path) if mapping_path is not None else {}
    units = fmu_units(md)
    problems: list[str] = []
    notes: list[str] = []
    bindings: dict[str, Binding] = {}
    for contract, (entry, automatic) in _requested(mapping, variables).items():
        var = variables.get(entry.name)
        problem = (
            f"{contract} -> '{entry.name}' is not a variable of the FMU"
            if var is None
            else _type_problem(contract, var)
        )
        if problem is None and var.type != "Boolean":
            try:
                scale, offset, note = _conversion(contract, var, entry, units)
            except ValueError as exc:
                problem = str(exc)
        elif problem is None:
            scale, offset, note = 1.0, 0.0, None
        if problem is not None:
            problems.append(problem)
            continue
        notes += [note] if note else []
        unit = entry.unit or declared_unit(var)
        bindings[contract] = Binding(contract, var.name, var.valueReference, scale, offset, var.type == "Boolean",
                                     automatic, unit)  # fmt: skip
    problems += _duplicates(bindings)
    missing = [n for n in (*INPUTS, *STATES) if n not in bindings and n not in mapping]
    if missing:
        problems.append(f"required contract variables not mapped: {', '.join(missing)}")
    offered = tuple(f"{v.name} ({v.causality})" for v in md.modelVariables)
    token = md.instantiationToken if version == 3 else md.guid
    identity = FMUIdentity(fmu_path, version, md.coSimulation.modelIdentifier, token)
    return PlantBinding(identity, bindings, offered, tuple(notes)), problems


def _duplicates(bindings: Mapping[str, Binding]) -> list[str]:
    """One problem per FMU variable bound to more than one contract name."""
    by_variable: dict[int, list[str]] = {}
    for b in bindings.values():
        by_variable.setdefault(b.value_reference, []).append(b.contract)
    return [
        f"{' and '.join(names)} -> '{bindings[names[0]].fmu_name}': one FMU variable cannot play two contract roles"
        for names in by_variable.values()
        if len(names) > 1
    ]

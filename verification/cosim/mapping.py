"""Bind a plant FMU to the plant contract: which FMU variable plays which contract role, with unit conversion.

The mapping file (:mod:`.mapfile`) maps contract names to the FMU's own variable names. Required: inputs
``u1``, ``u2`` and the six states ``Y``, ``Z``, ``phi``, ``vY``, ``vZ``, ``omega`` (never opted out).
Optional: parameters (``m``, ``Ixx``, ``g``, initial state, ...; ``fixed`` ones are read, never set),
geometry/divergence outputs, applied inputs, ``contact`` (Boolean or Real) and the ``*_contact`` outputs.
Without a mapping file, every contract name the FMU has is bound to the variable of the same name (the built-in
Lander2D binds everything this way). The binding is checked against the model description before any run:
wrong or missing variables, wrong causality or a non-co-simulation FMU give one error, one problem per line.

Every conversion, in both directions and for inputs, outputs and parameters alike, is the binding's
``contract = fmu * scale + offset`` (:class:`Binding`).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slopeland.errors import FMUError

from ...fmus.build import platform_binary_dir
from ...fmus.variables import BY_NAME
from .fmi import FMUIdentity
from .mapfile import (
    DISTURBANCE_INPUTS,
    INPUTS,
    PARAMETERS,
    REQUIRED,
    STATES,
    MappingEntry,
    MappingFile,
    load_mapping_file,
)
from .problems import check_command, problem_text
from .units import KNOWN_UNITS, Unit, fmu_units, resolve_unit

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
CONTRACT_NAMES = (*INPUTS, *DISTURBANCE_INPUTS, *REAL_OUTPUTS, *CONTACT_VALUES, "contact", *PARAMETERS)

_READABLE = {"output", "local"}
_CAUSALITY = {"input": {"input"}, "parameter": {"parameter"}, "fixed": {"parameter", "calculatedParameter",
                                                                           "local", "output"}}  # fmt: skip


@dataclass(frozen=True)
class Binding:
    """One contract name bound to one FMU variable: contract = fmu * scale + offset.

    ``automatic``: bound because the FMU has a variable of the contract's name (no mapping entry);
    ``unit``: the FMU variable's unit as declared (or as the mapping states it), None when it declares none;
    ``fixed``: a parameter the plant keeps its own value of (read back, never set).
    """

    contract: str
    fmu_name: str
    value_reference: int
    scale: float = 1.0
    offset: float = 0.0
    boolean: bool = False
    automatic: bool = False
    unit: str | None = None
    fixed: bool = False

    def from_fmu(self, fmu_value: float) -> float:
        """The contract value of an FMU value (outputs, parameters read back)."""
        return fmu_value * self.scale + self.offset

    def to_fmu(self, contract_value: float) -> float:
        """The FMU value of a contract value (inputs, parameters set)."""
        return (contract_value - self.offset) / self.scale

    def to_fmu_affine(self) -> tuple[float, float]:
        """(a, b) with ``fmu = a * contract + b``: :meth:`to_fmu` as two numbers, for the per-step input path."""
        return 1.0 / self.scale, (-self.offset / self.scale) if self.offset else 0.0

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
    fixed: frozenset[str] = frozenset()
    """Contract parameters the mapping declares ``fixed`` (bound for reading when the FMU has them)."""
    skips: Mapping[str, str] = field(default_factory=dict)
    """Conformance rows the mapping skips, with the reason (``[conformance] skip``)."""
    map_path: Path | None = None
    """The mapping file (None: bound by name only)."""
    once_per_process: bool = False
    """The FMU says ``canBeInstantiatedOnlyOncePerProcess``: its landings fly one at a time (no batches)."""

    def has(self, contract: str) -> bool:
        return contract in self.bindings

    def settable(self, contract: str) -> bool:
        """True for a bound parameter slopeland sets (not ``fixed``)."""
        return contract in self.bindings and contract not in self.fixed

    @property
    def fmu_path(self) -> Path:
        """The FMU archive (``identity.path``)."""
        return self.identity.path

    @property
    def disturbances(self) -> tuple[str, ...]:
        """The disturbance inputs the plant binds (contract order; the others it cannot take)."""
        return tuple(n for n in DISTURBANCE_INPUTS if n in self.bindings)

    @property
    def input_vrs(self) -> tuple[int, ...]:
        """Value references of the inputs the FMI adapter sets every step, in this order: u1, u2, then the
        bound disturbance inputs (:attr:`disturbances`)."""
        return tuple(self.bindings[n].value_reference for n in (*INPUTS, *self.disturbances))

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
    def has_contact_values(self) -> bool:
        """The plant reports ``contact`` and every contact-instant value (contact case (b), docs/plant.md)."""
        return self.has_contact and all(n in self.bindings for n in CONTACT_VALUES)

    @property
    def runner_parameters(self) -> set[str]:
        """Contract parameters the runner honours itself when the plant lacks them: the slope and the camera
        offset when it models the terrain alone (no geometry output and no contact from the FMU), the contact
        height when it locates the touchdown (the plant reports no complete contact instant)."""
        terrain = {"alpha", "b_c"} if not any(n in self.bindings for n in (*GEOMETRY, "contact")) else set()
        return terrain | ({"h_contact"} if not self.has_contact_values else set())


def _read_description(fmu_path: Path):
    from fmpy import read_model_description

    from .archive import check_archive, fmi_version, one_line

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


def _role(contract: str, fixed: bool = False) -> str:
    if contract in INPUTS or contract in DISTURBANCE_INPUTS:
        return "input"
    if contract in PARAMETERS:
        return "fixed" if fixed else "parameter"
    return "output"


def _type_problem(contract: str, var: Any, fixed: bool = False) -> str | None:
    """Why ``var`` cannot play ``contract`` (causality, type), or None; a ``fixed`` parameter is only read."""
    allowed = _CAUSALITY.get(_role(contract, fixed), _READABLE)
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
    """Contract name -> (entry, automatic): the mapping's entries, plus every contract name the FMU has itself.

    A ``fixed`` entry without a variable of its name in the FMU binds nothing (the plant keeps a value slopeland
    cannot read)."""
    out = {name: (entry, False) for name, entry in mapping.items()
           if entry.name is not None and (not entry.fixed or entry.name in variables)}  # fmt: skip
    for name in CONTRACT_NAMES:
        var = variables.get(name)
        if name not in mapping and var is not None and _type_problem(name, var) is None:
            out[name] = (MappingEntry(name), True)
    return out


_BINDINGS: dict[tuple, PlantBinding] = {}
"""The bindings this process made, by the present content of their files (:func:`~.archive.file_key`): a forked
child (``run``'s landing) takes its parent's instead of reading the archive again."""


def bind_plant(fmu_path: str | Path, mapping_path: str | Path | None = None) -> PlantBinding:
    """Check an FMU (and optional mapping file) against the plant contract; raise FMUError listing problems
    (one per line, :func:`~.problems.problem_text`)."""
    key = _content_key(fmu_path, mapping_path)
    if key in _BINDINGS:
        return _BINDINGS[key]
    binding, problems = inspect_binding(fmu_path, mapping_path)
    if problems:
        mapped = f" with mapping {mapping_path}" if mapping_path else ""
        head = f"{fmu_path}: does not fit the plant contract{mapped}"
        raise FMUError(problem_text(head, problems, check_command(fmu_path, mapping_path)))
    if key is not None:
        _BINDINGS[key] = binding
    return binding


def _content_key(fmu_path: str | Path, mapping_path: str | Path | None) -> tuple | None:
    """What a binding depends on: both files as named (messages quote them), their size and modification time,
    and the archive limits it was checked under (None: a file is missing)."""
    from .archive import file_key, limits_key

    try:
        return (str(fmu_path), file_key(fmu_path), str(mapping_path),
                None if mapping_path is None else file_key(mapping_path), limits_key())  # fmt: skip
    except OSError:
        return None


def _missing_variable(contract: str, name: str, variables: Mapping[str, Any]) -> str:
    close = difflib.get_close_matches(name, list(variables), n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else " (slopeland fmu check lists the FMU's variables)"
    return f"{contract} -> '{name}' is not a variable of the FMU{hint}"


def _bind_one(contract: str, entry: MappingEntry, automatic: bool, var: Any,
              units: Mapping[str, Unit]) -> tuple[Binding | None, str | None]:  # fmt: skip
    """(binding, note) of one requested contract name, or raise ValueError(problem)."""
    problem = _type_problem(contract, var, entry.fixed)
    if problem is not None:
        raise ValueError(problem)
    boolean = var.type == "Boolean"
    scale, offset, note = (1.0, 0.0, None) if boolean else _conversion(contract, var, entry, units)
    unit = entry.unit or declared_unit(var)
    binding = Binding(contract, var.name, var.valueReference, scale, offset, boolean, automatic, unit, entry.fixed)
    return binding, note


def inspect_binding(fmu_path: str | Path, mapping_path: str | Path | None = None) -> tuple[PlantBinding, list[str]]:
    """The binding of an FMU (and optional mapping) to the contract, and every problem found (empty: usable).

    Bad files (no FMU, unreadable mapping, a required name opted out) still raise; contract problems are
    returned so ``fmu check`` can show the whole table beside them.
    """
    fmu_path = Path(fmu_path)
    md, version = _read_description(fmu_path)
    variables = {v.name: v for v in md.modelVariables}
    mapfile = load_mapping_file(mapping_path, CONTRACT_NAMES) if mapping_path is not None else MappingFile()
    units = fmu_units(md)
    problems: list[str] = []
    notes: list[str] = []
    bindings: dict[str, Binding] = {}
    refused: set[str] = set()
    for contract, (entry, automatic) in _requested(mapfile.entries, variables).items():
        var = variables.get(entry.name)
        try:
            if var is None:
                raise ValueError(_missing_variable(contract, entry.name, variables))
            bindings[contract], note = _bind_one(contract, entry, automatic, var, units)
        except ValueError as exc:
            problems.append(str(exc))
            refused.add(contract)
            continue
        notes += [note] if note else []
    problems += _duplicates(bindings)
    missing = [n for n in REQUIRED if n not in bindings and n not in refused]
    if missing:
        problems.append(f"required contract variables not mapped: {', '.join(missing)}")
    offered = tuple(f"{v.name} ({v.causality})" for v in md.modelVariables)
    token = md.instantiationToken if version == 3 else md.guid
    identity = FMUIdentity(fmu_path, version, md.coSimulation.modelIdentifier, token)
    binding = PlantBinding(identity, bindings, offered, tuple(notes), mapfile.fixed, mapfile.skips,
                           Path(mapping_path) if mapping_path is not None else None,
                           bool(md.coSimulation.canBeInstantiatedOnlyOncePerProcess))  # fmt: skip
    return binding, problems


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

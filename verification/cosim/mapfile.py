"""The mapping file (TOML): which FMU variable plays which contract name, its conversion, and conformance skips.

One key per contract name, flat::

    u1 = "thrust"                                        # same unit as the contract
    phi = { name = "roll_deg", scale = 0.0174532925199 } # contract value = FMU value * scale + offset
    m = { name = "mass", fixed = true }                  # the plant keeps its own value (read back, never set)
    alpha = false                                        # not bound, although the FMU has "alpha"

    [conformance]
    skip = { thrust_step = "the plant's thrust builds up over 1 s" }   # a conformance row skipped, with why

``x = false`` opts a name out of the automatic binding; the required names (:data:`REQUIRED`) cannot be
opted out. ``fixed = true`` is for contract parameters only: slopeland never sets the parameter, reads its
value back when the FMU has the variable, and refuses scenarios and dispersions that name it.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...fmus.variables import VARIABLES
from ..validation import Fields, read_toml

INPUTS = ("u1", "u2")
DISTURBANCE_INPUTS = ("F_dist_Y", "F_dist_Z", "M_dist")
"""Optional contract inputs: disturbance forces (world Y, Z) and moment (body x), default 0 (docs/plant.md)."""
STATES = ("Y", "Z", "phi", "vY", "vZ", "omega")
REQUIRED = (*INPUTS, *STATES)
"""Contract names every plant must bind (docs/plant.md): the inputs and the six states."""
PARAMETERS = tuple(v.name for v in VARIABLES if v.causality == "parameter")
CONFORMANCE_TABLE = "conformance"
"""The mapping file's one table that is not a contract name."""

_ENTRY_KEYS = ("name", "scale", "offset", "unit", "fixed")


@dataclass(frozen=True)
class MappingEntry:
    """One line of a mapping file: the FMU variable for a contract name, its conversion, or an opt-out.

    ``scale``/``offset``/``unit`` are None when the file does not state them; ``name`` is None for ``x = false``
    (the contract name is not bound even when the FMU has a variable of that name); ``fixed``: the plant keeps
    its own value of this parameter.
    """

    name: str | None
    scale: float | None = None
    offset: float | None = None
    unit: str | None = None
    fixed: bool = False


@dataclass(frozen=True)
class MappingFile:
    """A read mapping file: its entries by contract name and the conformance rows it skips (row -> why)."""

    entries: dict[str, MappingEntry] = field(default_factory=dict)
    skips: dict[str, str] = field(default_factory=dict)

    @property
    def fixed(self) -> frozenset[str]:
        """Contract parameters the plant keeps its own value of."""
        return frozenset(n for n, e in self.entries.items() if e.fixed)


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    """The hint "did you mean 'x'? " naming the closest of ``choices`` to ``word``, or "" when none is close."""
    close = difflib.get_close_matches(word, choices, n=1)
    return f"did you mean '{close[0]}'? " if close else ""


def _parse_entry(fields: Fields, contract: str, entry: Any) -> MappingEntry:
    if entry is False:
        if contract in REQUIRED:
            raise fields.fail(contract, f"= false: {contract} is a required contract variable and cannot be opted "
                                        "out (inputs u1 u2, states Y Z phi vY vZ omega; docs/plant.md)")  # fmt: skip
        return MappingEntry(None)
    if isinstance(entry, str):
        return MappingEntry(entry)
    if not isinstance(entry, Mapping):
        raise fields.fail(contract, f"expected a variable name, a table or false (got {entry!r})")
    extra = sorted(set(entry) - set(_ENTRY_KEYS))
    if extra:
        hint = did_you_mean(extra[0], _ENTRY_KEYS)
        raise fields.fail(f"{contract}.{extra[0]}", f"unknown key ({hint}allowed: {', '.join(_ENTRY_KEYS)})")
    entry_fields = fields.sub(f"{contract}.")
    fixed = "fixed" in entry and entry_fields.boolean("fixed", entry["fixed"])
    if fixed and contract not in PARAMETERS:
        raise entry_fields.fail("fixed", f"only a contract parameter can be fixed ({', '.join(PARAMETERS)})")
    name = entry.get("name", contract if fixed else None)
    if not isinstance(name, str) or not name:
        raise fields.fail(contract, 'expected "name", false or { name = ..., scale = ..., offset = ..., unit = ... }')
    scale = None if "scale" not in entry else entry_fields.number("scale", entry["scale"])
    if scale == 0:
        raise entry_fields.fail("scale", "must not be 0")
    offset = None if "offset" not in entry else entry_fields.number("offset", entry["offset"])
    unit = None if "unit" not in entry else entry_fields.string("unit", entry["unit"])
    return MappingEntry(name, scale, offset, unit, fixed)


def _parse_conformance(fields: Fields, table: Any) -> dict[str, str]:
    """``[conformance] skip = { row = "why" }``: each row a conformance row name, each reason non-empty."""
    from .conformance import ROW_NAMES

    table = fields.table(CONFORMANCE_TABLE, table)
    fields.sub(f"{CONFORMANCE_TABLE}.").unknown(table, ("skip",))
    skip_fields = fields.sub(f"{CONFORMANCE_TABLE}.skip.")
    skips = fields.sub(f"{CONFORMANCE_TABLE}.").table("skip", table.get("skip"))
    for row, why in skips.items():
        if row not in ROW_NAMES:
            hint = did_you_mean(row, ROW_NAMES)
            raise skip_fields.fail(row, f"unknown conformance row ({hint}rows: {', '.join(ROW_NAMES)})")
        skip_fields.string(row, why)
    return dict(skips)


def load_mapping_file(path: str | Path, contract_names: Sequence[str]) -> MappingFile:
    """Read a mapping TOML file: its entries by contract name (one of ``contract_names``) and its skips."""
    raw = read_toml(path, kind="mapping file")
    fields = Fields(str(path))
    unknown = sorted(set(raw) - {*contract_names, CONFORMANCE_TABLE})
    if unknown:
        hint = did_you_mean(unknown[0], contract_names)
        raise fields.fail(unknown[0], f"unknown contract name ({hint}contract: {', '.join(contract_names)}; "
                                      f"and the table [{CONFORMANCE_TABLE}])")  # fmt: skip
    skips = _parse_conformance(fields, raw.pop(CONFORMANCE_TABLE, None))
    return MappingFile({k: _parse_entry(fields, k, v) for k, v in raw.items()}, skips)
